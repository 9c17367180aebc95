//! The progress callback: a cancelled bake writes nothing; previews leave the result unchanged.

use crate::common::snapshot;
use crate::helpers::*;
use bevy_radiosity::bake::{Baked, bake};
use bevy_radiosity::io::gltf_import::load;
use std::ops::ControlFlow;
use std::path::PathBuf;

#[test]
fn a_cancelled_bake_writes_nothing_and_leaves_the_previous_files_byte_identical() {
    // What the plugin's CancelBake does: the progress callback breaks, `bake` returns Cancelled,
    // and only a finished bake renders and writes files.
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let dir = temp_dir("cancel");
    let mut settings = quick_settings();
    settings.solver.convergence = 1e-2;
    let first = run(&imported, &settings, &[]);
    let files = bevy_radiosity::io::output::render_bake_files(
        &imported,
        &first,
        &settings,
        Default::default(),
    )
    .unwrap();
    bevy_radiosity::io::output::write_bake_files(&dir, &files).unwrap();
    let before = snapshot(&dir);
    let mut shots = 0;
    settings.texels_per_unit = Some(32.0); // a different bake, so a write would show
    let result = bake(&imported, &settings, &[], |p| {
        if let bevy_radiosity::bake::BakeProgress::Shot(_) = p {
            shots += 1;
        }
        if shots >= 5 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert!(matches!(
        result,
        Err(bevy_radiosity::bake::BakeError::Cancelled)
    ));
    assert_eq!(shots, 5);
    assert_eq!(snapshot(&dir), before);
    // A cancel during the final gather is heard after the batch it arrives in.
    settings.final_gather_rays = 4;
    let mut batches = Vec::new();
    let result = bake(&imported, &settings, &[], |p| {
        if let bevy_radiosity::bake::BakeProgress::Gather { done, total } = p {
            batches.push((done, total));
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    });
    assert!(matches!(
        result,
        Err(bevy_radiosity::bake::BakeError::Cancelled)
    ));
    assert_eq!(batches.len(), 1);
    assert!(
        batches[0].0 > 0 && batches[0].0 < batches[0].1,
        "{batches:?}"
    );
}

#[test]
fn previews_show_the_solve_so_far_and_do_not_change_the_result() {
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    // Shots one at a time (the box's default) and in batches, which a preview may stop in.
    let mut batched = quick_settings();
    batched.solver.batch_shots = 4;
    for settings in [quick_settings(), batched] {
        previews_do_not_change(&imported, settings);
    }
}

fn previews_do_not_change(
    imported: &bevy_radiosity::io::gltf_import::ImportedScene,
    settings: bevy_radiosity::bake::BakeSettings,
) {
    let plain = run(imported, &settings, &[]);
    let mut with_previews = settings;
    with_previews.preview_every_shots = 10;
    let mut previews: Vec<(usize, f64)> = Vec::new();
    let mut shots = 0;
    let previewed = bake(imported, &with_previews, &[], |p| {
        match p {
            bevy_radiosity::bake::BakeProgress::Shot(s) => shots = s.shots,
            bevy_radiosity::bake::BakeProgress::Preview(lightmaps) => {
                assert_eq!(lightmaps.len(), plain.lightmaps.len());
                let mut sum = 0.0;
                for (preview, last) in lightmaps.iter().zip(&plain.lightmaps) {
                    assert_eq!(preview.lightmap.width, last.lightmap.width);
                    assert_eq!(preview.lightmap.height, last.lightmap.height);
                    assert_eq!(preview.primitives, last.primitives);
                    assert!(preview.lightmap.texels.iter().all(|t| t.is_finite()));
                    sum += preview
                        .lightmap
                        .texels
                        .iter()
                        .map(|t| t.element_sum())
                        .sum::<f64>();
                }
                previews.push((shots, sum));
            }
            _ => {}
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    // Byte-identical with and without previews.
    for (a, b) in previewed.lightmaps.iter().zip(&plain.lightmaps) {
        assert_eq!(a.lightmap, b.lightmap);
    }
    assert_eq!(previewed.report.shots, plain.report.shots);
    // One preview every 10 shots, at 10, 20, ...
    assert_eq!(previews.len(), (plain.report.shots - 1) / 10);
    assert!(
        previews
            .iter()
            .enumerate()
            .all(|(k, (s, _))| *s == 10 * (k + 1))
    );
    // With the ambient term the first preview is already about as bright as the result (the
    // ambient term is an estimate, not exact: within 25%), and the previews approach the result.
    let total = |b: &Baked| -> f64 {
        b.lightmaps
            .iter()
            .map(|l| {
                l.lightmap
                    .texels
                    .iter()
                    .map(|t| t.element_sum())
                    .sum::<f64>()
            })
            .sum()
    };
    let last = total(&plain);
    let first = previews[0].1;
    assert!((first / last - 1.0).abs() < 0.25, "{first} vs {last}");
    let final_preview = previews.last().unwrap().1;
    assert!(
        (final_preview / last - 1.0).abs() <= (first / last - 1.0).abs() + 1e-3,
        "{final_preview} vs {last}"
    );
}
