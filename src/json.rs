//! JSON material files (placeholder).
use crate::descriptor::LayeredMaterial;
use crate::status::Error;
pub fn material_from_json(_text: &[u8], _name: Option<&str>) -> Result<LayeredMaterial, Error> { todo!() }
pub fn material_names(_text: &[u8]) -> Result<Vec<String>, Error> { todo!() }
