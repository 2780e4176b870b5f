//! Shared helpers for the physics tests: materials, Monte Carlo means with standard errors,
//! direction helpers.
#![allow(dead_code, clippy::needless_range_loop)]

use layered::api;
use layered::*;
use std::f64::consts::PI;

pub type V3 = [f64; 3];

pub fn material(layers: &[LayeredLayer]) -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    for l in layers {
        assert!(m.push(*l));
    }
    m
}

pub fn dir(theta_deg: f64, phi_deg: f64) -> [f32; 3] {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    [
        (t.sin() * p.cos()) as f32,
        (t.sin() * p.sin()) as f32,
        t.cos() as f32,
    ]
}

pub fn point() -> LayeredShadingPoint {
    LayeredShadingPoint::default()
}

/// Running mean and standard error per channel.
#[derive(Default, Clone, Copy, Debug)]
pub struct Acc {
    pub n: f64,
    pub s: V3,
    pub s2: V3,
}

impl Acc {
    pub fn add(&mut self, v: [f32; 3]) {
        self.n += 1.0;
        for c in 0..3 {
            let x = v[c] as f64;
            self.s[c] += x;
            self.s2[c] += x * x;
        }
    }
    pub fn add_scaled(&mut self, v: [f32; 3], k: f64) {
        self.add([
            (v[0] as f64 * k) as f32,
            (v[1] as f64 * k) as f32,
            (v[2] as f64 * k) as f32,
        ]);
    }
    pub fn mean(&self) -> V3 {
        self.s.map(|x| x / self.n)
    }
    pub fn se(&self) -> V3 {
        let m = self.mean();
        let mut e = [0.0; 3];
        for c in 0..3 {
            let var = (self.s2[c] / self.n - m[c] * m[c]).max(0.0);
            e[c] = (var / (self.n - 1.0).max(1.0)).sqrt();
        }
        e
    }
}

/// Mean of `n` one-path evaluations of f(wi, wo), with its standard error.
pub fn eval_mean(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n: u32, seed: u64) -> (V3, V3) {
    let (f, s) = api::eval(m, &point(), wi, wo, seed, n).expect("eval failed");
    (f.map(|x| x as f64), s.std_error.map(|x| x as f64))
}

/// Directional albedo from `layered_sample` weights: (reflection, transmission) accumulators.
pub fn albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, seed: u64) -> (Acc, Acc) {
    let (mut r, mut t) = (Acc::default(), Acc::default());
    for i in 0..n {
        let s = api::sample(
            m,
            &point(),
            wi,
            seed.wrapping_mul(1_000_003).wrapping_add(i),
        )
        .expect("sample failed");
        let w = s.weight;
        let z = [0.0; 3];
        if s.flags & LAYERED_SAMPLE_REFLECTION != 0 {
            r.add(w);
            t.add(z);
        } else if s.flags & LAYERED_SAMPLE_TRANSMISSION != 0 {
            r.add(z);
            t.add(w);
        } else {
            r.add(z);
            t.add(z);
        }
    }
    (r, t)
}

/// Asserts |a - b| <= k * se + abs_tol per channel, with a message.
pub fn assert_close(what: &str, a: V3, b: V3, se: V3, k: f64, abs_tol: f64) {
    for c in 0..3 {
        let d = (a[c] - b[c]).abs();
        assert!(
            d <= k * se[c] + abs_tol,
            "{what}: channel {c}: {} vs {} differ by {d:.3e} > {k} x se {:.3e} + {abs_tol:.1e}",
            a[c],
            b[c],
            se[c]
        );
    }
}

pub fn coated_diffuse(alpha: f32, albedo: f32) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, alpha),
        LayeredLayer::diffuse([albedo; 3]),
    ])
}

pub fn coated_conductor() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.15),
    ])
}

pub fn three_interfaces() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0, 0.6, 0.3], [0.9, 0.8, 0.95], 0.3),
        LayeredLayer::dielectric(1.3, 0.3),
        LayeredLayer::medium(0.5, [2.0, 2.0, 2.0], [0.7, 0.8, 0.6], -0.2),
        LayeredLayer::diffuse([0.8, 0.6, 0.4]),
    ])
}

/// Glass-like slab with a scattering medium, transmitting into a denser substrate (IOR 1.5).
pub fn transmissive_slab() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.3, 0.2),
        LayeredLayer::medium(0.5, [1.0, 1.0, 1.0], [0.9, 0.9, 0.9], 0.4),
        LayeredLayer::dielectric(1.5, 0.25),
    ])
}

/// Bins of the sphere in (cos theta, phi) for the histogram test.
const NT: usize = 6;
const NP: usize = 4;

pub fn bin_of(w: [f32; 3]) -> usize {
    let ct = (w[2] as f64).clamp(-1.0, 1.0);
    let it = (((ct + 1.0) / 2.0 * (2 * NT) as f64) as usize).min(2 * NT - 1);
    let phi = (w[1] as f64).atan2(w[0] as f64).rem_euclid(2.0 * PI);
    let ip = ((phi / (2.0 * PI) * NP as f64) as usize).min(NP - 1);
    it * NP + ip
}

pub fn sample_matches_eval(name: &str, m: &LayeredMaterial, wi: [f32; 3]) {
    let nbins = 2 * NT * NP;
    // Weighted histogram of layered_sample.
    let ns = 200_000u64;
    let mut h = vec![Acc::default(); nbins];
    for i in 0..ns {
        let s = api::sample(m, &point(), wi, 77_000_000 + i).unwrap();
        // Delta lobes are not part of eval.
        let b = if s.flags != 0 && s.flags & LAYERED_SAMPLE_DELTA == 0 {
            Some(bin_of(s.wo))
        } else {
            None
        };
        for (k, acc) in h.iter_mut().enumerate() {
            acc.add(if Some(k) == b { s.weight } else { [0.0; 3] });
        }
    }
    // Integral of eval * |cos| over each bin, by uniform sampling inside the bin.
    let per_bin = 4000u64;
    let mut rng = layered::rng::Sampler::new(99);
    for k in 0..nbins {
        let (it, ip) = (k / NP, k % NP);
        let (c0, c1) = (
            -1.0 + 2.0 * it as f64 / (2 * NT) as f64,
            -1.0 + 2.0 * (it + 1) as f64 / (2 * NT) as f64,
        );
        let (p0, p1) = (
            2.0 * PI * ip as f64 / NP as f64,
            2.0 * PI * (ip + 1) as f64 / NP as f64,
        );
        let area = (c1 - c0) * (p1 - p0);
        let mut acc = Acc::default();
        for j in 0..per_bin {
            let u = rng.next2();
            let ct = c0 + (c1 - c0) * u[0] as f64;
            let phi = p0 + (p1 - p0) * u[1] as f64;
            let st = (1.0 - ct * ct).max(0.0).sqrt();
            let wo = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
            let (f, _) =
                api::eval(m, &point(), wi, wo, 5_000_000 + k as u64 * per_bin + j, 1).unwrap();
            acc.add_scaled(f, area * ct.abs());
        }
        let se: V3 = std::array::from_fn(|c| (h[k].se()[c].powi(2) + acc.se()[c].powi(2)).sqrt());
        assert_close(
            &format!("{name}: bin {k} (theta {it}, phi {ip})"),
            h[k].mean(),
            acc.mean(),
            se,
            4.5,
            2e-4,
        );
    }
}
