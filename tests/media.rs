//! Next-event estimation in media against closed forms: single scattering in a slab.
//!
//! With a single-scattering albedo of 1e-4, light scattered twice carries about 1e-4 of what
//! is scattered once (the second collision also multiplies by the albedo; at 1e-3 the double
//! scattering showed as a +0.15% bias, 4.5 se at one seed), so the single-scattering formula
//! is exact to a few 0.01%, well below the 0.5% the checks detect. The media have optical
//! depths of 0.35-1.4 and chromatic sigma_t, so the transmittances of the connections (to
//! the exit from depth z, through the chain) matter at first order: a 3% error in the
//! transmittance of a medium vertex's connection changes f by 1-3%.

mod common;

use common::closed::{self, D3};
use common::*;
use layered::*;

const A: f32 = 1e-4;
const G: f32 = 0.4;
const SIGMA: [f32; 3] = [0.5, 1.0, 2.0];
const D: f32 = 0.7;

fn exposed_slab() -> LayeredMaterial {
    material(&[
        LayeredLayer::medium(D, SIGMA, [A; 3], G),
        LayeredLayer::null(),
    ])
}

/// Direction `w` (pointing away, above) refracted into a medium of IOR `eta` below a smooth
/// interface from IOR 1: the direction pointing up inside.
fn inside(w: D3, eta: f64) -> D3 {
    let s = [w[0] / eta, w[1] / eta];
    [s[0], s[1], (1.0 - s[0] * s[0] - s[1] * s[1]).sqrt()]
}

#[test]
fn exposed_slab_single_scattering() {
    let m = exposed_slab();
    for (wi, wo) in [
        (dir(20.0, 0.0), dir(50.0, 150.0)),
        (dir(60.0, 0.0), dir(30.0, 60.0)),
    ] {
        let (wi_d, wo_d) = (closed::v(wi), closed::v(wo));
        let want = SIGMA.map(|s| {
            closed::slab_single_reflection(wi_d, wo_d, (s * D) as f64, A as f64, G as f64)
        });
        let (f, se) = par_eval(&m, wi, wo, 2_000_000, 1);
        check(
            &format!("exposed slab, single scattering, reflection {wi:?} -> {wo:?}"),
            f,
            want,
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
        // Transmission to the mirror of wo below.
        let wt = [wo[0], wo[1], -wo[2]];
        let want = SIGMA.map(|s| {
            closed::slab_single_transmission(
                wi_d,
                closed::v(wt),
                (s * D) as f64,
                A as f64,
                G as f64,
            )
        });
        let (f, se) = par_eval(&m, wi, wt, 2_000_000, 2);
        check(
            &format!("exposed slab, single scattering, transmission {wi:?} -> {wt:?}"),
            f,
            want,
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}

#[test]
fn single_scattering_under_a_smooth_coat() {
    // Smooth coat (IOR 1.5), the slab, a black base: light refracts in, scatters once and
    // refracts out: f = (1 - F(i)) (1 - F(o)) / eta^2 f_slab(i', o') at the refracted angles.
    let eta = 1.5f64;
    let m = material(&[
        LayeredLayer::dielectric(eta as f32, 0.0),
        LayeredLayer::medium(D, SIGMA, [A; 3], G),
        LayeredLayer::diffuse([0.0; 3]),
    ]);
    for (wi, wo) in [
        (dir(20.0, 0.0), dir(50.0, 150.0)),
        (dir(70.0, 0.0), dir(35.0, 250.0)),
    ] {
        let (wi_d, wo_d) = (closed::v(wi), closed::v(wo));
        let (ii, oi) = (inside(wi_d, eta), inside(wo_d, eta));
        let t = (1.0 - closed::fresnel_d(wi_d[2], eta)) * (1.0 - closed::fresnel_d(wo_d[2], eta));
        let want = SIGMA.map(|s| {
            t / (eta * eta)
                * closed::slab_single_reflection(ii, oi, (s * D) as f64, A as f64, G as f64)
        });
        let (f, se) = par_eval(&m, wi, wo, 2_000_000, 3);
        check(
            &format!("smooth coat over a thin medium {wi:?} -> {wo:?}"),
            f,
            want,
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}

/// A smooth coat over a scattering medium over a smooth conductor: light scattered in the
/// medium that reflects off the mirror base and leaves through the smooth coat reaches eval
/// only through the chain's mirror echo (without it eval gave about half of the non-delta
/// albedo that `layered_sample` gives).
#[test]
fn smooth_coat_medium_smooth_conductor_sample_vs_eval() {
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(0.5, [0.3; 3], [0.9; 3], 0.5),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.0),
    ]);
    let wi = dir(10.0, 30.0);
    let q = Proposal::default()
        .cosine_up(0.5)
        .lobe(0.5, proposal::mirror(wi), 0.4);
    sample_matches_eval(
        "smooth coat, medium, smooth conductor",
        &m,
        wi,
        &q,
        2_400_000,
        2_400_000,
    );
}

/// An exposed scattering medium over a smooth conductor: light scattered in the medium that
/// reflects off the mirror below and leaves reaches eval only through the exit link's mirror
/// echo (the exit gap has no near interface).
#[test]
fn exposed_medium_over_smooth_conductor_sample_vs_eval() {
    let m = material(&[
        LayeredLayer::medium(0.5, [0.3, 0.6, 1.2], [0.9; 3], 0.5),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.0),
    ]);
    let wi = dir(40.0, 30.0);
    let q = Proposal::default()
        .cosine_up(0.5)
        .lobe(0.5, proposal::mirror(wi), 0.4);
    sample_matches_eval(
        "exposed medium over a smooth conductor",
        &m,
        wi,
        &q,
        2_400_000,
        2_400_000,
    );
}

/// The phase function's sampling is exact (weight 1), so a white, non-absorbing, exposed
/// medium seen from any angle scatters all light it intercepts: R + T = 1 per channel, and
/// the unscattered part is exp(-tau / cos).
#[test]
fn exposed_white_medium_conserves_energy() {
    let m = material(&[
        LayeredLayer::medium(D, SIGMA, [1.0; 3], -0.3),
        LayeredLayer::null(),
    ]);
    for theta in [0.0f64, 60.0] {
        let wi = dir(theta, 0.0);
        let (r, se) = total_albedo(&m, wi, 700_000, 4);
        check(
            &format!("exposed white medium, R + T at {theta} deg"),
            r,
            [1.0; 3],
            se,
            K,
            1e-4,
            AGAINST_CLOSED_FORM,
        );
        // The non-delta part (what eval sees) is 1 - exp(-tau / cos).
        let q = Proposal::default().cosine_up(0.5).cosine_down(0.5);
        let want = SIGMA.map(|s| 1.0 - (-(s * D) as f64 / theta.to_radians().cos()).exp());
        let (e, se) = eval_albedo(&m, wi, &q, 4_000_000, 5);
        check(
            &format!("exposed white medium, eval albedo at {theta} deg"),
            e,
            want,
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}
