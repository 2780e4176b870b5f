//! Homogeneous media between interfaces: the phase function (Henyey-Greenstein, or SGGX
//! microflakes with direction-dependent extinction, `crate::sggx`) and unbiased chromatic
//! free-flight sampling.
//!
//! Every direction-dependent quantity of a slab goes through its methods: `sigma_t_along`
//! (extinction of light travelling along a direction), `transmittance`, `fly`, `phase` and
//! `sample_phase`. For a Henyey-Greenstein slab they are the direction-independent formulas
//! (bit for bit what they were before SGGX); the estimators need not know which kind a slab is.
//!
//! Free flight with RGB sigma_t: the distance is drawn from one channel chosen with probability
//! proportional to the path throughput, and the weight divides by the *mixture* density over
//! all channels (one-sample MIS over channels), so every channel stays unbiased even when it
//! was not the one sampled.

use glam::Vec3;
use std::f32::consts::PI;

use crate::sggx::Sggx;
use crate::Rgb;

/// The phase function of a slab.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Henyey-Greenstein with asymmetry `g`; the extinction is `sigma_t` in every direction.
    Hg(f32),
    /// SGGX specular microflakes; the extinction along `w` is `sigma_t * sigma(w)`.
    Sggx(Sggx),
}

/// One homogeneous slab of a gap, in depth units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub thickness: f32,
    /// Extinction (for SGGX: along the direction of largest projected area).
    pub sigma_t: Rgb,
    pub albedo: Rgb,
    pub phase: Phase,
    /// False for a purely absorbing slab (albedo 0): it only attenuates.
    pub scatters: bool,
}

/// Henyey-Greenstein density for the cosine between propagation directions.
#[inline]
pub fn hg(cos: f32, g: f32) -> f32 {
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * d * d.sqrt().max(1e-20))
}

/// Phase function value for light arriving from `a` (pointing back to where it came from) and
/// leaving along `b`.
#[inline]
pub fn phase(a: Vec3, b: Vec3, g: f32) -> f32 {
    hg(-a.dot(b), g)
}

/// Samples an outgoing direction around the propagation direction `dir` (exact HG sampling,
/// so the weight is 1).
pub fn sample_hg(dir: Vec3, g: f32, u: [f32; 2]) -> Vec3 {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u[0]
    } else {
        let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u[0]);
        ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
    };
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    let f = crate::frame::Frame::around(dir);
    f.from_local(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
        .normalize()
}

/// `exp(-tau)` per channel, with one exponential when the channels are equal (grey media, the
/// common case), else the three in one pass (`exp3`).
#[inline]
pub fn attenuation(tau: Rgb) -> Rgb {
    if tau.x == tau.y && tau.x == tau.z {
        Rgb::splat((-tau.x).exp())
    } else {
        crate::exp3::exp3(-tau)
    }
}

/// Outcome of a free flight over a segment of length `len` (distance along the ray).
pub enum Flight {
    /// Collision at distance `t`; `weight` = sigma_s T(t) / p(t) per channel.
    Scatter { t: f32, weight: Rgb },
    /// No collision; `weight` = T(len) / P(no collision) per channel.
    Pass { weight: Rgb },
}

impl Slab {
    /// Reflectance and transmittance of the slab for diffuse light (Kubelka-Munk with the
    /// absorption K = 2 sigma_a and the scattering S = sigma_s (1 - g)), or without scattering
    /// for light crossing along the normal: a crude estimate, for choosing strategies
    /// (`Stack::entry_albedo`), never for values.
    pub fn diffuse_rt(&self) -> (Rgb, Rgb) {
        let g = match self.phase {
            Phase::Hg(g) => g,
            Phase::Sggx(_) => 0.0,
        };
        let albedo = if self.scatters {
            self.albedo
        } else {
            Rgb::ZERO
        };
        let k = 2.0 * self.sigma_t * (Rgb::ONE - albedo) * self.thickness;
        let s = self.sigma_t * albedo * ((1.0 - g) * self.thickness);
        let one = |k: f32, s: f32| -> (f32, f32) {
            if !(s > 1e-4) {
                // Without scattering, light that entered near the normal crosses once.
                return (0.0, (-0.5 * k).exp());
            }
            let a = 1.0 + k / s;
            let b = (a * a - 1.0).max(0.0).sqrt();
            if b < 1e-4 {
                // No absorption: R + T = 1.
                return (s / (1.0 + s), 1.0 / (1.0 + s));
            }
            // sinh and cosh of b s through e = exp(-b s), which cannot overflow.
            let e = (-b * s).exp();
            let d = a * (1.0 - e * e) + b * (1.0 + e * e);
            ((1.0 - e * e) / d, 2.0 * b * e / d)
        };
        let (r0, t0) = one(k.x, s.x);
        let (r1, t1) = one(k.y, s.y);
        let (r2, t2) = one(k.z, s.z);
        (Rgb::new(r0, r1, r2), Rgb::new(t0, t1, t2))
    }

