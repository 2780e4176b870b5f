//! Orthonormal frames: the micro-frame of a normal-mapped interface inside the stack frame.

use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// Frame with normal `n` (unit) whose tangent is the stack's x axis projected onto the
    /// plane of `n`, so anisotropic roughness keeps its orientation under a normal map.
    pub fn from_normal(n: Vec3) -> Self {
        let x = Vec3::X - n * n.x;
        let t = if x.length_squared() > 1e-8 {
            x.normalize()
        } else {
            (Vec3::Y - n * n.y).normalize()
        };
        Frame {
            t,
            b: n.cross(t),
            n,
        }
    }

    /// Some orthonormal frame around the unit vector `n`, for isotropic sampling (no
    /// normalisation or branch on the tangent: Duff et al. 2017, "Building an orthonormal
    /// basis, revisited").
    #[inline]
    pub fn around(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    #[inline]
    pub fn from_local(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}
