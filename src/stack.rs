//! The stack as resolved at one shading point: textures called once per parameter, normal maps
//! turned into micro-frames, and the exact reductions applied (null interfaces and
//! index-matched dielectrics merge the gaps around them, empty media are dropped, an SGGX
//! medium whose matrix is a multiple of the identity becomes Henyey-Greenstein with g = 0,
//! nothing below the first opaque interface is kept).
//!
//! Optical depths are per unit depth travelled (`tau / |cos|` is the optical depth along a
//! direction); with SGGX slabs they depend on the direction, so every query takes it. Gaps
//! without SGGX slabs answer from the precomputed `Gap::tau`.
//!
//! Indexing: interfaces `0..n` top first; gap `g` lies above interface `g` (gap 0 is the
//! exterior above the stack, gap `n` the exterior below it). Media live in gaps.

use std::sync::atomic::{AtomicU32, Ordering};

use arrayvec::ArrayVec;
use glam::Vec3;

use crate::coverage::Cover;
use crate::descriptor::*;
use crate::frame::Frame;
use crate::interface::{Interface, Kind};
use crate::medium::{Phase, Slab};
use crate::microfacet::Ggx;
use crate::sggx::Sggx;
use crate::status::LayeredStatus;
use crate::thin_film::Film;
use crate::validate::{self, Range, Valid, MIN_ALPHA};
use crate::Rgb;

pub const MAX: usize = LAYERED_MAX_LAYERS;

/// A gap between two interfaces: slabs `first..first + count`, total `thickness`, and its
/// optical depth `tau` (sigma_t times thickness, summed over slabs; for SGGX slabs with the
/// largest extinction, an upper bound: use `Stack::optical_depth` for a direction).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gap {
    pub first: u8,
    pub count: u8,
    pub thickness: f32,
    pub tau: Rgb,
    /// Whether some slab's extinction depends on the direction (SGGX).
    pub anisotropic: bool,
    /// Optical depth (channel mean) of the gap's scattering slabs: the estimators' measure of
    /// how much the gap scatters, asked per vertex, so kept with the gap.
    pub scattering_depth: f32,
}

/// An `f32` derived from the stack, computed on first use. Atomic, since the batch calls share
/// one resolved stack between threads (two threads may both compute it: the same value).
#[derive(Debug)]
struct Lazy(AtomicU32);

/// `Lazy`'s "not computed yet": a NaN no computation stores.
const NOT_YET: u32 = u32::MAX;

impl Default for Lazy {
    fn default() -> Self {
        Lazy(AtomicU32::new(NOT_YET))
    }
}

impl Clone for Lazy {
    fn clone(&self) -> Self {
        Lazy(AtomicU32::new(self.0.load(Ordering::Relaxed)))
    }
}

impl Lazy {
    fn get_or(&self, compute: impl FnOnce() -> f32) -> f32 {
        let bits = self.0.load(Ordering::Relaxed);
        if bits != NOT_YET {
            return f32::from_bits(bits);
        }
        let v = compute();
        self.0.store(v.to_bits(), Ordering::Relaxed);
        v
    }
}

#[derive(Clone, Debug)]
pub struct Stack {
    pub interfaces: ArrayVec<Interface, MAX>,
    pub gaps: ArrayVec<Gap, { MAX + 1 }>,
    pub slabs: ArrayVec<Slab, MAX>,
    pub exterior_ior: f32,
    /// Whether a single-interface stack may be evaluated in closed form (an exact reduction).
    pub closed_form: bool,
    pub estimator: LayeredEstimator,
    /// `LAYERED_FLAG_TWO_SIDED`: an opaque stack sees light from below as if it came from above.
    pub two_sided: bool,
    /// `entry_albedo`'s value, computed on first use: only sampling and densities ask for it,
    /// so an eval call never pays for it.
    entry: Lazy,
    /// The material's partial coverages at this point (empty: the stack is the whole BSDF;
    /// otherwise it is the variant with every partial layer present, see `coverage.rs`).
    pub cover: Cover,
    /// The shading point the stack was resolved at (for the coverage variants).
    pub point: LayeredShadingPoint,
}

