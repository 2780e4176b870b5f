//! The SGGX microflake distribution (Heitz, Dupuy, Crassin and Dachsbacher 2015, "The SGGX
//! microflake distribution"): a medium made of tiny two-sided mirrors whose normals are those
//! of an ellipsoid, described by a symmetric positive semi-definite 3x3 matrix `S` in the
//! stack's frame (z = the surface normal, x = the tangent).
//!
//! * Projected area of the flakes seen along `w`: `sigma(w) = sqrt(w^T S w)`, so the extinction
//!   along `w` is `sigma_t * sigma(w)`.
//! * Normal distribution: `D(m) = 1 / (pi sqrt(det S) (m^T S^-1 m)^2)`, normalised so that
//!   `integral of max(0, w.m) D(m) dm = sigma(w)`.
//! * Specular flakes: light propagating along `-a` leaves along `b` with the phase function
//!   `D(h) / (4 sigma(a))`, `h` the half vector of `a` and `b`. It is normalised over `b`; the
//!   collision kernel `sigma_t sigma(a) albedo phase = sigma_t albedo D(h) / 4` is symmetric,
//!   which is the reciprocity of the medium.
//!
//! **Normalisation**: only the shape of `S` matters to the phase function; its scale is fixed
//! by dividing `S` by its largest eigenvalue, so `sigma_t` is the extinction along the
//! direction of largest projected area and an isotropic `S` (any multiple of the identity)
//! gives exactly `sigma_t` in every direction. Eigenvalues below `MIN_EIGENVALUE` (of the
//! largest) are raised to it: projected areas never fall below 1% of the largest, i.e. fibre
//! and flake roughness is at least 0.01.
//!
//! Everything is evaluated in the eigenframe of `S` (three dot products per direction); the
//! eigen-decomposition is computed once per resolved stack (Jacobi rotations in f64).

use glam::{DVec3, Vec3};
use std::f32::consts::PI;

use crate::frame::Frame;

/// Smallest eigenvalue of the normalised `S` (largest = 1): a roughness of 0.01.
pub const MIN_EIGENVALUE: f32 = 1e-4;

/// An SGGX distribution in its eigenframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sggx {
    /// Orthonormal eigenvectors of `S`.
    axes: [Vec3; 3],
    /// Eigenvalues (largest 1), their square roots and inverses.
    lambda: Vec3,
    sqrt_lambda: Vec3,
    inv_lambda: Vec3,
    /// `1 / (pi sqrt(det S))`.
    d_norm: f32,
}

/// `S` as its six distinct entries `[Sxx, Syy, Szz, Sxy, Sxz, Syz]`.
pub type Entries = [f32; 6];

/// What is wrong with a matrix given as `S`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Invalid {
    /// Not finite.
    NotFinite,
    /// Zero (no projected area in any direction).
    Zero,
    /// Not positive semi-definite (some direction would have a negative squared area).
    NotPositive,
}

/// Checks that `S` is a usable SGGX matrix: finite, positive semi-definite (all principal
/// minors non-negative, with a rounding tolerance) and not zero. Cheap: no eigen-decomposition.
pub fn check(s: &Entries) -> Result<(), Invalid> {
    if !s.iter().all(|v| v.is_finite()) {
        return Err(Invalid::NotFinite);
    }
    let [xx, yy, zz, xy, xz, yz] = s.map(f64::from);
    let scale = xx.abs().max(yy.abs()).max(zz.abs());
    if scale == 0.0 && xy == 0.0 && xz == 0.0 && yz == 0.0 {
        return Err(Invalid::Zero);
    }
    let tol = 1e-5;
    let minors2 = [xx * yy - xy * xy, xx * zz - xz * xz, yy * zz - yz * yz];
    let det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    let ok = [xx, yy, zz].iter().all(|&d| d >= -tol * scale)
        && minors2.iter().all(|&m| m >= -tol * scale * scale)
        && det >= -tol * scale * scale * scale;
    if ok && scale > 0.0 {
        Ok(())
    } else {
        Err(Invalid::NotPositive)
    }
}

/// `S` of fibres along `t` (unit) with roughness `r` in (0, 1]: projected area 1 across the
/// fibres, `r` along them (Heitz et al., section 4).
pub fn fibre(t: Vec3, r: f32) -> Entries {
    let t = t.normalize();
    outer_plus(t, r * r - 1.0, 1.0)
}

/// `S` of flakes around the normal `n` (unit) with roughness `r` in (0, 1]: projected area 1
/// seen along `n`, `r` edge-on.
pub fn flakes(n: Vec3, r: f32) -> Entries {
    let n = n.normalize();
    outer_plus(n, 1.0 - r * r, r * r)
}

