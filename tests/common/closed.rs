//! Closed forms written for the tests, independently of the library's code: Fresnel terms,
//! anisotropic GGX (distribution, Smith masking, reflection and transmission BSDFs), the
//! Henyey-Greenstein phase function, single scattering in a slab.

use std::f64::consts::PI;

pub type D3 = [f64; 3];

pub fn dot(a: D3, b: D3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn normalize(a: D3) -> D3 {
    let l = dot(a, a).sqrt();
    a.map(|x| x / l)
}
pub fn v(w: [f32; 3]) -> D3 {
    normalize(w.map(|x| x as f64))
}

/// Complex numbers, enough for the conductor Fresnel equations.
#[derive(Clone, Copy, Debug)]
pub struct C(pub f64, pub f64);
impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C(
            (self.0 * o.0 + self.1 * o.1) / d,
            (self.1 * o.0 - self.0 * o.1) / d,
        )
    }
    fn sqrt(self) -> C {
        let r = (self.0 * self.0 + self.1 * self.1).sqrt();
        let re = ((r + self.0) / 2.0).sqrt();
        let im = ((r - self.0) / 2.0).sqrt().copysign(self.1);
        C(re, im)
    }
    fn norm2(self) -> f64 {
        self.0 * self.0 + self.1 * self.1
    }
}

/// Fresnel reflectance for a complex relative IOR `n` (a dielectric: imaginary part 0; total
/// internal reflection comes out as 1).
pub fn fresnel(cos_i: f64, n: C) -> f64 {
    let sin2 = 1.0 - cos_i * cos_i;
    let ci = C(cos_i, 0.0);
    let n2 = n.mul(n);
    let t = n2.sub(C(sin2, 0.0)).sqrt();
    let rs = ci.sub(t).div(ci.add(t));
    let rp = n2.mul(ci).sub(t).div(n2.mul(ci).add(t));
    0.5 * (rs.norm2() + rp.norm2())
}

/// Dielectric Fresnel reflectance, `eta` = far IOR / near IOR.
pub fn fresnel_d(cos_i: f64, eta: f64) -> f64 {
    let s2 = (1.0 - cos_i * cos_i) / (eta * eta);
    if s2 >= 1.0 {
        return 1.0;
    }
    fresnel(cos_i, C(eta, 0.0))
}

/// Anisotropic GGX with roughness `ax` along the tangent (x) and `ay` along the bitangent.
#[derive(Clone, Copy, Debug)]
pub struct Aniso {
    pub ax: f64,
    pub ay: f64,
}

impl Aniso {
    /// D(h) (h in the upper hemisphere): 1 / (pi ax ay (x^2/ax^2 + y^2/ay^2 + z^2)^2).
    pub fn d(&self, h: D3) -> f64 {
        if h[2] <= 0.0 {
            return 0.0;
        }
        let e = h[0] * h[0] / (self.ax * self.ax) + h[1] * h[1] / (self.ay * self.ay) + h[2] * h[2];
        1.0 / (PI * self.ax * self.ay * e * e)
    }
    /// Smith Lambda: the projected roughness along the direction's azimuth.
    pub fn lambda(&self, w: D3) -> f64 {
        let s2 = w[0] * w[0] + w[1] * w[1];
        if s2 == 0.0 {
            return 0.0;
        }
        let a2 = (self.ax * self.ax * w[0] * w[0] + self.ay * self.ay * w[1] * w[1]) / s2;
        let tan2 = s2 / (w[2] * w[2]);
        0.5 * (-1.0 + (1.0 + a2 * tan2).sqrt())
    }
    pub fn g2(&self, a: D3, b: D3) -> f64 {
        1.0 / (1.0 + self.lambda(a) + self.lambda(b))
    }
    /// Reflection BRDF (both directions on the upper side) with Fresnel `fr(cos wi.h)`.
    pub fn reflection(&self, wi: D3, wo: D3, fr: impl Fn(f64) -> f64) -> f64 {
        let h = normalize([wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]]);
        fr(dot(wi, h)) * self.d(h) * self.g2(wi, wo) / (4.0 * wi[2] * wo[2])
    }
    /// Transmission BTDF (Walter et al. 2007) from `wi` above (IOR 1) into `wo` below (IOR
    /// `eta`), radiance convention (eta^2 in the numerator).
    pub fn transmission(&self, wi: D3, wo: D3, eta: f64) -> f64 {
        let mut h = normalize([
            wi[0] + eta * wo[0],
            wi[1] + eta * wo[1],
            wi[2] + eta * wo[2],
        ]);
        if h[2] < 0.0 {
            h = h.map(|x| -x);
        }
        let (ih, oh) = (dot(wi, h), dot(wo, h));
        if ih <= 0.0 || oh >= 0.0 {
            return 0.0;
        }
        let denom = ih + eta * oh;
        eta * eta * (1.0 - fresnel_d(ih, eta)) * self.d(h) * self.g2(wi, wo) * (ih * oh).abs()
            / (wi[2] * wo[2].abs() * denom * denom)
    }
}

/// Henyey-Greenstein density for the cosine between propagation directions.
pub fn hg(cos: f64, g: f64) -> f64 {
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * d * d.sqrt())
}

/// Single scattering of a slab of optical depth `tau` and albedo `a` (HG `g`), no interfaces:
/// the BRDF for light from `wi` (above) to `wo` (above), and the BTDF to `wo` (below).
pub fn slab_single_reflection(wi: D3, wo: D3, tau: f64, a: f64, g: f64) -> f64 {
    let (mi, mo) = (wi[2], wo[2]);
    let p = hg(-dot(wi, wo), g);
    a * p * (1.0 - (-tau * (1.0 / mi + 1.0 / mo)).exp()) / (mi + mo)
}

pub fn slab_single_transmission(wi: D3, wo: D3, tau: f64, a: f64, g: f64) -> f64 {
    let (mi, mo) = (wi[2], wo[2].abs());
    let p = hg(-dot(wi, wo), g);
    if (mi - mo).abs() < 1e-9 {
        return a * p * tau * (-tau / mi).exp() / (mi * mi);
    }
    a * p * ((-tau / mo).exp() - (-tau / mi).exp()) / (mo - mi)
}
