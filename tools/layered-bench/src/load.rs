//! A material from JSON text, loaded through the C entry point as a host would (the bench's
//! materials, the `case` tool's).

use layered::ffi::layered_material_from_json;
use layered::{LayeredError, LayeredMaterial, LayeredStatus};

/// The material `text` describes, or the loader's message.
pub fn material_from_json(text: &[u8]) -> Result<LayeredMaterial, String> {
    let mut m = LayeredMaterial::new();
    let mut err = LayeredError::default();
    // SAFETY: valid buffer and length, NULL name, valid outputs.
    let st = unsafe {
        layered_material_from_json(
            text.as_ptr().cast(),
            text.len(),
            std::ptr::null(),
            &mut m,
            &mut err,
        )
    };
    if st == LayeredStatus::Ok {
        Ok(m)
    } else {
        Err(err.message_text())
    }
}
