//! The JSON material file of docs/DESIGN.md ("The material file"), shared by the CLI, C hosts
//! (`layered_material_from_json`) and the tests.
//!
//! One material:
//!
//! ```json
//! {
//!   "exterior_ior": 1.0,
//!   "estimator": "unidirectional",
//!   "layers": [
//!     {"interface": "dielectric", "ior": 1.5, "alpha": [0.05, 0.05], "normal_map": 3},
//!     {"medium": {"thickness": 1.0, "sigma_t": [1, 1, 1], "albedo": [0.5, 0.7, 0.95], "g": 0.5}},
//!     {"interface": "conductor", "eta": [0.2, 0.92, 1.1], "k": [3.91, 2.45, 2.14], "alpha": 0.05}
//!   ]
//! }
//! ```
//!
//! A library of named materials (read with a name). Its `"textures"` array lists the host's
//! image paths, texture id N naming entry N (from 1); the library hands the list to the host
//! (`texture_list`, `layered_json_textures`) and never opens the images:
//!
//! ```json
//! {"textures": [...], "materials": {"gold": {material}, "paint": {material}}}
//! ```
//!
//! Layers, top first:
//!
//! | layer | required keys | optional keys |
//! |---|---|---|
//! | `{"interface": "dielectric", ...}` | `ior` (scalar), `alpha` | `normal_map`, `multiple_scattering` (bool), `coverage` (scalar), `thin_film` |
//! | `{"interface": "conductor", ...}` | `eta` (RGB), `k` (RGB), `alpha` | `normal_map`, `multiple_scattering` (bool), `coverage` (scalar), `thin_film` |
//! | `{"interface": "diffuse", ...}` | `albedo` (RGB) | `normal_map`, `coverage` (scalar) |
//! | `{"interface": "null"}` | | |
//! | `{"medium": {...}}` | `thickness` (scalar), `sigma_t` (RGB), `albedo` (RGB) | `g` (scalar, default 0) or `sggx` |
//!
//! A medium's phase function is Henyey-Greenstein with `g`, or, with `"sggx"`, SGGX specular
//! microflakes (`LAYERED_PHASE_SGGX`, extinction `sigma_t sqrt(w^T S w)` along `w`, S divided
//! by its largest eigenvalue) with S in the local frame (z = normal, x = tangent), given as
//! one of:
//!
//! | `"sggx"` | S |
//! |---|---|
//! | `{"S": [Sxx, Syy, Szz, Sxy, Sxz, Syz]}` | as given |
//! | `{"diag": RGB, "offdiag": RGB}` | (Sxx, Syy, Szz), (Sxy, Sxz, Syz); each may be `{"texture": N}` |
//! | `{"fibre": [x, y, z], "roughness": r}` | fibres along the direction: `r^2 t t^T + (I - t t^T)` |
//! | `{"flakes": [x, y, z], "roughness": r}` | flakes around the normal: `n n^T + r^2 (I - n n^T)` |
//!
//! with `r` in (0, 1] (1 is isotropic; below 0.01 acts as 0.01) and the direction any non-zero
//! vector.
//!
//! `thin_film` is `{"thickness_nm": d, "ior": n}` (both required scalars, either may be a
//! texture): a film of thickness `d` nanometres on the upper side of the interface.
//!
//! Material keys: `layers` (required), `exterior_ior` (default 1.0), `estimator` (default
//! `"unidirectional"`; or `"bidirectional"`, `"random_walk"`, `"approximate"`), `two_sided`
//! (default false: `LAYERED_FLAG_TWO_SIDED`). A scalar is a number; an RGB value is a number
//! (grey) or `[r, g, b]`; `alpha` is a number (isotropic) or `[alpha_u, alpha_v]`. Any scalar or
//! RGB parameter (and each element of `alpha`) may instead be `{"texture": N}`, an integer
//! texture id `N >= 1` (the id the material's texture callback receives; 0 is reserved for "no
//! texture"); `normal_map` is a texture id (`3` or `{"texture": 3}`).
//!
//! Strictness: an unknown key anywhere (a typo), a value of the wrong type, a missing required
//! key, a number that does not fit a finite `f32` are errors; so is everything
//! `validate::validate` rejects. Errors carry the layer index, the field and the 1-based line
//! and column (in bytes) of the offending text.

use std::ffi::c_void;

use serde_json::{Map, Value};

use crate::descriptor::*;
use crate::status::{Error, LayeredStatus};

/// Estimator names accepted by `"estimator"`.
const ESTIMATORS: &[(&str, LayeredEstimator)] = &[
    ("unidirectional", LayeredEstimator::Unidirectional),
    ("bidirectional", LayeredEstimator::Bidirectional),
    ("approximate", LayeredEstimator::Approximate),
    ("random_walk", LayeredEstimator::RandomWalk),
];

/// Interface kinds accepted by `"interface"`.
const INTERFACES: &[(&str, LayeredLayerKind)] = &[
    ("dielectric", LayeredLayerKind::Dielectric),
    ("conductor", LayeredLayerKind::Conductor),
    ("diffuse", LayeredLayerKind::Diffuse),
    ("null", LayeredLayerKind::Null),
];

const MATERIAL_KEYS: &[&str] = &["exterior_ior", "estimator", "two_sided", "layers"];
const LIBRARY_KEYS: &[&str] = &["textures", "materials"];
const FILM_KEYS: &[&str] = &["thickness_nm", "ior"];
const MEDIUM_KEYS: &[&str] = &["thickness", "sigma_t", "albedo", "g", "sggx"];
/// Keys of a medium's `"sggx"` object; one of its forms: `S`, `diag` + `offdiag`, `fibre` +
/// `roughness`, `flakes` + `roughness`.
const SGGX_KEYS: &[&str] = &["S", "diag", "offdiag", "fibre", "flakes", "roughness"];

