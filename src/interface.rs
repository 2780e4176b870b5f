//! One interface of the stack: rough dielectric, rough conductor or Lambertian diffuse, with an
//! optional normal-mapped micro-frame.
//!
//! Conventions (all directions in the stack frame, z up, pointing *away* from the interface):
//! light arrives from `a` and leaves along `b`. `eval` returns the projected BSDF
//! `fc(a -> b) = f(a -> b) |cos b|` with f the radiance BSDF of Walter et al. 2007 (the eta^2 of
//! the side of `b` in the transmission numerator), so a light-tracing step that samples `b`
//! given `a` has weight `fc / pdf`. A normal map on a rough or diffuse interface makes it the
//! two-facet microsurface of `normal_map.rs` (no black regions); on a smooth interface the
//! cosine is taken in the micro-frame, and a direction whose side differs between the stack
//! frame and the micro-frame is blocked (the BSDF is 0 there).

use glam::Vec3;
use std::f32::consts::PI;

use crate::frame::Frame;
use crate::fresnel;
use crate::microfacet::{reflect, refract, Ggx};
use crate::microfacet_ms::{self as ms, Facet, WalkRng};
use crate::normal_map::{self, Tilt};
use crate::thin_film::{self, Film};
use crate::Rgb;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Transmissive; IORs are `eta_above` / `eta_below`.
    Dielectric,
    /// Opaque; `eta`, `k` relative to the IOR above.
    Conductor { eta: Rgb, k: Rgb },
    /// Opaque Lambertian.
    Diffuse { albedo: Rgb },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    pub kind: Kind,
    pub ggx: Ggx,
    /// Exactly smooth (alpha = 0): the BSDF is a sum of delta lobes; `eval` and `pdf` return
    /// 0 (the non-delta part) and sampling is deterministic up to the Fresnel choice. A null
    /// interface is a smooth dielectric between equal IORs (no reflection, no refraction).
    pub smooth: bool,
    pub frame: Option<Frame>,
    pub eta_above: f32,
    pub eta_below: f32,
    /// Multiple scattering on the microsurface (rough dielectrics and conductors only; see
    /// `microfacet_ms.rs`): `eval` adds an unbiased estimate of scattering orders 2 and up, and
    /// `sample` draws from a mixture of the single-scattering sampler and a cosine lobe with
    /// the exact density `pdf`, weighted by that estimate.
    pub ms: bool,
    /// Random numbers of the multiple-scattering and normal-map walks (per thread, seeded by
    /// `Stack::seed`).
    pub rng: WalkRng,
    /// A thin film on the upper side (dielectrics and conductors): its interference replaces
    /// the Fresnel reflectance (RGB; see `thin_film.rs`).
    pub film: Option<Film>,
}

/// A sampled direction: `weight = fc / pdf`. Delta lobes have `pdf = inf` and `weight` the
/// lobe's energy over its selection probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scatter {
    pub dir: Vec3,
    pub weight: Rgb,
    pub pdf: f32,
}

impl Scatter {
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.pdf == f32::INFINITY
    }
}

/// One step of the next-event chain: `dir` is the sampled direction on the far side,
/// `ratio = fc(dir -> u) / pdf` the reverse projected BSDF over the density, `pdf` the density
/// (infinite for a smooth interface).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainStep {
    pub dir: Vec3,
    pub ratio: Rgb,
    pub pdf: f32,
}

/// The Lambertian BSDF (light arriving from `a`, leaving along `b`, both in its frame).
#[inline]
fn lambertian_f(albedo: Rgb, a: Vec3, b: Vec3) -> Rgb {
    if a.z <= 0.0 || b.z <= 0.0 {
        Rgb::ZERO
    } else {
        albedo / PI
    }
}

/// The Lambertian sampler's density (cosine-weighted) of `b` given `a`.
#[inline]
fn lambertian_pdf(a: Vec3, b: Vec3) -> f32 {
    if a.z <= 0.0 || b.z <= 0.0 {
        0.0
    } else {
        b.z / PI
    }
}

/// The Lambertian sampler: a cosine-weighted direction, its weight (the albedo) and density.
#[inline]
fn lambertian_sample(albedo: Rgb, a: Vec3, u: [f32; 3]) -> Option<(Vec3, Rgb, f32)> {
    if a.z <= 0.0 {
        return None;
    }
    let b = cosine_hemisphere([u[0], u[1]]);
    Some((b, albedo, b.z / PI))
}

#[inline]
fn same_side(w: Vec3, l: Vec3) -> bool {
    w.z * l.z > 0.0
}

impl Interface {
    pub fn is_opaque(&self) -> bool {
        !matches!(self.kind, Kind::Dielectric)
    }

    /// The albedo of a Lambertian interface without a normal map: its micro-frame is the
    /// stack frame and it has no multiple scattering, so `eval`, `pdf` and `sample` go
    /// straight to the Lambertian closed forms (`lambertian_f` and its kin), without the frame
    /// and microfacet dispatch (a walk over a Lambertian base evaluates it at every vertex,
    /// and the default estimator once per exit sample).
    #[inline]
    pub fn plain_lambertian(&self) -> Option<Rgb> {
        match self.kind {
            Kind::Diffuse { albedo } if self.frame.is_none() => Some(albedo),
            _ => None,
        }
    }

    #[inline]
    fn local(&self, w: Vec3) -> Vec3 {
        match &self.frame {
            Some(f) => f.to_local(w),
            None => w,
        }
    }

    #[inline]
    fn world(&self, w: Vec3) -> Vec3 {
        match &self.frame {
            Some(f) => f.from_local(w),
            None => w,
        }
    }

    /// IORs on the side of `w` and on the other side (local frame).
    #[inline]
    fn etas(&self, w: Vec3) -> (f32, f32) {
        if w.z > 0.0 {
            (self.eta_above, self.eta_below)
        } else {
            (self.eta_below, self.eta_above)
        }
    }

    /// Both directions in the micro-frame, or None when a side differs between the frames.
    #[inline]
    fn local_pair(&self, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
        let (la, lb) = (self.local(a), self.local(b));
        (same_side(a, la) && same_side(b, lb)).then_some((la, lb))
    }

    /// Dielectric reflectance at a facet for light on the side `above` at `cos` (> 0) to the
    /// facet: per channel with a thin film.
    #[inline]
    fn fresnel_d(&self, cos: f32, above: bool) -> Rgb {
        match &self.film {
            Some(f) => thin_film::dielectric(f, cos, above, self.eta_above, self.eta_below),
            None => {
                let eta = if above {
                    self.eta_below / self.eta_above
                } else {
                    self.eta_above / self.eta_below
                };
                Rgb::splat(fresnel::dielectric(cos, eta))
            }
        }
    }

    /// Conductor reflectance at a facet (`eta`, `k` relative to the IOR above).
    #[inline]
    fn fresnel_c(&self, cos: f32, eta: Rgb, k: Rgb) -> Rgb {
        match &self.film {
            Some(f) => thin_film::conductor(f, cos, self.eta_above, eta, k),
            None => fresnel::conductor(cos, eta, k),
        }
    }