/// `k v v^T + c I` as entries.
fn outer_plus(v: Vec3, k: f32, c: f32) -> Entries {
    [
        k * v.x * v.x + c,
        k * v.y * v.y + c,
        k * v.z * v.z + c,
        k * v.x * v.y,
        k * v.x * v.z,
        k * v.y * v.z,
    ]
}

impl Sggx {
    /// The distribution of a matrix that passed `check` (any finite symmetric matrix is
    /// accepted: negative eigenvalues, from textures, are raised to the minimum, and a zero
    /// matrix is isotropic).
    pub fn new(s: &Entries) -> Sggx {
        let [xx, yy, zz, xy, xz, yz] = s.map(f64::from);
        let (mut values, vectors) = eigen([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]);
        let max = values[0].max(values[1]).max(values[2]);
        if !(max > 0.0) || !max.is_finite() {
            values = [1.0; 3];
        } else {
            values = values.map(|v| (v / max).max(MIN_EIGENVALUE as f64).min(1.0));
        }
        let lambda = DVec3::from_array(values);
        let axes = [0, 1, 2].map(|k| {
            DVec3::new(vectors[0][k], vectors[1][k], vectors[2][k])
                .normalize()
                .as_vec3()
        });
        Sggx {
            axes,
            lambda: lambda.as_vec3(),
            sqrt_lambda: lambda.map(f64::sqrt).as_vec3(),
            inv_lambda: lambda.recip().as_vec3(),
            d_norm: (1.0 / (std::f64::consts::PI * lambda.element_product().sqrt())) as f32,
        }
    }

    /// Whether all eigenvalues are equal: then the medium is exactly isotropic (extinction
    /// `sigma_t` everywhere, phase function `1 / (4 pi)`).
    pub fn is_isotropic(&self) -> bool {
        self.lambda.min_element() == self.lambda.max_element()
    }

    /// The eigenvalues (largest 1).
    pub fn eigenvalues(&self) -> Vec3 {
        self.lambda
    }

    /// `S` (normalised) as entries `[Sxx, Syy, Szz, Sxy, Sxz, Syz]`.
    pub fn entries(&self) -> Entries {
        let mut s = [0.0f32; 6];
        for (a, l) in self.axes.iter().zip(self.lambda.to_array()) {
            let e = outer_plus(*a, l, 0.0);
            for (d, v) in s.iter_mut().zip(e) {
                *d += v;
            }
        }
        s
    }

    /// `w` in the eigenframe.
    #[inline]
    fn local(&self, w: Vec3) -> Vec3 {
        Vec3::new(
            w.dot(self.axes[0]),
            w.dot(self.axes[1]),
            w.dot(self.axes[2]),
        )
    }

    #[inline]
    fn world(&self, l: Vec3) -> Vec3 {
        self.axes[0] * l.x + self.axes[1] * l.y + self.axes[2] * l.z
    }

    /// Projected area along `w` (unit): `sqrt(w^T S w)`, in [0.01, 1].
    #[inline]
    pub fn sigma(&self, w: Vec3) -> f32 {
        let l = self.local(w);
        (l * l).dot(self.lambda).sqrt()
    }

    /// The normal distribution at the unit normal `m`; for any other `m`, the distribution at
    /// `m / |m|` times `|m|^-4`.
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        let l = self.local(m);
        let q = (l * l).dot(self.inv_lambda);
        self.d_norm / (q * q)
    }

    /// Phase function for light arriving from `a` (pointing back to where it came from) and
    /// leaving along `b`: `D(h) / (4 sigma(a))`.
    #[inline]
    pub fn phase(&self, a: Vec3, b: Vec3) -> f32 {
        self.phase_sigma(a, self.sigma(a), b)
    }

    /// `phase` with `sigma(a)` given: a vertex evaluates several leaving directions for one
    /// arriving direction.
    #[inline]
    pub fn phase_sigma(&self, a: Vec3, sigma_a: f32, b: Vec3) -> f32 {
        let h = a + b;
        let len2 = h.length_squared();
        if !(len2 > 1e-12) {
            // Straight through: only edge-on flakes, a set of measure zero.
            return 0.0;
        }
        // D at h / |h| without normalising h: D is homogeneous of degree -4.
        self.d(h) * (len2 * len2) / (4.0 * sigma_a)
    }

    /// A normal visible from `w` (unit), with density `max(0, w.m) D(m) / sigma(w)`: the
    /// flakes are the normals of the ellipsoid `x^T S x = 1`, the image of the unit sphere by
    /// `S^-1/2`; a point uniform on the ellipsoid's silhouette seen along `w` is a point
    /// uniform on the unit disk seen along `S^1/2 w` (the map is linear), lifted to the
    /// hemisphere facing it, and the ellipsoid's normal there is `S^1/2` of that point.
    #[inline]
    pub fn sample_visible(&self, w: Vec3, u: [f32; 2]) -> Vec3 {
        let v = (self.local(w) * self.sqrt_lambda).normalize();
        let r = u[0].sqrt();
        let (s, c) = (2.0 * PI * u[1]).sin_cos();
        let (x, y) = (r * c, r * s);
        let z = (1.0 - x * x - y * y).max(0.0).sqrt();
        let p = Frame::around(v).from_local(Vec3::new(x, y, z));
        self.world((p * self.sqrt_lambda).normalize()).normalize()
    }

    /// Samples the outgoing direction of light propagating along `dir` (exactly, so the
    /// weight is 1): a visible flake reflects it.
    #[inline]
    pub fn sample(&self, dir: Vec3, u: [f32; 2]) -> Vec3 {
        let a = -dir;
        let m = self.sample_visible(a, u);
        (2.0 * a.dot(m) * m - a).normalize()
    }

    /// Mean cosine between `dir` and the direction after a collision of light propagating
    /// along `dir` (the `g` of an equivalent Henyey-Greenstein medium), by a fixed 8x8
    /// stratified quadrature of the visible normals: deterministic.
    pub fn mean_cosine(&self, dir: Vec3) -> f32 {
        const N: usize = 8;
        let mut sum = 0.0;
        for i in 0..N {
            for j in 0..N {
                let u = [(i as f32 + 0.5) / N as f32, (j as f32 + 0.5) / N as f32];
                sum += self.sample(dir, u).dot(dir);
            }
        }
        sum / (N * N) as f32
    }
}

