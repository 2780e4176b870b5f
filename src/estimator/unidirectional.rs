//! The paper's estimator (Gamboa et al. 2020, section 4), for any number of layers.
//!
//! **eval** traces one light path (from the more grazing of `wi` and `wo`, by reciprocity,
//! when the stack is reciprocal; from `wi` below) through the stack (importance sampling at every
//! vertex, Russian roulette instead of a depth cap) and connects every vertex to the exit along
//! `wo` by next-event estimation. The connections reuse one *chain* of directions sampled from
//! the exit side, `u_k` in the gap `k` gaps away from the exit, each refracted through the next
//! interface by visible-normal sampling (`u_0 = wo`). With `A_0 = 1/|cos wo|` and
//!
//! `A_k = A_{k-1} T_{k-1}(u_{k-1}) fc(u_k -> u_{k-1}) / p(u_k)`
//!
//! (`T` the transmittance of a whole gap, `fc = f |cos|` the projected interface BSDF), a vertex
//! with throughput `beta` adds
//! * in a medium of gap `k`: `beta * phase(u_k) * T(z -> exit side of the gap, u_k) * A_k`;
//! * on an interface seen from the exit side (a reflection into `u_k`):
//!   `beta * fc(-> u_k) * T_k(u_k) * A_k * w_A`;
//! * on an interface seen from the other side (a transmission into `u_k`): the same with `w_B`.
//!
//! The paper's rule against double counting says a transmission connection is not made when
//! the chain already accounts for that path. We generalise it with MIS for the
//! interface-interface case the paper mentions: a reflection vertex followed by a straight
//! crossing of the gap can be connected by the chain direction (`w_A`) or by its own sampled
//! direction and a transmission connection at the next interface (`w_B`); the power heuristic
//! weighs the chain's density against the reflection's. The entry's refraction by a rough
//! interface is paired the same way (light that enters on the side away from the exit, i.e.
//! transmission): connected there by the chain, or by its own sampled direction and a
//! transmission connection at the next interface; the paper's `w_B = 1` there left a narrow
//! lobe to be found by the chain alone (measured: transmission through two rough dielectrics
//! 0.01-0.03x -> 1.3-1.6x the random walk). After any other vertex a transmission connection
//! is not made (`w_B = 0`). Medium vertices use the chain only (the paper's choice), but in
//! the camera's gap near a grazing exit (`exit_mis`), where the walk's own exit competes.
//!
//! **Exit samples**: over a gap that does not scatter, the chain draws `EXIT_SAMPLES`
//! independent samples of its first link and every vertex of that gap connects to each with
//! weight `1 / n` (a multi-sample MIS: the competing strategies count `n` times the chain's
//! density); see `exit_samples`. Over a thin scattering gap on a Lambertian base it draws
//! `THIN_EXIT_SAMPLES`, to which the interface vertices connect (the medium vertices to the
//! first). Over a glossy base only the first base vertex connects to all of them, later ones
//! to one (`all_exit_samples`); under the three-way MIS (below) the first connects to
//! `EXIT_SAMPLES_THREE_WAY` of them.
//!
//! **Beyond the paper** (for glossy bases under a rough top, where the paper's method loses to
//! the bidirectional one): the chain link under the top is reflected backwards by the base
//! (`Reflected`) and connected to every vertex that sends light down (the entry, medium
//! vertices, reflections under the top), and reflected once more, backwards by the top
//! (`Reflected2`), and connected to base vertices. With the chain connection at the base and
//! the transmission connection at the top these are four strategies for light that bounces on
//! the base and leaves; `four_weights` is their balance heuristic. Over a clear gap near the
//! base's specular peak (`off_peak` false) they only cost time and are not used.
//!
//! **Camera vertex** (`Camera`): in a medium with a peaked phase function, the light vertices
//! of the gap nearest the exit also connect to a medium vertex sampled from the exit side (a
//! collision along the chain link backwards and an arrival direction from its phase function),
//! weighed against the walk's own collision there by the power heuristic.
//!
//! **Bidirectional joins** (`bidirectional_pays`): off the peak of a narrow base under a
//! forward-peaked medium, where the light must turn further than the phase function's mean
//! angle and so turns over several vertices, eval is GHZ18's estimator with the camera subpath
//! cut after `CAMERA_VERTICES` vertices (`bidirectional::eval_capped`): joins from both ends
//! share the turn, which next-event connections from the light side alone sample poorly.
//!
//! **MIS densities and free flight**: a strategy that samples a direction and then crosses a
//! scattering gap by free flight reaches the next vertex only if it does not collide, while a
//! connection carries the transmittance analytically. The densities in the weights include
//! that crossing probability (`crossing`, grey-medium approximation); any function of the path
//! keeps the weights a partition of unity, and this one hands dense media's paths to the
//! strategies that cross them analytically.
//!
//! Where a transmission would leave the stack (a coat seen from below), eval's walk reflects
//! with the Fresnel factor in its weight (`WalkSampler`): the light that leaves counts only
//! through the connections, so a random choice there would only end paths.
//!
//! Two connections of the base under the exit interface are made at the entry rather than left
//! to the walk: over a gap without scattering the entry's refraction is drawn as often as the
//! exit link and every pair connects (`split_entry`); over a gap that scatters, the light that
//! crossed it without a collision connects with the gap's transmittance as its weight, and the
//! walk skips that connection when its free flight gets through (`uncollided_entry`). And the
//! exit connection of the entered light's first collision in the slab under the entry is made
//! in expectation over the collision's depth, given that it collides there
//! (`first_collision`), or at the entry without that condition in the channels where what
//! follows either branch is small (`unconditional_channels`).
//!
//! **sample** is a weighted random walk from `wi`: absorption (media, Fresnel, albedo) stays in
//! the throughput, which is the sample weight, and a path ends by Russian roulette only once
//! its throughput falls below `ROULETTE_BELOW`. eval's light path does the same after interface
//! events and every medium vertex but in a forward-scattering medium over a glossy base (the
//! first ones there); after later medium vertices it keeps the analog roulette (survival =
//! throughput), which in dense forward media saves more time than the extra vertices would save
//! variance (`weighted_medium_vertices`). Under a coat over one dense slab on a Lambertian base its
//! threshold is relative to the coat's transmittance for the entering light
//! (`roulette_entry_scale`).

use arrayvec::ArrayVec;
use glam::Vec3;

use crate::estimator::flight::{Event, Pos};
use crate::estimator::{power, reversal_factor, PathStats, PATH_CAP};
use crate::interface::Interface;
use crate::rng::Sampler;
use crate::stack::{Stack, MAX};
use crate::Rgb;

/// Throughput below which Russian roulette starts. Above it a path goes on with its weight
/// (absorption, Fresnel and albedo losses stay in the throughput instead of ending paths at
/// random), which is where most of the variance of an analog walk came from.
const ROULETTE_BELOW: f32 = 0.25;

/// Medium vertices of an eval path that keep the weighted walk's roulette in a
/// forward-scattering medium over a glossy or transmitting base: the high-albedo channel of a
/// dense medium needs long paths, the others pay their time. Measured on the bench (0.3.4, with
/// `first_collision`, whose gains in the absorbed channels left room for it): 24 rather than 8
/// lifts the dense forward medium's B at grazing 0.82x -> 1.0x the random walk, at 5-15% of the
/// other channels' lead (4 -> 8 had been 0.4-0.6x -> 0.7-0.95x at grazing).
const WEIGHTED_MEDIUM_VERTICES: u32 = 24;

/// Medium vertices of an eval path that keep the weighted walk's roulette: all of them, but in
/// a forward-scattering medium (Henyey-Greenstein `g >= PEAKED_PHASE`) over a glossy or
/// transmitting base or exposed, `WEIGHTED_MEDIUM_VERTICES`. Over a Lambertian base under a
/// coat the light comes back down through the media again and again (measured: 0.75x -> 1.3x
/// the random walk in the high-albedo channels of a coated diffuse, 0.6x -> 1.2x for the mug at
/// grazing); over a conductor, an isotropic or mildly forward medium's bright channel keeps
/// bringing light back after many vertices too (measured on the bench against the cap of 24, 1
/// / (relative variance × instructions per path), R/G/B: the red mugs 1.09-1.15/0.95-0.96/
/// 0.95-0.96 at every pair, their G and B leading the random walk 5-4000x; GHZ18's conductor
/// 1.01/0.99/0.99, velvet 1.01/1.00/1.00, car paint, the brushed lacquer, the paper's Fig. 2
/// stack and weak near-specular within 0.3%), while in a dense forward medium, whose light runs
/// deep and comes back little, the cap saves more time than the extra vertices save variance
/// (without it 0.90-0.95x at four of five pairs). A function of the stack, so either is
/// unbiased.
fn weighted_medium_vertices(stack: &Stack) -> u32 {
    let exposed = stack.gaps[0].count > 0;
    let forward = stack
        .slabs
        .iter()
        .any(|s| s.scatters && matches!(s.phase, crate::medium::Phase::Hg(g) if g >= PEAKED_PHASE));
    match stack.interfaces.last().map(|it| &it.kind) {
        Some(crate::interface::Kind::Diffuse { .. }) if !exposed => u32::MAX,
        _ if forward => WEIGHTED_MEDIUM_VERTICES,
        _ => u32::MAX,
    }
}

/// Russian roulette on the throughput; false ends the path. Below `below` a path survives
/// with probability `max(beta) / below`, so survivors carry at least that.
#[inline]
fn roulette(beta: &mut Rgb, below: f32, rng: &mut Sampler) -> bool {
    roulette_floor(beta, below, below, 0.0, rng)
}

/// Optical depth of the scattering media above which eval's roulette raises its survivors to
/// more than `ROULETTE_BELOW` (`roulette_survivor`).
const DENSE_DEPTH: f32 = 0.5;

/// The throughput eval's roulette raises a survivor to (it survives with `max(beta)` over
/// this): `ROULETTE_BELOW`, or, over scattering media of optical depth `DENSE_DEPTH` or more,
/// up to twice that, by `1 + c^2`, `c = min(|cos wi|, |cos wo|)`. There light comes back over
/// many vertices of small weight, and a shorter walk saves more time than it costs variance
/// in the channels the medium absorbs; near grazing, where the coat traps light for many
/// returns, not (the coffee machine's grazing G lost 7-10% to the factor 1 + c, 1.09 there).
/// Measured on the bench against the random walk (0.25 -> this): the mug's left half in B
/// 0.95-1.08x -> 0.99-1.11x, its centre up to 1.53x, car paint 2-4% up; a constant 0.5 had
/// lost at grazing (the coffee machine's G 0.88x -> 0.49x) and over thin or clear gaps (pbrt's
/// coated diffuse 1.68x -> 1.26x), where it does not apply. A function of the stack and the
/// directions, so the roulette stays unbiased.
fn roulette_survivor(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    let depth: f32 = (0..=stack.n())
        .map(|g| scattering_depth(stack, g, None))
        .sum();
    if depth >= DENSE_DEPTH {
        let c = wi.z.abs().min(wo.z.abs());
        ROULETTE_BELOW * (1.0 + c * c)
    } else {
        ROULETTE_BELOW
    }
}

/// Scattering depth (`scattering_depth`) of the one slab over a Lambertian base from which
/// eval's roulette is relative to the light the coat lets in (`roulette_entry_scale`).
const ENTRY_SCALED_DEPTH: f32 = 1.0;

/// The factor on eval's roulette threshold and survivors: the top's Fresnel transmittance
/// for `wi` where a dielectric coat lies over one scattering slab of scattering depth
/// `ENTRY_SCALED_DEPTH` or more over a Lambertian base, 1 elsewhere. Every path that gets in
/// carries that transmittance in its throughput from the start, so near grazing (0.5-0.6 at
/// 85°) the plain threshold set the roulette on from the first medium vertices, whose
/// returns to the coat are most of such a stack's light. Measured on the bench (1 /
/// (variance × instructions per path) against the plain threshold, R/G/B): the coffee
/// machine at 85°/80° 1.09/1.46/1.08 (its G had been 0.92x the random walk), GHZ18's coated
/// diffuse there 0.92/0.98/0.98, within 2% at every other pair of the two; not kept over
/// thinner or layered media, which lost up to 16% at grazing (the mug's halves: 0.85 in R,
/// 0.84 in B; the table, coated diffuse with a scattering or absorbing slab 0.94-0.97). A
/// function of the stack and `wi`, so the roulette stays unbiased.
fn roulette_entry_scale(stack: &Stack, wi: Vec3) -> f32 {
    use crate::interface::Kind;
    let [top, base] = &stack.interfaces[..] else {
        return 1.0;
    };
    let dense = matches!(stack.slabs_of(1), [s] if s.scatters)
        && stack.gaps[1].scattering_depth >= ENTRY_SCALED_DEPTH;
    if wi.z <= 0.0
        || stack.gaps[0].count > 0
        || !dense
        || !matches!(top.kind, Kind::Dielectric)
        || !matches!(base.kind, Kind::Diffuse { .. })
    {
        return 1.0;
    }
    1.0 - crate::fresnel::dielectric(wi.z, top.eta_below / top.eta_above)
}

/// `roulette` below `below`, survivors raised to `survivor` (at least `below`), surviving with
/// probability at least `floor` (any function of the path so far keeps it unbiased; see
/// `peak_potential`).
#[inline]
fn roulette_floor(
    beta: &mut Rgb,
    below: f32,
    survivor: f32,
    floor: f32,
    rng: &mut Sampler,
) -> bool {
    let q = beta.max_element();
    if !(q > 0.0) || !q.is_finite() {
        return false;
    }
    if q < below && floor < 1.0 {
        let p = (q / survivor).max(floor);
        if rng.uniform() >= p {
            return false;
        }
        *beta /= p;
    }
    true
}

/// The exit side, and the index arithmetic that follows from it.
#[derive(Clone, Copy)]
struct Exit {
    top: bool,
    n: usize,
}

impl Exit {
    /// The exit of a path whose chain starts from `wo`: the top when `wo` points up.
    fn of(stack: &Stack, wo: Vec3) -> Exit {
        Exit {
            top: wo.z > 0.0,
            n: stack.n(),
        }
    }

    /// Chain index (gaps away from the exit gap) of gap `g`.
    #[inline]
    fn k(&self, g: usize) -> usize {
        if self.top {
            g
        } else {
            self.n - g
        }
    }
    /// Gap with chain index `k` (the map between gaps and chain indices is its own inverse).
    #[inline]
    fn gap(&self, k: usize) -> usize {
        self.k(k)
    }
    /// Gap on the exit side of interface `j`.
    #[inline]
    fn exit_gap(&self, j: usize) -> usize {
        if self.top {
            j
        } else {
            j + 1
        }
    }
    /// Interface on the exit side of the gap with chain index `k >= 1`.
    #[inline]
    fn interface_of(&self, k: usize) -> usize {
        if self.top {
            k - 1
        } else {
            self.n - k
        }
    }
    #[inline]
    fn towards(&self, w: Vec3) -> bool {
        (w.z > 0.0) == self.top
    }
}

