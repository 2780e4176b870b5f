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
        let (f, se) = eval_mean(&m, wi, wo, 200_000, 3);
        assert_close(
            "smooth coat over Lambertian",
            f,
            [want; 3],
            se,
            4.0,
            0.005 * want,
        );
    }
}
