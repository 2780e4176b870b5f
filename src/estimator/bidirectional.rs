//! The baseline: the position-free bidirectional estimator of Guo, Hasan and Zhao 2018
//! (GHZ18), written from its description and sharing the interface and medium code with ours.
//!
//! A light subpath is traced from `wi` and a camera subpath from `wo`, both by the plain random
//! walk. Every light vertex `x_s` (or the entry, `s = 0`) is connected to every camera vertex
//! `y_t` that its sampled outgoing direction can reach inside the same gap ("virtually
//! translating" the endpoint, so there is no geometry term); every connection strategy of a
//! path is weighted by the balance heuristic over all of that path's strategies.
//!
//! Measure: directions in solid angle, medium vertices by depth. Interface vertices carry the
//! projected BSDF `fc = f |cos out|`, medium vertices `sigma_s * phase`, and a segment carries
//! its transmittance times `1/|cos|` when the light arrives at a medium vertex or the exit (the
//! depth Jacobian). A segment's density is the product of the pass probabilities of the slabs it
//! crosses, times the collision density (per unit depth) where it ends in a medium. Channels are
//! chosen uniformly in free flights so densities do not depend on the path's throughput.
//!
//! Subpaths are stored up to `MAX_VERTICES` vertices; a longer walk is cut there and counted as
//! a cap hit (a baseline-only truncation).

use arrayvec::ArrayVec;
use glam::Vec3;

use crate::estimator::PathStats;
use crate::interface::Interface;
use crate::rng::Sampler;
use crate::stack::Stack;
use crate::Rgb;

pub const MAX_VERTICES: usize = 256;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Interface(usize),
    Medium(usize),
}

/// A vertex of a subpath. "Forward" quantities belong to the walk that made the vertex,
/// "reverse" ones to the other walk traversing the same vertex and segment the other way.
#[derive(Clone, Copy, Debug)]
struct Vertex {
    kind: Kind,
    /// Gap the walk arrived through and the vertex's depth in it.
    gap: usize,
    z: f32,
    /// Propagation direction of the walk arriving here, and the one it sampled to leave.
    arrive: Vec3,
    leave: Vec3,
    /// Throughput arriving here (before the vertex's own value) and after sampling `leave`.
    beta_in: Rgb,
    beta_out: Rgb,
    /// Densities: of reaching this vertex from the previous one, and of the other walk
    /// reaching the previous vertex from this one.
    seg_fwd: f32,
    seg_rev: f32,
    /// Densities: of `leave` given `arrive`, and of the other walk's direction here.
    dir_fwd: f32,
    dir_rev: f32,
}

type Path = ArrayVec<Vertex, MAX_VERTICES>;

/// Transmittance and density of a straight segment in gap `g` from depth `za` to `zb` along
/// `dir` (either sense: extinction is symmetric), ending in a medium collision (`collide`) or
/// at a boundary.
fn segment(stack: &Stack, g: usize, za: f32, zb: f32, dir: Vec3, collide: bool) -> (Rgb, f32) {
    let cos = dir.z.abs();
    let (lo, hi) = if za < zb { (za, zb) } else { (zb, za) };
    let mut tr = Rgb::ONE;
    let mut pdf = 1.0f32;
    let mut top = 0.0f32;
    for s in stack.slabs_of(g) {
        let bottom = top + s.thickness;
        let len = ((hi.min(bottom) - lo.max(top)).max(0.0)) / cos;
        let ends_here = collide && zb >= top && zb <= bottom;
        if len > 0.0 || ends_here {
            let t = s.transmittance(len, dir);
            tr *= t;
            if s.scatters {
                pdf *= if ends_here {
                    (s.sigma_t_along(dir) * t).element_sum() / (3.0 * cos)
                } else {
                    t.element_sum() / 3.0
                };
            }
        }
        top = bottom;
    }
    (tr, pdf)
}

/// Where a walk is: gap, depth, slab index (as in the unidirectional walk).
struct Cursor {
    gap: usize,
    z: f32,
}