/// Eigenvalues and eigenvectors (the columns of the second result) of a symmetric 3x3 matrix,
/// by cyclic Jacobi rotations.
fn eigen(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // The rotation in the (p, q) plane that zeroes a[p][q].
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Sampler;

    fn uniform_sphere(u: [f32; 2]) -> Vec3 {
        let z = 1.0 - 2.0 * u[0];
        let r = (1.0 - z * z).max(0.0).sqrt();
        let (s, c) = (2.0 * PI * u[1]).sin_cos();
        Vec3::new(r * c, r * s, z)
    }

    /// A rotated, strongly anisotropic matrix with every entry non-zero.
    fn tilted() -> Entries {
        let t = Vec3::new(0.6, -0.3, 0.74).normalize();
        let f = fibre(t, 0.2);
        let g = flakes(Vec3::new(0.2, 0.9, 0.3), 0.5);
        std::array::from_fn(|i| 0.7 * f[i] + 0.3 * g[i])
    }

    #[test]
    fn eigen_decomposition_reconstructs_the_matrix() {
        let s = tilted();
        let d = Sggx::new(&s);
        let e = d.entries();
        // Normalised by the largest eigenvalue: compare shapes.
        let max = {
            let [xx, yy, zz, xy, xz, yz] = s.map(f64::from);
            eigen([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
                .0
                .into_iter()
                .fold(0.0, f64::max) as f32
        };
        for i in 0..6 {
            assert!(
                (e[i] * max - s[i]).abs() < 1e-5,
                "{i}: {} vs {}",
                e[i] * max,
                s[i]
            );
        }
        assert!((d.eigenvalues().max_element() - 1.0).abs() < 1e-6);
        for i in 0..3 {
            for j in 0..3 {
                let dot = d.axes[i].dot(d.axes[j]);
                assert!((dot - f32::from(i == j)).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn identity_is_isotropic_at_any_scale() {
        for k in [1.0, 3.0, 1e-3] {
            let d = Sggx::new(&[k, k, k, 0.0, 0.0, 0.0]);
            assert!(d.is_isotropic());
            let w = Vec3::new(0.3, -0.5, 0.81).normalize();
            assert!((d.sigma(w) - 1.0).abs() < 1e-6);
            let p = d.phase(w, Vec3::new(-0.1, 0.2, 0.97).normalize());
            assert!((p - 1.0 / (4.0 * PI)).abs() < 1e-6, "{p}");
        }
        assert!(!Sggx::new(&tilted()).is_isotropic());
    }

    #[test]
    fn convenience_forms_have_the_stated_projected_areas() {
        let t = Vec3::new(1.0, 0.0, 0.0);
        let d = Sggx::new(&fibre(t, 0.3));
        assert!((d.sigma(t) - 0.3).abs() < 1e-5);
        assert!((d.sigma(Vec3::Z) - 1.0).abs() < 1e-5);
        let d = Sggx::new(&flakes(Vec3::Z, 0.2));
        assert!((d.sigma(Vec3::Z) - 1.0).abs() < 1e-5);
        assert!((d.sigma(Vec3::Y) - 0.2).abs() < 1e-5);
        // The floor: a roughness below 0.01 is raised to it.
        let d = Sggx::new(&fibre(t, 0.0));
        assert!((d.sigma(t) - 0.01).abs() < 1e-5);
    }

    #[test]
    fn check_accepts_positive_and_refuses_the_rest() {
        assert_eq!(check(&tilted()), Ok(()));
        assert_eq!(check(&fibre(Vec3::X, 0.0)), Ok(()));
        assert_eq!(check(&[0.0; 6]), Err(Invalid::Zero));
        assert_eq!(
            check(&[1.0, 1.0, 1.0, 2.0, 0.0, 0.0]),
            Err(Invalid::NotPositive)
        );
        assert_eq!(
            check(&[-1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
            Err(Invalid::NotPositive)
        );
        // Principal minors all fine two by two, but the determinant is negative.
        assert_eq!(
            check(&[1.0, 1.0, 1.0, 0.9, 0.9, -0.9]),
            Err(Invalid::NotPositive)
        );
        assert_eq!(
            check(&[f32::NAN, 1.0, 1.0, 0.0, 0.0, 0.0]),
            Err(Invalid::NotFinite)
        );
    }

    #[test]
    fn projected_area_is_the_integral_of_the_visible_normals() {
        // integral max(0, w.m) D(m) dm = sigma(w), by stratified uniform sphere sampling.
        for s in [tilted(), flakes(Vec3::Z, 0.3), fibre(Vec3::X, 0.4)] {
            let d = Sggx::new(&s);
            for w in [Vec3::Z, Vec3::new(0.8, 0.1, 0.59).normalize(), Vec3::Y] {
                let n = 1000;
                let mut sum = 0.0f64;
                for i in 0..n {
                    for j in 0..n {
                        let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32];
                        let m = uniform_sphere(u);
                        sum += (w.dot(m).max(0.0) * d.d(m)) as f64;
                    }
                }
                let est = sum * 4.0 * std::f64::consts::PI / (n * n) as f64;
                let exact = d.sigma(w) as f64;
                assert!((est - exact).abs() < 5e-3 * exact, "{est} vs {exact}");
            }
        }
    }

    #[test]
    fn phase_function_integrates_to_one_and_is_reciprocal() {
        let d = Sggx::new(&tilted());
        let a = Vec3::new(0.3, 0.4, -0.866).normalize();
        let n = 1000;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32];
                sum += d.phase(a, uniform_sphere(u)) as f64;
            }
        }
        let est = sum * 4.0 * std::f64::consts::PI / (n * n) as f64;
        assert!((est - 1.0).abs() < 5e-3, "{est}");
        // sigma(a) phase(a, b) = sigma(b) phase(b, a).
        let b = Vec3::new(-0.7, 0.1, 0.7).normalize();
        let (x, y) = (d.sigma(a) * d.phase(a, b), d.sigma(b) * d.phase(b, a));
        assert!((x - y).abs() < 1e-5 * x, "{x} vs {y}");
    }

    #[test]
    fn sampling_matches_the_phase_function() {
        // Histogram of sampled directions against the integral of the phase function over
        // each bin, in (cos theta, phi) bins around a tilted propagation direction.
        let d = Sggx::new(&tilted());
        let dir = Vec3::new(-0.2, 0.5, -0.84).normalize();
        let (nt, np) = (8, 8);
        let bin = |w: Vec3| {
            let it = (((w.z + 1.0) / 2.0 * nt as f32) as usize).min(nt - 1);
            let phi = w.y.atan2(w.x).rem_euclid(2.0 * PI);
            let ip = ((phi / (2.0 * PI) * np as f32) as usize).min(np - 1);
            it * np + ip
        };
        let mut rng = Sampler::new(5);
        let ns = 400_000;
        let mut h = vec![0.0f64; nt * np];
        for _ in 0..ns {
            let w = d.sample(dir, rng.next2());
            assert!((w.length() - 1.0).abs() < 1e-4);
            h[bin(w)] += 1.0 / ns as f64;
        }
        let mut e = vec![0.0f64; nt * np];
        let n = 800;
        for i in 0..n {
            for j in 0..n {
                let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32];
                let w = uniform_sphere(u);
                e[bin(w)] += (d.phase(-dir, w) * 4.0 * PI) as f64 / (n * n) as f64;
            }
        }
        for k in 0..nt * np {
            let se = (e[k] / ns as f64).sqrt();
            assert!(
                (h[k] - e[k]).abs() < 5.0 * se + 2e-3 * e[k] + 1e-5,
                "bin {k}: sampled {} vs phase {}",
                h[k],
                e[k]
            );
        }
    }

    #[test]
    fn visible_normals_face_the_viewer() {
        let d = Sggx::new(&tilted());
        let mut rng = Sampler::new(3);
        for _ in 0..10_000 {
            let w = uniform_sphere(rng.next2());
            let m = d.sample_visible(w, rng.next2());
            assert!(w.dot(m) >= -1e-4);
        }
    }
}