    /// Whether the extinction depends on the direction (an SGGX slab).
    #[inline(always)]
    pub fn is_anisotropic(&self) -> bool {
        matches!(self.phase, Phase::Sggx(_))
    }

    /// `sigma_t(w) / sigma_t`: the projected area of the flakes along `w`, 1 for
    /// Henyey-Greenstein.
    #[inline(always)]
    pub fn extinction_scale(&self, w: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(_) => 1.0,
            Phase::Sggx(d) => d.sigma(w),
        }
    }

    /// Extinction of light travelling along `dir` (either sense).
    #[inline(always)]
    pub fn sigma_t_along(&self, dir: Vec3) -> Rgb {
        match &self.phase {
            Phase::Hg(_) => self.sigma_t,
            Phase::Sggx(d) => self.sigma_t * d.sigma(dir),
        }
    }

    /// Phase function for light arriving from `a` (pointing back to where it came from) and
    /// leaving along `b`, normalised over `b`.
    #[inline(always)]
    pub fn phase(&self, a: Vec3, b: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(g) => phase(a, b, *g),
            Phase::Sggx(d) => d.phase(a, b),
        }
    }

    /// The phase function for light arriving from `a`, for several leaving directions (a
    /// vertex's connections and its sampled direction's density): what depends on `a` alone,
    /// an SGGX medium's projected area, is computed once.
    #[inline(always)]
    pub fn phase_from(&self, a: Vec3) -> PhaseFrom<'_> {
        let sigma = match &self.phase {
            Phase::Hg(_) => 1.0,
            Phase::Sggx(d) => d.sigma(a),
        };
        PhaseFrom {
            phase: &self.phase,
            a,
            sigma,
        }
    }

    /// Samples the direction after a collision of light propagating along `dir`, exactly by
    /// the phase function (weight 1).
    #[inline(always)]
    pub fn sample_phase(&self, dir: Vec3, u: [f32; 2]) -> Vec3 {
        match &self.phase {
            Phase::Hg(g) => sample_hg(dir, *g, u),
            Phase::Sggx(d) => d.sample(dir, u),
        }
    }

    /// Mean cosine of the scattering angle of light propagating along `dir`: `g` for
    /// Henyey-Greenstein (whatever the direction).
    pub fn mean_cosine(&self, dir: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(g) => *g,
            Phase::Sggx(d) => d.mean_cosine(dir),
        }
    }

    /// Transmittance over a distance `dist` travelled along `dir`.
    #[inline]
    pub fn transmittance(&self, dist: f32, dir: Vec3) -> Rgb {
        attenuation(self.sigma_t_along(dir) * dist)
    }

    /// The weights of a walk's chromatic free flight with throughput `beta` (its channel
    /// probabilities, `channel_mixture`): `beta sqrt(albedo)`, the geometric mean of the
    /// throughput before the flight and after a collision. With the first, the throughput of
    /// a flight that passes keeps its sum over the channels whatever the flight's length; with
    /// the second, that of a collision (the sum of `beta albedo`); in between, a channel the
    /// medium absorbs draws fewer of the flights of the channels that go on. Measured per
    /// channel against the first (relative variance of one eval path, the time the same;
    /// docs/benchmarks.md 0.4.4): the coffee machine 1.3x in R, 1.1-1.36x in G but at grazing
    /// 0.82x, 0.7-1.0x in B (where it leads the random walk 9-15x), the mugs, car paint and the
    /// red mugs 0.98-1.36x, the random walk and `layered_sample`'s weights alike.
    #[inline]
    pub fn mixture(&self, beta: Rgb) -> Rgb {
        beta * self.albedo.abs().sqrt()
    }

    /// Samples a free flight over the distance `len` along `dir`, with channel probabilities
    /// proportional to `mix` (`mixture`, or any weights: the flight's weights divide by the
    /// density of the mixture it sampled).
    #[inline]
    pub fn fly(&self, len: f32, mix: Rgb, dir: Vec3, u: [f32; 2]) -> Flight {
        if !self.scatters {
            return Flight::Pass {
                weight: self.transmittance(len, dir),
            };
        }
        // The projected area scales every channel alike: grey stays grey.
        let s = self.sigma_t_along(dir);
        if s.x == s.y && s.x == s.z {
            // Grey extinction: the channel choice does not matter and the weights are exact
            // (albedo on a collision, 1 when passing), no exponential needed.
            let t = if s.x > 0.0 {
                -(1.0 - u[1]).ln() / s.x
            } else {
                f32::INFINITY
            };
            return if t < len {
                Flight::Scatter {
                    t,
                    weight: self.albedo,
                }
            } else {
                Flight::Pass { weight: Rgb::ONE }
            };
        }
        let p = channel_mixture(mix);
        let c = if u[0] < p.x {
            s.x
        } else if u[0] < p.x + p.y {
            s.y
        } else {
            s.z
        };
        let t = if c > 0.0 {
            -(1.0 - u[1]).ln() / c
        } else {
            f32::INFINITY
        };
        if t < len {
            let tr = attenuation(s * t);
            let pdf = (p * s * tr).element_sum();
            Flight::Scatter {
                t,
                weight: safe_div(self.albedo * s * tr, pdf),
            }
        } else {
            let tr = attenuation(s * len);
            Flight::Pass {
                weight: safe_div(tr, (p * tr).element_sum()),
            }
        }
    }
}

