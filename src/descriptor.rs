//! The flat, versioned C descriptor of a layered material and the small argument structs of
//! the C API. Everything here is `#[repr(C)]` and crosses the boundary as is; enums cross as
//! `uint32_t` and are checked by `validate` (an out-of-range Rust enum would be UB).

use std::ffi::{c_char, c_void};

/// Maximum number of entries in `LayeredMaterial::layers` (interfaces and media together).
pub const LAYERED_MAX_LAYERS: usize = 64;

/// A parameter (or `normal_map`) that names no texture: 0, so that a zero-initialised
/// `LayeredParam` is the constant `value`. Texture ids start at 1.
pub const LAYERED_NO_TEXTURE: i32 = 0;

/// Version of the C ABI (the descriptor layout and the meaning of its fields), returned by
/// `layered_abi_version()`. A program compiled against this header should check that
/// `layered_abi_version() == LAYERED_ABI_VERSION` before calling anything else.
pub const LAYERED_ABI_VERSION: u32 = 4;

/// Kind of one entry of the stack (`LayeredLayer::kind`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayeredLayerKind {
    /// Index-matched interface: no reflection, no refraction.
    Null = 0,
    /// Rough dielectric interface; `ior` is the IOR of what lies below it.
    Dielectric = 1,
    /// Rough conductor (opaque base); `eta`, `k` absolute, per RGB channel.
    Conductor = 2,
    /// Lambertian diffuse reflector (opaque base) with RGB `albedo`.
    Diffuse = 3,
    /// Homogeneous participating medium: `thickness`, `sigma_t`, single-scattering `albedo`, and
    /// its `phase` function (Henyey-Greenstein `g`, or SGGX `sggx_diag`/`sggx_offdiag`).
    Medium = 4,
}

impl LayeredLayerKind {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Null,
            1 => Self::Dielectric,
            2 => Self::Conductor,
            3 => Self::Diffuse,
            4 => Self::Medium,
            _ => return None,
        })
    }
}

/// Phase function of a medium (`LayeredLayer::phase`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayeredPhase {
    /// Henyey-Greenstein with asymmetry `g`; the same extinction `sigma_t` in every direction.
    /// The default.
    HenyeyGreenstein = 0,
    /// SGGX specular microflakes (Heitz et al. 2015) with the matrix S of `sggx_diag` and
    /// `sggx_offdiag`: extinction `sigma_t * sqrt(w^T S w)` along `w` (S normalised so its
    /// largest eigenvalue is 1), for fibres, brushed lacquers, sheen and velvet. `g` is ignored.
    Sggx = 1,
}

impl LayeredPhase {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::HenyeyGreenstein),
            1 => Some(Self::Sggx),
            _ => None,
        }
    }
}

/// `LayeredMaterial::flags`: an opaque stack looks the same from below as from above (thin
/// shells). Without it an opaque stack is black from below. Transmissive stacks ignore it.
pub const LAYERED_FLAG_TWO_SIDED: u32 = 1;

/// Which estimator evaluates the material (`LayeredMaterial::estimator`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayeredEstimator {
    /// The unidirectional multi-layer next-event estimator (Gamboa et al. 2020), with MIS
    /// between reflection vertices and their chain connections. The default.
    Unidirectional = 0,
    /// The position-free bidirectional estimator of Guo, Hasan and Zhao 2018 (GHZ18): a light
    /// subpath from wi, a camera subpath from wo, every connection strategy combined with the
    /// balance heuristic. A baseline; exact smooth interfaces are not supported by it.
    Bidirectional = 1,
    /// A fast deterministic approximation (no Monte Carlo): see `estimator/approximate.rs`.
    Approximate = 2,
    /// The stochastic random walk of pbrt-v4's LayeredBxDF (Physically Based Rendering, 4th
    /// edition, section 14.3) with next-event estimation through the exit interface, its MIS
    /// density corrected, generalised to any stack: see `estimator/random_walk.rs`. A baseline.
    RandomWalk = 3,
}

impl LayeredEstimator {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Unidirectional),
            1 => Some(Self::Bidirectional),
            2 => Some(Self::Approximate),
            3 => Some(Self::RandomWalk),
            _ => None,
        }
    }
}

/// A scalar or RGB parameter: a constant, or a texture id resolved through the material's
/// texture callback. Scalars use `value[0]` (and `out[0]` of the callback). Zero-initialised
/// (`(LayeredParam){{0.8f, 0.8f, 0.8f}}` in C) it is the constant: `texture` 0 names no texture.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayeredParam {
    pub value: [f32; 3],
    /// Texture id (>= 1) passed to the callback, or `LAYERED_NO_TEXTURE` (0) for the constant
    /// `value`. Negative ids are invalid.
    pub texture: i32,
}