#[derive(Clone, Copy)]
struct Link {
    u: Vec3,
    a: Rgb,
    pdf: f32,
    /// The mirror echo (see `echo`): the direction `m` light takes from a vertex of this gap
    /// to the gap's far interface, whose delta reflection sends it along `u`, and the factor
    /// (reflectance times the crossing back) that precedes `a`.
    mirror: Option<(Vec3, Rgb)>,
}

/// Mirror echoes of link `k` (direction `u`) in a gap whose far interface (away from the exit)
/// is exactly smooth and whose near interface is smooth too (or absent: the exit gap). Light
/// arriving along `u` at the near interface may reflect there, cross the gap, reflect off the
/// far interface and arrive along `u` again: with planar interfaces the loop closes, so the
/// value `a` of a link takes the geometric sum `E = 1 / (1 - R_near T(m) R_far T(u))`; and a
/// vertex of the gap may reach `u` through the far mirror, which no sampled direction can
/// find (both events are delta) — the `mirror` connection. A rough near interface needs
/// neither: its transmission connection after a delta reflection already has weight 1.
/// Tilted (normal-mapped) smooth interfaces do not close the loop and are left out.
fn echo(stack: &Stack, exit: Exit, k: usize, u: Vec3) -> (Rgb, Option<(Vec3, Rgb)>) {
    let planar_smooth = |it: &Interface| it.smooth && it.frame.is_none();
    if k + 1 > stack.n() {
        return (Rgb::ONE, None);
    }
    let far = &stack.interfaces[exit.interface_of(k + 1)];
    let near = (k >= 1).then(|| &stack.interfaces[exit.interface_of(k)]);
    if !planar_smooth(far) || near.is_some_and(|it| !planar_smooth(it)) {
        return (Rgb::ONE, None);
    }
    let g = exit.gap(k);
    let Some(rf) = far.sample_reflection(u, [0.0; 2]) else {
        return (Rgb::ONE, None);
    };
    let m = -rf.dir;
    let mirror = rf.weight * stack.gap_transmittance(g, u);
    let e = match near.and_then(|it| it.sample_reflection(-u, [0.0; 2])) {
        Some(rn) => {
            let gain = rn.weight * stack.gap_transmittance(g, m) * mirror;
            let inv = |x: f32| if x < 1.0 { 1.0 / (1.0 - x) } else { 0.0 };
            Rgb::new(inv(gain.x), inv(gain.y), inv(gain.z))
        }
        None => Rgb::ONE,
    };
    (e, Some((m, mirror)))
}

/// Samples of the chain's first link drawn when the gap under the exit interface does not
/// scatter (see `exit_samples`).
const EXIT_SAMPLES: usize = 3;

/// How many independent samples of link 1 (the direction under the exit interface) the
/// chain draws. Over a gap without scattering every vertex there is an interface vertex,
/// whose connection is cheap next to a path, and the spread of link 1 through the rough exit
/// interface is then the leading variance (a clear or absorbing gap modulates it by the base
/// lobe and the transmittance). Measured on the bench against one sample, at the random walk's
/// efficiency: coated diffuse over an absorbing gap 0.74-0.88x -> 1.0-3.9x in its absorbed
/// channels, lacquered metal (clear and absorbing gaps, the teapot, pbrt's coated conductor)
/// 1.0-1.4x -> 2.0-3.3x at normal and near-specular pairs, no pair worse beyond noise; with
/// a scattering gap (medium vertices connect too, each at a phase function and a
/// transmittance per sample) 1.2-1.4x -> 0.9-1.2x, so one sample there, but for a thin
/// scattering gap on a Lambertian base (`THIN_DEPTH`). Under the three-way
/// MIS (`three_way`: off the base's peak) `EXIT_SAMPLES_THREE_WAY`, used at the first base
/// vertex only. A stochastic exit interface pays a walk per sample.
fn exit_samples(stack: &Stack, exit: Exit, tw: bool, wi: Vec3) -> usize {
    if stack.n() < 2 {
        return 1;
    }
    let it = &stack.interfaces[exit.interface_of(1)];
    let scatters = stack.slabs_of(exit.gap(1)).iter().any(|s| s.scatters);
    if it.smooth || it.is_opaque() || it.stochastic() {
        1
    } else if scatters {
        let thin = stack.gaps[exit.gap(1)].scattering_depth < THIN_DEPTH;
        // Unmapped: a normal-mapped base's connections each walk its microsurface (not
        // measured with two samples; the demo's floor keeps one).
        let lambertian = base_under_exit(stack, exit).is_some_and(|(b, _)| {
            let base = &stack.interfaces[b];
            base.frame.is_none() && matches!(base.kind, crate::interface::Kind::Diffuse { .. })
        });
        if thin && lambertian && !tw {
            THIN_EXIT_SAMPLES
        } else {
            1
        }
    } else if tw && potential_applies(stack, exit, wi) {
        EXIT_SAMPLES_NARROW
    } else if tw {
        EXIT_SAMPLES_THREE_WAY
    } else {
        EXIT_SAMPLES
    }
}

/// Whether an interface vertex of the base under the exit gap connects to all `n1` samples of
/// link 1 (`connect_firsts`) rather than to the first: a Lambertian base at every vertex (its
/// connections are cheap, and its light comes back from every bounce alike), a glossy one at
/// the first base vertex only (`vertex` 2: the entry is vertex 1), where the single bounce is
/// the leading term and the spread of link 1 much of its variance; light that has bounced
/// more arrives spread over the lobe already, and each connection costs a microfacet
/// evaluation and a density (over a clear gap near grazing, eight vertices a path). The walk's
/// exit through the exit interface counts the chain's samples the vertex before it used.
/// Measured on the bench against every vertex (1 / (relative variance × instructions per
/// path), R/G/B): lacquered metal over a clear gap 1.03-1.06/1.03-1.11/1.03-1.13 at the
/// normal, oblique and grazing pairs, over an absorbing gap 1.01-1.03/1.01-1.12/1.01-1.13,
/// pbrt's coated conductor 1.01-1.06/1.02-1.08/1.03-1.09 (off the peak the three-way
/// strategies keep theirs: the same); the coated diffuse stacks lost 2-5% with it.
#[inline]
fn all_exit_samples(base: &Interface, vertex: u32) -> bool {
    vertex <= 2 || matches!(base.kind, crate::interface::Kind::Diffuse { .. })
}

/// Scattering depth (`Gap::scattering_depth`) of the gap under the exit interface below which,
/// over a Lambertian base without a normal map, it draws `THIN_EXIT_SAMPLES` samples of link
/// 1: light crosses it mostly without a collision (at normal incidence nine times in ten), so
/// its vertices are mostly the base's, as over a clear gap, and the spread of link 1 through
/// the rough exit interface leads the variance of what they connect. Measured on the bench's
/// table (slab of depth 0.06 under an α 0.15 coat; 1 / (relative variance × instructions per
/// path) against one sample, R/G/B): 1.12-1.13/1.54-1.65/1.14-1.23 at the normal, oblique,
/// near- and off-specular pairs, 1.07/1.07/0.96 at grazing, for 10% more instructions per
/// path; three samples gained more in G (1.66-1.80) but less in R and B (1.04-1.09,
/// 0.90-1.23) for 20% more.
const THIN_DEPTH: f32 = 0.1;
const THIN_EXIT_SAMPLES: usize = 2;

/// Samples of the chain's first link under the three-way MIS over a clear gap, connected at
/// the first base vertex only (light the entry sent down), each weighed by `four_weights`
/// with the chain strategy counted that many times (so are the other strategies' weights for
/// paths whose bounce is that vertex: the entry's reflected link and the next top vertex's
/// transmission connection). Off the base's peak over a clear gap the single bounce is the
/// leading term and the spread of link 1 through the rough top much of its variance, as near
/// the peak (`exit_samples`); later base vertices, whose light has bounced more, keep one
/// sample. Measured on the bench (1 / (variance × instructions per path), against one
/// sample, R/G/B): pbrt's coated conductor off-specular 0.97/1.16/1.23×, lacquered metal over
/// a clear gap 0.97/1.18/1.23×, over an absorbing gap 0.97/1.15/1.21×, the teapot oblique
/// 1.22/1.31/1.27× and off-specular 1.04/1.32/1.28×; three samples gained 1.15-1.42× in G/B
/// but lost 0.91× in R (the metal's bright channel, whose light bounces most).
const EXIT_SAMPLES_THREE_WAY: usize = 2;

/// `EXIT_SAMPLES_THREE_WAY` over a narrow base (where `peak_potential` applies), with the
/// three-way strategies at the first `THREE_WAY_SOURCE_VERTICES` only: see there.
const EXIT_SAMPLES_NARROW: usize = 3;

/// Over a narrow base (where `peak_potential` applies), the vertices of a path that may be
/// the source of the three-way strategies (the entry, vertex 1, and the first reflection under
/// the top, vertex 3; a later reflection under the top keeps the two-way weights, and a base
/// vertex connects along the twice-reflected link only when the next vertex may be a source).
/// The roulette's floor keeps the light trapped between the two narrow lobes alive for the
/// bright channel, and each later bounce took the full machinery (the teapot off-specular: 8.1
/// vertices a path against the random walk's 5.0, 2.5x its instructions), while the absorbed
/// channels' light is the single bounce. Measured on the bench's teapot (1 / (relative variance
/// × instructions per path) against every vertex and two exit samples, R/G/B): off-specular
/// 0.89/1.23/1.20, oblique 1.08/1.15/1.13, the other pairs within 0.3% (the cap alone:
/// 0.92/1.14/1.14 and 1.05/1.09/1.09); over wider bases the cap lost up to 0.19x in R (weak
/// near-specular, the lacquered metals, pbrt's coated conductor, the paper's Fig. 2 stack) and
/// three exit samples 0.94-0.95x: narrow bases only.
const THREE_WAY_SOURCE_VERTICES: u32 = 3;

/// Where light enters through the exit interface (reflection) over a gap with `n1 > 1` exit
/// samples (`exit_samples`: no scattering there), the single bounce off the interface below
/// is the leading term and both of its ends spread through the rough exit interface: the
/// entry's refraction is drawn `n1` times too, and the base connects each refraction to each
/// exit sample (`n1 * n1` pairs, each one of that many samples of the connection in its MIS
/// weight); the walk goes on from one refraction. Returns the base interface and the gap.
/// Measured on the bench (efficiency against `n1` samples of the exit link alone): lacquered
/// metal over clear and absorbing gaps, the teapot and pbrt's coated conductor 1.2-1.9x at
/// the normal, oblique, grazing and near-specular pairs (4 refractions: the same). Where
/// either direction is within `SPLIT_MAX_SIN` of grazing (the bench's 85°/80° pair) a glossy
/// base loses (0.85x in the metal's bright channel: its refraction lies near the critical
/// angle, and the light the base sends back along it is trapped by total internal
/// reflection), and only a Lambertian base splits. Over a Lambertian base the light comes
/// back again and again and the single bounce is a smaller part of it: away from grazing the
/// channel that is not absorbed loses 1.2-1.3x. At grazing the refraction's weight through the
/// rough top varies most, and the base's connections do not depend on the direction light
/// arrives along (`connect_firsts` is the same for every refraction, so the extra ones cost a
/// sample and a transmittance each): measured against one refraction (1 / (relative variance
/// × instructions per path), R/G/B) coated diffuse over an absorbing gap 1.09/1.70/1.83 and
/// pbrt's coated diffuse (a clear gap) 1.18, for 25% more instructions per path. A Lambertian
/// base over a scattering gap (the thin slab of `THIN_EXIT_SAMPLES`) is left out: a
/// refraction that collides there would carry the split's share to a later base vertex.
fn split_entry(stack: &Stack, exit: Exit, n1: usize, wi: Vec3, wo: Vec3) -> Option<(usize, usize)> {
    if n1 < 2 {
        return None;
    }
    let cos = wi.z.abs().min(wo.z.abs());
    let grazing = 1.0 - cos * cos > SPLIT_MAX_SIN * SPLIT_MAX_SIN;
    let (base, gap) = base_under_exit(stack, exit)?;
    let it = &stack.interfaces[base];
    let splits = if it.plain_lambertian().is_some() {
        grazing && !stack.slabs_of(gap).iter().any(|s| s.scatters)
    } else {
        !grazing && !matches!(it.kind, crate::interface::Kind::Diffuse { .. })
    };
    (!it.smooth && splits).then_some((base, gap))
}

/// The interface on the far side of the gap under the exit interface, and that gap.
fn base_under_exit(stack: &Stack, exit: Exit) -> Option<(usize, usize)> {
    if stack.n() < 2 {
        None
    } else if exit.top {
        Some((1, 1))
    } else {
        Some((stack.n() - 2, stack.n() - 1))
    }
}

/// The exit connection of light's first collision in the slab under the entry, in
/// expectation over the collision's depth given that the flight collides there (a
/// conditional expectation, so the walk's either-or of colliding or passing, and its
/// covariance with the rest of the path, stay as they were). Light has entered through the
/// exit interface along `d` into a scattering, non-SGGX slab at the top of the gap, with
/// throughput `beta`, and the gap's chain link `u` connects to the exit (no mirror echo, no
/// camera in the gap: the connection's weight is 1). A collision at distance t has weight
/// albedo σt e^{−σt t} / p(t) (`Slab::fly`) and its connection the transmittance
/// e^{−σt t |d.z| / |u.z|} to the exit, so over the slab (length L = h / |d.z|) the
/// connection's expectation is albedo · phase · a · (1 − e^{−σt L k}) / k per channel, with
/// k = 1 + |d.z| / |u.z|; divided by the flight's probability of colliding in the slab
/// (its channel mixture, `Slab::mixture`). What the sampled connection varied with
/// its depth is gone: in absorbing media, where light comes back mostly from its first
/// collision, that was most of the variance (measured on the bench against the sampled
/// connection: the red mugs' G/B 1.3-4x, the coffee machine's B 2-4x, car paint's R
/// 1.2-1.75x; stacks without a collision there unchanged, the table's thin slab 0.95x).
/// Returns the expectation without the condition (per unit of `beta`) and the probability of
/// colliding in the slab (the conditional expectation is their ratio). Out of line, like
/// `unconditional_channels`: inlined into `light_path`, they made every stack's paths 6%
/// slower (measured against the random walk in one process), first collisions or not.
#[inline(never)]
fn first_collision(
    stack: &Stack,
    exit: Exit,
    chain: &mut Chain,
    cam: Option<Camera>,
    beta: Rgb,
    d: Vec3,
) -> Option<(Rgb, f32)> {
    let gap = 1;
    if stack.n() < 2 || !exit.top || d.z >= 0.0 || cam.is_some_and(|c| c.gap == gap) {
        return None;
    }
    if stack.gaps[gap].anisotropic {
        return None;
    }
    let slab = stack.slabs_of(gap).first().filter(|s| s.scatters)?;
    let l = chain.get(stack, exit, exit.k(gap))?;
    if l.mirror.is_some() || l.u.z <= 0.0 {
        return None;
    }
    let len = slab.thickness / d.z.abs();
    let k = 1.0 + d.z.abs() / l.u.z;
    let s = slab.sigma_t;
    let connection = slab.albedo * slab.phase(-d, l.u) * l.a / k
        * (Rgb::ONE - crate::medium::attenuation(s * (len * k)));
    // The flight's channel mixture (`Slab::fly`): grey extinction needs none.
    let collides = Rgb::ONE - crate::medium::attenuation(s * len);
    let p = if s.x == s.y && s.x == s.z {
        collides.x
    } else {
        (crate::medium::channel_mixture(slab.mixture(beta)) * collides).element_sum()
    };
    (p > 0.0).then_some((connection, p))
}

