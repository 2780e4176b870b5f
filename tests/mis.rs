//! Every MIS combination of our estimator against the GHZ18 bidirectional estimator (an
//! independent unbiased estimator with its own strategies and weights) at asymmetric,
//! off-specular direction pairs, where the densities a weight combines differ most (near the
//! mirror direction forward and reverse densities are nearly equal, so a swapped density
//! hides there). Each case is sized so that the agreement check detects a 1% bias
//! (`common::stats::check`); about 1-2M paths per case.

mod common;

use common::*;
use layered::*;

fn with(mut m: LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    m.estimator = e as u32;
    m
}

/// Ours (`n_ours` paths) against GHZ18 (`n_bidir` paths), per channel within 4.5 se.
fn agree(name: &str, m: LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n_ours: u64, n_bidir: u64) {
    let ours = par_eval(
        &with(m, LayeredEstimator::Unidirectional),
        wi,
        wo,
        n_ours,
        1,
    );
    let bidir = par_eval(
        &with(m, LayeredEstimator::Bidirectional),
        wi,
        wo,
        n_bidir,
        2,
    );
    assert!(ours.0[0] > 0.0, "{name}: f = 0");
    check_pair(name, ours, bidir, K, AGAINST_ESTIMATOR);
}

const CU: ([f32; 3], [f32; 3]) = ([0.2, 0.92, 1.1], [3.91, 2.45, 2.14]);

fn aniso(mut l: LayeredLayer, au: f32, av: f32) -> LayeredLayer {
    l.alpha_u = LayeredParam::constant(au);
    l.alpha_v = LayeredParam::constant(av);
    l
}

/// A rough coat over a rough conductor near the base's peak (both pairs within two roughness
/// widths of it, where `off_peak` leaves the three-way strategies off):
/// the two-way weights of the chain connection at the base and of the transmission connection
/// at the top after a base reflection. The three-way MIS at interface vertices is
/// `three_way_first_base_samples`'s.
#[test]
fn three_way_at_interfaces() {
    agree(
        "coated conductor, 70 -> 15 deg",
        coated_conductor(),
        dir(70.0, 0.0),
        dir(15.0, 180.0),
        600_000,
        1_200_000,
    );
    agree(
        "coated conductor, 20 -> 60 deg",
        coated_conductor(),
        dir(20.0, 0.0),
        dir(60.0, 140.0),
        600_000,
        600_000,
    );
}

/// The three-way MIS off the base's peak over a clear gap, where the first base vertex connects
/// to two samples of the chain's first link (`EXIT_SAMPLES_THREE_WAY`) and the competing
/// strategies count them twice: counting them once in the entry's reflected-link weight or in
/// the next top vertex's transmission weight biases f by +0.5-1.0% at these pairs.
#[test]
fn three_way_first_base_samples() {
    agree(
        "coated conductor off the peak, 70 -> 15 deg",
        coated_conductor(),
        dir(70.0, 0.0),
        dir(15.0, 90.0),
        800_000,
        1_600_000,
    );
    agree(
        "coated conductor off the peak, 20 -> 60 deg",
        coated_conductor(),
        dir(20.0, 0.0),
        dir(60.0, 90.0),
        800_000,
        1_600_000,
    );
}

/// Three-way MIS at medium vertices (a narrow base lobe, alpha < 0.03).
#[test]
fn three_way_at_medium_vertices() {
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8; 3], 0.3),
        LayeredLayer::conductor(CU.0, CU.1, 0.02),
    ]);
    agree(
        "medium over a narrow conductor, 60 -> 25 deg",
        m,
        dir(60.0, 0.0),
        dir(25.0, 160.0),
        500_000,
        800_000,
    );
}

/// Two-way balance heuristic (a reflection vertex's chain connection against its own sampled
/// direction and the transmission connection at the next interface), Lambertian base.
#[test]
fn two_way_over_a_diffuse_base() {
    agree(
        "coated diffuse, 65 -> 20 deg",
        coated_diffuse(0.2, 0.8),
        dir(65.0, 0.0),
        dir(20.0, 120.0),
        400_000,
        400_000,
    );
    agree(
        "three interfaces, 15 -> 70 deg",
        three_interfaces(),
        dir(15.0, 0.0),
        dir(70.0, 200.0),
        1_000_000,
        1_000_000,
    );
}

/// Exit through the bottom (the chain from below), and light arriving from below.
#[test]
fn transmission_both_ways() {
    agree(
        "slab transmission, 30 deg -> below",
        transmissive_slab(),
        dir(30.0, 0.0),
        [0.5, -0.4, -0.77],
        2_800_000,
        600_000,
    );
    agree(
        "slab from below -> 45 deg",
        transmissive_slab(),
        [0.4, 0.2, -0.89],
        dir(45.0, 300.0),
        1_000_000,
        1_000_000,
    );
}

/// Anisotropic coat and base around a medium, and a medium exposed to the exterior (chain
/// index 0 at medium vertices).
#[test]
fn anisotropic_and_exposed() {
    let m = material(&[
        aniso(LayeredLayer::dielectric(1.5, 0.1), 0.3, 0.08),
        LayeredLayer::medium(0.4, [0.5, 0.7, 1.0], [0.9; 3], 0.3),
        aniso(LayeredLayer::conductor(CU.0, CU.1, 0.1), 0.05, 0.25),
    ]);
    agree(
        "anisotropic stack, 60 -> 20 deg",
        m,
        dir(60.0, 45.0),
        dir(20.0, 250.0),
        1_000_000,
        1_000_000,
    );
    let exposed = material(&[
        LayeredLayer::null(),
        LayeredLayer::medium(0.5, [1.0, 0.5, 1.5], [0.9, 0.8, 0.95], 0.4),
        LayeredLayer::diffuse([0.5, 0.6, 0.7]),
    ]);
    agree(
        "exposed medium, 20 -> 55 deg",
        exposed,
        dir(20.0, 40.0),
        dir(55.0, 200.0),
        600_000,
        600_000,
    );
}
