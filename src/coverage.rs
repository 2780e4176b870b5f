//! Coverage per layer: an interface (with the media directly below it, up to the next
//! interface) that covers a fraction `c` of the surface. The BSDF is then the exact mixture
//! `c f(with) + (1 - c) f(without)`; with several such layers, of every combination (a
//! *variant*: which of them are present), weighted by the product of their `c` or `1 - c`.
//!
//! The API evaluates a variant per path (drawn with its weight, which keeps eval and sample
//! unbiased) and gives `pdf` as the deterministic mixture over all variants.

use arrayvec::ArrayVec;

use crate::descriptor::*;
use crate::stack::Lookup;
use crate::status::LayeredStatus;
use crate::validate::UNIT_RANGE;

/// Whether a layer's coverage is textured or strictly between 0 and 1.
pub fn partial(kind: &LayeredLayerKind, l: &LayeredLayer) -> bool {
    matches!(
        kind,
        LayeredLayerKind::Dielectric | LayeredLayerKind::Conductor | LayeredLayerKind::Diffuse
    ) && (l.coverage.texture != LAYERED_NO_TEXTURE
        || (l.coverage.value[0] > 0.0 && l.coverage.value[0] < 1.0))
}

/// The layers that go with interface layer `i` when it is absent: itself and the media
/// directly below it.
fn removes(m: &LayeredMaterial, i: usize) -> u64 {
    let mut mask = 1u64 << i;
    for (j, l) in m.layers[..m.num_layers as usize]
        .iter()
        .enumerate()
        .skip(i + 1)
    {
        if l.kind != LayeredLayerKind::Medium as u32 {
            break;
        }
        mask |= 1 << j;
    }
    mask
}

/// The coverages of a material at one shading point.
#[derive(Clone, Debug, Default)]
pub struct Cover {
    /// Layers always absent (coverage 0).
    pub absent: u64,
    /// The partially covering layers: what each removes and its coverage.
    pub parts: ArrayVec<(u64, f32), LAYERED_MAX_PARTIAL_COVERAGE>,
}

impl Cover {
    /// Resolves the coverages (textures once each). Expects a validated material.
    pub fn new(m: &LayeredMaterial, p: &LayeredShadingPoint) -> Result<Cover, LayeredStatus> {
        let look = Lookup { m, p };
        let mut cover = Cover::default();
        for (i, l) in m.layers[..m.num_layers as usize].iter().enumerate() {
            let kind = LayeredLayerKind::from_u32(l.kind).ok_or(LayeredStatus::InvalidKind)?;
            if !matches!(
                kind,
                LayeredLayerKind::Dielectric
                    | LayeredLayerKind::Conductor
                    | LayeredLayerKind::Diffuse
            ) {
                continue;
            }
            let c = look.scalar(&l.coverage, i, UNIT_RANGE)?;
            if c <= 0.0 {
                cover.absent |= removes(m, i);
            } else if c < 1.0 {
                cover
                    .parts
                    .try_push((removes(m, i), c))
                    .map_err(|_| LayeredStatus::Unsupported)?;
            }
        }
        Ok(cover)
    }

    /// Whether the material is one stack (no partial coverage).
    #[inline]
    pub fn single(&self) -> bool {
        self.parts.is_empty()
    }

    /// Number of variants (bit `k` of a variant: part `k` present).
    #[inline]
    pub fn variants(&self) -> usize {
        1 << self.parts.len()
    }

    /// The layers a variant leaves out, and its weight.
    pub fn variant(&self, v: usize) -> (u64, f64) {
        let mut absent = self.absent;
        let mut w = 1.0f64;
        for (k, &(mask, c)) in self.parts.iter().enumerate() {
            if v & (1 << k) != 0 {
                w *= c as f64;
            } else {
                w *= 1.0 - c as f64;
                absent |= mask;
            }
        }
        (absent, w)
    }

    /// Draws a variant with its weight as probability, from one uniform.
    pub fn pick(&self, mut u: f32) -> usize {
        let mut v = 0;
        for (k, &(_, c)) in self.parts.iter().enumerate() {
            if u < c {
                v |= 1 << k;
                u /= c;
            } else {
                u = (u - c) / (1.0 - c);
            }
            u = u.clamp(0.0, 1.0 - f32::EPSILON);
        }
        v
    }
}
