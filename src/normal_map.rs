//! Microfacet-based normal mapping (after Schüssler, Hanika, Jung and Dachsbacher 2017,
//! "Microfacet-based normal mapping for robust Monte Carlo path tracing").
//!
//! A normal map tilts the shading normal to `p`. Instead of evaluating the interface's BSDF in
//! the tilted frame alone (black wherever a direction falls behind `p`), the surface is taken to
//! be a microsurface of two facets: `p`, carrying the interface's BSDF, and a mirror `t`
//! perpendicular to the geometric surface, sized so that both project onto the geometric
//! surface exactly. Light meets `p` with probability `lambda_p(a)` (its share of the projected
//! area seen from `a`), else `t`. Light leaving a facet escapes with probability `G1(w, facet)`,
//! else it meets the other facet (a ray leaving one facet cannot meet a parallel one). The
//! walk over these facets ends only when light escapes, so a lossless BSDF on `p` stays
//! lossless (a white furnace integrates to 1).
//!
//! * `eval` is an unbiased estimate of the walk's BSDF: next-event terms (leaving towards `b`
//!   at once or after one mirror bounce on `t`) at every scattering on `p`; the paths with one
//!   scattering on `p` summed over both first facets, those with two drawn from both ends and
//!   weighted by MIS (into narrow lobes either end alone has a heavy tail), later ones from
//!   the walk.
//! * `sample` follows the walk; its weight is the product of the facet sampler's weights.
//! * `combine` / `sample_once` are the paths with a single scattering on `p` (at most one
//!   mirror bounce before and after it): a sampler with a density in closed form, positive
//!   wherever the BSDF is, used where an exact density is needed, and as the MIS density.
//!
//! Light below a dielectric's microsurface sees the same facets from underneath: its
//! directions are flipped (`w -> -w`) before areas and masking are taken.

use std::ops::{Add, Mul};

use glam::Vec3;

use crate::frame::Frame;
use crate::Rgb;

/// Scatterings on `p` beyond which a walk stops (the energy left by then is negligible).
const MAX_BOUNCES: u32 = 256;

/// The interface's BSDF on the facet `p`, in the tilted frame (light from `x` to `y`).
pub trait Facet {
    /// Projected BSDF (an estimate where the interface's own BSDF is stochastic).
    fn fc(&self, x: Vec3, y: Vec3) -> Rgb;
    /// Samples the way out for light from `x`: direction and weight `fc / density`.
    fn draw(&self, x: Vec3) -> Option<(Vec3, Rgb)>;
    /// Samples the way out for light from `x` from a density in closed form: direction and
    /// density (`pdf`).
    fn draw_exact(&self, x: Vec3) -> Option<(Vec3, f32)>;
    /// Density of `draw_exact(x)` producing `y` (also the MIS weights' stand-in for `draw`).
    fn pdf(&self, x: Vec3, y: Vec3) -> f32;
    /// A uniform in [0, 1).
    fn uniform(&self) -> f32;
}

/// The two-facet microsurface of a normal-mapped interface.
#[derive(Clone, Copy, Debug)]
pub struct Tilt {
    /// The tilted frame (normal `p`), where the interface's own BSDF is evaluated.
    pub frame: Frame,
    p: Vec3,
    /// Normal of the mirror facet: horizontal, facing away from the tilt.
    t: Vec3,
    /// Projected area of `t` relative to its visible cosine.
    t_scale: f32,
}

/// `w` as seen from its side of the microsurface (`above`) flipped onto the upper side.
#[inline]
fn side(w: Vec3, above: bool) -> Vec3 {
    if above {
        w
    } else {
        -w
    }
}

impl Tilt {
    pub fn new(frame: Frame) -> Tilt {
        let p = frame.n;
        let t = Vec3::new(-p.x, -p.y, 0.0).normalize_or_zero();
        let sin = (1.0 - p.z * p.z).max(0.0).sqrt();
        Tilt {
            frame,
            p,
            t,
            t_scale: sin / p.z,
        }
    }

    /// Projected areas of the two facets seen from `w` (upper side), per unit geometric area.
    #[inline]
    fn areas(&self, w: Vec3) -> (f32, f32) {
        (
            w.dot(self.p).max(0.0) / self.p.z,
            w.dot(self.t).max(0.0) * self.t_scale,
        )
    }

    /// Probability that light arriving from `w` on side `above` meets `p` first.
    #[inline]
    fn lambda_p(&self, w: Vec3, above: bool) -> f32 {
        let (ap, at) = self.areas(side(w, above));
        if ap + at > 0.0 {
            ap / (ap + at)
        } else {
            0.0
        }
    }