    /// Reflectance and transmittance at normal incidence (the same from either side; a diffuse
    /// interface: its albedo), ignoring roughness and films: a crude estimate for choosing
    /// strategies (`Stack::entry_albedo`).
    pub fn normal_rt(&self) -> (Rgb, Rgb) {
        match self.kind {
            Kind::Dielectric => {
                let r = fresnel::dielectric(1.0, self.eta_below / self.eta_above);
                (Rgb::splat(r), Rgb::splat(1.0 - r))
            }
            Kind::Conductor { eta, k } => (fresnel::conductor(1.0, eta, k), Rgb::ZERO),
            Kind::Diffuse { albedo } => (albedo, Rgb::ZERO),
        }
    }

    /// Projected BSDF fc(a -> b) = f(a -> b) |cos b| (non-delta part). With multiple
    /// scattering this is an unbiased estimate (each call draws a fresh walk).
    pub fn eval(&self, a: Vec3, b: Vec3) -> Rgb {
        if let Some(albedo) = self.plain_lambertian() {
            return lambertian_f(albedo, a, b) * b.z.abs();
        }
        if self.smooth {
            return Rgb::ZERO;
        }
        if let Some(t) = self.tilt() {
            return t.eval(a, b, &OnP(self));
        }
        let Some((a, b)) = self.local_pair(a, b) else {
            return Rgb::ZERO;
        };
        self.eval_local(a, b)
    }

    /// Whether `eval` is a stochastic estimate rather than a closed form (multiple
    /// scattering, or the walk of a normal map).
    #[inline]
    pub fn stochastic(&self) -> bool {
        !self.smooth && (self.ms || self.frame.is_some())
    }

    /// The microfacet of the multiple-scattering walk (rough dielectrics and conductors).
    fn facet(&self) -> Option<Facet> {
        match self.kind {
            _ if !self.ms || self.smooth => None,
            Kind::Dielectric => Some(Facet::Dielectric {
                eta_above: self.eta_above,
                eta_below: self.eta_below,
                film: self.film,
            }),
            Kind::Conductor { eta, k } => Some(Facet::Conductor {
                eta,
                k,
                eta_above: self.eta_above,
                film: self.film,
            }),
            Kind::Diffuse { .. } => None,
        }
    }

    /// `eval` in the micro-frame.
    fn eval_local(&self, a: Vec3, b: Vec3) -> Rgb {
        let single = self.eval_single(a, b);
        match self.facet() {
            Some(facet) => single + facet.multiple(&self.ggx, a, b, &self.rng),
            None => single,
        }
    }