impl Stack {
    /// Number of interfaces.
    #[inline]
    pub fn n(&self) -> usize {
        self.interfaces.len()
    }

    /// Whether light can leave through the bottom (no opaque base).
    #[inline]
    pub fn transmissive(&self) -> bool {
        self.interfaces.last().is_none_or(|i| !i.is_opaque())
    }

    #[inline]
    pub fn slabs_of(&self, g: usize) -> &[Slab] {
        let gap = &self.gaps[g];
        &self.slabs[gap.first as usize..(gap.first + gap.count) as usize]
    }

    /// Transmittance through all of gap `g` along `dir`.
    #[inline]
    pub fn gap_transmittance(&self, g: usize, dir: Vec3) -> Rgb {
        let gap = &self.gaps[g];
        if gap.anisotropic {
            return self.anisotropic_gap_transmittance(g, dir);
        }
        let tau = gap.tau;
        if tau == Rgb::ZERO {
            Rgb::ONE
        } else {
            crate::medium::attenuation(tau / dir.z.abs())
        }
    }

    /// Seeds the interfaces' own random numbers (the multiple-scattering and normal-map
    /// walks, one stream per thread) from a call's seed, without touching the call's sampler.
    pub fn seed(&self, seed: u64) {
        crate::microfacet_ms::WalkRng::seed(crate::rng::mix64(seed ^ 0xA076_1D64_78BD_642F));
    }

    #[cold]
    #[inline(never)]
    fn anisotropic_gap_transmittance(&self, g: usize, dir: Vec3) -> Rgb {
        crate::medium::attenuation(self.anisotropic_depth(g, dir) / dir.z.abs())
    }

    /// Optical depth (per unit depth travelled) of all of gap `g` for light along `dir`.
    #[inline]
    pub fn optical_depth(&self, g: usize, dir: Vec3) -> Rgb {
        let gap = &self.gaps[g];
        if !gap.anisotropic {
            return gap.tau;
        }
        self.anisotropic_depth(g, dir)
    }

    // Out of line and cold: the isotropic fast path stays as small as it was before SGGX.
    #[cold]
    #[inline(never)]
    fn anisotropic_depth(&self, g: usize, dir: Vec3) -> Rgb {
        self.slabs_of(g)
            .iter()
            .fold(Rgb::ZERO, |t, s| t + s.sigma_t_along(dir) * s.thickness)
    }

    /// Optical depth (per unit depth travelled) of gap `g` between its top and depth `z`
    /// (inside slab `slab`) for light along `dir`.
    #[inline]
    pub fn optical_depth_to(&self, g: usize, slab: usize, z: f32, dir: Vec3) -> Rgb {
        if self.gaps[g].anisotropic {
            return self.anisotropic_depth_to(g, slab, z, dir);
        }
        let mut tau = Rgb::ZERO;
        let mut top = 0.0;
        for (i, s) in self.slabs_of(g).iter().enumerate() {
            if i == slab {
                return tau + s.sigma_t * (z - top);
            }
            tau += s.sigma_t * s.thickness;
            top += s.thickness;
        }
        tau
    }

    #[cold]
    #[inline(never)]
    fn anisotropic_depth_to(&self, g: usize, slab: usize, z: f32, dir: Vec3) -> Rgb {
        let mut tau = Rgb::ZERO;
        let mut top = 0.0;
        for (i, s) in self.slabs_of(g).iter().enumerate() {
            let sigma = s.sigma_t_along(dir);
            if i == slab {
                return tau + sigma * (z - top);
            }
            tau += sigma * s.thickness;
            top += s.thickness;
        }
        tau
    }

    /// A point at depth `z` inside slab `slab` of gap `g`, for transmittance queries along
    /// several directions (`transmittance_from`): without SGGX slabs the optical depth above
    /// it is computed once here.
    #[inline]
    pub fn depth_at(&self, g: usize, slab: usize, z: f32) -> DepthAt {
        let above = if self.gaps[g].anisotropic {
            Rgb::ZERO
        } else {
            self.optical_depth_to(g, slab, z, Vec3::Z)
        };
        DepthAt { g, slab, z, above }
    }