impl LayeredParam {
    pub const fn constant(v: f32) -> Self {
        Self {
            value: [v, v, v],
            texture: LAYERED_NO_TEXTURE,
        }
    }
    pub const fn rgb(v: [f32; 3]) -> Self {
        Self {
            value: v,
            texture: LAYERED_NO_TEXTURE,
        }
    }
}

/// One entry of the stack. Which fields are read depends on `kind`; the others are ignored.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayeredLayer {
    /// A `LayeredLayerKind`.
    pub kind: u32,
    /// Dielectric: IOR of the material below the interface, in (0, 100].
    pub ior: LayeredParam,
    /// Conductor: real part of the absolute complex IOR, RGB, in (0, 100].
    pub eta: LayeredParam,
    /// Conductor: imaginary part of the absolute complex IOR, RGB, in [0, 1e6].
    pub k: LayeredParam,
    /// Dielectric/conductor: GGX roughness along the tangent (x) and bitangent (y), in [0, 1].
    /// Both 0: an exact smooth interface (delta lobes); otherwise values below 1e-4 are raised
    /// to 1e-4.
    pub alpha_u: LayeredParam,
    pub alpha_v: LayeredParam,
    /// Diffuse: reflectance in [0, 1]. Medium: single-scattering albedo in [0, 1].
    pub albedo: LayeredParam,
    /// Interfaces: texture id of a tangent-space normal map (the callback writes the normal in
    /// out[0..3]; it is normalised, zero length or straight down means unperturbed, and tilts
    /// are limited to z >= 0.02), id >= 1, or `LAYERED_NO_TEXTURE` (0).
    pub normal_map: i32,
    /// Medium: thickness in depth units, in [0, 1e6].
    pub thickness: LayeredParam,
    /// Medium: extinction coefficient per depth unit, RGB, in [0, 1e6].
    pub sigma_t: LayeredParam,
    /// Medium: Henyey-Greenstein asymmetry in [-0.999, 0.999].
    pub g: LayeredParam,
    /// Rough dielectric/conductor: 1 adds multiple scattering on the microsurface (energy
    /// conserving; eval becomes a stochastic estimate), 0 (the default) single scattering only.
    /// Other values are invalid. Ignored by smooth interfaces and other kinds.
    pub multiple_scattering: u32,
    /// Dielectric/conductor/diffuse: the fraction in [0, 1] of the surface this interface, and
    /// the media directly below it up to the next interface, cover (default 1). The BSDF is
    /// `c f(with them) + (1 - c) f(without them)`. At most `LAYERED_MAX_PARTIAL_COVERAGE`
    /// layers may have a coverage that is textured or strictly between 0 and 1.
    pub coverage: LayeredParam,
    /// Dielectric/conductor: thickness in nanometres, in [0, 1e6], of a thin film on the
    /// upper side of the interface (0, the default: no film). Its interference colours the
    /// Fresnel reflectance (RGB: CIE 1931 observer, linear sRGB primaries; see thin_film.rs).
    pub film_thickness: LayeredParam,
    /// Dielectric/conductor: the film's (real) IOR, in (0, 100] (default 1.5).
    pub film_ior: LayeredParam,
    /// Medium: the phase function, a `LayeredPhase` (default `LAYERED_PHASE_HENYEY_GREENSTEIN`).
    pub phase: u32,
    /// Medium with `LAYERED_PHASE_SGGX`: the SGGX matrix S in the local frame (z = normal,
    /// x = tangent), its diagonal (Sxx, Syy, Szz) in [0, 1e6] (default 1, 1, 1) ...
    pub sggx_diag: LayeredParam,
    /// ... and its off-diagonal entries (Sxy, Sxz, Syz) in [-1e6, 1e6] (default 0). S must be
    /// positive semi-definite and non-zero; only its shape matters: it is divided by its
    /// largest eigenvalue (so `sigma_t` is the extinction along the direction of largest
    /// projected area, and any multiple of the identity is an isotropic medium), and
    /// eigenvalues below 1e-4 of the largest are raised to that. Textured entries are clamped
    /// into their ranges, then S's eigenvalues into [1e-4, 1] of the largest (a zero S is
    /// isotropic).
    pub sggx_offdiag: LayeredParam,
}

/// Most layers of one material whose coverage is textured or strictly between 0 and 1.
pub const LAYERED_MAX_PARTIAL_COVERAGE: usize = 6;

