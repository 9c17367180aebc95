//! Bakes driven through the `radiosity` CLI: bad input, flags, determinism, probes and reports.

use crate::common::snapshot;
use crate::helpers::*;
use bevy_radiosity::io::gltf_import::load;
use std::path::PathBuf;

#[test]
fn a_broken_gltf_is_a_one_line_error_and_keeps_the_previous_outputs() {
    let dir = temp_dir("broken");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("manifest.json"), "previous").unwrap();
    let garbage = dir.join("garbage.glb");
    std::fs::write(&garbage, b"glTF\x02\0\0\0 this is not a glb").unwrap();
    let text = dir.join("bad.gltf");
    std::fs::write(&text, "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [{\"primitives\": [{\"attributes\": {\"POSITION\": 7}}]}]").unwrap();
    for path in [garbage, text, dir.join("missing.glb")] {
        let (code, stdout, stderr) = radiosity(&[
            "bake",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert_ne!(code, 0, "{}", path.display());
        assert!(stdout.is_empty());
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: "), "{stderr}");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.json")).unwrap(),
        "previous"
    );
}

#[test]
fn the_nodal_rule_flag_is_honoured_and_conserving_is_the_element_lit_default() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("nodal-rule");
    let bake = |rule: Option<&str>| {
        let out = dir.join(rule.unwrap_or("default"));
        let mut args = vec![
            "bake",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--converge",
            "1e-2",
            "--direct-light",
            "elements",
            "--quiet",
        ];
        if let Some(rule) = rule {
            args.extend(["--nodal-rule", rule]);
        }
        let (code, _, stderr) = radiosity(&args);
        assert_eq!(code, 0, "{stderr}");
        // The kept state records the settings as asked (a rule named or left to the default),
        // so the comparison is of what the game loads.
        let mut files = snapshot(&out);
        files.retain(|(name, _)| name != "bake_state.bin");
        files
    };
    let default = bake(None);
    assert_eq!(default, bake(Some("conserving")));
    assert_ne!(default, bake(Some("gradient")));
    assert_ne!(default, bake(Some("mean")));
}

#[test]
fn two_bakes_write_byte_identical_files_whatever_the_thread_count() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("determinism");
    let mut listings = Vec::new();
    let mut adaptive = Vec::new();
    let mut gathered = Vec::new();
    let mut cached = Vec::new();
    for threads in ["1", "2"] {
        for (mode, gather, scope, into) in [
            ("uniform", "0", "everywhere", &mut listings),
            ("adaptive", "0", "everywhere", &mut adaptive),
            ("uniform", "16", "everywhere", &mut gathered),
            ("uniform", "16", "cache", &mut cached),
        ] {
            let out = dir.join(format!("{mode}-{gather}-{scope}-{threads}"));
            let (code, _, stderr) = radiosity(&[
                "bake",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--converge",
                "1e-2",
                "--threads",
                threads,
                "--subdivision",
                mode,
                "--final-gather",
                gather,
                "--final-gather-scope",
                scope,
                "--quiet",
            ]);
            assert_eq!(code, 0, "{stderr}");
            into.push(snapshot(&out));
        }
    }
    // Refinement and the final gather too are deterministic, and they change the result.
    assert_eq!(adaptive[0], adaptive[1]);
    assert_ne!(adaptive[0], listings[0]);
    assert_eq!(gathered[0], gathered[1]);
    assert_ne!(gathered[0], listings[0]);
    assert_eq!(cached[0], cached[1]);
    assert_ne!(cached[0], gathered[0]);
    // A page's KTX2 and PNG, the glb and the manifest at least.
    assert!(listings[0].len() >= 2 + 2, "{} files", listings[0].len());
    assert!(listings[0].iter().all(|(name, _)| !name.contains(".tmp")));
    assert_eq!(listings[0], listings[1]);
    // The manifest names every lightmap, and the glb carries TEXCOORD_1.
    let out = dir.join("uniform-0-everywhere-1");
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.lightmaps.len(), 8);
    // Packed into one atlas page, each entry its own rectangle of it.
    let page = bevy_radiosity::io::output::read_lightmap(&out.join(&manifest.lightmaps[0].file));
    let page = page.unwrap();
    for entry in &manifest.lightmaps {
        assert_eq!(entry.file, manifest.lightmaps[0].file);
        let [x, y] = entry.offset;
        assert!(x + entry.width <= page.width && y + entry.height <= page.height);
        let [u0, v0, u1, v1] = entry.uv_rect;
        assert!(
            (u0 * page.width as f32 - x as f32).abs() < 1e-3,
            "{entry:?}"
        );
        assert!(
            (v0 * page.height as f32 - y as f32).abs() < 1e-3,
            "{entry:?}"
        );
        assert!((v1 * page.height as f32 - (y + entry.height) as f32).abs() < 1e-3);
        assert!(u1 > u0 && out.join(&entry.preview).exists());
    }
    let glb = load(&out.join("lightmapped.glb")).unwrap();
    assert_eq!(glb.instances.len(), 8);
    assert!(
        glb.instances
            .iter()
            .flat_map(|i| &i.primitives)
            .all(|p| p.uv1.is_some())
    );
}

