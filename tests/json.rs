//! The JSON material loader: every field round-trips, every error path names its place.

use std::ffi::{c_char, CStr};

use layered::json::{material_from_json, material_names, texture_list};
use layered::*;

fn load(text: &str) -> Result<LayeredMaterial, Error> {
    material_from_json(text.as_bytes(), None)
}

fn load_ok(text: &str) -> LayeredMaterial {
    match load(text) {
        Ok(m) => m,
        Err(e) => panic!("unexpected error: {e}\n{text}"),
    }
}

fn load_err(text: &str) -> Error {
    match load(text) {
        Ok(_) => panic!("loaded but should fail:\n{text}"),
        Err(e) => e,
    }
}

/// 1-based line and column of the first occurrence of `needle` in `text`.
fn pos(text: &str, needle: &str) -> (u32, u32) {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} not in text"));
    let head = &text[..at];
    let line = head.matches('\n').count() + 1;
    let col = at - head.rfind('\n').map_or(0, |p| p + 1) + 1;
    (line as u32, col as u32)
}

fn assert_err(e: &Error, status: LayeredStatus, layer: i32, field: Option<&str>) {
    assert_eq!(e.status, status, "{e}");
    assert_eq!(e.layer, layer, "{e}");
    assert_eq!(e.field, field, "{e}");
}

fn materials_dir() -> String {
    format!("{}/materials", env!("CARGO_MANIFEST_DIR"))
}

const FULL: &str = r#"{
  "exterior_ior": 1.25,
  "estimator": "unidirectional",
  "layers": [
    {"interface": "dielectric", "ior": 1.5, "alpha": [0.05, 0.07]},
    {"medium": {"thickness": 2.0, "sigma_t": [1, 2, 3], "albedo": [0.5, 0.7, 0.95], "g": 0.5}},
    {"interface": "dielectric", "ior": 1.33, "alpha": 0.3},
    {"medium": {"thickness": 0.25, "sigma_t": 4, "albedo": 0.9}},
    {"interface": "null"},
    {"interface": "conductor", "eta": [0.2, 0.92, 1.1], "k": [3.91, 2.45, 2.14], "alpha": [0.01, 0.2]},
    {"interface": "diffuse", "albedo": [0.8, 0.6, 0.4]}
  ]
}"#;

#[test]
fn every_field_round_trips() {
    let m = load_ok(FULL);
    assert_eq!(
        m.struct_size as usize,
        std::mem::size_of::<LayeredMaterial>()
    );
    assert_eq!(m.num_layers, 7);
    assert_eq!(m.exterior_ior, 1.25);
    assert_eq!(m.estimator, LayeredEstimator::Unidirectional as u32);
    assert_eq!(m.flags, 0);
    assert!(m.texture_fn.is_none());
    assert!(m.texture_user.is_null());
    let l = &m.layers;

    assert_eq!(l[0].kind, LayeredLayerKind::Dielectric as u32);
    assert_eq!(l[0].ior, LayeredParam::constant(1.5));
    assert_eq!(l[0].alpha_u, LayeredParam::constant(0.05));
    assert_eq!(l[0].alpha_v, LayeredParam::constant(0.07));
    assert_eq!(l[0].normal_map, LAYERED_NO_TEXTURE);

    assert_eq!(l[1].kind, LayeredLayerKind::Medium as u32);
    assert_eq!(l[1].thickness, LayeredParam::constant(2.0));
    assert_eq!(l[1].sigma_t, LayeredParam::rgb([1.0, 2.0, 3.0]));
    assert_eq!(l[1].albedo, LayeredParam::rgb([0.5, 0.7, 0.95]));
    assert_eq!(l[1].g, LayeredParam::constant(0.5));

    assert_eq!(l[2].kind, LayeredLayerKind::Dielectric as u32);
    assert_eq!(l[2].ior, LayeredParam::constant(1.33));
    assert_eq!(l[2].alpha_u, LayeredParam::constant(0.3));
    assert_eq!(l[2].alpha_v, LayeredParam::constant(0.3));

    // Scalars where RGB is allowed; g defaults to 0.
    assert_eq!(l[3].kind, LayeredLayerKind::Medium as u32);
    assert_eq!(l[3].thickness, LayeredParam::constant(0.25));
    assert_eq!(l[3].sigma_t, LayeredParam::rgb([4.0; 3]));
    assert_eq!(l[3].albedo, LayeredParam::rgb([0.9; 3]));
    assert_eq!(l[3].g, LayeredParam::constant(0.0));

    assert_eq!(l[4].kind, LayeredLayerKind::Null as u32);

    assert_eq!(l[5].kind, LayeredLayerKind::Conductor as u32);
    assert_eq!(l[5].eta, LayeredParam::rgb([0.2, 0.92, 1.1]));
    assert_eq!(l[5].k, LayeredParam::rgb([3.91, 2.45, 2.14]));
    assert_eq!(l[5].alpha_u, LayeredParam::constant(0.01));
    assert_eq!(l[5].alpha_v, LayeredParam::constant(0.2));

    assert_eq!(l[6].kind, LayeredLayerKind::Diffuse as u32);
    assert_eq!(l[6].albedo, LayeredParam::rgb([0.8, 0.6, 0.4]));

    // The loaded material passes the library's own validation.
    assert_eq!(layered::validate::validate(&m), Ok(()));
}

