//! The `radiosity form-factor` command, and the solver flags of `solve`, end to end through the
//! binary.

use std::process::Command;

fn radiosity(args: &[&str]) -> (i32, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_radiosity"))
        .args(args)
        .output()
        .unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8(output.stdout).unwrap(),
        String::from_utf8(output.stderr).unwrap(),
    )
}

fn write(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("radiosity-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

const C11: &str =
    r#"{"from": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]], "to": [[0,0,1],[0,1,1],[1,1,1],[1,0,1]]}"#;

#[test]
fn every_method_prints_one_json_object_with_the_c11_value() {
    let path = write("c11.json", C11);
    let truth = bevy_radiosity::core::formfactor::closed_form::parallel_rectangles(1.0, 1.0, 1.0);
    for method in ["dome", "hemicube", "raycast", "analytic"] {
        let (code, stdout, stderr) = radiosity(&["form-factor", &path, "--method", method]);
        assert_eq!(code, 0, "{method}: {stderr}");
        assert_eq!(stdout.trim().lines().count(), 1);
        let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(json["method"], method);
        let value = json["value"].as_f64().unwrap();
        assert!((value - truth).abs() / truth < 0.01, "{method}: {value}");
        assert!(json["seconds"].as_f64().unwrap() >= 0.0);
    }
}

#[test]
fn settings_flags_are_honoured() {
    let path = write("c11-flags.json", C11);
    let (code, stdout, _) = radiosity(&[
        "form-factor",
        &path,
        "--dome-frequency",
        "8",
        "--samples",
        "4",
    ]);
    assert_eq!(code, 0);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["samples"], 4);
    assert_eq!(json["resolution"], 20 * 8 * 8 / 2);
    let (code, stdout, _) = radiosity(&[
        "form-factor",
        &path,
        "--method",
        "hemicube",
        "--hemicube-resolution",
        "16",
    ]);
    assert_eq!(code, 0);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["resolution"], 3 * 16 * 16);
}

#[test]
fn occluders_reduce_the_value() {
    let path = write(
        "occluded.json",
        r#"{"from": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]], "to": [[0,0,1],[0,1,1],[1,1,1],[1,0,1]],
            "occluders": [[[-1,-1,0.5],[-1,2,0.5],[2,2,0.5],[2,-1,0.5]]]}"#,
    );
    let (code, stdout, _) = radiosity(&["form-factor", &path]);
    assert_eq!(code, 0);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["value"].as_f64().unwrap(), 0.0);
    let (code, _, stderr) = radiosity(&["form-factor", &path, "--method", "analytic"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("occlusion"), "{stderr}");
}

#[test]
fn bad_input_exits_non_zero_with_one_line() {
    let cases = [
        ("broken.json", r#"{"from": [[0,0,0],[1,0,0]"#, "EOF"),
        (
            "degenerate.json",
            r#"{"from": [[0,0,0],[1,0,0],[2,0,0]], "to": [[0,0,1],[0,1,1],[1,1,1]]}"#,
            "degenerate",
        ),
        (
            "nan.json",
            r#"{"from": [[0,0,0],[1,0,0],[1,1,0]], "to": [[0,0,1],[0,1,1],[1e999,1,1]]}"#,
            "",
        ),
        (
            "unknown.json",
            r#"{"from": [[0,0,0],[1,0,0],[1,1,0]], "to": [[0,0,1],[0,1,1],[1,1,1]], "extra": 1}"#,
            "unknown field",
        ),
    ];
    for (name, text, expected) in cases {
        let path = write(name, text);
        let (code, stdout, stderr) = radiosity(&["form-factor", &path]);
        assert_ne!(code, 0, "{name}");
        assert!(stdout.is_empty(), "{name}: {stdout}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{name}: {stderr}");
        assert!(stderr.starts_with("error: "), "{name}: {stderr}");
        assert!(stderr.contains(expected), "{name}: {stderr}");
    }
    let (code, _, stderr) = radiosity(&["form-factor", "/nonexistent/pair.json"]);
    assert_ne!(code, 0);
    assert_eq!(stderr.trim_end().lines().count(), 1);
}

#[test]
fn the_dome_command_reports_its_statistics() {
    let (code, stdout, _) = radiosity(&["dome", "--frequency", "16"]);
    assert_eq!(code, 0);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((json["exact_sum"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!((json["raw_centre_rule_sum"].as_f64().unwrap() - 1.0).abs() < 1e-3);
    assert!(json["max_min_area_ratio"].as_f64().unwrap() > 1.0);
}

#[test]
fn the_small_receiver_options_reach_the_solver_and_bad_values_are_refused() {
    // A unit emitter facing a grey unit square at distance 1.
    let scene = write(
        "pair-scene.json",
        r#"{"surfaces": [
            {"name": "light", "vertices": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]],
             "albedo": [0,0,0], "emission": [1,1,1]},
            {"name": "grey", "vertices": [[0,0,1],[0,1,1],[1,1,1],[1,0,1]],
             "albedo": [0.5,0.5,0.5], "emission": [0,0,0]}]}"#,
    );
    let report = write("pair-report.json", "");
    let (code, _, stderr) = radiosity(&[
        "solve",
        &scene,
        "--small-receiver-cells",
        "4",
        "--reciprocal-near-field",
        "--report",
        &report,
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["settings"]["dome"]["small_receiver_cells"], 4.0);
    assert_eq!(r["settings"]["reciprocal_near_field"], true);
    assert!(r["energy_relative_error"].as_f64().unwrap() < 1e-9);
    for bad in ["-1", "nan", "inf"] {
        let flag = format!("--small-receiver-cells={bad}");
        let (code, stdout, stderr) = radiosity(&["solve", &scene, &flag, "--quiet"]);
        assert_ne!(code, 0, "{bad}");
        assert!(stdout.is_empty());
        assert!(stderr.contains("finite number"), "{bad}: {stderr}");
    }
}