    /// Transmittance from the point `at` to the boundary of its gap that `dir` points to (up
    /// for `dir.z > 0`).
    #[inline]
    pub fn transmittance_from(&self, at: &DepthAt, dir: Vec3) -> Rgb {
        let above = if self.gaps[at.g].anisotropic {
            self.optical_depth_to(at.g, at.slab, at.z, dir)
        } else {
            at.above
        };
        let tau = if dir.z > 0.0 {
            above
        } else {
            self.optical_depth(at.g, dir) - above
        };
        crate::medium::attenuation(tau / dir.z.abs())
    }

    /// Transmittance from depth `z` (inside slab `slab`) of gap `g` to the boundary of the gap
    /// that `dir` points to.
    #[inline]
    pub fn transmittance_to_boundary(&self, g: usize, slab: usize, z: f32, dir: Vec3) -> Rgb {
        self.transmittance_from(&self.depth_at(g, slab, z), dir)
    }
}

/// A point inside a gap (see `Stack::depth_at`).
#[derive(Clone, Copy, Debug)]
pub struct DepthAt {
    pub g: usize,
    pub slab: usize,
    pub z: f32,
    /// Optical depth above the point (gaps without SGGX slabs only).
    above: Rgb,
}

/// Context for texture lookups at one shading point.
pub(crate) struct Lookup<'a> {
    pub m: &'a LayeredMaterial,
    pub p: &'a LayeredShadingPoint,
}

impl Lookup<'_> {
    fn texel(&self, texture: i32, layer: usize) -> [f32; 4] {
        let mut out = [0.0f32; 4];
        if let Some(f) = self.m.texture_fn {
            let q = LayeredTextureQuery {
                texture,
                layer: layer as u32,
                uv: self.p.uv,
                position: self.p.position,
                normal: self.p.normal,
                tangent: self.p.tangent,
                primitive_id: self.p.primitive_id,
            };
            // SAFETY: the caller promised a valid callback; out has room for 4 floats.
            unsafe { f(self.m.texture_user, &q, out.as_mut_ptr()) };
        }
        out
    }

    /// Resolves an RGB parameter; texture values are clamped into `range`.
    fn rgb(&self, p: &LayeredParam, layer: usize, range: Range) -> Result<Rgb, LayeredStatus> {
        if p.texture == LAYERED_NO_TEXTURE {
            return Ok(Rgb::from_array(p.value));
        }
        let t = self.texel(p.texture, layer);
        if !t[..3].iter().all(|v| v.is_finite()) {
            return Err(LayeredStatus::TextureValue);
        }
        Ok(Rgb::new(
            range.clamp(t[0]),
            range.clamp(t[1]),
            range.clamp(t[2]),
        ))
    }

    pub(crate) fn scalar(
        &self,
        p: &LayeredParam,
        layer: usize,
        range: Range,
    ) -> Result<f32, LayeredStatus> {
        if p.texture == LAYERED_NO_TEXTURE {
            return Ok(p.value[0]);
        }
        let t = self.texel(p.texture, layer)[0];
        if !t.is_finite() {
            return Err(LayeredStatus::TextureValue);
        }
        Ok(range.clamp(t))
    }

    /// The micro-frame of a normal map: zero-length normals mean "unperturbed", and normals
    /// are tilted at most to z = 0.02 (about 88.9 degrees).
    fn frame(&self, normal_map: i32, layer: usize) -> Result<Option<Frame>, LayeredStatus> {
        if normal_map == LAYERED_NO_TEXTURE {
            return Ok(None);
        }
        let t = self.texel(normal_map, layer);
        let mut n = Vec3::new(t[0], t[1], t[2]);
        if !n.is_finite() {
            return Err(LayeredStatus::TextureValue);
        }
        // Huge texels would overflow the length: scale them first.
        if !n.length_squared().is_finite() {
            n /= n.abs().max_element();
        }
        if n.length_squared() < 1e-12 {
            return Ok(None);
        }
        n = n.normalize();
        if n.z < 0.02 && n.x == 0.0 && n.y == 0.0 {
            // Straight down: no tilt direction to keep; treat as unperturbed.
            return Ok(None);
        }
        if n.z < 0.02 {
            // Scaled before normalising: the square of a tilt component like 1e-30 underflows,
            // which left a zero tilt and a normal of length 0.02.
            let xy = Vec3::new(n.x, n.y, 0.0);
            let xy = (xy / xy.abs().max_element()).normalize() * (1.0f32 - 0.02 * 0.02).sqrt();
            n = Vec3::new(xy.x, xy.y, 0.02);
        }
        Ok((n.z < 1.0 - 1e-7).then(|| Frame::from_normal(n)))
    }

    /// The thin film of a dielectric or conductor layer, or None (zero thickness).
    fn film(&self, l: &LayeredLayer, i: usize) -> Result<Option<Film>, LayeredStatus> {
        let d = self.scalar(&l.film_thickness, i, validate::DENSITY_RANGE)?;
        if d == 0.0 {
            return Ok(None);
        }
        Ok(Some(Film {
            thickness_nm: d,
            ior: self.scalar(&l.film_ior, i, validate::IOR_RANGE)?,
        }))
    }

    /// GGX roughness, or None for an exactly smooth interface (both alphas 0). A single zero
    /// alpha of an anisotropic pair is raised to the minimum.
    fn ggx(&self, l: &LayeredLayer, i: usize) -> Result<Option<Ggx>, LayeredStatus> {
        let ax = self.scalar(&l.alpha_u, i, validate::ALPHA_RANGE)?;
        let ay = self.scalar(&l.alpha_v, i, validate::ALPHA_RANGE)?;
        if ax == 0.0 && ay == 0.0 {
            return Ok(None);
        }
        Ok(Some(Ggx::new(ax.max(MIN_ALPHA), ay.max(MIN_ALPHA))))
    }
}

