//! Status codes of the C API.

/// Result of every fallible call. `LAYERED_STATUS_OK` is 0.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayeredStatus {
    Ok = 0,
    /// A required pointer argument was NULL.
    NullPointer = 1,
    /// `struct_size` does not match this library's `sizeof(LayeredMaterial)`.
    StructSize = 2,
    /// `num_layers` is 0.
    NoLayers = 3,
    /// `num_layers` exceeds `LAYERED_MAX_LAYERS`.
    TooManyLayers = 4,
    /// A layer's `kind` is not a `LayeredLayerKind`.
    InvalidKind = 5,
    /// A parameter is NaN, infinite or out of its documented range.
    InvalidValue = 6,
    /// The order of layers is not a stack (a medium at the bottom, or nothing that scatters).
    InvalidLayout = 7,
    /// `estimator` is not a `LayeredEstimator`.
    InvalidEstimator = 8,
    /// A feature this version does not support (reserved flags; the bidirectional
    /// estimator's eval of exact smooth interfaces).
    Unsupported = 9,
    /// A direction is NaN, infinite or of zero length.
    InvalidDirection = 10,
    /// A parameter names a texture but the material has no texture callback.
    TextureMissing = 11,
    /// The texture callback returned a NaN or infinite value.
    TextureValue = 12,
    /// The JSON text is not valid JSON.
    JsonSyntax = 13,
    /// The JSON is valid but does not describe a material (unknown key, wrong type, ...).
    JsonSchema = 14,
    /// The named material is not in the JSON document.
    JsonUnknownMaterial = 15,
    /// An output buffer is too small.
    BufferTooSmall = 16,
    /// An argument other than the material is out of range (e.g. samples = 0).
    InvalidArgument = 17,
    /// An internal error was caught at the boundary (a bug: please report it).
    Internal = 18,
    /// A `LayeredBsdf` was queried before `layered_bsdf_resolve` succeeded on it (never
    /// resolved, or its last resolve failed).
    Unresolved = 19,
}

impl LayeredStatus {
    pub(crate) const ALL: [LayeredStatus; 20] = [
        Self::Ok,
        Self::NullPointer,
        Self::StructSize,
        Self::NoLayers,
        Self::TooManyLayers,
        Self::InvalidKind,
        Self::InvalidValue,
        Self::InvalidLayout,
        Self::InvalidEstimator,
        Self::Unsupported,
        Self::InvalidDirection,
        Self::TextureMissing,
        Self::TextureValue,
        Self::JsonSyntax,
        Self::JsonSchema,
        Self::JsonUnknownMaterial,
        Self::BufferTooSmall,
        Self::InvalidArgument,
        Self::Internal,
        Self::Unresolved,
    ];

    /// Static, NUL-terminated description.
    pub fn as_cstr(self) -> &'static std::ffi::CStr {
        match self {
            Self::Ok => c"ok",
            Self::NullPointer => c"a required pointer argument is NULL",
            Self::StructSize => c"struct_size does not match this library's LayeredMaterial",
            Self::NoLayers => c"the material has no layers",
            Self::TooManyLayers => c"num_layers exceeds LAYERED_MAX_LAYERS",
            Self::InvalidKind => c"a layer kind is out of range",
            Self::InvalidValue => c"a parameter is NaN, infinite or out of range",
            Self::InvalidLayout => {
                c"the layers do not form a stack (medium on top or at the bottom)"
            }
            Self::InvalidEstimator => c"the estimator is out of range",
            Self::Unsupported => c"a feature this version does not support",
            Self::InvalidDirection => c"a direction is NaN, infinite or of zero length",
            Self::TextureMissing => c"a parameter names a texture but no texture callback is set",
            Self::TextureValue => c"the texture callback returned a NaN or infinite value",
            Self::JsonSyntax => c"the JSON text is malformed",
            Self::JsonSchema => c"the JSON does not describe a material",
            Self::JsonUnknownMaterial => c"the named material is not in the JSON document",
            Self::BufferTooSmall => c"an output buffer is too small",
            Self::InvalidArgument => c"an argument is out of range",
            Self::Internal => c"internal error caught at the API boundary",
            Self::Unresolved => {
                c"the LayeredBsdf is not resolved (no successful layered_bsdf_resolve)"
            }
        }
    }

    pub fn as_str(self) -> &'static str {
        self.as_cstr().to_str().unwrap_or("?")
    }
}

/// A status with the place it refers to: the layer index (-1: the material) and field name.
#[derive(Clone, Debug, PartialEq)]
pub struct Error {
    pub status: LayeredStatus,
    pub layer: i32,
    pub field: Option<&'static str>,
    pub message: String,
    pub line: u32,
    pub column: u32,
}

impl Error {
    pub fn new(
        status: LayeredStatus,
        layer: i32,
        field: Option<&'static str>,
        message: String,
    ) -> Self {
        Self {
            status,
            layer,
            field,
            message,
            line: 0,
            column: 0,
        }
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line > 0 {
            write!(f, "line {}, column {}: ", self.line, self.column)?;
        }
        if self.layer >= 0 {
            write!(f, "layer {}: ", self.layer)?;
        }
        if let Some(field) = self.field {
            write!(f, "field '{field}': ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for Error {}