/// Mean cosine below which a slab counts as isotropic for `unconditional_channels`.
const ISOTROPIC_G: f32 = 0.05;

/// Over a glossy or transmitting base: where the return of light that passes the slab, and of
/// what follows a collision there, stays below this fraction of the slab's albedo, a channel
/// makes the first collision's connection unconditionally (see `unconditional_channels`).
const FIRST_COLLISION_RETURN: f32 = 0.3;

/// The share of diffuse light arriving at the coat from inside that the coat sends back down
/// (a smooth dielectric of index 1.5: `1 - (1 - 0.092) / 1.5^2`), for
/// `unconditional_channels`' model of what follows a collision.
const COAT_RETURN: f32 = 0.6;

/// The channels in which `first_collision`'s expectation is made at the entry without the
/// condition that the flight collides in the slab, the walk then skipping that connection in
/// those channels (per channel, so each channel's estimate stays unbiased). With `p` the
/// chance to collide, `c` the connection given a collision, `l` what the path brings back
/// after it and `r` what it brings back if it passes, the conditional expectation's variance
/// exceeds the unconditional one's by `p c (1 - p) (c + 2 (l - r))`: the either-or pays
/// where passing light brings back more than what follows a collision and half its
/// connection (a bright base or bright media below); elsewhere it is only noise. Isotropic
/// slabs only (car paint's g 0.4 slab lost 0.6-0.8x in R); per channel, at normal incidence:
///
/// * Over a Lambertian base, by that sign, in units of the light the base returns: `c` the
///   isotropic phase function times the mean transmittance to the top over the collision's
///   depth, `r` the base (times the slabs below by their absorption depth) seen through the
///   slab by its absorption over a diffuse path (twice its depth), less the base's direct
///   return where the entry made it (`uncollided_entry`); `l` the scattered light, half going
///   down, half up and sent back by the coat (`COAT_RETURN`), returning as passing light
///   does, and its next collision's connection.
/// * Over other bases (a lobe whose return depends on the directions), where both returns,
///   light that crosses the slab twice without a collision and the second collision's share
///   (albedo² times the collision probability), stay below `FIRST_COLLISION_RETURN` times the
///   albedo.
///
/// Measured on the bench against the conditional expectation (relative variance, the time
/// the same): the red mugs' G/B 3.3-8.9x, the coffee machine's B 4x, the table's B 2-4x, the
/// mug's left half G 1.09-1.23x and B 1.44-1.50x, GHZ18's coated diffuse R 1.10-1.16x; the
/// coffee machine's R 0.96x (the model's one miss); the channels left alone would have lost
/// up to 0.6x (the coffee machine's G, the table's G). The first rule alone had left the
/// mug's and GHZ18's channels out.
#[inline(never)]
fn unconditional_channels(stack: &Stack, slab: &crate::medium::Slab, uncollided: Rgb) -> Rgb {
    use crate::interface::Kind;
    let isotropic = matches!(slab.phase, crate::medium::Phase::Hg(g) if g.abs() < ISOTROPIC_G);
    if !isotropic {
        return Rgb::ZERO;
    }
    let base = stack.interfaces.last().map(|it| &it.kind);
    let mut below = match base {
        Some(Kind::Diffuse { albedo }) => *albedo,
        _ => Rgb::ONE,
    };
    for g in 1..stack.n() {
        for s in stack.slabs_of(g).iter().skip(usize::from(g == 1)) {
            let albedo = if s.scatters { s.albedo } else { Rgb::ZERO };
            below *=
                crate::medium::attenuation(2.0 * s.sigma_t * s.thickness * (Rgb::ONE - albedo));
        }
    }
    let a = slab.albedo;
    let tau = slab.sigma_t * slab.thickness;
    // One crossing's transmittance; two crossings are its square.
    let once = crate::medium::attenuation(tau);
    let mut share = Rgb::ZERO;
    if let Some(Kind::Diffuse { .. }) = base {
        // Through the slab over a diffuse path: twice its absorption depth.
        let up = crate::medium::attenuation(2.0 * tau * (Rgb::ONE - a));
        for c in 0..3 {
            let connection = 0.25 * a[c] * 0.5 * (1.0 + once[c]);
            let back = below[c] * up[c];
            let passed = back - below[c] * uncollided[c] * once[c] * once[c];
            let later = a[c] * (0.5 * (1.0 + COAT_RETURN) * back + (1.0 - once[c]) * connection);
            if a[c] > 0.0 && connection + 2.0 * (later - passed) > 0.0 {
                share[c] = 1.0;
            }
        }
        return share;
    }
    let passed = once * once * below;
    let later = a * a * (Rgb::ONE - once);
    for c in 0..3 {
        if a[c] > 0.0 && passed[c] + later[c] < FIRST_COLLISION_RETURN * a[c] {
            share[c] = 1.0;
        }
    }
    share
}

/// Where light enters through the exit interface over a gap that scatters (`uncollided_entry`),
/// the base's connection of light that crossed the gap without a collision is made at the
/// entry with the gap's transmittance as its weight, and the walk, which crosses without a
/// collision only with that probability, skips it (per channel: the two split each channel's
/// share between them). In absorbing media the single bounce off the base was a rare event of
/// the free flight with a large value. Measured on the bench against the walk alone
/// (efficiency per channel): coated metal over scattering media at the normal, oblique,
/// grazing and near-specular pairs 1.5-200x in the absorbed channels, 1.1-6x in most others
/// (car paint oblique 0.81x -> 22-37x the random walk in R and G). Further than
/// `UNCOLLIDED_PEAK_WIDTHS` from a glossy base's peak the connection is small and 5-15%
/// slower: none there. Over a Lambertian base
/// the light that collides in the gap can bring back about as much as the base would have,
/// and the walk's either-or then has a negative covariance with the rest of the path that
/// the entry's connection gives up (all channels: the coffee machine's B 0.75-0.95x, GHZ18's
/// diffuse stack in G/B 0.85-0.97x, the table's G/B 0.6x), so there only the channels
/// `LAMBERTIAN_MAX_T` and `LAMBERTIAN_RETURN` pick (the mug 1.06-1.44x in every channel,
/// GHZ18's diffuse stack 1.0-3.0x and the coffee machine 1.1-1.4x in R, the others within the
/// noise). Light entering from below is left to the walk.
fn uncollided_entry(
    stack: &Stack,
    exit: Exit,
    n1: usize,
    tw: bool,
    wi: Vec3,
    wo: Vec3,
) -> Option<(usize, usize, Rgb)> {
    if n1 > 1 || tw || !exit.top {
        return None;
    }
    let (base, gap) = base_under_exit(stack, exit)?;
    let slabs = stack.slabs_of(gap);
    let it = &stack.interfaces[base];
    if !slabs.iter().any(|s| s.scatters) || it.smooth {
        return None;
    }
    let share = match it.kind {
        crate::interface::Kind::Diffuse { albedo } => {
            // Per channel, from the layers at normal incidence: the base's direct return
            // against the gap's first backscatter, and a gap the walk often fails to cross.
            let t = stack.gap_transmittance(gap, Vec3::Z);
            let tau = slabs
                .iter()
                .fold(Rgb::ZERO, |a, s| a + s.sigma_t * s.thickness);
            let scattered = slabs.iter().fold(Rgb::ZERO, |a, s| {
                a + s.sigma_t * s.thickness * if s.scatters { s.albedo } else { Rgb::ZERO }
            });
            let mut share = Rgb::ZERO;
            for c in 0..3 {
                let a = if tau[c] > 0.0 {
                    scattered[c] / tau[c]
                } else {
                    0.0
                };
                let back = 0.5 * a * (1.0 - t[c]);
                if t[c] < LAMBERTIAN_MAX_T && albedo[c] * t[c] > LAMBERTIAN_RETURN * back {
                    share[c] = 1.0;
                }
            }
            share
        }
        _ if peak_distance(stack, wi, wo) > UNCOLLIDED_PEAK_WIDTHS => Rgb::ZERO,
        _ => Rgb::ONE,
    };
    (share != Rgb::ZERO).then_some((base, gap, share))
}

/// Over a Lambertian base, the channels where the entry makes the uncollided connection: the
/// gap's transmittance at normal incidence is below `LAMBERTIAN_MAX_T` (else the walk almost
/// always crosses and the connection only costs time) and the base's direct return (albedo
/// times transmittance) exceeds `LAMBERTIAN_RETURN` times the gap's first backscatter (half
/// its albedo times what it stops); elsewhere the walk's either-or is nearly antithetic.
const LAMBERTIAN_MAX_T: f32 = 0.6;
const LAMBERTIAN_RETURN: f32 = 1.5;

/// Distance from a glossy base's peak (`peak_distance`, in roughness widths) beyond which the
/// entry does not make the uncollided connection. Measured on the bench (efficiency against
/// the walk alone, R/G/B): car paint's off-specular pair at 2.1 widths 1.12/1.19/0.98x; at
/// 3.2 widths and more (GHZ18's conductor, the brushed lacquer, the red mugs, off-specular)
/// 0.80-0.97x, the connection small and the walk's either-or nearly antithetic there.
const UNCOLLIDED_PEAK_WIDTHS: f32 = 2.5;

/// Transmittance of the gap (largest channel) below which the entry's uncollided connection
/// is left to the walk.
const UNCOLLIDED_MIN: f32 = 1e-3;

/// Sine of the polar angle (of either direction) above which an entry is not split (72°).
const SPLIT_MAX_SIN: f32 = 0.95;

/// The chain of directions from the exit, extended lazily as the walk goes deeper.
struct Chain {
    links: ArrayVec<Link, { MAX + 1 }>,
    rng: Sampler,
    /// Number of independent samples of link 1 (`exit_samples`); the deeper links continue
    /// from the first.
    n1: usize,
    /// All samples of link 1 once drawn (`firsts`), with `a` times the gap's transmittance
    /// along `u` (what every connection to them takes); broken ones have `a = 0`.
    firsts: ArrayVec<Link, EXIT_SAMPLES>,
}

impl Chain {
    fn new(stack: &Stack, exit: Exit, wo: Vec3, seed: u64) -> Chain {
        let mut links = ArrayVec::new();
        links.push(Link {
            u: wo,
            a: Rgb::splat(1.0 / wo.z.abs()),
            pdf: 0.0,
            mirror: echo(stack, exit, 0, wo).1,
        });
        Chain {
            links,
            rng: Sampler::new(seed),
            n1: 1,
            firsts: ArrayVec::new(),
        }
    }

    /// Link `k1` sampled from the link before it (`a = 0` when the step fails).
    fn step(&mut self, stack: &Stack, exit: Exit, k1: usize, prev: Link) -> Link {
        let it = &stack.interfaces[exit.interface_of(k1)];
        let gap_prev = exit.gap(k1 - 1);
        // The sampled direction points away from the interface into the deeper gap; the link
        // stores the direction light travels there, towards the exit.
        match it.chain_step(prev.u, self.rng.next2()) {
            Some(s) => {
                let (e, mirror) = echo(stack, exit, k1, -s.dir);
                let a = prev.a * stack.gap_transmittance(gap_prev, prev.u) * s.ratio * e;
                Link {
                    u: -s.dir,
                    a,
                    pdf: s.pdf,
                    mirror,
                }
            }
            None => Link {
                u: prev.u,
                a: Rgb::ZERO,
                pdf: 0.0,
                mirror: None,
            },
        }
    }

    /// All `n1` samples of link 1, the first being `get(.., 1)`'s (which may be broken
    /// while the others are not, so callers skip links with `a = 0` and divide by `n1`),
    /// their `a` times the transmittance of the gap under the exit interface along `u`.
    fn firsts(&mut self, stack: &Stack, exit: Exit) -> &[Link] {
        if self.firsts.is_empty() {
            self.get(stack, exit, 1);
            let (l0, l1) = (self.links[0], self.links[1]);
            self.firsts.push(l1);
            for _ in 1..self.n1 {
                let l = self.step(stack, exit, 1, l0);
                self.firsts.push(l);
            }
            for l in self.firsts.iter_mut() {
                l.a *= stack.gap_transmittance(exit.gap(1), l.u);
            }
        }
        &self.firsts
    }

    /// Link `k`, or None when the chain is broken above it (total internal reflection).
    /// Inline for the links drawn already (every vertex asks for its gap's link).
    #[inline]
    fn get(&mut self, stack: &Stack, exit: Exit, k: usize) -> Option<Link> {
        match self.links.get(k) {
            Some(l) => (l.a != Rgb::ZERO).then_some(*l),
            None => self.extend(stack, exit, k),
        }
    }