#[test]
fn defaults_for_absent_material_keys() {
    let m = load_ok(r#"{"layers": [{"interface": "diffuse", "albedo": 0.5}]}"#);
    assert_eq!(m.exterior_ior, 1.0);
    assert_eq!(m.estimator, LayeredEstimator::Unidirectional as u32);
    assert_eq!(m.num_layers, 1);
    assert_eq!(m.layers[0].albedo, LayeredParam::rgb([0.5; 3]));
}

#[test]
fn equals_the_same_material_built_in_rust() {
    let m = load_ok(
        r#"{"layers": [
            {"interface": "dielectric", "ior": 1.5, "alpha": 0.1},
            {"medium": {"thickness": 1, "sigma_t": [1, 1, 1], "albedo": [0.5, 0.7, 0.95], "g": 0.5}},
            {"interface": "conductor", "eta": [0.2, 0.92, 1.1], "k": [3.91, 2.45, 2.14], "alpha": 0.05}
        ]}"#,
    );
    let mut r = LayeredMaterial::new();
    r.push(LayeredLayer::dielectric(1.5, 0.1));
    r.push(LayeredLayer::medium(1.0, [1.0; 3], [0.5, 0.7, 0.95], 0.5));
    r.push(LayeredLayer::conductor(
        [0.2, 0.92, 1.1],
        [3.91, 2.45, 2.14],
        0.05,
    ));
    assert_eq!(m.num_layers, r.num_layers);
    assert_eq!(m.exterior_ior, r.exterior_ior);
    assert_eq!(m.estimator, r.estimator);
    assert_eq!(m.layers, r.layers);
}

#[test]
fn textures_and_normal_maps() {
    let text = r#"{"layers": [
        {"interface": "dielectric", "ior": {"texture": 1}, "alpha": [{"texture": 2}, 0.3], "normal_map": 3},
        {"medium": {"thickness": {"texture": 4}, "sigma_t": {"texture": 5}, "albedo": [1, 1, 1], "g": {"texture": 6}}},
        {"interface": "conductor", "eta": {"texture": 7}, "k": 0, "alpha": {"texture": 8}, "normal_map": {"texture": 9}},
        {"interface": "diffuse", "albedo": {"texture": 10}, "normal_map": 2147483647}
    ]}"#;
    let m = load_ok(text);
    // The loader leaves the callback to the host.
    assert!(m.texture_fn.is_none());
    let l = &m.layers;
    assert_eq!(l[0].ior.texture, 1);
    assert_eq!(l[0].alpha_u.texture, 2);
    assert_eq!(l[0].alpha_v, LayeredParam::constant(0.3));
    assert_eq!(l[0].normal_map, 3);
    assert_eq!(l[1].thickness.texture, 4);
    assert_eq!(l[1].sigma_t.texture, 5);
    assert_eq!(l[1].albedo.texture, LAYERED_NO_TEXTURE);
    assert_eq!(l[1].g.texture, 6);
    assert_eq!(l[2].eta.texture, 7);
    assert_eq!(l[2].k, LayeredParam::rgb([0.0; 3]));
    assert_eq!(l[2].alpha_u.texture, 8);
    assert_eq!(l[2].alpha_v.texture, 8);
    assert_eq!(l[2].normal_map, 9);
    assert_eq!(l[3].albedo.texture, 10);
    assert_eq!(l[3].normal_map, i32::MAX);

    // As documented: validation needs the host's callback, and passes once it is set.
    let e = layered::validate::validate(&m).unwrap_err();
    assert_eq!(e.status, LayeredStatus::TextureMissing);
    unsafe extern "C" fn tex(
        _: *mut std::ffi::c_void,
        _: *const LayeredTextureQuery,
        out: *mut f32,
    ) {
        for i in 0..4 {
            *out.add(i) = 0.5;
        }
    }
    let mut with_cb = m;
    with_cb.texture_fn = Some(tex);
    assert_eq!(layered::validate::validate(&with_cb), Ok(()));
}

