//! The `layered` command-line tool: exit codes and messages for bad input (no physics needed),
//! and the shape of the `--json` output of eval/albedo/pdf (needs the estimator).

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

fn layered(args: &[&str]) -> Out {
    let out = Command::new(env!("CARGO_BIN_EXE_layered"))
        .args(args)
        .output()
        .expect("run layered");
    let o = Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert!(
        !o.stderr.contains("panicked"),
        "layered {args:?} panicked:\n{}",
        o.stderr
    );
    o
}

fn example(name: &str) -> String {
    format!("{}/materials/{name}.json", env!("CARGO_MANIFEST_DIR"))
}

/// Writes `text` to a file of this test's own under the target's temporary directory.
fn temp_file(name: &str, text: &str) -> String {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-tests");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

/// Exit 2 and a message on stderr mentioning every one of `needles`.
fn assert_fails(args: &[&str], needles: &[&str]) -> Out {
    let o = layered(args);
    assert_eq!(
        o.code, 2,
        "layered {args:?}: expected exit 2\nstdout: {}\nstderr: {}",
        o.stdout, o.stderr
    );
    assert!(
        o.stdout.is_empty(),
        "nothing on stdout on failure: {}",
        o.stdout
    );
    for n in needles {
        assert!(
            o.stderr.contains(n),
            "layered {args:?}: stderr lacks {n:?}:\n{}",
            o.stderr
        );
    }
    o
}

// ------------------------------------------------------------------ arguments (no physics)

#[test]
fn help_and_version() {
    let o = layered(&["--help"]);
    assert_eq!(o.code, 0);
    assert!(o.stdout.contains("usage:") && o.stdout.contains("layered albedo"));
    assert!(o.stdout.contains("WITHOUT the cosine"));
    let o = layered(&["eval", "--help"]);
    assert_eq!(o.code, 0);
    let o = layered(&["--version"]);
    assert_eq!(o.code, 0);
    assert!(
        o.stdout
            .starts_with(&format!("layered {}", env!("CARGO_PKG_VERSION"))),
        "{}",
        o.stdout
    );
}

#[test]
fn bad_arguments_exit_2_with_usage() {
    let m = example("coated_diffuse");
    let m = m.as_str();
    let cases: &[(&[&str], &str)] = &[
        (&[], "missing command"),
        (&["shade", m], "unknown command \"shade\""),
        (&["eval"], "missing MATERIAL.json"),
        (&["eval", m, "--wo", "0,0,1"], "missing --wi"),
        (&["eval", m, "--wi", "0,0,1"], "missing --wo"),
        (&["pdf", m, "--wi", "0,0,1"], "missing --wo"),
        (
            &["albedo", m, "--wi", "0,0,1", "--wo", "0,0,1"],
            "albedo takes no --wo",
        ),
        (
            &["eval", m, "--wi", "1,2", "--wo", "0,0,1"],
            "--wi expects three finite numbers",
        ),
        (
            &["eval", m, "--wi", "0,0,1", "--wo", "1,2,3,4"],
            "--wo expects three finite numbers",
        ),
        (&["eval", m, "--wi", "a,b,c", "--wo", "0,0,1"], "--wi"),
        (&["eval", m, "--wi", "0,inf,1", "--wo", "0,0,1"], "--wi"),
        (&["eval", m, "--wi", "NaN,0,1", "--wo", "0,0,1"], "--wi"),
        (&["eval", m, "--wi", "0,0,1", "--wo", "1e39,0,1"], "--wo"),
        (
            &["eval", m, "--wi", "0,0,0", "--wo", "0,0,1"],
            "zero vector",
        ),
        (&["eval", m, "--wi"], "--wi needs a value"),
        (
            &["albedo", m, "--wi", "0,0,1", "--samples", "0"],
            "--samples",
        ),
        (
            &["albedo", m, "--wi", "0,0,1", "--samples", "-5"],
            "--samples",
        ),
        (
            &["albedo", m, "--wi", "0,0,1", "--samples", "many"],
            "--samples",
        ),
        (
            &["albedo", m, "--wi", "0,0,1", "--samples", "99999999999"],
            "--samples",
        ),
        (&["albedo", m, "--wi", "0,0,1", "--seed", "x"], "--seed"),
        (&["albedo", m, "--wi", "0,0,1", "--seed", "-1"], "--seed"),
        (
            &["albedo", m, "--wi", "0,0,1", "--sample", "10"],
            "unknown option \"--sample\"",
        ),
        (&["albedo", m, m, "--wi", "0,0,1"], "one material file only"),
        (
            &["albedo", m, "--wi", "0,0,1", "--json=yes"],
            "unknown option",
        ),
    ];
    for (args, needle) in cases {
        let o = assert_fails(args, &[needle]);
        assert!(
            o.stderr.contains("usage:"),
            "{args:?}: no usage:\n{}",
            o.stderr
        );
    }
}

// --------------------------------------------------------------- material files (no physics)

#[test]
fn unreadable_file() {
    assert_fails(
        &[
            "eval",
            "/nonexistent/dir/m.json",
            "--wi",
            "0,0,1",
            "--wo",
            "0,0,1",
        ],
        &["cannot read /nonexistent/dir/m.json"],
    );
}

#[test]
fn syntax_error_names_file_line_and_column() {
    let f = temp_file(
        "syntax.json",
        "{\n  \"layers\": [\n    {\"interface\": \"diffuse\" \"albedo\": 0.5}\n  ]\n}\n",
    );
    let o = assert_fails(
        &["eval", &f, "--wi", "0,0,1", "--wo", "0,0,1"],
        &[&format!("{f}:3:"), "malformed"],
    );
    assert!(!o.stderr.contains("usage:"), "{}", o.stderr);
}

#[test]
fn value_error_names_file_line_column_layer_and_field() {
    let f = temp_file(
        "range.json",
        "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},\n  {\"interface\": \"diffuse\", \"albedo\": [0.5, 0.5, 1.5]}\n]}\n",
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1"],
        &[&format!("{f}:3:49:"), "layer 1", "field 'albedo'", "1.5"],
    );
}

#[test]
fn schema_errors_name_the_problem() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "typo.json",
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"iorr\": 1.5, \"alpha\": 0.1}\n]}",
            &[":2:31:", "layer 0", "unknown key \"iorr\"", "did you mean \"ior\""],
        ),
        (
            "type.json",
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": \"glass\", \"alpha\": 0.1}\n]}",
            &[":2:38:", "layer 0", "field 'ior'", "expected a number"],
        ),
        (
            "missing.json",
            "{\"layers\": [\n  {\"interface\": \"dielectric\", \"ior\": 1.5}\n]}",
            &[":2:3:", "layer 0", "field 'alpha'", "missing required key \"alpha\""],
        ),
        (
            "estimator.json",
            "{\"estimator\": \"fast\", \"layers\": [{\"interface\": \"diffuse\", \"albedo\": 1}]}",
            &[":1:15:", "field 'estimator'", "unknown estimator \"fast\""],
        ),
        (
            "kind.json",
            "{\"layers\": [{\"interface\": \"plastic\"}]}",
            &["layer 0", "unknown interface kind \"plastic\""],
        ),
        ("empty.json", "", &["malformed"]),
        ("array.json", "[]", &["a material must be an object"]),
    ];
    for (name, text, needles) in cases {
        let f = temp_file(name, text);
        let o = layered(&["eval", &f, "--wi", "0,0,1", "--wo", "0,0,1"]);
        assert_eq!(o.code, 2, "{name}: {}", o.stderr);
        assert!(
            o.stderr.contains(&f),
            "{name}: file not named: {}",
            o.stderr
        );
        for n in *needles {
            assert!(
                o.stderr.contains(n),
                "{name}: stderr lacks {n:?}:\n{}",
                o.stderr
            );
        }
    }
}

