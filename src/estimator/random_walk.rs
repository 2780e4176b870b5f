//! The second baseline: the stochastic random walk of pbrt-v4's `LayeredBxDF` (Pharr, Jakob
//! and Humphreys, *Physically Based Rendering*, 4th edition, section 14.3), written from the
//! book's description, with its MIS density corrected and generalised to our stacks.
//!
//! **The walk** (one path per call, as pbrt with `nSamples = 1`). pbrt starts at the viewer:
//! the path enters along `wo`, and `wi` is the light. We trace light transport the same way
//! with the roles swapped and restore the order by the BTDF's reciprocity,
//! `f(wi -> wo) = f(wo -> wi) eta(wo)^2 / eta(wi)^2` (1 for reflection). Below, "the source" is
//! where the walk enters and "the target" the direction it is connected to; the interface
//! adjacent to the target's exterior is the *exit interface* X, the gap on X's inner side is
//! the *inner gap* I.
//!
//! * Once per path a direction `u` is sampled through X from the target (forced transmission
//!   by visible normals; pbrt's `wis`). Every vertex that can send light into I towards X
//!   (medium vertices in I, and the interface at I's other side, from either side) adds
//!   next-event estimation along `u`: its value towards `u`, the transmittance across I, X's
//!   BTDF into the target. Vertices in the target's exterior gap (a medium above the top, or
//!   a reflection at X from that side, such as the entry's single reflection) connect straight
//!   to the target.
//! * The same paths are found by the vertex's own sampled direction `d` when it heads for X:
//!   X's BTDF is evaluated there (no flight), with the transmittance across I. The two are
//!   weighted by the power heuristic over the two densities **of the same direction**: the
//!   vertex's density of `d`, and the density with which X's transmission sampler, started at
//!   the target, produces `-d`. pbrt-v4 weighs the second strategy with
//!   `exitInterface.PDF(-w, wi)`, the density of sampling the *target* given `-w`: the reverse
//!   conditional density, which for rough refraction differs from the right one (by the other
//!   side's eta^2 and cosines), so its two weights do not sum to one. Here it is
//!   `pdf_transmission(target, -d)`, the density of the sampler that actually made `u`.
//! * Media: free flights by `Slab::fly` (a purely absorbing slab only attenuates, as pbrt's
//!   albedo-0 case), Henyey-Greenstein scattering sampled exactly.
//! * Where the walk meets an interface it samples only outcomes that can still contribute:
//!   light going into an outer gap without a scattering slab never comes back, and if that
//!   gap is the target's, its light was already counted by the connections. A two-interface
//!   stack is so walked exactly as pbrt walks it: forced transmission at the entry, forced
//!   reflection at X from inside and at an opaque (or bottom-exposed) base, the weight
//!   carrying the Fresnel factor instead of choosing by it.
//! * Russian roulette as pbrt: after the first events, at throughput below 0.25, with
//!   termination probability `1 - max(beta)`. No depth cap (pbrt's `maxDepth` is a bias)
//!   beyond the shared safety cap.
//!
//! **Generalisation.** pbrt's walk has two interfaces and one homogeneous medium between them.
//! Here gaps may hold several slabs (flights go slab by slab, transmittances sum the optical
//! depths), media may lie outside the outermost interfaces, and RGB extinction is sampled per
//! channel as in the other estimators. Where it cannot be generalised as is:
//! * *More than two interfaces*: the walk passes freely through the deeper ones, but
//!   next-event estimation still goes through X only, from vertices of I (and I's far
//!   interface). It stays an unbiased walk + NEE estimator; light from deeper gaps is found
//!   only when the walk brings it back to I, which costs variance where narrow lobes lie
//!   below (the price a pbrt-style layered material of many layers pays).
//! * *Exact smooth interfaces*: a path whose last non-delta vertex is followed by more than one
//!   delta event (a smooth base's mirror, then a smooth coat) is found by neither of pbrt's
//!   strategies; pbrt-v4 misses that light (a smooth coat over a smooth conductor with a
//!   scattering medium between). Here, when X is smooth, the next-event direction is a
//!   *chain* continued backwards through smooth interfaces, by reflection or refraction chosen
//!   by the Fresnel factor (only into gaps that can hold a vertex), until a rough interface,
//!   with Russian roulette on its factors; every vertex connects to every element of the
//!   chain in its gap. Behind a rough X the chain stops at `u`, since the walk's own sampled
//!   directions already find every later delta event (their density is infinite, so they
//!   take the whole MIS weight).
//! * *Transmission*: pbrt's walk has no next-event estimation at the entry; here the entry is
//!   a vertex like any other, so light that crosses both interfaces without scattering in
//!   between is counted too.
//!
//! `sample` and `pdf` are the shared ones (`unidirectional::sample_path`, `mis_density.rs`).

