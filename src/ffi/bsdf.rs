//! The `LayeredBsdf` entry points of the C ABI: a material resolved once at a shading point,
//! then queried there (see `crate::bsdf`). Each query is its one-shot call's twin
//! (`layered_bsdf_eval` of `layered_eval`, ...), with the same checks and the same numbers.

use std::panic::{catch_unwind, AssertUnwindSafe};

use super::{eval_into, guard, material, non_null, point_or_default, read_vec3, sampler};
use crate::bsdf::LayeredBsdf;
use crate::descriptor::*;
use crate::status::LayeredStatus;

/// A new, unresolved `LayeredBsdf` (free it with `layered_bsdf_free`), or NULL if it could not
/// be made. Make one per thread (or per path vertex that must stay alive) and resolve it at
/// every hit: `layered_bsdf_resolve` reuses its memory, so a render allocates nothing per hit.
#[no_mangle]
pub extern "C" fn layered_bsdf_new() -> *mut LayeredBsdf {
    catch_unwind(|| Box::into_raw(Box::new(LayeredBsdf::new()))).unwrap_or(std::ptr::null_mut())
}

/// Frees a `LayeredBsdf` made by `layered_bsdf_new`. NULL is ignored.
///
/// # Safety
/// `bsdf` is NULL or came from `layered_bsdf_new` and was not freed before.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_free(bsdf: *mut LayeredBsdf) {
    if !bsdf.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(bsdf))));
    }
}

/// Checks `material` (as `layered_validate`) and resolves it at `point` into `bsdf`: the
/// texture callback is called here, once per textured parameter, and not by the queries
/// (except for partial coverage, whose variants are resolved per query). `bsdf` keeps a copy of
/// the material, so the material itself may change or go away afterwards; the callback's
/// `texture_user` data must stay valid while `bsdf` is queried. `point` may be NULL (all zero).
/// On failure `bsdf` is left unresolved: its queries answer `LAYERED_STATUS_UNRESOLVED` until
/// a resolve succeeds. Not thread-safe on one `bsdf`; the queries on a resolved `bsdf` are.
///
/// # Safety
/// `bsdf` is NULL or from `layered_bsdf_new`; `material` NULL or a valid `LayeredMaterial`;
/// `point` NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_resolve(
    bsdf: *mut LayeredBsdf,
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
) -> LayeredStatus {
    guard(|| {
        let b = &mut *non_null(bsdf)?;
        let m = self::material(material).inspect_err(|_| b.unresolve())?;
        b.resolve(m, &point_or_default(point))
    })
}

/// `layered_eval` at the point `bsdf` was resolved at.
///
/// # Safety
/// As `layered_bsdf_eval_ex`.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_eval(
    bsdf: *const LayeredBsdf,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    out_f: *mut f32,
) -> LayeredStatus {
    layered_bsdf_eval_ex(bsdf, wi, wo, seed, 1, out_f, std::ptr::null_mut())
}

/// `layered_eval_ex` at the point `bsdf` was resolved at: f(wi, wo) without the cosine, the
/// mean of `samples` paths, the same numbers as `layered_eval_ex` at the same seed.
///
/// # Safety
/// `bsdf` is NULL or from `layered_bsdf_new`; `wi`, `wo` NULL or 3 floats; `out_f` NULL or 3
/// writable floats; `stats` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_eval_ex(
    bsdf: *const LayeredBsdf,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    samples: u32,
    out_f: *mut f32,
    stats: *mut LayeredEvalStats,
) -> LayeredStatus {
    eval_into(wi, wo, out_f, stats, |wi, wo| {
        (*non_null(bsdf)?).eval(wi, wo, seed, samples)
    })
}

/// `layered_sample` at the point `bsdf` was resolved at.
///
/// # Safety
/// As `layered_bsdf_sample_ex`.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_sample(
    bsdf: *const LayeredBsdf,
    wi: *const f32,
    seed: u64,
    out: *mut LayeredSample,
) -> LayeredStatus {
    layered_bsdf_sample_ex(bsdf, wi, seed, std::ptr::null(), out)
}

/// `layered_sample_ex` at the point `bsdf` was resolved at (`u`: NULL, or the caller's first
/// three uniforms, as there).
///
/// # Safety
/// `bsdf` is NULL or from `layered_bsdf_new`; `wi`, `u` NULL or 3 floats; `out` NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_sample_ex(
    bsdf: *const LayeredBsdf,
    wi: *const f32,
    seed: u64,
    u: *const f32,
    out: *mut LayeredSample,
) -> LayeredStatus {
    guard(|| {
        let wi = read_vec3(wi)?;
        let out = non_null(out)?;
        let b = &*non_null(bsdf)?;
        out.write(b.sample(wi, sampler(seed, u)?)?);
        Ok(())
    })
}

/// `layered_pdf` at the point `bsdf` was resolved at (`seed` accepted and ignored, as there).
///
/// # Safety
/// `bsdf` is NULL or from `layered_bsdf_new`; `wi`, `wo` NULL or 3 floats; `out_pdf` NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn layered_bsdf_pdf(
    bsdf: *const LayeredBsdf,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    out_pdf: *mut f32,
) -> LayeredStatus {
    let _ = seed;
    guard(|| {
        let (wi, wo) = (read_vec3(wi)?, read_vec3(wo)?);
        let out_pdf = non_null(out_pdf)?;
        *out_pdf = (*non_null(bsdf)?).pdf(wi, wo)?;
        Ok(())
    })
}
