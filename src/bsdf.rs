//! A material resolved at one shading point, for every query a renderer makes there (C:
//! `LayeredBsdf`, the counterpart of a renderer's per-hit BSDF object). `layered_eval`,
//! `layered_sample` and `layered_pdf` each check the material, call its texture callbacks and
//! resolve the stack again; a path tracer asks all three at every hit, and that repeated work
//! was a sixth of the demo render. Resolving once and querying the resolved stack gives the
//! same numbers (bit for bit, at the same seeds) for a third of that cost.

use glam::Vec3;

use crate::api::{self, direction};
use crate::descriptor::*;
use crate::rng::Sampler;
use crate::stack::{self, Reduce, Stack};
use crate::status::LayeredStatus;

/// The stack at one point and, for a partially covered material, a copy of the material
/// (its variants are resolved from it at query time); a copy of a whole `LayeredMaterial`
/// (15 KB) per hit would cost more than the resolve saves, and the other stacks never read it.
pub struct LayeredBsdf {
    stack: Stack,
    /// The material when `stack.cover` is not single, else whatever was there before.
    covered: Box<LayeredMaterial>,
    resolved: bool,
}

impl Default for LayeredBsdf {
    fn default() -> Self {
        Self::new()
    }
}

impl LayeredBsdf {
    /// Not resolved yet: every query answers `Unresolved` until `resolve` succeeds.
    pub fn new() -> Self {
        Self {
            stack: Stack::new(),
            covered: Box::new(LayeredMaterial::new()),
            resolved: false,
        }
    }

    /// Checks `m` and resolves it at `p` (its textures looked up once). On failure the handle
    /// is left unresolved, so that no query answers from a stale point.
    pub fn resolve(
        &mut self,
        m: &LayeredMaterial,
        p: &LayeredShadingPoint,
    ) -> Result<(), LayeredStatus> {
        self.resolved = false;
        stack::resolve_into(m, p, Reduce::All, &mut |_| {}, &mut self.stack)?;
        if !self.stack.cover.single() {
            *self.covered = *m;
        }
        self.resolved = true;
        Ok(())
    }

    /// Back to unresolved (a resolve that failed before it could start).
    pub fn unresolve(&mut self) {
        self.resolved = false;
    }

    /// The material (for coverage variants) and the resolved stack, or `Unresolved`.
    fn resolved(&self) -> Result<(&LayeredMaterial, &Stack), LayeredStatus> {
        if !self.resolved {
            return Err(LayeredStatus::Unresolved);
        }
        // A stack without partial coverage never reads the material (`api`'s `*_resolved`).
        Ok((&self.covered, &self.stack))
    }

    /// `api::eval` at the resolved point (the same checks, in the same order).
    pub fn eval(
        &self,
        wi: [f32; 3],
        wo: [f32; 3],
        seed: u64,
        samples: u32,
    ) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
        let (wi, wo) = api::eval_arguments(wi, wo, samples)?;
        let (m, stack) = self.resolved()?;
        api::eval_resolved(m, stack, wi, wo, seed, samples)
    }

    /// `api::sample_with` at the resolved point.
    pub fn sample(&self, wi: [f32; 3], rng: Sampler) -> Result<LayeredSample, LayeredStatus> {
        let wi = direction(wi)?;
        let (m, stack) = self.resolved()?;
        api::sample_resolved(m, stack, wi, rng)
    }

    /// `api::pdf` at the resolved point.
    pub fn pdf(&self, wi: [f32; 3], wo: [f32; 3]) -> Result<f32, LayeredStatus> {
        let (wi, wo): (Vec3, Vec3) = (direction(wi)?, direction(wo)?);
        let (m, stack) = self.resolved()?;
        Ok(api::pdf_resolved(m, stack, wi, wo))
    }
}
