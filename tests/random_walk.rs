//! The random-walk baseline (pbrt-v4's LayeredBxDF, `estimator/random_walk.rs`) against the
//! other two unbiased estimators, energy conservation and reciprocity. Agreement tests are
//! sized so that a 1% bias is at least 4 standard errors of the difference, and pass at other
//! seeds (`RW_SEED=N cargo test --test random_walk`).

mod common;

use common::*;
use layered::*;

fn with(mut m: LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    m.estimator = e as u32;
    m
}

/// Seed offset, so the statistical tests can be rerun at other seeds.
fn seed() -> u64 {
    std::env::var("RW_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// Mean and standard error of `e` on `m`, with paths in batches until the relative standard
/// error is below `rel` in every channel with light (or `cap` paths).
fn converged(
    m: &LayeredMaterial,
    e: LayeredEstimator,
    wi: [f32; 3],
    wo: [f32; 3],
    rel: f64,
    cap: u32,
    s: u64,
) -> (V3, V3) {
    let m = with(*m, e);
    let batch = 20_000u32;
    let (mut sum, mut sum_se2, mut k) = ([0.0; 3], [0.0; 3], 0u32);
    loop {
        let (f, se) = eval_mean(
            &m,
            wi,
            wo,
            batch,
            s.wrapping_mul(7919).wrapping_add(k as u64),
        );
        k += 1;
        for c in 0..3 {
            sum[c] += f[c];
            sum_se2[c] += se[c] * se[c];
        }
        let n = k as f64;
        let mean = sum.map(|x| x / n);
        let se = sum_se2.map(|x| x.sqrt() / n);
        let done = (0..3).all(|c| mean[c] <= 1e-7 || se[c] <= rel * mean[c]);
        if done || k * batch >= cap {
            return (mean, se);
        }
    }
}

/// The random walk against `other` on one case: within `k` combined standard errors, and
/// sensitive to a 1% bias at 4 of them (in the brightest channel).
fn agree(
    name: &str,
    m: &LayeredMaterial,
    other: LayeredEstimator,
    wi: [f32; 3],
    wo: [f32; 3],
    k: f64,
) {
    agree_to(name, m, other, (wi, wo), k, (0.0017, 0.01));
}

/// `agree` with each estimator run to relative standard error `rel` (or 30M paths) and
/// sensitive to a relative bias `bias` at 4 combined standard errors.
fn agree_to(
    name: &str,
    m: &LayeredMaterial,
    other: LayeredEstimator,
    (wi, wo): ([f32; 3], [f32; 3]),
    k: f64,
    (rel, bias): (f64, f64),
) {
    let s = seed();
    let cap = if rel < 0.0017 { 30_000_000 } else { 6_000_000 };
    let (fr, er) = converged(m, LayeredEstimator::RandomWalk, wi, wo, rel, cap, 100 + s);
    let (fo, eo) = converged(m, other, wi, wo, rel, cap, 200 + s);
    let se: V3 = std::array::from_fn(|c| (er[c] * er[c] + eo[c] * eo[c]).sqrt());
    let c = (0..3).max_by(|&a, &b| fo[a].total_cmp(&fo[b])).unwrap();
    eprintln!("{name}: rw {fr:?} ± {er:?}, {other:?} {fo:?} ± {eo:?}");
    assert!(fo[c] > 0.0, "{name}: f = 0");
    assert!(
        4.0 * se[c] <= bias * fo[c],
        "{name}: not sensitive to a {}% bias: se {:.2e} for f {:.4e}",
        bias * 100.0,
        se[c],
        fo[c]
    );
    assert_close(name, fr, fo, se, k, 1e-7);
}

fn scattering_over_conductor() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0, 0.6, 0.3], [0.9, 0.8, 0.95], 0.5),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3),
    ])
}

#[test]
fn agrees_on_coated_diffuse() {
    let m = coated_diffuse(0.2, 0.8);
    agree(
        "coated diffuse / uni",
        &m,
        LayeredEstimator::Unidirectional,
        dir(25.0, 0.0),
        dir(40.0, 150.0),
        4.5,
    );
    agree(
        "coated diffuse / bi",
        &m,
        LayeredEstimator::Bidirectional,
        dir(60.0, 10.0),
        dir(15.0, 90.0),
        4.5,
    );
}

#[test]
fn agrees_on_coated_conductor() {
    let m = coated_conductor();
    agree(
        "coated conductor / uni",
        &m,
        LayeredEstimator::Unidirectional,
        dir(30.0, 0.0),
        dir(35.0, 170.0),
        4.5,
    );
    agree(
        "coated conductor / bi",
        &m,
        LayeredEstimator::Bidirectional,
        dir(30.0, 0.0),
        dir(50.0, 60.0),
        4.5,
    );
}