    /// Single scattering (the whole BSDF without multiple scattering), micro-frame.
    fn eval_single(&self, a: Vec3, b: Vec3) -> Rgb {
        let f = match self.kind {
            Kind::Dielectric => self.dielectric_f(a, b),
            Kind::Conductor { eta, k } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    return Rgb::ZERO;
                }
                let h = (a + b).normalize();
                let g = self.ggx.d(h) * self.ggx.g2(a, b) / (4.0 * a.z * b.z);
                self.fresnel_c(a.dot(h), eta, k) * g
            }
            Kind::Diffuse { albedo } => lambertian_f(albedo, a, b),
        };
        f * b.z.abs()
    }

    fn dielectric_f(&self, a: Vec3, b: Vec3) -> Rgb {
        let (eta_a, eta_b) = self.etas(a);
        let (az, bz) = (a.z.abs(), b.z.abs());
        if az == 0.0 || bz == 0.0 {
            return Rgb::ZERO;
        }
        if a.z * b.z > 0.0 {
            let mut h = (a + b).normalize();
            if h.z < 0.0 {
                h = -h;
            }
            let (ah, bh) = (a.dot(h), b.dot(h));
            if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
                return Rgb::ZERO;
            }
            let f = self.fresnel_d(ah.abs(), a.z > 0.0);
            f * (self.ggx.d(h) * self.ggx.g2(a, b) / (4.0 * az * bz))
        } else {
            let Some(h) = transmission_half(a, b, eta_a, eta_b) else {
                return Rgb::ZERO;
            };
            let (ah, bh) = (a.dot(h), b.dot(h));
            if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
                return Rgb::ZERO;
            }
            let denom = eta_a * ah + eta_b * bh;
            let f = self.fresnel_d(ah.abs(), a.z > 0.0);
            // With multiple scattering, the masking of the walk's own single scattering.
            let g = if self.ms {
                Facet::single_masking(&self.ggx, a, b)
            } else {
                self.ggx.g2(a, b)
            };
            (Rgb::ONE - f)
                * (eta_b * eta_b * self.ggx.d(h) * g * (ah * bh).abs() / (az * bz * denom * denom))
        }
    }

    /// Density of `sample(a, .)` producing `b` (solid angle; non-delta part).
    pub fn pdf(&self, a: Vec3, b: Vec3) -> f32 {
        if self.plain_lambertian().is_some() {
            return lambertian_pdf(a, b);
        }
        if self.smooth {
            return 0.0;
        }
        if let Some(t) = self.tilt() {
            let once = t.combine(a, b, |x, y| self.pdf_local(x, y));
            return (1.0 - DEFENSIVE) * once + DEFENSIVE * self.uniform_pdf(a, b);
        }
        let Some((a, b)) = self.local_pair(a, b) else {
            return 0.0;
        };
        self.pdf_local(a, b)
    }

    /// `pdf` in the micro-frame: with multiple scattering, the mixture of the single-scattering
    /// sampler and the cosine lobe.
    fn pdf_local(&self, a: Vec3, b: Vec3) -> f32 {
        let single = self.pdf_single(a, b);
        if self.facet().is_none() {
            return single;
        }
        let m = ms::lobe_share(&self.ggx, a);
        (1.0 - m) * single + m * self.lobe_pdf(a, b)
    }

    /// The multiple-scattering lobe's glossy half: the single-scattering sampler of a rougher
    /// surface (light that scattered several times spreads wider than once).
    fn wide(&self) -> Interface {
        let r = |a: f32| (2.0 * a + 0.05).min(1.0);
        Interface {
            ggx: Ggx::new(r(self.ggx.ax), r(self.ggx.ay)),
            ms: false,
            ..*self
        }
    }

    /// Density of the multiple-scattering lobe of the mixture (micro-frame): the wider glossy
    /// sampler and a uniform hemisphere (whose support is every direction: multiply scattered
    /// light keeps its projected BSDF up to grazing angles, where a cosine lobe would vanish),
    /// half and half.
    fn lobe_pdf(&self, a: Vec3, b: Vec3) -> f32 {
        let cos = if b.z == 0.0 { 0.0 } else { 0.5 / PI };
        let diffuse = match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(a);
                let r = ms::lobe_reflect(a, eta_b / eta_a);
                if a.z * b.z > 0.0 {
                    r * cos
                } else {
                    (1.0 - r) * cos
                }
            }
            _ if a.z > 0.0 && b.z > 0.0 => cos,
            _ => 0.0,
        };
        0.5 * (diffuse + self.wide().pdf_single(a, b))
    }

    /// Samples the multiple-scattering lobe (micro-frame); `u[2]` picks the side of a dielectric.
    fn lobe_sample(&self, a: Vec3, u: [f32; 3]) -> Option<Vec3> {
        if self.rng.uniform() < 0.5 {
            return self.wide().sample_single(a, u).map(|s| s.0);
        }
        let d = uniform_hemisphere([u[0], u[1]]);
        let up = match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(a);
                (u[2] < ms::lobe_reflect(a, eta_b / eta_a)) == (a.z > 0.0)
            }
            _ => true,
        };
        Some(if up { d } else { -d })
    }

    /// Density of the single-scattering sampler (micro-frame).
    fn pdf_single(&self, a: Vec3, b: Vec3) -> f32 {
        match self.kind {
            Kind::Dielectric => {
                if a.z * b.z > 0.0 {
                    let mut h = (a + b).normalize();
                    if h.z < 0.0 {
                        h = -h;
                    }
                    let ah = a.dot(h);
                    if ah * a.z <= 0.0 || b.dot(h) * b.z <= 0.0 {
                        return 0.0;
                    }
                    let f = mean(self.fresnel_d(ah.abs(), a.z > 0.0));
                    self.ggx.d_visible(a, h) / (4.0 * ah.abs()) * f
                } else {
                    let Some((p, f)) = self.transmission_pdf_local(a, b) else {
                        return 0.0;
                    };
                    p * (1.0 - f)
                }
            }
            Kind::Conductor { .. } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    return 0.0;
                }
                let h = (a + b).normalize();
                self.ggx.d_visible(a, h) / (4.0 * a.dot(h))
            }
            Kind::Diffuse { .. } => lambertian_pdf(a, b),
        }
    }

    /// (density of the refracted direction `b` given a visible normal sampled from `a`,
    /// Fresnel reflectance at that normal (the mean over channels with a film: the sampler's
    /// probability of reflecting)), local frame.
    fn transmission_pdf_local(&self, a: Vec3, b: Vec3) -> Option<(f32, f32)> {
        let (eta_a, eta_b) = self.etas(a);
        let h = transmission_half(a, b, eta_a, eta_b)?;
        let (ah, bh) = (a.dot(h), b.dot(h));
        if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
            return None;
        }
        let denom = eta_a * ah + eta_b * bh;
        let jac = eta_b * eta_b * bh.abs() / (denom * denom);
        Some((
            self.ggx.d_visible(a, h) * jac,
            mean(self.fresnel_d(ah.abs(), a.z > 0.0)),
        ))
    }

    /// Samples `b` given light arriving from `a` (`u`: three uniforms). `weight` is exact in
    /// expectation; `pdf` equals `pdf(a, b)`. With multiple scattering the direction comes from
    /// the microsurface walk itself (weight: its throughput, 1 for a dielectric) and `pdf` is
    /// then the density of `sample_exact`, a stand-in for the walk's density that is fine for
    /// MIS weights; a caller that divides `eval` by `pdf` must use `sample_exact`.
    pub fn sample(&self, a: Vec3, u: [f32; 3]) -> Option<Scatter> {
        self.sample_with(a, u, false, BY_FRESNEL)
    }

    /// As `sample`, but `pdf` is always the exact density of the sampled direction and
    /// `weight = eval / pdf` (with multiple scattering: the mixture of the single-scattering
    /// sampler and a wider lobe, weighted by the walk's estimate of the BSDF).
    pub fn sample_exact(&self, a: Vec3, u: [f32; 3]) -> Option<Scatter> {
        self.sample_with(a, u, true, BY_FRESNEL)
    }

    /// As `sample`, for light entering a stack through this interface (its top) from outside,
    /// over layers whose albedo is estimated at `below` (`Stack::entry_albedo`): a plain
    /// dielectric reflects with probability `entry_reflection(F, below)` instead of F, the
    /// weights divided by that probability, so the sample stays unbiased whatever the
    /// estimate. Under a dark stack most of what a sample brings back is the top's own
    /// reflection, which F alone samples rarely (car paint's R: 4% of the samples, weight
    /// variance 18). Multiple scattering and normal maps keep their own samplers.
    pub fn sample_entry(&self, a: Vec3, u: [f32; 3], below: f32) -> Option<Scatter> {
        self.sample_with(a, u, false, below)
    }

    /// The normal map's two-facet microsurface (rough and diffuse interfaces; a smooth one
    /// keeps its micro-frame and blocks what falls behind it).
    #[inline]
    fn tilt(&self) -> Option<Tilt> {
        self.frame.filter(|_| !self.smooth).map(Tilt::new)
    }

    /// Density of the defensive uniform lobe of a normal map's exact sampler: the whole sphere
    /// for a dielectric, the upper hemisphere for an opaque interface.
    fn uniform_pdf(&self, a: Vec3, b: Vec3) -> f32 {
        if !self.is_opaque() {
            0.25 / PI
        } else if a.z > 0.0 && b.z > 0.0 {
            0.5 / PI
        } else {
            0.0
        }
    }

    /// Samples `uniform_pdf` (`u[2]` picks the side of a dielectric).
    fn uniform_dir(&self, a: Vec3, u: [f32; 3]) -> Vec3 {
        let d = uniform_hemisphere([u[0], u[1]]);
        let same = self.is_opaque() || u[2] < 0.5;
        if same == (a.z > 0.0) {
            d
        } else {
            -d
        }
    }

    /// `sample` or `sample_exact`, a plain dielectric choosing its reflection by
    /// `entry_reflection(F, below)` (`BY_FRESNEL`: by F; normal maps and multiple scattering
    /// keep their own walks).
    fn sample_with(&self, a: Vec3, u: [f32; 3], exact: bool, below: f32) -> Option<Scatter> {
        if let Some(albedo) = self.plain_lambertian() {
            let (dir, weight, pdf) = lambertian_sample(albedo, a, u)?;
            return (dir.z > 0.0 && pdf > 0.0).then_some(Scatter { dir, weight, pdf });
        }
        if let Some(t) = self.tilt() {
            // Exact: the single-scattering paths (closed-form density), weighted by the walk's
            // estimate of the BSDF; otherwise the walk itself.
            let (b, weight) = if exact {
                let b = if self.rng.uniform() < DEFENSIVE {
                    self.uniform_dir(a, u)
                } else {
                    t.sample_once(a, &mut || self.rng.uniform(), |la| {
                        self.sample_local(la, u, true, BY_FRESNEL)
                            .map(|(lb, w, _)| (lb, w))
                    })?
                    .0
                };
                (b, Rgb::ZERO)
            } else {
                t.sample(a, &OnP(self))?
            };
            let pdf = self.pdf(a, b);
            if b.z == 0.0 || !(pdf > 0.0) {
                return None;
            }
            let weight = if exact { self.eval(a, b) / pdf } else { weight };
            return Some(Scatter {
                dir: b,
                weight,
                pdf,
            });
        }
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        if self.smooth {
            return self.sample_smooth_over(la, u[2], false, below);
        }
        let (lb, weight, pdf) = self.sample_local(la, u, exact, below)?;
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) {
            return None;
        }
        Some(Scatter {
            dir: b,
            weight,
            pdf,
        })
    }

    /// The sampler in the micro-frame: direction, weight and the density `pdf_local`.
    fn sample_local(
        &self,
        la: Vec3,
        u: [f32; 3],
        exact: bool,
        below: f32,
    ) -> Option<(Vec3, Rgb, f32)> {
        match self.facet() {
            None => self.sample_single_over(la, u, below),
            Some(facet) if !exact => {
                let (lb, w) = facet.sample(&self.ggx, la, &self.rng)?;
                Some((lb, w, self.pdf_local(la, lb)))
            }
            Some(_) => {
                // The mixture: the lobe with probability m, else the single-scattering
                // sampler; the weight is the (estimated) BSDF over the mixture's density.
                let lb = if self.rng.uniform() < ms::lobe_share(&self.ggx, la) {
                    self.lobe_sample(la, u)?
                } else {
                    self.sample_single(la, u)?.0
                };
                let pdf = self.pdf_local(la, lb);
                Some((lb, self.eval_local(la, lb) / pdf, pdf))
            }
        }
    }

    /// The single-scattering sampler (micro-frame): direction, weight and density.
    fn sample_single(&self, la: Vec3, u: [f32; 3]) -> Option<(Vec3, Rgb, f32)> {
        self.sample_single_over(la, u, BY_FRESNEL)
    }

    /// `sample_single`, a dielectric choosing its reflection by `entry_reflection(F, below)`.
    fn sample_single_over(&self, la: Vec3, u: [f32; 3], below: f32) -> Option<(Vec3, Rgb, f32)> {
        Some(match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(la);
                let h = self.ggx.sample_visible(la, [u[0], u[1]]);
                let ah = la.dot(h);
                // Reflect with the channels' mean reflectance (a film makes it RGB).
                let fr = self.fresnel_d(ah.abs(), la.z > 0.0);
                let f = entry_reflection(mean(fr), below);
                // Shared by pdf and weight: Lambda(a) and the visible-normal density.
                let lam_a = self.ggx.lambda(la);
                let vis = ah.abs() * self.ggx.d(h) / ((1.0 + lam_a) * la.z.abs());
                let (lb, pdf, tint) = if u[2] < f {
                    let lb = reflect(la, h);
                    if lb.z * la.z <= 0.0 {
                        return None;
                    }
                    (lb, vis / (4.0 * ah.abs()) * f, fr / f)
                } else {
                    let (lb, jac) = refract_through(la, h, eta_a, eta_b)?;
                    (lb, vis * jac * (1.0 - f), (Rgb::ONE - fr) / (1.0 - f))
                };
                let g2_over_g1 = (1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb));
                (lb, tint * g2_over_g1, pdf)
            }
            Kind::Conductor { eta, k } => {
                if la.z <= 0.0 {
                    return None;
                }
                let h = self.ggx.sample_visible(la, [u[0], u[1]]);
                let lb = reflect(la, h);
                if lb.z <= 0.0 {
                    return None;
                }
                let ah = la.dot(h);
                let w = self.fresnel_c(ah, eta, k) * (self.ggx.g2(la, lb) / self.ggx.g1(la));
                (lb, w, self.ggx.d_visible(la, h) / (4.0 * ah))
            }
            Kind::Diffuse { albedo } => lambertian_sample(albedo, la, u)?,
        })
    }

    /// Samples a transmitted direction only (dielectrics): `weight = fc / pdf` where `pdf` is the
    /// density of this forced-transmission sampler (no 1 - F selection probability). With
    /// multiple scattering, as in `sample`: the walk (None when it reflects), and `pdf` the
    /// density of `sample_transmission_exact`.
    pub fn sample_transmission(&self, a: Vec3, u: [f32; 2]) -> Option<Scatter> {
        self.sample_t_with(a, u, false)
    }

    /// As `sample_transmission`, with the exact density (see `sample_exact`).
    pub fn sample_transmission_exact(&self, a: Vec3, u: [f32; 2]) -> Option<Scatter> {
        self.sample_t_with(a, u, true)
    }

    fn sample_t_with(&self, a: Vec3, u: [f32; 2], exact: bool) -> Option<Scatter> {
        if self.is_opaque() {
            return None;
        }
        if let Some(t) = self.tilt() {
            // As in `sample_with`; the walk counts only when it leaves on the other side.
            let (b, weight) = if exact {
                let b = if self.rng.uniform() < DEFENSIVE {
                    let d = uniform_hemisphere(u);
                    if a.z > 0.0 {
                        -d
                    } else {
                        d
                    }
                } else {
                    t.sample_once(a, &mut || self.rng.uniform(), |la| {
                        self.sample_t_local(la, u, true).map(|(lb, w, _)| (lb, w))
                    })?
                    .0
                };
                (b, Rgb::ZERO)
            } else {
                t.sample(a, &OnP(self))?
            };
            if b.z * a.z >= 0.0 {
                return None;
            }
            let pdf = self.pdf_transmission(a, b);
            if !(pdf > 0.0) {
                return None;
            }
            let weight = if exact { self.eval(a, b) / pdf } else { weight };
            return Some(Scatter {
                dir: b,
                weight,
                pdf,
            });
        }
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        if self.smooth {
            return self.sample_smooth(la, 1.0, true);
        }
        let (lb, weight, pdf) = self.sample_t_local(la, u, exact)?;
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) {
            return None;
        }
        Some(Scatter {
            dir: b,
            weight,
            pdf,
        })
    }

    /// The forced-transmission sampler in the micro-frame: direction, weight, `pdf_t_local`.
    fn sample_t_local(&self, la: Vec3, u: [f32; 2], exact: bool) -> Option<(Vec3, Rgb, f32)> {
        if let (Some(facet), false) = (self.facet(), exact) {
            let (lb, w) = facet.sample(&self.ggx, la, &self.rng)?;
            if lb.z * la.z >= 0.0 {
                return None;
            }
            return Some((lb, w, self.pdf_t_local(la, lb)));
        }
        Some(if self.facet().is_some() {
            // The transmitted halves of the mixture's two lobes, renormalised by `pdf_t_local`.
            let m = ms::lobe_share(&self.ggx, la);
            let lb = if self.rng.uniform() < m {
                let d = uniform_hemisphere(u);
                if la.z > 0.0 {
                    -d
                } else {
                    d
                }
            } else {
                let h = self.ggx.sample_visible(la, u);
                let (eta_a, eta_b) = self.etas(la);
                refract_through(la, h, eta_a, eta_b)?.0
            };
            let pdf = self.pdf_t_local(la, lb);
            (lb, self.eval_local(la, lb) / pdf, pdf)
        } else {
            let (eta_a, eta_b) = self.etas(la);
            let h = self.ggx.sample_visible(la, u);
            let ah = la.dot(h);
            let f = self.fresnel_d(ah.abs(), la.z > 0.0);
            let (lb, jac) = refract_through(la, h, eta_a, eta_b)?;
            let lam_a = self.ggx.lambda(la);
            let pdf = ah.abs() * self.ggx.d(h) / ((1.0 + lam_a) * la.z.abs()) * jac;
            let w = (Rgb::ONE - f) * ((1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb)));
            (lb, w, pdf)
        })
    }

    /// Density of `sample_transmission` in the micro-frame (`a`, `b` on opposite sides).
    fn pdf_t_local(&self, la: Vec3, lb: Vec3) -> f32 {
        if la.z * lb.z >= 0.0 {
            return 0.0;
        }
        let single = self.transmission_pdf_local(la, lb).map_or(0.0, |(p, _)| p);
        if self.facet().is_none() {
            return single;
        }
        let m = ms::lobe_share(&self.ggx, la);
        (1.0 - m) * single + m * 0.5 / PI
    }

    /// Samples a reflected direction only: `weight = fc / pdf` where `pdf` is the density of
    /// this forced-reflection sampler (a dielectric's weight carries F instead of choosing by
    /// it; opaque interfaces only reflect, so for them this is `sample`).
    ///
    /// With multiple scattering or a normal map's walk: the walk, kept when it reflects
    /// (weight: its throughput), and `pdf` is `pdf_reflection` = `pdf`, a stand-in density for
    /// MIS as in `sample`.
    pub fn sample_reflection(&self, a: Vec3, u: [f32; 2]) -> Option<Scatter> {
        if self.is_opaque() {
            return self.sample(a, [u[0], u[1], 0.0]);
        }
        if !self.smooth && (self.facet().is_some() || self.tilt().is_some()) {
            let s = self.sample(a, [u[0], u[1], self.rng.uniform()])?;
            return (s.dir.z * a.z > 0.0).then_some(s);
        }
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        let (lb, weight, pdf) = if self.smooth {
            let f = self.fresnel_d(la.z.abs(), la.z > 0.0);
            (Vec3::new(-la.x, -la.y, la.z), f, f32::INFINITY)
        } else {
            let h = self.ggx.sample_visible(la, u);
            let lb = reflect(la, h);
            if lb.z * la.z <= 0.0 {
                return None;
            }
            let f = self.fresnel_d(la.dot(h).abs(), la.z > 0.0);
            let lam_a = self.ggx.lambda(la);
            // The visible-normal density over the reflection Jacobian 4 |a.h|.
            let pdf = self.ggx.d(h) / (4.0 * (1.0 + lam_a) * la.z.abs());
            let g2_over_g1 = (1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb));
            (lb, f * g2_over_g1, pdf)
        };
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) || weight == Rgb::ZERO {
            return None;
        }
        Some(Scatter {
            dir: b,
            weight,
            pdf,
        })
    }

    /// Density of `sample_reflection(a, .)` producing `b` (0 for smooth interfaces).
    pub fn pdf_reflection(&self, a: Vec3, b: Vec3) -> f32 {
        if self.is_opaque() || self.smooth {
            return self.pdf(a, b);
        }
        if self.facet().is_some() || self.tilt().is_some() {
            return if a.z * b.z > 0.0 { self.pdf(a, b) } else { 0.0 };
        }
        match self.local_pair(a, b) {
            Some((la, lb)) if la.z * lb.z > 0.0 => {
                let mut h = (la + lb).normalize();
                if h.z < 0.0 {
                    h = -h;
                }
                let ah = la.dot(h);
                if ah * la.z <= 0.0 || lb.dot(h) * lb.z <= 0.0 {
                    return 0.0;
                }
                self.ggx.d_visible(la, h) / (4.0 * ah.abs())
            }
            _ => 0.0,
        }
    }

    /// The delta lobes (local `la`): reflection with probability F (`forced_t`: never, and the
    /// weight carries 1 - F instead).
    fn sample_smooth(&self, la: Vec3, u: f32, forced_t: bool) -> Option<Scatter> {
        self.sample_smooth_over(la, u, forced_t, BY_FRESNEL)
    }

    /// `sample_smooth`, a dielectric reflecting with probability `entry_reflection(F, below)`.
    fn sample_smooth_over(&self, la: Vec3, u: f32, forced_t: bool, below: f32) -> Option<Scatter> {
        let mirror = Vec3::new(-la.x, -la.y, la.z);
        let (lb, weight) = match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(la);
                let fr = self.fresnel_d(la.z.abs(), la.z > 0.0);
                let f = entry_reflection(mean(fr), below);
                if forced_t {
                    (refract(la, Vec3::Z, eta_b / eta_a)?, Rgb::ONE - fr)
                } else if u < f {
                    (mirror, fr / f)
                } else {
                    (
                        refract(la, Vec3::Z, eta_b / eta_a)?,
                        (Rgb::ONE - fr) / (1.0 - f),
                    )
                }
            }
            Kind::Conductor { eta, k } if la.z > 0.0 && !forced_t => {
                (mirror, self.fresnel_c(la.z, eta, k))
            }
            _ => return None,
        };
        let b = self.world(lb);
        (same_side(b, lb) && lb.z != 0.0).then_some(Scatter {
            dir: b,
            weight,
            pdf: f32::INFINITY,
        })
    }

    /// A step of the next-event chain: given the direction `u` light leaves along (pointing away
    /// on its side), samples where it came from on the other side by refracting `u`.
    pub fn chain_step(&self, u: Vec3, r: [f32; 2]) -> Option<ChainStep> {
        // A stochastic BSDF (normal map, multiple scattering) steps by the interface's own
        // walk. The exact sampler with the walk's estimate of the reverse value over the
        // single-scattering density was heavy-tailed wherever several scatterings carry light
        // that density misses: measured on the sweep's coat mapped at 30-85° tilt, 2-12x the
        // efficiency, and 1.3-3x on coats with multiple scattering. `pdf` stays the exact
        // sampler's density, the one the MIS weights compare.
        let s = if self.stochastic() {
            self.sample_transmission(u, r)?
        } else {
            self.sample_transmission_exact(u, r)?
        };
        if !s.is_delta() {
            // The reverse value from the sampler's weight fc(u -> b) / p by reciprocity,
            // f(b -> u) = f(u -> b) (eta_u / eta_b)^2 (an eval per link saved, and bounded
            // where the walk's weight is).
            let (eta_u, eta_b) = self.etas(u);
            let k = (eta_u / eta_b).powi(2) * u.z.abs() / s.dir.z.abs();
            return Some(ChainStep {
                dir: s.dir,
                ratio: s.weight * k,
                pdf: s.pdf,
            });
        }
        // Smooth: fc(b -> u) / p = (1 - F) (eta_u / eta_b)^2 |cos u| / |cos b| (micro-frame).
        let (lu, lb) = (self.local(u), self.local(s.dir));
        let (eta_u, eta_b) = self.etas(lu);
        let k = (eta_u / eta_b).powi(2) * lu.z.abs() / lb.z.abs();
        Some(ChainStep {
            dir: s.dir,
            ratio: s.weight * k,
            pdf: f32::INFINITY,
        })
    }

    /// Density of `sample_transmission(a, .)` producing `b` (0 for smooth interfaces).
    pub fn pdf_transmission(&self, a: Vec3, b: Vec3) -> f32 {
        if self.is_opaque() || self.smooth {
            return 0.0;
        }
        if let Some(t) = self.tilt() {
            if a.z * b.z >= 0.0 {
                return 0.0;
            }
            let once = t.combine(a, b, |x, y| self.pdf_t_local(x, y));
            return (1.0 - DEFENSIVE) * once + DEFENSIVE * 0.5 / PI;
        }
        match self.local_pair(a, b) {
            Some((la, lb)) if la.z * lb.z < 0.0 => self.pdf_t_local(la, lb),
            _ => 0.0,
        }
    }
}

