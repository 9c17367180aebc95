//! Irradiance volumes: ambient cubes from the solved scene against closed forms and a path
//! tracer, the red wall's colour on the faces toward it, voxels inside solids filled, and the
//! files the game loads.

use crate::helpers::*;
use bevy_radiosity::bake::irradiance_volume::{FACES, voxel_centre};
use bevy_radiosity::bake::{BakeSettings, Baked, ReadOuts, VolumeBox, bake_with};
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::{DVec3, UVec3};
use std::f64::consts::PI;
use std::ops::ControlFlow;

fn bake_volumes(scene: &ImportedScene, settings: &BakeSettings, volumes: &[VolumeBox]) -> Baked {
    bake_with(
        scene,
        settings,
        ReadOuts {
            probes: &[],
            volumes,
        },
        |_| ControlFlow::Continue(()),
    )
    .unwrap()
}

#[test]
fn every_face_of_every_voxel_in_a_closed_glowing_box_reads_the_closed_form() {
    // Uniform emission L and albedo ρ: E = πL / (1 − ρ) at every point, facing anywhere, so
    // every face stores E / π = L / (1 − ρ).
    let (radiance, albedo) = (1.0, 0.5);
    let scene =
        bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(albedo), DVec3::splat(radiance));
    let imported = import("volume-box", &scene, &[]);
    let volume = VolumeBox {
        resolution: Some(UVec3::new(3, 2, 4)),
        rays: Some(256),
        ..VolumeBox::axis_aligned("inside", DVec3::splat(0.1), DVec3::splat(0.9))
    };
    let baked = bake_volumes(&imported, &quick_settings(), &[volume]);
    let truth = radiance / (1.0 - albedo);
    let baked_volume = &baked.volumes[0];
    assert_eq!(baked_volume.voxels.len(), 24);
    assert_eq!(baked_volume.inside_solid, 0);
    assert_eq!(baked.report.volume_voxels, 24);
    for faces in &baked_volume.voxels {
        for e in faces {
            assert!((e.x - truth).abs() < 0.01 * truth, "{e} vs {truth}");
        }
    }
}

/// The Cornell box (red wall on +x, green on x = 0) and a volume filling most of its air.
fn cornell_volume(rays: usize) -> (bevy_radiosity::core::scene::Scene, Baked) {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let imported = import("volume-cornell", &scene, &[]);
    let volume = VolumeBox {
        resolution: Some(UVec3::new(4, 3, 4)),
        rays: Some(rays),
        ..VolumeBox::axis_aligned(
            "air",
            DVec3::new(0.02, 0.02, 0.02),
            DVec3::new(0.53, 0.53, 0.54),
        )
    };
    let baked = bake_volumes(&imported, &BakeSettings::default(), &[volume]);
    (scene, baked)
}

#[test]
fn voxels_beside_the_red_wall_read_it_on_the_faces_toward_it_and_match_a_path_tracer() {
    use bevy_radiosity::scenes::reference::PathTracer;
    let (scene, baked) = cornell_volume(1024);
    let volume = &baked.volumes[0];
    let r = volume.resolution;
    let redness = |e: DVec3| e.x / e.y;
    let tracer = PathTracer::new(&scene);
    let (mut worst, mut squares, mut count) = (0.0f64, 0.0, 0);
    let (mut least_redder, mut mean_redder) = (f64::INFINITY, 0.0);
    for z in 0..r.z {
        for y in 0..r.y {
            for x in 0..r.x {
                let voxel = UVec3::new(x, y, z);
                let faces = volume.voxels[((z * r.y + y) * r.x + x) as usize];
                let p = voxel_centre(&volume.world_from_volume, r, voxel);
                // In the column nearest the red wall (x ≈ 0.47 m), the +X face (light from +x,
                // the red wall's side) reads a redder light than the −X face (from the green
                // wall's side; it also sees the ceiling's light, white, at a grazing angle).
                // Least so behind the tall block, whose side the red wall lights.
                if x == r.x - 1 {
                    let ratio = redness(faces[0]) / redness(faces[1]);
                    least_redder = least_redder.min(ratio);
                    mean_redder += ratio / (r.y * r.z) as f64;
                }
                // Every fourth voxel against path-traced irradiance (2¹⁸ paths a face, each within 1%
                // standard error).
                if (x + y + z) % 4 != 0 {
                    continue;
                }
                let traced: Vec<(f64, f64)> = FACES
                    .iter()
                    .enumerate()
                    .map(|(face, normal)| {
                        let (e, error) =
                            tracer.irradiance(p, *normal, u32::MAX, 1 << 18, 7 + face as u64);
                        (e.element_sum() / PI, error / PI)
                    })
                    .collect();
                // Errors relative to the voxel's light, the mean over its faces: a face looking
                // out of the open front holds little, and its error counts for what it adds.
                let level = traced.iter().map(|t| t.0).sum::<f64>() / 6.0;
                if level == 0.0 {
                    // Inside the tall block, where no path leaves: the volume fills it from
                    // the air around it (the test below).
                    continue;
                }
                for (face, (truth, error)) in traced.into_iter().enumerate() {
                    assert!(error < 0.005 * level, "{error} at {p}");
                    let baked = faces[face].element_sum();
                    let relative = (baked - truth) / level;
                    squares += relative * relative;
                    count += 1;
                    worst = worst.max(relative.abs());
                }
            }
        }
    }
    let rms = (squares / count as f64).sqrt();
    eprintln!(
        "beside the red wall, +X over −X: {mean_redder:.2}× the redness, at least {least_redder:.2}×"
    );
    assert!(
        least_redder > 1.1 && mean_redder > 3.0,
        "{least_redder} {mean_redder}"
    );
    eprintln!(
        "{count} faces against the path tracer: RMS {:.2}%, worst {:.2}%",
        100.0 * rms,
        100.0 * worst
    );
    // Measured 0.67% and 2.59% (the worst at a voxel 8 cm from the open front and the green
    // wall, where the element field the hits read is least accurate).
    assert!(rms < 0.015 && worst < 0.04, "RMS {rms}, worst {worst}");
}