#[test]
fn agrees_with_a_scattering_medium_between() {
    let m = scattering_over_conductor();
    agree(
        "medium / uni",
        &m,
        LayeredEstimator::Unidirectional,
        [0.3, 0.1, 0.9],
        [-0.2, 0.3, 0.8],
        4.5,
    );
    agree(
        "medium / bi",
        &m,
        LayeredEstimator::Bidirectional,
        dir(50.0, 0.0),
        dir(20.0, 100.0),
        4.5,
    );
}

#[test]
fn agrees_on_a_transmissive_stack() {
    let m = transmissive_slab();
    let u = LayeredEstimator::Unidirectional;
    agree(
        "slab reflection",
        &m,
        u,
        dir(30.0, 0.0),
        dir(45.0, 120.0),
        4.5,
    );
    agree(
        "slab transmission",
        &m,
        u,
        dir(30.0, 0.0),
        [0.2, -0.3, -0.85],
        4.5,
    );
    agree(
        "slab from below",
        &m,
        LayeredEstimator::Bidirectional,
        [0.1, 0.2, -0.9],
        dir(40.0, 300.0),
        4.5,
    );
}

/// A thin scattering slab over a Lambertian base under a rough coat (the table's stack, with
/// more of its value in the slab): most entered light crosses the slab, so the first
/// collision's expectation and the walk's base connections share the value; and the grazing
/// pair, where the coat's reflection dominates.
#[test]
fn agrees_over_thin_scattering_gaps() {
    let thin = material(&[
        LayeredLayer::dielectric(1.5, 0.5),
        LayeredLayer::medium(0.1, [2.4, 2.0, 1.6], [0.7; 3], 0.0),
        LayeredLayer::diffuse([0.6, 0.4, 0.2]),
    ]);
    let u = LayeredEstimator::Unidirectional;
    agree("thin slab", &thin, u, dir(20.0, 0.0), dir(50.0, 120.0), 4.5);
    agree(
        "thin slab, normal",
        &thin,
        u,
        dir(0.0, 0.0),
        dir(5.0, 90.0),
        4.5,
    );
    agree(
        "thin slab, grazing",
        &thin,
        u,
        dir(85.0, 0.0),
        dir(80.0, 180.0),
        4.5,
    );
}

/// A thinner slab (scattering depth 0.096 < `THIN_DEPTH`) over a Lambertian base draws two
/// samples of the exit link (`THIN_EXIT_SAMPLES`); their MIS against the base's sampled
/// direction counts that direction's chance to cross the slab without a collision, as the
/// transmission connection at the coat does. Counting it on one side only biases f by about
/// -0.4% under this very rough coat (whose lobe overlaps the base's most), so the test is
/// sized to detect a 0.25% bias at 4 standard errors (a million paths or so each).
#[test]
fn agrees_with_thin_exit_samples() {
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.8),
        LayeredLayer::medium(0.08, [1.2; 3], [0.7; 3], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    agree_to(
        "thin slab, two exit samples",
        &m,
        LayeredEstimator::Unidirectional,
        (dir(40.0, 0.0), dir(60.0, 180.0)),
        4.5,
        (0.0004, 0.0025),
    );
}

