//! Validation of a `LayeredMaterial`: every enum, every constant parameter of the fields its
//! kind reads, the layout, and texture ids. Texture values are checked when resolved (`stack`).

use std::ffi::{c_char, CStr};

use crate::descriptor::*;
use crate::status::{Error, LayeredStatus};

/// Smallest accepted non-zero GGX roughness; smaller values are clamped to it.
pub const MIN_ALPHA: f32 = 1e-4;
/// Largest accepted IOR (dielectric, conductor eta, exterior).
pub const MAX_IOR: f32 = 100.0;
/// Largest accepted conductor k, sigma_t and thickness.
pub const MAX_VALUE: f32 = 1e6;

const FIELDS: &[(&str, &CStr)] = &[
    ("struct_size", c"struct_size"),
    ("num_layers", c"num_layers"),
    ("exterior_ior", c"exterior_ior"),
    ("estimator", c"estimator"),
    ("flags", c"flags"),
    ("texture_fn", c"texture_fn"),
    ("kind", c"kind"),
    ("ior", c"ior"),
    ("eta", c"eta"),
    ("k", c"k"),
    ("alpha_u", c"alpha_u"),
    ("alpha_v", c"alpha_v"),
    ("albedo", c"albedo"),
    ("normal_map", c"normal_map"),
    ("thickness", c"thickness"),
    ("sigma_t", c"sigma_t"),
    ("g", c"g"),
    ("multiple_scattering", c"multiple_scattering"),
    ("coverage", c"coverage"),
    ("film_thickness", c"film_thickness"),
    ("film_ior", c"film_ior"),
    ("thin_film", c"thin_film"),
    ("thickness_nm", c"thickness_nm"),
    ("phase", c"phase"),
    ("sggx_diag", c"sggx_diag"),
    ("sggx_offdiag", c"sggx_offdiag"),
    ("sggx", c"sggx"),
    ("S", c"S"),
    ("diag", c"diag"),
    ("offdiag", c"offdiag"),
    ("fibre", c"fibre"),
    ("flakes", c"flakes"),
    ("roughness", c"roughness"),
    ("layers", c"layers"),
    ("alpha", c"alpha"),
    ("medium", c"medium"),
    ("materials", c"materials"),
    // Keys of the JSON file that have no field of the same name.
    ("interface", c"interface"),
    ("two_sided", c"two_sided"),
    ("textures", c"textures"),
    ("texture", c"texture"),
    // Arguments of the batch calls.
    ("material", c"material"),
    ("points", c"points"),
    ("wi", c"wi"),
    ("wo", c"wo"),
    ("samples", c"samples"),
    ("out", c"out"),
    ("stats", c"stats"),
    ("row_status", c"row_status"),
    // The buffer argument of the JSON list calls.
    ("cap", c"cap"),
];

/// Static C string for a field name used in an `Error` (NULL if unknown).
pub fn field_cstr(name: &str) -> *const c_char {
    FIELDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, c)| c.as_ptr())
        .unwrap_or(std::ptr::null())
}

fn err(status: LayeredStatus, layer: i32, field: &'static str, msg: String) -> Error {
    Error::new(status, layer, Some(field), msg)
}

/// The legal range of one parameter, shared by validation and texture clamping.
#[derive(Clone, Copy, Debug)]
pub struct Range {
    pub lo: f32,
    pub hi: f32,
    /// Whether `lo` itself is excluded.
    pub lo_open: bool,
}

impl Range {
    pub fn contains(&self, v: f32) -> bool {
        v.is_finite() && v <= self.hi && (v > self.lo || (!self.lo_open && v == self.lo))
    }
    /// Clamp a (finite) texture value into the range.
    pub fn clamp(&self, v: f32) -> f32 {
        let lo = if self.lo_open {
            self.lo + f32::EPSILON.max(self.lo.abs() * f32::EPSILON)
        } else {
            self.lo
        };
        v.clamp(lo, self.hi)
    }
}