#[test]
fn too_many_layers() {
    let layers = vec![r#"{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}"#; 65].join(",\n");
    let f = temp_file("deep.json", &format!("{{\"layers\": [\n{layers}\n]}}"));
    assert_fails(
        &["pdf", &f, "--wi", "0,0,1", "--wo", "0,0,1"],
        &["65 layers", "at most 64"],
    );
}

#[test]
fn textures_are_refused_by_the_cli() {
    let f = temp_file(
        "texture.json",
        "{\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": {\"texture\": 3}}\n]}",
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1"],
        &["layer 0", "field 'albedo'", "--texel"],
    );
}

#[test]
fn constant_texels_answer_texture_ids() {
    let f = temp_file(
        "texel.json",
        "{\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": {\"texture\": 3}, \"normal_map\": 5}\n]}",
    );
    // A white Lambertian under a normal map tilted 60 degrees keeps its energy.
    let v = json_out(&[
        "albedo",
        &f,
        "--wi",
        "0,0,1",
        "--texel",
        "3=1",
        "--texel",
        "5=0.866,0,0.5",
        "--samples",
        "2000",
        "--json",
    ]);
    let total = rgb(&v, "albedo");
    assert!(total.iter().all(|t| *t > 0.95 && *t < 1.01), "{total:?}");
    // A grey albedo texel halves it.
    let v = json_out(&[
        "albedo",
        &f,
        "--wi",
        "0,0,1",
        "--texel=3=0.5,0.5,0.5",
        "--texel",
        "5=0,0,1",
        "--samples",
        "2000",
        "--json",
    ]);
    let total = rgb(&v, "albedo");
    assert!(total.iter().all(|t| (t - 0.5).abs() < 1e-3), "{total:?}");
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1", "--texel", "3=1"],
        &["texture 5", "--texel 5="],
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1", "--texel", "3=1,2"],
        &["--texel expects ID=X,Y,Z[,W]"],
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1", "--texel", "0=1"],
        &["--texel expects"],
    );
}

#[test]
fn named_materials() {
    let f = temp_file(
        "library.json",
        r#"{"textures": [], "materials": {
            "white": {"layers": [{"interface": "diffuse", "albedo": 1}]},
            "bad": {"layers": [{"interface": "diffuse", "albedo": 7}]}
        }}"#,
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1", "--name", "grey"],
        &["no material named \"grey\"", "\"white\""],
    );
    assert_fails(
        &["albedo", &f, "--wi", "0,0,1", "--name", "bad"],
        &[&format!("{f}:3:"), "layer 0", "field 'albedo'"],
    );
    // Without a name the library is refused with a hint.
    assert_fails(&["albedo", &f, "--wi", "0,0,1"], &["pass a material name"]);
}