/// The interface's BSDF on the facet `p` of its normal map's microsurface (tilted frame).
struct OnP<'a>(&'a Interface);

impl OnP<'_> {
    /// `sample_local` (the walk's sampler, or with `exact` the closed-form one) from the
    /// walks' own stream.
    fn sample(&self, x: Vec3, exact: bool) -> Option<(Vec3, Rgb, f32)> {
        let r = &self.0.rng;
        let u = [r.uniform(), r.uniform(), r.uniform()];
        if self.0.smooth {
            return None;
        }
        self.0.sample_local(x, u, exact, BY_FRESNEL)
    }
}

impl normal_map::Facet for OnP<'_> {
    fn fc(&self, x: Vec3, y: Vec3) -> Rgb {
        self.0.eval_local(x, y)
    }
    fn draw(&self, x: Vec3) -> Option<(Vec3, Rgb)> {
        self.sample(x, false).map(|(y, w, _)| (y, w))
    }
    fn draw_exact(&self, x: Vec3) -> Option<(Vec3, f32)> {
        self.sample(x, true).map(|(y, _, pdf)| (y, pdf))
    }
    fn pdf(&self, x: Vec3, y: Vec3) -> f32 {
        self.0.pdf_local(x, y)
    }
    fn uniform(&self) -> f32 {
        self.0.rng.uniform()
    }
}