/// Whether to apply the exact reductions (always, except to test and time them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduce {
    All,
    /// Keep null interfaces as pass-through interfaces, empty media as slabs and isotropic
    /// SGGX media as SGGX, and never use the single-interface closed form.
    Nothing,
}

/// What resolution did to a layer, for `layered describe`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Note {
    /// Layer `layer` is a null interface (or a dielectric index-matched to the layer above):
    /// the gaps around it were merged.
    Merged { layer: usize },
    /// Layer `layer` is a medium with zero thickness or zero sigma_t: removed.
    EmptyMedium { layer: usize },
    /// Layer `layer` is an SGGX medium whose matrix is a multiple of the identity: it is
    /// exactly the isotropic Henyey-Greenstein medium with g = 0, and evaluated as one.
    IsotropicSggx { layer: usize },
    /// Layers from `layer` on lie below an opaque interface: never reached, dropped.
    BelowOpaque { layer: usize },
    /// Layer `layer` became interface `index` with IOR `above` over `below`.
    Interface {
        layer: usize,
        index: usize,
        above: f32,
        below: f32,
        smooth: bool,
    },
    /// Layer `layer` became a slab of gap `gap`.
    Medium { layer: usize, gap: usize },
    /// Layer `layer` is left out: this variant is the part of the surface its coverage (or
    /// that of the interface above it) does not cover.
    Uncovered { layer: usize },
}

impl Stack {
    /// The albedo (channel mean) light sees once it has entered through the top interface, a
    /// crude estimate (see the function `entry_albedo`) for the sampler's choice at the top;
    /// computed on the first call and kept with the stack.
    pub fn entry_albedo(&self) -> f32 {
        self.entry.get_or(|| entry_albedo(self))
    }

    /// An empty stack to resolve into.
    pub fn new() -> Stack {
        Stack {
            interfaces: ArrayVec::new(),
            gaps: ArrayVec::new(),
            slabs: ArrayVec::new(),
            exterior_ior: 1.0,
            closed_form: true,
            estimator: LayeredEstimator::Unidirectional,
            two_sided: false,
            entry: Lazy::default(),
            cover: Cover::default(),
            point: LayeredShadingPoint::default(),
        }
    }
}

impl Default for Stack {
    fn default() -> Self {
        Self::new()
    }
}