/// Keys of an interface layer object of the given kind (besides `"interface"`).
fn interface_keys(kind: LayeredLayerKind) -> &'static [&'static str] {
    match kind {
        LayeredLayerKind::Dielectric => &[
            "interface",
            "ior",
            "alpha",
            "normal_map",
            "multiple_scattering",
            "coverage",
            "thin_film",
        ],
        LayeredLayerKind::Conductor => &[
            "interface",
            "eta",
            "k",
            "alpha",
            "normal_map",
            "multiple_scattering",
            "coverage",
            "thin_film",
        ],
        LayeredLayerKind::Diffuse => &["interface", "albedo", "normal_map", "coverage"],
        LayeredLayerKind::Null | LayeredLayerKind::Medium => &["interface"],
    }
}

/// Parses one material. With `name == None` the document is a material; with `Some(n)` it is a
/// library `{"textures": [...], "materials": {...}}` and `materials[n]` is read
/// (`LayeredStatus::JsonUnknownMaterial` when absent).
///
/// The result is validated with `validate::validate`, with one exception: the loader leaves
/// `texture_fn` (and `texture_user`) NULL, since only the host knows its textures. To check
/// everything else, a copy with a placeholder callback is validated and the original, with
/// `texture_fn == NULL`, is returned; a host whose material names textures must set
/// `texture_fn` before shading (eval/sample/pdf fail with `LAYERED_STATUS_TEXTURE_MISSING`
/// until it does).
pub fn material_from_json(text: &[u8], name: Option<&str>) -> Result<LayeredMaterial, Error> {
    let doc = parse(text)?;
    let l = Loader { text };
    match name {
        None => {
            if let Value::Object(top) = &doc {
                if top.contains_key("materials") && !top.contains_key("layers") {
                    let names: Vec<&str> =
                        materials_of(&l, &doc)?.keys().map(String::as_str).collect();
                    return Err(l.err(
                        LayeredStatus::JsonSchema,
                        -1,
                        Some("materials"),
                        &[],
                        false,
                        format!(
                            "this document is a library of named materials ({}); pass a material name",
                            name_list(&names)
                        ),
                    ));
                }
            }
            l.material(&doc, &[])
        }
        Some(n) => {
            let materials = materials_of(&l, &doc)?;
            match materials.get(n) {
                Some(m) => l.material(m, &[Seg::Key("materials".into()), Seg::Key(n.into())]),
                None => {
                    let names: Vec<&str> = materials.keys().map(String::as_str).collect();
                    Err(l.err(
                        LayeredStatus::JsonUnknownMaterial,
                        -1,
                        Some("materials"),
                        &[Seg::Key("materials".into())],
                        false,
                        format!(
                            "no material named \"{n}\" (the document has {})",
                            name_list(&names)
                        ),
                    ))
                }
            }
        }
    }
}

/// The names of the materials of a library document `{"materials": {...}}`, in the (sorted)
/// order of the keys. The materials themselves are not parsed.
pub fn material_names(text: &[u8]) -> Result<Vec<String>, Error> {
    let doc = parse(text)?;
    let l = Loader { text };
    Ok(materials_of(&l, &doc)?.keys().cloned().collect())
}

/// The `"textures"` array of a library document `{"textures": [...], "materials": {...}}`: the
/// image paths in file order (texture id N is entry N - 1), empty when the key is absent. The
/// document's top level is checked as for `material_names` (the materials are not parsed);
/// each entry must be a string without a NUL character (the list goes to C as C strings).
pub fn texture_list(text: &[u8]) -> Result<Vec<String>, Error> {
    let doc = parse(text)?;
    let l = Loader { text };
    let top = library_of(&l, &doc)?;
    let Some(list) = top.get("textures") else {
        return Ok(Vec::new());
    };
    let at = |i: usize| [Seg::Key("textures".into()), Seg::Index(i)];
    let schema = |path: &[Seg], message: String| {
        l.err(
            LayeredStatus::JsonSchema,
            -1,
            Some("textures"),
            path,
            false,
            message,
        )
    };
    let Value::Array(list) = list else {
        return Err(schema(
            &[Seg::Key("textures".into())],
            format!(
                "\"textures\" must be an array of image paths, found {}",
                type_name(list)
            ),
        ));
    };
    list.iter()
        .enumerate()
        .map(|(i, v)| match v {
            Value::String(p) if p.contains('\0') => Err(schema(
                &at(i),
                format!("\"textures\"[{i}] contains a NUL character (not a C string)"),
            )),
            Value::String(p) => Ok(p.clone()),
            _ => Err(schema(
                &at(i),
                format!(
                    "\"textures\"[{i}] must be a string (an image path), found {}",
                    type_name(v)
                ),
            )),
        })
        .collect()
}

fn name_list(names: &[&str]) -> String {
    if names.is_empty() {
        return "no materials".into();
    }
    let mut s = String::new();
    for (i, n) in names.iter().take(6).enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push('"');
        s.push_str(n);
        s.push('"');
    }
    if names.len() > 6 {
        s.push_str(&format!(" and {} more", names.len() - 6));
    }
    s
}

fn parse(text: &[u8]) -> Result<Value, Error> {
    let doc = serde_json::from_slice::<Value>(text).map_err(|e| {
        let mut msg = e.to_string();
        // serde_json appends " at line L column C"; the Error carries them separately.
        if let Some(at) = msg.rfind(" at line ") {
            msg.truncate(at);
        }
        let mut err = Error::new(LayeredStatus::JsonSyntax, -1, None, msg);
        err.line = e.line() as u32;
        err.column = e.column() as u32;
        err
    })?;
    // serde_json keeps the last of two equal keys; a file that says two things is refused,
    // as an unknown key is.
    if let Some(d) = first_duplicate(text) {
        let (fl, fc) = line_column(text, d.first);
        let layer = d
            .path
            .windows(2)
            .rev()
            .find_map(|w| match w {
                [Seg::Key(k), Seg::Index(i)] if k == "layers" => Some(*i as i32),
                _ => None,
            })
            .unwrap_or(-1);
        let mut e = Error::new(
            LayeredStatus::JsonSchema,
            layer,
            known_key(&d.key),
            format!(
                "duplicate key \"{}\" (first at line {fl}, column {fc}): each key may appear once",
                d.key
            ),
        );
        (e.line, e.column) = line_column(text, d.at);
        return Err(e);
    }
    Ok(doc)
}