/// Gaps that do not scatter, where the unidirectional chain draws several samples of the
/// direction under the exit interface (`exit_samples`): an absorbing gap over a Lambertian
/// base, narrow lobes over an absorbing gap (the roulette's floor, `peak_potential`), and a
/// clear gap between two rough dielectrics seen in transmission (exit below).
#[test]
fn agrees_over_gaps_without_scattering() {
    let absorbing = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [0.2, 0.8, 2.0], [0.0; 3], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    let u = LayeredEstimator::Unidirectional;
    agree(
        "absorbing gap",
        &absorbing,
        u,
        dir(0.0, 0.0),
        dir(10.0, 0.0),
        4.5,
    );
    agree(
        "absorbing gap, oblique",
        &absorbing,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    // Narrow lobes over an absorbing gap, where the roulette keeps paths by the base's peak
    // connection (`peak_potential`).
    let narrow = material(&[
        LayeredLayer::dielectric(1.5, 0.02),
        LayeredLayer::medium(1.0, [0.2, 1.0, 3.0], [0.0; 3], 0.0),
        LayeredLayer::conductor([0.2, 0.924, 1.102], [3.912, 2.452, 2.142], 0.03),
    ]);
    agree(
        "narrow lobes, oblique",
        &narrow,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    agree(
        "narrow lobes, off-specular",
        &narrow,
        u,
        dir(30.0, 0.0),
        dir(40.0, 90.0),
        4.5,
    );
    let clear = material(&[
        LayeredLayer::dielectric(1.3, 0.2),
        LayeredLayer::dielectric(1.5, 0.3),
    ]);
    agree(
        "clear gap, through",
        &clear,
        u,
        dir(30.0, 0.0),
        dir(145.0, 185.0),
        4.5,
    );
    agree(
        "clear gap, reflected",
        &clear,
        u,
        dir(20.0, 0.0),
        dir(35.0, 160.0),
        4.5,
    );
}

/// Light entering through the exit interface over a gap without scattering onto a glossy
/// base: the entry's refraction is drawn as often as the exit link (`split_entry`), its
/// base connections and the walk's exit sharing the MIS weights; from above over a metal
/// (clear and absorbing gaps, a rough coat over a rough metal) and from below a rough
/// dielectric pair (the exit below); and
/// near grazing onto a Lambertian base, whose connections the refractions share, entering
/// along either direction (off the top's reflection lobe, so the light from below is nearly
/// all of f).
#[test]
fn agrees_on_split_entries() {
    let u = LayeredEstimator::Unidirectional;
    let lacquer = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [0.1, 0.6, 1.5], [0.0; 3], 0.0),
        LayeredLayer::conductor([0.2, 0.924, 1.102], [3.912, 2.452, 2.142], 0.1),
    ]);
    agree(
        "lacquer, normal",
        &lacquer,
        u,
        dir(0.0, 0.0),
        dir(5.0, 90.0),
        4.5,
    );
    agree(
        "lacquer, oblique",
        &lacquer,
        u,
        dir(50.0, 0.0),
        dir(45.0, 180.0),
        4.5,
    );
    let clear = material(&[
        LayeredLayer::dielectric(1.5, 0.15),
        LayeredLayer::conductor([0.2, 0.924, 1.102], [3.912, 2.452, 2.142], 0.2),
    ]);
    agree(
        "clear lacquer",
        &clear,
        u,
        dir(30.0, 0.0),
        dir(25.0, 180.0),
        4.5,
    );
    // A rough coat over a rough metal: light bounces between them many times, and the later
    // base vertices connect to one exit sample (`all_exit_samples`), which the walk's exit
    // after them counts (counting three was 1.4% low here).
    let rough = material(&[
        LayeredLayer::dielectric(1.5, 0.5),
        LayeredLayer::conductor([0.2, 0.924, 1.102], [3.912, 2.452, 2.142], 0.3),
    ]);
    agree(
        "rough lacquer, oblique",
        &rough,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    let pair = material(&[
        LayeredLayer::dielectric(1.3, 0.3),
        LayeredLayer::medium(0.3, [0.5, 1.0, 2.0], [0.0; 3], 0.0),
        LayeredLayer::dielectric(1.5, 0.2),
    ]);
    agree(
        "from below",
        &pair,
        u,
        dir(170.0, 0.0),
        dir(160.0, 180.0),
        4.5,
    );
    let absorbing = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [0.2, 0.8, 2.0], [0.0; 3], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    agree(
        "coated diffuse over an absorbing gap, grazing",
        &absorbing,
        u,
        dir(85.0, 0.0),
        dir(75.0, 100.0),
        4.5,
    );
    agree(
        "coated diffuse, grazing exit",
        &coated_diffuse(0.2, 0.8),
        u,
        dir(40.0, 0.0),
        dir(80.0, 120.0),
        4.5,
    );
    // A thin scattering slab keeps two exit samples but no split: a refraction that collides
    // would carry the split's share to a later base vertex (0.5% low in R, 15 sigma here).
    let thin = material(&[
        LayeredLayer::dielectric(1.5, 0.15),
        LayeredLayer::medium(0.05, [0.5, 1.0, 2.0], [0.6; 3], 0.0),
        LayeredLayer::diffuse([0.45, 0.25, 0.12]),
    ]);
    agree_to(
        "thin scattering slab over a Lambertian base, grazing",
        &thin,
        u,
        (dir(85.0, 0.0), dir(75.0, 100.0)),
        4.5,
        (0.0004, 0.003),
    );
}