// ----------------------------------------------------------- output (needs the estimator)

fn json_out(args: &[&str]) -> Value {
    let o = layered(args);
    assert_eq!(o.code, 0, "layered {args:?} failed:\n{}", o.stderr);
    let lines: Vec<&str> = o.stdout.lines().collect();
    assert_eq!(lines.len(), 1, "exactly one line of JSON: {}", o.stdout);
    let v: Value = serde_json::from_str(lines[0]).unwrap_or_else(|e| panic!("{e}: {}", o.stdout));
    assert!(v.is_object(), "{v}");
    v
}

fn rgb(v: &Value, key: &str) -> [f64; 3] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} is not an array: {v}"));
    assert_eq!(a.len(), 3, "{key}: {v}");
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .as_f64()
            .unwrap_or_else(|| panic!("{key} has a non-number: {v}"));
        assert!(o.is_finite(), "{key}: {v}");
    }
    out
}

fn common_keys(v: &Value, samples: u64, seed: u64) {
    assert_eq!(v["samples"].as_u64(), Some(samples), "{v}");
    assert_eq!(v["seed"].as_u64(), Some(seed), "{v}");
    let ns = v["ns_per_call"]
        .as_f64()
        .unwrap_or_else(|| panic!("ns_per_call: {v}"));
    assert!(ns >= 0.0, "{v}");
}