/// The key as a static string when it is one the file format knows (for `Error::field`).
fn known_key(key: &str) -> Option<&'static str> {
    const OTHERS: &[&str] = &[
        "interface",
        "medium",
        "ior",
        "eta",
        "k",
        "alpha",
        "normal_map",
        "texture",
        "S",
        "diag",
        "offdiag",
        "fibre",
        "flakes",
        "roughness",
    ];
    [MATERIAL_KEYS, LIBRARY_KEYS, MEDIUM_KEYS, OTHERS]
        .iter()
        .flat_map(|keys| keys.iter())
        .find(|k| **k == key)
        .copied()
}

/// The top level of a library document: an object with only the library's keys.
fn library_of<'v>(l: &Loader, doc: &'v Value) -> Result<&'v Map<String, Value>, Error> {
    let Value::Object(top) = doc else {
        return Err(l.err(
            LayeredStatus::JsonSchema,
            -1,
            None,
            &[],
            false,
            format!(
                "expected an object {{\"materials\": {{...}}}}, found {}",
                type_name(doc)
            ),
        ));
    };
    l.check_keys(top, LIBRARY_KEYS, -1, &[], "the document")?;
    Ok(top)
}

/// The `materials` object of a library document, after checking its top-level keys.
fn materials_of<'v>(l: &Loader, doc: &'v Value) -> Result<&'v Map<String, Value>, Error> {
    match library_of(l, doc)?.get("materials") {
        Some(Value::Object(m)) => Ok(m),
        Some(v) => Err(l.err(
            LayeredStatus::JsonSchema,
            -1,
            Some("materials"),
            &[Seg::Key("materials".into())],
            false,
            format!(
                "\"materials\" must be an object of named materials, found {}",
                type_name(v)
            ),
        )),
        None => Err(l.err(
            LayeredStatus::JsonSchema,
            -1,
            Some("materials"),
            &[],
            false,
            "the document has no \"materials\" object".into(),
        )),
    }
}

/// Renames a validation error's C field (and its message) to the key the file uses: a file
/// has `layers`, `alpha`, `interface`/`medium` and `two_sided`, not `num_layers`, `alpha_u`,
/// `kind` and `flags`.
fn in_file_words(e: &mut Error, layers: &[Value]) {
    let layer = usize::try_from(e.layer).ok().and_then(|i| layers.get(i));
    e.field = match e.field {
        Some("num_layers") => {
            if e.status == LayeredStatus::NoLayers {
                e.message = "\"layers\" is empty: a material needs at least one layer".into();
            }
            Some("layers")
        }
        Some("alpha_u" | "alpha_v") => Some("alpha"),
        Some("flags") => Some("two_sided"),
        Some("sggx_diag" | "sggx_offdiag" | "phase") => Some("sggx"),
        Some("kind") => match layer {
            Some(Value::Object(o)) if o.contains_key("medium") => Some("medium"),
            _ => Some("interface"),
        },
        f => f,
    };
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// One step of a path into the document, used to find the line and column of an error.
#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

fn join(base: &[Seg], rest: &[Seg]) -> Vec<Seg> {
    base.iter().chain(rest).cloned().collect()
}

/// How a parameter may be written.
#[derive(Clone, Copy, PartialEq)]
enum Shape {
    Scalar,
    Rgb,
}

struct Loader<'t> {
    text: &'t [u8],
}