/// Light entering over a scattering gap onto a glossy base near its peak: the base's
/// connection of the light that crossed without a collision is made at the entry with the
/// gap's transmittance (`uncollided_entry`) and the walk skips it; over a metal through two
/// coloured media (car paint), over a rough dielectric with a stack below, and over a
/// Lambertian base in one channel of three.
#[test]
fn agrees_on_uncollided_entries() {
    let u = LayeredEstimator::Unidirectional;
    let paint = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(0.4, [3.0; 3], [0.15, 0.35, 0.9], 0.4),
        LayeredLayer::medium(0.4, [2.5, 1.5, 0.6], [0.2, 0.3, 0.6], 0.2),
        LayeredLayer::conductor([1.66, 0.88, 0.52], [9.22, 6.27, 4.84], 0.15),
    ]);
    agree(
        "paint, normal",
        &paint,
        u,
        dir(0.0, 0.0),
        dir(10.0, 90.0),
        4.5,
    );
    agree(
        "paint, oblique",
        &paint,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    let coat = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [1.0, 2.0, 4.0], [0.8, 0.5, 0.2], 0.0),
        LayeredLayer::dielectric(1.3, 0.2),
        LayeredLayer::diffuse([0.6; 3]),
    ]);
    agree(
        "over a dielectric",
        &coat,
        u,
        dir(30.0, 0.0),
        dir(25.0, 180.0),
        4.5,
    );
    // The paper's Fig. 2 stack near the peak: a base no narrower than the coat, so the entry's
    // connection rather than the three-way strategies (`base_narrower`).
    let fig2 = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(1.0, [1.0; 3], [0.5, 0.7, 0.95], 0.5),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.05),
    ]);
    agree(
        "paper's Fig. 2, near the base's peak",
        &fig2,
        u,
        dir(30.0, 0.0),
        dir(38.0, 180.0),
        4.5,
    );
    // Over a Lambertian base per channel: made at the entry in R only (GHZ18's diffuse stack).
    let diffuse = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(1.0, [1.0; 3], [0.5, 0.95, 0.95], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    agree(
        "over a Lambertian base",
        &diffuse,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
}

/// Over one dense slab on a Lambertian base, eval's roulette is relative to the light the
/// coat lets in (`roulette_entry_scale`): near grazing (85°, the coat's transmittance about
/// 0.58) its threshold and survivors are both scaled, where a path survives with probability
/// max(β) over the scaled survivor level and is divided by it (the coffee machine's stack, off
/// the coat's peak so that its light is the subsurface's).
#[test]
fn agrees_with_the_entry_scaled_roulette() {
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.001),
        LayeredLayer::medium(1.0, [0.6, 1.2, 2.4], [0.95, 0.6, 0.2], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    agree(
        "entry-scaled roulette, grazing",
        &m,
        LayeredEstimator::Unidirectional,
        dir(85.0, 0.0),
        dir(80.0, 90.0),
        4.5,
    );
}

/// Light's first collision in the slab under the entry connects to the exit in expectation
/// over its depth, given that it collides there (`first_collision`): an absorbing grey medium
/// under a smooth coat over a metal, where that connection is most of the value; a coloured
/// medium (the flight's channel mixture) over a Lambertian base under a rough coat; a thin
/// slab over a thick one, where most first collisions are in the second slab and keep the
/// sampled connection; a forward-scattering medium at an oblique pair; a dark isotropic
/// medium over metal, whose every channel makes the expectation at the entry without the
/// condition (`unconditional_channels`; the coloured medium does so in B and the two slabs in
/// R only).
#[test]
fn agrees_on_first_collisions() {
    let u = LayeredEstimator::Unidirectional;
    let metal = [1.66, 0.88, 0.52];
    let k = [9.22, 6.27, 4.84];
    let grey = material(&[
        LayeredLayer::dielectric(1.5, 0.002),
        LayeredLayer::medium(0.5, [4.0; 3], [0.3; 3], 0.0),
        LayeredLayer::conductor(metal, k, 0.05),
    ]);
    agree(
        "grey, absorbing",
        &grey,
        u,
        dir(30.0, 0.0),
        dir(50.0, 90.0),
        4.5,
    );
    let coloured = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(1.0, [0.6, 1.2, 2.4], [0.9, 0.5, 0.2], 0.0),
        LayeredLayer::diffuse([0.7; 3]),
    ]);
    agree(
        "coloured",
        &coloured,
        u,
        dir(20.0, 0.0),
        dir(45.0, 120.0),
        4.5,
    );
    let two_slabs = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(0.1, [1.0, 2.0, 3.0], [0.6, 0.4, 0.3], 0.0),
        LayeredLayer::medium(0.5, [4.0, 3.0, 2.0], [0.5, 0.5, 0.5], 0.3),
        LayeredLayer::conductor(metal, k, 0.1),
    ]);
    agree(
        "two slabs",
        &two_slabs,
        u,
        dir(0.0, 0.0),
        dir(35.0, 45.0),
        4.5,
    );
    let forward = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [3.0; 3], [0.4, 0.6, 0.8], 0.7),
        LayeredLayer::conductor(metal, k, 0.2),
    ]);
    agree(
        "forward",
        &forward,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    let dark = material(&[
        LayeredLayer::dielectric(1.5, 0.002),
        LayeredLayer::medium(0.5, [4.0; 3], [0.12, 0.15, 0.2], 0.0),
        LayeredLayer::conductor(metal, k, 0.05),
    ]);
    agree(
        "dark, unconditional",
        &dark,
        u,
        dir(30.0, 0.0),
        dir(50.0, 90.0),
        4.5,
    );
}