/// Free flight from the cursor along `dir` with uniform channel selection: `Some(slab)` for a
/// collision (cursor moved there), `None` at the gap's boundary (cursor moved there).
fn fly(stack: &Stack, c: &mut Cursor, dir: Vec3, rng: &mut Sampler) -> Option<usize> {
    let slabs = stack.slabs_of(c.gap);
    let cos = dir.z.abs();
    let up = dir.z > 0.0;
    // Slabs in the order the ray meets them.
    let mut tops = [0.0f32; crate::stack::MAX + 1];
    let mut t = 0.0;
    for (i, s) in slabs.iter().enumerate() {
        tops[i] = t;
        t += s.thickness;
    }
    let n = slabs.len();
    for step in 0..n {
        let i = if up { n - 1 - step } else { step };
        let (top, bottom) = (tops[i], tops[i] + slabs[i].thickness);
        let (from, to) = if up {
            (c.z.min(bottom), top)
        } else {
            (c.z.max(top), bottom)
        };
        if (up && c.z <= top) || (!up && c.z >= bottom) {
            continue;
        }
        let s = &slabs[i];
        if !s.scatters {
            continue;
        }
        let u = rng.next2();
        let ch = ((u[0] * 3.0) as usize).min(2);
        let sig = s.sigma_t_along(dir)[ch];
        let dist = if sig > 0.0 {
            -(1.0 - u[1]).ln() / sig
        } else {
            f32::INFINITY
        };
        let depth = (to - from).abs();
        if dist * cos < depth {
            c.z = from + if up { -dist * cos } else { dist * cos };
            return Some(i);
        }
    }
    c.z = if up { 0.0 } else { stack.gaps[c.gap].thickness };
    None
}

/// Light (or camera) arrives at the boundary of gap `g` going `up`: the interface, or None
/// when it leaves the stack.
fn boundary(stack: &Stack, g: usize, up: bool) -> Option<usize> {
    if up {
        g.checked_sub(1)
    } else {
        (g < stack.n()).then_some(g)
    }
}

/// The value of a vertex for light arriving from `a` (pointing away, towards the source) and
/// leaving along `b`, and the densities of sampling `b` given `a` and `a` given `b`.
fn vertex_terms(stack: &Stack, kind: Kind, gap: usize, a: Vec3, b: Vec3) -> (Rgb, f32, f32) {
    match kind {
        Kind::Interface(j) => {
            let it: &Interface = &stack.interfaces[j];
            (it.eval(a, b), it.pdf(a, b), it.pdf(b, a))
        }
        Kind::Medium(s) => {
            // The collision kernel sigma_s(a) phase(a, b) is symmetric; the phase function
            // alone is not when the extinction depends on the direction.
            let slab = &stack.slabs_of(gap)[s];
            let p = slab.phase(a, b);
            let q = if slab.is_anisotropic() {
                slab.phase(b, a)
            } else {
                p
            };
            let sigma_s = slab.sigma_t_along(a) * slab.albedo;
            (sigma_s * p, p, q)
        }
    }
}