/// Share of a normal map's exact sampler given to a uniform lobe: the single-scattering paths
/// miss directions that only several scatterings on the tilted facet reach (e.g. out of a
/// dielectric past total internal reflection), where the walk's BSDF is not 0.
const DEFENSIVE: f32 = 0.1;

/// Mean over the channels: the probability with which an RGB reflectance picks reflection.
#[inline]
fn mean(f: Rgb) -> f32 {
    (f.x + f.y + f.z) * (1.0 / 3.0)
}

/// Refracts `a` through the sampled microfacet `h` (IORs `eta_a` on `a`'s side, `eta_b`
/// beyond): the direction on the other side and the Jacobian |dh/db|, or None under total
/// internal reflection or when the result is back-facing (where eval is 0).
#[inline]
fn refract_through(a: Vec3, h: Vec3, eta_a: f32, eta_b: f32) -> Option<(Vec3, f32)> {
    let b = refract(a, h, eta_b / eta_a)?;
    let (ah, bh) = (a.dot(h), b.dot(h));
    if b.z * a.z >= 0.0 || ah * a.z <= 0.0 || bh * b.z <= 0.0 {
        return None;
    }
    let denom = eta_a * ah + eta_b * bh;
    Some((b, eta_b * eta_b * bh.abs() / (denom * denom)))
}