/// Three rough interfaces with media in both inner gaps. Next-event estimation goes only
/// through the top, so light from the deeper gap is found by the walk alone (noisier than the
/// other estimators, and what this test checks).
fn three_rough_interfaces() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.4),
        LayeredLayer::medium(0.5, [1.0, 0.6, 0.3], [0.9, 0.8, 0.95], 0.3),
        LayeredLayer::dielectric(1.3, 0.5),
        LayeredLayer::medium(0.5, [2.0, 2.0, 2.0], [0.7, 0.8, 0.6], -0.2),
        LayeredLayer::diffuse([0.8, 0.6, 0.4]),
    ])
}

#[test]
fn agrees_on_three_interfaces() {
    let m = three_rough_interfaces();
    let u = LayeredEstimator::Unidirectional;
    agree(
        "three interfaces",
        &m,
        u,
        dir(40.0, 10.0),
        dir(25.0, 200.0),
        4.5,
    );
    // Transmission through four interfaces: a clear slab under the coat, then a medium.
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.4),
        LayeredLayer::medium(0.3, [1.0; 3], [0.9, 0.8, 0.95], 0.3),
        LayeredLayer::dielectric(1.3, 0.5),
        LayeredLayer::dielectric(1.6, 0.5),
        LayeredLayer::medium(0.4, [1.0; 3], [0.9; 3], 0.2),
        LayeredLayer::dielectric(1.4, 0.4),
    ]);
    agree(
        "four interfaces, transmission",
        &m,
        u,
        dir(20.0, 10.0),
        [0.3, 0.1, -0.9],
        4.5,
    );
}

#[test]
fn agrees_on_smooth_interfaces() {
    // Exact smooth coats (delta lobes): deterministic next-event direction through a smooth
    // top, and a smooth base whose reflection only the walk can follow.
    let u = LayeredEstimator::Unidirectional;
    let m = coated_diffuse(0.0, 0.8);
    agree(
        "smooth coat over diffuse",
        &m,
        u,
        dir(30.0, 0.0),
        dir(50.0, 120.0),
        4.5,
    );
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.3),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8, 0.9, 0.7], 0.4),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.0),
    ]);
    agree(
        "rough coat over a medium over a mirror",
        &m,
        u,
        dir(20.0, 0.0),
        dir(45.0, 100.0),
        4.5,
    );
}

/// (mean, standard error) of the non-delta directional albedo from `layered_sample`'s weights.
fn sample_albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, s: u64) -> (V3, V3) {
    let mut acc = Acc::default();
    for i in 0..n {
        let r = layered::api::sample(m, &point(), wi, s * 1_000_003 + i).unwrap();
        let delta = r.flags & LAYERED_SAMPLE_DELTA != 0;
        acc.add(if delta || r.flags == 0 {
            [0.0; 3]
        } else {
            r.weight
        });
    }
    (acc.mean(), acc.se())
}

#[test]
fn integral_of_eval_matches_sample_on_smooth_stacks() {
    // Stacks where light leaves through several delta events after its last scattering (a
    // smooth base's mirror, then a smooth coat; a medium over a smooth coat): the next-event
    // chain through smooth interfaces must find it. The other unbiased estimators give no
    // reference here (the bidirectional one refuses smooth interfaces), so the reference is
    // the albedo of the shared sampling walk.
    let s = seed();
    let cu = |a: f32| LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], a);
    let cases = [
        (
            "smooth coat, medium, smooth copper",
            material(&[
                LayeredLayer::dielectric(1.5, 0.0),
                LayeredLayer::medium(0.5, [1.0; 3], [0.9, 0.5, 0.9], 0.3),
                cu(0.0),
            ]),
            40.0,
        ),
        (
            "medium above a smooth coat",
            material(&[
                LayeredLayer::medium(0.5, [1.0; 3], [0.9, 0.5, 0.9], 0.3),
                LayeredLayer::dielectric(1.5, 0.0),
                LayeredLayer::diffuse([0.7; 3]),
            ]),
            40.0,
        ),
        (
            "three smooth interfaces",
            material(&[
                LayeredLayer::dielectric(1.5, 0.0),
                LayeredLayer::medium(0.5, [1.0; 3], [0.9, 0.5, 0.9], 0.3),
                LayeredLayer::dielectric(1.3, 0.0),
                LayeredLayer::medium(0.5, [1.0; 3], [0.9, 0.5, 0.9], 0.0),
                LayeredLayer::dielectric(1.0, 0.0),
            ]),
            65.0,
        ),
    ];
    for (name, m, theta) in cases {
        let wi = dir(theta, 30.0);
        let (r, t) = eval_albedo(&with(m, LayeredEstimator::RandomWalk), wi, 250_000, 70 + s);
        let (a, ea) = sample_albedo(&m, wi, 1_000_000, 80 + s);
        let total: V3 = std::array::from_fn(|c| r.mean()[c] + t.mean()[c]);
        let se: V3 =
            std::array::from_fn(|c| (r.se()[c].powi(2) + t.se()[c].powi(2) + ea[c].powi(2)).sqrt());
        assert!(
            4.0 * se[0] <= 0.01 * a[0],
            "{name}: not sensitive: se {se:?} for {a:?}"
        );
        assert_close(name, total, a, se, 4.5, 0.0);
    }
}

