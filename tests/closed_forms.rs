//! Closed forms: a single interface equals the analytic BSDF (written here independently of
//! the library), and a nearly smooth coat over a Lambertian base matches the classical
//! formula f = (1-F(i))(1-F(o)) rho / (pi eta^2 (1 - rho r)), r the internal diffuse
//! reflectance of the coat.

#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use layered::api;
use layered::*;
use std::f64::consts::PI;

#[derive(Clone, Copy)]
struct C(f64, f64);
impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C(
            (self.0 * o.0 + self.1 * o.1) / d,
            (self.1 * o.0 - self.0 * o.1) / d,
        )
    }
    fn sqrt(self) -> C {
        let r = (self.0 * self.0 + self.1 * self.1).sqrt();
        let re = ((r + self.0) / 2.0).sqrt();
        let im = ((r - self.0) / 2.0).sqrt().copysign(self.1);
        C(re, im)
    }
    fn norm2(self) -> f64 {
        self.0 * self.0 + self.1 * self.1
    }
}

/// Fresnel reflectance for a complex relative IOR n (dielectric: imaginary part 0).
fn fresnel(cos_i: f64, n: C) -> f64 {
    let sin2 = 1.0 - cos_i * cos_i;
    let ci = C(cos_i, 0.0);
    let n2 = n.mul(n);
    let t = n2.sub(C(sin2, 0.0)).sqrt();
    let rs = ci.sub(t).div(ci.add(t));
    let rp = n2.mul(ci).sub(t).div(n2.mul(ci).add(t));
    0.5 * (rs.norm2() + rp.norm2())
}

fn ggx_d(cos_h: f64, a: f64) -> f64 {
    let c2 = cos_h * cos_h;
    a * a / (PI * (c2 * (a * a - 1.0) + 1.0).powi(2))
}

fn lambda(cos: f64, a: f64) -> f64 {
    let c2 = cos * cos;
    let tan2 = (1.0 - c2) / c2;
    0.5 * (-1.0 + (1.0 + a * a * tan2).sqrt())
}

fn g2(ci: f64, co: f64, a: f64) -> f64 {
    1.0 / (1.0 + lambda(ci, a) + lambda(co, a))
}

fn v(w: [f32; 3]) -> [f64; 3] {
    w.map(|x| x as f64)
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    a.map(|x| x / l)
}

/// Microfacet reflection BRDF with Fresnel `fr(cos)`.
fn microfacet_reflection(wi: [f64; 3], wo: [f64; 3], a: f64, fr: impl Fn(f64) -> f64) -> f64 {
    let h = normalize([wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]]);
    fr(dot(wi, h)) * ggx_d(h[2], a) * g2(wi[2], wo[2], a) / (4.0 * wi[2] * wo[2])
}

#[test]
fn single_dielectric_reflection_and_transmission() {
    let (eta, a) = (1.5f64, 0.3f64);
    let m = material(&[LayeredLayer::dielectric(eta as f32, a as f32)]);
    for (wi, wo) in [
        (dir(20.0, 0.0), dir(40.0, 160.0)),
        (dir(70.0, 30.0), dir(60.0, 200.0)),
    ] {
        let (f, _) = api::eval(&m, &point(), wi, wo, 1, 1).unwrap();
        let want = microfacet_reflection(v(wi), v(wo), a, |c| fresnel(c, C(eta, 0.0)));
        assert!(
            (f[0] as f64 - want).abs() <= 1e-4 * want,
            "reflection {} vs {want}",
            f[0]
        );
    }
    // Transmission (Walter et al. 2007), light from above (IOR 1) into the glass (IOR eta).
    let wi = v(dir(30.0, 0.0));
    for wo in [[-0.2f32, 0.1, -0.97], [-0.5, -0.3, -0.8]] {
        let wo = v(wo);
        let wo = normalize(wo);
        let mut h = normalize([
            wi[0] + eta * wo[0],
            wi[1] + eta * wo[1],
            wi[2] + eta * wo[2],
        ]);
        if h[2] < 0.0 {
            h = h.map(|x| -x);
        }
        let (ih, oh) = (dot(wi, h), dot(wo, h));
        let denom = ih + eta * oh;
        let want = eta
            * eta
            * (1.0 - fresnel(ih, C(eta, 0.0)))
            * ggx_d(h[2], a)
            * g2(wi[2], wo[2].abs(), a)
            * (ih * oh).abs()
            / (wi[2] * wo[2].abs() * denom * denom);
        let wo32 = wo.map(|x| x as f32);
        let (f, _) = api::eval(&m, &point(), wi.map(|x| x as f32), wo32, 1, 1).unwrap();
        assert!(
            want > 0.0 && (f[0] as f64 - want).abs() <= 1e-4 * want,
            "transmission {} vs {want}",
            f[0]
        );
    }
}