/// Generalised half vector of a refraction pair, in the upper hemisphere.
#[inline]
fn transmission_half(a: Vec3, b: Vec3, eta_a: f32, eta_b: f32) -> Option<Vec3> {
    let h = eta_a * a + eta_b * b;
    let len2 = h.length_squared();
    if !(len2 > 1e-12) {
        return None;
    }
    let h = h / len2.sqrt();
    Some(if h.z < 0.0 { -h } else { h })
}

/// Uniform direction in the upper hemisphere (density 1 / (2 pi)).
/// The albedo below for which `entry_reflection` is F itself: the plain samplers' choice.
const BY_FRESNEL: f32 = 1.0;

/// Share of `entry_reflection`'s choice kept proportional to F, so that what lies below is
/// sampled in at least this share of F's samples whatever the estimate says.
const ENTRY_DEFENSIVE: f32 = 0.1;

/// The probability with which light entering a stack reflects off its top, for the top's
/// Fresnel reflectance `f` (at the sampled microfacet) over layers whose albedo is estimated at
/// `below`: proportional to what each choice brings back, `f` against `(1 - f) below` (F itself
/// when `below` is 1), mixed with F by `ENTRY_DEFENSIVE`. The sample's weights and the MIS
/// density (`mis_density.rs`) use the same function.
pub fn entry_reflection(f: f32, below: f32) -> f32 {
    if !(below < 1.0) || !(f > 0.0) || f >= 1.0 {
        return f;
    }
    let share = f / (f + (1.0 - f) * below.max(0.0));
    (1.0 - ENTRY_DEFENSIVE) * share + ENTRY_DEFENSIVE * f
}

