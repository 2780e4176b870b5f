//! A fast deterministic approximation of the layered BSDF: the statistical adding-doubling of
//! Belcour 2018 ("Efficient Rendering of Layered Materials using an Atomic Decomposition with
//! Statistical Operators", SIGGRAPH 2018), written here from the paper's math, with one
//! extension (a diffuse population, below).
//!
//! # The model
//!
//! For a light direction `wi` the stack is walked top to bottom once. Every component (an
//! interface or a medium slab) is described by its reflection and transmission operators from
//! above and from below, and the operators of the stack above the current depth are combined
//! with the new component by the adding equations (geometric series of inter-reflections):
//!
//! ```text
//! R0i' = R0i + Ti0 (1 - R12 Ri0)^-1 R12 T0i      T0i' = T12 (1 - Ri0 R12)^-1 T0i
//! Ri0' = R21 + T12 (1 - Ri0 R12)^-1 Ri0 T21      Ti0' = Ti0 (1 - R12 Ri0)^-1 T21
//! ```
//!
//! Light comes in two populations, so each operator is a lower-triangular 2x2 matrix of RGB
//! energies (directional -> directional, directional -> diffuse, diffuse -> diffuse):
//!
//! - **Directional** light is Belcour's: a lobe tracked by its energy, its mean direction (the
//!   cosine, refracted by Snell's law at each dielectric, mirrored at reflections) and its
//!   variance. Variances add along a path, are scaled by the refraction Jacobian
//!   `eta1 cos1 / (eta2 cos2)` when a lobe crosses an interface, and map to GGX roughness by
//!   Belcour's `v(a) = a^1.1 / (1 - a^1.1)`. The directional reflectance of an interface is
//!   the GGX directional albedo with Fresnel, FGD(cos, alpha, eta), evaluated with the
//!   roughness of the interface widened by the variance of the light arriving at it (as
//!   Belcour does); a rough transmission adds the variance of
//!   `alpha |1 - J| / 2` (the deflection of a refracted ray by a tilted microfacet). Every
//!   interface that reflects directional light yields one GGX reflection lobe of the output
//!   (its energy is the directional entry of `Ti0 (1 - R12 Ri0)^-1 R12 T0i`); what is
//!   transmitted through the bottom of a transmissive stack is one GGX lobe around the
//!   refracted mean direction.
//! - **Diffuse** light (which Belcour does not model; he has no diffuse bases and keeps only
//!   forward single scattering in media) is light whose direction has been randomised: what a
//!   Lambertian base reflects and what media scatter out of the forward peak. It is propagated
//!   with hemispherically averaged operators (cosine-weighted averages of FGD, so a dielectric
//!   seen from its dense side reflects diffuse light strongly, total internal reflection
//!   included) and leaves the stack as one diffuse lobe per side, whose energy comes from the
//!   adding equations at `wi` and whose shape in `wo` is the directional transmittance of the
//!   stack from `wo` down to the first component that makes diffuse light (reciprocity),
//!   normalised to that energy.
//!
//! Components:
//!
//! - **Dielectric**: IOR ratio below/above, isotropic roughness `sqrt(ax ay)` (anisotropy is
//!   not modelled). Beyond the critical angle the mean refracted direction is clamped to a
//!   cosine of about 0.045 (a rough interface still transmits a little there).
//! - **Conductor**: complex Fresnel (`crate::fresnel::conductor`) integrated over the visible
//!   normals at run time (a fixed 4x4 point set), as it depends on two RGB parameters.
//! - **Lambertian base**: turns all directional light into diffuse light (albedo), and
//!   reflects diffuse light with its albedo.
//! - **Medium slab**: Belcour's medium operator, i.e. transmittance along the mean direction,
//!   `exp(-tau / cos)`, plus the forward-scattered light kept in the directional lobe with a
//!   variance from the Henyey-Greenstein `g`. The forward part is taken by the similarity
//!   relation (a fraction `g` of each scattering event, for `g > 0`, continues forward, which
//!   scales the optical depth by `1 - albedo g` and the albedo to `albedo (1 - g) / (1 - albedo
//!   g)`); its variance is that of a GGX lobe of roughness `sqrt(1 - g)`, weighted by the
//!   fraction of the transmitted energy that was scattered. The rest of the collided energy
//!   becomes diffuse light: the first scattering (scaled albedo times collided energy) sends
//!   half up and half into the slab, and diffuse light is reflected and transmitted by the
//!   two-stream (Kubelka-Munk) solution for the scaled slab.
//! - **SGGX (microflake) slabs**: direction-dependent extinction is not modelled through the
//!   walk; each SGGX slab becomes a Henyey-Greenstein slab with the extinction along the
//!   incident direction `wi` (in the stack frame, not refracted) and `g` the mean scattering
//!   cosine of the SGGX phase function for light propagating along it (a deterministic 8x8
//!   quadrature). Anisotropic lobe shapes (e.g. the sheen of fibres) are not reproduced.
//! - **Smooth interfaces** (alpha 0) have zero variance; lobes are given at least roughness
//!   `MIN_LOBE_ALPHA` (1e-3), i.e. they are very narrow, non-delta GGX lobes, so `sample` never
//!   reports a delta lobe and eval, sample and pdf stay consistent.
//! - **Normal maps** are ignored (Belcour's operators are for flat layers): micro-frames of the
//!   resolved stack are not used.
//!
//! Light from below a transmissive stack is handled by walking the stack bottom to top (the
//! flipped stack).
//!
//! # Evaluation, sampling, density
//!
//! Each GGX lobe `k` of energy `c_k` and roughness `a_k` for an incident direction `v` (the
//! light direction for reflection; for transmission, the mirror image of the mean refracted
//! direction, with `wo` mirrored to the upper side) is defined through its *sampling* density:
//! `f_k |cos wo| = c_k p_k(wo)`, where `p_k` is the density of reflecting `v` about a GGX
//! visible normal, with the part of it that falls below the horizon folded back above
//! (mirrored in z). So `p_k` integrates to exactly 1, `sample` draws a lobe with probability
//! proportional to its mean energy and a direction from it, `pdf` is the exact mixture density
//! and the weight eval |cos| / pdf is exact relative to eval. The diffuse lobes are sampled
//! cosine-weighted. The model is not reciprocal (as Belcour's), and it is a deterministic
//! approximation: energy-conserving, but biased.
//!
//! # Known limitations (measured against the unidirectional estimator, tests/approximate.rs)
//!
//! Albedo is 5-8% high for a coated diffuse base and up to ~16% high for a coated rough
//! conductor at oblique incidence (light trapped by total internal reflection under a rough
//! coat is only partly captured by the statistical TIR term). Stacks with scattering media
//! between interfaces are 18-60% too bright: the diffuse population's slab operators
//! overestimate what escapes. Off-specular f can be off by tens of percent in those stacks.
//!
//! # Tables
//!
//! FGD(cos, alpha, eta) for dielectrics (including total internal reflection for eta < 1) and
//! its cosine-weighted hemispherical average are material-independent and computed by the
//! library at first use (`std::sync::OnceLock`, numerical integration over 8x8 visible-normal
//! points per entry, a few milliseconds in an optimised build), immutable afterwards. The IOR
//! ratio axis covers 1/8..8 (values outside are clamped). Nothing is precomputed per material;
//! the hot calls allocate nothing.