#[test]
fn single_conductor_is_the_microfacet_brdf_with_complex_fresnel() {
    let (eta, k) = ([0.2f32, 0.92, 1.1], [3.91f32, 2.45, 2.14]);
    let a = 0.2f64;
    let m = material(&[LayeredLayer::conductor(eta, k, a as f32)]);
    let (wi, wo) = (dir(35.0, 10.0), dir(50.0, 170.0));
    let (f, _) = api::eval(&m, &point(), wi, wo, 1, 1).unwrap();
    for c in 0..3 {
        let want = microfacet_reflection(v(wi), v(wo), a, |x| {
            fresnel(x, C(eta[c] as f64, k[c] as f64))
        });
        assert!(
            (f[c] as f64 - want).abs() <= 2e-4 * want,
            "channel {c}: {} vs {want}",
            f[c]
        );
    }
    // Conductors see the IOR above them: under an index-1.5 exterior the Fresnel term changes.
    let mut m15 = m;
    m15.exterior_ior = 1.5;
    let (f15, _) = api::eval(&m15, &point(), wi, wo, 1, 1).unwrap();
    let want = microfacet_reflection(v(wi), v(wo), a, |x| {
        fresnel(x, C(eta[0] as f64 / 1.5, k[0] as f64 / 1.5))
    });
    assert!((f15[0] as f64 - want).abs() <= 2e-4 * want);
}

#[test]
fn single_diffuse_is_lambertian() {
    let m = material(&[LayeredLayer::diffuse([0.2, 0.5, 0.9])]);
    let (f, _) = api::eval(&m, &point(), dir(10.0, 0.0), dir(80.0, 90.0), 1, 1).unwrap();
    for (c, rho) in [0.2, 0.5, 0.9].into_iter().enumerate() {
        assert!((f[c] as f64 - rho / PI).abs() < 1e-6);
    }
}

#[test]
fn single_interface_sampling_is_exact() {
    // weight == f |cos| / pdf for every sample, and pdf is the density of the samples.
    for m in [
        material(&[LayeredLayer::dielectric(1.5, 0.25)]),
        material(&[LayeredLayer::conductor(
            [0.2, 0.92, 1.1],
            [3.91, 2.45, 2.14],
            0.3,
        )]),
        material(&[LayeredLayer::diffuse([0.7; 3])]),
    ] {
        let wi = dir(40.0, 20.0);
        for s in 0..2000u64 {
            let x = api::sample(&m, &point(), wi, s).unwrap();
            if x.flags == 0 {
                continue;
            }
            let (f, _) = api::eval(&m, &point(), wi, x.wo, 0, 1).unwrap();
            let p = api::pdf(&m, &point(), wi, x.wo, 0).unwrap();
            assert!((p - x.pdf).abs() <= 1e-4 * p);
            for c in 0..3 {
                let want = f[c] * x.wo[2].abs() / p;
                assert!(
                    (x.weight[c] - want).abs() <= 2e-3 * want.max(1e-3),
                    "weight {} vs {want}",
                    x.weight[c]
                );
            }
        }
    }
}

/// Internal diffuse reflectance of a smooth interface seen from the dense side (eta > 1).
fn internal_diffuse_reflectance(eta: f64) -> f64 {
    let n = 200_000;
    let mut s = 0.0;
    for i in 0..n {
        let mu = (i as f64 + 0.5) / n as f64;
        s += fresnel(mu, C(1.0 / eta, 0.0)) * 2.0 * mu / n as f64;
    }
    s
}

