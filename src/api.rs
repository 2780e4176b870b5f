//! Safe Rust entry points behind the C ABI.
use crate::descriptor::*;
use crate::status::LayeredStatus;
use crate::Rgb;

pub fn eval(_m: &LayeredMaterial, _p: &LayeredShadingPoint, _wi: [f32; 3], _wo: [f32; 3], _seed: u64, _samples: u32) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    let _ = Rgb::ZERO;
    todo!()
}
pub fn sample(_m: &LayeredMaterial, _p: &LayeredShadingPoint, _wi: [f32; 3], _seed: u64) -> Result<LayeredSample, LayeredStatus> { todo!() }
pub fn pdf(_m: &LayeredMaterial, _p: &LayeredShadingPoint, _wi: [f32; 3], _wo: [f32; 3], _seed: u64) -> Result<f32, LayeredStatus> { todo!() }