    /// Probability that light leaving facet `p` (`on_p`) or `t` along `w`, on side `above`,
    /// escapes the microsurface.
    #[inline]
    fn g1(&self, w: Vec3, on_p: bool, above: bool) -> f32 {
        let w = side(w, above);
        let facet = if on_p { self.p } else { self.t };
        if !(w.dot(facet) > 0.0) || !(w.z > 0.0) {
            return 0.0;
        }
        let (ap, at) = self.areas(w);
        (w.z / (ap + at)).min(1.0)
    }

    /// Mirror image on the facet `t` (of a direction pointing either way).
    #[inline]
    fn mirror(&self, w: Vec3) -> Vec3 {
        w - 2.0 * w.dot(self.t) * self.t
    }

    /// The side light is on after `p` sent light from `x` along `y` (crossed when `p`
    /// transmitted it).
    #[inline]
    fn after_p(&self, x: Vec3, y: Vec3, above: bool) -> bool {
        if x.dot(self.p) * y.dot(self.p) < 0.0 {
            !above
        } else {
            above
        }
    }

    /// Where light that left `p` from `x` along `y`, on side `above`, meets `p` again after a
    /// mirror bounce: the direction it then arrives from, its side, and the probability that
    /// it gets there (escaping neither facet).
    #[inline]
    fn via_t(&self, x: Vec3, y: Vec3, above: bool) -> (Vec3, bool, f32) {
        let out = self.after_p(x, y, above);
        let yt = self.mirror(y);
        let m = (1.0 - self.g1(y, true, out)) * (1.0 - self.g1(yt, false, out));
        (-yt, out, m)
    }

    /// Probability that light leaving `p` (arriving from `x` on side `above`) towards `e`
    /// reaches `b`: `e = b` (escaping at once) or `e = mirror(b)` (after a mirror bounce).
    #[inline]
    fn reach(&self, x: Vec3, e: Vec3, b: Vec3, mirrored: bool, above: bool) -> f32 {
        self.reach_on(e, b, mirrored, self.after_p(x, e, above))
    }

    /// `reach` for light leaving `p` on side `out`.
    #[inline]
    fn reach_on(&self, e: Vec3, b: Vec3, mirrored: bool, out: bool) -> f32 {
        if mirrored {
            (1.0 - self.g1(e, true, out)) * self.g1(b, false, out)
        } else {
            self.g1(e, true, out)
        }
    }

    /// The facets light from `a` on side `above` first scatters on `p` from: `a` itself with
    /// probability `lambda_p`, else its mirror image (light that met `t` first goes down and
    /// must meet `p`; never from behind `p`, where the two-facet model has no light).
    #[inline]
    fn starts(&self, a: Vec3, above: bool) -> [(Vec3, f32); 2] {
        let lp = self.lambda_p(a, above);
        let at = self.mirror(a);
        let kt = if self.lambda_p(at, above) > 0.0 {
            1.0 - lp
        } else {
            0.0
        };
        [(a, lp), (at, kt)]
    }

    /// Next-event terms at a scattering on `p` of light from `x` (stack frame) on side
    /// `above`: leave towards `b` at once, or after one mirror bounce.
    fn next_event(&self, s: &impl Facet, x: Vec3, b: Vec3, above: bool) -> Rgb {
        let f = &self.frame;
        let mut sum = Rgb::ZERO;
        for (e, mirrored) in [(b, false), (self.mirror(b), true)] {
            let k = self.reach(x, e, b, mirrored, above);
            if k > 0.0 {
                sum += s.fc(f.to_local(x), f.to_local(e)) * k;
            }
        }
        sum
    }

    /// The walk from `a`: `score(x, above, beta)` is called at every scattering on `p` (light
    /// from `x` on side `above`, throughput `beta` before it); returns the escaping direction
    /// and throughput, or None.
    fn walk(
        &self,
        a: Vec3,
        s: &impl Facet,
        score: impl FnMut(Vec3, bool, Rgb),
    ) -> Option<(Vec3, Rgb)> {
        let above = a.z > 0.0;
        let (x0, _) = self.pick_start(self.starts(a, above), s)?;
        self.walk_from(x0, above, Rgb::ONE, s, score)
    }

    /// One of `starts` drawn by its probability (None: light that cannot meet `p`).
    #[inline]
    fn pick_start(&self, starts: [(Vec3, f32); 2], s: &impl Facet) -> Option<(Vec3, f32)> {
        let [(a, lp), (at, kt)] = starts;
        if s.uniform() < lp {
            Some((a, lp))
        } else {
            (kt > 0.0).then_some((at, kt))
        }
    }

