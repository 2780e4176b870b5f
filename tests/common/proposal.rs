//! A direction sampler of the tests' own (independent of the library): a mixture of cosine
//! lobes on either hemisphere and von Mises-Fisher lobes around chosen axes, with its exact
//! density. Used to integrate `layered_eval` over the sphere with low variance.

use super::V3;
use std::f64::consts::PI;

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    a.map(|x| x / l)
}

/// Orthonormal basis around unit `n`.
fn basis(n: V3) -> (V3, V3) {
    let t = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d = dot(t, n);
    let t = normalize([t[0] - d * n[0], t[1] - d * n[1], t[2] - d * n[2]]);
    let b = [
        n[1] * t[2] - n[2] * t[1],
        n[2] * t[0] - n[0] * t[2],
        n[0] * t[1] - n[1] * t[0],
    ];
    (t, b)
}

#[derive(Clone, Copy, Debug)]
enum Part {
    /// Cosine-weighted on the upper (true) or lower hemisphere.
    Cosine(bool),
    /// von Mises-Fisher around `axis` with concentration `kappa`.
    Vmf { axis: V3, kappa: f64 },
}

#[derive(Clone, Debug, Default)]
pub struct Proposal {
    parts: Vec<(f64, Part)>,
}

impl Proposal {
    /// Cosine on the upper hemisphere, weight `w`.
    pub fn cosine_up(mut self, w: f64) -> Self {
        self.parts.push((w, Part::Cosine(true)));
        self
    }
    pub fn cosine_down(mut self, w: f64) -> Self {
        self.parts.push((w, Part::Cosine(false)));
        self
    }
    /// A lobe around `axis` of angular width about `width` radians.
    pub fn lobe(mut self, w: f64, axis: [f32; 3], width: f64) -> Self {
        let axis = normalize(axis.map(|x| x as f64));
        let kappa = 1.0 / (width * width);
        self.parts.push((w, Part::Vmf { axis, kappa }));
        self
    }
    fn total(&self) -> f64 {
        self.parts.iter().map(|p| p.0).sum()
    }

    /// A direction from three uniforms.
    pub fn sample(&self, u: [f64; 3]) -> [f32; 3] {
        let mut x = u[0] * self.total();
        let mut part = self.parts.last().unwrap().1;
        for (w, p) in &self.parts {
            if x < *w {
                part = *p;
                break;
            }
            x -= w;
        }
        let phi = 2.0 * PI * u[1];
        let d = match part {
            Part::Cosine(up) => {
                let r = u[2].sqrt();
                let z = (1.0 - u[2]).max(0.0).sqrt();
                [r * phi.cos(), r * phi.sin(), if up { z } else { -z }]
            }
            Part::Vmf { axis, kappa } => {
                let c = (1.0 + (u[2] + (1.0 - u[2]) * (-2.0 * kappa).exp()).ln() / kappa)
                    .clamp(-1.0, 1.0);
                let s = (1.0 - c * c).max(0.0).sqrt();
                let (t, b) = basis(axis);
                std::array::from_fn(|i| s * phi.cos() * t[i] + s * phi.sin() * b[i] + c * axis[i])
            }
        };
        d.map(|x| x as f32)
    }

    /// Density (solid angle) of `sample` at `w` (unit).
    pub fn pdf(&self, w: [f32; 3]) -> f64 {
        let w = normalize(w.map(|x| x as f64));
        let t = self.total();
        self.parts
            .iter()
            .map(|(wt, p)| {
                let d = match *p {
                    Part::Cosine(up) => {
                        if (w[2] > 0.0) == up {
                            w[2].abs() / PI
                        } else {
                            0.0
                        }
                    }
                    Part::Vmf { axis, kappa } => {
                        kappa / (2.0 * PI * (1.0 - (-2.0 * kappa).exp()))
                            * (kappa * (dot(w, axis) - 1.0)).exp()
                    }
                };
                wt / t * d
            })
            .sum()
    }
}

/// Mirror direction of `wi` about the macro normal.
pub fn mirror(wi: [f32; 3]) -> [f32; 3] {
    [-wi[0], -wi[1], wi[2]]
}

/// Direction of `wi` refracted by a smooth interface into IOR ratio `eta` (far / near),
/// pointing away on the far side.
pub fn refracted(wi: [f32; 3], eta: f64) -> [f32; 3] {
    let w = normalize(wi.map(|x| x as f64));
    let s = w[2].signum();
    let sin2 = (1.0 - w[2] * w[2]) / (eta * eta);
    let ct = (1.0 - sin2).max(0.0).sqrt();
    [(-w[0] / eta) as f32, (-w[1] / eta) as f32, (-s * ct) as f32]
}