pub const IOR_RANGE: Range = Range {
    lo: 0.0,
    hi: MAX_IOR,
    lo_open: true,
};
pub const K_RANGE: Range = Range {
    lo: 0.0,
    hi: MAX_VALUE,
    lo_open: false,
};
pub const ALPHA_RANGE: Range = Range {
    lo: 0.0,
    hi: 1.0,
    lo_open: false,
};
pub const UNIT_RANGE: Range = Range {
    lo: 0.0,
    hi: 1.0,
    lo_open: false,
};
pub const DENSITY_RANGE: Range = Range {
    lo: 0.0,
    hi: MAX_VALUE,
    lo_open: false,
};
pub const G_RANGE: Range = Range {
    lo: -0.999,
    hi: 0.999,
    lo_open: false,
};

pub const SGGX_DIAG_RANGE: Range = DENSITY_RANGE;
pub const SGGX_OFFDIAG_RANGE: Range = Range {
    lo: -MAX_VALUE,
    hi: MAX_VALUE,
    lo_open: false,
};

/// One parameter a layer kind reads: its name, where it is, its range, whether it is RGB.
#[derive(Clone, Copy)]
pub struct Field {
    pub name: &'static str,
    pub get: fn(&LayeredLayer) -> &LayeredParam,
    pub range: Range,
    pub rgb: bool,
}

macro_rules! field {
    ($name:ident, $range:expr, $rgb:expr) => {
        Field {
            name: stringify!($name),
            get: |l| &l.$name,
            range: $range,
            rgb: $rgb,
        }
    };
}

const DIELECTRIC: [Field; 6] = [
    field!(ior, IOR_RANGE, false),
    field!(alpha_u, ALPHA_RANGE, false),
    field!(alpha_v, ALPHA_RANGE, false),
    field!(coverage, UNIT_RANGE, false),
    field!(film_thickness, DENSITY_RANGE, false),
    field!(film_ior, IOR_RANGE, false),
];
const CONDUCTOR: [Field; 7] = [
    field!(eta, IOR_RANGE, true),
    field!(k, K_RANGE, true),
    field!(alpha_u, ALPHA_RANGE, false),
    field!(alpha_v, ALPHA_RANGE, false),
    field!(coverage, UNIT_RANGE, false),
    field!(film_thickness, DENSITY_RANGE, false),
    field!(film_ior, IOR_RANGE, false),
];
const DIFFUSE: [Field; 2] = [
    field!(albedo, UNIT_RANGE, true),
    field!(coverage, UNIT_RANGE, false),
];
const MEDIUM: [Field; 4] = [
    field!(thickness, DENSITY_RANGE, false),
    field!(sigma_t, DENSITY_RANGE, true),
    field!(albedo, UNIT_RANGE, true),
    field!(g, G_RANGE, false),
];
const SGGX_MEDIUM: [Field; 5] = [
    field!(thickness, DENSITY_RANGE, false),
    field!(sigma_t, DENSITY_RANGE, true),
    field!(albedo, UNIT_RANGE, true),
    field!(sggx_diag, SGGX_DIAG_RANGE, true),
    field!(sggx_offdiag, SGGX_OFFDIAG_RANGE, true),
];

/// The fields a layer kind reads (a medium: with the Henyey-Greenstein phase function).
pub fn fields_of(kind: LayeredLayerKind) -> &'static [Field] {
    match kind {
        LayeredLayerKind::Null => &[],
        LayeredLayerKind::Dielectric => &DIELECTRIC,
        LayeredLayerKind::Conductor => &CONDUCTOR,
        LayeredLayerKind::Diffuse => &DIFFUSE,
        LayeredLayerKind::Medium => &MEDIUM,
    }
}

/// The fields a layer reads: those of its kind, and for a medium those of its phase function
/// (an unknown phase reads the Henyey-Greenstein ones; `check` refuses it first).
pub fn fields_of_layer(layer: &LayeredLayer) -> &'static [Field] {
    if is_sggx(layer) {
        return &SGGX_MEDIUM;
    }
    LayeredLayerKind::from_u32(layer.kind).map_or(&[], fields_of)
}

/// Whether the layer is a medium with the SGGX phase function.
pub fn is_sggx(layer: &LayeredLayer) -> bool {
    layer.kind == LayeredLayerKind::Medium as u32 && layer.phase == LayeredPhase::Sggx as u32
}

/// Checks a descriptor; the first problem found is returned.
pub fn validate(m: &LayeredMaterial) -> Result<(), Error> {
    check::<true>(m)
}