    /// The walk from a scattering on `p` of light from `x` on side `above` with throughput
    /// `beta`.
    fn walk_from(
        &self,
        mut x: Vec3,
        mut above: bool,
        mut beta: Rgb,
        s: &impl Facet,
        mut score: impl FnMut(Vec3, bool, Rgb),
    ) -> Option<(Vec3, Rgb)> {
        let f = &self.frame;
        for _ in 0..MAX_BOUNCES {
            score(x, above, beta);
            let (ly, w) = s.draw(f.to_local(x))?;
            let y = f.from_local(ly);
            beta *= w;
            let (x1, side, m) = self.via_t(x, y, above);
            // Escape (from p, or from t after the mirror bounce) unless light meets p again.
            if !(s.uniform() < m) {
                let out = self.after_p(x, y, above);
                return if s.uniform() * (1.0 - m) < self.g1(y, true, out) {
                    Some((y, beta))
                } else {
                    Some((self.mirror(y), beta))
                };
            }
            let q = beta.max_element();
            if q < 0.25 {
                if !(s.uniform() < q) {
                    return None;
                }
                beta /= q;
            }
            (x, above) = (x1, side);
        }
        None
    }

    /// Unbiased estimate of the projected BSDF from `a` to `b` (stack frame). Single scattering
    /// on `p` is summed over both first facets. Paths that scatter twice on `p` (a mirror
    /// bounce between) come from both ends, weighted by the balance heuristic: from `a`, the
    /// walk draws the middle direction from the first scattering; from `b`, `draw_exact` draws
    /// it from the last one. Into narrow lobes either end alone has a heavy tail (a relative
    /// variance per call of up to 10^3-10^4 at alpha 0.02; one lobe drawn, the other's peak
    /// hit rarely). Later scatterings come from the walk alone.
    pub fn eval(&self, a: Vec3, b: Vec3, s: &impl Facet) -> Rgb {
        let f = &self.frame;
        let above = a.z > 0.0;
        let starts = self.starts(a, above);
        let ends = [(b, false), (self.mirror(b), true)];
        let mut sum = self.once(s, starts, b, above);
        // Density of the walk reaching the second scattering through the middle direction
        // `y`: the first facet's probability, the draw's density and the chance of meeting `p`
        // again.
        let from_a =
            |k0: f32, x0: Vec3, y: Vec3, m: f32| k0 * s.pdf(f.to_local(x0), f.to_local(y)) * m;
        // From `b`: the last scattering's direction of arrival drawn from each end.
        for (e, mirrored) in ends {
            // Light reaches `b` only from its own side (no draw where it cannot).
            if !(self.reach_on(e, b, mirrored, b.z > 0.0) > 0.0) {
                continue;
            }
            let le = f.to_local(e);
            let Some((lx, pb)) = s.draw_exact(le).filter(|d| d.1 > 0.0) else {
                continue;
            };
            let x1 = f.from_local(lx);
            let y = -self.mirror(x1);
            // The last scattering's value, shared by both first facets (taken once).
            let mut last = None;
            for (x0, k0) in starts {
                if !(k0 > 0.0) {
                    continue;
                }
                let (_, side, m) = self.via_t(x0, y, above);
                let k = if m > 0.0 {
                    self.reach(x1, e, b, mirrored, side)
                } else {
                    0.0
                };
                if !(k > 0.0) {
                    continue;
                }
                let w = 1.0 / (pb + from_a(k0, x0, y, m));
                let fe = *last.get_or_insert_with(|| s.fc(lx, le));
                sum += s.fc(f.to_local(x0), f.to_local(y)) * fe * (k0 * m * k * w);
            }
        }
        // From `a`: the walk, its second scattering weighted against the draws from `b`.
        let Some((x0, k0)) = self.pick_start(starts, s) else {
            return sum;
        };
        let Some((ly, beta)) = s.draw(f.to_local(x0)) else {
            return sum;
        };
        let y = f.from_local(ly);
        let (x1, side, m) = self.via_t(x0, y, above);
        if !(s.uniform() < m) {
            return sum;
        }
        let qa = from_a(k0, x0, y, m);
        let lx = f.to_local(x1);
        for (e, mirrored) in ends {
            let k = self.reach(x1, e, b, mirrored, side);
            if k > 0.0 {
                let le = f.to_local(e);
                let w = qa / (qa + s.pdf(le, lx));
                sum += beta * s.fc(lx, le) * (k * w);
            }
        }
        let mut second = true;
        self.walk_from(x1, side, beta, s, |x, above, beta| {
            if !std::mem::take(&mut second) {
                sum += beta * self.next_event(s, x, b, above);
            }
        });
        sum
    }