use arrayvec::ArrayVec;
use glam::Vec3;
use std::f32::consts::PI;
use std::sync::OnceLock;

use crate::fresnel;
use crate::interface::{cosine_hemisphere, Kind};
use crate::microfacet::{reflect, Ggx};
use crate::stack::{Stack, MAX};
use crate::Rgb;

/// Smallest roughness of an output lobe (smooth interfaces give zero variance).
pub const MIN_LOBE_ALPHA: f32 = 1e-3;

/// Largest roughness the variance mapping returns.
const MAX_ALPHA: f32 = 1.0;

/// Clamped sine of a refracted mean direction beyond the critical angle.
const MAX_SIN2_T: f32 = 0.998;

// ---------------------------------------------------------------------------------------------
// Variance <-> roughness (Belcour 2018).

#[inline]
fn variance(alpha: f32) -> f32 {
    let a = alpha.clamp(0.0, 0.999).powf(1.1);
    a / (1.0 - a)
}

#[inline]
fn roughness(v: f32) -> f32 {
    if !(v > 0.0) {
        return 0.0;
    }
    if !v.is_finite() {
        return MAX_ALPHA;
    }
    (v / (1.0 + v)).powf(1.0 / 1.1).min(MAX_ALPHA)
}

#[inline]
fn avg(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

// ---------------------------------------------------------------------------------------------
// Tables.

const NM: usize = 28; // cosine
const NA: usize = 16; // roughness
const NE: usize = 28; // log IOR ratio
const LN_ETA_MAX: f32 = 2.079_441_5; // ln 8
const QN: usize = 6; // visible-normal points in azimuth for the table (twice that in height)

struct Tables {
    /// FGD[(e * NA + a) * NM + m].
    fgd: Vec<f32>,
    /// Cosine-weighted hemispherical average of FGD over the cosine, [e * NA + a].
    avg: Vec<f32>,
    /// Mean Fresnel of the reflected directions' own cosine, F(|cos wo|), over a GGX lobe
    /// (the transmittance a spread lobe meets at a smooth interface), laid out as `fgd`.
    spread: Vec<f32>,
    /// White GGX directional albedo E(cos, alpha), [a * NM + m].
    white: Vec<f32>,
}

static TABLES: OnceLock<Tables> = OnceLock::new();

#[inline]
fn mu_node(m: usize) -> f32 {
    (m as f32 / (NM - 1) as f32).max(1e-3)
}

#[inline]
fn eta_node(e: usize) -> f32 {
    (LN_ETA_MAX * (2.0 * e as f32 / (NE - 1) as f32 - 1.0)).exp()
}

/// The visible normals of a (cos, alpha) pair with their masking weights G2 / G1 (0 when the
/// reflected direction is below the horizon): calls `f(cos(wi, h), weight)` for each of `n x n`
/// stratified points.
#[inline]
fn visible_normals(mu: f32, alpha: f32, n: usize, mut f: impl FnMut(f32, f32, f32)) {
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    if alpha <= 0.0 {
        f(mu, 1.0, mu);
        return;
    }
    let ggx = Ggx::new(alpha, alpha);
    let lam = ggx.lambda(wi);
    let nz = 2 * n;
    for i in 0..n {
        for j in 0..nz {
            let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / nz as f32];
            let h = ggx.sample_visible(wi, u);
            let wo = reflect(wi, h);
            let w = if wo.z > 0.0 {
                (1.0 + lam) / (1.0 + lam + ggx.lambda(wo))
            } else {
                0.0
            };
            f(wi.dot(h).max(0.0), w / (n * nz) as f32, wo.z.abs());
        }
    }
}