#[test]
fn agrees_with_media_outside_the_interfaces() {
    let u = LayeredEstimator::Unidirectional;
    // A scattering medium on top of a coated base (the exit gap scatters).
    let exposed = material(&[
        LayeredLayer::medium(0.5, [1.0, 0.5, 2.0], [0.9, 0.8, 0.95], 0.4),
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::diffuse([0.5, 0.6, 0.7]),
    ]);
    agree(
        "medium above the coat",
        &exposed,
        u,
        dir(20.0, 40.0),
        dir(60.0, 200.0),
        4.5,
    );
    // A scattering medium under a single dielectric, open below (the null interface under it
    // is merged away, so the medium lies in the exterior gap below; light comes back up).
    let below = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(1.0, [1.0; 3], [0.95, 0.9, 0.8], 0.3),
        LayeredLayer::null(),
    ]);
    agree(
        "medium under a dielectric",
        &below,
        u,
        dir(30.0, 0.0),
        dir(40.0, 150.0),
        4.5,
    );
    agree(
        "through it",
        &below,
        u,
        dir(30.0, 0.0),
        [0.2, 0.3, -0.9],
        4.5,
    );
    // An absorbing-only medium on a diffuse base (a single interface under a medium).
    let absorbing = material(&[
        LayeredLayer::medium(0.3, [1.0, 2.0, 3.0], [0.0; 3], 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    agree(
        "absorber on diffuse",
        &absorbing,
        u,
        dir(30.0, 0.0),
        dir(50.0, 90.0),
        4.5,
    );
}

/// Directional albedo from eval at cosine-weighted directions: (reflection, transmission)
/// accumulators of pi f, one direction per hemisphere and draw.
fn eval_albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, s: u64) -> (Acc, Acc) {
    let mut rng = layered::rng::Sampler::new(s);
    let (mut r, mut t) = (Acc::default(), Acc::default());
    for i in 0..n {
        let u = rng.next2();
        let d = layered::interface::cosine_hemisphere(u);
        for (acc, sign) in [(&mut r, 1.0f32), (&mut t, -1.0)] {
            let wo = [d.x, d.y, d.z * sign * wi[2].signum()];
            let (f, _) = layered::api::eval(m, &point(), wi, wo, s * 1_000_003 + i, 1).unwrap();
            // Cosine-weighted: f |cos| / (|cos| / pi) = pi f.
            acc.add(f.map(|x| x * std::f32::consts::PI));
        }
    }
    (r, t)
}

#[test]
fn white_furnace() {
    // Exact smooth interfaces lose no energy (rough microfacets do, in every estimator), and
    // their delta lobes, which eval leaves out, are known in closed form.
    let s = seed();
    let rw = |m: LayeredMaterial| with(m, LayeredEstimator::RandomWalk);
    let coat = rw(coated_diffuse(0.0, 1.0));
    let tau = 2.0f64;
    let slab = rw(material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(1.0, [tau as f32; 3], [1.0; 3], 0.5),
        LayeredLayer::dielectric(1.0, 0.0),
    ]));
    for (name, m, theta) in [
        ("coat", coat, 10.0),
        ("coat", coat, 60.0),
        ("slab", slab, 30.0),
        ("slab", slab, 70.0),
    ] {
        let (r, t) = eval_albedo(&m, dir(theta, 30.0), 200_000, 40 + s);
        let total: V3 = std::array::from_fn(|c| r.mean()[c] + t.mean()[c]);
        let se: V3 = std::array::from_fn(|c| (r.se()[c].powi(2) + t.se()[c].powi(2)).sqrt());
        let cos = theta.to_radians().cos();
        let f = layered::fresnel::dielectric(cos as f32, 1.5) as f64;
        // All but the delta lobes: the top's mirror reflection, and for the slab the light
        // that crosses the medium without scattering (bouncing between the two mirrors).
        let expected = if name == "coat" {
            1.0 - f
        } else {
            let cos_t = (1.0 - (1.0 - cos * cos) / 2.25).sqrt();
            let td = (-tau / cos_t).exp();
            1.0 - f - (1.0 - f).powi(2) * td / (1.0 - f * td)
        };
        assert!(
            4.0 * se[0] < 0.01 * expected,
            "{name}: not sensitive: se {se:?}"
        );
        assert_close(
            &format!("{name} at {theta} deg"),
            total,
            [expected; 3],
            se,
            4.5,
            0.0,
        );
    }
}