    /// `get` for a link not drawn yet: the chain is extended down to it.
    #[inline(never)]
    fn extend(&mut self, stack: &Stack, exit: Exit, k: usize) -> Option<Link> {
        while self.links.len() <= k {
            let k1 = self.links.len();
            let prev = *self.links.last()?;
            if prev.a == Rgb::ZERO {
                return None;
            }
            let link = self.step(stack, exit, k1, prev);
            self.links.push(link);
        }
        let l = self.links[k];
        (l.a != Rgb::ZERO).then_some(l)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Prev {
    Entry,
    /// Light sent down into the gap under the top (by the entry's refraction, a medium vertex
    /// or a reflection under the top), with the density of that direction: the first
    /// direction of a path the three-way MIS covers; and, for a reflection under the top of
    /// light the base sent up, the relative density `x` of the fourth strategy (see
    /// `four_weights`), else 0.
    DownFrom(f32, f32),
    /// A reflection on the exit side of an interface, with the density of its sampled
    /// direction, and, when the light came straight from `DownFrom`, that density, the
    /// density of the reflection sampled backwards (from the reflected direction) and `x`.
    ExitReflection(f32, Option<(f32, f32, f32)>),
    /// The entry's refraction by a rough interface (after smooth ones only), towards the exit,
    /// with the density of its direction: like a reflection on the exit side, the next
    /// interface's transmission connection competes with the chain connection made there.
    Entered(f32),
    /// A medium vertex of the gap under the exit interface that sent light towards it
    /// (`exit_mis`): the direction it arrived along, its depth and slab, and the density of
    /// arriving there in the camera's gap (`Camera::arrival`; infinite elsewhere).
    FromMedium {
        incoming: Vec3,
        z: f32,
        slab: u32,
        arrive: f32,
    },
    Other,
}

/// The connection state after a scattering at an interface. Crossing a smooth interface
/// keeps "entry" and "after a smooth reflection" (the crossing is deterministic, so the
/// next connection still has no competitor); it ends the MIS pairing of a rough reflection,
/// whose chain link then came through the smooth interface and takes the whole weight.
#[inline]
fn next_prev(prev: Prev, reflected: bool, from_exit_side: bool, delta: bool, pdf: f32) -> Prev {
    if reflected {
        if from_exit_side {
            Prev::ExitReflection(pdf, None)
        } else {
            Prev::Other
        }
    } else if delta {
        match prev {
            Prev::Entry => Prev::Entry,
            Prev::ExitReflection(p, _) if p == f32::INFINITY => prev,
            _ => Prev::Other,
        }
    } else if prev == Prev::Entry && !from_exit_side {
        Prev::Entered(pdf)
    } else {
        Prev::Other
    }
}

/// Base roughness below which `peak_potential` applies.
const POTENTIAL_BASE_ALPHA: f32 = 0.04;

/// A survivor of the roulette contributes at most about this many times what its path has
/// gathered (`peak_potential`).
const POTENTIAL_FACTOR: f32 = 4.0;

/// Vertices of a path after which `peak_potential` no longer raises the roulette's survival.
const POTENTIAL_VERTICES: u64 = 32;

/// Over a clear or absorbing gap onto a narrow glossy base (`POTENTIAL_BASE_ALPHA`, the
/// teapot's α 0.025 under an α 0.01 coat), the light the top reflects back down may reach
/// the base within a roughness width of its peak towards the chain link, and connect there at
/// up to the base's peak value `V` (per channel, returned here): off that peak the single
/// bounce is small, so a roulette survivor (throughput 0.25 after a Fresnel reflection of
/// 4-8%) contributed up to 1500 times the mean, and the per-path variance moved with the few
/// such samples a run drew (relative σ 0.3-2.2 in R off-specular, depending on the seeds).
/// The roulette then keeps a path with probability at least `beta V / (POTENTIAL_FACTOR f)`
/// (`f` what the path has gathered, per channel, the largest), which bounds a survivor's
/// contribution by a few times that. Measured on the bench against the plain roulette: the
/// teapot's off-specular R 0.30 and 2.2 → 0.18 relative σ at both seed ranges (7.5x GHZ18
/// instead of 0.2-5x) for 2.4x the vertices, its G/B 12.7 / 7.6x → 6.8 / 3.9x the better
/// baseline; over the wider bases (α 0.05-0.1) it cost their absorbed channels 10-35% off
/// the peak for little, so not there.
fn peak_potential(stack: &Stack, exit: Exit, chain: &mut Chain, wi: Vec3) -> Option<Rgb> {
    if !potential_applies(stack, exit, wi) {
        return None;
    }
    let base = &stack.interfaces[1];
    let l = chain.get(stack, exit, 1)?;
    // The direction whose mirror image is the link: the peak of the base's lobe.
    let m = Vec3::new(-l.u.x, -l.u.y, l.u.z);
    Some(base.eval(m, l.u) * stack.gap_transmittance(1, l.u) * l.a)
}

/// Whether `peak_potential` applies: light entering the top over a clear or absorbing gap
/// onto a narrow glossy base without a normal map.
fn potential_applies(stack: &Stack, exit: Exit, wi: Vec3) -> bool {
    if !exit.top || wi.z <= 0.0 || stack.n() != 2 || stack.slabs.iter().any(|s| s.scatters) {
        return false;
    }
    let base = &stack.interfaces[1];
    let g = base.ggx;
    let glossy = !base.smooth && !matches!(base.kind, crate::interface::Kind::Diffuse { .. });
    glossy && (g.ax * g.ay).sqrt() < POTENTIAL_BASE_ALPHA && base.frame.is_none()
}

/// The roulette's floor for a path with throughput `beta` that has gathered `f`, under a
/// base whose peak connection is worth `v` (`peak_potential`).
#[inline]
fn potential_floor(v: Rgb, beta: Rgb, f: Rgb) -> f32 {
    let mut m = 0.0f32;
    for c in 0..3 {
        if f[c] > 0.0 {
            m = m.max(beta[c] * v[c] / (POTENTIAL_FACTOR * f[c]));
        }
    }
    m
}

/// Roughness below which the interface under the top counts as narrow (see `eval_path`).
const NARROW_ALPHA: f32 = 0.25;

/// Near the base's peak (not `off_peak`), the medium vertices of a path at which the
/// three-way strategies connect along the reflected link (the first ones; later vertices keep
/// the two-way weights, a function of the path, so the weights stay a partition of unity).
/// Light that has scattered a few times arrives spread over the directions, and the link, one
/// direction near the peak, brings back little for the time. Measured on the bench (1 /
/// (relative variance × instructions per path) against every vertex, R/G/B): the dense
/// forward medium over an α 0.01 metal 1.10/1.08-1.09/1.06 at the normal, grazing and
/// near-specular pairs (10% fewer instructions), weak near-specular 1.01-1.02; off the
/// peak light reaches the lobe only after scattering, and the cap lost there (weak
/// near-specular off-specular 0.07x in R, the paper's Fig. 2 stack 0.78-1.0x).
const THREE_WAY_MEDIUM_VERTICES: u32 = 4;

/// Whether the three-way MIS applies to light that is sent down into gap 1 (under the top),
/// reflects once on the interface below and leaves straight up through the top: light
/// enters and leaves through the top, the top is exposed, both interfaces are rough and not
/// normal-mapped, and the one below is glossy (a Lambertian base gains nothing from it).
/// Under a normal map every one of its connections evaluates the mapped interfaces by a walk
/// of their microsurface, whose estimates are heavy-tailed: measured on the demo's teapot
/// (mapped coat α 0.02 over a mapped metal α 0.08), without them its eval costs 3.2 µs a call
/// instead of 5.5 (the random walk 2.8) and the render's evaluation noise falls 6x (4.8e-4 ->
/// 8.1e-5 per pixel at 32 spp, the random walk's 1.3e-4).
fn three_way(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
    wi.z > 0.0
        && wo.z > 0.0
        && stack.n() >= 2
        && stack.gaps[0].count == 0
        && !stack.interfaces[0].smooth
        && !stack.interfaces[1].smooth
        && stack.interfaces[0].frame.is_none()
        && stack.interfaces[1].frame.is_none()
        && !stack.interfaces[0].is_opaque()
        && !matches!(
            stack.interfaces[1].kind,
            crate::interface::Kind::Diffuse { .. }
        )
}

/// Base roughness below which the three-way strategies pay for their time over a scattering
/// gap, and the reduced optical depth `sum tau (1 - g)` of that gap above which they do not.
const THREE_WAY_BASE_ALPHA: f32 = 0.075;
const THREE_WAY_REDUCED_DEPTH: f32 = 2.0;

/// Whether the three-way strategies are worth their cost over a scattering gap under the top:
/// they find light that crosses the gap nearly straight to a narrow base lobe and back. Measured
/// on the bench against the random walk: with them, a coat over a dense forward medium over an
/// alpha 0.01 metal gains 5-15x, the paper's Fig. 2 stack (base alpha 0.05, tau 1) up to 17x
/// off-specular; without them, a base of alpha >= 0.1 (car paint, brushed lacquer, GHZ18's
/// conductor) or a dense isotropic gap (red mug, tau(1-g) 3.2) runs 1.4-1.7x faster at about
/// the same variance (car paint 0.6x -> 0.95x, red mug 0.5x -> 0.75x in R).
fn scattering_gap_pays(stack: &Stack) -> bool {
    base_width(stack) < THREE_WAY_BASE_ALPHA && reduced_depth(stack) < THREE_WAY_REDUCED_DEPTH
}

/// Roughness (geometric mean of the two axes) of the interface under the top.
fn base_width(stack: &Stack) -> f32 {
    let g = stack.interfaces[1].ggx;
    (g.ax * g.ay).sqrt()
}

/// Reduced optical depth `sum tau (1 - g)` (channel mean, SGGX counted as isotropic) of the
/// scattering slabs of the gap under the top.
fn reduced_depth(stack: &Stack) -> f32 {
    stack
        .slabs_of(1)
        .iter()
        .filter(|s| s.scatters)
        .map(|s| {
            let g = match s.phase {
                crate::medium::Phase::Hg(g) => g.max(0.0),
                crate::medium::Phase::Sggx(_) => 0.0,
            };
            s.sigma_t.element_sum() / 3.0 * s.thickness * (1.0 - g)
        })
        .sum()
}

/// Base roughness below which, off the base's peak over a scattering gap of reduced depth below
/// `THREE_WAY_REDUCED_DEPTH` whose base is too wide for `scattering_gap_pays`, the medium
/// vertices connect along the reflected link (`medium_link_pays`).
const MEDIUM_LINK_BASE_ALPHA: f32 = 0.125;

/// Whether, off the peak of an opaque base under a scattering gap that `scattering_gap_pays`
/// leaves out for the base's width, the three-way strategies pay at the medium vertices alone: light that
/// scattered reaches the base's lobe towards the chain link only from a narrow set of
/// directions, which the walk's own sampled direction finds by chance (the base's chain
/// connections after a medium vertex were 58-73% of the brushed lacquer's variance off the
/// peak for 25-32% of its value) and the reflected link samples from the exit side. The
/// entry's refraction and the reflections under the top keep the two-way weights and there is
/// no fourth strategy (`Reflected2`): over these wider bases they cost time for nothing
/// (measured: 19% more instructions per path at the same variance). Measured on the bench's
/// off-specular pair (1 / (relative variance × instructions per path) against the two-way
/// strategies, R/G/B): the brushed lacquer (SGGX medium over an α 0.1 metal) 1.13/1.29/1.78,
/// GHZ18's conductor (τ 1 isotropic medium over α 0.1) 1.33/4.03/2.50 (the variance at
/// 0.19-0.68x for 30% more instructions); car paint (α 0.15) 1.56/1.21/0.91, left out for its
/// B; the red mugs' dense medium (reduced depth 3.2) 0.84 in R; eight slabs, whose
/// interface under the top is a rough dielectric that lets most light through, 0.92 (the
/// same variance). Opaque bases only. A function of the stack, so the choice keeps the
/// estimator unbiased.
fn medium_link_pays(stack: &Stack) -> bool {
    stack.interfaces[1].is_opaque()
        && base_width(stack) < MEDIUM_LINK_BASE_ALPHA
        && reduced_depth(stack) < THREE_WAY_REDUCED_DEPTH
}

/// Near the base's specular peak over a scattering gap, the three-way strategies pay only when
/// the base's lobe is narrower than the top's (the chain's directions through the top then
/// spread wider than the lobe they are evaluated on): measured on the bench against the
/// uncollided entry at the normal, oblique, grazing and near-specular pairs, the dense
/// forward medium over an α 0.01 metal under an α 0.05 coat keeps them (without: 0.44-0.77x in
/// its absorbed channels) and weak near-specular (α 0.007 under α 0.1) too (0.25-0.5x), while
/// the paper's Fig. 2 stack (α 0.05 under α 0.05) runs 2-14x better without them (0.79x in B
/// at the oblique pair).
fn base_narrower(stack: &Stack) -> bool {
    let width = |it: &Interface| (it.ggx.ax * it.ggx.ay).sqrt();
    width(&stack.interfaces[1]) < width(&stack.interfaces[0])
}

/// Whether `wi -> wo` lies off the specular peak of the base under the top: the half vector of
/// the two directions refracted (smoothly) into the gap is more than two roughness widths
/// from the normal, or a refraction is impossible. A function of the stack and the directions
/// only, so choosing strategies by it keeps the estimator unbiased.
fn off_peak(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
    peak_distance(stack, wi, wo) > 2.0
}

/// The direction `w` above the top refracted smoothly into the gap under it, as the direction
/// pointing up along which light there leaves towards `w` (None where it cannot refract).
fn into_gap(stack: &Stack, w: Vec3) -> Option<Vec3> {
    let top = &stack.interfaces[0];
    let eta = top.eta_below / top.eta_above;
    let t = Vec3::new(w.x / eta, w.y / eta, 0.0);
    let z2 = 1.0 - t.length_squared();
    (z2 > 0.0).then(|| Vec3::new(t.x, t.y, z2.sqrt()))
}

/// The distance of `wi -> wo` from the specular peak of the base under the top, in roughness
/// widths (see `off_peak`; infinite where a refraction is impossible).
fn peak_distance(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    let (Some(a), Some(b)) = (into_gap(stack, wi), into_gap(stack, wo)) else {
        return f32::INFINITY;
    };
    let h = a + b;
    let g = stack.interfaces[1].ggx;
    let (x, y) = (h.x / (h.z * g.ax), h.y / (h.z * g.ay));
    (x * x + y * y).sqrt()
}

/// The chain's link under the top reflected backwards by the interface below it: light that
/// arrives at that interface from `up` (pointing up) leaves along the chain direction; `a`
/// is the value from there to the exit over the density `p_rev` of `up`, `p_fwd` the density
/// of the chain direction given `up`, `p_chain` the chain's density.
#[derive(Clone, Copy)]
struct Reflected {
    up: Vec3,
    a: Rgb,
    p_rev: f32,
    p_fwd: f32,
    p_chain: f32,
}

impl Reflected {
    fn new(stack: &Stack, chain: &mut Chain, exit: Exit, rng: &mut Sampler) -> Option<Reflected> {
        let l = chain.get(stack, exit, 1)?;
        let base = &stack.interfaces[1];
        let s = base.sample_exact(l.u, rng.next3())?;
        if s.dir.z <= 0.0 || s.is_delta() {
            return None;
        }
        let a = base.eval(s.dir, l.u) * stack.gap_transmittance(1, l.u) * l.a / s.pdf;
        Some(Reflected {
            up: s.dir,
            a,
            p_rev: s.pdf,
            p_fwd: WalkSampler::at(stack, 1, true).pdf(base, s.dir, l.u)
                * crossing(scattering_depth(stack, 1, None), l.u),
            p_chain: l.pdf,
        })
    }

    /// Weight of the backward-sampled strategy for a vertex sending light down along
    /// `-up` with density `p_down` (and fourth-strategy density `x`), against a chain
    /// connection of `n` samples.
    #[inline]
    fn weight(&self, p_down: f32, x: f32, n: f32) -> f32 {
        four_weights(p_down, self.p_chain, self.p_fwd, self.p_rev, x, n)[2]
    }
}

/// The reflected link reflected once more, backwards by the top seen from below: light the
/// base sends up along `up2` reflects under the top into `-r.up` and then follows `r` to the
/// exit. `a` is the value from the top's reflection to the exit over `p_rev` (the density of
/// `-up2` sampled from `-r.up`), `p_down` the top's density of `-r.up` given `up2` times its
/// crossing factor. Connecting a base vertex to it samples the path base -> top -> base ->
/// exit from the exit side, where two narrow lobes in a row defeat the other strategies.
#[derive(Clone, Copy)]
struct Reflected2 {
    up2: Vec3,
    a: Rgb,
    p_rev: f32,
    p_down: f32,
}

impl Reflected2 {
    fn new(stack: &Stack, r: &Reflected, depth1: f32, rng: &mut Sampler) -> Option<Reflected2> {
        let top = &stack.interfaces[0];
        let d = -r.up;
        let s = top.sample_exact(d, rng.next3())?;
        if s.dir.z >= 0.0 || s.is_delta() {
            return None;
        }
        let a = top.eval(s.dir, d) * stack.gap_transmittance(1, d) * r.a / s.pdf;
        Some(Reflected2 {
            up2: -s.dir,
            a,
            p_rev: s.pdf,
            p_down: WalkSampler::at(stack, 0, false).pdf(top, s.dir, d) * crossing(depth1, d),
        })
    }
}

/// `x` of a path whose light the base sent up along `-a` with density `p_base` (crossing the
/// gap under the top by free flight) and that the top reflects from `a` into a direction
/// from which it samples `a` backwards with density `p_top_rev`: the fourth strategy's
/// density over the first three's common factor.
#[inline]
fn fourth(p_top_rev: f32, p_base: f32, a: Vec3, depth1: f32) -> f32 {
    let q = p_base * crossing(depth1, a);
    if q > 0.0 {
        p_top_rev / q
    } else {
        0.0
    }
}

/// Balance heuristic over the strategies for a path (source) -> d1 -> (base) d2 -> (top) -> wo,
/// from the directions' densities: `p1` of d1 by the source, `pc` of d2 by the chain, `pf` of
/// d2 by the base given d1, `pr` of d1 by the base given d2. Returns the weights of (chain
/// connection at the base, transmission connection at the top, the base sampled from the
/// chain and connected to the source, and — when the source is a reflection under the top of
/// light the base sent up, `x > 0` — the top sampled backwards too and connected to that
/// base vertex; `x` is that strategy's density over the common factor of the others). The
/// chain connection draws `n` samples there (`EXIT_SAMPLES_THREE_WAY`), each of weight
/// `[0] / n`.
#[inline]
fn four_weights(p1: f32, pc: f32, pf: f32, pr: f32, x: f32, n: f32) -> [f32; 4] {
    let (a, b, c) = (n * p1 * pc, p1 * pf, pc * pr);
    let d = c * x;
    let s = a + b + c + d;
    if s > 0.0 && s.is_finite() {
        [a / s, b / s, c / s, d / s]
    } else {
        [0.0; 4]
    }
}

/// Scalar optical depth (channel mean) of the *scattering* slabs of gap `g`, below depth `z` of
/// slab `from` (or the whole gap): where the walk crosses them it survives a collision only by
/// chance, with probability about `exp(-depth / |cos|)` (see `crossing`).
fn scattering_depth(stack: &Stack, g: usize, from: Option<(usize, f32)>) -> f32 {
    let Some((slab, z)) = from else {
        return stack.gaps[g].scattering_depth;
    };
    // One slab (the common gap): the loop below without its bookkeeping, the same arithmetic.
    if let [s] = stack.slabs_of(g) {
        return if s.scatters && slab == 0 {
            s.sigma_t.element_sum() / 3.0 * (s.thickness - z).max(0.0)
        } else {
            0.0
        };
    }
    let mut tau = 0.0;
    let mut top = 0.0;
    for (i, s) in stack.slabs_of(g).iter().enumerate() {
        let bottom = top + s.thickness;
        let part = match i.cmp(&slab) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => (bottom - z).max(0.0),
            std::cmp::Ordering::Greater => s.thickness,
        };
        if s.scatters {
            tau += s.sigma_t.element_sum() / 3.0 * part;
        }
        top = bottom;
    }
    tau
}

/// The factor a strategy's MIS density takes for crossing `depth` along `dir` by free flight:
/// a connection carries the transmittance analytically, a sampled direction must get across
/// without colliding. Any function of the path keeps the weights a partition of unity; this
/// one (the grey-medium crossing probability) lets dense media hand their paths to the
/// strategies that cross them analytically.
#[inline]
fn crossing(depth: f32, dir: Vec3) -> f32 {
    if depth > 0.0 {
        (-depth / dir.z.abs()).exp()
    } else {
        1.0
    }
}

/// The power-heuristic weight of an interface vertex's connection to chain link `l` against
/// the vertex's own sampler (density `own` of `l.u`), whose direction must cross gap `g`.
#[inline]
fn link_weight(stack: &Stack, l: &Link, g: usize, own: f32) -> f32 {
    power(l.pdf, own * crossing(scattering_depth(stack, g, None), l.u))
}

/// The connections of an interface vertex under the gap below the exit interface (light
/// arriving along `a` on the exit side, or the entry's refraction into that gap; `own` is
/// the density of the vertex's sampler) to the chain's `n1` samples of link 1: each with
/// weight `1 / n1` and the power heuristic against the vertex's own sampling, whose
/// competitor is now `n1` samples of the chain's density (its transmission connection at the
/// exit interface counts them the same way). The vertex's sampled direction reaches that
/// connection only if it crosses the gap by free flight (`crossing`: 1 where the gap does not
/// scatter, and a thin scattering gap's `exit_samples` over a Lambertian base).
fn connect_firsts(
    stack: &Stack,
    it: &Interface,
    chain: &mut Chain,
    exit: Exit,
    a: Vec3,
    own: impl Fn(Vec3) -> f32,
    shared: f32,
) -> Rgb {
    // Each sample pair of a split entry (`split_entry`) is one of `shared * n1` samples of
    // the chain connection.
    let n = chain.n1 as f32 * shared;
    let depth = scattering_depth(stack, exit.gap(1), None);
    let weight = |l: &Link| power(n * l.pdf, own(l.u) * crossing(depth, l.u));
    connect_firsts_weighted(stack, it, chain, exit, a, n, weight)
}

/// The loop of `connect_firsts`: every unbroken sample `l` of link 1, one of `n` samples of the
/// chain connection whose MIS weight (for `n` samples) is `weight(l)`, adds `1 / n` of its
/// weighted connection. Under the three-way MIS the base's first vertex weighs its samples by
/// `four_weights` (see `EXIT_SAMPLES_THREE_WAY`).
fn connect_firsts_weighted(
    stack: &Stack,
    it: &Interface,
    chain: &mut Chain,
    exit: Exit,
    a: Vec3,
    n: f32,
    weight: impl Fn(&Link) -> f32,
) -> Rgb {
    let mut f = Rgb::ZERO;
    for l in chain.firsts(stack, exit) {
        if l.a == Rgb::ZERO {
            continue;
        }
        let w = weight(l);
        if w > 0.0 {
            f += it.eval(a, l.u) * l.a * (w / n);
        }
    }
    f
}

/// A medium vertex sampled from the exit side (the camera vertex of GHZ18's connections):
/// in the gap `gap` nearest the exit that holds a medium (one grey scattering slab), a
/// collision `z` drawn along the chain link backwards and, there, the direction `d` light
/// arrives along drawn from the phase function backwards. A light vertex of that gap that
/// can reach `z` along `d` connects to it; the connection and the walk's own collision (with
/// next-event estimation to the chain) are two strategies for the same path, weighed by the
/// power heuristic over `p_c` = density of (z, d) from the exit side and the walk's density.
/// Where the phase function is peaked, the walk's next-event estimate at its last medium
/// vertex varies with the direction it arrived along, which the camera samples instead.
///
/// Used where it pays (measured on the bench against the walk alone, efficiency per
/// channel): Henyey-Greenstein `|g| >= PEAKED_PHASE` (coated diffuse over a g 0.7 medium
/// 1.1-1.7x, dense forward g 0.9 medium over a near-specular metal 1.3-2x in most channels,
/// 0.8x in its absorbed channel at normal) and an exposed SGGX medium (velvet 2.5-4x in its
/// low-albedo channels, 0.85x at grazing); an isotropic or g <= 0.5 medium and SGGX under a
/// rough coat (brushed lacquer) lose 10-35% to its cost.
///
/// Near a grazing exit (`exit_mis`) the walk's own exit after a medium vertex of the camera's
/// gap is a third strategy for the same paths (`Prev::FromMedium`).
#[derive(Clone, Copy)]
struct Camera {
    /// The exit strategy's density over the chain's for the camera's own paths
    /// (`exit_mis`; 0 where it does not compete).
    exit_r: f32,
    gap: usize,
    z: f32,
    d: Vec3,
    /// Value from the collision to the exit over `p_c`, without the light side's factors.
    v: Rgb,
    p_c: f32,
    /// Extinction along `d`.
    sigma_d: f32,
}

impl Camera {
    /// The chain index and the gap of the camera vertex where the stack has one (the gap
    /// nearest the exit that holds a medium is one grey scattering slab with a peaked phase
    /// function), else None. A function of the stack, so the choice keeps both unbiased.
    fn gap(stack: &Stack, exit: Exit) -> Option<(usize, usize)> {
        let k = if stack.gaps[exit.gap(0)].count > 0 {
            0
        } else {
            1
        };
        if k > stack.n() {
            return None;
        }
        let gap = exit.gap(k);
        let [slab] = stack.slabs_of(gap) else {
            return None;
        };
        let st = slab.sigma_t;
        let peaked = match slab.phase {
            crate::medium::Phase::Hg(g) => g.abs() >= PEAKED_PHASE,
            crate::medium::Phase::Sggx(_) => k == 0,
        };
        (slab.scatters && st.x == st.y && st.x == st.z && peaked).then_some((k, gap))
    }