fn build_tables() -> Tables {
    let mut fgd = vec![0.0f32; NE * NA * NM];
    let mut spread = vec![0.0f32; NE * NA * NM];
    let mut white = vec![0.0f32; NA * NM];
    let mut cos_w: ArrayVec<(f32, f32, f32), { 2 * QN * QN }> = ArrayVec::new();
    for a in 0..NA {
        let alpha = a as f32 / (NA - 1) as f32;
        for m in 0..NM {
            cos_w.clear();
            visible_normals(mu_node(m), alpha, QN, |c, w, z| cos_w.push((c, w, z)));
            white[a * NM + m] = cos_w
                .iter()
                .map(|&(_, w, _)| w)
                .sum::<f32>()
                .clamp(0.0, 1.0);
            for e in 0..NE {
                let eta = eta_node(e);
                let s: f32 = cos_w
                    .iter()
                    .map(|&(c, w, _)| fresnel::dielectric(c, eta) * w)
                    .sum();
                fgd[(e * NA + a) * NM + m] = s.clamp(0.0, 1.0);
                let k = cos_w.len() as f32;
                let v: f32 = cos_w
                    .iter()
                    .map(|&(_, _, z)| fresnel::dielectric(z, eta))
                    .sum();
                spread[(e * NA + a) * NM + m] = (v / k).clamp(0.0, 1.0);
            }
        }
    }
    // Hemispherical average: integral of 2 mu FGD(mu) dmu, trapezoid over the nodes.
    let mut avg = vec![0.0f32; NE * NA];
    for e in 0..NE {
        for a in 0..NA {
            let row = &fgd[(e * NA + a) * NM..(e * NA + a + 1) * NM];
            let h = 1.0 / (NM - 1) as f32;
            let mut s = 0.0;
            for m in 0..NM - 1 {
                let (m0, m1) = (m as f32 * h, (m + 1) as f32 * h);
                s += 0.5 * h * (2.0 * m0 * row[m] + 2.0 * m1 * row[m + 1]);
            }
            avg[e * NA + a] = s.clamp(0.0, 1.0);
        }
    }
    Tables {
        fgd,
        avg,
        spread,
        white,
    }
}

#[inline]
fn tables() -> &'static Tables {
    TABLES.get_or_init(build_tables)
}

/// Linear interpolation coordinate: (index, fraction) of `x` in 0..n-1.
#[inline]
fn coord(x: f32, n: usize) -> (usize, f32) {
    let x = if x.is_finite() {
        x.clamp(0.0, (n - 1) as f32)
    } else {
        0.0
    };
    let i = (x as usize).min(n - 2);
    (i, x - i as f32)
}

#[inline]
fn eta_coord(eta: f32) -> (usize, f32) {
    let l = eta.max(1e-30).ln().clamp(-LN_ETA_MAX, LN_ETA_MAX);
    coord((l / LN_ETA_MAX + 1.0) * 0.5 * (NE - 1) as f32, NE)
}

/// Dielectric FGD: directional albedo of a GGX dielectric reflection with Fresnel.
fn fgd_dielectric(mu: f32, alpha: f32, eta: f32) -> f32 {
    lookup3(&tables().fgd, mu, alpha, eta)
}

/// Smooth-interface reflectance averaged over a GGX lobe of roughness `alpha` around the
/// mirror direction of `mu` (Belcour's TIR term).
fn fresnel_spread(mu: f32, alpha: f32, eta: f32) -> f32 {
    lookup3(&tables().spread, mu, alpha, eta)
}

/// White GGX directional albedo.
fn white_albedo(mu: f32, alpha: f32) -> f32 {
    let t = tables();
    let (m, fm) = coord(mu * (NM - 1) as f32, NM);
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let at = |a: usize, m: usize| t.white[a * NM + m];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    lerp(
        lerp(at(a, m), at(a, m + 1), fm),
        lerp(at(a + 1, m), at(a + 1, m + 1), fm),
        fa,
    )
    .clamp(0.0, 1.0)
}

fn lookup3(t: &[f32], mu: f32, alpha: f32, eta: f32) -> f32 {
    let (m, fm) = coord(mu * (NM - 1) as f32, NM);
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let (e, fe) = eta_coord(eta);
    let at = |e: usize, a: usize, m: usize| t[(e * NA + a) * NM + m];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    let plane = |e: usize| {
        lerp(
            lerp(at(e, a, m), at(e, a, m + 1), fm),
            lerp(at(e, a + 1, m), at(e, a + 1, m + 1), fm),
            fa,
        )
    };
    lerp(plane(e), plane(e + 1), fe).clamp(0.0, 1.0)
}

/// Hemispherical (cosine-weighted) average of the dielectric FGD.
fn fgd_dielectric_avg(alpha: f32, eta: f32) -> f32 {
    let t = tables();
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let (e, fe) = eta_coord(eta);
    let at = |e: usize, a: usize| t.avg[e * NA + a];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    lerp(
        lerp(at(e, a), at(e, a + 1), fa),
        lerp(at(e + 1, a), at(e + 1, a + 1), fa),
        fe,
    )
    .clamp(0.0, 1.0)
}

/// Conductor FGD (RGB), integrated at run time over 4x4 visible normals.
fn fgd_conductor(mu: f32, alpha: f32, eta: Rgb, k: Rgb) -> Rgb {
    let mut s = Rgb::ZERO;
    visible_normals(mu.max(1e-3), alpha, 3, |c, w, _| {
        s += fresnel::conductor(c, eta, k) * w;
    });
    s.clamp(Rgb::ZERO, Rgb::ONE)
}

/// Gauss-Legendre nodes and weights on [0, 1].
const GL4: [(f32, f32); 4] = [
    (0.069_431_84, 0.173_927_42),
    (0.330_009_5, 0.326_072_58),
    (0.669_990_5, 0.326_072_58),
    (0.930_568_16, 0.173_927_42),
];
const GL8: [(f32, f32); 8] = [
    (0.019_855_072, 0.050_614_27),
    (0.101_666_76, 0.111_190_52),
    (0.237_233_8, 0.156_853_32),
    (0.408_282_68, 0.181_341_89),
    (0.591_717_3, 0.181_341_89),
    (0.762_766_2, 0.156_853_32),
    (0.898_333_2, 0.111_190_52),
    (0.980_144_9, 0.050_614_27),
];

fn fgd_conductor_avg(alpha: f32, eta: Rgb, k: Rgb) -> Rgb {
    let mut s = Rgb::ZERO;
    for (mu, w) in GL4 {
        s += fgd_conductor(mu, alpha, eta, k) * (2.0 * mu * w);
    }
    s.clamp(Rgb::ZERO, Rgb::ONE)
}

// ---------------------------------------------------------------------------------------------
// Components of the stack, in the order light from the incident side meets them.