/// The status of `validate` without building a message (no allocation: the hot calls use it).
pub fn status(m: &LayeredMaterial) -> Result<(), LayeredStatus> {
    check::<false>(m).map_err(|e| e.status)
}

/// Builds the error message only when `MSG` (an allocation the hot calls must not make).
macro_rules! msg {
    ($($t:tt)*) => {
        if MSG { format!($($t)*) } else { String::new() }
    };
}

/// A constant SGGX matrix (both halves untextured; their ranges were checked) must be positive
/// semi-definite and non-zero. Textured matrices are repaired when resolved.
fn check_sggx<const MSG: bool>(layer: &LayeredLayer, li: i32) -> Result<(), Error> {
    use crate::sggx::Invalid;
    let (d, o) = (&layer.sggx_diag, &layer.sggx_offdiag);
    if d.texture != LAYERED_NO_TEXTURE || o.texture != LAYERED_NO_TEXTURE {
        return Ok(());
    }
    let s = [
        d.value[0], d.value[1], d.value[2], o.value[0], o.value[1], o.value[2],
    ];
    match crate::sggx::check(&s) {
        Ok(()) => Ok(()),
        Err(Invalid::Zero) => Err(err(
            LayeredStatus::InvalidValue,
            li,
            "sggx_diag",
            msg!("the SGGX matrix S is zero (no direction has any projected area)"),
        )),
        Err(Invalid::NotPositive | Invalid::NotFinite) => Err(err(
            LayeredStatus::InvalidValue,
            li,
            "sggx_offdiag",
            msg!(
                "the SGGX matrix S = [{}, {}, {}; off-diagonal {}, {}, {}] is not positive semi-definite (the off-diagonal entries are too large for the diagonal)",
                s[0], s[1], s[2], s[3], s[4], s[5]
            ),
        )),
    }
}