/// Validates the descriptor and resolves it at `point`, with every exact reduction.
pub fn resolve(m: &LayeredMaterial, point: &LayeredShadingPoint) -> Result<Stack, LayeredStatus> {
    resolve_with(m, point, Reduce::All, &mut |_| {})
}

/// As `resolve`, but reporting what happened to each layer to `note`.
pub fn resolve_with(
    m: &LayeredMaterial,
    point: &LayeredShadingPoint,
    reduce: Reduce,
    note: &mut impl FnMut(Note),
) -> Result<Stack, LayeredStatus> {
    let mut s = Stack::new();
    resolve_into(m, point, reduce, note, &mut s)?;
    Ok(s)
}

/// Validates and resolves into `s` in place (the hot calls use this: a `Stack` is large, and
/// returning it by value costs a copy).
pub fn resolve_into(
    m: &LayeredMaterial,
    point: &LayeredShadingPoint,
    reduce: Reduce,
    note: &mut impl FnMut(Note),
    s: &mut Stack,
) -> Result<(), LayeredStatus> {
    resolve_valid_into(Valid::status(m)?, point, reduce, note, s)
}

/// As `resolve_into` for a material validated before (the batch calls check once per call).
/// Layers with coverage 0 are left out; layers with a partial coverage are kept, and the
/// coverages are kept in `s.cover` (with the point, to resolve the other variants from).
pub fn resolve_valid_into(
    m: Valid<'_>,
    point: &LayeredShadingPoint,
    reduce: Reduce,
    note: &mut impl FnMut(Note),
    s: &mut Stack,
) -> Result<(), LayeredStatus> {
    let cover = Cover::new(m.get(), point)?;
    resolve_variant(m, point, reduce, note, s, cover.absent)?;
    s.cover = cover;
    s.point = *point;
    Ok(())
}

