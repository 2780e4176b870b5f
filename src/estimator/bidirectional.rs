//! The baseline: the position-free bidirectional estimator of Guo, Hasan and Zhao 2018
//! (GHZ18), written from its description and sharing the interface and medium code with ours.
//!
//! A light subpath is traced from `wi` and a camera subpath from `wo`, both by the plain random
//! walk, with Russian roulette on each walk's own throughput (as GHZ18's code, which has none,
//! a walk ends only where little is left). Every pair of vertices in one gap is joined both
//! ways, as GHZ18 do: the light vertex's sampled direction "virtually translated" to the camera
//! vertex (no geometry term), evaluated there, and the camera vertex's to the light vertex,
//! evaluated there. Each of a path's `2n` strategies is weighted by the balance heuristic over
//! all of them, in O(1) per join from sums kept along each subpath.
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

/// Transmittance of a straight segment in gap `g` between depths `za` and `zb` along `dir`
/// (either sense: extinction is symmetric), and its densities both ways: flying from `za` to
/// `zb`, ending in a medium collision there if `collide_b` (else at a boundary), and from `zb`
/// to `za` (`collide_a`).
fn segment(
    stack: &Stack,
    g: usize,
    (za, zb): (f32, f32),
    dir: Vec3,
    (collide_a, collide_b): (bool, bool),
) -> (Rgb, f32, f32) {
    let cos = dir.z.abs();
    let (lo, hi) = if za < zb { (za, zb) } else { (zb, za) };
    let mut tr = Rgb::ONE;
    let (mut ab, mut ba) = (1.0f32, 1.0f32);
    let mut top = 0.0f32;
    for s in stack.slabs_of(g) {
        let bottom = top + s.thickness;
        let len = ((hi.min(bottom) - lo.max(top)).max(0.0)) / cos;
        let ends_b = collide_b && zb >= top && zb <= bottom;
        let ends_a = collide_a && za >= top && za <= bottom;
        if len > 0.0 || ends_a || ends_b {
            let t = s.transmittance(len, dir);
            tr *= t;
            if s.scatters {
                let pass = t.element_sum() / 3.0;
                let stop = || (s.sigma_t_along(dir) * t).element_sum() / (3.0 * cos);
                ab *= if ends_b { stop() } else { pass };
                ba *= if ends_a { stop() } else { pass };
            }
        }
        top = bottom;
    }
    (tr, ab, ba)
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
fn trace(
    stack: &Stack,
    dir: Vec3,
    light: bool,
    rng: &mut Sampler,
    stats: &mut PathStats,
    path: &mut Path,
    cap: usize,
) {
    path.clear();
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
    let mut energy = Rgb::ONE;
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
                None => return,
            },
        };
        if path.is_full() {
            stats.cap_hit = true;
            return;
        }
        stats.vertices += 1;
        let medium = matches!(kind, Kind::Medium(_));
        let cos = dir.z.abs();
        let (tr, seg_fwd, seg_rev) = segment(stack, gap, (prev_z, c.z), dir, (prev_medium, medium));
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
        if !(beta_in.max_element() > 0.0) {
            path.push(v);
            return;
        }
        // The way on, and the walk's own weight for it (what the roulette looks at).
        let sampled = match kind {
            Kind::Interface(j) => stack.interfaces[j]
                .sample_exact(-dir, rng.next3())
                .map(|s| (s.dir, s.weight)),
            Kind::Medium(s) => {
                let slab = &stack.slabs_of(gap)[s];
                Some((slab.sample_phase(dir, rng.next2()), slab.albedo))
            }
        };
        let Some((leave, weight)) = sampled else {
            path.push(v);
            return;
        };
        // Light from a to b: the light walk goes a = -arrive -> b = leave, the camera walk is
        // reversed (a = leave, b = -arrive).
        let (a, b) = if light { (-dir, leave) } else { (leave, -dir) };
        let (value, p_ab, p_ba) = vertex_terms(stack, kind, gap, a, b);
        let (p_fwd, p_rev) = if light { (p_ab, p_ba) } else { (p_ba, p_ab) };
        if !(p_fwd > 0.0) {
            path.push(v);
            return;
        }
        // Russian roulette on the walk's own throughput (the product of its sampling weights
        // and albedos): `beta` is in the path measure (per unit depth at medium vertices, the
        // reversed BSDF on the camera walk), not a fraction of energy to compare with 1.
        energy *= weight;
        let q = energy.max_element().min(1.0);
        if !(q > 0.0) || rng.uniform() >= q {
            path.push(v);
            return;
        }
        energy /= q;
        let beta_out = beta_in * value / p_fwd;
        v.leave = leave;
        v.dir_fwd = p_fwd;
        v.dir_rev = p_rev;
        v.beta_out = beta_out / q;
        beta = v.beta_out;
        path.push(v);
        if path.len() >= cap {
            // The storage's end truncates the walk; a shorter cut (`eval_capped`'s camera) is
            // a strategy choice the weights account for.
            stats.cap_hit |= cap >= MAX_VERTICES;
            return;
        }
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