#[derive(Clone, Copy, Debug)]
enum Comp {
    /// `eta` = IOR beyond / IOR on the incident side.
    Dielectric {
        alpha: f32,
        eta: f32,
    },
    Conductor {
        alpha: f32,
        eta: Rgb,
        k: Rgb,
    },
    Diffuse {
        albedo: Rgb,
    },
    Slab {
        tau: Rgb,
        albedo: Rgb,
        g: f32,
    },
}

impl Comp {
    /// Whether it turns directional light into diffuse light.
    fn makes_diffuse(&self) -> bool {
        match *self {
            Comp::Diffuse { albedo } => albedo != Rgb::ZERO,
            Comp::Slab { albedo, .. } => albedo != Rgb::ZERO,
            _ => false,
        }
    }
}

type Comps = ArrayVec<Comp, { 2 * MAX + 1 }>;

/// The components met walking the stack (`flipped`: bottom to top). SGGX slabs become
/// Henyey-Greenstein slabs with the extinction and the mean scattering cosine of light
/// propagating along `dir` (the incident direction in the stack frame, not refracted).
fn components(stack: &Stack, flipped: bool, dir: Vec3) -> Comps {
    let mut out = Comps::new();
    let push_gap = |out: &mut Comps, g: usize| {
        let slabs = stack.slabs_of(g);
        let mut add = |s: &crate::medium::Slab| {
            let tau = s.sigma_t_along(dir) * s.thickness;
            if tau != Rgb::ZERO {
                out.push(Comp::Slab {
                    tau,
                    albedo: s.albedo,
                    g: s.mean_cosine(dir),
                });
            }
        };
        if flipped {
            slabs.iter().rev().for_each(&mut add);
        } else {
            slabs.iter().for_each(&mut add);
        }
    };
    let interface = |out: &mut Comps, i: usize| {
        let it = &stack.interfaces[i];
        let alpha = if it.smooth {
            0.0
        } else {
            (it.ggx.ax * it.ggx.ay).sqrt()
        };
        let c = match it.kind {
            Kind::Dielectric => {
                let eta = if flipped {
                    it.eta_above / it.eta_below
                } else {
                    it.eta_below / it.eta_above
                };
                Comp::Dielectric { alpha, eta }
            }
            Kind::Conductor { eta, k } => Comp::Conductor { alpha, eta, k },
            Kind::Diffuse { albedo } => Comp::Diffuse { albedo },
        };
        out.push(c);
    };
    let n = stack.n();
    if !flipped {
        for g in 0..n {
            push_gap(&mut out, g);
            interface(&mut out, g);
        }
        if stack.transmissive() && stack.gaps.len() > n {
            push_gap(&mut out, n);
        }
    } else {
        if stack.gaps.len() > n {
            push_gap(&mut out, n);
        }
        for g in (0..n).rev() {
            interface(&mut out, g);
            push_gap(&mut out, g);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Operators: lower-triangular 2x2 matrices over (directional, diffuse), RGB entries.

#[derive(Clone, Copy, Debug, PartialEq)]
struct Op {
    /// directional -> directional
    dd: Rgb,
    /// directional -> diffuse
    dn: Rgb,
    /// diffuse -> diffuse
    nn: Rgb,
}

impl Op {
    const ZERO: Op = Op {
        dd: Rgb::ZERO,
        dn: Rgb::ZERO,
        nn: Rgb::ZERO,
    };
    const ONE: Op = Op {
        dd: Rgb::ONE,
        dn: Rgb::ZERO,
        nn: Rgb::ONE,
    };

    /// `self` after `b` (b applied first).
    #[inline]
    fn after(self, b: Op) -> Op {
        Op {
            dd: self.dd * b.dd,
            dn: self.dn * b.dd + self.nn * b.dn,
            nn: self.nn * b.nn,
        }
    }

    #[inline]
    fn add(self, b: Op) -> Op {
        Op {
            dd: self.dd + b.dd,
            dn: self.dn + b.dn,
            nn: self.nn + b.nn,
        }
    }

    /// (1 - self)^-1, the geometric series of inter-reflections.
    #[inline]
    fn series(self) -> Op {
        let eps = Rgb::splat(1e-6);
        let a = (Rgb::ONE - self.dd).max(eps);
        let d = (Rgb::ONE - self.nn).max(eps);
        Op {
            dd: Rgb::ONE / a,
            dn: self.dn / (a * d),
            nn: Rgb::ONE / d,
        }
    }
}

/// What one component does to light arriving along a mean cosine `mu` (on the incident side).
struct Local {
    r12: Op,
    t12: Op,
    r21: Op,
    t21: Op,
    /// Mean cosine beyond.
    mu_t: f32,
    /// Spread scaling of a lobe going through it (incident side -> far side).
    jd: f32,
    s_r: f32,
    s_t12: f32,
    s_t21: f32,
    /// Whether it reflects directional light into a lobe.
    lobe: bool,
}

fn local(c: &Comp, mu: f32, s_in: f32) -> Local {
    let mut l = Local {
        r12: Op::ZERO,
        t12: Op::ZERO,
        r21: Op::ZERO,
        t21: Op::ZERO,
        mu_t: mu,
        jd: 1.0,
        s_r: 0.0,
        s_t12: 0.0,
        s_t21: 0.0,
        lobe: false,
    };
    match *c {
        Comp::Dielectric { alpha, eta } => {
            let sin2_t = ((1.0 - mu * mu) / (eta * eta)).min(MAX_SIN2_T);
            let mu_t = (1.0 - sin2_t).max(0.0).sqrt();
            let jd = (mu / (eta * mu_t)).clamp(1e-3, 1e3);
            let s_r = variance(alpha);
            let a_eff = roughness(s_in + s_r);
            let r12 = fgd_dielectric(mu, a_eff, eta);
            let r21 = fgd_dielectric(mu_t, a_eff, 1.0 / eta);
            let rn12 = fgd_dielectric_avg(alpha, eta);
            let rn21 = fgd_dielectric_avg(alpha, 1.0 / eta);
            l.r12 = Op {
                dd: Rgb::splat(r12),
                dn: Rgb::ZERO,
                nn: Rgb::splat(rn12),
            };
            l.t12 = Op {
                dd: Rgb::splat(1.0 - r12),
                dn: Rgb::ZERO,
                nn: Rgb::splat(1.0 - rn12),
            };
            l.r21 = Op {
                dd: Rgb::splat(r21),
                dn: Rgb::ZERO,
                nn: Rgb::splat(rn21),
            };
            l.t21 = Op {
                dd: Rgb::splat(1.0 - r21),
                dn: Rgb::ZERO,
                nn: Rgb::splat(1.0 - rn21),
            };
            l.mu_t = mu_t;
            l.jd = jd;
            l.s_r = s_r;
            l.s_t12 = variance(alpha * 0.5 * (1.0 - jd).abs());
            l.s_t21 = variance(alpha * 0.5 * (1.0 - 1.0 / jd).abs());
            l.lobe = true;
        }
        Comp::Conductor { alpha, eta, k } => {
            let s_r = variance(alpha);
            let a_eff = roughness(s_in + s_r);
            l.r12 = Op {
                dd: fgd_conductor(mu, a_eff, eta, k),
                dn: Rgb::ZERO,
                nn: fgd_conductor_avg(alpha, eta, k),
            };
            l.s_r = s_r;
            l.lobe = true;
        }
        Comp::Diffuse { albedo } => {
            l.r12 = Op {
                dd: Rgb::ZERO,
                dn: albedo,
                nn: albedo,
            };
        }
        Comp::Slab { tau, albedo, g } => {
            let gf = g.clamp(0.0, 0.999);
            let ag = albedo * gf;
            // Similarity relations: the forward fraction g stays in the directional lobe.
            let tau_s = (Rgb::ONE - ag) * tau;
            let alb_s = (albedo * (1.0 - gf) / (Rgb::ONE - ag).max(Rgb::splat(1e-6))).min(Rgb::ONE);
            let mu = mu.max(1e-3);
            let t_u = (-tau / mu).exp();
            let t_f = (-tau_s / mu).exp();
            // Fraction of the transmitted lobe that scattered forward at least once.
            let tf = avg(t_f);
            let frac = if tf > 0.0 {
                ((tf - avg(t_u)) / tf).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let source = alb_s * (Rgb::ONE - t_f);
            let (rs, ts) = two_stream(tau_s, alb_s);
            let op_r = Op {
                dd: Rgb::ZERO,
                dn: source * 0.5 * (Rgb::ONE + rs),
                nn: rs,
            };
            let op_t = Op {
                dd: t_f,
                dn: source * 0.5 * ts,
                nn: ts,
            };
            l.r12 = op_r;
            l.r21 = op_r;
            l.t12 = op_t;
            l.t21 = op_t;
            let s = frac * variance((1.0 - gf).sqrt());
            l.s_t12 = s;
            l.s_t21 = s;
        }
    }
    l
}

/// Diffuse reflectance and transmittance of a slab of optical depth `tau` and isotropic
/// scattering albedo `a` (two-stream / Kubelka-Munk, diffuse path factor 2).
fn two_stream(tau: Rgb, a: Rgb) -> (Rgb, Rgb) {
    let one = |tau: f32, a: f32| -> (f32, f32) {
        if !(tau > 0.0) {
            return (0.0, 1.0);
        }
        let k = 2.0 * (1.0 - a).max(0.0); // absorption per unit depth
        let s = a.max(0.0); // back-scattering per unit depth
        let gamma = (k * (k + 2.0 * s)).sqrt();
        let x = gamma * tau;
        // tanh(x) / gamma, finite as gamma -> 0.
        let th_g = if x < 1e-4 { tau } else { x.tanh() / gamma };
        let sech = if x > 80.0 { 0.0 } else { 1.0 / x.cosh() };
        let den = 1.0 + (k + s) * th_g;
        let r = (s * th_g / den).clamp(0.0, 1.0);
        let t = (sech / den).clamp(0.0, 1.0 - r);
        (r, t)
    };
    let (r0, t0) = one(tau.x, a.x);
    let (r1, t1) = one(tau.y, a.y);
    let (r2, t2) = one(tau.z, a.z);
    (Rgb::new(r0, r1, r2), Rgb::new(t0, t1, t2))
}

// ---------------------------------------------------------------------------------------------
// The adding pass.

#[derive(Clone, Copy, Debug)]
struct Lobe {
    energy: Rgb,
    alpha: f32,
    /// For the top interface's own reflection (nothing above it): its IOR ratio, so the lobe
    /// carries the Fresnel factor of the half vector (normalised to keep its energy); else 0.
    eta: f32,
}

#[derive(Clone, Debug)]
struct Pass {
    /// GGX reflection lobes, one per reflecting interface.
    lobes: ArrayVec<Lobe, MAX>,
    /// Diffuse energy out of the incident side.
    diffuse_r: Rgb,
    /// Directional transmission out of the far side (energy, roughness, mean cosine there).
    trans: Lobe,
    trans_mu: f32,
    /// Diffuse energy out of the far side.
    diffuse_t: Rgb,
}

/// Directional transmittance from the incident side at cosine `mu` down to the first component
/// that makes diffuse light (the exit shape of the diffuse lobe by reciprocity).
fn shape(comps: &[Comp], mu: f32) -> Rgb {
    let (mut mu, mut s_t0i, mut s_ri0) = (mu, 0.0f32, 0.0f32);
    let (mut t0i, mut ri0) = (Rgb::ONE, Rgb::ZERO);
    for c in comps {
        if c.makes_diffuse() {
            break;
        }
        let l = local(c, mu, s_t0i);
        let y = (Rgb::ONE - ri0 * l.r12.dd).max(Rgb::splat(1e-6));
        let m_rr = avg(ri0 * l.r12.dd / y);
        t0i = l.t12.dd * t0i / y;
        let ri0_new = l.r21.dd + l.t12.dd * ri0 * l.t21.dd / y;
        let e = avg(ri0_new);
        s_ri0 = if e > 0.0 {
            (avg(l.r21.dd) * l.s_r
                + avg(ri0_new - l.r21.dd)
                    * (l.jd * (l.s_t21 + s_ri0 + m_rr * (l.s_r + s_ri0)) + l.s_t12))
                / e
        } else {
            0.0
        };
        s_t0i = l.jd * (s_t0i + m_rr * (l.s_r + s_ri0)) + l.s_t12;
        ri0 = ri0_new;
        mu = l.mu_t;
        if t0i == Rgb::ZERO {
            break;
        }
    }
    t0i
}

fn adding(comps: &[Comp], mu0: f32) -> Pass {
    let mut out = Pass {
        lobes: ArrayVec::new(),
        diffuse_r: Rgb::ZERO,
        trans: Lobe {
            energy: Rgb::ZERO,
            alpha: 0.0,
            eta: 0.0,
        },
        trans_mu: mu0,
        diffuse_t: Rgb::ZERO,
    };
    let (mut r0i, mut t0i, mut ri0, mut ti0) = (Op::ZERO, Op::ONE, Op::ZERO, Op::ONE);
    // Variances: t0i (down, current space), ri0 (current space), ti0 (up, exterior space), and
    // the spread scale from the current space to the exterior.
    let (mut s_t0i, mut s_ri0, mut s_ti0, mut j0i) = (0.0f32, 0.0f32, 0.0f32, 1.0f32);
    let mut mu = mu0;
    let mut opaque = false;
    // The nearest dielectric above: (its variance, IOR ratio seen from below, the internal
    // reflectance currently accounted for in Ri0 / Ti0).
    let mut above: Option<(f32, f32, f32)> = None;
    for (index, c) in comps.iter().enumerate() {
        let l = local(c, mu, s_t0i);
        // Total internal reflection of the widened lobe this component sends back up (Belcour's
        // TIR correction): the dielectric above, seen with the lobe's spread, transmits less;
        // what it does not transmit is reflected back down.
        if l.lobe {
            if let Some((s_int, eta_up, r_cur)) = above.as_mut() {
                let r_new = fresnel_spread(mu, roughness(*s_int + s_t0i + l.s_r), *eta_up);
                if r_new > *r_cur && *r_cur < 1.0 {
                    let tir = ((1.0 - r_new) / (1.0 - *r_cur)).clamp(0.0, 1.0);
                    ri0.dd = (ri0.dd + ti0.dd * (1.0 - tir)).min(Rgb::ONE);
                    ti0.dd *= tir;
                    *r_cur = r_new;
                }
            }
        }
        let x = l.r12.after(ri0).series(); // (1 - R12 Ri0)^-1
        let y = ri0.after(l.r12).series(); // (1 - Ri0 R12)^-1
        let m_r = ti0.after(x).after(l.r12).after(t0i);
        let m_ri = l.t12.after(y).after(ri0).after(l.t21);
        let m_rr = {
            let p = ri0.dd * l.r12.dd;
            avg(p / (Rgb::ONE - p).max(Rgb::splat(1e-6)))
        };
        if l.lobe && avg(m_r.dd) > 0.0 && !out.lobes.is_full() {
            let v = s_ti0 + j0i * (s_t0i + l.s_r + m_rr * (l.s_r + s_ri0));
            let eta = match c {
                Comp::Dielectric { eta, .. } if index == 0 => *eta,
                _ => 0.0,
            };
            out.lobes.push(Lobe {
                energy: m_r.dd,
                alpha: roughness(v),
                eta,
            });
        }
        r0i = r0i.add(m_r);
        t0i = l.t12.after(y).after(t0i);
        let ri0_new = l.r21.add(m_ri);
        ti0 = ti0.after(x).after(l.t21);
        let e = avg(ri0_new.dd);
        let bounce = m_rr * (l.s_r + s_ri0);
        let s_ri0_new = if e > 0.0 {
            (avg(l.r21.dd) * l.s_r + avg(m_ri.dd) * (l.jd * (l.s_t21 + s_ri0 + bounce) + l.s_t12))
                / e
        } else {
            0.0
        };
        s_ti0 += j0i * (l.s_t21 + bounce);
        s_t0i = l.jd * (s_t0i + bounce) + l.s_t12;
        s_ri0 = s_ri0_new;
        j0i /= l.jd;
        ri0 = ri0_new;
        if let Comp::Dielectric { eta, .. } = c {
            above = Some((l.s_r, 1.0 / eta, avg(l.r21.dd)));
        }
        mu = l.mu_t;
        if matches!(c, Comp::Conductor { .. } | Comp::Diffuse { .. }) {
            opaque = true;
            break;
        }
    }
    out.diffuse_r = r0i.dn;
    if !opaque {
        out.trans = Lobe {
            energy: t0i.dd,
            alpha: roughness(s_t0i),
            eta: 0.0,
        };
        out.trans_mu = mu;
        out.diffuse_t = t0i.dn;
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Lobes in directions.

/// Density of reflecting `v` (upper hemisphere) about a visible GGX normal into `w` (any side).
#[inline]
fn reflect_pdf(ggx: &Ggx, v: Vec3, w: Vec3) -> f32 {
    let h = v + w;
    let len2 = h.length_squared();
    if !(len2 > 1e-12) {
        return 0.0;
    }
    let h = h / len2.sqrt();
    if h.z <= 0.0 || v.dot(h) <= 0.0 || v.z <= 0.0 {
        return 0.0;
    }
    ggx.g1(v) * ggx.d(h) / (4.0 * v.z)
}

/// The folded density: reflection into `w` (upper hemisphere) or into its mirror image.
#[inline]
fn folded_pdf(alpha: f32, v: Vec3, w: Vec3) -> f32 {
    let ggx = lobe_ggx(alpha);
    let p = reflect_pdf(&ggx, v, w) + reflect_pdf(&ggx, v, Vec3::new(w.x, w.y, -w.z));
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

/// `f |cos w|` of a lobe of unit energy (`w` in the upper hemisphere): the GGX microfacet
/// reflection D G2 / (4 cos v) normalised by its directional albedo, with the Fresnel factor of
/// the half vector for the top interface's own reflection (normalised by FGD), so that the
/// single-interface limit is the exact microfacet BRDF.
#[inline]
fn lobe_value(l: &Lobe, v: Vec3, w: Vec3) -> f32 {
    if !(w.z > 0.0) || !(v.z > 0.0) {
        return 0.0;
    }
    let ggx = lobe_ggx(l.alpha);
    let h = (v + w).normalize_or_zero();
    if !(h.z > 0.0) {
        return 0.0;
    }
    let g = ggx.d(h) * ggx.g2(v, w) / (4.0 * v.z);
    let p = if l.eta > 0.0 {
        let norm = fgd_dielectric(v.z, ggx.ax, l.eta);
        if norm > 0.0 {
            g * fresnel::dielectric(v.dot(h), l.eta) / norm
        } else {
            0.0
        }
    } else {
        let norm = white_albedo(v.z, ggx.ax);
        if norm > 0.0 {
            g / norm
        } else {
            0.0
        }
    };
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

#[inline]
fn lobe_ggx(alpha: f32) -> Ggx {
    let a = alpha.clamp(MIN_LOBE_ALPHA, MAX_ALPHA);
    Ggx::new(a, a)
}

#[inline]
fn flip(w: Vec3) -> Vec3 {
    Vec3::new(w.x, w.y, -w.z)
}

/// The model for one incident direction (upper side of the walked stack).
struct Model {
    pass: Pass,
    comps: Comps,
    /// The light direction in the walked orientation (upper hemisphere).
    wi: Vec3,
    /// Virtual incident direction of the transmission lobe (upper hemisphere).
    wt: Vec3,
    /// Normalisation of the diffuse exit shapes (reflection, transmission).
    q_r: Rgb,
    q_t: Rgb,
    /// Reverse components (for the transmission diffuse shape).
    comps_rev: Comps,
    /// Lobe selection probabilities: reflection lobes, transmission, diffuse R, diffuse T.
    probs: ArrayVec<f32, { MAX + 3 }>,
}

impl Model {
    fn new(stack: &Stack, wi: Vec3, flipped: bool) -> Model {
        // The propagation direction in the stack frame (for SGGX slabs).
        let dir = if flipped {
            wi * Vec3::new(-1.0, -1.0, 1.0)
        } else {
            -wi
        };
        let comps = components(stack, flipped, dir);
        let mu = wi.z.clamp(1e-4, 1.0);
        let pass = adding(&comps, mu);
        let comps_rev = if pass.diffuse_t != Rgb::ZERO {
            components(stack, !flipped, dir)
        } else {
            Comps::new()
        };
        let q = |comps: &[Comp]| {
            let mut s = Rgb::ZERO;
            for (mu, w) in GL8 {
                s += shape(comps, mu) * (2.0 * mu * w);
            }
            s
        };
        let q_r = if pass.diffuse_r != Rgb::ZERO {
            q(&comps)
        } else {
            Rgb::ZERO
        };
        let q_t = if pass.diffuse_t != Rgb::ZERO {
            q(&comps_rev)
        } else {
            Rgb::ZERO
        };
        let st = (1.0 - pass.trans_mu * pass.trans_mu).max(0.0).sqrt();
        let sxy = (wi.x * wi.x + wi.y * wi.y).sqrt();
        let wt = if sxy > 1e-7 {
            Vec3::new(wi.x / sxy * st, wi.y / sxy * st, pass.trans_mu)
        } else {
            Vec3::new(st, 0.0, pass.trans_mu)
        }
        .normalize_or(Vec3::Z);
        let mut probs = ArrayVec::new();
        let pos = |e: Rgb| {
            let a = avg(e);
            if a.is_finite() && a > 0.0 {
                a
            } else {
                0.0
            }
        };
        for l in &pass.lobes {
            probs.push(pos(l.energy));
        }
        probs.push(pos(pass.trans.energy));
        probs.push(if q_r != Rgb::ZERO {
            pos(pass.diffuse_r)
        } else {
            0.0
        });
        probs.push(if q_t != Rgb::ZERO {
            pos(pass.diffuse_t)
        } else {
            0.0
        });
        let sum: f32 = probs.iter().sum();
        if sum > 0.0 {
            probs.iter_mut().for_each(|p| *p /= sum);
        }
        Model {
            pass,
            comps,
            wi: Vec3::new(wi.x, wi.y, mu).normalize_or(Vec3::Z),
            wt,
            q_r,
            q_t,
            comps_rev,
            probs,
        }
    }

    /// f |cos wo| (walked orientation).
    fn eval_cos(&self, wo: Vec3) -> Rgb {
        let mut f = Rgb::ZERO;
        if wo.z > 0.0 {
            for l in &self.pass.lobes {
                f += l.energy * lobe_value(l, self.wi, wo);
            }
            if self.q_r != Rgb::ZERO {
                let s = shape(&self.comps, wo.z);
                f += self.pass.diffuse_r * safe_div(s, self.q_r) * (wo.z / PI);
            }
        } else if wo.z < 0.0 {
            let w = flip(wo);
            if self.pass.trans.energy != Rgb::ZERO {
                f += self.pass.trans.energy * lobe_value(&self.pass.trans, self.wt, w);
            }
            if self.q_t != Rgb::ZERO {
                let s = shape(&self.comps_rev, w.z);
                f += self.pass.diffuse_t * safe_div(s, self.q_t) * (w.z / PI);
            }
        }
        f
    }

    fn pdf(&self, wo: Vec3) -> f32 {
        let n = self.pass.lobes.len();
        let mut p = 0.0;
        if wo.z > 0.0 {
            for (l, &pr) in self.pass.lobes.iter().zip(&self.probs) {
                if pr > 0.0 {
                    p += pr * folded_pdf(l.alpha, self.wi, wo);
                }
            }
            p += self.probs[n + 1] * wo.z / PI;
        } else if wo.z < 0.0 {
            let w = flip(wo);
            if self.probs[n] > 0.0 {
                p += self.probs[n] * folded_pdf(self.pass.trans.alpha, self.wt, w);
            }
            p += self.probs[n + 2] * w.z / PI;
        }
        p
    }

    fn sample(&self, u: [f32; 3]) -> Option<Vec3> {
        let n = self.pass.lobes.len();
        let mut acc = 0.0;
        let mut pick = None;
        for (i, &p) in self.probs.iter().enumerate() {
            if p > 0.0 {
                acc += p;
                pick = Some(i);
                if u[2] < acc {
                    break;
                }
            }
        }
        let i = pick?;
        let ggx_dir = |alpha: f32, v: Vec3| {
            let ggx = lobe_ggx(alpha);
            let h = ggx.sample_visible(v, [u[0], u[1]]);
            let w = reflect(v, h);
            Vec3::new(w.x, w.y, w.z.abs())
        };
        let wo = if i < n {
            ggx_dir(self.pass.lobes[i].alpha, self.wi)
        } else if i == n {
            flip(ggx_dir(self.pass.trans.alpha, self.wt))
        } else if i == n + 1 {
            cosine_hemisphere([u[0], u[1]])
        } else {
            flip(cosine_hemisphere([u[0], u[1]]))
        };
        let wo = wo.normalize_or_zero();
        (wo.z != 0.0 && wo.is_finite()).then_some(wo)
    }
}

#[inline]
fn safe_div(a: Rgb, b: Rgb) -> Rgb {
    Rgb::select(b.cmpgt(Rgb::ZERO), a / b, Rgb::ZERO)
}

#[inline]
fn sanitize(v: Rgb) -> Rgb {
    Rgb::select(v.is_finite_mask() & v.cmpgt(Rgb::ZERO), v, Rgb::ZERO)
}

/// The model for `wi` and the orientation factor that maps directions into it, or None when
/// light cannot arrive from `wi`'s side.
fn model(stack: &Stack, wi: Vec3) -> Option<(Model, Vec3)> {
    if !wi.is_finite() || wi.z == 0.0 {
        return None;
    }
    if wi.z > 0.0 {
        Some((Model::new(stack, wi, false), Vec3::ONE))
    } else if stack.transmissive() {
        let k = Vec3::new(1.0, 1.0, -1.0);
        Some((Model::new(stack, wi * k, true), k))
    } else {
        None
    }
}

/// f(wi, wo) without the cosine.
/// Whether `w` lies on its side of the outermost interface's micro-frame (normal maps on
/// smooth interfaces; rough ones never block, see `normal_map.rs`): the statistical model
/// ignores normal maps otherwise, but must not light what the unbiased estimators block.
fn visible(stack: &Stack, w: Vec3) -> bool {
    let outer = if w.z > 0.0 {
        stack.interfaces.first()
    } else {
        stack.interfaces.last()
    };
    match outer.filter(|i| i.smooth).and_then(|i| i.frame) {
        Some(f) => f.to_local(w).z * w.z > 0.0,
        None => true,
    }
}

pub fn eval(stack: &Stack, wi: Vec3, wo: Vec3) -> Rgb {
    if !visible(stack, wi) || !visible(stack, wo) {
        return Rgb::ZERO;
    }
    let Some((m, k)) = model(stack, wi) else {
        return Rgb::ZERO;
    };
    let wo = wo * k;
    if !wo.is_finite() || !(wo.z.abs() > 1e-7) {
        return Rgb::ZERO;
    }
    sanitize(m.eval_cos(wo) / wo.z.abs())
}

/// A sampled direction, weight f |cos| / pdf and whether it is a delta lobe (never: smooth
/// interfaces give narrow GGX lobes).
pub fn sample(stack: &Stack, wi: Vec3, u: [f32; 3]) -> Option<(Vec3, Rgb, bool)> {
    if !visible(stack, wi) {
        return None;
    }
    let (m, k) = model(stack, wi)?;
    let wo = m.sample(u)?;
    if !visible(stack, wo * k) {
        return None;
    }
    if !(wo.z.abs() > 1e-7) {
        return None;
    }
    let p = m.pdf(wo);
    if !(p > 0.0) || !p.is_finite() {
        return None;
    }
    let w = sanitize(m.eval_cos(wo) / p);
    (w != Rgb::ZERO).then_some((wo * k, w, false))
}

/// The exact density of `sample`.
pub fn pdf(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if !visible(stack, wi) || !visible(stack, wo) {
        return 0.0;
    }
    let Some((m, k)) = model(stack, wi) else {
        return 0.0;
    };
    let wo = wo * k;
    if !wo.is_finite() || !(wo.z.abs() > 1e-7) {
        return 0.0;
    }
    let p = m.pdf(wo);
    if p.is_finite() && p > 0.0 {
        p
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_sane() {
        let t = std::time::Instant::now();
        let _ = tables();
        eprintln!("tables: {:?}", t.elapsed());
        // Smooth: exact Fresnel.
        let f = fgd_dielectric(1.0, 0.0, 1.5);
        assert!((f - 0.04).abs() < 1e-3, "{f}");
        // Diffuse internal reflectance of glass from inside: about 0.6.
        let r = fgd_dielectric_avg(0.0, 1.0 / 1.5);
        assert!((r - 0.596).abs() < 0.02, "{r}");
        let r = fgd_dielectric_avg(0.0, 1.5);
        assert!((r - 0.092).abs() < 0.01, "{r}");
    }
}