use arrayvec::ArrayVec;
use glam::Vec3;

use crate::estimator::flight::{Event, Pos};
use crate::estimator::{power, reversal_factor, PathStats, PATH_CAP};
use crate::interface::{Interface, Scatter};
use crate::rng::Sampler;
use crate::stack::Stack;
use crate::Rgb;

/// One path of the estimator of f(wi, wo) (without the cosine); unit directions in the stack
/// frame, off the horizon.
pub fn eval_path(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    // pbrt's walk starts at the viewer.
    walk(stack, wo, wi, rng, stats) * reversal_factor(stack, wi, wo)
}

/// The geometry of the target side, fixed for the whole path.
struct Target {
    /// Target direction (light leaves along it) and whether it points up.
    w: Vec3,
    top: bool,
    /// Its exterior gap, exit interface X and X's inner gap I (when there is an X).
    exterior: usize,
    x: Option<usize>,
    inner: usize,
    /// The transmittance of the exterior gap along `w` over |cos w|: the end of every
    /// connection through X.
    end: Rgb,
}

impl Target {
    fn new(stack: &Stack, w: Vec3) -> Target {
        let n = stack.n();
        let top = w.z > 0.0;
        let exterior = if top { 0 } else { n };
        let (x, inner) = match (n, top) {
            (0, _) => (None, 0),
            (_, true) => (Some(0), 1),
            (_, false) => (Some(n - 1), n - 1),
        };
        Target {
            w,
            top,
            exterior,
            x,
            inner,
            end: stack.gap_transmittance(exterior, w) / w.z.abs(),
        }
    }

    /// X when it is rough: then the vertices of I also find X by their own sampled
    /// directions (the second strategy), and the chain ends at I.
    #[inline]
    fn rough_x(&self, stack: &Stack) -> Option<usize> {
        self.x.filter(|&x| !stack.interfaces[x].smooth)
    }
}

/// An element of the next-event chain: light propagating along `p` in gap `gap` towards
/// the boundary `p` heads for, `a` its value from that boundary to the target, and `pdf` the
/// density with which `p` was sampled (infinite when it is deterministic).
#[derive(Clone, Copy)]
struct Elem {
    gap: usize,
    p: Vec3,
    a: Rgb,
    pdf: f32,
}

impl Elem {
    /// The interface `p` leaves from (None: the exterior).
    #[inline]
    fn origin(&self, n: usize) -> Option<usize> {
        if self.p.z > 0.0 {
            (self.gap < n).then_some(self.gap)
        } else {
            self.gap.checked_sub(1)
        }
    }
}

/// Elements a chain may have (beyond: a cap hit, like the walk's; only a cavity of smooth
/// interfaces that reflect almost everything, under normal maps, gets near it).
const CHAIN_CAP: usize = 32;

/// The chain: element 0 is the target itself in its exterior gap; element 1 is pbrt's `wis`,
/// the target refracted into I by X. Beyond a smooth X the chain goes on backwards through
/// smooth interfaces, by reflection or refraction chosen by the Fresnel factor (only into gaps
/// that can hold a vertex), and ends at the first rough interface, whose vertices connect to
/// it by their BSDF.
type Chain = ArrayVec<Elem, CHAIN_CAP>;