impl Loader<'_> {
    /// An error located at `path` (its key when `at_key`, else its value).
    fn err(
        &self,
        status: LayeredStatus,
        layer: i32,
        field: Option<&'static str>,
        path: &[Seg],
        at_key: bool,
        message: String,
    ) -> Error {
        let mut e = Error::new(status, layer, field, message);
        if let Some(at) = locate(self.text, path, at_key) {
            let (line, column) = line_column(self.text, at);
            e.line = line;
            e.column = column;
        }
        e
    }

    fn check_keys(
        &self,
        obj: &Map<String, Value>,
        allowed: &[&str],
        layer: i32,
        path: &[Seg],
        what: &str,
    ) -> Result<(), Error> {
        for key in obj.keys() {
            if !allowed.contains(&key.as_str()) {
                let hint = match suggest(key, allowed) {
                    Some(s) => format!("did you mean \"{s}\"? "),
                    None => String::new(),
                };
                return Err(self.err(
                    LayeredStatus::JsonSchema,
                    layer,
                    None,
                    &join(path, &[Seg::Key(key.clone())]),
                    true,
                    format!(
                        "unknown key \"{key}\" in {what} ({hint}allowed: {})",
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    fn material(&self, v: &Value, base: &[Seg]) -> Result<LayeredMaterial, Error> {
        use LayeredStatus as S;
        let Value::Object(obj) = v else {
            return Err(self.err(
                S::JsonSchema,
                -1,
                None,
                base,
                false,
                format!("a material must be an object, found {}", type_name(v)),
            ));
        };
        self.check_keys(obj, MATERIAL_KEYS, -1, base, "a material")?;
        let mut m = LayeredMaterial::new();
        if let Some(x) = obj.get("exterior_ior") {
            let path = join(base, &[Seg::Key("exterior_ior".into())]);
            m.exterior_ior = self.number(x, -1, "exterior_ior", &path)?;
        }
        if let Some(x) = obj.get("estimator") {
            let path = join(base, &[Seg::Key("estimator".into())]);
            let Value::String(s) = x else {
                return Err(self.err(
                    S::JsonSchema,
                    -1,
                    Some("estimator"),
                    &path,
                    false,
                    format!("\"estimator\" must be a string, found {}", type_name(x)),
                ));
            };
            let Some(&(_, e)) = ESTIMATORS.iter().find(|(n, _)| n == s) else {
                let known: Vec<&str> = ESTIMATORS.iter().map(|(n, _)| *n).collect();
                return Err(self.err(
                    S::InvalidEstimator,
                    -1,
                    Some("estimator"),
                    &path,
                    false,
                    format!("unknown estimator \"{s}\" (known: {})", known.join(", ")),
                ));
            };
            m.estimator = e as u32;
        }
        if let Some(x) = obj.get("two_sided") {
            let path = join(base, &[Seg::Key("two_sided".into())]);
            let Value::Bool(b) = x else {
                return Err(self.err(
                    S::JsonSchema,
                    -1,
                    Some("two_sided"),
                    &path,
                    false,
                    format!(
                        "\"two_sided\" must be true or false, found {}",
                        type_name(x)
                    ),
                ));
            };
            if *b {
                m.flags |= crate::descriptor::LAYERED_FLAG_TWO_SIDED;
            }
        }
        let layers_path = join(base, &[Seg::Key("layers".into())]);
        let layers = match obj.get("layers") {
            Some(Value::Array(a)) => a,
            Some(x) => {
                return Err(self.err(
                    S::JsonSchema,
                    -1,
                    Some("layers"),
                    &layers_path,
                    false,
                    format!("\"layers\" must be an array, found {}", type_name(x)),
                ))
            }
            None => {
                return Err(self.err(
                    S::JsonSchema,
                    -1,
                    Some("layers"),
                    base,
                    false,
                    "missing required key \"layers\"".into(),
                ))
            }
        };
        if layers.len() > LAYERED_MAX_LAYERS {
            return Err(self.err(
                S::TooManyLayers,
                -1,
                Some("layers"),
                &layers_path,
                false,
                format!(
                    "{} layers but at most {LAYERED_MAX_LAYERS} are supported",
                    layers.len()
                ),
            ));
        }
        for (i, lv) in layers.iter().enumerate() {
            let path = join(&layers_path, &[Seg::Index(i)]);
            let layer = self.layer(lv, i as i32, &path)?;
            m.push(layer);
        }

        // Validate everything; texture ids need a callback, which the host sets later.
        let mut check = m;
        if check.texture_fn.is_none() {
            check.texture_fn = Some(placeholder_texture);
        }
        if let Err(mut e) = crate::validate::validate(&check) {
            let path = self.validation_path(&e, &m, layers, &layers_path, base);
            if let Some(at) = locate(self.text, &path, false) {
                (e.line, e.column) = line_column(self.text, at);
            }
            in_file_words(&mut e, layers);
            return Err(e);
        }
        Ok(m)
    }

    /// Where in the document a validation error points.
    fn validation_path(
        &self,
        e: &Error,
        m: &LayeredMaterial,
        layers: &[Value],
        layers_path: &[Seg],
        base: &[Seg],
    ) -> Vec<Seg> {
        let field = e.field.unwrap_or("");
        if e.layer < 0 {
            let key = match field {
                "exterior_ior" | "estimator" => field,
                _ => "layers",
            };
            return join(base, &[Seg::Key(key.into())]);
        }
        let i = e.layer as usize;
        let mut path = join(layers_path, &[Seg::Index(i)]);
        let Some(Value::Object(obj)) = layers.get(i) else {
            return path;
        };
        let kind = m
            .layers
            .get(i)
            .and_then(|l| LayeredLayerKind::from_u32(l.kind));
        // For an RGB array, point at the first channel out of range.
        let channel = |v: Option<&Value>, path: &mut Vec<Seg>| {
            let (Some(Value::Array(a)), Some(kind)) = (v, kind) else {
                return;
            };
            let Some(range) = crate::validate::fields_of(kind)
                .iter()
                .find(|f| f.name == field)
                .map(|f| f.range)
            else {
                return;
            };
            let bad = a
                .iter()
                .position(|x| !x.as_f64().is_some_and(|x| range.contains(x as f32)));
            if let Some(c) = bad {
                path.push(Seg::Index(c));
            }
        };
        if let Some(Value::Object(med)) = obj.get("medium") {
            if let (true, Some(Value::Object(sggx))) = (field.starts_with("sggx_"), med.get("sggx"))
            {
                path.push(Seg::Key("medium".into()));
                path.push(Seg::Key("sggx".into()));
                let key = if field == "sggx_diag" {
                    "diag"
                } else {
                    "offdiag"
                };
                if sggx.contains_key(key) {
                    path.push(Seg::Key(key.into()));
                    channel(sggx.get(key), &mut path);
                }
                return path;
            }
            if MEDIUM_KEYS.contains(&field) {
                path.push(Seg::Key("medium".into()));
                path.push(Seg::Key(field.into()));
                channel(med.get(field), &mut path);
            }
            return path;
        }
        match field {
            "alpha_u" | "alpha_v" => {
                path.push(Seg::Key("alpha".into()));
                if let Some(Value::Array(_)) = obj.get("alpha") {
                    path.push(Seg::Index(usize::from(field == "alpha_v")));
                }
            }
            "kind" => path.push(Seg::Key("interface".into())),
            "film_thickness" | "film_ior" if obj.contains_key("thin_film") => {
                path.push(Seg::Key("thin_film".into()));
                let key = if field == "film_ior" {
                    "ior"
                } else {
                    "thickness_nm"
                };
                path.push(Seg::Key(key.into()));
            }
            f if obj.contains_key(f) => {
                path.push(Seg::Key(f.into()));
                channel(obj.get(f), &mut path);
            }
            _ => {}
        }
        path
    }

    fn layer(&self, v: &Value, li: i32, path: &[Seg]) -> Result<LayeredLayer, Error> {
        use LayeredStatus as S;
        let Value::Object(obj) = v else {
            return Err(self.err(
                S::JsonSchema,
                li,
                None,
                path,
                false,
                format!(
                    "a layer must be an object {{\"interface\": ...}} or {{\"medium\": {{...}}}}, found {}",
                    type_name(v)
                ),
            ));
        };
        match (obj.get("interface"), obj.get("medium")) {
            (Some(_), Some(_)) => Err(self.err(
                S::JsonSchema,
                li,
                Some("medium"),
                &join(path, &[Seg::Key("medium".into())]),
                true,
                "a layer is either an \"interface\" or a \"medium\", not both".into(),
            )),
            (None, None) => Err(self.err(
                S::JsonSchema,
                li,
                None,
                path,
                false,
                "a layer needs an \"interface\" or a \"medium\" key".into(),
            )),
            (None, Some(med)) => {
                self.check_keys(obj, &["medium"], li, path, "a medium layer")?;
                self.medium(med, li, &join(path, &[Seg::Key("medium".into())]))
            }
            (Some(kind), None) => self.interface(obj, kind, li, path),
        }
    }

    fn medium(&self, v: &Value, li: i32, path: &[Seg]) -> Result<LayeredLayer, Error> {
        let Value::Object(obj) = v else {
            return Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some("medium"),
                path,
                false,
                format!(
                    "\"medium\" must be an object {{\"thickness\", \"sigma_t\", \"albedo\", \"g\"}}, found {}",
                    type_name(v)
                ),
            ));
        };
        self.check_keys(obj, MEDIUM_KEYS, li, path, "a medium")?;
        let mut layer = LayeredLayer {
            kind: LayeredLayerKind::Medium as u32,
            ..LayeredLayer::default_layer()
        };
        layer.thickness = self.required(obj, "thickness", Shape::Scalar, li, path, "a medium")?;
        layer.sigma_t = self.required(obj, "sigma_t", Shape::Rgb, li, path, "a medium")?;
        layer.albedo = self.required(obj, "albedo", Shape::Rgb, li, path, "a medium")?;
        layer.g = match obj.get("g") {
            Some(x) => self.param(
                x,
                Shape::Scalar,
                li,
                "g",
                &join(path, &[Seg::Key("g".into())]),
            )?,
            None => LayeredParam::constant(0.0),
        };
        if let Some(x) = obj.get("sggx") {
            let spath = join(path, &[Seg::Key("sggx".into())]);
            if obj.contains_key("g") {
                return Err(self.err(
                    LayeredStatus::JsonSchema,
                    li,
                    Some("sggx"),
                    &spath,
                    true,
                    "a medium has either \"g\" (Henyey-Greenstein) or \"sggx\" (microflakes), not both"
                        .into(),
                ));
            }
            layer.phase = LayeredPhase::Sggx as u32;
            (layer.sggx_diag, layer.sggx_offdiag) = self.sggx(x, li, &spath)?;
        }
        Ok(layer)
    }

    /// The SGGX matrix of a medium's `"sggx"` object, as (diagonal, off-diagonal).
    fn sggx(
        &self,
        v: &Value,
        li: i32,
        path: &[Seg],
    ) -> Result<(LayeredParam, LayeredParam), Error> {
        use LayeredStatus as S;
        let forms = "{\"S\": [Sxx, Syy, Szz, Sxy, Sxz, Syz]}, {\"diag\": ..., \"offdiag\": ...}, {\"fibre\": [x, y, z], \"roughness\": r} or {\"flakes\": [x, y, z], \"roughness\": r}";
        let bad =
            |at: &[Seg], msg: String| self.err(S::JsonSchema, li, Some("sggx"), at, false, msg);
        let Value::Object(obj) = v else {
            return Err(bad(
                path,
                format!("\"sggx\" must be one of {forms}, found {}", type_name(v)),
            ));
        };
        self.check_keys(obj, SGGX_KEYS, li, path, "\"sggx\"")?;
        let has = |k: &str| obj.contains_key(k);
        let n_forms = [
            has("S"),
            has("diag") || has("offdiag"),
            has("fibre"),
            has("flakes"),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if n_forms != 1 {
            return Err(bad(
                path,
                format!("\"sggx\" must be exactly one of {forms}"),
            ));
        }
        let numbers = |key: &str, n: usize| -> Result<Vec<f32>, Error> {
            let at = join(path, &[Seg::Key(key.into())]);
            match obj.get(key) {
                Some(Value::Array(a)) if a.len() == n => a
                    .iter()
                    .enumerate()
                    .map(|(i, x)| self.number(x, li, "sggx", &join(&at, &[Seg::Index(i)])))
                    .collect(),
                Some(x) => Err(bad(
                    &at,
                    format!(
                        "\"{key}\" must be an array of {n} numbers, found {}",
                        match x {
                            Value::Array(a) => format!("an array of {}", a.len()),
                            _ => type_name(x).to_string(),
                        }
                    ),
                )),
                None => Err(bad(
                    path,
                    format!("missing required key \"{key}\" in \"sggx\""),
                )),
            }
        };
        if has("roughness") && !(has("fibre") || has("flakes")) {
            return Err(bad(
                &join(path, &[Seg::Key("roughness".into())]),
                "\"roughness\" belongs to the \"fibre\" and \"flakes\" forms".into(),
            ));
        }
        let entries = if has("S") {
            let s = numbers("S", 6)?;
            [s[0], s[1], s[2], s[3], s[4], s[5]]
        } else if has("diag") || has("offdiag") {
            let d = self.required(obj, "diag", Shape::Rgb, li, path, "\"sggx\"")?;
            let o = self.required(obj, "offdiag", Shape::Rgb, li, path, "\"sggx\"")?;
            return Ok((d, o));
        } else {
            let key = if has("fibre") { "fibre" } else { "flakes" };
            let d = numbers(key, 3)?;
            let d = glam::Vec3::new(d[0], d[1], d[2]);
            let dpath = join(path, &[Seg::Key(key.into())]);
            let len = d.length();
            if !(len > 0.0) || !len.is_finite() {
                return Err(self.err(
                    S::InvalidValue,
                    li,
                    Some("sggx"),
                    &dpath,
                    false,
                    format!("the \"{key}\" direction must be a non-zero vector, found {d}"),
                ));
            }
            let rpath = join(path, &[Seg::Key("roughness".into())]);
            let r = match obj.get("roughness") {
                Some(x) => self.number(x, li, "sggx", &rpath)?,
                None => {
                    return Err(bad(
                        path,
                        format!("missing required key \"roughness\" in \"sggx\" (with \"{key}\")"),
                    ))
                }
            };
            if !(r > 0.0 && r <= 1.0) {
                return Err(self.err(
                    S::InvalidValue,
                    li,
                    Some("sggx"),
                    &rpath,
                    false,
                    format!("\"roughness\" {r} is not in (0, 1]"),
                ));
            }
            if key == "fibre" {
                crate::sggx::fibre(d / len, r)
            } else {
                crate::sggx::flakes(d / len, r)
            }
        };
        Ok((
            LayeredParam::rgb([entries[0], entries[1], entries[2]]),
            LayeredParam::rgb([entries[3], entries[4], entries[5]]),
        ))
    }

    fn interface(
        &self,
        obj: &Map<String, Value>,
        kind: &Value,
        li: i32,
        path: &[Seg],
    ) -> Result<LayeredLayer, Error> {
        let kind_path = join(path, &[Seg::Key("interface".into())]);
        let names: Vec<&str> = INTERFACES.iter().map(|(n, _)| *n).collect();
        let Value::String(s) = kind else {
            return Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some("interface"),
                &kind_path,
                false,
                format!(
                    "\"interface\" must be a string ({}), found {}",
                    names.join(", "),
                    type_name(kind)
                ),
            ));
        };
        let Some(&(_, k)) = INTERFACES.iter().find(|(n, _)| n == s) else {
            let hint = match suggest(s, &names) {
                Some(h) => format!("did you mean \"{h}\"? "),
                None => String::new(),
            };
            return Err(self.err(
                LayeredStatus::InvalidKind,
                li,
                Some("interface"),
                &kind_path,
                false,
                format!(
                    "unknown interface kind \"{s}\" ({hint}known: {})",
                    names.join(", ")
                ),
            ));
        };
        let what = format!("a {s} interface");
        self.check_keys(obj, interface_keys(k), li, path, &what)?;
        let mut layer = LayeredLayer {
            kind: k as u32,
            ..LayeredLayer::default_layer()
        };
        match k {
            LayeredLayerKind::Dielectric => {
                layer.ior = self.required(obj, "ior", Shape::Scalar, li, path, &what)?;
                (layer.alpha_u, layer.alpha_v) = self.alpha(obj, li, path, &what)?;
            }
            LayeredLayerKind::Conductor => {
                layer.eta = self.required(obj, "eta", Shape::Rgb, li, path, &what)?;
                layer.k = self.required(obj, "k", Shape::Rgb, li, path, &what)?;
                (layer.alpha_u, layer.alpha_v) = self.alpha(obj, li, path, &what)?;
            }
            LayeredLayerKind::Diffuse => {
                layer.albedo = self.required(obj, "albedo", Shape::Rgb, li, path, &what)?;
            }
            LayeredLayerKind::Null | LayeredLayerKind::Medium => {}
        }
        if let Some(x) = obj.get("thin_film") {
            let fpath = join(path, &[Seg::Key("thin_film".into())]);
            let Value::Object(film) = x else {
                return Err(self.err(
                    LayeredStatus::JsonSchema,
                    li,
                    Some("thin_film"),
                    &fpath,
                    false,
                    format!(
                        "\"thin_film\" must be an object {{\"thickness_nm\", \"ior\"}}, found {}",
                        type_name(x)
                    ),
                ));
            };
            self.check_keys(film, FILM_KEYS, li, &fpath, "a thin film")?;
            layer.film_thickness = self.required(
                film,
                "thickness_nm",
                Shape::Scalar,
                li,
                &fpath,
                "a thin film",
            )?;
            layer.film_ior =
                self.required(film, "ior", Shape::Scalar, li, &fpath, "a thin film")?;
        }
        if let Some(x) = obj.get("coverage") {
            layer.coverage = self.param(
                x,
                Shape::Scalar,
                li,
                "coverage",
                &join(path, &[Seg::Key("coverage".into())]),
            )?;
        }
        if let Some(x) = obj.get("multiple_scattering") {
            let Value::Bool(on) = x else {
                return Err(self.err(
                    LayeredStatus::JsonSchema,
                    li,
                    Some("multiple_scattering"),
                    &join(path, &[Seg::Key("multiple_scattering".into())]),
                    false,
                    format!(
                        "\"multiple_scattering\" must be true or false, found {}",
                        type_name(x)
                    ),
                ));
            };
            layer.multiple_scattering = u32::from(*on);
        }
        if let Some(x) = obj.get("normal_map") {
            layer.normal_map = self.texture_id(
                x,
                li,
                "normal_map",
                &join(path, &[Seg::Key("normal_map".into())]),
            )?;
        }
        Ok(layer)
    }

    fn required(
        &self,
        obj: &Map<String, Value>,
        field: &'static str,
        shape: Shape,
        li: i32,
        path: &[Seg],
        what: &str,
    ) -> Result<LayeredParam, Error> {
        match obj.get(field) {
            Some(x) => self.param(x, shape, li, field, &join(path, &[Seg::Key(field.into())])),
            None => Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some(field),
                path,
                false,
                format!("missing required key \"{field}\" in {what}"),
            )),
        }
    }

    fn alpha(
        &self,
        obj: &Map<String, Value>,
        li: i32,
        path: &[Seg],
        what: &str,
    ) -> Result<(LayeredParam, LayeredParam), Error> {
        let apath = join(path, &[Seg::Key("alpha".into())]);
        match obj.get("alpha") {
            None => Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some("alpha"),
                path,
                false,
                format!(
                    "missing required key \"alpha\" in {what} (a number or [alpha_u, alpha_v])"
                ),
            )),
            Some(Value::Array(a)) => {
                if a.len() != 2 {
                    return Err(self.err(
                        LayeredStatus::JsonSchema,
                        li,
                        Some("alpha"),
                        &apath,
                        false,
                        format!("\"alpha\" must be a number or [alpha_u, alpha_v], found an array of {}", a.len()),
                    ));
                }
                let u = self.param(
                    &a[0],
                    Shape::Scalar,
                    li,
                    "alpha",
                    &join(&apath, &[Seg::Index(0)]),
                )?;
                let v = self.param(
                    &a[1],
                    Shape::Scalar,
                    li,
                    "alpha",
                    &join(&apath, &[Seg::Index(1)]),
                )?;
                Ok((u, v))
            }
            Some(x) => {
                let p = self.param(x, Shape::Scalar, li, "alpha", &apath)?;
                Ok((p, p))
            }
        }
    }

    /// A finite number that fits an `f32`.
    fn number(&self, v: &Value, li: i32, field: &'static str, path: &[Seg]) -> Result<f32, Error> {
        let Value::Number(n) = v else {
            return Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some(field),
                path,
                false,
                format!("expected a number, found {}", type_name(v)),
            ));
        };
        match n.as_f64() {
            Some(x) if x.is_finite() && x.abs() <= f32::MAX as f64 => Ok(x as f32),
            _ => Err(self.err(
                LayeredStatus::InvalidValue,
                li,
                Some(field),
                path,
                false,
                format!("{n} does not fit a finite 32-bit float"),
            )),
        }
    }

    fn param(
        &self,
        v: &Value,
        shape: Shape,
        li: i32,
        field: &'static str,
        path: &[Seg],
    ) -> Result<LayeredParam, Error> {
        let expected = match shape {
            Shape::Scalar => "a number or {\"texture\": id}",
            Shape::Rgb => "a number, [r, g, b] or {\"texture\": id}",
        };
        match v {
            Value::Number(_) => Ok(LayeredParam::constant(self.number(v, li, field, path)?)),
            Value::Array(a) if shape == Shape::Rgb => {
                if a.len() != 3 {
                    return Err(self.err(
                        LayeredStatus::JsonSchema,
                        li,
                        Some(field),
                        path,
                        false,
                        format!("expected {expected}, found an array of {}", a.len()),
                    ));
                }
                let mut rgb = [0.0f32; 3];
                for (c, (dst, x)) in rgb.iter_mut().zip(a).enumerate() {
                    *dst = self.number(x, li, field, &join(path, &[Seg::Index(c)]))?;
                }
                Ok(LayeredParam::rgb(rgb))
            }
            Value::Object(_) => Ok(LayeredParam {
                value: [0.0; 3],
                texture: self.texture_id(v, li, field, path)?,
            }),
            _ => Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some(field),
                path,
                false,
                format!("expected {expected}, found {}", type_name(v)),
            )),
        }
    }

    /// `{"texture": N}` (or, for `normal_map`, a bare `N`) with `N` an integer in [1, i32::MAX]:
    /// the id the callback receives (0 is `LAYERED_NO_TEXTURE`, so it cannot be named).
    fn texture_id(
        &self,
        v: &Value,
        li: i32,
        field: &'static str,
        path: &[Seg],
    ) -> Result<i32, Error> {
        let (n, npath) = match v {
            Value::Object(o) => {
                self.check_keys(o, &["texture"], li, path, "a texture reference")?;
                match o.get("texture") {
                    Some(n) => (n, join(path, &[Seg::Key("texture".into())])),
                    None => {
                        return Err(self.err(
                            LayeredStatus::JsonSchema,
                            li,
                            Some(field),
                            path,
                            false,
                            "a texture reference needs {\"texture\": id}".into(),
                        ))
                    }
                }
            }
            // A bare id (only `normal_map` gets here with a non-object).
            _ => (v, path.to_vec()),
        };
        match n.as_u64() {
            Some(id @ 1..) if id <= i32::MAX as u64 => Ok(id as i32),
            _ => Err(self.err(
                LayeredStatus::JsonSchema,
                li,
                Some(field),
                &npath,
                false,
                format!(
                    "a texture id must be an integer in [1, {}] (ids start at 1), found {n}",
                    i32::MAX
                ),
            )),
        }
    }
}