/// Argument of the texture callback.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayeredTextureQuery {
    /// Texture id named by the parameter (>= 1).
    pub texture: i32,
    /// Index of the layer whose parameter is resolved.
    pub layer: u32,
    pub uv: [f32; 2],
    pub position: [f32; 3],
    /// Shading normal and tangent of the shading point, passed through from `LayeredShadingPoint`.
    pub normal: [f32; 3],
    pub tangent: [f32; 3],
    pub primitive_id: u32,
}

/// Texture callback: writes the texel into `out[0..4]`. Called once per shading point and
/// parameter, possibly from many threads at once.
pub type LayeredTextureFn = Option<
    unsafe extern "C" fn(user: *mut c_void, query: *const LayeredTextureQuery, out: *mut f32),
>;

/// The layered material. Fill with `layered_material_init()`, then set `num_layers` and
/// `layers[0..num_layers]`, top first.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct LayeredMaterial {
    /// `sizeof(LayeredMaterial)`; set by `layered_material_init()`.
    pub struct_size: u32,
    pub num_layers: u32,
    /// IOR of the medium above the stack (default 1).
    pub exterior_ior: f32,
    /// A `LayeredEstimator`.
    pub estimator: u32,
    /// `LAYERED_FLAG_*` bits; the others are reserved and must be 0.
    pub flags: u32,
    pub texture_fn: LayeredTextureFn,
    pub texture_user: *mut c_void,
    pub layers: [LayeredLayer; LAYERED_MAX_LAYERS],
}

// The descriptor holds a user pointer that is only handed back to the callback.
unsafe impl Send for LayeredMaterial {}
unsafe impl Sync for LayeredMaterial {}

/// Where the material is shaded; forwarded to the texture callback.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LayeredShadingPoint {
    pub uv: [f32; 2],
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub tangent: [f32; 3],
    pub primitive_id: u32,
}

/// `LayeredSample::flags`: the sampled direction lies on the side of `wi` (reflection).
pub const LAYERED_SAMPLE_REFLECTION: u32 = 1;
/// `LayeredSample::flags`: the sampled direction lies on the other side (transmission).
pub const LAYERED_SAMPLE_TRANSMISSION: u32 = 2;
/// `LayeredSample::flags`: the sample lies on a delta lobe (every event on its path was a
/// smooth interface): `weight` is the lobe's whole contribution, `pdf` is 0, skip MIS.
pub const LAYERED_SAMPLE_DELTA: u32 = 4;
/// `LayeredSample::flags`: the walk hit the safety cap on path length (energy was lost).
pub const LAYERED_SAMPLE_CAP_HIT: u32 = 8;

/// Result of `layered_sample`. Neither `LAYERED_SAMPLE_REFLECTION` nor
/// `LAYERED_SAMPLE_TRANSMISSION` set means "no sample" (the walk was absorbed; `CAP_HIT` may
/// be set if it was stopped by the safety cap); weight and pdf are then 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LayeredSample {
    pub wo: [f32; 3],
    /// f * |cos(wo)| / p, from the path throughput (not eval/pdf).
    pub weight: [f32; 3],
    /// Value of `layered_pdf(wi, wo)`, for MIS.
    pub pdf: f32,
    pub flags: u32,
}

/// Statistics of an `layered_eval_ex` call.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LayeredEvalStats {
    /// Paths traced.
    pub paths: u32,
    /// Scattering vertices over all paths.
    pub vertices: u64,
    /// Paths stopped by the safety cap on path length (should stay 0).
    pub cap_hits: u32,
    /// Standard error of the returned mean, per channel (0 when paths < 2).
    pub std_error: [f32; 3],
}

/// Error details from validation and from the JSON loader.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct LayeredError {
    /// A `LayeredStatus`.
    pub status: u32,
    /// Index of the offending layer, or -1 for the material itself.
    pub layer: i32,
    /// Name of the offending field (static string), or NULL.
    pub field: *const c_char,
    /// JSON loader: 1-based line and column of the error, or 0.
    pub line: u32,
    pub column: u32,
    /// Human-readable message, NUL-terminated.
    pub message: [c_char; 256],
}

impl LayeredError {
    /// The message up to its NUL terminator, or None when the array holds no NUL (the library
    /// always writes one).
    pub fn message_cstr(&self) -> Option<&std::ffi::CStr> {
        // SAFETY: `c_char` is one byte, like `u8`; the slice covers exactly the array.
        let bytes: &[u8] =
            unsafe { std::slice::from_raw_parts(self.message.as_ptr().cast(), self.message.len()) };
        std::ffi::CStr::from_bytes_until_nul(bytes).ok()
    }

