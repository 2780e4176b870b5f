mod common;
use common::*;
use layered::api;
use std::f64::consts::PI;
fn integ(
    m: &layered::LayeredMaterial,
    wi: [f32; 3],
    nt: usize,
    np: usize,
    seed: Option<u64>,
) -> f64 {
    let mut rng = layered::rng::Sampler::new(seed.unwrap_or(0));
    let mut sum = 0.0;
    for i in 0..nt {
        for j in 0..np {
            let u = if seed.is_some() {
                let u = rng.next2();
                [u[0] as f64, u[1] as f64]
            } else {
                [0.5, 0.5]
            };
            let ct = -1.0 + 2.0 * (i as f64 + u[0]) / nt as f64;
            let st = (1.0 - ct * ct).max(0.0).sqrt();
            let phi = 2.0 * PI * (j as f64 + u[1]) / np as f64;
            let wo = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
            sum += api::pdf(m, &point(), wi, wo, 0).unwrap() as f64;
        }
    }
    sum * 4.0 * PI / (nt * np) as f64 - 1.0
}
#[test]
fn probe() {
    let m = coated_diffuse(0.02, 0.8);
    let wi = dir(80.0, 15.0);
    eprintln!(
        "PROBE mid 2000x1000 {:.3e}",
        integ(&m, wi, 2000, 1000, None)
    );
    eprintln!(
        "PROBE mid 4000x4000 {:.3e}",
        integ(&m, wi, 4000, 4000, None)
    );
    eprintln!(
        "PROBE jit 4000x4000 {:.3e}",
        integ(&m, wi, 4000, 4000, Some(3))
    );
}