/// As `resolve_valid_into`, leaving out exactly the layers whose bits are set in `absent` (a
/// coverage variant, see `coverage.rs`); `s.cover` is then empty.
pub fn resolve_variant(
    m: Valid<'_>,
    point: &LayeredShadingPoint,
    reduce: Reduce,
    note: &mut impl FnMut(Note),
    s: &mut Stack,
    absent: u64,
) -> Result<(), LayeredStatus> {
    let m = m.get();
    s.cover = Cover::default();
    let look = Lookup { m, p: point };
    s.interfaces.clear();
    s.gaps.clear();
    s.slabs.clear();
    s.exterior_ior = m.exterior_ior;
    s.closed_form = reduce == Reduce::All;
    s.estimator = LayeredEstimator::from_u32(m.estimator).ok_or(LayeredStatus::InvalidEstimator)?;
    s.two_sided = m.flags & LAYERED_FLAG_TWO_SIDED != 0;
    let mut gap = Gap::default();
    let mut eta = m.exterior_ior;
    let layers = &m.layers[..m.num_layers as usize];
    for (i, l) in layers.iter().enumerate() {
        if absent & (1 << i) != 0 {
            note(Note::Uncovered { layer: i });
            continue;
        }
        let kind = LayeredLayerKind::from_u32(l.kind).ok_or(LayeredStatus::InvalidKind)?;
        let null = Interface {
            kind: Kind::Dielectric,
            ggx: Ggx::new(1.0, 1.0),
            smooth: true,
            frame: None,
            eta_above: eta,
            eta_below: eta,
            ms: false,
            rng: Default::default(),
            film: None,
        };
        let interface = match kind {
            LayeredLayerKind::Null => {
                if reduce == Reduce::All {
                    note(Note::Merged { layer: i });
                    continue;
                }
                null
            }
            LayeredLayerKind::Medium => {
                let thickness = look.scalar(&l.thickness, i, validate::DENSITY_RANGE)?;
                let sigma_t = look.rgb(&l.sigma_t, i, validate::DENSITY_RANGE)?;
                let albedo = look.rgb(&l.albedo, i, validate::UNIT_RANGE)?;
                let phase = if validate::is_sggx(l) {
                    let d = look.rgb(&l.sggx_diag, i, validate::SGGX_DIAG_RANGE)?;
                    let o = look.rgb(&l.sggx_offdiag, i, validate::SGGX_OFFDIAG_RANGE)?;
                    let d = Sggx::new(&[d.x, d.y, d.z, o.x, o.y, o.z]);
                    Phase::Sggx(d)
                } else {
                    Phase::Hg(look.scalar(&l.g, i, validate::G_RANGE)?)
                };
                if reduce == Reduce::All && (thickness == 0.0 || sigma_t == Rgb::ZERO) {
                    note(Note::EmptyMedium { layer: i });
                    continue;
                }
                note(Note::Medium {
                    layer: i,
                    gap: s.gaps.len(),
                });
                let phase = match phase {
                    Phase::Sggx(d) if reduce == Reduce::All && d.is_isotropic() => {
                        note(Note::IsotropicSggx { layer: i });
                        Phase::Hg(0.0)
                    }
                    p => p,
                };
                let slab = Slab {
                    thickness,
                    sigma_t,
                    albedo,
                    phase,
                    scatters: albedo != Rgb::ZERO && sigma_t != Rgb::ZERO,
                };
                gap.anisotropic |= slab.is_anisotropic();
                s.slabs.push(slab);
                gap.count += 1;
                gap.thickness += thickness;
                gap.tau += sigma_t * thickness;
                if slab.scatters {
                    gap.scattering_depth += slab.sigma_t.element_sum() / 3.0 * slab.thickness;
                }
                continue;
            }
            LayeredLayerKind::Dielectric => {
                let ior = look.scalar(&l.ior, i, validate::IOR_RANGE)?;
                if (ior / eta - 1.0).abs() < 1e-6 {
                    // Index-matched: no reflection and no change of direction, i.e. null.
                    if reduce == Reduce::All {
                        note(Note::Merged { layer: i });
                        continue;
                    }
                    null
                } else {
                    let ggx = look.ggx(l, i)?;
                    let it = Interface {
                        kind: Kind::Dielectric,
                        ggx: ggx.unwrap_or(Ggx::new(1.0, 1.0)),
                        smooth: ggx.is_none(),
                        frame: look.frame(l.normal_map, i)?,
                        eta_above: eta,
                        eta_below: ior,
                        ms: l.multiple_scattering != 0,
                        rng: Default::default(),
                        film: look.film(l, i)?,
                    };
                    eta = ior;
                    it
                }
            }
            LayeredLayerKind::Conductor => {
                let ggx = look.ggx(l, i)?;
                Interface {
                    kind: Kind::Conductor {
                        eta: look.rgb(&l.eta, i, validate::IOR_RANGE)? / eta,
                        k: look.rgb(&l.k, i, validate::K_RANGE)? / eta,
                    },
                    ggx: ggx.unwrap_or(Ggx::new(1.0, 1.0)),
                    smooth: ggx.is_none(),
                    frame: look.frame(l.normal_map, i)?,
                    eta_above: eta,
                    eta_below: eta,
                    ms: l.multiple_scattering != 0,
                    rng: Default::default(),
                    film: look.film(l, i)?,
                }
            }
            LayeredLayerKind::Diffuse => Interface {
                kind: Kind::Diffuse {
                    albedo: look.rgb(&l.albedo, i, validate::UNIT_RANGE)?,
                },
                ggx: Ggx::new(1.0, 1.0),
                smooth: false,
                frame: look.frame(l.normal_map, i)?,
                eta_above: eta,
                eta_below: eta,
                ms: false,
                rng: Default::default(),
                film: None,
            },
        };
        note(Note::Interface {
            layer: i,
            index: s.interfaces.len(),
            above: interface.eta_above,
            below: interface.eta_below,
            smooth: interface.smooth,
        });
        let opaque = interface.is_opaque();
        s.interfaces.push(interface);
        s.gaps.push(gap);
        gap = Gap {
            first: s.slabs.len() as u8,
            ..Gap::default()
        };
        if opaque {
            if i + 1 < layers.len() {
                note(Note::BelowOpaque { layer: i + 1 });
            }
            break;
        }
    }
    // A stack that reduced to index-matched interfaces and absorbers is a pure delta
    // transmission; the walk handles it (sample returns -wi with the transmittance).
    s.gaps.push(gap);
    s.entry = Lazy::default();
    Ok(())
}

