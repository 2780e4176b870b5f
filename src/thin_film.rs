//! Thin-film interference: the Fresnel reflectance of an interface under a film of thickness
//! `d` and IOR `n2` (Airy's formula for one layer between two media), integrated over the
//! visible spectrum into RGB, in the spirit of Belcour and Barla 2017.
//!
//! The film lies on the upper side of its interface, between the medium above (IOR `n1`) and
//! the interface's material (IOR `n3`, complex for a conductor). Its amplitude reflectance is
//! `r = (r12 + r23 z) / (1 + r12 r23 z)` with `z = exp(i delta)`, `delta = 2 pi OPD / lambda`,
//! `OPD = 2 d n2 cos(theta2)`, per polarisation; `R = |r|^2` averaged over s and p. As a
//! function of `delta`, `R = c0 + 2 Re sum_{m >= 1} c_m z^m` with coefficients in closed form
//! (a geometric series), so the spectral integral needs only the colour response to a pure
//! phase, `F_c(x) = int S_c(lambda) exp(2 pi i x / lambda) dlambda`, tabulated once. A film
//! many wavelengths thick has `F_c(m OPD) = 0`, leaving `c0`: the incoherent two-interface
//! reflectance, as it must.
//!
//! **Colour convention.** `S_c` is the linear-sRGB (D65 primaries) combination of the CIE 1931
//! 2-degree colour-matching functions (the multi-lobe analytic fit of Wyman, Sloan and Shirley
//! 2013), under an equal-energy spectrum over 360-830 nm, each channel normalised to integrate
//! to 1, so a spectrally flat reflectance `R` gives RGB `(R, R, R)`. The Fresnel amplitudes are
//! taken as non-dispersive within each channel: a conductor's RGB `eta + i k` is used for the
//! channel it belongs to (as Belcour and Barla do); only the film's phase varies with
//! wavelength. Reflectance is the same from both sides of a lossless film on a dielectric, so
//! light from below is computed from the angle it has above (total internal reflection: 1).

use std::sync::OnceLock;

use crate::Rgb;

/// A film: thickness in nanometres and (real) IOR.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Film {
    pub thickness_nm: f32,
    pub ior: f32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct C(f64, f64);

impl C {
    #[inline]
    fn re(x: f64) -> C {
        C(x, 0.0)
    }
    #[inline]
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    #[inline]
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    #[inline]
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    #[inline]
    fn scale(self, k: f64) -> C {
        C(self.0 * k, self.1 * k)
    }
    #[inline]
    fn conj(self) -> C {
        C(self.0, -self.1)
    }
    #[inline]
    fn norm2(self) -> f64 {
        self.0 * self.0 + self.1 * self.1
    }
    #[inline]
    fn div(self, o: C) -> C {
        let d = o.norm2();
        self.mul(o.conj()).scale(1.0 / d)
    }
    /// Principal square root (non-negative real part).
    fn sqrt(self) -> C {
        let r = self.norm2().sqrt();
        let re = ((r + self.0) * 0.5).max(0.0).sqrt();
        let im = ((r - self.0) * 0.5).max(0.0).sqrt();
        C(re, if self.1 < 0.0 { -im } else { im })
    }
}

/// Cosine of the angle in a medium of IOR `n` for the invariant `s = n1 sin(theta1)`, on the
/// branch that decays into the medium (Im(n cos) >= 0).
fn cos_in(n: C, s: f64) -> C {
    let q = C::re(s).div(n);
    let c = C::re(1.0).sub(q.mul(q)).sqrt();
    if n.mul(c).1 < 0.0 {
        c.scale(-1.0)
    } else {
        c
    }
}

/// Fresnel amplitudes (s, p) from medium i to medium j.
fn amplitudes(ni: C, ci: C, nj: C, cj: C) -> (C, C) {
    let (a, b) = (ni.mul(ci), nj.mul(cj));
    let rs = a.sub(b).div(a.add(b));
    let (c, d) = (nj.mul(ci), ni.mul(cj));
    let rp = c.sub(d).div(c.add(d));
    (rs, rp)
}

const LAMBDA_MIN: f64 = 360.0;
const LAMBDA_MAX: f64 = 830.0;
/// Step of the phase-response table in optical path difference (nm), and its extent: beyond
/// it the response of every channel is below 1e-4.
const DX: f64 = 4.0;
const NX: usize = 6000;

/// The CIE 1931 colour-matching functions (Wyman, Sloan and Shirley 2013, multi-lobe fit).
fn cmf(l: f64) -> [f64; 3] {
    let g = |mu: f64, t1: f64, t2: f64| {
        let t = (l - mu) * if l < mu { t1 } else { t2 };
        (-0.5 * t * t).exp()
    };
    let x = 1.056 * g(599.8, 0.0264, 0.0323) + 0.362 * g(442.0, 0.0624, 0.0374)
        - 0.065 * g(501.1, 0.0490, 0.0382);
    let y = 0.821 * g(568.8, 0.0213, 0.0247) + 0.286 * g(530.9, 0.0613, 0.0322);
    let z = 1.217 * g(437.0, 0.0845, 0.0278) + 0.681 * g(459.0, 0.0385, 0.0725);
    [x, y, z]
}