fn chain(stack: &Stack, t: &Target, rng: &mut Sampler, stats: &mut PathStats) -> Chain {
    let mut c = Chain::new();
    c.push(Elem {
        gap: t.exterior,
        p: t.w,
        a: Rgb::splat(1.0 / t.w.z.abs()),
        pdf: f32::INFINITY,
    });
    let Some(x) = t.x else {
        return c;
    };
    if !stack.interfaces[x].smooth {
        // pbrt's wis: a direction sampled through X by visible normals.
        if let Some(s) = stack.interfaces[x].chain_step(t.w, rng.next2()) {
            c.push(Elem {
                gap: t.inner,
                p: -s.dir,
                a: s.ratio * t.end,
                pdf: s.pdf,
            });
        }
        return c;
    }
    let n = stack.n();
    let mut scale = Rgb::ONE;
    loop {
        let cur = c[c.len() - 1];
        let Some(j) = cur.origin(n) else {
            return c;
        };
        let it = &stack.interfaces[j];
        if !it.smooth {
            return c;
        }
        if c.is_full() {
            stats.cap_hit = true;
            return c;
        }
        // Light leaving j along p came by reflection from cur.gap or by refraction from the
        // gap beyond j.
        let beyond = if cur.p.z > 0.0 { j + 1 } else { j };
        let r = if alive(stack, cur.gap) {
            it.sample_reflection(cur.p, [0.0; 2])
        } else {
            None
        };
        let tr = if alive(stack, beyond) {
            it.chain_step(cur.p, [0.0; 2])
        } else {
            None
        };
        // Reflect with probability F where both are possible (the weight is then 1, or the
        // refraction's ratio over 1 - F); a single possible branch carries its own factor.
        let (dir, mut k, gap) = match (r, tr) {
            (Some(r), Some(tr)) => {
                // A thin film makes F RGB: choose by its mean, the weight keeps the colour.
                let f = (r.weight.x + r.weight.y + r.weight.z) / 3.0;
                if rng.uniform() < f {
                    (r.dir, r.weight / f, cur.gap)
                } else {
                    (tr.dir, tr.ratio / (1.0 - f), beyond)
                }
            }
            (Some(r), None) => (r.dir, r.weight, cur.gap),
            (None, Some(tr)) => (tr.dir, tr.ratio, beyond),
            (None, None) => return c,
        };
        // Russian roulette on the factors gathered beyond X (a reflection's small Fresnel
        // factor makes the rest of the chain worth little).
        if c.len() > 1 {
            scale *= k;
        }
        let m = scale.max_element();
        if !(m > 0.0) || !m.is_finite() {
            return c;
        }
        if m < 0.25 {
            if rng.uniform() >= m {
                return c;
            }
            scale /= m;
            k /= m;
        }
        c.push(Elem {
            gap,
            p: -dir,
            a: cur.a * stack.gap_transmittance(cur.gap, cur.p) * k,
            pdf: f32::INFINITY,
        });
    }
}

/// Which outcomes an interface vertex samples.
#[derive(Clone, Copy)]
enum Sampling {
    Both,
    Reflection,
    Transmission,
}

impl Sampling {
    fn sample(self, it: &Interface, a: Vec3, rng: &mut Sampler) -> Option<Scatter> {
        match self {
            Sampling::Both => it.sample(a, rng.next3()),
            Sampling::Reflection => it.sample_reflection(a, rng.next2()),
            Sampling::Transmission => it.sample_transmission(a, rng.next2()),
        }
    }

    fn pdf(self, it: &Interface, a: Vec3, b: Vec3) -> f32 {
        match self {
            Sampling::Both => it.pdf(a, b),
            Sampling::Reflection => it.pdf_reflection(a, b),
            Sampling::Transmission => it.pdf_transmission(a, b),
        }
    }
}

/// Whether light that enters gap `g` can still contribute: every inner gap, and an outer gap
/// only if it scatters light back.
#[inline]
fn alive(stack: &Stack, g: usize) -> bool {
    (g != 0 && g != stack.n()) || stack.slabs_of(g).iter().any(|s| s.scatters)
}

/// Russian roulette as pbrt's walk: after four events, at throughput below 0.25, with
/// survival probability max(beta). False ends the path.
#[inline]
fn roulette(events: u32, beta: &mut Rgb, rng: &mut Sampler) -> bool {
    let m = beta.max_element();
    if !(m > 0.0) || !m.is_finite() {
        return false;
    }
    if events > 4 && m < 0.25 {
        if rng.uniform() >= m {
            return false;
        }
        *beta /= m;
    }
    true
}