#[test]
fn reciprocity() {
    let s = seed();
    let rw = |m: LayeredMaterial| with(m, LayeredEstimator::RandomWalk);
    // Reflection: f(a, b) = f(b, a). The walk starts at the second direction, so the two
    // are different estimators of one value.
    for (name, m, a, b) in [
        (
            "coated conductor",
            rw(coated_conductor()),
            dir(20.0, 0.0),
            dir(60.0, 140.0),
        ),
        (
            "medium",
            rw(scattering_over_conductor()),
            dir(70.0, 30.0),
            dir(10.0, 250.0),
        ),
        (
            "three interfaces",
            rw(three_rough_interfaces()),
            dir(15.0, 30.0),
            dir(55.0, 250.0),
        ),
    ] {
        let (f1, e1) = converged(
            &m,
            LayeredEstimator::RandomWalk,
            a,
            b,
            0.0017,
            6_000_000,
            300 + s,
        );
        let (f2, e2) = converged(
            &m,
            LayeredEstimator::RandomWalk,
            b,
            a,
            0.0017,
            6_000_000,
            400 + s,
        );
        let se: V3 = std::array::from_fn(|c| (e1[c] * e1[c] + e2[c] * e2[c]).sqrt());
        assert!(4.0 * se[0] <= 0.01 * f1[0], "{name}: not sensitive");
        assert_close(name, f1, f2, se, 4.5, 1e-7);
    }
    // Transmission: f(a -> b) / eta(b)^2 = f(b -> a) / eta(a)^2 (air above, 1.5 below).
    let m = rw(transmissive_slab());
    let (a, b) = (dir(30.0, 10.0), [0.2, -0.3, -0.85]);
    let (f1, e1) = converged(
        &m,
        LayeredEstimator::RandomWalk,
        a,
        b,
        0.0017,
        6_000_000,
        500 + s,
    );
    let (f2, e2) = converged(
        &m,
        LayeredEstimator::RandomWalk,
        b,
        a,
        0.0017,
        6_000_000,
        600 + s,
    );
    let k = 1.0 / 2.25;
    let se: V3 = std::array::from_fn(|c| ((e1[c] * k).powi(2) + e2[c] * e2[c]).sqrt());
    assert!(4.0 * se[0] <= 0.01 * f2[0], "transmission: not sensitive");
    assert_close("BTDF reciprocity", f1.map(|x| x * k), f2, se, 4.5, 1e-7);
}

#[test]
fn deterministic_and_named() {
    let m = with(three_rough_interfaces(), LayeredEstimator::RandomWalk);
    let a = layered::api::eval(&m, &point(), dir(30.0, 0.0), dir(40.0, 100.0), 9, 16).unwrap();
    let b = layered::api::eval(&m, &point(), dir(30.0, 0.0), dir(40.0, 100.0), 9, 16).unwrap();
    assert_eq!(a.0.map(f32::to_bits), b.0.map(f32::to_bits));
    assert!(a.1.vertices > 0);
    // The JSON name, and sampling (the shared walk) works for it.
    let j = layered::json::material_from_json(
        br#"{"estimator": "random_walk", "layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}, {"interface": "diffuse", "albedo": 0.5}]}"#,
        None,
    )
    .unwrap();
    assert_eq!(j.estimator, LayeredEstimator::RandomWalk as u32);
    assert!(layered::api::sample(&j, &point(), dir(10.0, 0.0), 3).is_ok());
}