#[test]
fn bad_texture_ids() {
    for (bad, needle) in [
        (r#"{"texture": -1}"#, "-1"),
        // 0 is LAYERED_NO_TEXTURE: ids start at 1.
        (r#"{"texture": 0}"#, "0}"),
        (r#"{"texture": 1.5}"#, "1.5"),
        (r#"{"texture": "3"}"#, "\"3\""),
        (r#"{"texture": 2147483648}"#, "2147483648"),
    ] {
        let text =
            format!("{{\"layers\": [\n  {{\"interface\": \"diffuse\", \"albedo\": {bad}}}\n]}}");
        let e = load_err(&text);
        assert_err(&e, LayeredStatus::JsonSchema, 0, Some("albedo"));
        assert!(e.message.contains("texture id"), "{e}");
        assert_eq!((e.line, e.column), pos(&text, needle), "{e}");
    }
    // An unknown key inside a texture reference.
    let e =
        load_err(r#"{"layers": [{"interface": "diffuse", "albedo": {"texture": 1, "scale": 2}}]}"#);
    assert_err(&e, LayeredStatus::JsonSchema, 0, None);
    assert!(e.message.contains("\"scale\""), "{e}");
    // A bare texture id where a constant is expected is a constant, not a texture.
    let m = load_ok(r#"{"layers": [{"interface": "diffuse", "albedo": 1}]}"#);
    assert_eq!(m.layers[0].albedo.texture, LAYERED_NO_TEXTURE);
    // normal_map must be an id.
    let text = "{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1, \"normal_map\": -2}]}";
    let e = load_err(text);
    assert_err(&e, LayeredStatus::JsonSchema, 0, Some("normal_map"));
    assert_eq!((e.line, e.column), pos(text, "-2"));
    let text = "{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1, \"normal_map\": 0}]}";
    let e = load_err(text);
    assert_err(&e, LayeredStatus::JsonSchema, 0, Some("normal_map"));
    assert!(e.message.contains("ids start at 1"), "{e}");
    let e = load_err(
        "{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1, \"normal_map\": [1]}]}",
    );
    assert_err(&e, LayeredStatus::JsonSchema, 0, Some("normal_map"));
}

#[test]
fn syntax_errors_give_line_and_column() {
    let text = "{\n  \"layers\": [\n    {\"interface\": \"diffuse\", \"albedo\": 0.5,}\n  ]\n}";
    let e = load_err(text);
    assert_eq!(e.status, LayeredStatus::JsonSyntax);
    assert_eq!(e.line, 3, "{e}");
    assert!(e.column > 0, "{e}");
    assert!(
        !e.message.contains(" at line "),
        "line/column are separate: {e}"
    );
    assert!(e.to_string().starts_with("line 3, column "), "{e}");

    for bad in [
        "",
        "   ",
        "{",
        "[1, 2",
        "{\"layers\": [}",
        "nul",
        "\u{feff}{}",
    ] {
        assert_eq!(load_err(bad).status, LayeredStatus::JsonSyntax, "{bad:?}");
    }
    // Not UTF-8.
    let e = material_from_json(b"{\"layers\": [\"\xff\"]}", None).unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSyntax);
    // Numbers out of f64 range are rejected by the parser.
    let e = load_err(r#"{"layers": [{"interface": "diffuse", "albedo": 1e999}]}"#);
    assert_eq!(e.status, LayeredStatus::JsonSyntax);
    // Trailing garbage.
    let e = load_err("{\"layers\": [{\"interface\": \"null\"}]} x");
    assert_eq!(e.status, LayeredStatus::JsonSyntax);
    // Deep nesting is an error, not a stack overflow.
    let deep = "[".repeat(100_000);
    assert_eq!(load_err(&deep).status, LayeredStatus::JsonSyntax);
}

#[test]
fn unknown_keys_are_errors_naming_the_key() {
    let cases = [
        // (text, layer, key)
        (
            r#"{"layers": [{"interface": "null"}], "exterior_iro": 1.0}"#,
            -1,
            "exterior_iro",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "iorr": 1.5, "alpha": 0.1}]}"#,
            0,
            "iorr",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"interface": "diffuse", "albedo": 1, "alpha": 0.1}]}"#,
            1,
            "alpha",
        ),
        (
            r#"{"layers": [{"interface": "null", "ior": 1.5}]}"#,
            0,
            "ior",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}, {"medium": {"thickness": 1, "sigma_t": 1, "albedo": 1, "gg": 0}}, {"interface": "diffuse", "albedo": 1}]}"#,
            1,
            "gg",
        ),
        (
            r#"{"layers": [{"medium": {"thickness": 1, "sigma_t": 1, "albedo": 1}, "ior": 1}]}"#,
            0,
            "ior",
        ),
        (
            r#"{"layers": [{"interface": "conductor", "eta": 1, "k": 1, "alpha": 0.1, "albedo": 1}]}"#,
            0,
            "albedo",
        ),
    ];
    for (text, layer, key) in cases {
        let e = load_err(text);
        assert_err(&e, LayeredStatus::JsonSchema, layer, None);
        assert!(e.message.contains(&format!("\"{key}\"")), "{e}");
        // The position is that of the key.
        assert_eq!((e.line, e.column), pos(text, &format!("\"{key}\"")), "{e}");
    }
    // A close typo gets a suggestion.
    let e = load_err(r#"{"layers": [{"interface": "dielectric", "iorr": 1.5, "alpha": 0.1}]}"#);
    assert!(e.message.contains("did you mean \"ior\""), "{e}");
}