/// Linear sRGB sensitivities (XYZ -> sRGB, D65 primaries), not yet normalised.
fn srgb_sensitivity(l: f64) -> [f64; 3] {
    let [x, y, z] = cmf(l);
    [
        3.240_454_2 * x - 1.537_138_5 * y - 0.498_531_4 * z,
        -0.969_266 * x + 1.876_010_8 * y + 0.041_556 * z,
        0.055_643_4 * x - 0.204_025_9 * y + 1.057_225_2 * z,
    ]
}

struct Tables {
    /// `F_c(i DX)` per channel, normalised so that `F_c(0) = 1`.
    response: Vec<[C; 3]>,
    /// Wavelength samples and their normalised weights, for films that do not propagate.
    lambdas: Vec<(f64, [f64; 3])>,
}

fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let step = 1.0;
        let n = ((LAMBDA_MAX - LAMBDA_MIN) / step) as usize + 1;
        let samples: Vec<(f64, [f64; 3])> = (0..n)
            .map(|i| {
                let l = LAMBDA_MIN + i as f64 * step;
                (l, srgb_sensitivity(l))
            })
            .collect();
        let mut norm = [0.0; 3];
        for (_, s) in &samples {
            for c in 0..3 {
                norm[c] += s[c];
            }
        }
        let response = (0..NX)
            .map(|i| {
                let x = i as f64 * DX;
                let mut acc = [C::re(0.0); 3];
                for (l, s) in &samples {
                    let (sin, cos) = (2.0 * std::f64::consts::PI * x / l).sin_cos();
                    for c in 0..3 {
                        acc[c] = acc[c].add(C(cos, sin).scale(s[c] / norm[c]));
                    }
                }
                acc
            })
            .collect();
        let lambdas = samples
            .iter()
            .step_by(10)
            .map(|(l, s)| (*l, *s))
            .collect::<Vec<_>>();
        let mut wn = [0.0; 3];
        for (_, s) in &lambdas {
            for c in 0..3 {
                wn[c] += s[c];
            }
        }
        let lambdas = lambdas
            .into_iter()
            .map(|(l, s)| (l, [s[0] / wn[0], s[1] / wn[1], s[2] / wn[2]]))
            .collect();
        Tables { response, lambdas }
    })
}

/// `F_c(x)` by linear interpolation; 0 past the table.
#[inline]
fn response(t: &Tables, c: usize, x: f64) -> C {
    let u = x / DX;
    let i = u as usize;
    if i + 1 >= NX {
        return C::re(0.0);
    }
    let f = u - i as f64;
    t.response[i][c]
        .scale(1.0 - f)
        .add(t.response[i + 1][c].scale(f))
}

/// Airy reflectance of one polarisation at phase factor `z`.
#[inline]
fn airy(r12: C, r23: C, z: C) -> f64 {
    r12.add(r23.mul(z))
        .div(C::re(1.0).add(r12.mul(r23).mul(z)))
        .norm2()
}

/// Spectrally integrated reflectance of one polarisation for channel `c`.
fn polarisation(t: &Tables, c: usize, r12: C, r23: C, opd: f64) -> f64 {
    let (a, b, cc) = (r12, r23, r12.mul(r23));
    let q = 1.0 - cc.norm2();
    if !(q > 1e-9) {
        return airy(r12, r23, C::re(1.0)).min(1.0);
    }
    let d = b.sub(a.mul(cc));
    let mut sum = a.norm2() + d.norm2() / q;
    // c_m = (-C)^(m-1) (D conj(A) + |D|^2 (-C) / (1 - |C|^2)).
    let mut cm = d.mul(a.conj()).add(cc.scale(-d.norm2() / q));
    let neg_c = cc.scale(-1.0);
    for m in 1..=256 {
        let x = m as f64 * opd;
        if x >= DX * (NX - 1) as f64 || cm.norm2() < 1e-14 {
            break;
        }
        sum += 2.0 * cm.mul(response(t, c, x)).0;
        cm = cm.mul(neg_c);
    }
    sum.clamp(0.0, 1.0)
}