#[test]
fn eval_json() {
    for name in [
        "coated_diffuse",
        "coated_conductor",
        "car_paint",
        "three_interfaces",
        "design_example",
    ] {
        let m = example(name);
        let args = [
            "eval",
            &m,
            "--wi",
            "0.3,0.1,0.9",
            "--wo",
            "-0.2,0.4,0.8",
            "--samples",
            "256",
            "--seed",
            "7",
            "--json",
        ];
        let v = json_out(&args);
        let f = rgb(&v, "f");
        let se = rgb(&v, "stderr");
        assert!(f.iter().all(|&x| x >= 0.0), "{name}: {v}");
        assert!(
            f.iter().any(|&x| x > 0.0),
            "{name}: f = 0 at a reflection query: {v}"
        );
        assert!(se.iter().all(|&x| x >= 0.0), "{name}: {v}");
        common_keys(&v, 256, 7);
        assert!(v["cap_hits"].as_u64().is_some(), "{name}: {v}");
        // Deterministic per seed.
        assert_eq!(json_out(&args)["f"], v["f"], "{name}");
    }
    // A Monte Carlo stack: another seed gives another estimate.
    let m = example("three_interfaces");
    let run = |seed: &str| {
        json_out(&[
            "eval",
            &m,
            "--wi",
            "0.3,0.1,0.9",
            "--wo",
            "-0.2,0.4,0.8",
            "--samples",
            "64",
            "--seed",
            seed,
            "--json",
        ])
    };
    assert_ne!(run("1")["f"], run("2")["f"]);
}