/// A key given twice in one object is an error at the second one (serde_json alone would keep
/// the last silently), naming the key, the layer and where the first one is; anywhere in the
/// document, escapes included.
#[test]
fn duplicate_keys_are_errors_at_the_second() {
    let cases: &[(&str, i32, Option<&str>, &str)] = &[
        // (text, layer, field, key as written the second time)
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1, \"ior\": 1.7}\n]}",
            0,
            Some("ior"),
            "\"ior\": 1.7",
        ),
        (
            "{\"layers\": [{\"interface\": \"null\"}],\n \"layers\": []}",
            -1,
            Some("layers"),
            "\"layers\": []",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},\n  {\"medium\": {\"thickness\": 1, \"sigma_t\": 1, \"albedo\": 1, \"thickness\": 2}},\n  {\"interface\": \"diffuse\", \"albedo\": 1}\n]}",
            1,
            Some("thickness"),
            "\"thickness\": 2",
        ),
        (
            "{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": {\"texture\": 1, \"texture\": 2}}]}",
            0,
            Some("texture"),
            "\"texture\": 2",
        ),
        // The same key spelt with an escape.
        (
            "{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1, \"alb\\u0065do\": 0.5}]}",
            0,
            Some("albedo"),
            "\"alb\\u0065do\"",
        ),
        // A key the format does not know: still the duplicate error, first.
        (
            "{\"layers\": [{\"interface\": \"null\"}], \"x\": 1, \"x\": 2}",
            -1,
            None,
            "\"x\": 2",
        ),
    ];
    for &(text, layer, field, needle) in cases {
        let e = load_err(text);
        assert_err(&e, LayeredStatus::JsonSchema, layer, field);
        assert!(e.message.contains("duplicate key"), "{e}");
        assert_eq!((e.line, e.column), pos(text, needle), "{e} in\n{text}");
    }
    // The first occurrence is named too.
    let e = load_err(cases[0].0);
    assert!(e.message.contains("first at line 2, column 31"), "{e}");
    // In a library: in any material, and for the list of names as well.
    let lib = r#"{"materials": {"a": {"layers": [{"interface": "null"}]},
                   "b": {"layers": [{"interface": "diffuse", "albedo": 1, "albedo": 1}]}}}"#;
    let e = material_from_json(lib.as_bytes(), Some("a")).unwrap_err();
    assert_eq!(e.layer, 0, "{e}");
    assert_eq!((e.line, e.column), pos(lib, "\"albedo\": 1}"), "{e}");
    let e = material_names(lib.as_bytes()).unwrap_err();
    assert!(e.message.contains("duplicate key \"albedo\""), "{e}");
    let e = material_names(br#"{"materials": {"a": {}, "a": {}}}"#).unwrap_err();
    assert_eq!(e.field, None, "{e}");
    assert!(e.message.contains("duplicate key \"a\""), "{e}");
    // Equal keys in different objects are fine.
    load_ok(
        r#"{"layers": [{"interface": "diffuse", "albedo": {"texture": 1}, "normal_map": {"texture": 2}}]}"#,
    );
}

/// Errors name the keys the file has, not the C fields behind them.
#[test]
fn errors_name_the_keys_of_the_file() {
    let cases: &[(&str, &str, &[&str])] = &[
        // (text, field, words the message must not contain)
        (r#"{"layers": []}"#, "layers", &["num_layers"]),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": [0.1, 7]}]}"#,
            "alpha",
            &["alpha_u", "alpha_v"],
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": "rough"}]}"#,
            "alpha",
            &["alpha_u", "alpha_v"],
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": [0.1, "x"]}]}"#,
            "alpha",
            &["alpha_u", "alpha_v"],
        ),
        (
            r#"{"layers": [{"interface": "null"}], "two_sided": 1}"#,
            "two_sided",
            &["flags"],
        ),
        (
            r#"{"layers": [{"interface": "glass"}]}"#,
            "interface",
            &["'kind'"],
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"thickness": 1, "sigma_t": 1, "albedo": 1}}]}"#,
            "medium",
            &["'kind'"],
        ),
    ];
    for &(text, field, banned) in cases {
        let e = load_err(text);
        assert_eq!(e.field, Some(field), "{e}");
        let shown = e.to_string();
        for b in banned {
            assert!(!shown.contains(b), "{shown}");
        }
    }
}