/// Media with a peaked phase function, where the unidirectional estimator also connects its
/// light vertices to a medium vertex sampled from the exit side (`Camera`): an exposed SGGX
/// fibre medium (velvet) over a dark base, and a forward-scattering medium under a rough coat
/// (in reflection, and through a slab of it between two rough dielectrics).
#[test]
fn agrees_on_peaked_phase_functions() {
    let u = LayeredEstimator::Unidirectional;
    let velvet = material(&[
        LayeredLayer::sggx_medium(
            1.0,
            [4.0; 3],
            [0.9, 0.55, 0.65],
            [1.0, 1.0, 0.09, 0.0, 0.0, 0.0],
        ),
        LayeredLayer::diffuse([0.45, 0.04, 0.08]),
    ]);
    agree(
        "velvet, normal",
        &velvet,
        u,
        dir(0.0, 0.0),
        dir(5.0, 90.0),
        4.5,
    );
    agree(
        "velvet, oblique",
        &velvet,
        u,
        dir(60.0, 0.0),
        dir(40.0, 180.0),
        4.5,
    );
    let forward = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8, 0.6, 0.95], 0.8),
        LayeredLayer::diffuse([0.8, 0.5, 0.3]),
    ]);
    agree(
        "forward medium",
        &forward,
        u,
        dir(20.0, 0.0),
        dir(35.0, 160.0),
        4.5,
    );
    agree(
        "forward medium, grazing",
        &forward,
        u,
        dir(80.0, 0.0),
        dir(10.0, 30.0),
        4.5,
    );
    // Seen in transmission with the exit below (wo the more normal direction), the camera's
    // gap lies above the bottom interface.
    let slab = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0; 3], [0.9, 0.7, 0.95], 0.8),
        LayeredLayer::dielectric(1.3, 0.3),
    ]);
    agree(
        "forward medium, through",
        &slab,
        u,
        dir(50.0, 0.0),
        dir(160.0, 30.0),
        4.5,
    );
}

/// Near a grazing exit the walk's own exit after a medium vertex of the camera's gap is a
/// third strategy beside the vertex's chain connection and the camera's (`exit_mis`): both
/// directions within 72° of grazing, over a Lambertian base and over a near-specular metal.
#[test]
fn agrees_on_the_walks_exit_at_grazing() {
    let u = LayeredEstimator::Unidirectional;
    let forward = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8, 0.6, 0.95], 0.8),
        LayeredLayer::diffuse([0.8, 0.5, 0.3]),
    ]);
    agree(
        "forward medium, grazing exit",
        &forward,
        u,
        dir(85.0, 0.0),
        dir(80.0, 150.0),
        4.5,
    );
    let dense = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(1.0, [3.0; 3], [0.5, 0.8, 0.95], 0.9),
        LayeredLayer::conductor([1.66, 0.88, 0.52], [9.22, 6.27, 4.84], 0.01),
    ]);
    agree(
        "dense forward medium, grazing exit",
        &dense,
        u,
        dir(82.0, 0.0),
        dir(78.0, 170.0),
        4.5,
    );
}

/// Near the base's peak over a scattering gap the three-way strategies connect along the
/// reflected link at the first medium vertices only (`THREE_WAY_MEDIUM_VERTICES`); later
/// vertices keep the two-way weights. The bench's dense forward medium over a near-specular
/// metal at normal incidence, run to 0.03%: sensitive to a 0.2% bias (dropping the later
/// vertices' connections while the weights still count them is 0.14% low in B, 3.3-4.4
/// combined standard errors: below what this test can see).
#[test]
fn agrees_on_three_way_near_the_peak() {
    let u = LayeredEstimator::Unidirectional;
    let dense = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(1.0, [3.0; 3], [0.5, 0.8, 0.95], 0.9),
        LayeredLayer::conductor([1.66, 0.88, 0.52], [9.22, 6.27, 4.84], 0.01),
    ]);
    agree_to(
        "dense forward medium, normal",
        &dense,
        u,
        (dir(0.0, 0.0), dir(0.0, 0.0)),
        4.5,
        (0.0003, 0.002),
    );
}

/// Off the peak of an opaque base too wide for the full three-way strategies over a scattering
/// gap, the medium vertices alone connect along the reflected link (`medium_link_pays`), the
/// entry and the reflections under the top keeping the two-way weights: GHZ18's conductor and
/// the brushed lacquer (an SGGX fibre medium) off the specular peak, each to a 0.17% standard
/// error (dropping the reflected link's connections while the weights still count them is
/// 8-25% low there).
#[test]
fn agrees_on_the_medium_reflected_link() {
    let u = LayeredEstimator::Unidirectional;
    let ghz18 = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(1.0, [1.0; 3], [0.95, 0.5, 0.5], 0.0),
        LayeredLayer::conductor([0.2, 0.924, 1.102], [3.912, 2.452, 2.142], 0.1),
    ]);
    agree(
        "GHZ18's conductor, off-specular",
        &ghz18,
        u,
        dir(30.0, 0.0),
        dir(45.0, 90.0),
        4.5,
    );
    let brushed = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::sggx_medium(
            0.3,
            [2.0; 3],
            [0.95, 0.85, 0.6],
            layered::sggx::fibre(glam::Vec3::X, 0.15),
        ),
        LayeredLayer::conductor([1.66, 0.88, 0.52], [9.22, 6.27, 4.84], 0.1),
    ]);
    agree(
        "brushed lacquer, off-specular",
        &brushed,
        u,
        dir(30.0, 0.0),
        dir(45.0, 90.0),
        4.5,
    );
}