    /// The camera vertex in the gap `at` (`Camera::gap`), exit MIS or not (`exit_mis`).
    fn new(
        stack: &Stack,
        chain: &mut Chain,
        exit: Exit,
        at: Option<(usize, usize)>,
        exit_mis: bool,
        rng: &mut Sampler,
    ) -> Option<Camera> {
        let (k, gap) = at?;
        let slab = &stack.slabs_of(gap)[0];
        let l = chain.get(stack, exit, k)?;
        let u = l.u;
        let sigma_u = slab.sigma_t_along(u).x;
        if !(sigma_u > 0.0) {
            return None;
        }
        // The walk's weights depend on the path only, so they apply whether or not this
        // call's camera vertex exists (`v = 0` when its flight leaves the slab).
        let mut cam = Camera {
            exit_r: 0.0,
            gap,
            z: 0.0,
            d: Vec3::Z,
            v: Rgb::ZERO,
            p_c: 0.0,
            sigma_d: 0.0,
        };
        // Depth from the exit boundary by free flight along -u.
        let t = -(1.0 - rng.uniform()).ln() / sigma_u;
        let dz = t * u.z.abs();
        if !(dz < slab.thickness) {
            return Some(cam);
        }
        let z = if exit.top { dz } else { slab.thickness - dz };
        let (tr, q) = grey_flight(sigma_u, dz, u.z.abs());
        let dp = slab.sample_phase(-u, rng.next2());
        let pd = slab.phase(u, dp);
        let d = -dp;
        if !(pd > 0.0) || d.z == 0.0 {
            return Some(cam);
        }
        let sigma_d = slab.sigma_t_along(d).x;
        let p_c = q * pd;
        let v = l.a * slab.albedo * (sigma_d / d.z.abs() * slab.phase(-d, u) * tr / p_c);
        if exit_mis && l.pdf.is_finite() && l.pdf > 0.0 {
            cam.exit_r = pd * tr / l.pdf;
        }
        cam.z = z;
        cam.d = d;
        cam.v = v;
        cam.p_c = p_c;
        cam.sigma_d = sigma_d;
        Some(cam)
    }

    /// The connection of a light vertex at depth `zx` of the camera's gap, whose projected
    /// value towards `d` is `fx` and whose sampler draws `d` with density `px`.
    #[inline]
    fn connect(&self, zx: f32, fx: Rgb, px: f32) -> Rgb {
        let dz = self.z - zx;
        if self.v == Rgb::ZERO || (dz > 0.0) != (self.d.z < 0.0) || dz == 0.0 || fx == Rgb::ZERO {
            return Rgb::ZERO;
        }
        let (t, collide) = grey_flight(self.sigma_d, dz, self.d.z.abs());
        let arrive = px * collide;
        let others = if self.exit_r > 0.0 {
            arrive * (1.0 + self.exit_r * self.exit_r).sqrt()
        } else {
            arrive
        };
        fx * self.v * (t * power(self.p_c, others))
    }

    /// The density of the walk's collision at depth `z` arrived at along `dir` from depth `zx`
    /// sampled with density `px`.
    #[inline]
    fn arrival(slab: &crate::medium::Slab, z: f32, dir: Vec3, zx: f32, px: f32) -> f32 {
        let (_, collide) = grey_flight(slab.sigma_t_along(dir).x, z - zx, dir.z.abs());
        px * collide
    }
}

/// The camera strategy's density over the chain connection's for a walk vertex of the
/// camera's gap arrived at along `dir` with density `arrive` (`Camera::arrival`; infinite
/// where the camera cannot reach the vertex: the ratio is 0), connected along `u` with phase
/// `phase` and transmittance `t` to the exit boundary (the gap is one grey slab, so `t` is the
/// camera flight's survival along `-u`; a Henyey-Greenstein phase is symmetric, an SGGX one
/// is evaluated the other way round). The walk's weight is `1 / (1 + ratio²)` beside the
/// other strategies' squared ratios, `power`'s heuristic with its edge cases.
#[inline]
fn camera_ratio(
    slab: &crate::medium::Slab,
    dir: Vec3,
    phase: f32,
    t: f32,
    u: Vec3,
    arrive: f32,
) -> f32 {
    if !(arrive > 0.0) {
        return f32::INFINITY;
    }
    if arrive == f32::INFINITY {
        return 0.0;
    }
    let q = slab.sigma_t_along(u).x * t / u.z.abs();
    let phase = match slab.phase {
        crate::medium::Phase::Hg(_) => phase,
        crate::medium::Phase::Sggx(_) => slab.phase(u, -dir),
    };
    let qp = q * phase;
    if !(qp > 0.0) {
        return 0.0;
    }
    let r = qp / arrive;
    if r.is_nan() {
        f32::INFINITY
    } else {
        r
    }
}

/// Whether the walk's own exit after a medium vertex competes with that vertex's chain
/// connection: the vertex's phase function samples the direction, the flight crosses the rest
/// of the gap without a collision and the exit interface connects it to `wo` (what the random
/// walk's MIS does at every medium vertex). Where the chain connection alone carried these
/// paths, its variance came from the peaked phase function evaluated towards a link spread
/// by the rough exit interface at grazing; the phase function's own sampling finds them
/// there. Only in the camera's gap (a grey slab with a peaked phase function under a rough,
/// deterministic exit interface), where the camera's strategy is the third of the weights
/// (`camera_ratio`, `Camera::exit_r`), and only for an exit within `EXIT_MIS_MAX_COS` of
/// grazing. Measured on the bench's grazing pair (1 / (relative variance × instructions per
/// path) against the chain alone, R/G/B): the coated diffuse over a g 0.7 medium
/// 1.13/1.20/1.21×, the dense forward medium over near-specular metal 0.98/1.01/1.06×; at
/// the other pairs (exit at 0-45°) both lost 2-7%, and an isotropic medium (weak
/// near-specular) gained nothing for 3% more instructions.
fn exit_mis(stack: &Stack, exit: Exit, wo: Vec3, cam_at: Option<(usize, usize)>) -> bool {
    if stack.n() < 2 || wo.z.abs() > EXIT_MIS_MAX_COS || cam_at.is_none_or(|(k, _)| k != 1) {
        return false;
    }
    let it = &stack.interfaces[exit.interface_of(1)];
    !it.smooth && !it.stochastic() && !stack.gaps[exit.gap(1)].anisotropic
}

/// Cosine of the exit direction above which `exit_mis` does not apply (72°).
const EXIT_MIS_MAX_COS: f32 = 0.31;

/// A free flight over the depth `dz` (either sign) along a direction with `|cos| = c` in a grey
/// slab of extinction `sigma`: its transmittance and its collision density per unit depth there.
#[inline]
fn grey_flight(sigma: f32, dz: f32, c: f32) -> (f32, f32) {
    let t = (-sigma * dz.abs() / c).exp();
    (t, sigma * t / c)
}

/// Henyey-Greenstein mean cosine from which the camera vertex pays (see `Camera`).
const PEAKED_PHASE: f32 = 0.6;

/// Light arriving at the interface `j` along `dir`: `(index, from above)`. None = leaves.
#[inline]
fn boundary_interface(stack: &Stack, gap: usize, up: bool) -> Option<(usize, bool)> {
    if up {
        (gap > 0).then(|| (gap - 1, false))
    } else {
        (gap < stack.n()).then_some((gap, true))
    }
}

/// Whether a reflection at interface `j` seen from `above` leaves the stack at once.
#[inline]
fn outermost(stack: &Stack, j: usize, above: bool) -> bool {
    if above {
        j == 0 && stack.gaps[0].count == 0
    } else {
        j + 1 == stack.n() && stack.gaps[stack.n()].count == 0
    }
}

/// The sampler of the walk at interface `j` seen from `above`: transmission only where a
/// reflection leaves the stack at once, reflection only where a transmission does (eval counts
/// light that leaves only through its connections, so the weight carries the Fresnel factor
/// instead of a choice that ends the path), both otherwise.
#[derive(Clone, Copy, PartialEq)]
enum WalkSampler {
    Transmission,
    Reflection,
    Both,
}

impl WalkSampler {
    #[inline]
    fn at(stack: &Stack, j: usize, above: bool) -> WalkSampler {
        if outermost(stack, j, above) {
            WalkSampler::Transmission
        } else if outermost(stack, j, !above) {
            WalkSampler::Reflection
        } else {
            WalkSampler::Both
        }
    }