    /// The message as text: the bytes before the first NUL (all of them without one), invalid
    /// UTF-8 replaced. The one reader of `message` for Rust callers (CLI, tools, tests).
    pub fn message_text(&self) -> String {
        let bytes: Vec<u8> = self
            .message
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

impl Default for LayeredError {
    fn default() -> Self {
        Self {
            status: 0,
            layer: -1,
            field: std::ptr::null(),
            line: 0,
            column: 0,
            message: [0; 256],
        }
    }
}

impl LayeredLayer {
    /// Defaults: a null interface with IOR 1.5, roughness 0.1, unit albedo, unit medium
    /// (Henyey-Greenstein, g = 0; an SGGX matrix S = identity).
    pub const fn default_layer() -> Self {
        Self {
            kind: LayeredLayerKind::Null as u32,
            ior: LayeredParam::constant(1.5),
            eta: LayeredParam::rgb([0.2, 0.92, 1.1]),
            k: LayeredParam::rgb([3.91, 2.45, 2.14]),
            alpha_u: LayeredParam::constant(0.1),
            alpha_v: LayeredParam::constant(0.1),
            albedo: LayeredParam::constant(1.0),
            normal_map: LAYERED_NO_TEXTURE,
            thickness: LayeredParam::constant(1.0),
            sigma_t: LayeredParam::constant(1.0),
            g: LayeredParam::constant(0.0),
            multiple_scattering: 0,
            coverage: LayeredParam::constant(1.0),
            film_thickness: LayeredParam::constant(0.0),
            film_ior: LayeredParam::constant(1.5),
            phase: LayeredPhase::HenyeyGreenstein as u32,
            sggx_diag: LayeredParam::constant(1.0),
            sggx_offdiag: LayeredParam::constant(0.0),
        }
    }
}

impl LayeredMaterial {
    /// The defaults `layered_material_init()` writes: no layers, exterior IOR 1, ours.
    pub fn new() -> Self {
        Self {
            struct_size: std::mem::size_of::<Self>() as u32,
            num_layers: 0,
            exterior_ior: 1.0,
            estimator: LayeredEstimator::Unidirectional as u32,
            flags: 0,
            texture_fn: None,
            texture_user: std::ptr::null_mut(),
            layers: [LayeredLayer::default_layer(); LAYERED_MAX_LAYERS],
        }
    }

    /// Appends a layer; returns false when the stack is full.
    pub fn push(&mut self, layer: LayeredLayer) -> bool {
        let n = self.num_layers as usize;
        if n >= LAYERED_MAX_LAYERS {
            return false;
        }
        self.layers[n] = layer;
        self.num_layers += 1;
        true
    }
}

impl Default for LayeredMaterial {
    fn default() -> Self {
        Self::new()
    }
}

/// Convenience constructors used by the JSON loader, the tests and the benchmarks.
impl LayeredLayer {
    pub fn dielectric(ior: f32, alpha: f32) -> Self {
        Self {
            kind: LayeredLayerKind::Dielectric as u32,
            ior: LayeredParam::constant(ior),
            alpha_u: LayeredParam::constant(alpha),
            alpha_v: LayeredParam::constant(alpha),
            ..Self::default_layer()
        }
    }
    pub fn conductor(eta: [f32; 3], k: [f32; 3], alpha: f32) -> Self {
        Self {
            kind: LayeredLayerKind::Conductor as u32,
            eta: LayeredParam::rgb(eta),
            k: LayeredParam::rgb(k),
            alpha_u: LayeredParam::constant(alpha),
            alpha_v: LayeredParam::constant(alpha),
            ..Self::default_layer()
        }
    }
    pub fn diffuse(albedo: [f32; 3]) -> Self {
        Self {
            kind: LayeredLayerKind::Diffuse as u32,
            albedo: LayeredParam::rgb(albedo),
            ..Self::default_layer()
        }
    }
    pub fn null() -> Self {
        Self::default_layer()
    }
    pub fn medium(thickness: f32, sigma_t: [f32; 3], albedo: [f32; 3], g: f32) -> Self {
        Self {
            kind: LayeredLayerKind::Medium as u32,
            thickness: LayeredParam::constant(thickness),
            sigma_t: LayeredParam::rgb(sigma_t),
            albedo: LayeredParam::rgb(albedo),
            g: LayeredParam::constant(g),
            ..Self::default_layer()
        }
    }
    /// A medium with the SGGX phase function of `s = [Sxx, Syy, Szz, Sxy, Sxz, Syz]`.
    pub fn sggx_medium(thickness: f32, sigma_t: [f32; 3], albedo: [f32; 3], s: [f32; 6]) -> Self {
        Self {
            phase: LayeredPhase::Sggx as u32,
            sggx_diag: LayeredParam::rgb([s[0], s[1], s[2]]),
            sggx_offdiag: LayeredParam::rgb([s[3], s[4], s[5]]),
            ..Self::medium(thickness, sigma_t, albedo, 0.0)
        }
    }
}