/// The channel mean of what light that entered through the top interface brings back out,
/// through the top or the bottom: the layers below combined bottom-up by the adding formulas
/// with their diffuse reflectances and transmittances (`Slab::diffuse_rt`,
/// `Interface::normal_rt`), then the top's internal reflection (`fresnel::diffuse_internal`)
/// sending light back down. A crude estimate for choosing how often `layered_sample` reflects
/// off the top (`interface::entry_reflection`); any value keeps the sample unbiased. 1 (F
/// alone) when the top is not a dielectric.
fn entry_albedo(s: &Stack) -> f32 {
    let n = s.n();
    let Some(top) = s.interfaces.first() else {
        return 1.0;
    };
    if !matches!(top.kind, Kind::Dielectric) {
        return 1.0;
    }
    // Light going back up and light leaving through the bottom, per unit entering from above.
    let add = |(r, t): (Rgb, Rgb), (up, down): (Rgb, Rgb)| {
        let d = (Rgb::ONE - r * up).max(Rgb::splat(1e-3));
        (r + t * t * up / d, t * down / d)
    };
    let mut acc = (Rgb::ZERO, Rgb::ONE);
    for j in (1..n).rev() {
        for slab in s.slabs_of(j + 1).iter().rev() {
            acc = add(slab.diffuse_rt(), acc);
        }
        acc = add(s.interfaces[j].normal_rt(), acc);
    }
    for slab in s.slabs_of(1).iter().rev() {
        acc = add(slab.diffuse_rt(), acc);
    }
    let (up, down) = acc;
    let r_in = Rgb::splat(crate::fresnel::diffuse_internal(
        top.eta_below / top.eta_above,
    ));
    let out = (down + up * (Rgb::ONE - r_in)) / (Rgb::ONE - r_in * up).max(Rgb::splat(1e-3));
    let a = out.element_sum() / 3.0;
    if a.is_finite() {
        a.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn albedo(json: &str) -> f32 {
        let m = crate::json::material_from_json(json.as_bytes(), None).unwrap();
        resolve(&m, &LayeredShadingPoint::default())
            .unwrap()
            .entry_albedo()
    }

    /// The estimate behind the sampler's choice at the top: 1 for what keeps all the light
    /// (a white base, a non-absorbing medium over it), 0 for a black base, falling with the
    /// absorption between, and 1 (F alone) under a top that is not a dielectric.
    #[test]
    fn entry_albedo_follows_what_the_layers_give_back() {
        let coat = r#"{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}"#;
        let over = |mid: &str, base: f32| {
            albedo(&format!(
                r#"{{"layers": [{coat}, {mid} {{"interface": "diffuse", "albedo": {base}}}]}}"#
            ))
        };
        assert!((over("", 1.0) - 1.0).abs() < 1e-3, "{}", over("", 1.0));
        assert_eq!(over("", 0.0), 0.0);
        let medium = |sigma: f32, a: f32| {
            format!(
                r#"{{"medium": {{"thickness": 1, "sigma_t": {sigma}, "albedo": {a}, "g": 0.3}}}},"#
            )
        };
        assert!((over(&medium(2.0, 1.0), 1.0) - 1.0).abs() < 1e-3);
        let mut last = 1.0;
        for sigma in [0.1, 0.5, 2.0] {
            let a = over(&medium(sigma, 0.0), 0.8);
            assert!(
                a < last && a > 0.0,
                "absorbing sigma {sigma}: {a} after {last}"
            );
            last = a;
        }
        // A half-absorbing dense medium over black: what it scatters back.
        let a = over(&medium(20.0, 0.5), 0.0);
        assert!(a > 0.02 && a < 0.3, "{a}");
        let metal = r#"{"layers": [{"interface": "conductor", "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.1], "alpha": 0.2}]}"#;
        assert_eq!(albedo(metal), 1.0);
    }
}