#[test]
fn wrong_types_name_layer_and_field() {
    let cases: &[(&str, i32, Option<&str>, &str)] = &[
        (r#"[1, 2]"#, -1, None, "[1"),
        (
            r#"{"layers": {"interface": "null"}}"#,
            -1,
            Some("layers"),
            "{\"interface",
        ),
        (
            r#"{"layers": [{"interface": "null"}], "exterior_ior": "1.0"}"#,
            -1,
            Some("exterior_ior"),
            "\"1.0\"",
        ),
        (
            r#"{"layers": [{"interface": "null"}], "estimator": 0}"#,
            -1,
            Some("estimator"),
            "0}",
        ),
        (r#"{"layers": [3]}"#, 0, None, "3]"),
        (
            r#"{"layers": [{"interface": 1}]}"#,
            0,
            Some("interface"),
            "1}",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": [1.5, 1.5, 1.5], "alpha": 0.1}]}"#,
            0,
            Some("ior"),
            "[1.5",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": "glass", "alpha": 0.1}]}"#,
            0,
            Some("ior"),
            "\"glass\"",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": [0.1, 0.2, 0.3]}]}"#,
            0,
            Some("alpha"),
            "[0.1",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": [0.1, true]}]}"#,
            0,
            Some("alpha"),
            "true",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": null}]}"#,
            0,
            Some("alpha"),
            "null",
        ),
        (
            r#"{"layers": [{"interface": "diffuse", "albedo": [0.5, 0.5]}]}"#,
            0,
            Some("albedo"),
            "[0.5",
        ),
        (
            r#"{"layers": [{"interface": "diffuse", "albedo": [0.5, "x", 0.5]}]}"#,
            0,
            Some("albedo"),
            "\"x\"",
        ),
        (
            r#"{"layers": [{"interface": "conductor", "eta": 1, "k": true, "alpha": 0.1}]}"#,
            0,
            Some("k"),
            "true",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": [1, 2]}]}"#,
            1,
            Some("medium"),
            "[1, 2]",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"thickness": [1, 1, 1], "sigma_t": 1, "albedo": 1}}]}"#,
            1,
            Some("thickness"),
            "[1, 1, 1]",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"thickness": 1, "sigma_t": 1, "albedo": 1, "g": "0"}}]}"#,
            1,
            Some("g"),
            "\"0\"",
        ),
    ];
    for &(text, layer, field, needle) in cases {
        let e = load_err(text);
        assert_err(&e, LayeredStatus::JsonSchema, layer, field);
        assert_eq!((e.line, e.column), pos(text, needle), "{e} in {text}");
    }
}

#[test]
fn missing_required_fields() {
    let cases: &[(&str, i32, &str)] = &[
        (r#"{"exterior_ior": 1.0}"#, -1, "layers"),
        (
            r#"{"layers": [{"interface": "dielectric", "alpha": 0.1}]}"#,
            0,
            "ior",
        ),
        (
            r#"{"layers": [{"interface": "dielectric", "ior": 1.5}]}"#,
            0,
            "alpha",
        ),
        (
            r#"{"layers": [{"interface": "conductor", "k": 1, "alpha": 0.1}]}"#,
            0,
            "eta",
        ),
        (
            r#"{"layers": [{"interface": "conductor", "eta": 1, "alpha": 0.1}]}"#,
            0,
            "k",
        ),
        (
            r#"{"layers": [{"interface": "conductor", "eta": 1, "k": 1}]}"#,
            0,
            "alpha",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"interface": "diffuse"}]}"#,
            1,
            "albedo",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"sigma_t": 1, "albedo": 1}}]}"#,
            1,
            "thickness",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"thickness": 1, "albedo": 1}}]}"#,
            1,
            "sigma_t",
        ),
        (
            r#"{"layers": [{"interface": "null"}, {"medium": {"thickness": 1, "sigma_t": 1}}]}"#,
            1,
            "albedo",
        ),
    ];
    for &(text, layer, field) in cases {
        let e = load_err(text);
        assert_err(&e, LayeredStatus::JsonSchema, layer, Some(field));
        assert!(
            e.message
                .contains(&format!("missing required key \"{field}\"")),
            "{e}"
        );
        assert!(e.line > 0, "{e}");
    }
    // A layer that is neither an interface nor a medium, or both.
    let e = load_err(r#"{"layers": [{"ior": 1.5}]}"#);
    assert_err(&e, LayeredStatus::JsonSchema, 0, None);
    let e = load_err(r#"{"layers": [{"interface": "null", "medium": {}}]}"#);
    assert_err(&e, LayeredStatus::JsonSchema, 0, Some("medium"));
}

#[test]
fn out_of_range_values_name_layer_and_field() {
    let cases: &[(&str, LayeredStatus, i32, &str, &str)] = &[
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": -1.5, \"alpha\": 0.1}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "ior",
            "-1.5",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": [0.1, 2.0]}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "alpha",
            "2.0",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": -0.5}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "alpha",
            "-0.5",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"null\"},\n  {\"interface\": \"conductor\", \"eta\": [1, 1, 1], \"k\": [1, -1, 1], \"alpha\": 0.1}\n]}",
            LayeredStatus::InvalidValue,
            1,
            "k",
            "-1, 1]",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": [0.5, 0.5, 1.5]}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "albedo",
            "1.5]",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},\n  {\"medium\": {\"thickness\": 1, \"sigma_t\": 1, \"albedo\": 1, \"g\": 1.0}},\n  {\"interface\": \"diffuse\", \"albedo\": 1}\n]}",
            LayeredStatus::InvalidValue,
            1,
            "g",
            "1.0}",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},\n  {\"medium\": {\"thickness\": -1, \"sigma_t\": 1, \"albedo\": 1}},\n  {\"interface\": \"diffuse\", \"albedo\": 1}\n]}",
            LayeredStatus::InvalidValue,
            1,
            "thickness",
            "-1",
        ),
        (
            "{\"exterior_ior\": 0,\n \"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1}]}",
            LayeredStatus::InvalidValue,
            -1,
            "exterior_ior",
            "0,",
        ),
        // Numbers that parse as f64 but do not fit an f32.
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1e39, \"alpha\": 0.1}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "ior",
            "1e39",
        ),
        (
            "{\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": [0.5, -1e300, 0.5]}\n]}",
            LayeredStatus::InvalidValue,
            0,
            "albedo",
            "-1e300",
        ),
        // Layout errors from validation.
        (
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},\n  {\"medium\": {\"thickness\": 1, \"sigma_t\": 1, \"albedo\": 1}}\n]}",
            LayeredStatus::InvalidLayout,
            1,
            "medium",
            "{\"medium\"",
        ),
        (
            "{\"layers\": []}",
            LayeredStatus::NoLayers,
            -1,
            "layers",
            "[]",
        ),
        (
            "{\"layers\": [{\"interface\": \"null\"}]}",
            LayeredStatus::InvalidLayout,
            -1,
            "layers",
            "[{",
        ),
    ];
    for &(text, status, layer, field, needle) in cases {
        let e = load_err(text);
        assert_err(&e, status, layer, Some(field));
        assert_eq!((e.line, e.column), pos(text, needle), "{e} in\n{text}");
        let shown = e.to_string();
        if layer >= 0 {
            assert!(shown.contains(&format!("layer {layer}")), "{shown}");
        }
        assert!(shown.contains(field), "{shown}");
    }
}