/// The callback installed on the copy that `material_from_json` validates. Never called by
/// validation; writes zeros if it ever is.
unsafe extern "C" fn placeholder_texture(
    _user: *mut c_void,
    _q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    if !out.is_null() {
        for i in 0..4 {
            out.add(i).write(0.0);
        }
    }
}

/// The allowed key closest to a misspelt one (edit distance at most 2).
fn suggest<'a>(key: &str, allowed: &[&'a str]) -> Option<&'a str> {
    allowed
        .iter()
        .map(|a| (edit_distance(key, a), *a))
        .filter(|(d, _)| *d <= 2)
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = Vec::with_capacity(b.len() + 1);
        cur.push(i + 1);
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// 1-based line and byte column of byte offset `at`.
fn line_column(text: &[u8], at: usize) -> (u32, u32) {
    let head = &text[..at.min(text.len())];
    let line = head.iter().filter(|&&c| c == b'\n').count() + 1;
    let start = head.iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1);
    (line as u32, (head.len() - start + 1) as u32)
}

// ---------------------------------------------------------------------------------------------
// Locating a path in the (already parsed, hence valid) text. Every step is bounds-checked and
// gives up (None or the nearest enclosing value) rather than panicking.

fn skip_ws(t: &[u8], mut i: usize) -> usize {
    while matches!(t.get(i), Some(b' ' | b'\t' | b'\n' | b'\r')) {
        i += 1;
    }
    i
}