/// The depth of interface vertex `v` (or medium vertex) as seen from gap `g` by a ray going
/// along `d`: an interface vertex may have been reached by its walk from its other side.
fn depth_in(stack: &Stack, v: &Vertex, g: usize, d: Vec3) -> f32 {
    match v.kind {
        Kind::Medium(_) => v.z,
        Kind::Interface(_) if d.z < 0.0 => stack.gaps[g].thickness,
        Kind::Interface(_) => 0.0,
    }
}

/// One estimate of f(wi, wo) (without the cosine) by all connection strategies of the two
/// subpaths, balance-heuristic weighted. Every pair of vertices in one gap is joined both ways,
/// as GHZ18 do: the light vertex's sampled direction reaching the camera vertex (evaluated at
/// the camera vertex, whose depth the camera sampled), and the camera vertex's sampled direction
/// reaching the light vertex (evaluated there, its depth sampled by the light). A path of `n`
/// vertices thus has `2n` strategies; on interfaces between clear gaps the two ways are the same
/// strategy drawn from two independent subpaths.
pub fn eval_path(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    eval_capped(stack, wi, wo, MAX_VERTICES, rng, stats)
}

/// `eval_path` with the camera subpath cut after `camera_vertices` vertices (the last one
/// still samples its way on, for the joins from it): the strategies with a longer camera part
/// leave the balance heuristic, so the estimate stays unbiased (the light subpath reaches every
/// path). GHZ18 trace both subpaths in full; our estimator uses the cut where its own
/// strategies lose to theirs (`unidirectional::bidirectional_pays`).
pub fn eval_capped(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    camera_vertices: usize,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Rgb {
    let (mut light, mut camera) = (Path::new(), Path::new());
    trace(stack, -wi, true, rng, stats, &mut light, MAX_VERTICES);
    let cap = camera_vertices.max(1);
    trace(stack, -wo, false, rng, stats, &mut camera, cap);
    let sums = Sums::new(&light, &camera, cap);
    join_all(stack, wi, wo, &light, &camera, |j, mirror| {
        sums.weight(&light, &camera, j, mirror)
    })
}

/// Where a join leaves from: the direction, throughput, gap and depth of vertex `v`'s sampled
/// way on, or of the exterior's `entry` direction (`v` None); None if `v` sampled none.
fn launch(stack: &Stack, v: Option<&Vertex>, entry: Vec3) -> Option<(Vec3, Rgb, usize, f32)> {
    let (d, beta) = match v {
        None => (entry, Rgb::ONE),
        Some(v) if v.dir_fwd > 0.0 => (v.leave, v.beta_out),
        _ => return None,
    };
    let (g, z) = departure(stack, v, d);
    Some((d, beta, g, z))
}

/// Every join of the two subpaths, each weighted by `weight(join, from the camera)`.
fn join_all(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    light: &Path,
    camera: &Path,
    weight: impl Fn(&Join, bool) -> f32,
) -> Rgb {
    let mut f = Rgb::ZERO;
    // From the light: x_s (or the entry, s = 0) along its sampled direction to y_t.
    for s in 0..=light.len() {
        let x = if s == 0 { None } else { Some(&light[s - 1]) };
        let Some((d, beta_l, g, zx)) = launch(stack, x, -wi) else {
            continue;
        };
        let x_medium = x.is_some_and(|x| matches!(x.kind, Kind::Medium(_)));
        for t in 1..=camera.len() {
            let y = &camera[t - 1];
            if y.beta_in == Rgb::ZERO || !reachable(stack, y, g, zx, d) {
                continue;
            }
            let y_medium = matches!(y.kind, Kind::Medium(_));
            let zy = depth_in(stack, y, g, d);
            let (tr, seg_l, seg_c) = segment(stack, g, (zx, zy), d, (x_medium, y_medium));
            // Light arrives at y from -d and leaves towards the camera's previous vertex.
            let (value, dir_l_next, dir_c_here) = vertex_terms(stack, y.kind, y.gap, -d, -y.arrive);
            if value == Rgb::ZERO {
                continue;
            }
            let gf = if y_medium { 1.0 / d.z.abs() } else { 1.0 };
            let join = Join {
                s,
                t,
                seg_l,
                seg_c,
                dir_l_s: x.map_or(0.0, |x| x.dir_fwd),
                dir_l_s1: dir_l_next,
                dir_c_sm1: x.map_or(0.0, |x| x.dir_rev),
                dir_c_s: dir_c_here,
            };
            let w = weight(&join, false);
            f += beta_l * tr * gf * value * y.beta_in * w;
        }
    }
    // From the camera: y_t (or the exit, t = 0) along its sampled direction to x_s.
    for t in 0..=camera.len() {
        let y = if t == 0 { None } else { Some(&camera[t - 1]) };
        let Some((d, beta_c, g, zy)) = launch(stack, y, -wo) else {
            continue;
        };
        // The light's receiver of the joining segment is y (the exterior counts as a medium).
        let y_medium = y.is_none_or(|y| matches!(y.kind, Kind::Medium(_)));
        let y_collides = y.is_some_and(|y| matches!(y.kind, Kind::Medium(_)));
        for s in 1..=light.len() {
            let x = &light[s - 1];
            if x.beta_in == Rgb::ZERO || !reachable(stack, x, g, zy, d) {
                continue;
            }
            let x_medium = matches!(x.kind, Kind::Medium(_));
            let zx = depth_in(stack, x, g, d);
            let (tr, seg_l, seg_c) = segment(stack, g, (zx, zy), d, (x_medium, y_collides));
            // Light arrives at x from its previous vertex and leaves along -d towards y.
            let (value, dir_l_here, dir_c_prev) = vertex_terms(stack, x.kind, x.gap, -x.arrive, -d);
            if value == Rgb::ZERO {
                continue;
            }
            let gf = if y_medium { 1.0 / d.z.abs() } else { 1.0 };
            let join = Join {
                s,
                t,
                seg_l,
                seg_c,
                dir_l_s: dir_l_here,
                dir_l_s1: y.map_or(0.0, |y| y.dir_rev),
                dir_c_sm1: dir_c_prev,
                dir_c_s: y.map_or(1.0, |y| y.dir_fwd),
            };
            let w = weight(&join, true);
            f += x.beta_in * value * tr * gf * beta_c * w;
        }
    }
    f
}

/// The balance heuristic in O(1) per join. Relative to p_s without its light direction density
/// at x_s (so that a camera join whose reverse density there vanishes stays finite), the
/// strategies of the light side (p_k, m_{k+1} for k < s) and of the camera side (k >= s) are
/// sums along each subpath, accumulated once per subpath away from the join (`mis_weight`
/// states the ratios): `light[k]` = sum over k' < k of p_k'/p_k (1 + m_{k'+1}/p_k') with the
/// ratios between light vertices only, `camera[u]` likewise from y_u towards the exit.
struct Sums {
    light: ArrayVec<f32, MAX_VERTICES>,
    camera: ArrayVec<f32, MAX_VERTICES>,
    /// The camera subpath's cut (`eval_capped`); `MAX_VERTICES` for none.
    cap: usize,
}

impl Sums {
    fn new(light: &Path, camera: &Path, cap: usize) -> Sums {
        // P(0) = 0; P(k) = sigma_{k-1} (1 + mu_{k-1} + P(k-1)) while x_{k+1} exists, with
        // sigma_{k-1} = segC dirC / (segL dirL) and mu_{k-1} = segL / segC at x_k, x_{k+1}.
        let mut l = ArrayVec::new();
        l.push(0.0);
        for k in 1..light.len().saturating_sub(1) {
            let (a, b) = (&light[k - 1], &light[k]);
            let sigma = b.seg_rev * b.dir_rev / (a.seg_fwd * a.dir_fwd);
            let mu = a.seg_fwd / b.seg_rev;
            l.push(sigma * (1.0 + mu + l[k - 1]));
        }
        // Q(1) = 0; Q(u) = 1 + mu(y_u) + rho(y_u) Q(u-1) with mu = segL / segC and
        // rho = segL dirL / (segC dirC) over y_u, y_{u-1}, y_{u-2}. Index u - 1.
        let mut c = ArrayVec::new();
        if !camera.is_empty() {
            c.push(0.0);
        }
        for u in 2..=camera.len() {
            let (y, y1) = (&camera[u - 1], &camera[u - 2]);
            let mu = y.seg_rev / y1.seg_fwd;
            let rho = if u >= 3 {
                y.seg_rev * y1.dir_rev / (y1.seg_fwd * camera[u - 3].dir_fwd)
            } else {
                0.0
            };
            c.push(1.0 + mu + rho * c[u - 2]);
        }
        Sums {
            light: l,
            camera: c,
            cap,
        }
    }

    /// The weight of the join's strategy: m_s if `mirror`, else p_s.
    fn weight(&self, light: &Path, camera: &Path, j: &Join, mirror: bool) -> f32 {
        let (s, t) = (j.s, j.t);
        let dir_l_s = if s == 0 { 1.0 } else { j.dir_l_s };
        // Light side: dir_c_s + sigma~ (1 + sigma_{s-2} (1 + mu_{s-2} + P(s-2))).
        let light_side = if s == 0 {
            0.0
        } else if self.cap < MAX_VERTICES {
            self.light_side_cut(light, j)
        } else {
            let x = &light[s - 1];
            let sigma = j.seg_c * j.dir_c_s / x.seg_fwd;
            let inner = if s >= 2 {
                let x1 = &light[s - 2];
                let sigma2 = x.seg_rev * j.dir_c_sm1 / (x1.seg_fwd * x1.dir_fwd);
                let mu2 = x1.seg_fwd / x.seg_rev;
                sigma2 * (1.0 + mu2 + self.light[s - 2])
            } else {
                0.0
            };
            j.dir_c_s + sigma * (1.0 + inner)
        };
        // Camera side: dirL_s (1 + mu_s + rho_s Q(t)).
        let camera_side = if t == 0 {
            0.0
        } else {
            let y = &camera[t - 1];
            let mu = j.seg_l / y.seg_fwd;
            let rho_q = if t >= 2 {
                j.seg_l * j.dir_l_s1 / (y.seg_fwd * camera[t - 2].dir_fwd) * self.camera[t - 1]
            } else {
                0.0
            };
            dir_l_s * (1.0 + mu + rho_q)
        };
        let own = if mirror { j.dir_c_s } else { dir_l_s };
        let w = own / (light_side + camera_side);
        if w.is_finite() {
            w
        } else {
            0.0
        }
    }

    /// The light side under a cut camera subpath: term by term from x_s back, each p_k while
    /// its camera part (n - k vertices) is within the cut, each m_{k+1} while its (n - k - 1)
    /// is; O(cap) per join.
    fn light_side_cut(&self, light: &Path, j: &Join) -> f32 {
        let (s, t, cap) = (j.s, j.t, self.cap);
        let n = s + t;
        let x = &light[s - 1];
        let mut r = j.seg_c * j.dir_c_s / x.seg_fwd;
        let mut sum = 0.0;
        if t <= cap {
            sum += j.dir_c_s;
        }
        if t < cap {
            sum += r;
        }
        for k in (0..s - 1).rev() {
            if n - k - 1 > cap {
                break;
            }
            let (a, b) = (&light[k], &light[k + 1]);
            let dir_c = if k + 2 == s { j.dir_c_sm1 } else { b.dir_rev };
            r *= b.seg_rev * dir_c / (a.seg_fwd * a.dir_fwd);
            if n - k <= cap {
                sum += r;
            }
            sum += r * a.seg_fwd / b.seg_rev;
        }
        sum
    }
}

/// The densities of the segment joining x_s and y_t and of the directions at its ends, for the
/// path x_1..x_s y_t..y_1. Light densities: the flight x_s -> y_t (`seg_l`), the direction
/// leaving x_s (`dir_l_s`) and y_t (`dir_l_s1`); camera densities: the flight y_t -> x_s
/// (`seg_c`), the direction leaving y_t (`dir_c_s`) and x_s (`dir_c_sm1`).
#[derive(Debug)]
struct Join {
    s: usize,
    t: usize,
    seg_l: f32,
    seg_c: f32,
    dir_l_s: f32,
    dir_l_s1: f32,
    dir_c_sm1: f32,
    dir_c_s: f32,
}

/// Balance-heuristic weight of one strategy of the path x_1..x_s y_t..y_1 (n = s + t vertices,
/// vertex k counted from the light). Strategy `p_k` (k = 0..n-1) evaluates vertex k+1 at the
/// depth the camera sampled, joined by the light's direction from vertex k; `m_k` (k = 1..n)
/// evaluates vertex k at the depth the light sampled, joined by the camera's direction from
/// vertex k+1. p_{k+1}/p_k = segL(k) dirL(k+1) / (segC(k+1) dirC(k+1)) and
/// m_{k+1}/p_k = segL(k) / segC(k+1), where segL(k) is the light's flight from k to k+1,
/// segC(k) the camera's from k+1 to k, dirL(k) the light's direction density at k and dirC(k)
/// the camera's at k+1. `mirror`: the strategy is m_s (joined from the camera), else p_s.
///
/// O(n) per join: the reference `Sums::weight` is tested against.
#[cfg(test)]
fn mis_weight(light: &Path, camera: &Path, j: &Join, mirror: bool, cap: usize) -> f32 {
    let (s, n) = (j.s, j.s + j.t);
    let seg_l = |k: usize| -> f32 {
        match k.cmp(&s) {
            std::cmp::Ordering::Less => light[k].seg_fwd, // x_{k+1}
            std::cmp::Ordering::Equal => j.seg_l,
            std::cmp::Ordering::Greater => camera[n - k].seg_rev, // y_{n+1-k}
        }
    };
    let seg_c = |k: usize| -> f32 {
        match k.cmp(&s) {
            std::cmp::Ordering::Less => light[k].seg_rev,
            std::cmp::Ordering::Equal => j.seg_c,
            std::cmp::Ordering::Greater => camera[n - k].seg_fwd,
        }
    };
    let dir_l = |k: usize| -> f32 {
        if k < s {
            light[k - 1].dir_fwd
        } else if k == s {
            j.dir_l_s
        } else if k == s + 1 {
            j.dir_l_s1
        } else {
            camera[n - k].dir_rev
        }
    };
    let dir_c = |k: usize| -> f32 {
        if k + 1 < s {
            light[k].dir_rev // x_{k+1}
        } else if k + 1 == s {
            j.dir_c_sm1
        } else if k == s {
            j.dir_c_s
        } else {
            camera[n - k - 1].dir_fwd // y_{n-k}
        }
    };
    // m_{k+1} relative to p_k: the light flies to k+1 instead of the camera.
    let mirror_of = |k: usize| -> (f32, f32) { (seg_l(k), seg_c(k + 1)) };
    // Reference strategy p_r: the one drawn, or the p that m_s shares its directions with.
    let r = if mirror { s - 1 } else { s };
    let (own_num, own_den) = if mirror { mirror_of(r) } else { (1.0, 1.0) };
    if !(own_num > 0.0 && own_den > 0.0) {
        return 0.0;
    }
    let own = f64::from(own_num / own_den);
    let mut sum = 0.0f64;
    // p_k and m_{k+1} for k = r..n-1, then for k = r-1..0.
    let (mut num, mut den) = (1.0f64, 1.0f64);
    for k in r..n {
        if k > r {
            num *= f64::from(seg_l(k - 1) * dir_l(k));
            den *= f64::from(seg_c(k) * dir_c(k));
        }
        if den > 0.0 {
            // p_k's camera part has n - k vertices, m_{k+1}'s n - k - 1.
            let (a, b) = mirror_of(k);
            if n - k <= cap {
                sum += num / den;
            }
            if b > 0.0 && n - k - 1 <= cap {
                sum += num * f64::from(a) / (den * f64::from(b));
            }
        }
    }
    let (mut num, mut den) = (1.0f64, 1.0f64);
    for k in (0..r).rev() {
        num *= f64::from(seg_c(k + 1) * dir_c(k + 1));
        den *= f64::from(seg_l(k) * dir_l(k + 1));
        if den > 0.0 {
            // p_k's camera part has n - k vertices, m_{k+1}'s n - k - 1.
            let (a, b) = mirror_of(k);
            if n - k <= cap {
                sum += num / den;
            }
            if b > 0.0 && n - k - 1 <= cap {
                sum += num * f64::from(a) / (den * f64::from(b));
            }
        }
    }
    let w = (own / sum) as f32;
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

/// Whether the stack has exact smooth interfaces, which this baseline does not support.
pub fn unsupported(stack: &Stack) -> bool {
    stack.interfaces.iter().any(|i| i.smooth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descriptor::LayeredShadingPoint;

    /// The O(1) weights (and the O(cap) ones under a cut camera subpath) equal the O(n) sums
    /// for every join of many subpath pairs, on stacks with media (collision densities), clear
    /// gaps and several interfaces.
    #[test]
    fn prefix_sums_match_the_direct_sums() {
        let bench = [
            include_str!("../../bench/materials/dense_forward_near_specular.json"),
            include_str!("../../bench/materials/eight_slabs.json"),
            include_str!("../../bench/materials/coated_diffuse_scattering.json"),
        ];
        for (name, json) in bench.into_iter().enumerate() {
            let m = crate::json::material_from_json(json.as_bytes(), None).unwrap();
            let stack = crate::stack::resolve(&m, &LayeredShadingPoint::default()).unwrap();
            let wi = Vec3::new(0.5, 0.0, 0.866);
            let wo = Vec3::new(0.0, -0.6, 0.8);
            let mut rng = Sampler::new(7);
            let mut stats = PathStats::default();
            let joins = std::cell::Cell::new(0);
            for i in 0..600 {
                let cap = [MAX_VERTICES, 1, 3, 8][i % 4];
                let (mut light, mut camera) = (Path::new(), Path::new());
                trace(
                    &stack,
                    -wi,
                    true,
                    &mut rng,
                    &mut stats,
                    &mut light,
                    MAX_VERTICES,
                );
                trace(&stack, -wo, false, &mut rng, &mut stats, &mut camera, cap);
                let sums = Sums::new(&light, &camera, cap);
                join_all(&stack, wi, wo, &light, &camera, |j, mirror| {
                    let a = mis_weight(&light, &camera, j, mirror, cap);
                    let b = sums.weight(&light, &camera, j, mirror);
                    // A join whose transmittance underflows contributes nothing either way
                    // (and underflows the reference).
                    let live = j.seg_l > 1e-30 && j.seg_c > 1e-30;
                    assert!(
                        !live || (a - b).abs() <= 1e-3 * a.max(1e-4),
                        "{name} cap {cap} s {} t {} mirror {mirror}: {a} vs {b} {j:?}",
                        j.s,
                        j.t
                    );
                    joins.set(joins.get() + 1);
                    b
                });
            }
            assert!(joins.get() > 1000, "{name}: {} joins", joins.get());
        }
    }
}