/// Traces a subpath from the exterior along `dir` (`light`: the light subpath; otherwise the
/// camera subpath, whose vertex values use the reversed directions).
fn trace(stack: &Stack, dir: Vec3, light: bool, rng: &mut Sampler, stats: &mut PathStats) -> Path {
    let mut path = Path::new();
    let start_gap = if dir.z < 0.0 { 0 } else { stack.n() };
    let mut c = Cursor {
        gap: start_gap,
        z: if dir.z < 0.0 {
            0.0
        } else {
            stack.gaps[start_gap].thickness
        },
    };
    let mut dir = dir;
    let mut beta = Rgb::ONE;
    // The previous vertex: depth and whether it is a medium vertex (the exterior counts as a
    // receiver like a medium: 1/|cos| on its segment).
    let mut prev_z = c.z;
    let mut prev_medium = true;
    loop {
        let gap = c.gap;
        let hit = fly(stack, &mut c, dir, rng);
        let kind = match hit {
            Some(s) => Kind::Medium(s),
            None => match boundary(stack, gap, dir.z > 0.0) {
                Some(j) => Kind::Interface(j),
                None => return path,
            },
        };
        if path.is_full() {
            stats.cap_hit = true;
            return path;
        }
        stats.vertices += 1;
        let medium = matches!(kind, Kind::Medium(_));
        let cos = dir.z.abs();
        let (tr, seg_fwd) = segment(stack, gap, prev_z, c.z, dir, medium);
        let (_, seg_rev) = segment(stack, gap, c.z, prev_z, dir, prev_medium);
        // Light receiver of this segment: this vertex (light) or the previous one (camera).
        let receiver_medium = if light { medium } else { prev_medium };
        let g = if receiver_medium { 1.0 / cos } else { 1.0 };
        let beta_in = if seg_fwd > 0.0 {
            beta * tr * (g / seg_fwd)
        } else {
            Rgb::ZERO
        };
        let mut v = Vertex {
            kind,
            gap,
            z: c.z,
            arrive: dir,
            leave: Vec3::ZERO,
            beta_in,
            beta_out: Rgb::ZERO,
            seg_fwd,
            seg_rev,
            dir_fwd: 0.0,
            dir_rev: 0.0,
        };
        // Russian roulette before sampling the way on.
        let q = beta_in.max_element().min(1.0);
        if !(q > 0.0) || rng.uniform() >= q {
            path.push(v);
            return path;
        }
        let leave = match kind {
            Kind::Interface(j) => stack.interfaces[j]
                .sample_exact(-dir, rng.next3())
                .map(|s| s.dir),
            Kind::Medium(s) => Some(stack.slabs_of(gap)[s].sample_phase(dir, rng.next2())),
        };
        let Some(leave) = leave else {
            path.push(v);
            return path;
        };
        // Light from a to b: the light walk goes a = -arrive -> b = leave, the camera walk is
        // reversed (a = leave, b = -arrive).
        let (a, b) = if light { (-dir, leave) } else { (leave, -dir) };
        let (value, p_ab, p_ba) = vertex_terms(stack, kind, gap, a, b);
        let (p_fwd, p_rev) = if light { (p_ab, p_ba) } else { (p_ba, p_ab) };
        if !(p_fwd > 0.0) {
            path.push(v);
            return path;
        }
        v.leave = leave;
        v.dir_fwd = p_fwd;
        v.dir_rev = p_rev;
        v.beta_out = beta_in / q * value / p_fwd;
        beta = v.beta_out;
        path.push(v);
        prev_z = c.z;
        prev_medium = medium;
        if let Kind::Interface(j) = kind {
            let g = if leave.z > 0.0 { j } else { j + 1 };
            c = Cursor {
                gap: g,
                z: if leave.z > 0.0 {
                    stack.gaps[g].thickness
                } else {
                    0.0
                },
            };
            prev_z = c.z;
        }
        dir = leave;
    }
}

/// The gap a direction `d` leaving a vertex enters, and the depth it starts from.
fn departure(stack: &Stack, v: Option<&Vertex>, d: Vec3) -> (usize, f32) {
    match v {
        None => {
            if d.z < 0.0 {
                (0, 0.0)
            } else {
                let n = stack.n();
                (n, stack.gaps[n].thickness)
            }
        }
        Some(v) => match v.kind {
            Kind::Medium(_) => (v.gap, v.z),
            Kind::Interface(j) => {
                if d.z > 0.0 {
                    (j, stack.gaps[j].thickness)
                } else {
                    (j + 1, 0.0)
                }
            }
        },
    }
}

/// Whether camera vertex `y` lies ahead of a ray leaving depth `z0` of gap `g` along `d`.
fn reachable(stack: &Stack, y: &Vertex, g: usize, z0: f32, d: Vec3) -> bool {
    match y.kind {
        Kind::Medium(_) => y.gap == g && if d.z < 0.0 { y.z > z0 } else { y.z < z0 },
        Kind::Interface(j) => boundary(stack, g, d.z > 0.0) == Some(j),
    }
}