/// `i` at an opening quote; returns the index after the closing quote.
fn skip_string(t: &[u8], mut i: usize) -> Option<usize> {
    i += 1;
    loop {
        match t.get(i)? {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
}

/// `i` at the start of a value; returns the index after it.
fn skip_value(t: &[u8], i: usize) -> Option<usize> {
    match t.get(i)? {
        b'"' => skip_string(t, i),
        b'{' | b'[' => {
            let mut depth = 0usize;
            let mut j = i;
            loop {
                match t.get(j)? {
                    b'"' => {
                        j = skip_string(t, j)?;
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth = depth.checked_sub(1)?;
                        if depth == 0 {
                            return Some(j + 1);
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
        }
        _ => {
            let mut j = i;
            while let Some(c) = t.get(j) {
                if matches!(c, b',' | b'}' | b']' | b' ' | b'\t' | b'\n' | b'\r') {
                    break;
                }
                j += 1;
            }
            Some(j)
        }
    }
}

/// Byte offset of the value at `path` (or of its key, when `at_key` and the last step is a
/// key). When a step cannot be followed, the offset of the deepest value reached.
fn locate(t: &[u8], path: &[Seg], at_key: bool) -> Option<usize> {
    let mut at = skip_ws(t, 0);
    let mut key_at = None;
    for seg in path {
        let found = match seg {
            Seg::Key(k) => find_key(t, at, k),
            Seg::Index(n) => find_index(t, at, *n).map(|v| (v, v)),
        };
        match found {
            Some((k, v)) => {
                key_at = Some(k);
                at = v;
            }
            None => return Some(at),
        }
    }
    Some(if at_key { key_at.unwrap_or(at) } else { at })
}

/// In the object at `i`, the (key, value) offsets of the last member named `key`.
fn find_key(t: &[u8], i: usize, key: &str) -> Option<(usize, usize)> {
    if t.get(i) != Some(&b'{') {
        return None;
    }
    let mut j = skip_ws(t, i + 1);
    let mut found = None;
    while t.get(j) == Some(&b'"') {
        let kstart = j;
        let kend = skip_string(t, j)?;
        let name: String = serde_json::from_slice(t.get(kstart..kend)?).ok()?;
        j = skip_ws(t, kend);
        if t.get(j) != Some(&b':') {
            return found;
        }
        let vstart = skip_ws(t, j + 1);
        if name == key {
            found = Some((kstart, vstart));
        }
        j = skip_ws(t, skip_value(t, vstart)?);
        if t.get(j) != Some(&b',') {
            break;
        }
        j = skip_ws(t, j + 1);
    }
    found
}

/// A key that appears twice in one object: the path to that object, the key, and the byte
/// offsets of its second and first occurrences.
struct Duplicate {
    path: Vec<Seg>,
    key: String,
    at: usize,
    first: usize,
}

/// The first duplicate key of the (already parsed, hence valid and at most 128 levels deep)
/// document, in text order.
fn first_duplicate(t: &[u8]) -> Option<Duplicate> {
    scan_duplicates(t, skip_ws(t, 0), &mut Vec::new()).err()
}

/// Scans the value at `i`; returns the offset after it, or the first duplicate inside it.
fn scan_duplicates(t: &[u8], i: usize, path: &mut Vec<Seg>) -> Result<usize, Duplicate> {
    let end = t.len();
    match t.get(i) {
        Some(b'{') => {
            let mut seen = std::collections::HashMap::new();
            let mut j = skip_ws(t, i + 1);
            while t.get(j) == Some(&b'"') {
                let Some(kend) = skip_string(t, j) else {
                    return Ok(end);
                };
                let Ok(key) = serde_json::from_slice::<String>(&t[j..kend]) else {
                    return Ok(end);
                };
                if let Some(&first) = seen.get(&key) {
                    return Err(Duplicate {
                        path: path.clone(),
                        key,
                        at: j,
                        first,
                    });
                }
                seen.insert(key.clone(), j);
                j = skip_ws(t, kend);
                if t.get(j) != Some(&b':') {
                    return Ok(end);
                }
                path.push(Seg::Key(key));
                let after = scan_duplicates(t, skip_ws(t, j + 1), path)?;
                path.pop();
                j = skip_ws(t, after);
                if t.get(j) != Some(&b',') {
                    break;
                }
                j = skip_ws(t, j + 1);
            }
            Ok(j + 1)
        }
        Some(b'[') => {
            let mut j = skip_ws(t, i + 1);
            let mut n = 0;
            while !matches!(t.get(j), Some(b']') | None) {
                path.push(Seg::Index(n));
                let after = scan_duplicates(t, j, path)?;
                path.pop();
                j = skip_ws(t, after);
                if t.get(j) != Some(&b',') {
                    break;
                }
                j = skip_ws(t, j + 1);
                n += 1;
            }
            Ok(j + 1)
        }
        Some(_) => Ok(skip_value(t, i).unwrap_or(end)),
        None => Ok(end),
    }
}

/// In the array at `i`, the offset of element `n`.
fn find_index(t: &[u8], i: usize, n: usize) -> Option<usize> {
    if t.get(i) != Some(&b'[') {
        return None;
    }
    let mut j = skip_ws(t, i + 1);
    for _ in 0..n {
        j = skip_ws(t, skip_value(t, j)?);
        if t.get(j) != Some(&b',') {
            return None;
        }
        j = skip_ws(t, j + 1);
    }
    match t.get(j) {
        Some(b']') | None => None,
        Some(_) => Some(j),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_values() {
        let t = br#"{"a": [1, {"b": "x]}\"", "c": [2, 3]}], "d": 4}"#;
        let s = std::str::from_utf8(t).unwrap();
        let at = locate(
            t,
            &[
                Seg::Key("a".into()),
                Seg::Index(1),
                Seg::Key("c".into()),
                Seg::Index(1),
            ],
            false,
        );
        assert_eq!(at, s.find("3]"));
        assert_eq!(locate(t, &[Seg::Key("d".into())], true), s.find("\"d\""));
        // A step that cannot be followed stops at the deepest value reached.
        assert_eq!(
            locate(t, &[Seg::Key("a".into()), Seg::Index(7)], false),
            s.find('[')
        );
    }

    #[test]
    fn line_column_is_one_based() {
        assert_eq!(line_column(b"ab\ncd", 0), (1, 1));
        assert_eq!(line_column(b"ab\ncd", 4), (2, 2));
        assert_eq!(line_column(b"ab", 99), (1, 3));
    }

    #[test]
    fn suggestions() {
        assert_eq!(suggest("iorr", &["ior", "alpha"]), Some("ior"));
        assert_eq!(suggest("zzzzz", &["ior", "alpha"]), None);
    }
}
