//! The `case` tool: a short interleaved run prints one row per estimator with a mean, a
//! relative variance and an efficiency ratio per channel (the first estimator's ratio is 1),
//! and bad input exits with status 2 and a message instead of a panic.

use std::process::Command;

fn case(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_case"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .expect("run case")
}

#[test]
fn prints_a_row_per_estimator() {
    let out = case(&[
        "bench/materials/pbrt_coated_diffuse.json",
        "30,0,45,90",
        "--paths",
        "500",
        "--rounds",
        "2",
        "--estimators",
        "random_walk,unidirectional,bidirectional",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{text}");
    for (row, name) in rows
        .iter()
        .zip(["random_walk", "unidirectional", "bidirectional"])
    {
        let fields: Vec<&str> = row.split(" | ").collect();
        assert!(fields[0].starts_with(name), "{row}");
        assert_eq!(fields.len(), 4, "{row}");
        for ch in &fields[1..] {
            let v: Vec<f64> = ch.split(' ').map(|x| x.parse().unwrap()).collect();
            assert!(
                v[0] > 0.0 && v[1] > 0.0 && v[2] > 0.0 && v.iter().all(|x| x.is_finite()),
                "{row}"
            );
        }
    }
    let first: Vec<&str> = rows[0].split(" | ").collect();
    for ch in &first[1..] {
        assert_eq!(ch.split(' ').nth(2), Some("1.000"), "{}", rows[0]);
    }
}

#[test]
fn bad_input_exits_with_a_message() {
    for args in [
        vec!["no_such_file.json", "0,0,0,0"],
        vec!["bench/materials/pbrt_coated_diffuse.json", "30,0,45"],
        vec!["bench/materials/pbrt_coated_diffuse.json", "30,0,45,x"],
        vec![
            "bench/materials/pbrt_coated_diffuse.json",
            "0,0,0,0",
            "--estimators",
            "nope",
        ],
        vec![
            "bench/materials/pbrt_coated_diffuse.json",
            "0,0,0,0",
            "--paths",
            "0",
        ],
        vec![
            "bench/materials/pbrt_coated_diffuse.json",
            "0,0,0,0",
            "--rounds",
        ],
    ] {
        let out = case(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).starts_with("case: "),
            "{args:?}"
        );
    }
}