#[test]
fn smooth_coat_over_lambertian_matches_closed_form() {
    let (eta, rho) = (1.5f64, 0.8f64);
    let m = material(&[
        LayeredLayer::dielectric(eta as f32, 0.001),
        LayeredLayer::diffuse([rho as f32; 3]),
    ]);
    let rbar = internal_diffuse_reflectance(eta);
    for (wi, wo) in [
        (dir(10.0, 0.0), dir(30.0, 100.0)),
        (dir(60.0, 0.0), dir(45.0, 250.0)),
    ] {
        let fi = fresnel(wi[2] as f64, C(eta, 0.0));
        let fo = fresnel(wo[2] as f64, C(eta, 0.0));
        let want = (1.0 - fi) * (1.0 - fo) * rho / (PI * eta * eta * (1.0 - rho * rbar));
        let (f, se) = par_eval(&m, wi, wo, 700_000, 3);
        check(
            &format!("coat of alpha 0.001 over Lambertian {wi:?} -> {wo:?}"),
            f,
            [want; 3],
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Anisotropic GGX (alpha_u != alpha_v), written independently in `common::closed::Aniso`.

fn aniso_layer(mut l: LayeredLayer, au: f32, av: f32) -> LayeredLayer {
    l.alpha_u = LayeredParam::constant(au);
    l.alpha_v = LayeredParam::constant(av);
    l
}

const CU: ([f32; 3], [f32; 3]) = ([0.2, 0.92, 1.1], [3.91, 2.45, 2.14]);

/// Direction pairs at azimuths off the axes, so that both roughnesses and their cross terms
/// matter.
fn aniso_pairs() -> [([f32; 3], [f32; 3]); 4] {
    [
        (dir(30.0, 20.0), dir(45.0, 230.0)),
        (dir(60.0, 110.0), dir(20.0, 300.0)),
        (dir(75.0, 45.0), dir(70.0, 200.0)),
        (dir(10.0, 300.0), dir(50.0, 95.0)),
    ]
}

#[test]
fn anisotropic_conductor_is_the_closed_form() {
    for (au, av) in [(0.1f32, 0.4f32), (0.4, 0.1), (0.05, 0.6)] {
        let m = material(&[aniso_layer(
            LayeredLayer::conductor(CU.0, CU.1, 0.1),
            au,
            av,
        )]);
        let g = closed::Aniso {
            ax: au as f64,
            ay: av as f64,
        };
        for (wi, wo) in aniso_pairs() {
            let (f, _) = api::eval(&m, &point(), wi, wo, 1, 1).unwrap();
            for c in 0..3 {
                let want = g.reflection(closed::v(wi), closed::v(wo), |x| {
                    closed::fresnel(x, closed::C(CU.0[c] as f64, CU.1[c] as f64))
                });
                assert!(
                    (f[c] as f64 - want).abs() <= 2e-4 * want,
                    "alpha ({au}, {av}) {wi:?} -> {wo:?} channel {c}: {} vs {want}",
                    f[c]
                );
            }
        }
    }
}

#[test]
fn anisotropic_dielectric_is_the_closed_form() {
    let (au, av) = (0.35f32, 0.08f32);
    let m = material(&[aniso_layer(LayeredLayer::dielectric(1.5, 0.1), au, av)]);
    let g = closed::Aniso {
        ax: au as f64,
        ay: av as f64,
    };
    let mut transmitted = 0;
    for (wi, wo) in aniso_pairs() {
        let (f, _) = api::eval(&m, &point(), wi, wo, 1, 1).unwrap();
        let want = g.reflection(closed::v(wi), closed::v(wo), |x| closed::fresnel_d(x, 1.5));
        assert!(
            (f[0] as f64 - want).abs() <= 2e-4 * want,
            "reflection {wi:?} -> {wo:?}: {} vs {want}",
            f[0]
        );
        // Transmission to the mirror of wo below the surface.
        let wt = [wo[0], wo[1], -wo[2]];
        let (f, _) = api::eval(&m, &point(), wi, wt, 1, 1).unwrap();
        let want = g.transmission(closed::v(wi), closed::v(wt), 1.5);
        assert!(
            (f[0] as f64 - want).abs() <= 2e-4 * want,
            "transmission {wi:?} -> {wt:?}: {} vs {want}",
            f[0]
        );
        transmitted += (want > 0.0) as usize;
    }
    assert!(transmitted >= 2, "too few transmission pairs");
}

/// Midpoint grid over the sphere in (theta, phi): (direction, solid angle) of each cell.
fn sphere_grid(nt: usize, np: usize) -> Vec<([f32; 3], f64)> {
    let mut v = Vec::with_capacity(nt * np);
    for i in 0..nt {
        let t = PI * (i as f64 + 0.5) / nt as f64;
        let w = PI / nt as f64 * 2.0 * PI / np as f64 * t.sin();
        for j in 0..np {
            let p = 2.0 * PI * (j as f64 + 0.5) / np as f64;
            let d = [
                (t.sin() * p.cos()) as f32,
                (t.sin() * p.sin()) as f32,
                t.cos() as f32,
            ];
            v.push((d, w));
        }
    }
    v
}

/// Coarse bins of the sphere for the sampling-distribution test: 12 in theta, 12 in phi.
fn coarse_bin(w: [f32; 3]) -> usize {
    let t = (w[2] as f64).clamp(-1.0, 1.0).acos();
    let p = (w[1] as f64).atan2(w[0] as f64).rem_euclid(2.0 * PI);
    let it = ((t / PI * 12.0) as usize).min(11);
    let ip = ((p / (2.0 * PI) * 12.0) as usize).min(11);
    it * 12 + ip
}

/// A single interface's sampling, exactly: (1) `pdf` is the visible-normal density written
/// independently, (2) the directions `sample` draws follow `pdf` (a chi-square of the counts
/// in 144 bins, with the probability of no sample as one more bin), (3) the mean weight is the
/// quadrature of f |cos| over the sphere within 0.5%.
fn sampling_follows_pdf(name: &str, m: &LayeredMaterial, wi: [f32; 3], g: closed::Aniso) {
    let grid = sphere_grid(600, 1200);
    let nb = 145;
    let (mut prob, mut albedo) = (vec![0.0f64; nb], [0.0f64; 3]);
    let wid = closed::v(wi);
    for (k, (wo, dw)) in grid.iter().enumerate() {
        let p = api::pdf(m, &point(), wi, *wo, 0).unwrap() as f64;
        if k % 97 == 0 && wo[2] > 0.05 {
            // (1) the reflection density D_vis(h) / (4 wi.h), D_vis = G1(wi) (wi.h) D(h) / wi.z
            // (times F for a dielectric, which also transmits).
            let w = closed::v(*wo);
            let h = closed::normalize([wid[0] + w[0], wid[1] + w[1], wid[2] + w[2]]);
            let ih = closed::dot(wid, h);
            let g1 = 1.0 / (1.0 + g.lambda(wid));
            let mut want = g1 * ih * g.d(h) / wid[2] / (4.0 * ih);
            if name.contains("dielectric") {
                want *= closed::fresnel_d(ih, 1.5);
            }
            assert!(
                (p - want).abs() <= 1e-3 * want + 1e-6,
                "{name}: pdf at {wo:?} is {p}, the visible-normal density {want}"
            );
        }
        prob[coarse_bin(*wo)] += p * dw;
        let (f, _) = api::eval(m, &point(), wi, *wo, 0, 1).unwrap();
        for c in 0..3 {
            albedo[c] += f[c] as f64 * (wo[2] as f64).abs() * dw;
        }
    }
    let covered: f64 = prob.iter().sum();
    assert!(covered <= 1.0 + 1e-3, "{name}: pdf integrates to {covered}");
    prob[nb - 1] = (1.0 - covered).max(0.0);
    let n = 400_000u64;
    let s0 = common::stream(1);
    let counts = par_binned(n, nb, |i| {
        let s = api::sample(m, &point(), wi, s0.wrapping_add(i)).unwrap();
        let b = if s.flags & (LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION) == 0 {
            nb - 1
        } else {
            coarse_bin(s.wo)
        };
        Some((b, [1.0, s.weight[0] as f64, s.weight[2] as f64]))
    });
    // (2) Pearson's chi-square over bins expecting at least 20 samples.
    let (mut x2, mut dof, mut worst) = (0.0, 0usize, (0usize, 0.0f64));
    for b in 0..nb {
        let e = prob[b] * n as f64;
        if e >= 20.0 {
            let o = counts.s[b][0];
            let z = (o - e) / e.sqrt();
            x2 += z * z;
            dof += 1;
            if z.abs() > worst.1.abs() {
                worst = (b, z);
            }
        }
    }
    let limit = chi2_quantile(dof as f64 - 1.0, K);
    report(
        &format!("{name}: sampling chi-square"),
        x2 / dof as f64,
        0.0,
    );
    assert!(
        x2 <= limit,
        "{name}: sampled directions do not follow the pdf: chi-square {x2:.1} over {dof} bins \
         > {limit:.1}; worst bin {} (z {:.1})",
        worst.0,
        worst.1
    );
    // (3) The mean weight (channels 0 and 2) against the quadrature of f |cos|.
    let (mean, se) = (counts.total.mean(), counts.total.se());
    check(
        &format!("{name}: sampled albedo vs quadrature"),
        [mean[1], mean[2], mean[2]],
        [albedo[0], albedo[2], albedo[2]],
        [se[1], se[2], se[2]],
        K,
        2e-4,
        AGAINST_CLOSED_FORM,
    );
}

#[test]
fn anisotropic_sampling_follows_the_pdf() {
    let (au, av) = (0.15f32, 0.45f32);
    let g = closed::Aniso {
        ax: au as f64,
        ay: av as f64,
    };
    let conductor = material(&[aniso_layer(
        LayeredLayer::conductor(CU.0, CU.1, 0.1),
        au,
        av,
    )]);
    let dielectric = material(&[aniso_layer(LayeredLayer::dielectric(1.5, 0.1), au, av)]);
    for (wi, what) in [(dir(35.0, 60.0), "35 deg"), (dir(70.0, 150.0), "70 deg")] {
        sampling_follows_pdf(&format!("anisotropic conductor, {what}"), &conductor, wi, g);
        sampling_follows_pdf(
            &format!("anisotropic dielectric, {what}"),
            &dielectric,
            wi,
            g,
        );
    }
}

/// Rotating both directions by 90 degrees about the normal is the same as swapping alpha_u
/// and alpha_v: exactly for a single interface, and within 1% for a layered anisotropic stack.
#[test]
fn rotated_anisotropy_swaps_the_roughnesses() {
    let rot = |w: [f32; 3]| [-w[1], w[0], w[2]];
    let stack = |(tu, tv): (f32, f32), (bu, bv): (f32, f32)| {
        material(&[
            aniso_layer(LayeredLayer::dielectric(1.5, 0.1), tu, tv),
            LayeredLayer::medium(0.3, [0.5, 1.0, 2.0], [0.9; 3], 0.3),
            aniso_layer(LayeredLayer::conductor(CU.0, CU.1, 0.1), bu, bv),
        ])
    };
    let (au, av) = (0.1f32, 0.3f32);
    for (wi, wo) in aniso_pairs() {
        let a = material(&[aniso_layer(
            LayeredLayer::conductor(CU.0, CU.1, 0.1),
            au,
            av,
        )]);
        let b = material(&[aniso_layer(
            LayeredLayer::conductor(CU.0, CU.1, 0.1),
            av,
            au,
        )]);
        let (fa, _) = api::eval(&a, &point(), rot(wi), rot(wo), 1, 1).unwrap();
        let (fb, _) = api::eval(&b, &point(), wi, wo, 1, 1).unwrap();
        for c in 0..3 {
            assert!(
                (fa[c] - fb[c]).abs() <= 1e-5 * fb[c].max(1e-3),
                "{fa:?} vs {fb:?}"
            );
        }
    }
    let (wi, wo) = (dir(40.0, 30.0), dir(35.0, 250.0));
    let (top, base) = ((0.1, 0.3), (0.25, 0.05));
    let swap = |(u, v): (f32, f32)| (v, u);
    let ra = par_eval(&stack(top, base), rot(wi), rot(wo), 1_500_000, 1);
    let rb = par_eval(&stack(swap(top), swap(base)), wi, wo, 1_500_000, 2);
    check_pair("rotated anisotropic stack", ra, rb, K, AGAINST_ESTIMATOR);
    // And the anisotropy is seen at all: without the rotation the two differ.
    let rc = par_eval(&stack(top, base), wi, wo, 100_000, 3);
    assert!(
        (rc.0[0] - rb.0[0]).abs() > 10.0 * (rc.1[0] + rb.1[0]),
        "the stack does not depend on the orientation: {:?} vs {:?}",
        rc.0,
        rb.0
    );
}