#[test]
fn eval_text() {
    let m = example("coated_diffuse");
    let o = layered(&[
        "eval",
        &m,
        "--wi",
        "0,0,1",
        "--wo",
        "0.5,0,0.8",
        "--samples",
        "64",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.starts_with("f = "), "{}", o.stdout);
    assert!(o.stdout.contains("64 samples"), "{}", o.stdout);
}

#[test]
fn albedo_json() {
    let m = example("coated_diffuse");
    let v = json_out(&[
        "albedo",
        &m,
        "--wi",
        "0.2,0,1",
        "--samples",
        "4000",
        "--seed",
        "3",
        "--json",
    ]);
    let r = rgb(&v, "reflect");
    let t = rgb(&v, "transmit");
    let se = rgb(&v, "stderr");
    let ser = rgb(&v, "stderr_reflect");
    let set = rgb(&v, "stderr_transmit");
    common_keys(&v, 4000, 3);
    assert!(v["cap_hits"].as_u64().is_some(), "{v}");
    for c in 0..3 {
        // An opaque base transmits nothing; a coated 0.8 diffuse reflects a good part, at most 1.
        assert_eq!(t[c], 0.0, "{v}");
        assert_eq!(set[c], 0.0, "{v}");
        assert!(r[c] > 0.3 && r[c] <= 1.0 + 5.0 * ser[c], "{v}");
        assert!(se[c] > 0.0 && se[c] < 0.05, "{v}");
    }

    // A lone rough dielectric boundary conserves energy: reflect + transmit = 1.
    let f = temp_file(
        "glass.json",
        r#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}]}"#,
    );
    let v = json_out(&[
        "albedo",
        &f,
        "--wi",
        "0.3,0,1",
        "--samples",
        "4000",
        "--json",
    ]);
    let (r, t) = (rgb(&v, "reflect"), rgb(&v, "transmit"));
    common_keys(&v, 4000, 0);
    for c in 0..3 {
        assert!(
            r[c] > 0.01 && r[c] < 0.2,
            "Fresnel reflectance of glass near normal: {v}"
        );
        assert!((r[c] + t[c] - 1.0).abs() < 0.03, "{v}");
    }
}

#[test]
fn albedo_text() {
    let m = example("coated_conductor");
    let o = layered(&["albedo", &m, "--wi", "0,0,1", "--samples", "100"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("reflect") && o.stdout.contains("transmit"),
        "{}",
        o.stdout
    );
}

#[test]
fn pdf_json() {
    for name in ["coated_diffuse", "coated_conductor", "three_interfaces"] {
        let m = example(name);
        let v = json_out(&[
            "pdf",
            &m,
            "--wi",
            "0.3,0.1,0.9",
            "--wo",
            "-0.2,0.4,0.8",
            "--samples",
            "8",
            "--seed",
            "5",
            "--json",
        ]);
        let p = v["pdf"].as_f64().unwrap_or_else(|| panic!("pdf: {v}"));
        assert!(p.is_finite() && p > 0.0, "{name}: {v}");
        assert!(
            v["stderr"].as_f64().is_some_and(|s| s >= 0.0),
            "{name}: {v}"
        );
        common_keys(&v, 8, 5);
    }
    let m = example("coated_diffuse");
    let o = layered(&["pdf", &m, "--wi", "0,0,1", "--wo", "0,0,1"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.starts_with("pdf = "), "{}", o.stdout);
}

#[test]
fn describe_shows_the_issue_12_fields() {
    let path = temp_file(
        "describe12.json",
        r#"{"layers": [
            {"interface": "dielectric", "ior": 1.5, "alpha": 0.3, "multiple_scattering": true,
             "coverage": 0.4, "thin_film": {"thickness_nm": 200, "ior": 1.33}, "normal_map": 2},
            {"interface": "conductor", "eta": 1, "k": 1, "alpha": 0.1}
        ]}"#,
    );
    let o = layered(&["describe", &path, "--texel", "2=0.5,0,0.866"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    for needle in [
        "multiple scattering (energy conserving)",
        "thin film 200 nm of IOR 1.33",
        "normal map tilted to (0.500, 0.000, 0.866) (microfacet-based",
        "coverage 0.4",
    ] {
        assert!(
            o.stdout.contains(needle),
            "missing {needle:?} in:\n{}",
            o.stdout
        );
    }
}

#[test]
fn describe_prints_the_resolved_stack() {
    let path = temp_file(
        "describe.json",
        r#"{"two_sided": true, "layers": [
            {"interface": "null"},
            {"interface": "dielectric", "ior": 1.5, "alpha": 0},
            {"medium": {"thickness": 0, "sigma_t": 1, "albedo": 0.5}},
            {"medium": {"thickness": 1, "sigma_t": [1, 2, 3], "albedo": 0.9, "g": 0.2}},
            {"interface": "diffuse", "albedo": 0.8},
            {"interface": "conductor", "eta": 1, "k": 1, "alpha": 0.1}
        ]}"#,
    );
    let o = layered(&["describe", &path]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    for needle in [
        "2 interface(s)",
        "layer 0: null or index-matched interface, gaps around it merged",
        "layer 1: interface 0, dielectric, IOR 1 above / 1.5 below, smooth (delta lobes)",
        "layer 2: empty medium",
        "layer 3: medium in gap 1",
        "layer 4: interface 1, diffuse, under IOR 1.5, Lambertian",
        "layers 5..: below the opaque base",
    ] {
        assert!(
            o.stdout.contains(needle),
            "missing {needle:?} in:\n{}",
            o.stdout
        );
    }
    let single = layered(&[
        "describe",
        &temp_file(
            "single.json",
            r#"{"layers": [{"interface": "dielectric", "ior": 1.3, "alpha": 0.2}]}"#,
        ),
    ]);
    assert!(single.stdout.contains("closed form"), "{}", single.stdout);
}

#[test]
fn two_sided_materials_shade_from_below() {
    let one = temp_file(
        "one_sided.json",
        r#"{"layers": [{"interface": "diffuse", "albedo": 0.5}]}"#,
    );
    let two = temp_file(
        "two_sided.json",
        r#"{"two_sided": true, "layers": [{"interface": "diffuse", "albedo": 0.5}]}"#,
    );
    let f = |p: &str| {
        rgb(
            &json_out(&["eval", p, "--wi", "0,0,-1", "--wo", "0.3,0,-1", "--json"]),
            "f",
        )
    };
    assert_eq!(f(&one), [0.0; 3]);
    let v = f(&two);
    assert!((v[0] - 0.5 / std::f64::consts::PI).abs() < 1e-6, "{v:?}");
    assert_fails(
        &[
            "eval",
            &temp_file(
                "bad_two.json",
                r#"{"two_sided": 1, "layers": [{"interface": "null"}]}"#,
            ),
            "--wi",
            "0,0,1",
            "--wo",
            "0,0,1",
        ],
        &["two_sided", "true or false"],
    );
}