/// The walk of light entering along `-src` towards `dst`: an estimate of f(src -> dst)
/// (without the cosine).
fn walk(stack: &Stack, src: Vec3, dst: Vec3, rng: &mut Sampler, stats: &mut PathStats) -> Rgb {
    let n = stack.n();
    let t = Target::new(stack, dst);
    let chain = chain(stack, &t, rng, stats);
    let rough_x = t.rough_x(stack);
    let mut f = Rgb::ZERO;
    let mut beta = Rgb::ONE;
    let mut dir = -src;
    let mut pos = if src.z > 0.0 {
        Pos::enter(stack, 0, true)
    } else {
        Pos::enter(stack, n, false)
    };
    for events in 0..PATH_CAP {
        if !roulette(events, &mut beta, rng) {
            return f;
        }
        match pos.fly(stack, dir, &mut beta, rng) {
            Event::Scatter => {
                stats.vertices += 1;
                let (g, s) = (pos.gap, pos.slab as usize);
                let slab = &stack.slabs_of(g)[s];
                let at = stack.depth_at(g, s, pos.z);
                let from = slab.phase_from(-dir);
                for e in chain.iter().filter(|e| e.gap == g) {
                    let p = from.eval(e.p);
                    let tr = stack.transmittance_from(&at, e.p);
                    f += beta * p * tr * e.a * power(e.pdf, p);
                }
                let d = slab.sample_phase(dir, rng.next2());
                if let (Some(x), true) = (rough_x, g == t.inner && (d.z > 0.0) == t.top) {
                    // The phase sample heads for a rough X: evaluate X there.
                    let x = &stack.interfaces[x];
                    let fx = x.eval(-d, t.w);
                    if fx != Rgb::ZERO {
                        let w = power(from.eval(d), x.pdf_transmission(t.w, -d));
                        f += beta * stack.transmittance_from(&at, d) * fx * t.end * w;
                    }
                }
                dir = d;
            }
            Event::Boundary { up } => {
                let g = pos.gap;
                let (j, from_above) = if up {
                    let Some(j) = g.checked_sub(1) else {
                        return f;
                    };
                    (j, false)
                } else {
                    if g >= n {
                        return f;
                    }
                    (g, true)
                };
                stats.vertices += 1;
                let it = &stack.interfaces[j];
                let a = -dir;
                let beyond = if from_above { j + 1 } else { j };
                let reflect = alive(stack, g);
                let transmit = !it.is_opaque() && alive(stack, beyond);
                let sampling = match (reflect, transmit) {
                    (true, true) => Some(Sampling::Both),
                    (true, false) => Some(Sampling::Reflection),
                    (false, true) => Some(Sampling::Transmission),
                    (false, false) => None,
                };
                if !it.smooth {
                    // Next-event estimation to the chain elements leaving this interface; not
                    // to the target from X's inner side (that is the refraction through X,
                    // found by the two strategies above).
                    let skip = (g != t.exterior) as usize;
                    for e in chain[skip..].iter().filter(|e| e.origin(n) == Some(j)) {
                        let fc = it.eval(a, e.p);
                        if fc != Rgb::ZERO {
                            let pv = sampling.map_or(0.0, |m| m.pdf(it, a, e.p));
                            let tr = stack.gap_transmittance(e.gap, e.p);
                            f += beta * fc * tr * e.a * power(e.pdf, pv);
                        }
                    }
                }
                let Some(s) = sampling.and_then(|m| m.sample(it, a, rng)) else {
                    return f;
                };
                beta *= s.weight;
                dir = s.dir;
                let next = if dir.z > 0.0 { j } else { j + 1 };
                if let (Some(x), true) = (rough_x, next == t.inner && (dir.z > 0.0) == t.top) {
                    // The sampled direction crosses I towards a rough X: evaluate X there.
                    let x = &stack.interfaces[x];
                    let fx = x.eval(-dir, t.w);
                    if fx != Rgb::ZERO {
                        let w = power(s.pdf, x.pdf_transmission(t.w, -dir));
                        f += beta * stack.gap_transmittance(t.inner, dir) * fx * t.end * w;
                    }
                }
                pos = Pos::enter(stack, next, dir.z < 0.0);
            }
        }
    }
    stats.cap_hit = true;
    f
}