pub fn uniform_hemisphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Cosine-weighted direction in the upper hemisphere (concentric disk mapping).
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let (x, y) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
    let (r, phi) = if x == 0.0 && y == 0.0 {
        (0.0, 0.0)
    } else if x.abs() > y.abs() {
        (x, PI / 4.0 * (y / x))
    } else {
        (y, PI / 2.0 - PI / 4.0 * (x / y))
    };
    let (dx, dy) = (r * phi.cos(), r * phi.sin());
    Vec3::new(dx, dy, (1.0 - dx * dx - dy * dy).max(0.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Sampler;
    use crate::test_util::{check, seed, Mean};

    fn dir(theta: f32, phi: f32) -> Vec3 {
        let (t, p) = (theta.to_radians(), phi.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    fn make(kind: Kind, (ax, ay): (f32, f32), eta_above: f32, eta_below: f32) -> Interface {
        Interface {
            kind,
            ggx: Ggx::new(ax, ay),
            smooth: false,
            frame: None,
            eta_above,
            eta_below,
            ms: false,
            rng: WalkRng,
            film: None,
        }
    }

    fn glass() -> Interface {
        make(Kind::Dielectric, (0.3, 0.3), 1.0, 1.5)
    }

    fn water_aniso() -> Interface {
        make(Kind::Dielectric, (0.2, 0.45), 1.0, 1.33)
    }

    fn gold_aniso() -> Interface {
        let (eta, k) = (Rgb::new(0.2, 0.92, 1.1), Rgb::new(3.91, 2.45, 2.14));
        make(Kind::Conductor { eta, k }, (0.35, 0.15), 1.0, 1.0)
    }

    fn diffuse() -> Interface {
        make(
            Kind::Diffuse {
                albedo: Rgb::new(0.8, 0.5, 0.2),
            },
            (1.0, 1.0),
            1.0,
            1.0,
        )
    }

    /// (name, interface, light direction): dielectrics from either side (from below at 40
    /// degrees, near the critical angle, much of it is reflected), anisotropic at grazing
    /// incidence, a conductor and a Lambertian base.
    fn cases() -> Vec<(&'static str, Interface, Vec3)> {
        vec![
            ("glass from above", glass(), dir(40.0, 20.0)),
            ("glass from below", glass(), dir(140.0, -60.0)),
            (
                "anisotropic water, grazing",
                water_aniso(),
                dir(75.0, 120.0),
            ),
            ("anisotropic conductor", gold_aniso(), dir(60.0, 45.0)),
            ("diffuse", diffuse(), dir(30.0, 0.0)),
        ]
    }

    fn close(a: Rgb, b: Rgb, rel: f32) -> bool {
        (a - b).abs().max_element() <= rel * a.abs().max(b.abs()).max_element() + 1e-7
    }

    /// Every sample's weight is fc / pdf and its density `pdf(a, b)` (the samplers share their
    /// factors with eval and pdf, so only f32 rounding separates them: 1e-3 allowed), for
    /// `sample` and `sample_exact`.
    #[test]
    fn sample_weight_is_fc_over_pdf() {
        for (name, it, a) in cases() {
            let mut rng = Sampler::new(seed(300));
            let mut drawn = 0;
            for i in 0..4000 {
                let u = rng.next3();
                let s = if i % 2 == 0 {
                    it.sample(a, u)
                } else {
                    it.sample_exact(a, u)
                };
                let Some(s) = s else { continue };
                drawn += 1;
                assert!(!s.is_delta() && s.dir.is_normalized(), "{name}: {s:?}");
                let p = it.pdf(a, s.dir);
                assert!(
                    (s.pdf - p).abs() <= 1e-3 * p,
                    "{name}: pdf {} vs {p}",
                    s.pdf
                );
                let w = it.eval(a, s.dir) / p;
                assert!(
                    close(s.weight, w, 1e-3),
                    "{name}: weight {} vs {w}",
                    s.weight
                );
            }
            assert!(drawn > 3000, "{name}: {drawn} samples of 4000");
        }
    }

    /// The entry sampler (reflection chosen by `entry_reflection`) keeps weight x density =
    /// fc for every sample of a rough dielectric, whatever the albedo below, and a smooth one
    /// reflects in the chosen share of its samples with the Fresnel reflectance in
    /// expectation; an albedo of 1 is the plain sampler exactly.
    #[test]
    fn entry_sampler_weights_stay_exact() {
        for f in [0.0, 0.04, 0.3, 1.0] {
            assert_eq!(entry_reflection(f, 1.0).to_bits(), f32::to_bits(f));
            assert_eq!(entry_reflection(f, f32::NAN).to_bits(), f32::to_bits(f));
            for below in [0.0, 0.2, 0.9] {
                let q = entry_reflection(f, below);
                assert!((f..=1.0).contains(&q), "{f} {below}: {q}");
            }
        }
        let it = glass();
        let mut rng = Sampler::new(seed(301));
        for below in [0.0f32, 0.2, 0.7, 1.0] {
            for theta in [0.0f32, 45.0, 80.0] {
                let a = dir(theta, 20.0);
                let mut reflected = 0;
                for _ in 0..2000 {
                    let u = rng.next3();
                    let Some(s) = it.sample_entry(a, u, below) else {
                        continue;
                    };
                    reflected += (s.dir.z > 0.0) as u32;
                    let fc = it.eval(a, s.dir);
                    assert!(
                        close(s.weight * s.pdf, fc, 1e-3),
                        "below {below}, {theta} deg: weight x pdf {} vs fc {fc}",
                        s.weight * s.pdf
                    );
                    if below == 1.0 {
                        let plain = it.sample(a, u).unwrap();
                        assert_eq!((plain.dir, plain.weight), (s.dir, s.weight));
                    }
                }
                // Over a black stack the reflection is chosen far more often than F (< 0.4).
                if below == 0.0 {
                    assert!(
                        reflected > 1600,
                        "{theta} deg: {reflected} reflections of 2000"
                    );
                }
            }
        }
        let smooth = make(Kind::Dielectric, (1.0, 1.0), 1.0, 1.5);
        let smooth = Interface {
            smooth: true,
            ..smooth
        };
        let a = dir(40.0, 0.0);
        let f = f64::from(fresnel::dielectric(a.z, 1.5));
        let (n, mut hits, mut energy) = (300_000, 0u32, Mean::default());
        for _ in 0..n {
            let s = smooth.sample_entry(a, rng.next3(), 0.05).unwrap();
            let r = s.dir.z > 0.0;
            hits += r as u32;
            energy.add(if r { f64::from(s.weight.x) } else { 0.0 });
        }
        let q = f64::from(entry_reflection(f as f32, 0.05));
        let p = f64::from(hits) / f64::from(n);
        assert!(
            (p - q).abs() < 5.0 * (q * (1.0 - q) / f64::from(n)).sqrt(),
            "{p} vs {q}"
        );
        check("smooth entry reflectance", &energy, f, 0.0);
    }

    /// A chain step's ratio is fc(b -> u) / pdf (`chain_step` takes it from the sampler's
    /// weight by reciprocity when the BSDF has a closed form), with and without a thin film,
    /// from both sides.
    /// Through a stochastic interface (a normal map's walk, multiple scattering) the chain
    /// step is drawn by the interface's own walk: its ratio is fc(b -> u) / pdf in expectation.
    /// Against the exact sampler with an eval per step, for a weighted sum over the sampled
    /// directions (both estimate the integral of fc(b -> u) h(b)), 1% apart at most.
    #[test]
    fn stochastic_chain_step_is_reverse_fc_in_expectation() {
        let tilted = Interface {
            frame: Some(crate::frame::Frame::from_normal(
                Vec3::new(0.35, -0.2, 0.9).normalize(),
            )),
            ..glass()
        };
        let ms = Interface {
            ms: true,
            ..glass()
        };
        let h = |b: Vec3| 1.0 + 0.5 * b.x - 0.3 * b.y;
        for (name, it, u, n) in [
            (
                "mapped glass, leaving up",
                tilted,
                dir(50.0, 20.0),
                1_200_000,
            ),
            (
                "mapped glass, leaving down",
                tilted,
                dir(140.0, 200.0),
                1_200_000,
            ),
            (
                "multiple scattering, leaving up",
                ms,
                dir(20.0, 100.0),
                400_000,
            ),
        ] {
            crate::microfacet_ms::WalkRng::seed(crate::rng::mix64(seed(310)));
            let mut rng = Sampler::new(seed(311));
            let (mut walk, mut exact) = (Mean::default(), Mean::default());
            for _ in 0..n {
                let x = it.chain_step(u, rng.next2());
                walk.add(x.map_or(0.0, |s| f64::from(s.ratio.x * h(s.dir))));
                let y = it.sample_transmission_exact(u, rng.next2());
                let y = y.filter(|s| s.pdf.is_finite());
                exact.add(y.map_or(0.0, |s| f64::from(it.eval(s.dir, u).x / s.pdf * h(s.dir))));
            }
            check(name, &walk, exact.mean(), crate::test_util::K * exact.se());
        }
    }

    #[test]
    fn chain_step_ratio_is_reverse_fc_over_pdf() {
        let film = Some(crate::thin_film::Film {
            thickness_nm: 400.0,
            ior: 1.35,
        });
        let filmed = Interface { film, ..glass() };
        for (name, it, u) in [
            ("glass, leaving up", glass(), dir(40.0, 20.0)),
            ("glass, leaving down", glass(), dir(150.0, -60.0)),
            ("anisotropic water", water_aniso(), dir(70.0, 120.0)),
            ("thin film", filmed, dir(35.0, 10.0)),
            ("thin film, leaving down", filmed, dir(160.0, 10.0)),
        ] {
            let mut rng = Sampler::new(seed(301));
            let mut drawn = 0;
            for _ in 0..2000 {
                let Some(s) = it.chain_step(u, rng.next2()) else {
                    continue;
                };
                drawn += 1;
                let want = it.eval(s.dir, u) / s.pdf;
                assert!(
                    close(s.ratio, want, 1e-3),
                    "{name}: {} vs {want} at {:?} pdf {}",
                    s.ratio,
                    s.dir,
                    s.pdf
                );
                assert!((s.pdf - it.pdf_transmission(u, s.dir)).abs() <= 1e-3 * s.pdf);
            }
            assert!(drawn > 1000, "{name}: {drawn} steps of 2000");
        }
    }

    /// `pdf(a, .)` integrated over the sphere by the midpoint rule in (cos, azimuth):
    /// (total, the part on the far side of `a`).
    fn pdf_integral(it: &Interface, a: Vec3, nz: usize) -> (f64, f64) {
        let nphi = nz / 2;
        let (dz, dphi) = (2.0 / nz as f64, 2.0 * std::f64::consts::PI / nphi as f64);
        let (mut total, mut far) = (0.0, 0.0);
        for i in 0..nz {
            let z = -1.0 + (i as f64 + 0.5) * dz;
            let r = (1.0 - z * z).sqrt();
            for j in 0..nphi {
                let phi = (j as f64 + 0.5) * dphi;
                let b = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                let p = f64::from(it.pdf(a, b)) * dz * dphi;
                total += p;
                if b.z * a.z < 0.0 {
                    far += p;
                }
            }
        }
        (total, far)
    }

    /// The density integrates to the probability that `sample` returns a direction (at most 1:
    /// samples that a microfacet sends below the surface are lost; exactly 1 for the lossless
    /// Lambertian sampler), and its part on the far side to the probability of a transmitted
    /// sample. Quadrature on a 1024 x 512 grid (within 5e-4 of a grid half as fine, so 1e-3
    /// is allowed for it) against 400k samples: each check detects a 1% error of the mass.
    #[test]
    fn pdf_integrates_to_the_sampled_mass() {
        for (k, (name, it, a)) in cases().into_iter().enumerate() {
            let (total, far) = pdf_integral(&it, a, 1024);
            let (coarse, coarse_far) = pdf_integral(&it, a, 512);
            assert!((total - coarse).abs() < 5e-4 && (far - coarse_far).abs() < 5e-4);
            assert!(
                total <= 1.0 + 1e-3,
                "{name}: the density integrates to {total}"
            );
            let mut rng = Sampler::new(seed(310 + k as u64));
            let (mut drawn, mut transmitted) = (Mean::default(), Mean::default());
            for _ in 0..400_000 {
                let s = it.sample(a, rng.next3());
                let t = s.is_some_and(|s| s.dir.z * a.z < 0.0);
                drawn.add(f64::from(u8::from(s.is_some())));
                transmitted.add(f64::from(u8::from(t)));
            }
            check(&format!("{name}: sampled mass"), &drawn, total, 1e-3);
            if it.is_opaque() {
                assert_eq!(transmitted.mean(), 0.0);
                assert!(far == 0.0, "{name}: density below an opaque interface");
            } else {
                check(
                    &format!("{name}: transmitted mass"),
                    &transmitted,
                    far,
                    1e-3,
                );
            }
            if matches!(it.kind, Kind::Diffuse { .. }) {
                assert!(
                    (total - 1.0).abs() < 1e-3 && drawn.mean() == 1.0,
                    "{name}: {total}"
                );
            }
        }
    }

    /// Reciprocity of the radiance BSDF: f(a -> b) / eta_b^2 = f(b -> a) / eta_a^2 (eta of the
    /// side each direction is on; a plain symmetry for reflection and for a conductor), over
    /// pairs of directions on both sides.
    #[test]
    fn bsdf_is_reciprocal() {
        let mut dirs = Vec::new();
        for theta in [10.0, 35.0, 60.0, 80.0, 100.0, 125.0, 150.0, 170.0] {
            for phi in [0.0, 70.0, 200.0] {
                dirs.push(dir(theta, phi));
            }
        }
        for it in [glass(), water_aniso(), gold_aniso()] {
            let eta = |w: Vec3| {
                if w.z > 0.0 {
                    it.eta_above
                } else {
                    it.eta_below
                }
            };
            let f = |a: Vec3, b: Vec3| it.eval(a, b) / b.z.abs() / (eta(b) * eta(b));
            let mut nonzero = 0;
            for &a in &dirs {
                for &b in &dirs {
                    let (ab, ba) = (f(a, b), f(b, a));
                    assert!(
                        close(ab, ba, 1e-3),
                        "{:?}: {a} -> {b}: {ab} vs {ba}",
                        it.kind
                    );
                    nonzero += usize::from(ab.max_element() > 0.0);
                }
            }
            assert!(nonzero > 100, "{:?}: {nonzero} pairs carry light", it.kind);
        }
    }

    #[test]
    fn normal_map_mis_agrees_with_the_plain_walk() {
        // The normal map's eval (single scattering exact, the second from both ends by MIS)
        // against the walk's plain next-event estimate, at pairs where light that scatters
        // twice on the tilted facet is 28-100% of the BSDF (reflection from above, into the
        // dielectric, and from below). 10^6 calls each: the two agree within 4.5 sigma, sigma
        // at most 0.25% of f, so a bias of either above 1.1% of f shows.
        let v = |x: f32, y: f32, z: f32| Vec3::new(x, y, z).normalize();
        let cases = [
            (
                v(0.543, -0.247, 0.803),
                v(-0.580, -0.742, 0.337),
                v(0.055, 0.742, 0.668),
            ),
            (
                v(0.513, -0.171, 0.841),
                v(-0.447, 0.007, 0.895),
                v(-0.225, 0.049, 0.973),
            ),
            (
                v(0.711, -0.017, 0.703),
                v(0.943, 0.213, 0.254),
                v(-0.193, 0.099, -0.976),
            ),
            (
                v(0.513, -0.171, 0.841),
                v(0.447, -0.007, -0.895),
                v(0.225, -0.049, -0.973),
            ),
        ];
        for (k, (n, a, b)) in cases.into_iter().enumerate() {
            let mut it = make(Kind::Dielectric, (0.3, 0.3), 1.0, 1.5);
            it.frame = Some(Frame::from_normal(n));
            let t = it.tilt().unwrap();
            WalkRng::seed(crate::rng::mix64(seed(400 + k as u64)));
            let (mut mis, mut walk) = (Mean::default(), Mean::default());
            for _ in 0..1_000_000 {
                mis.add(t.eval(a, b, &OnP(&it)).x as f64);
                walk.add(t.eval_by_walk(a, b, &OnP(&it)).x as f64);
            }
            let once = t.eval_once(a, b, &OnP(&it)).x as f64;
            let (m, w) = (mis.mean(), walk.mean());
            let se = (mis.se().powi(2) + walk.se().powi(2)).sqrt();
            assert!(
                w - once > 0.25 * w,
                "case {k}: twice-scattered share {}",
                1.0 - once / w
            );
            assert!(se < 0.0025 * w, "case {k}: se {se} of {w}");
            assert!(
                (m - w).abs() < 4.5 * se,
                "case {k}: MIS {m} vs walk {w} (se {se})"
            );
        }
    }
}