fn check<const MSG: bool>(m: &LayeredMaterial) -> Result<(), Error> {
    use LayeredStatus as S;
    let size = std::mem::size_of::<LayeredMaterial>() as u32;
    if m.struct_size != size {
        return Err(err(
            S::StructSize,
            -1,
            "struct_size",
            msg!(
                "struct_size is {} but this library expects {size}",
                m.struct_size
            ),
        ));
    }
    if m.num_layers == 0 {
        return Err(err(S::NoLayers, -1, "num_layers", msg!("num_layers is 0")));
    }
    if m.num_layers as usize > LAYERED_MAX_LAYERS {
        return Err(err(
            S::TooManyLayers,
            -1,
            "num_layers",
            msg!(
                "num_layers is {} but at most {LAYERED_MAX_LAYERS} are supported",
                m.num_layers
            ),
        ));
    }
    if LayeredEstimator::from_u32(m.estimator).is_none() {
        return Err(err(
            S::InvalidEstimator,
            -1,
            "estimator",
            msg!("unknown estimator {}", m.estimator),
        ));
    }
    if m.flags & !LAYERED_FLAG_TWO_SIDED != 0 {
        return Err(err(
            S::Unsupported,
            -1,
            "flags",
            msg!("reserved flags {:#x} set", m.flags),
        ));
    }
    if !IOR_RANGE.contains(m.exterior_ior) {
        return Err(err(
            S::InvalidValue,
            -1,
            "exterior_ior",
            msg!("exterior_ior {} is not in (0, {MAX_IOR}]", m.exterior_ior),
        ));
    }
    let layers = &m.layers[..m.num_layers as usize];
    let mut kinds = [LayeredLayerKind::Null; LAYERED_MAX_LAYERS];
    for (i, layer) in layers.iter().enumerate() {
        let li = i as i32;
        let Some(kind) = LayeredLayerKind::from_u32(layer.kind) else {
            return Err(err(
                S::InvalidKind,
                li,
                "kind",
                msg!("unknown layer kind {}", layer.kind),
            ));
        };
        kinds[i] = kind;
        if kind == LayeredLayerKind::Medium && LayeredPhase::from_u32(layer.phase).is_none() {
            return Err(err(
                S::InvalidValue,
                li,
                "phase",
                msg!(
                    "unknown phase function {} (0: Henyey-Greenstein, 1: SGGX)",
                    layer.phase
                ),
            ));
        }
        for &Field {
            name: field,
            get,
            range,
            rgb,
        } in fields_of_layer(layer)
        {
            let p = get(layer);
            if p.texture != LAYERED_NO_TEXTURE {
                if p.texture < 0 {
                    return Err(err(
                        S::InvalidValue,
                        li,
                        field,
                        msg!(
                            "texture id {} is negative (ids start at 1; 0 is the constant value)",
                            p.texture
                        ),
                    ));
                }
                if m.texture_fn.is_none() {
                    return Err(err(
                        S::TextureMissing,
                        li,
                        field,
                        msg!("names texture {} but texture_fn is NULL", p.texture),
                    ));
                }
                continue;
            }
            let n = if rgb { 3 } else { 1 };
            for &v in &p.value[..n] {
                if !range.contains(v) {
                    let open = if range.lo_open { "(" } else { "[" };
                    return Err(err(
                        S::InvalidValue,
                        li,
                        field,
                        msg!("value {v} is not in {open}{}, {}]", range.lo, range.hi),
                    ));
                }
            }
        }
        if is_sggx(layer) {
            check_sggx::<MSG>(layer, li)?;
        }
        if matches!(
            kind,
            LayeredLayerKind::Dielectric | LayeredLayerKind::Conductor
        ) && layer.multiple_scattering > 1
        {
            return Err(err(
                S::InvalidValue,
                li,
                "multiple_scattering",
                msg!(
                    "multiple_scattering is {} but must be 0 or 1",
                    layer.multiple_scattering
                ),
            ));
        }
        if matches!(
            kind,
            LayeredLayerKind::Dielectric | LayeredLayerKind::Conductor | LayeredLayerKind::Diffuse
        ) && layer.normal_map != LAYERED_NO_TEXTURE
        {
            if layer.normal_map < 0 {
                return Err(err(
                    S::InvalidValue,
                    li,
                    "normal_map",
                    msg!(
                        "texture id {} is negative (ids start at 1; 0 is no normal map)",
                        layer.normal_map
                    ),
                ));
            }
            if m.texture_fn.is_none() {
                return Err(err(
                    S::TextureMissing,
                    li,
                    "normal_map",
                    msg!("names a texture but texture_fn is NULL"),
                ));
            }
        }
    }
    let partial = layers
        .iter()
        .zip(&kinds)
        .filter(|(l, k)| crate::coverage::partial(k, l))
        .count();
    if partial > LAYERED_MAX_PARTIAL_COVERAGE {
        return Err(err(
            S::Unsupported,
            -1,
            "coverage",
            msg!(
                "{partial} layers have a partial or textured coverage; at most \
                 {LAYERED_MAX_PARTIAL_COVERAGE} are supported"
            ),
        ));
    }
    // Layout: layers below the first opaque interface are never reached; what is above it
    // (or the whole stack) must end in an interface, and something must scatter.
    let reach = kinds[..layers.len()]
        .iter()
        .position(|k| matches!(k, LayeredLayerKind::Conductor | LayeredLayerKind::Diffuse))
        .map_or(layers.len(), |i| i + 1);
    let reached = &kinds[..reach];
    if reached.last() == Some(&LayeredLayerKind::Medium) {
        return Err(err(
            S::InvalidLayout,
            reach as i32 - 1,
            "kind",
            msg!("a medium at the bottom of the stack has no interface below it"),
        ));
    }
    if reached.iter().all(|k| *k == LayeredLayerKind::Null) {
        return Err(err(
            S::InvalidLayout,
            -1,
            "layers",
            msg!("the stack has no interface or medium that scatters"),
        ));
    }
    Ok(())
}

/// A descriptor that passed validation. The batch calls check a material once and then
/// resolve it for many rows through `stack::resolve_valid_into`, which takes this as proof.
#[derive(Clone, Copy, Debug)]
pub struct Valid<'a>(&'a LayeredMaterial);

impl<'a> Valid<'a> {
    /// As `validate`, with the full error (and its message) on failure.
    pub fn check(m: &'a LayeredMaterial) -> Result<Self, Error> {
        validate(m).map(|()| Valid(m))
    }

    /// As `status`: no message, no allocation.
    pub fn status(m: &'a LayeredMaterial) -> Result<Self, LayeredStatus> {
        status(m).map(|()| Valid(m))
    }

    pub fn get(self) -> &'a LayeredMaterial {
        self.0
    }
}
