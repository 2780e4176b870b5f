//! The batch entry points of the C ABI: check the pointers (NULL, alignment, size, overlap of
//! outputs with anything else), form slices, forward to `crate::batch`.

use std::mem::{align_of, size_of};

use super::{guard, material, write_error};
use crate::batch::{self, Batch, BatchError};
use crate::descriptor::*;
use crate::status::{Error, LayeredStatus};

/// One array argument: where it lies and whether the call writes it.
#[derive(Clone, Copy)]
struct Span {
    name: &'static str,
    start: usize,
    bytes: usize,
    out: bool,
}

fn fail(status: LayeredStatus, field: &'static str, message: &str) -> BatchError {
    BatchError::Call(Error::new(status, -1, Some(field), message.to_string()))
}

/// Checks `n` elements of `T` at `p` (NULL allowed when `optional`, or when `n` is 0).
fn span<T>(
    name: &'static str,
    p: *const T,
    n: usize,
    per_row: usize,
    optional: bool,
    out: bool,
) -> Result<Option<Span>, BatchError> {
    if p.is_null() {
        return if optional || n == 0 {
            Ok(None)
        } else {
            Err(fail(
                LayeredStatus::NullPointer,
                name,
                &format!("{name} is NULL"),
            ))
        };
    }
    let bytes = n
        .checked_mul(per_row * size_of::<T>())
        .filter(|b| *b <= isize::MAX as usize && (p as usize).checked_add(*b).is_some());
    let Some(bytes) = bytes else {
        return Err(fail(
            LayeredStatus::InvalidArgument,
            name,
            &format!("{n} rows of {name} do not fit in memory"),
        ));
    };
    if (p as usize) % align_of::<T>() != 0 {
        return Err(fail(
            LayeredStatus::InvalidArgument,
            name,
            &format!("{name} is not aligned to {} bytes", align_of::<T>()),
        ));
    }
    Ok(Some(Span {
        name,
        start: p as usize,
        bytes,
        out,
    }))
}

/// No output may overlap another array (Rust would see two views of one memory).
fn disjoint(spans: &[Option<Span>]) -> Result<(), BatchError> {
    for (i, a) in spans.iter().enumerate() {
        for b in &spans[i + 1..] {
            let (Some(a), Some(b)) = (a, b) else { continue };
            let meet = a.start < b.start + b.bytes && b.start < a.start + a.bytes;
            if (a.out || b.out) && a.bytes > 0 && b.bytes > 0 && meet {
                let (o, other) = if a.out { (a, b) } else { (b, a) };
                return Err(fail(
                    LayeredStatus::InvalidArgument,
                    o.name,
                    &format!("{} overlaps {}", o.name, other.name),
                ));
            }
        }
    }
    Ok(())
}

/// # Safety
/// `s` came from `span` over memory the caller promised is valid.
unsafe fn slice<'a, U>(s: Option<Span>) -> &'a [U] {
    match s {
        Some(s) => std::slice::from_raw_parts(s.start as *const U, s.bytes / size_of::<U>()),
        None => &[],
    }
}

/// # Safety
/// As `slice`, for memory the caller lets us write.
unsafe fn slice_mut<'a, U>(s: Option<Span>) -> Option<&'a mut [U]> {
    s.map(|s| std::slice::from_raw_parts_mut(s.start as *mut U, s.bytes / size_of::<U>()))
}

/// The shape of every batch entry point: `body` inside the panic guard, its failure written to
/// `error`. A failed row leads the message ("row 17: wi: ..."), with `field` naming the bad
/// direction.
unsafe fn batch_call(
    error: *mut LayeredError,
    body: impl FnOnce() -> Result<(), BatchError>,
) -> LayeredStatus {
    guard(|| {
        let e = match body() {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        if let BatchError::Row { row, status, field } = e {
            let what = field.map_or(String::new(), |f| format!("{f}: "));
            let text = format!("row {row}: {what}{}", status.as_str());
            write_error(error, &Error::new(status, -1, None, text));
            if let (Some(out), Some(f)) = (error.as_mut(), field) {
                out.field = crate::validate::field_cstr(f);
            }
        } else {
            write_error(error, &e.to_error());
        }
        Err(e.status())
    })
}

/// The material, or the call's error.
unsafe fn batch_material<'a>(p: *const LayeredMaterial) -> Result<&'a LayeredMaterial, BatchError> {
    material(p).map_err(|s| {
        let field = if s == LayeredStatus::NullPointer {
            "material"
        } else {
            "struct_size"
        };
        fail(s, field, s.as_str())
    })
}

/// The arguments every batch entry point shares, before checking. `wo` is `None` for a call
/// that reads no `wo` (sample); `stats` is NULL for a call that writes none (sample, pdf).
struct Call {
    material: *const LayeredMaterial,
    n: usize,
    points: *const LayeredShadingPoint,
    wi: *const f32,
    wo: Option<*const f32>,
    seed: u64,
    threads: u32,
    stats: *mut LayeredEvalStats,
    row_status: *mut u32,
}

/// A batch call's arrays after the checks, as slices.
struct Rows<'a, O> {
    batch: Batch<'a>,
    wi: &'a [[f32; 3]],
    wo: &'a [[f32; 3]],
    out: &'a mut [O],
    stats: Option<&'a mut [LayeredEvalStats]>,
    row_status: Option<&'a mut [u32]>,
}

