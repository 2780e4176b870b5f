//! liblayered: layered BSDFs (stacks of rough interfaces with participating media between
//! them) evaluated, sampled and given a PDF by a small position-free Monte Carlo simulation per
//! call, after Gamboa, Gruson and Nowrouzezahrai, "An Efficient Transport Estimator for Complex
//! Layered Materials" (EG 2020).
//!
//! Data flows one way: `ffi` (C ABI) -> `api` (or `bsdf`, a stack resolved once for many
//! queries) -> `stack` (resolved layers at one shading point)
//! -> `estimator` -> the BSDF pieces (`microfacet`, `fresnel`, `interface`, `medium`, `sggx`).

// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must be rejected too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod api;
pub mod batch;
pub mod bsdf;
pub mod coverage;
pub mod descriptor;
pub mod estimator;
pub mod exp3;
pub mod ffi;
pub mod frame;
pub mod fresnel;
pub mod interface;
pub mod json;
pub mod medium;
pub mod microfacet;
pub mod microfacet_ms;
pub mod normal_map;
pub mod pool;
pub mod rng;
pub mod sggx;
pub mod stack;
pub mod status;
#[cfg(test)]
mod test_util;
pub mod thin_film;
pub mod validate;

pub use descriptor::*;
pub use status::{Error, LayeredStatus};

/// RGB triples (radiometric quantities) share glam's vector type.
pub type Rgb = glam::Vec3;
