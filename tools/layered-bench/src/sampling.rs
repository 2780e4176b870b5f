//! `layered_sample` statistics per material: absorbed samples, the weight's relative variance,
//! the albedo and the cost per call.

use layered::LayeredShadingPoint;
use layered_bench::clock::cpu_now;
use layered_bench::dir;

use crate::inputs::Material;

/// `layered_sample` on one material at one incidence: the fraction of calls that return no
/// sample (absorbed), the relative variance of the weight per channel (E[w^2]/E[w]^2 - 1, what
/// a renderer's BSDF-sampled continuation carries), the albedo and the CPU time per call.
pub struct SampleStats {
    pub material: String,
    pub theta: f64,
    pub none: f64,
    pub rel_var: [f64; 3],
    pub albedo: [f64; 3],
    pub ns: f64,
}

/// `n` `layered_sample` calls (seeds 0..n) at incidence `theta` (degrees, azimuth 0).
pub fn sample_stats(mat: &Material, theta: f64, n: u64) -> SampleStats {
    let wi = dir(theta, 0.0);
    let p = LayeredShadingPoint::default();
    let (mut none, mut s1, mut s2) = (0u64, [0f64; 3], [0f64; 3]);
    let t0 = cpu_now();
    for seed in 0..n {
        let w = match layered::api::sample(&mat.m, &p, wi, seed) {
            Ok(s) => s.weight,
            Err(_) => [0.0; 3],
        };
        none += (w == [0.0; 3]) as u64;
        for c in 0..3 {
            s1[c] += w[c] as f64;
            s2[c] += (w[c] as f64).powi(2);
        }
    }
    let ns = (cpu_now() - t0) / n as f64 * 1e9;
    let k = n as f64;
    SampleStats {
        material: mat.name.clone(),
        theta,
        none: none as f64 / k,
        rel_var: std::array::from_fn(|c| {
            let m = s1[c] / k;
            if m > 0.0 {
                s2[c] / k / (m * m) - 1.0
            } else {
                0.0
            }
        }),
        albedo: std::array::from_fn(|c| s1[c] / k),
        ns,
    }
}