#[test]
fn a_voxel_inside_a_block_is_filled_from_the_air_around_it() {
    // A column of two voxels through the tall block (0.33 m high): at y = 0.15 inside it, at
    // y = 0.45 in the air above.
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let imported = import("volume-block", &scene, &[]);
    let corners: Vec<DVec3> = scene
        .surfaces
        .iter()
        .filter(|s| s.name.starts_with("tall_block"))
        .flat_map(|s| s.vertices.clone())
        .collect();
    let centre = corners.iter().copied().sum::<DVec3>() / corners.len() as f64;
    let volume = VolumeBox {
        resolution: Some(UVec3::new(1, 2, 1)),
        rays: Some(256),
        ..VolumeBox::axis_aligned(
            "through",
            DVec3::new(centre.x - 0.02, 0.0, centre.z - 0.02),
            DVec3::new(centre.x + 0.02, 0.6, centre.z + 0.02),
        )
    };
    let baked = bake_volumes(&imported, &quick_settings(), &[volume]);
    let v = &baked.volumes[0];
    assert_eq!(v.inside_solid, 1, "the lower voxel");
    assert_eq!(baked.report.volume_voxels_inside_solids, 1);
    // Its light is the voxel above's, not the block's dark inside.
    assert_eq!(v.voxels[0], v.voxels[1]);
    assert!(v.voxels[1].iter().all(|e| e.element_sum() > 0.0));
}

#[test]
fn the_cli_writes_each_volume_as_a_3d_ktx2_the_manifest_names() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let glb = write_glb(
        "volume-cli",
        &bevy_radiosity::io::gltf_export::from_scene(&scene, &[]),
    );
    let out = glb.parent().unwrap().join("out");
    let (glb, out) = (glb.to_str().unwrap(), out.to_str().unwrap());
    let (code, _, stderr) = radiosity(&[
        "bake",
        glb,
        "--out",
        out,
        "--quiet",
        "--patch-size",
        "0.25",
        "--final-gather",
        "0",
        "--irradiance-volume",
        "0.05,0.05,0.05,0.5,0.5,0.5",
        "--irradiance-volume-resolution",
        "2,3,4",
        "--irradiance-volume-rays",
        "64",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let out = std::path::Path::new(out);
    let manifest: bevy_radiosity::io::manifest::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let [volume] = manifest.irradiance_volumes.as_slice() else {
        panic!("{:?}", manifest.irradiance_volumes);
    };
    assert_eq!(volume.resolution, [2, 3, 4]);
    assert_eq!(volume.translation, [0.275, 0.275, 0.275]);
    assert_eq!(volume.scale, [0.45, 0.45, 0.45]);
    assert_eq!(volume.rotation, [0.0, 0.0, 0.0, 1.0]);
    let bytes = std::fs::read(out.join(&volume.file)).unwrap();
    let (size, texels) = bevy_radiosity::io::ktx2::read_ktx2_texels(&bytes).unwrap();
    assert_eq!(size, [2, 6, 12]);
    assert!(
        texels
            .iter()
            .all(|t| t.is_finite() && t.min_element() >= 0.0)
    );
    assert!(texels.iter().any(|t| t.element_sum() > 0.0));
    // A box with min above max is refused before any work.
    let (code, _, stderr) = radiosity(&[
        "bake",
        glb,
        "--out",
        "/nonexistent/never-written",
        "--irradiance-volume",
        "0.5,0,0,0.1,1,1",
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("min below its max"), "{stderr}");
}