/// RGB reflectance of a filmed interface for light in medium 1 at `cos1` (> 0): media
/// `n1` (real), film `film`, substrate `n3[c]` per channel (complex), IORs absolute.
fn reflectance(film: &Film, n1: f64, cos1: f64, n3: [(f64, f64); 3]) -> Rgb {
    let t = tables();
    let s = n1 * (1.0 - cos1 * cos1).max(0.0).sqrt();
    let (n1c, c1) = (C::re(n1), C::re(cos1));
    let n2 = C::re(film.ior as f64);
    let c2 = cos_in(n2, s);
    let d = film.thickness_nm as f64;
    let (r12s, r12p) = amplitudes(n1c, c1, n2, c2);
    let mut out = [0.0f32; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let n3c = C(n3[c].0, n3[c].1);
        let c3 = cos_in(n3c, s);
        let (r23s, r23p) = amplitudes(n2, c2, n3c, c3);
        let r = if c2.1.abs() < 1e-12 {
            let opd = 2.0 * d * film.ior as f64 * c2.0;
            0.5 * (polarisation(t, c, r12s, r23s, opd) + polarisation(t, c, r12p, r23p, opd))
        } else {
            // The film does not propagate (evanescent): no oscillation, sample the spectrum.
            let mut acc = 0.0;
            for (l, w) in &t.lambdas {
                let k = 4.0 * std::f64::consts::PI * d / l;
                // z = exp(i delta), |z| = exp(-Im delta) <= 1 on the decaying branch.
                let delta = n2.mul(c2).scale(k);
                let m = (-delta.1).exp();
                let z = C(m * delta.0.cos(), m * delta.0.sin());
                acc += w[c] * 0.5 * (airy(r12s, r23s, z) + airy(r12p, r23p, z));
            }
            acc.clamp(0.0, 1.0)
        };
        *o = r as f32;
    }
    Rgb::from_array(out)
}

/// Airy reflectance (mean of s and p) at one wavelength `lambda_nm`, for light in medium 1
/// (IOR `n1`) at `cos1`, over the film and a substrate of complex IOR `n3 = (re, im)`: the
/// closed form the RGB integration starts from, for tests and charts.
pub fn reflectance_at(film: &Film, n1: f64, cos1: f64, n3: (f64, f64), lambda_nm: f64) -> f64 {
    let s = n1 * (1.0 - cos1 * cos1).max(0.0).sqrt();
    let (n1c, c1) = (C::re(n1), C::re(cos1));
    let n2 = C::re(film.ior as f64);
    let c2 = cos_in(n2, s);
    let n3c = C(n3.0, n3.1);
    let c3 = cos_in(n3c, s);
    let (r12s, r12p) = amplitudes(n1c, c1, n2, c2);
    let (r23s, r23p) = amplitudes(n2, c2, n3c, c3);
    let delta = n2
        .mul(c2)
        .scale(4.0 * std::f64::consts::PI * film.thickness_nm as f64 / lambda_nm);
    let m = (-delta.1).exp();
    let z = C(m * delta.0.cos(), m * delta.0.sin());
    0.5 * (airy(r12s, r23s, z) + airy(r12p, r23p, z))
}

/// The linear-sRGB sensitivities of the colour convention at `lambda_nm` (not normalised;
/// the RGB integration divides each by its integral over 360-830 nm).
pub fn sensitivity(lambda_nm: f64) -> [f64; 3] {
    srgb_sensitivity(lambda_nm)
}

/// Reflectance of a filmed dielectric interface (film on the side of `eta_above`) for light
/// on the side `above` at `cos_i` (> 0) from the interface normal.
pub fn dielectric(film: &Film, cos_i: f32, above: bool, eta_above: f32, eta_below: f32) -> Rgb {
    let cos_i = cos_i.clamp(0.0, 1.0) as f64;
    let (n1, n3) = (eta_above as f64, eta_below as f64);
    let cos1 = if above {
        cos_i
    } else {
        // The same reflectance as seen from above, at the angle Snell's law gives there.
        let sin1 = n3 / n1 * (1.0 - cos_i * cos_i).max(0.0).sqrt();
        if sin1 >= 1.0 {
            return Rgb::ONE;
        }
        (1.0 - sin1 * sin1).sqrt()
    };
    reflectance(film, n1, cos1, [(n3, 0.0); 3])
}

/// Reflectance of a filmed conductor (complex IOR `eta + i k` relative to `eta_above`).
pub fn conductor(film: &Film, cos_i: f32, eta_above: f32, eta: Rgb, k: Rgb) -> Rgb {
    let n1 = eta_above as f64;
    let n3 = [0, 1, 2].map(|c| (eta[c] as f64 * n1, k[c] as f64 * n1));
    reflectance(film, n1, cos_i.clamp(0.0, 1.0) as f64, n3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fresnel;

    #[test]
    fn responses_are_normalised_and_decay() {
        let t = tables();
        for c in 0..3 {
            let f0 = response(t, c, 0.0);
            assert!((f0.0 - 1.0).abs() < 1e-9 && f0.1.abs() < 1e-9);
            assert!(response(t, c, DX * (NX - 2) as f64).norm2().sqrt() < 1e-3);
        }
    }

    #[test]
    fn zero_thickness_is_the_bare_interface() {
        let film = Film {
            thickness_nm: 0.0,
            ior: 1.8,
        };
        for cos in [1.0f32, 0.7, 0.3, 0.05] {
            let r = dielectric(&film, cos, true, 1.0, 1.5);
            let want = fresnel::dielectric(cos, 1.5);
            assert!(
                (r - Rgb::splat(want)).abs().max_element() < 2e-5,
                "{r} vs {want}"
            );
            let eta = Rgb::new(0.2, 0.92, 1.1);
            let k = Rgb::new(3.91, 2.45, 2.14);
            let r = conductor(&film, cos, 1.0, eta, k);
            let want = fresnel::conductor(cos, eta, k);
            assert!((r - want).abs().max_element() < 2e-5, "{r} vs {want}");
        }
    }
}