    /// The walk's plain estimate (next-event terms at every scattering on `p`, no MIS): the
    /// reference `eval` is tested against.
    #[cfg(test)]
    pub(crate) fn eval_by_walk(&self, a: Vec3, b: Vec3, s: &impl Facet) -> Rgb {
        let mut sum = Rgb::ZERO;
        self.walk(a, s, |x, above, beta| {
            sum += beta * self.next_event(s, x, b, above);
        });
        sum
    }

    /// The paths that scatter once on `p` (exact).
    #[cfg(test)]
    pub(crate) fn eval_once(&self, a: Vec3, b: Vec3, s: &impl Facet) -> Rgb {
        let above = a.z > 0.0;
        self.once(s, self.starts(a, above), b, above)
    }

    /// The next-event terms of the first scattering on `p`, summed over the first facets.
    fn once(&self, s: &impl Facet, starts: [(Vec3, f32); 2], b: Vec3, above: bool) -> Rgb {
        let mut sum = Rgb::ZERO;
        for (x0, k0) in starts {
            if k0 > 0.0 {
                sum += self.next_event(s, x0, b, above) * k0;
            }
        }
        sum
    }

    /// Samples the walk from `a`: the direction light leaves along and its weight.
    pub fn sample(&self, a: Vec3, s: &impl Facet) -> Option<(Vec3, Rgb)> {
        self.walk(a, s, |_, _, _| {})
    }

    /// Sums a facet quantity `q(x, y)` (x, y in the tilted frame: a density of the interface's
    /// sampler, light from x to y) over the paths with one scattering on `p`: the density of
    /// `sample_once`.
    pub fn combine<T>(&self, a: Vec3, b: Vec3, q: impl Fn(Vec3, Vec3) -> T) -> T
    where
        T: Add<Output = T> + Mul<f32, Output = T> + Default,
    {
        let f = &self.frame;
        let above = a.z > 0.0;
        let lp = self.lambda_p(a, above);
        let (bt, at) = (self.mirror(b), self.mirror(a));
        let mut sum = T::default();
        for (x, k0, mirrored) in [(a, lp, false), (at, 1.0 - lp, true)] {
            if !(k0 > 0.0) || (mirrored && !(self.lambda_p(at, above) > 0.0)) {
                continue;
            }
            let out = self.after_p(x, b, above);
            let g = self.g1(b, true, out);
            if g > 0.0 {
                sum = sum + q(f.to_local(x), f.to_local(b)) * (k0 * g);
            }
            let out = self.after_p(x, bt, above);
            let k = k0 * (1.0 - self.g1(bt, true, out)) * self.g1(b, false, out);
            if k > 0.0 {
                sum = sum + q(f.to_local(x), f.to_local(bt)) * k;
            }
        }
        sum
    }

    /// Samples the paths of `combine`: `draw(x)` samples the interface in the tilted frame for
    /// light from `x` (direction, weight); a path that would meet `p` again is dropped.
    pub fn sample_once(
        &self,
        a: Vec3,
        u: &mut impl FnMut() -> f32,
        draw: impl FnOnce(Vec3) -> Option<(Vec3, Rgb)>,
    ) -> Option<(Vec3, Rgb)> {
        let f = &self.frame;
        let above = a.z > 0.0;
        let x = if u() < self.lambda_p(a, above) {
            a
        } else {
            let at = self.mirror(a);
            if !(self.lambda_p(at, above) > 0.0) {
                return None;
            }
            at
        };
        let (ly, w) = draw(f.to_local(x))?;
        let y = f.from_local(ly);
        let out = self.after_p(x, y, above);
        if u() < self.g1(y, true, out) {
            return Some((y, w));
        }
        let y = self.mirror(y);
        (u() < self.g1(y, false, out)).then_some((y, w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projected_areas_cover_the_geometric_surface() {
        // a_p + a_t seen from straight above is the geometric area (1).
        for deg in [10.0f32, 45.0, 80.0, 88.0] {
            let r = deg.to_radians();
            let n = Vec3::new(r.sin() * 0.6, r.sin() * 0.8, r.cos());
            let t = Tilt::new(Frame::from_normal(n));
            let (ap, at) = t.areas(Vec3::Z);
            assert!((ap + at - 1.0).abs() < 1e-5, "{deg}: {ap} + {at}");
            // Every direction above meets one of the facets.
            let w = Vec3::new(-0.9, 0.1, 0.2).normalize();
            let (ap, at) = t.areas(w);
            assert!(ap + at >= w.z * 0.999, "{deg}");
            assert!(t.lambda_p(w, true) >= 0.0);
        }
    }
}