/// `Slab::phase` from one arriving direction (`Slab::phase_from`).
#[derive(Clone, Copy)]
pub struct PhaseFrom<'a> {
    phase: &'a Phase,
    a: Vec3,
    /// The SGGX projected area along `a` (1 for Henyey-Greenstein).
    sigma: f32,
}

impl PhaseFrom<'_> {
    /// `Slab::phase(a, b)`.
    #[inline(always)]
    pub fn eval(&self, b: Vec3) -> f32 {
        match self.phase {
            Phase::Hg(g) => phase(self.a, b, *g),
            Phase::Sggx(d) => d.phase_sigma(self.a, self.sigma, b),
        }
    }
}

/// The channel probabilities of a chromatic free flight (`Slab::fly`): proportional to the
/// weights `beta`, uniform where they are all zero.
#[inline]
pub fn channel_mixture(beta: Rgb) -> Rgb {
    let b = beta.abs();
    let sum = b.x + b.y + b.z;
    if sum > 0.0 {
        b / sum
    } else {
        Rgb::splat(1.0 / 3.0)
    }
}

/// `v / d`, or 0 where the density underflowed (the event then has probability 0 in exact
/// arithmetic, so dropping it keeps the estimator unbiased).
#[inline]
fn safe_div(v: Rgb, d: f32) -> Rgb {
    if d > 0.0 {
        v / d
    } else {
        Rgb::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Sampler;
    use crate::sggx;
    use crate::test_util::{check, seed, Mean, K};

    fn slab(phase: Phase, sigma_t: Rgb) -> Slab {
        Slab {
            thickness: 1.0,
            sigma_t,
            albedo: Rgb::new(0.9, 0.5, 0.2),
            phase,
            scatters: true,
        }
    }

    #[test]
    fn henyey_greenstein_slabs_are_the_direction_free_formulas() {
        let s = slab(Phase::Hg(0.4), Rgb::new(1.0, 2.0, 3.0));
        let (a, b) = (
            Vec3::new(0.3, 0.2, 0.93).normalize(),
            Vec3::new(-0.5, 0.1, 0.86),
        );
        let b = b.normalize();
        assert_eq!(s.phase(a, b), phase(a, b, 0.4));
        assert_eq!(
            s.sample_phase(-a, [0.3, 0.7]),
            sample_hg(-a, 0.4, [0.3, 0.7])
        );
        assert_eq!(s.sigma_t_along(a), s.sigma_t);
        assert_eq!(s.transmittance(0.7, a), attenuation(s.sigma_t * 0.7));
        assert!(!s.is_anisotropic());
    }

    /// Chromatic free flight along a direction: the pass weight averages to the transmittance
    /// exp(-sigma_t sigma(w) len), the collision weight to albedo (1 - transmittance).
    #[test]
    fn sggx_free_flight_uses_the_extinction_along_the_direction() {
        let d = sggx::Sggx::new(&sggx::fibre(Vec3::X, 0.2));
        let s = slab(Phase::Sggx(d), Rgb::new(0.5, 1.0, 2.0));
        assert!(s.is_anisotropic());
        let mut rng = Sampler::new(11);
        for w in [Vec3::X, Vec3::Z, Vec3::new(0.7, 0.2, -0.68).normalize()] {
            let len = 0.8;
            let t = (-s.sigma_t * d.sigma(w) * len).exp();
            assert!((s.transmittance(len, w) - t).abs().max_element() < 1e-6);
            let n = 200_000;
            // Sums and sums of squares of the pass and collision weights.
            let mut acc = [Rgb::ZERO; 4];
            for _ in 0..n {
                let (p, c) = match s.fly(len, Rgb::ONE, w, rng.next2()) {
                    Flight::Pass { weight } => (weight, Rgb::ZERO),
                    Flight::Scatter { t, weight } => {
                        assert!(t < len);
                        (Rgb::ZERO, weight)
                    }
                };
                acc[0] += p;
                acc[1] += p * p;
                acc[2] += c;
                acc[3] += c * c;
            }
            let k = 1.0 / n as f32;
            let se = |s: Rgb, s2: Rgb| ((s2 * k - s * s * k * k) * k).max(Rgb::ZERO).sqrt();
            let want = s.albedo * (Rgb::ONE - t);
            let (pass, coll) = (acc[0] * k, acc[2] * k);
            let (se_p, se_c) = (se(acc[0], acc[1]), se(acc[2], acc[3]));
            for c in 0..3 {
                assert!(
                    (pass[c] - t[c]).abs() < 4.5 * se_p[c],
                    "{w}: pass {pass} vs {t}"
                );
                assert!(
                    (coll[c] - want[c]).abs() < 4.5 * se_c[c],
                    "{w}: collided {coll} vs {want}"
                );
            }
        }
    }

    /// `2 pi` times the integral over the cosine of `f(mu) hg(mu, g)`, midpoint rule in f64
    /// (200k intervals: the sharpest lobe below, g = 0.95, is ~1e-3 wide in mu).
    fn hg_moment(g: f32, f: impl Fn(f64) -> f64) -> f64 {
        let n = 200_000;
        let h = 2.0 / n as f64;
        let mut s = 0.0;
        for i in 0..n {
            let mu = -1.0 + (i as f64 + 0.5) * h;
            s += f(mu) * f64::from(hg(mu as f32, g)) * h;
        }
        2.0 * std::f64::consts::PI * s
    }

    /// Henyey-Greenstein is a density over the sphere, with mean cosine g and second moment
    /// (1 + 2 g^2) / 3 (its Legendre coefficients are g^l), by quadrature.
    #[test]
    fn henyey_greenstein_is_normalised() {
        for g in [-0.7, -0.3, 0.0, 0.5, 0.85, 0.95] {
            let norm = hg_moment(g, |_| 1.0);
            let m1 = hg_moment(g, |mu| mu);
            let m2 = hg_moment(g, |mu| mu * mu);
            let g64 = f64::from(g);
            assert!((norm - 1.0).abs() < 2e-4, "g {g}: integrates to {norm}");
            assert!((m1 - g64).abs() < 2e-4, "g {g}: mean cosine {m1}");
            let want = (1.0 + 2.0 * g64 * g64) / 3.0;
            assert!(
                (m2 - want).abs() < 2e-4,
                "g {g}: second moment {m2} vs {want}"
            );
        }
    }

    /// `sample_hg` draws from `hg`: the sampled cosines to the propagation direction have the
    /// density's first two moments (by quadrature of `hg`), the azimuth is uniform (no mean
    /// off the axis) and directions are unit. 800k samples: each moment check detects a 1%
    /// bias (the hardest, the mean cosine at g = -0.3, needs ~700k).
    #[test]
    fn henyey_greenstein_sampling_matches_its_density() {
        let dirs = [Vec3::new(0.3, -0.5, 0.8).normalize(), -Vec3::Z];
        for (k, g) in [-0.3f32, 0.0, 0.5, 0.85].into_iter().enumerate() {
            let dir = dirs[k % 2];
            let f = crate::frame::Frame::around(dir);
            let mut rng = Sampler::new(seed(400 + k as u64));
            let (mut m1, mut m2) = (Mean::default(), Mean::default());
            let mut side = [Mean::default(); 2];
            for _ in 0..800_000 {
                let b = sample_hg(dir, g, rng.next2());
                assert!((b.length() - 1.0).abs() < 1e-5, "{b}");
                let l = f.to_local(b);
                m1.add(f64::from(l.z));
                m2.add(f64::from(l.z * l.z));
                side[0].add(f64::from(l.x));
                side[1].add(f64::from(l.y));
            }
            if g != 0.0 {
                check(
                    &format!("HG g {g}: mean cosine"),
                    &m1,
                    hg_moment(g, |mu| mu),
                    0.0,
                );
            } else {
                assert!(
                    m1.mean().abs() <= K * m1.se(),
                    "g 0: mean cosine {}",
                    m1.mean()
                );
            }
            check(
                &format!("HG g {g}: mean squared cosine"),
                &m2,
                hg_moment(g, |mu| mu * mu),
                0.0,
            );
            for s in side {
                assert!(
                    s.mean().abs() <= K * s.se(),
                    "g {g}: mean off the axis {}",
                    s.mean()
                );
            }
        }
    }

    /// Free flight over a segment: the probability of passing is the transmittance, and the
    /// collision density integrates over each half of the segment to what the medium
    /// scatters there, `albedo (T(t0) - T(t1))` per channel, for a grey medium (exact weights)
    /// and for a chromatic one whose channel is chosen by a coloured throughput (the weights
    /// divide by the mixture density over channels), also where the mixture never picks a
    /// channel. 1.5M flights: each check detects a 1% bias.
    #[test]
    fn free_flight_matches_its_density() {
        let len = 1.0;
        let albedo = Rgb::new(0.9, 0.6, 0.4);
        // The walks' mixture (`Slab::mixture`), and one that never picks G (albedo 0 there).
        let cases = [
            (Rgb::splat(1.3), Rgb::ONE, albedo),
            (Rgb::new(0.4, 1.0, 2.0), Rgb::new(1.0, 0.6, 0.3), albedo),
            (
                Rgb::new(0.4, 1.0, 2.0),
                Rgb::new(1.0, 0.6, 0.3),
                Rgb::new(0.9, 0.0, 0.4),
            ),
        ];
        for (k, (sigma_t, beta, albedo)) in cases.into_iter().enumerate() {
            let s = Slab {
                thickness: len,
                sigma_t,
                albedo,
                phase: Phase::Hg(0.3),
                scatters: true,
            };
            let beta = s.mixture(beta);
            let dir = Vec3::new(0.2, 0.1, -0.97).normalize();
            let mut rng = Sampler::new(seed(500 + k as u64));
            // Per channel: passing, colliding in the first half, in the second half.
            let mut acc = [[Mean::default(); 3]; 3];
            for _ in 0..1_500_000 {
                let (event, w) = match s.fly(len, beta, dir, rng.next2()) {
                    Flight::Pass { weight } => (0, weight),
                    Flight::Scatter { t, weight } => {
                        assert!((0.0..len).contains(&t), "{t}");
                        (if t < 0.5 * len { 1 } else { 2 }, weight)
                    }
                };
                for c in 0..3 {
                    for (e, m) in acc[c].iter_mut().enumerate() {
                        m.add(if e == event { f64::from(w[c]) } else { 0.0 });
                    }
                }
            }
            for c in 0..3 {
                let t = |x: f64| (-f64::from(sigma_t[c]) * x).exp();
                let a = f64::from(s.albedo[c]);
                let len = f64::from(len);
                let want = [
                    t(len),
                    a * (1.0 - t(0.5 * len)),
                    a * (t(0.5 * len) - t(len)),
                ];
                for (e, w) in want.into_iter().enumerate() {
                    if w == 0.0 {
                        // A channel that does not scatter never gets a collision weight.
                        assert_eq!(acc[c][e].mean(), 0.0, "flight case {k}, channel {c}");
                        continue;
                    }
                    check(
                        &format!("flight case {k}, channel {c}, event {e}"),
                        &acc[c][e],
                        w,
                        0.0,
                    );
                }
            }
        }
    }
}