/// One estimate of f(wi, wo) (without the cosine) by all connection strategies of the two
/// subpaths, balance-heuristic weighted.
pub fn eval_path(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    let light = trace(stack, -wi, true, rng, stats);
    let camera = trace(stack, -wo, false, rng, stats);
    let mut f = Rgb::ZERO;
    for s in 0..=light.len() {
        let x = if s == 0 { None } else { Some(&light[s - 1]) };
        let (d, beta_l) = match x {
            None => (-wi, Rgb::ONE),
            Some(x) if x.dir_fwd > 0.0 => (x.leave, x.beta_out),
            _ => continue,
        };
        let (g, zx) = departure(stack, x, d);
        for t in 1..=camera.len() {
            let y = &camera[t - 1];
            if y.beta_in == Rgb::ZERO || !reachable(stack, y, g, zx, d) {
                continue;
            }
            let y_medium = matches!(y.kind, Kind::Medium(_));
            let cos = d.z.abs();
            // An interface vertex may have been reached by the camera from its other side:
            // its depth here is the boundary of gap `g` that `d` reaches.
            let zy = match y.kind {
                Kind::Medium(_) => y.z,
                Kind::Interface(_) if d.z < 0.0 => stack.gaps[g].thickness,
                Kind::Interface(_) => 0.0,
            };
            let (tr, seg_l) = segment(stack, g, zx, zy, d, y_medium);
            let x_medium = x.is_some_and(|x| matches!(x.kind, Kind::Medium(_)));
            let (_, seg_c) = segment(stack, g, zy, zx, d, x_medium);
            // Light arrives at y from -d and leaves towards the camera's previous vertex.
            let (a, b) = (-d, -y.arrive);
            let (value, dir_l_next, dir_c_here) = vertex_terms(stack, y.kind, y.gap, a, b);
            if value == Rgb::ZERO {
                continue;
            }
            let gf = if y_medium { 1.0 / cos } else { 1.0 };
            let c = beta_l * tr * gf * value * y.beta_in;
            let w = mis_weight(&light, &camera, s, t, seg_l, seg_c, dir_l_next, dir_c_here);
            f += c * w;
        }
    }
    f
}

/// Balance-heuristic weight of strategy `s` for the path x_1..x_s y_t..y_1 (n = s + t vertices),
/// from the ratios p_{k+1}/p_k = segL(k) dirL(k+1) / (segC(k+1) dirC(k+1)).
#[allow(clippy::too_many_arguments)]
fn mis_weight(
    light: &Path,
    camera: &Path,
    s: usize,
    t: usize,
    seg_l_s: f32,
    seg_c_s: f32,
    dir_l_s1: f32,
    dir_c_s: f32,
) -> f32 {
    let n = s + t;
    // Path vertex k (1-based): x_k for k <= s, y_{n+1-k} beyond.
    let seg_l = |k: usize| -> f32 {
        if k < s {
            light[k].seg_fwd // x_{k+1}
        } else if k == s {
            seg_l_s
        } else {
            camera[n - k].seg_rev // y_{n+1-k}
        }
    };
    let seg_c = |k: usize| -> f32 {
        if k < s {
            light[k].seg_rev // x_{k+1}
        } else if k == s {
            seg_c_s
        } else {
            camera[n - k].seg_fwd // y_{n+1-k}
        }
    };
    let dir_l = |k: usize| -> f32 {
        if k <= s {
            light[k - 1].dir_fwd
        } else if k == s + 1 {
            dir_l_s1
        } else {
            camera[n - k].dir_rev
        }
    };
    let dir_c = |k: usize| -> f32 {
        if k < s {
            light[k].dir_rev // x_{k+1}
        } else if k == s {
            dir_c_s
        } else {
            camera[n - k - 1].dir_fwd // y_{n-k}
        }
    };
    let ratio = |k: usize| -> (f32, f32) { (seg_l(k) * dir_l(k + 1), seg_c(k + 1) * dir_c(k + 1)) };
    let mut sum = 1.0f32;
    let mut num = 1.0f32;
    let mut den = 1.0f32;
    for k in s..n.saturating_sub(1) {
        let (a, b) = ratio(k);
        num *= a;
        den *= b;
        if den > 0.0 {
            sum += num / den;
        }
    }
    let (mut num, mut den) = (1.0f32, 1.0f32);
    for k in (0..s).rev() {
        let (a, b) = ratio(k);
        num *= b;
        den *= a;
        if den > 0.0 {
            sum += num / den;
        }
    }
    if sum.is_finite() {
        1.0 / sum
    } else {
        0.0
    }
}

/// Whether the stack has exact smooth interfaces, which this baseline does not support.
pub fn unsupported(stack: &Stack) -> bool {
    stack.interfaces.iter().any(|i| i.smooth)
}