impl Call {
    /// The checks of every batch call, in one order (the material, then each array as listed
    /// in the signature, then overlaps), with `out` holding `per_row` elements of `P` a row,
    /// read back as rows of `O`.
    ///
    /// # Safety
    /// As the batch entry points: non-NULL arrays hold `n` rows.
    unsafe fn check<'a, P, O>(
        self,
        out: *mut P,
        per_row: usize,
    ) -> Result<Rows<'a, O>, BatchError> {
        let material = batch_material(self.material)?;
        let n = self.n;
        let spans = [
            span("points", self.points, n, 1, true, false)?,
            span("wi", self.wi, n, 3, false, false)?,
            match self.wo {
                Some(wo) => span("wo", wo, n, 3, false, false)?,
                None => None,
            },
            span("out", out.cast_const(), n, per_row, false, true)?,
            span("stats", self.stats.cast_const(), n, 1, true, true)?,
            span("row_status", self.row_status.cast_const(), n, 1, true, true)?,
        ];
        disjoint(&spans)?;
        Ok(Rows {
            batch: Batch {
                material,
                points: spans[0].map(|s| slice(Some(s))),
                seed: self.seed,
                threads: self.threads,
            },
            wi: slice(spans[1]),
            wo: slice(spans[2]),
            out: slice_mut(spans[3]).unwrap_or_default(),
            stats: slice_mut(spans[4]),
            row_status: slice_mut(spans[5]),
        })
    }
}

/// The seed `layered_eval_ex`, `layered_sample` or `layered_pdf` takes to reproduce row `row`
/// of a batch call made with `seed`. Rows of calls made with different seeds are independent.
#[no_mangle]
pub extern "C" fn layered_batch_seed(seed: u64, row: usize) -> u64 {
    batch::row_seed(seed, row)
}

/// `layered_eval_ex` for `n` rows, on `threads` threads: 0 every core, 1 the calling thread
/// only, k > 1 a pool of k workers (at most `LAYERED_MAX_THREADS`; the library keeps a few pools
/// between calls), the calling thread waiting; the results are bit-identical for any value, and
/// the texture callback is called from the workers. Row i reads `wi[3i..3i+3]`,
/// `wo[3i..3i+3]` and `points[i]` (`points` may be NULL: every row at the all-zero point), is
/// seeded with `layered_batch_seed(seed, i)` and writes `out_f[3i..3i+3]` and, when the arrays
/// are not NULL, `stats[i]` and `row_status[i]`: row i equals `layered_eval_ex` of its inputs
/// with that seed, bit for bit.
///
/// Errors: the material, `samples` and the pointers are checked once. If they fail, the call
/// returns that status, fills `error` (when not NULL) and writes nothing else. Otherwise every
/// row is computed: a row whose own input is bad (a NaN, infinite or zero direction; a NaN
/// texel at its point) gets the status the single call would return in `row_status[i]` and
/// zeros as output, the other rows their results, and the call returns the status of the lowest
/// failed row with `error` naming it ("row 17: ..."; `field` "wi" or "wo" for a bad direction).
/// Arrays must be aligned for their type; no output may overlap another array
/// (`LAYERED_STATUS_INVALID_ARGUMENT`). With `n == 0` the array pointers may be NULL.
///
/// # Safety
/// Non-NULL arrays hold `n` rows; `material` and `error` as for `layered_validate`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn layered_eval_batch(
    material: *const LayeredMaterial,
    n: usize,
    points: *const LayeredShadingPoint,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    samples: u32,
    threads: u32,
    out_f: *mut f32,
    stats: *mut LayeredEvalStats,
    row_status: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    batch_call(error, || {
        let call = Call {
            material,
            n,
            points,
            wi,
            wo: Some(wo),
            seed,
            threads,
            stats,
            row_status,
        };
        let r = call.check(out_f, 3)?;
        r.batch
            .eval(r.wi, r.wo, samples, r.out, r.stats, r.row_status)
    })
}

/// `layered_sample` for `n` rows: row i samples from `wi[3i..3i+3]` at `points[i]` with
/// `layered_batch_seed(seed, i)` into `out[i]`. Threads, errors and arrays as for
/// `layered_eval_batch`; a failed row gets an empty sample (flags 0).
///
/// # Safety
/// As `layered_eval_batch`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn layered_sample_batch(
    material: *const LayeredMaterial,
    n: usize,
    points: *const LayeredShadingPoint,
    wi: *const f32,
    seed: u64,
    threads: u32,
    out: *mut LayeredSample,
    row_status: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    batch_call(error, || {
        let call = Call {
            material,
            n,
            points,
            wi,
            wo: None,
            seed,
            threads,
            stats: std::ptr::null_mut(),
            row_status,
        };
        let r = call.check(out, 1)?;
        r.batch.sample(r.wi, r.out, r.row_status)
    })
}

/// `layered_pdf` for `n` rows into `out_pdf[i]` (seeded like `layered_eval_batch`; the pdf
/// ignores its seed today). Threads, errors and arrays as for `layered_eval_batch`; a failed
/// row gets 0.
///
/// # Safety
/// As `layered_eval_batch`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn layered_pdf_batch(
    material: *const LayeredMaterial,
    n: usize,
    points: *const LayeredShadingPoint,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    threads: u32,
    out_pdf: *mut f32,
    row_status: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    batch_call(error, || {
        let call = Call {
            material,
            n,
            points,
            wi,
            wo: Some(wo),
            seed,
            threads,
            stats: std::ptr::null_mut(),
            row_status,
        };
        let r = call.check(out_pdf, 1)?;
        r.batch.pdf(r.wi, r.wo, r.out, r.row_status)
    })
}