    #[inline]
    fn sample(
        self,
        it: &Interface,
        a: Vec3,
        rng: &mut Sampler,
    ) -> Option<crate::interface::Scatter> {
        match self {
            WalkSampler::Transmission => it.sample_transmission(a, rng.next2()),
            WalkSampler::Reflection => it.sample_reflection(a, rng.next2()),
            WalkSampler::Both => it.sample(a, rng.next3()),
        }
    }

    /// Density of `sample` producing `b`, for the MIS weights of the strategies that compete
    /// with the walk's own direction.
    #[inline]
    fn pdf(self, it: &Interface, a: Vec3, b: Vec3) -> f32 {
        match self {
            WalkSampler::Transmission => it.pdf_transmission(a, b),
            WalkSampler::Reflection => it.pdf_reflection(a, b),
            WalkSampler::Both => it.pdf(a, b),
        }
    }
}

/// Entry position and direction of light arriving from `wi`.
fn entry(stack: &Stack, wi: Vec3) -> Pos {
    if wi.z > 0.0 {
        Pos::enter(stack, 0, true)
    } else {
        Pos::enter(stack, stack.n(), false)
    }
}

/// One path of the estimator of f(wi, wo) (without the cosine). Directions are unit vectors
/// in the stack frame, off the horizon.
pub fn eval_path(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    if bidirectional_pays(stack, wi, wo) {
        return super::bidirectional::eval_capped(stack, wi, wo, CAMERA_VERTICES, rng, stats);
    }
    if enters_along_wo(stack, wi, wo) {
        return light_path(stack, wo, wi, rng, stats) * reversal_factor(stack, wi, wo);
    }
    light_path(stack, wi, wo, rng, stats)
}

/// Camera subpath vertices of the bidirectional joins where they pay (`bidirectional_pays`).
/// Measured on the bench's dense forward medium over an α 0.01 metal, off-specular (1 /
/// (relative variance × instructions per path) against GHZ18's full subpaths, R/G/B): a cut
/// after 2 vertices 0.54/0.57/0.65, 4: 1.53/0.98/0.88, 6: 1.77/1.37/1.07, 8: 1.56/1.46/1.13,
/// 10: 1.38/1.37/1.14, 14: 1.18/1.18/1.06 (the same at another seed within 1%): the camera's
/// later vertices bring the low-albedo channels nothing and the bright one little for their
/// joins' time.
const CAMERA_VERTICES: usize = 8;

/// Highest medium albedo under which eval joins bidirectional subpaths: their light subpath is
/// stored up to `bidirectional::MAX_VERTICES` (256) vertices and cut there, so the light must
/// be all but certain to be absorbed or to leave long before (at albedo 0.96 a walk survives
/// 256 collisions with probability e^-10; measured at albedo 0.999, σt 19, 23% of the paths
/// reached the end and the estimate was 7% low).
const MAX_JOINED_ALBEDO: f32 = 0.96;

/// Whether eval joins bidirectional subpaths (`bidirectional::eval_capped`) instead of
/// tracing the light path: reflection off an opaque glossy base under a rough coat, over a gap
/// that is one forward-peaked Henyey-Greenstein slab (`g >= PEAKED_PHASE`) where the
/// three-way strategies would apply (`scattering_gap_pays`: base roughness below 0.075,
/// reduced depth below 2), and the turn from the base's mirror direction to the exit, inside
/// the gap, wider than the phase function's mean angle (cosine below `g`), with albedos up to
/// `MAX_JOINED_ALBEDO`: light then turns over several vertices, and joins from both ends share
/// the turn. Measured on the bench's dense forward medium (g 0.9, τ 3) over an α 0.01 metal
/// under an α 0.05 coat, against GHZ18: ours
/// 0.88/1.04/1.51x off-specular (a turn of 34°, beyond the phase's 26°), where the joins give
/// 1.56/1.46/1.13x; at its other pairs (turns of 10° and less) ours leads GHZ18 2.7-37x. No
/// other bench stack qualifies. A function of the stack and the directions, so unbiased.
fn bidirectional_pays(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
    // `three_way` first: it requires the two interfaces (and so the gap) the rest looks at.
    if !three_way(stack, wi, wo)
        || !stack.interfaces[1].is_opaque()
        || super::bidirectional::unsupported(stack)
        || !scattering_gap_pays(stack)
    {
        return false;
    }
    match stack.slabs_of(1) {
        [slab] if slab.scatters && slab.albedo.max_element() <= MAX_JOINED_ALBEDO => {
            match slab.phase {
                crate::medium::Phase::Hg(g) if g >= PEAKED_PHASE => {
                    mirror_turn_cos(stack, wi, wo) < g
                }
                _ => false,
            }
        }
        _ => false,
    }
}

/// The cosine of the angle, inside the gap under the top, between light that refracted from
/// `wi` and reflected off the base's mean plane and light that leaves towards `wo` (smooth
/// refractions; 1 where either is impossible, i.e. no turn to share).
fn mirror_turn_cos(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    match (into_gap(stack, wi), into_gap(stack, wo)) {
        (Some(a), Some(b)) => -a.x * b.x - a.y * b.y + a.z * b.z,
        _ => 1.0,
    }
}

/// Whether eval traces light entering along `wo` and connects towards `wi` (reciprocity makes
/// both orders estimate the same f, normal-mapped interfaces included: `tests/normal_map.rs`).
/// Without a normal map on the outer interfaces the more grazing direction enters, so the
/// vertices lie where the connections' transmittance is high (measured on the bench: the
/// off-specular pairs of coats over conductors and diffuse bases 0.55-0.65x -> 0.95-1.15x the
/// random walk; the demo's floor, whose map is on its base, 0.44-0.87x -> 1.0x in B). Under a
/// normal-mapped outer interface the order decides how heavy the tail of that interface's
/// stochastic evaluations is, and light enters along the direction nearer its tilted normal
/// (measured on the demo's teapot, a mapped coat α 0.02 over a mapped metal, two tilts, eight
/// pairs: the worst pairs 0.03x -> 0.8x and 0.07x -> 0.7x the random walk, where tracing from
/// `wi` only had been; the geometric rule lost up to 19x at others). A function of the
/// directions and the stack, so either order is unbiased.
fn enters_along_wo(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
    let outer = |w: Vec3| {
        let it = if w.z > 0.0 {
            stack.interfaces.first()
        } else {
            stack.interfaces.last()
        };
        it.and_then(|it| it.frame).map(|f| f.n)
    };
    match (outer(wi), outer(wo)) {
        (None, None) => wo.z.abs() < wi.z.abs(),
        (ni, no) => {
            let cos = |w: Vec3, n: Option<Vec3>| n.map_or(w.z, |n| w.dot(n)).abs();
            cos(wo, no) > cos(wi, ni)
        }
    }
}

/// One path of the paper's estimator with light entering along `wi` and the chain from `wo`
/// (`eval_path` picks which of the two directions is which). Where none of the strategies
/// for glossy bases, peaked media and narrow lobes applies (the three-way strategies,
/// `three_way_pays`; the camera vertex, the split entry and the roulette's peak potential,
/// `full_strategies`), the walk runs compiled without them: the same path and the same value
/// (checked on every bench case at a fixed seed), 3-5% fewer instructions per path (the bench
/// at the off-specular and grazing pairs: every Lambertian base, the coloured media, the
/// coated metals off the three-way strategies), whose branches it no longer steps over; with
/// them 0-2% more for the check (the dense forward medium, velvet, the teapot, the coated
/// diffuse over a forward-scattering slab).
pub fn light_path(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    let tw = three_way_pays(stack, wi, wo);
    let exit = Exit::of(stack, wo);
    // The chain's samples of link 1, counted once for the dispatch and the walk.
    let n1 = exit_samples(stack, exit, tw, wi);
    if tw || full_strategies(stack, exit, n1, wi, wo) {
        walk::<true>(stack, (wi, wo, tw), n1, rng, stats)
    } else {
        walk::<false>(stack, (wi, wo, false), n1, rng, stats)
    }
}

/// Whether a path from `wi` with the chain from `wo` uses the three-way strategies: where
/// `three_way` allows them and they pay. Over a clear gap, near the base's specular peak, the
/// chain connection alone samples the single bounce well and the other strategies only cost
/// time and dilute its weight. Over a scattering gap, only a narrow base under a gap that
/// keeps light directional gains from them (see `scattering_gap_pays`), and off the peak of a
/// wider base the reflected link at the medium vertices (`medium_link_pays`).
fn three_way_pays(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
    three_way(stack, wi, wo)
        && if scattering_depth(stack, 1, None) > 0.0 {
            if scattering_gap_pays(stack) {
                off_peak(stack, wi, wo) || base_narrower(stack)
            } else {
                medium_link_pays(stack) && off_peak(stack, wi, wo)
            }
        } else {
            off_peak(stack, wi, wo)
        }
}

/// Whether a path without the three-way strategies (`n1` samples of link 1) may use the
/// camera vertex, the split entry or the peak potential (each then decides for itself).
fn full_strategies(stack: &Stack, exit: Exit, n1: usize, wi: Vec3, wo: Vec3) -> bool {
    Camera::gap(stack, exit).is_some()
        || split_entry(stack, exit, n1, wi, wo).is_some()
        || potential_applies(stack, exit, wi)
}

/// `light_path`, with (`FULL`) or without the strategies `full_strategies` names, with the
/// three-way strategies where `tw` (`three_way_pays`) and `n1` samples of link 1
/// (`exit_samples`).
fn walk<const FULL: bool>(
    stack: &Stack,
    (wi, wo, tw): (Vec3, Vec3, bool),
    n1: usize,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    let exit = Exit::of(stack, wo);
    let mut chain = Chain::new(stack, exit, wo, rng.next_u64());
    let mut f = Rgb::ZERO;
    let tw = FULL && tw;
    // Scattering depth of the gap under the top, for the three-way weights.
    let depth1 = if tw {
        scattering_depth(stack, 1, None)
    } else {
        0.0
    };
    // At medium vertices (many per path in dense media) the third strategy pays off only
    // for a narrow lobe below; elsewhere those paths keep the two-way weights.
    let tw_medium = tw && {
        let g = stack.interfaces[1].ggx;
        (g.ax * g.ay).sqrt() < NARROW_ALPHA
    };
    let tw_medium_vertices = if tw_medium && !off_peak(stack, wi, wo) {
        THREE_WAY_MEDIUM_VERTICES
    } else {
        u32::MAX
    };
    // Whether the crossing factor of gap 1 (`crossing`) is the gap's own transmittance: every
    // slab there scatters and is grey, so the three-way weights of a medium vertex reuse the
    // transmittance of its connection instead of a second exponential.
    let grey_gap1 = tw_medium
        && !stack.gaps[1].anisotropic
        && stack
            .slabs_of(1)
            .iter()
            .all(|s| s.scatters && s.sigma_t.x == s.sigma_t.y && s.sigma_t.x == s.sigma_t.z);
    chain.n1 = n1;
    // The chain connection's samples at the first base vertex under the three-way MIS (the
    // walk's vertex 2: the gap under the top does not scatter when `n1 > 1`).
    let n_first = if tw { chain.n1 as f32 } else { 1.0 };
    let mut vertex = 0u32;
    let refl = if tw {
        Reflected::new(stack, &mut chain, exit, rng)
    } else {
        None
    };
    // Off the peak of a wider base the three-way strategies at the medium vertices alone
    // (`medium_link_pays`): the entry and the reflections under the top keep the two-way
    // weights, and there is no fourth strategy.
    let medium_only = tw && depth1 > 0.0 && !scattering_gap_pays(stack);
    // Over a narrow base the three-way sources are the path's first vertices only.
    let source_vertices = if tw && potential_applies(stack, exit, wi) {
        THREE_WAY_SOURCE_VERTICES
    } else {
        u32::MAX
    };
    let refl2 = refl
        .filter(|_| !medium_only)
        .and_then(|r| Reflected2::new(stack, &r, depth1, rng));
    // The camera's gap, whether or not this call's camera vertex exists (the weights of the
    // walk's exit after a medium vertex count the camera's strategy either way).
    let cam_at = if FULL { Camera::gap(stack, exit) } else { None };
    let cam_gap = cam_at.map(|(_, g)| g);
    let exit_mis_on = exit_mis(stack, exit, wo, cam_at);
    let cam = Camera::new(stack, &mut chain, exit, cam_at, exit_mis_on, rng);
    // The last vertex that sent light into the camera's gap: its depth and its density.
    let mut cam_prev: Option<(f32, f32)> = None;
    if let (Some(r), false) = (refl, medium_only) {
        // The entry's refraction connected to the reflected link.
        let top = &stack.interfaces[0];
        let d = -r.up;
        let w = r.weight(
            top.pdf_transmission(wi, d) * crossing(depth1, d),
            0.0,
            n_first,
        );
        f += top.eval(wi, d) * stack.gap_transmittance(1, d) * r.a * w;
    }
    let mut beta = Rgb::ONE;
    let mut dir = -wi;
    let mut pos = entry(stack, wi);
    let mut prev = Prev::Entry;
    if cam_gap == Some(pos.gap) {
        cam_prev = Some((pos.z, f32::INFINITY));
    }
    let mut medium_vertices = 0u32;
    // The samples of link 1 the last base vertex connected to (`all_exit_samples`).
    let mut last_links = n1 as f32;
    let weighted_medium_vertices = weighted_medium_vertices(stack);
    let split = if FULL {
        split_entry(stack, exit, chain.n1, wi, wo).filter(|_| !tw)
    } else {
        None
    };
    // Entry refractions that share the next chain connection (`split_entry`), and the
    // multiplicity that connection gives the walk's exit that competes with it.
    let mut shared = 1.0f32;
    let mut shared_exit = 1.0f32;
    let uncollided = uncollided_entry(stack, exit, chain.n1, tw, wi, wo);
    // Whether the walk's next interface vertex is the base reached without a collision from
    // an entry whose uncollided connection was made there.
    let mut made_uncollided = Rgb::ZERO;
    // The first collision's exit connection in expectation over its depth, per unit of the
    // throughput before the flight (`first_collision`): made if that flight collides in the
    // slab under the entry (0 in the channels that made it at the entry).
    let mut first: Option<Rgb> = None;
    let potential = if FULL {
        peak_potential(stack, exit, &mut chain, wi)
    } else {
        None
    };
    let entry_scale = roulette_entry_scale(stack, wi);
    let survivor = roulette_survivor(stack, wi, wo) * entry_scale;
    for _ in 0..PATH_CAP {
        let beta_flight = beta;
        // Weighted walk after an interface and the first medium vertices; analog roulette
        // after later medium vertices (dense media: many vertices that cost more time than
        // their weight saves variance).
        let mut rr_below = ROULETTE_BELOW * entry_scale;
        match pos.fly(stack, dir, &mut beta, rng) {
            Event::Scatter => {
                made_uncollided = Rgb::ZERO;
                medium_vertices += 1;
                if medium_vertices > weighted_medium_vertices {
                    rr_below = 1.0;
                }
                stats.vertices += 1;
                vertex += 1;
                let slab = &stack.slabs_of(pos.gap)[pos.slab as usize];
                // The vertex, for the transmittances of both connections.
                let at = stack.depth_at(pos.gap, pos.slab as usize, pos.z);
                let in_cam = cam.filter(|c| c.gap == pos.gap);
                // Every evaluation at this vertex arrives along `dir`.
                let from = slab.phase_from(-dir);
                let in_cam_gap = cam_gap == Some(pos.gap);
                let mis_here = exit_mis_on && exit.k(pos.gap) == 1;
                // The density of arriving here, for the camera's share of the weights.
                let arrive = match (in_cam_gap, cam_prev) {
                    (true, Some((zx, px))) => Camera::arrival(slab, pos.z, dir, zx, px),
                    _ => f32::INFINITY,
                };
                let mut used_first = false;
                if let Some(v) = first.take().filter(|_| pos.slab == 0) {
                    f += beta_flight * v;
                    used_first = true;
                } else if let Some(l) = chain.get(stack, exit, exit.k(pos.gap)) {
                    let t = stack.transmittance_from(&at, l.u);
                    let ph = from.eval(l.u);
                    // Against the camera vertex and, near a grazing exit, the walk's own exit.
                    let e = if mis_here && l.pdf.is_finite() && l.pdf > 0.0 {
                        ph * (t.element_sum() / 3.0) / l.pdf
                    } else {
                        0.0
                    };
                    let c = camera_ratio(slab, dir, ph, t.x, l.u, arrive);
                    let w = 1.0 / (1.0 + e * e + c * c);
                    f += beta * ph * t * l.a * w;
                    if let Some((m, mirror)) = l.mirror {
                        let t = stack.transmittance_from(&at, m);
                        f += beta * from.eval(m) * t * mirror * l.a;
                    }
                }
                // The three-way weights are a function of the path, so they apply whether or
                // not this call's reflected link exists; near the peak at the first medium
                // vertices only (`THREE_WAY_MEDIUM_VERTICES`).
                let in_gap1 = tw_medium && pos.gap == 1 && medium_vertices <= tw_medium_vertices;
                let depth = if in_gap1 {
                    scattering_depth(stack, 1, Some((pos.slab as usize, pos.z)))
                } else {
                    0.0
                };
                if let (true, Some(r)) = (in_gap1, refl) {
                    // Down to the interface below along the reflected link.
                    let d = -r.up;
                    let p = from.eval(d);
                    let t = stack.transmittance_from(&at, d);
                    let cross = if grey_gap1 { t.x } else { crossing(depth, d) };
                    f += beta * p * t * r.a * r.weight(p * cross, 0.0, 1.0);
                }
                if let Some(c) = in_cam {
                    let px = from.eval(c.d);
                    f += beta * c.connect(pos.z, Rgb::splat(px), px);
                }
                let new_dir = slab.sample_phase(dir, rng.next2());
                let down_in_gap1 = in_gap1 && new_dir.z < 0.0;
                // The density of the sampled direction, for the weights that need it.
                let p_new = if in_cam_gap || down_in_gap1 {
                    from.eval(new_dir)
                } else {
                    0.0
                };
                if in_cam_gap {
                    cam_prev = Some((pos.z, p_new));
                }
                prev = if down_in_gap1 {
                    Prev::DownFrom(p_new * crossing(depth, new_dir), 0.0)
                } else if mis_here && !used_first && exit.towards(new_dir) {
                    Prev::FromMedium {
                        incoming: dir,
                        z: pos.z,
                        slab: pos.slab as u32,
                        arrive,
                    }
                } else {
                    Prev::Other
                };
                dir = new_dir;
            }
            Event::Boundary { up } => {
                first = None;
                let Some((j, above)) = boundary_interface(stack, pos.gap, up) else {
                    return f;
                };
                stats.vertices += 1;
                vertex += 1;
                let it: &Interface = &stack.interfaces[j];
                let a = -dir;
                let from_exit_side = exit.towards(a);
                let eg = exit.exit_gap(j);
                let walk = WalkSampler::at(stack, j, above);
                // The density of this vertex's own sampler (below) producing `u`.
                let own = |u: Vec3| walk.pdf(it, a, u);
                let entering = !from_exit_side && prev == Prev::Entry;
                // The walk's own exit right after the split entry's base vertex competes
                // with all of that vertex's sample pairs.
                let competing = std::mem::replace(&mut shared_exit, 1.0);
                let shares = std::mem::replace(&mut shared, 1.0);
                let made = std::mem::replace(&mut made_uncollided, Rgb::ZERO);
                let four_way = match prev {
                    Prev::DownFrom(p1, x) if tw && j == 1 && from_exit_side => Some((p1, x)),
                    _ => None,
                };
                // The three-way weight of the base's chain connection to a sample `l` of link
                // 1, one of `n`.
                let three_way_chain = |l: &Link, (p1, x): (f32, f32), n: f32| {
                    let pf = own(l.u) * crossing(depth1, l.u);
                    four_weights(p1, l.pdf, pf, it.pdf(l.u, a), x, n)[0]
                };
                if let Some(px) = four_way.filter(|_| n_first > 1.0 && vertex == 2) {
                    // The first base vertex under a clear gap: the chain's samples of link 1.
                    let weight = |l: &Link| three_way_chain(l, px, n_first);
                    f += beta
                        * connect_firsts_weighted(stack, it, &mut chain, exit, a, n_first, weight);
                } else if four_way.is_none()
                    && !it.smooth
                    && exit.k(eg) == 1
                    && chain.n1 > 1
                    && (from_exit_side || entering)
                    && all_exit_samples(it, vertex)
                {
                    f += beta * connect_firsts(stack, it, &mut chain, exit, a, own, shares);
                    shared_exit = shares;
                    last_links = chain.n1 as f32;
                } else if !it.smooth && made != Rgb::ONE {
                    if from_exit_side && exit.k(eg) == 1 {
                        last_links = 1.0;
                    }
                    if let Some(l) = chain.get(stack, exit, exit.k(eg)) {
                        let w = if from_exit_side {
                            // A chain link refracted by a smooth interface has no competitor.
                            if exit.k(eg) == 0 || l.pdf == f32::INFINITY {
                                1.0
                            } else if let Some(px) = four_way {
                                three_way_chain(&l, px, 1.0)
                            } else {
                                link_weight(stack, &l, eg, own(l.u))
                            }
                        } else {
                            match prev {
                                Prev::Entry if exit.k(eg) == 0 => 1.0,
                                Prev::Entry => link_weight(stack, &l, eg, own(l.u)),
                                Prev::ExitReflection(p, _) if p == f32::INFINITY => 1.0,
                                Prev::ExitReflection(p, Some((p1, pr, x))) if j == 0 => {
                                    let pf = p * crossing(depth1, a);
                                    // Light the first base vertex sent up: its chain
                                    // connection had `n_first` samples.
                                    let n = if vertex == 3 { n_first } else { 1.0 };
                                    let pc = it.pdf_transmission(l.u, a);
                                    four_weights(p1, pc, pf, pr, x, n)[1]
                                }
                                Prev::ExitReflection(p, _) | Prev::Entered(p) => {
                                    let depth = scattering_depth(stack, pos.gap, None);
                                    // Through the exit interface the chain has the samples
                                    // the vertex before connected to.
                                    let n = if exit.k(eg) == 0 {
                                        last_links * competing
                                    } else {
                                        1.0
                                    };
                                    power(p * crossing(depth, a), n * it.pdf_transmission(l.u, a))
                                }
                                Prev::FromMedium {
                                    incoming,
                                    z,
                                    slab,
                                    arrive,
                                } if exit.k(eg) == 0 => {
                                    let g = exit.gap(1);
                                    let sl = &stack.slabs_of(g)[slab as usize];
                                    let p = sl.phase_from(-incoming).eval(dir);
                                    let t =
                                        stack.transmittance_to_boundary(g, slab as usize, z, dir);
                                    let pl = it.pdf_transmission(l.u, a);
                                    if pl > 0.0 && pl.is_finite() {
                                        let e = p * (t.element_sum() / 3.0) / pl;
                                        let c = camera_ratio(sl, incoming, p, t.x, dir, arrive);
                                        e * e / (1.0 + e * e + c * c)
                                    } else {
                                        0.0
                                    }
                                }
                                Prev::DownFrom(..) | Prev::FromMedium { .. } | Prev::Other => 0.0,
                            }
                        };
                        if w > 0.0 {
                            let w = (Rgb::ONE - made) * w;
                            f +=
                                beta * it.eval(a, l.u) * stack.gap_transmittance(eg, l.u) * l.a * w;
                        }
                    }
                }
                // Whether this vertex may be a source of the three-way strategies, and the next.
                let source = vertex <= source_vertices;
                let next_source = vertex < source_vertices;
                if let (0, false, Some(r), false, true) = (j, above, refl, medium_only, source) {
                    // A reflection under the top, down along the reflected link.
                    let d = -r.up;
                    let x = match prev {
                        Prev::ExitReflection(p, _) => fourth(it.pdf(d, a), p, a, depth1),
                        _ => 0.0,
                    };
                    let w = r.weight(own(d) * crossing(depth1, d), x, 1.0);
                    f += beta * it.eval(a, d) * stack.gap_transmittance(1, d) * r.a * w;
                }
                if let (1, true, Some(r), Some(r2), true) = (j, above, refl, refl2, next_source) {
                    // A base vertex sending light up to the top and back along the twice
                    // reflected link.
                    let pb = own(r2.up2);
                    let x = fourth(r2.p_rev, pb, -r2.up2, depth1);
                    let w = four_weights(r2.p_down, r.p_chain, r.p_fwd, r.p_rev, x, 1.0)[3];
                    if w > 0.0 {
                        f += beta
                            * it.eval(a, r2.up2)
                            * stack.gap_transmittance(1, r2.up2)
                            * r2.a
                            * w;
                    }
                }
                if let Some(c) = cam {
                    // The camera's gap bounded by this interface: above it is gap j.
                    if c.gap == j || c.gap == j + 1 {
                        let zx = if c.gap == j {
                            stack.gaps[j].thickness
                        } else {
                            0.0
                        };
                        f += beta * c.connect(zx, it.eval(a, c.d), own(c.d));
                    }
                }
                // Light entering through the exit interface: the split and uncollided entries.
                let through_exit =
                    prev == Prev::Entry && from_exit_side && j == exit.interface_of(1);
                if let Some((jb, gb)) = split.filter(|_| through_exit) {
                    // The other entry refractions cross the gap at once and connect at the
                    // base; the walk goes on from this call's sample below.
                    let base = &stack.interfaces[jb];
                    let sampler = WalkSampler::at(stack, jb, exit.top);
                    // A Lambertian base's connections are the same for every refraction.
                    let lambertian = base.plain_lambertian().is_some();
                    let mut same: Option<Rgb> = None;
                    for _ in 1..chain.n1 {
                        let crosses =
                            |e: &crate::interface::Scatter| (e.dir.z > 0.0) != (a.z > 0.0);
                        let Some(e) = walk.sample(it, a, rng).filter(crosses) else {
                            continue;
                        };
                        let b = -e.dir;
                        let v = match same {
                            Some(v) => v,
                            None => {
                                let own = |u: Vec3| sampler.pdf(base, b, u);
                                let n = chain.n1 as f32;
                                let v = connect_firsts(stack, base, &mut chain, exit, b, own, n);
                                if lambertian {
                                    same = Some(v);
                                }
                                v
                            }
                        };
                        f += beta * e.weight * stack.gap_transmittance(gb, e.dir) * v;
                    }
                    shared = chain.n1 as f32;
                }
                let Some(s) = walk.sample(it, a, rng) else {
                    return f;
                };
                let reflected = (s.dir.z > 0.0) == (a.z > 0.0);
                if let Some((jb, gb, share)) = uncollided.filter(|_| through_exit) {
                    let t = stack.gap_transmittance(gb, s.dir);
                    if !reflected && t.max_element() >= UNCOLLIDED_MIN {
                        if let Some(l) = chain.get(stack, exit, 1) {
                            let base = &stack.interfaces[jb];
                            let b = -s.dir;
                            let w = if l.pdf == f32::INFINITY {
                                1.0
                            } else {
                                let own = WalkSampler::at(stack, jb, exit.top).pdf(base, b, l.u);
                                link_weight(stack, &l, gb, own)
                            };
                            let to_exit = stack.gap_transmittance(gb, l.u) * l.a;
                            f += beta * s.weight * t * base.eval(b, l.u) * to_exit * share * w;
                        }
                        made_uncollided = share;
                    }
                }
                beta *= s.weight;
                if through_exit && !reflected {
                    if let Some((connection, p)) =
                        first_collision(stack, exit, &mut chain, cam, beta, s.dir)
                    {
                        let made = uncollided.map_or(Rgb::ZERO, |(_, _, share)| share);
                        let share = unconditional_channels(stack, &stack.slabs_of(1)[0], made);
                        f += beta * connection * share;
                        first = Some(connection / p * (Rgb::ONE - share));
                    }
                }
                prev = match (tw, j, prev) {
                    (true, 0, Prev::Entry) if !medium_only => {
                        Prev::DownFrom(s.pdf * crossing(depth1, s.dir), 0.0)
                    }
                    (true, 0, _) if reflected && !above && !medium_only && source => {
                        let x = match prev {
                            Prev::ExitReflection(p, _) => fourth(it.pdf(s.dir, a), p, a, depth1),
                            _ => 0.0,
                        };
                        Prev::DownFrom(s.pdf * crossing(depth1, s.dir), x)
                    }
                    (true, 1, Prev::DownFrom(p1, x)) if reflected => {
                        Prev::ExitReflection(s.pdf, Some((p1, it.pdf(s.dir, a), x)))
                    }
                    _ => next_prev(prev, reflected, from_exit_side, s.is_delta(), s.pdf),
                };
                dir = s.dir;
                let gap = if dir.z > 0.0 { j } else { j + 1 };
                pos = Pos::enter(stack, gap, dir.z < 0.0);
                cam_prev = (cam_gap == Some(gap)).then_some((pos.z, s.pdf));
            }
        }
        let floor = match potential {
            // Light trapped by total internal reflection over a clear gap keeps its
            // throughput for many bounces: the floor ends with `POTENTIAL_VERTICES`.
            Some(v) if stats.vertices < POTENTIAL_VERTICES => potential_floor(v, beta, f),
            _ => 0.0,
        };
        let raised = if rr_below < 1.0 { survivor } else { rr_below };
        if !roulette_floor(&mut beta, rr_below, raised, floor, rng) {
            return f;
        }
    }
    stats.cap_hit = true;
    f
}

/// A sampled outgoing direction with weight f |cos wo| / p from the path throughput, and
/// whether it lies on a delta lobe (every event was a smooth interface).
pub fn sample_path(
    stack: &Stack,
    wi: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Option<(Vec3, Rgb, bool)> {
    let mut delta = true;
    let mut beta = Rgb::ONE;
    let mut dir = -wi;
    let mut pos = entry(stack, wi);
    // Light arriving at the top from outside chooses between the top's reflection and the
    // layers below by what each brings back (`Interface::sample_entry`).
    let mut entering = wi.z > 0.0;
    for _ in 0..PATH_CAP {
        match pos.fly(stack, dir, &mut beta, rng) {
            Event::Scatter => {
                stats.vertices += 1;
                delta = false;
                entering = false;
                let slab = &stack.slabs_of(pos.gap)[pos.slab as usize];
                dir = slab.sample_phase(dir, rng.next2());
            }
            Event::Boundary { up } => {
                let Some((j, _)) = boundary_interface(stack, pos.gap, up) else {
                    return (beta != Rgb::ZERO).then_some((dir, beta, delta));
                };
                stats.vertices += 1;
                let it = &stack.interfaces[j];
                let s = if std::mem::take(&mut entering) && j == 0 {
                    it.sample_entry(-dir, rng.next3(), stack.entry_albedo())?
                } else {
                    it.sample(-dir, rng.next3())?
                };
                delta &= s.is_delta();
                beta *= s.weight;
                dir = s.dir;
                let gap = if dir.z > 0.0 { j } else { j + 1 };
                if stack.gaps[gap].count == 0
                    && boundary_interface(stack, gap, dir.z > 0.0).is_none()
                {
                    // Leaving the stack: no roulette, which would only add variance here (a
                    // reflection off the top weighted below the threshold by `sample_entry`).
                    return (beta != Rgb::ZERO).then_some((dir, beta, delta));
                }
                pos = Pos::enter(stack, gap, dir.z < 0.0);
            }
        }
        if !roulette(&mut beta, ROULETTE_BELOW, rng) {
            return None;
        }
    }
    stats.cap_hit = true;
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stack::{resolve_into, Reduce};
    use crate::LayeredShadingPoint;

    /// `full_strategies` as `light_path` asks it, off the three-way strategies.
    fn full(stack: &Stack, wi: Vec3, wo: Vec3) -> bool {
        let exit = Exit::of(stack, wo);
        full_strategies(stack, exit, exit_samples(stack, exit, false, wi), wi, wo)
    }

    fn stack(json: &str) -> Stack {
        let m = crate::json::material_from_json(json.as_bytes(), None).unwrap();
        let p = LayeredShadingPoint {
            uv: [0.5; 2],
            position: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
            tangent: [1.0, 0.0, 0.0],
            primitive_id: 0,
        };
        let mut stack = Stack::new();
        resolve_into(&m, &p, Reduce::All, &mut |_| {}, &mut stack).unwrap();
        stack
    }

    fn channels(json: &str) -> Rgb {
        channels_made(json, Rgb::ZERO)
    }

    /// `channels` where the entry made the base's uncollided connection in `made`.
    fn channels_made(json: &str, made: Rgb) -> Rgb {
        let stack = stack(json);
        unconditional_channels(&stack, &stack.slabs_of(1)[0], made)
    }

    /// The bench's direction pairs (θi, φi, θo, φo in degrees): normal, oblique, grazing,
    /// near-specular, off-specular.
    const PAIRS: [(f32, f32, f32, f32); 5] = [
        (0.0, 0.0, 0.0, 0.0),
        (60.0, 0.0, 40.0, 180.0),
        (85.0, 0.0, 80.0, 180.0),
        (30.0, 0.0, 31.0, 180.0),
        (30.0, 0.0, 45.0, 90.0),
    ];

    /// The direction at polar angle `t` and azimuth `p` (degrees).
    fn dir(t: f32, p: f32) -> Vec3 {
        let (t, p) = (t.to_radians(), p.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    /// The bidirectional joins apply to the bench's dense forward medium over a narrow metal at
    /// its off-specular pair only (a turn of 34° against the g 0.9 phase's 26°), not at its
    /// other pairs nor to any other bench stack at any pair.
    #[test]
    fn bidirectional_joins_only_where_the_turn_is_wide() {
        let dense = stack(include_str!(
            "../../bench/materials/dense_forward_near_specular.json"
        ));
        for (i, &(ti, pi, to, po)) in PAIRS.iter().enumerate() {
            let want = i == 4;
            assert_eq!(
                bidirectional_pays(&dense, dir(ti, pi), dir(to, po)),
                want,
                "pair {i}"
            );
        }
        let others = [
            include_str!("../../bench/materials/paper_fig2.json"),
            include_str!("../../bench/materials/teapot.json"),
            include_str!("../../bench/materials/weak_near_specular.json"),
            include_str!("../../bench/materials/coated_diffuse_scattering.json"),
            include_str!("../../bench/materials/ghz18_conductor.json"),
            include_str!("../../bench/materials/car_paint.json"),
        ];
        let bright = include_str!("../../bench/materials/dense_forward_near_specular.json")
            .replace("[0.5, 0.8, 0.95]", "[0.5, 0.8, 0.99]");
        assert!(!bidirectional_pays(
            &stack(&bright),
            dir(30.0, 0.0),
            dir(45.0, 90.0)
        ));
        for json in others {
            let s = stack(json);
            for &(ti, pi, to, po) in &PAIRS {
                assert!(!bidirectional_pays(&s, dir(ti, pi), dir(to, po)));
            }
        }
    }

    /// Where `light_path` runs the walk without the strategies for glossy bases, peaked media
    /// and narrow lobes, the walk with them gives the same value path by path (none of them
    /// applied there): the bench's coffee machine (a coloured medium over a Lambertian base),
    /// the mug's left half (three media), the table (a thin slab under a rough coat) and car
    /// paint (two media over a rough metal, whose three-way strategies do not pay), over the
    /// bench's direction pairs; and the check does pick the
    /// full walk for a peaked medium, a narrow base over a clear gap and a split entry.
    #[test]
    fn the_walk_without_the_glossy_strategies_is_the_same_walk() {
        let coat = |a: f32| format!(r#"{{"interface": "dielectric", "ior": 1.5, "alpha": {a}}}"#);
        let metal = |a: f32| {
            format!(
                r#"{{"interface": "conductor", "eta": [1.66, 0.88, 0.52], "k": [9.22, 6.27, 4.84], "alpha": {a}}}"#
            )
        };
        // The bench's stacks of those kinds, as the bench has them.
        let simple = [
            include_str!("../../bench/materials/coffee_machine.json"),
            include_str!("../../bench/materials/mug_left.json"),
            include_str!("../../bench/materials/table.json"),
            include_str!("../../bench/materials/car_paint.json"),
        ];
        for (i, json) in simple.into_iter().enumerate() {
            let s = stack(json);
            for &(ti, pi, to, po) in &PAIRS {
                let (wi, wo) = (dir(ti, pi), dir(to, po));
                assert!(!three_way_pays(&s, wi, wo) && !full(&s, wi, wo));
                let n1 = exit_samples(&s, Exit::of(&s, wo), false, wi);
                for seed in 0..2000u64 {
                    let mut stats = PathStats::default();
                    let mut a = Sampler::new(seed);
                    let mut b = Sampler::new(seed);
                    let full = walk::<true>(&s, (wi, wo, false), n1, &mut a, &mut stats);
                    let lean = walk::<false>(&s, (wi, wo, false), n1, &mut b, &mut stats);
                    assert_eq!(full, lean, "stack {i} at {ti}/{to}, seed {seed}");
                }
            }
        }
        let (wi, wo) = (dir(30.0, 0.0), dir(45.0, 90.0));
        let peaked = stack(&format!(
            r#"{{"layers": [{}, {{"medium": {{"thickness": 0.5, "sigma_t": 3.0, "albedo": 0.8, "g": 0.7}}}}, {{"interface": "diffuse", "albedo": 0.8}}]}}"#,
            coat(0.1)
        ));
        assert!(full(&peaked, wi, wo), "camera vertex");
        let narrow = stack(&format!(
            r#"{{"layers": [{}, {}]}}"#,
            coat(0.01),
            metal(0.025)
        ));
        assert!(full(&narrow, wi, wo), "peak potential");
        let glossy = stack(&format!(r#"{{"layers": [{}, {}]}}"#, coat(0.1), metal(0.1)));
        let near = (dir(30.0, 0.0), dir(31.0, 180.0));
        assert!(full(&glossy, near.0, near.1), "split entry");
        assert!(three_way_pays(&glossy, wi, wo), "three-way, off the peak");
        // The split entry's choices (`split_entry`): a glossy base away from grazing, a
        // Lambertian one near grazing over a gap that does not scatter.
        let split = |s: &Stack, (wi, wo): (Vec3, Vec3)| {
            let exit = Exit::of(s, wo);
            split_entry(s, exit, exit_samples(s, exit, false, wi), wi, wo).is_some()
        };
        let grazing = (dir(85.0, 0.0), dir(80.0, 180.0));
        let lambertian = |gap: &str| {
            stack(&format!(
                r#"{{"layers": [{}, {gap}{{"interface": "diffuse", "albedo": 0.8}}]}}"#,
                coat(0.2)
            ))
        };
        let absorbing =
            r#"{"medium": {"thickness": 0.5, "sigma_t": 1.0, "albedo": 0.0, "g": 0.0}}, "#;
        let thin = r#"{"medium": {"thickness": 0.05, "sigma_t": 1.0, "albedo": 0.6, "g": 0.0}}, "#;
        assert!(
            split(&glossy, near) && !split(&glossy, grazing),
            "glossy base"
        );
        for gap in ["", absorbing] {
            let s = lambertian(gap);
            assert!(
                split(&s, grazing) && !split(&s, near),
                "Lambertian base, gap {gap:?}"
            );
        }
        assert!(!split(&lambertian(thin), grazing), "thin scattering slab");
        // A Lambertian base connects to every exit sample at every vertex, a glossy one at
        // the first base vertex only.
        let base = |s: &Stack| s.interfaces[1];
        assert!(all_exit_samples(&base(&lambertian("")), 7));
        assert!(all_exit_samples(&base(&glossy), 2) && !all_exit_samples(&base(&glossy), 3));
    }

    /// The channels that take the first collision's expectation at the entry, on the bench's
    /// stacks where it was measured: only the absorbed channels whose light that passes
    /// brings little back, and no anisotropic phase function.
    #[test]
    fn unconditional_channels_are_the_dark_ones() {
        let coat = r#"{"interface": "dielectric", "ior": 1.5, "alpha": 0.001}"#;
        let metal = r#"{"interface": "conductor", "eta": [1.66, 0.88, 0.52], "k": [9.22, 6.27, 4.84], "alpha": 0.05}"#;
        // The table: a thin slab over a dark Lambertian base, dark in B.
        let table = format!(
            r#"{{"layers": [{coat}, {{"medium": {{"thickness": 0.05, "sigma_t": [0.5, 1.0, 2.0], "albedo": 0.6, "g": 0.0}}}},
            {{"interface": "diffuse", "albedo": [0.45, 0.25, 0.12]}}]}}"#
        );
        assert_eq!(channels(&table), Rgb::new(0.0, 0.0, 1.0));
        // The red mug: a dark isotropic medium in G and B over a second medium and metal.
        let mug = |g: f32| {
            format!(
                r#"{{"layers": [{coat}, {{"medium": {{"thickness": 0.5, "sigma_t": 4.0, "albedo": [0.95, 0.2, 0.15], "g": {g}}}}},
                {{"interface": "null"}}, {{"medium": {{"thickness": 0.5, "sigma_t": [1.0, 3.0, 3.0], "albedo": [0.9, 0.1, 0.1], "g": 0.0}}}}, {metal}]}}"#
            )
        };
        assert_eq!(channels(&mug(0.0)), Rgb::new(0.0, 1.0, 1.0));
        // Forward scattering: none (car paint's g 0.4 lost with it).
        assert_eq!(channels(&mug(0.4)), Rgb::ZERO);
        // A bright medium below keeps the either-or (the mug's centre).
        let bright = format!(
            r#"{{"layers": [{coat}, {{"medium": {{"thickness": 0.3, "sigma_t": [3.0, 2.0, 1.0], "albedo": [0.3, 0.6, 0.9], "g": 0.0}}}},
            {{"interface": "null"}}, {{"medium": {{"thickness": 0.3, "sigma_t": 1.0, "albedo": 0.95, "g": 0.0}}}}, {{"interface": "diffuse", "albedo": 1.0}}]}}"#
        );
        assert_eq!(channels(&bright), Rgb::ZERO);
        // The mug's left half: a bright slab over media that absorb G and B before the white
        // base gives their light back.
        let left = format!(
            r#"{{"layers": [{coat}, {{"medium": {{"thickness": 0.3, "sigma_t": 2.0, "albedo": 0.9, "g": 0.0}}}},
            {{"interface": "null"}}, {{"medium": {{"thickness": 0.3, "sigma_t": [1.0, 2.0, 3.0], "albedo": [0.8, 0.5, 0.3], "g": 0.3}}}},
            {{"interface": "null"}}, {{"medium": {{"thickness": 0.3, "sigma_t": 1.0, "albedo": 0.95, "g": 0.0}}}}, {{"interface": "diffuse", "albedo": 1.0}}]}}"#
        );
        assert_eq!(channels(&left), Rgb::new(0.0, 1.0, 1.0));
        // GHZ18's coated diffuse in R (albedo 0.5 over a base of 0.8): passing light brings
        // back little once the entry has made the base's direct return, else the either-or.
        let ghz = format!(
            r#"{{"layers": [{coat}, {{"medium": {{"thickness": 1.0, "sigma_t": 1.0, "albedo": [0.5, 0.95, 0.95], "g": 0.0}}}},
            {{"interface": "diffuse", "albedo": 0.8}}]}}"#
        );
        assert_eq!(channels_made(&ghz, Rgb::new(1.0, 0.0, 0.0)).x, 1.0);
        assert_eq!(channels(&ghz).x, 0.0);
    }
}