#[test]
fn the_bake_command_writes_probes_and_a_report() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("probes-cli");
    let probes = dir.join("points.json");
    std::fs::write(
        &probes,
        r#"[{"p": [0.28, 0.0, 0.28], "n": [0, 1, 0]}, {"p": [0.28, 0.3, 0.28], "n": [0, 1, 0]}]"#,
    )
    .unwrap();
    let (out, report, probes_out) = (
        dir.join("out"),
        dir.join("report.json"),
        dir.join("probes_out.json"),
    );
    let (code, stdout, stderr) = radiosity(&[
        "bake",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--converge",
        "1e-2",
        "--report",
        report.to_str().unwrap(),
        "--probes",
        probes.to_str().unwrap(),
        "--probes-out",
        probes_out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let printed: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(printed, written);
    for key in [
        "meshes",
        "triangles",
        "patches",
        "elements",
        "texels",
        "shots",
        "unshot_fraction",
        "stop",
        "energy",
        "seconds",
    ] {
        assert!(!written[key].is_null(), "report lacks {key}");
    }
    assert_eq!(written["stop"], "converged");
    let answers: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&probes_out).unwrap()).unwrap();
    let floor = &answers[0];
    let e: Vec<f64> = floor["irradiance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(e.len() == 3 && e.iter().all(|c| *c > 0.0), "{floor}");
    assert!(
        answers[1]["irradiance"].is_null() && answers[1]["error"].is_string(),
        "{}",
        answers[1]
    );
}

#[test]
fn a_generated_level_bakes_to_byte_identical_files_on_one_and_two_threads() {
    // Four rooms, 16 meshes, textured floors and a sun (`scenes::level`): every phase runs in
    // parallel on it (unwraps of separate atlases included, and the solve's shots in batches
    // of 4), and none may change a byte. Metre patches keep the solve short.
    let level = bevy_radiosity::scenes::level::level(2, 2);
    let scene = write_glb("level", &level);
    let dir = temp_dir("level-threads");
    let listings: Vec<_> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.join(format!("threads-{threads}"));
            let (code, _, stderr) = radiosity(&[
                "bake",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--converge",
                "1e-2",
                "--patch-size",
                "1",
                "--batch-shots",
                "4",
                "--threads",
                threads,
                "--quiet",
            ]);
            assert_eq!(code, 0, "{stderr}");
            snapshot(&out)
        })
        .collect();
    // The 16 meshes' lightmaps on one atlas page: its KTX2 and PNG, the glb, the manifest and
    // the kept state.
    assert_eq!(listings[0].len(), 2 + 3, "{} files", listings[0].len());
    assert_eq!(listings[0], listings[1]);
}

#[test]
fn exr_lightmaps_are_written_where_asked_and_hold_the_ktx2s_light() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("exr");
    for exr in [false, true] {
        let out = dir.join(format!("exr-{exr}"));
        let mut args = vec![
            "bake",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quality",
            "draft",
            "--quiet",
        ];
        if exr {
            args.push("--exr");
        }
        let (code, _, stderr) = radiosity(&args);
        assert_eq!(code, 0, "{stderr}");
        let manifest: bevy_radiosity::io::output::Manifest =
            serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
        let mut pages: Vec<&str> = manifest.lightmaps.iter().map(|e| e.file.as_str()).collect();
        pages.sort_unstable();
        pages.dedup();
        for entry in &manifest.lightmaps {
            // The game's lightmap is the KTX2 whatever was asked.
            assert!(entry.file.ends_with(".ktx2"), "{}", entry.file);
            let shipped = bevy_radiosity::io::output::read_lightmap(&out.join(&entry.file));
            let shipped = shipped.unwrap();
            match (&entry.exr, exr) {
                (None, false) => {}
                (Some(path), true) => {
                    let half = bevy_radiosity::io::output::read_exr(&out.join(path)).unwrap();
                    assert_eq!((half.width, half.height), (shipped.width, shipped.height));
                    // Both hold the same light, each to its format's precision (RGB9E5: within
                    // 1/256 of a texel's largest channel; half floats finer).
                    for (a, b) in half.texels.iter().zip(&shipped.texels) {
                        let scale = a.max_element().max(b.max_element()).max(1e-6);
                        assert!((*a - *b).abs().max_element() <= scale / 256.0, "{a} {b}");
                    }
                }
                other => panic!("--exr {exr}: {other:?}"),
            }
        }
        let exrs = std::fs::read_dir(out.join("lightmaps"))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "exr")
            })
            .count();
        assert_eq!(exrs, if exr { pages.len() } else { 0 });
    }
}