#[test]
fn estimators() {
    let m = load_ok(
        r#"{"estimator": "unidirectional", "layers": [{"interface": "diffuse", "albedo": 1}]}"#,
    );
    assert_eq!(m.estimator, LayeredEstimator::Unidirectional as u32);
    let text =
        r#"{"estimator": "bidirektional", "layers": [{"interface": "diffuse", "albedo": 1}]}"#;
    let e = load_err(text);
    assert_err(&e, LayeredStatus::InvalidEstimator, -1, Some("estimator"));
    assert!(
        e.message.contains("bidirektional") && e.message.contains("unidirectional"),
        "{e}"
    );
    assert_eq!((e.line, e.column), pos(text, "\"bidirektional\""));
}

#[test]
fn unknown_interface_kind() {
    let text = r#"{"layers": [{"interface": "dielectirc", "ior": 1.5, "alpha": 0.1}]}"#;
    let e = load_err(text);
    assert_err(&e, LayeredStatus::InvalidKind, 0, Some("interface"));
    assert!(e.message.contains("did you mean \"dielectric\""), "{e}");
    assert_eq!((e.line, e.column), pos(text, "\"dielectirc\""));
}

#[test]
fn too_many_layers() {
    let layer = r#"{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}"#;
    let at_max = vec![layer; LAYERED_MAX_LAYERS].join(", ");
    let m = load_ok(&format!("{{\"layers\": [{at_max}]}}"));
    assert_eq!(m.num_layers as usize, LAYERED_MAX_LAYERS);
    let over = vec![layer; LAYERED_MAX_LAYERS + 1].join(", ");
    let text = format!("{{\"layers\": [{over}]}}");
    let e = load_err(&text);
    assert_err(&e, LayeredStatus::TooManyLayers, -1, Some("layers"));
    assert_eq!((e.line, e.column), (1, 12));
    // Far too many: still an error, not a crash.
    let huge = vec![r#"{"interface": "null"}"#; 100_000].join(",");
    assert_eq!(
        load_err(&format!("{{\"layers\": [{huge}]}}")).status,
        LayeredStatus::TooManyLayers
    );
}

const LIBRARY: &str = r#"{
  "textures": [{"file": "wood.png"}, {"anything": [1, 2, {"goes": null}]}],
  "materials": {
    "gold": {"layers": [{"interface": "conductor", "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603], "alpha": 0.1}]},
    "plastic": {"layers": [
      {"interface": "dielectric", "ior": 1.5, "alpha": 0.1},
      {"interface": "diffuse", "albedo": {"texture": 1}}
    ]},
    "broken": {"layers": [
      {"interface": "dielectric", "ior": 1.5, "alpha": 0.1},
      {"interface": "diffuse", "albedo": 2}
    ]}
  }
}"#;

#[test]
fn named_materials() {
    let names = material_names(LIBRARY.as_bytes()).unwrap();
    assert_eq!(names, ["broken", "gold", "plastic"]);

    let gold = material_from_json(LIBRARY.as_bytes(), Some("gold")).unwrap();
    assert_eq!(gold.num_layers, 1);
    assert_eq!(gold.layers[0].kind, LayeredLayerKind::Conductor as u32);
    assert_eq!(gold.layers[0].eta, LayeredParam::rgb([0.143, 0.374, 1.442]));
    let plastic = material_from_json(LIBRARY.as_bytes(), Some("plastic")).unwrap();
    assert_eq!(plastic.layers[1].albedo.texture, 1);

    // Errors inside a named material point into it.
    let e = material_from_json(LIBRARY.as_bytes(), Some("broken")).unwrap_err();
    assert_err(&e, LayeredStatus::InvalidValue, 1, Some("albedo"));
    assert_eq!((e.line, e.column), pos(LIBRARY, "2}"));

    let e = material_from_json(LIBRARY.as_bytes(), Some("silver")).unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonUnknownMaterial);
    assert!(
        e.message.contains("\"silver\"") && e.message.contains("\"gold\""),
        "{e}"
    );

    // A library read without a name says so.
    let e = material_from_json(LIBRARY.as_bytes(), None).unwrap_err();
    assert_err(&e, LayeredStatus::JsonSchema, -1, Some("materials"));
    assert!(e.message.contains("pass a material name"), "{e}");

    // A single material read with a name: it has no "materials".
    let single = r#"{"layers": [{"interface": "diffuse", "albedo": 1}]}"#;
    let e = material_from_json(single.as_bytes(), Some("gold")).unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSchema);
    assert_eq!(
        material_names(single.as_bytes()).unwrap_err().status,
        LayeredStatus::JsonSchema
    );

    // Unknown top-level keys in a library, and a malformed "materials".
    let e = material_names(br#"{"materials": {}, "textrues": []}"#).unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSchema);
    assert!(e.message.contains("\"textrues\""), "{e}");
    let e = material_names(br#"{"materials": []}"#).unwrap_err();
    assert_err(&e, LayeredStatus::JsonSchema, -1, Some("materials"));
    assert_eq!(
        material_names(br#"{"materials": {}}"#).unwrap(),
        Vec::<String>::new()
    );
    let e = material_from_json(br#"{"materials": {"a": 5}}"#, Some("a")).unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSchema);
    assert_eq!(
        material_names(b"{").unwrap_err().status,
        LayeredStatus::JsonSyntax
    );
}

#[test]
fn shipped_examples_load() {
    let mut n = 0;
    for entry in std::fs::read_dir(materials_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read(&path).unwrap();
            let m = material_from_json(&text, None)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(
                layered::validate::validate(&m),
                Ok(()),
                "{}",
                path.display()
            );
            n += 1;
        }
    }
    assert!(n >= 5, "expected the shipped example materials, found {n}");
}

#[test]
fn design_example_matches_design_md() {
    let text = std::fs::read(format!("{}/design_example.json", materials_dir())).unwrap();
    let m = material_from_json(&text, None).unwrap();
    assert_eq!(m.num_layers, 3);
    assert_eq!(m.layers[0], LayeredLayer::dielectric(1.5, 0.05));
    assert_eq!(
        m.layers[1],
        LayeredLayer::medium(1.0, [1.0; 3], [0.5, 0.7, 0.95], 0.5)
    );
    assert_eq!(
        m.layers[2],
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.05)
    );
}

/// Mutations of a valid document never panic: every truncation and every single-byte change.
#[test]
fn never_panics_on_mangled_input() {
    let text = FULL.as_bytes();
    for cut in 0..text.len() {
        let _ = material_from_json(&text[..cut], None);
    }
    let replacements = [
        b'"', b'{', b'}', b'[', b']', b',', b':', b'-', b'0', b'9', b'e', b' ', b'\\', 0xff,
    ];
    for i in 0..text.len() {
        for &r in &replacements {
            let mut t = text.to_vec();
            t[i] = r;
            if let Err(e) = material_from_json(&t, None) {
                assert!(e.line <= 20, "{e}");
            }
            let _ = material_from_json(&t, Some("x"));
            let _ = material_names(&t);
        }
    }
}

/// A message longer than `LayeredError::message` is cut at a character boundary: the C string
/// stays NUL-terminated UTF-8 whatever the file's keys hold.
#[test]
fn long_messages_stay_utf8() {
    for pad in 0..4 {
        let key = format!("{}{}", "x".repeat(pad), "\u{e9}".repeat(200));
        let text = format!("{{\"layers\": [], \"{key}\": 1}}");
        let mut out = LayeredMaterial::new();
        let mut err = LayeredError::default();
        let s = unsafe {
            layered::ffi::layered_material_from_json(
                text.as_ptr() as *const c_char,
                text.len(),
                std::ptr::null(),
                &mut out,
                &mut err,
            )
        };
        assert_eq!(s, LayeredStatus::JsonSchema);
        let msg = err.message_cstr().expect("NUL-terminated");
        let msg = msg.to_str().expect("UTF-8");
        assert!(msg.len() > 240 && msg.len() <= 255, "{} bytes", msg.len());
        assert!(msg.contains("\u{e9}\u{e9}"), "{msg}");
    }
}

#[test]
fn c_entry_points() {
    let text = FULL.as_bytes();
    let mut m = LayeredMaterial::new();
    let mut err = LayeredError::default();
    let s = unsafe {
        layered::ffi::layered_material_from_json(
            text.as_ptr() as *const c_char,
            text.len(),
            std::ptr::null(),
            &mut m,
            &mut err,
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    assert_eq!(m.num_layers, 7);

    // Errors: status, layer, field, line and column cross the boundary; `out` is untouched.
    let bad =
        "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": -1.5, \"alpha\": 0.1}\n]}";
    let mut out = LayeredMaterial::new();
    let before = out.num_layers;
    let s = unsafe {
        layered::ffi::layered_material_from_json(
            bad.as_ptr() as *const c_char,
            bad.len(),
            std::ptr::null(),
            &mut out,
            &mut err,
        )
    };
    assert_eq!(s, LayeredStatus::InvalidValue);
    assert_eq!(out.num_layers, before);
    assert_eq!(err.status, LayeredStatus::InvalidValue as u32);
    assert_eq!(err.layer, 0);
    assert_eq!(
        unsafe { CStr::from_ptr(err.field) }.to_str().unwrap(),
        "ior"
    );
    assert_eq!((err.line, err.column), pos(bad, "-1.5"));
    let msg = err.message_text();
    assert!(msg.contains("layer 0") && msg.contains("ior"), "{msg}");

    // Named material and names.
    let name = c"plastic";
    let s = unsafe {
        layered::ffi::layered_material_from_json(
            LIBRARY.as_ptr() as *const c_char,
            LIBRARY.len(),
            name.as_ptr(),
            &mut out,
            &mut err,
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    assert_eq!(out.num_layers, 2);

    let mut buf = [0 as c_char; 64];
    let mut count = 0u32;
    let s = unsafe {
        layered::ffi::layered_json_material_names(
            LIBRARY.as_ptr() as *const c_char,
            LIBRARY.len(),
            buf.as_mut_ptr(),
            buf.len(),
            &mut count,
            &mut err,
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    assert_eq!(count, 3);
    let bytes: Vec<u8> = buf.iter().map(|&c| c as u8).collect();
    assert!(bytes.starts_with(b"broken\0gold\0plastic\0"));
    let s = unsafe {
        layered::ffi::layered_json_material_names(
            LIBRARY.as_ptr() as *const c_char,
            LIBRARY.len(),
            buf.as_mut_ptr(),
            10,
            &mut count,
            &mut err,
        )
    };
    assert_eq!(s, LayeredStatus::BufferTooSmall);
}

/// The `"textures"` list of a library: the paths as written (escapes decoded), in file order;
/// empty without the key; a list that is not an array of strings is named at its place.
#[test]
fn texture_list_of_a_library() {
    let lib = r#"{"textures": ["wood.png", "sub/b\u00e9ton.jpg", "wood.png", ""],
                  "materials": {"m": {"layers": [{"interface": "null"}]}}}"#;
    let list = texture_list(lib.as_bytes()).unwrap();
    assert_eq!(list, ["wood.png", "sub/b\u{e9}ton.jpg", "wood.png", ""]);
    assert!(texture_list(br#"{"materials": {}}"#).unwrap().is_empty());
    assert!(texture_list(br#"{"textures": []}"#).unwrap().is_empty());
    let cases = [
        (
            r#"{"textures": {"a": "x.png"}, "materials": {}}"#,
            "{\"a\"",
            "\"textures\" must be an array of image paths, found an object",
        ),
        (
            "{\"materials\": {},\n \"textures\": [\"a.png\", 7]}",
            "7]",
            "\"textures\"[1] must be a string (an image path), found a number",
        ),
        (
            r#"{"textures": ["a.png", "b\u0000.png"]}"#,
            "\"b\\u0000",
            "\"textures\"[1] contains a NUL character",
        ),
    ];
    for (text, at, message) in cases {
        let e = texture_list(text.as_bytes()).unwrap_err();
        assert_err(&e, LayeredStatus::JsonSchema, -1, Some("textures"));
        assert!(e.message.contains(message), "{e}");
        assert_eq!((e.line, e.column), pos(text, at), "{e} in\n{text}");
    }
    // The document itself: as for the names.
    let e = texture_list(b"[1]").unwrap_err();
    assert_err(&e, LayeredStatus::JsonSchema, -1, None);
    let e = texture_list(br#"{"textures": [], "texture": []}"#).unwrap_err();
    assert!(e.message.contains("did you mean \"textures\""), "{e}");
    let e = texture_list(b"{\"textures\": [\"a\",").unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSyntax, "{e}");
    let e = texture_list(br#"{"textures": [], "textures": []}"#).unwrap_err();
    assert!(e.message.contains("duplicate key \"textures\""), "{e}");
    // A single material is not a library.
    let e = texture_list(br#"{"layers": [{"interface": "null"}]}"#).unwrap_err();
    assert!(e.message.contains("unknown key \"layers\""), "{e}");
}
