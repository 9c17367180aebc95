//! The plugin end to end, rendered headless (Mesa lavapipe in CI): bake in the app, apply, render,
//! read pixels back.
#![cfg(feature = "bevy")]

mod common;

use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::prelude::*;
use bevy_radiosity::bevy::demo::{CaptureFrame, Captured, DemoOptions, demo_app};
use bevy_radiosity::bevy::plugin::{
    BakeLightmap, BakeLightmaps, BakeStatus, CancelBake, RadiositySettings,
};
use bevy_radiosity::core::scene::{Scene, Surface};
use bevy_radiosity::io::gltf_export::{ExportLight, from_scene, glb_bytes};
use common::snapshot;
use glam::DVec3;
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("radiosity-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Steps the app until `done` holds (panics after `limit`).
fn run_until(app: &mut App, limit: Duration, what: &str, mut done: impl FnMut(&mut World) -> bool) {
    let start = Instant::now();
    while !done(app.world_mut()) {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        app.update();
    }
}

fn frames(app: &mut App, n: usize) {
    for _ in 0..n {
        app.update();
    }
}

/// Steps the app until a capture shows more than the clear colour (shader pipelines compile in the
/// background, slowly on a software rasterizer; until then nothing is drawn), then `extra`
/// seconds more so every pipeline is in.
fn settle(app: &mut App, extra: f32) {
    let start = Instant::now();
    loop {
        frames(app, 5);
        let image = capture(app);
        let drawn = (0..image.width()).step_by(7).any(|x| {
            (0..image.height()).step_by(7).any(|y| {
                let c = image.get_color_at(x, y).unwrap().to_linear();
                (c.red - 0.0241).abs() > 0.01 || (c.blue - 0.0284).abs() > 0.01
            })
        });
        if drawn {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "nothing was drawn in 180 s"
        );
    }
    let start = Instant::now();
    while start.elapsed().as_secs_f32() < extra {
        frames(app, 5);
    }
}

fn capture(app: &mut App) -> Image {
    app.world_mut().trigger(CaptureFrame);
    let captured = app.world().resource::<Captured>().0.clone();
    run_until(app, Duration::from_secs(60), "the screenshot", |_| {
        captured.lock().unwrap().is_some()
    });
    captured.lock().unwrap().clone().unwrap()
}

fn start(options: DemoOptions) -> App {
    let mut app = demo_app(options);
    app.finish();
    app.cleanup();
    app
}

/// Linear RGB of the pixel where the camera sees world point `p`.
fn pixel_at(image: &Image, options: &DemoOptions, p: Vec3) -> Vec3 {
    let forward = (options.target - options.eye).normalize();
    let right = forward.cross(options.up).normalize();
    let up = right.cross(forward);
    let d = p - options.eye;
    let tan = (options.vertical_fov_degrees.to_radians() / 2.0).tan();
    let aspect = options.size.0 as f32 / options.size.1 as f32;
    let x = d.dot(right) / d.dot(forward) / (tan * aspect);
    let y = d.dot(up) / d.dot(forward) / tan;
    let px = ((x + 1.0) / 2.0 * options.size.0 as f32) as u32;
    let py = ((1.0 - y) / 2.0 * options.size.1 as f32) as u32;
    let c = image.get_color_at(px, py).unwrap().to_linear();
    Vec3::new(c.red, c.green, c.blue)
}

#[test]
fn the_baked_cornell_box_renders_with_colour_bleeding_and_shadows() {
    let dir = temp_dir("cornell");
    let mut options = DemoOptions::cornell_box();
    options.headless = true;
    options.size = (256, 256);
    options.tonemapping = Some(Tonemapping::None);
    options.settings.output_dir = Some(dir.clone());
    options.screenshot = Some(dir.join("cornell.png"));
    let mut app = start(options.clone());
    run_until(&mut app, Duration::from_secs(600), "the bake", |w| {
        w.resource::<BakeStatus>().completed > 0
    });
    settle(&mut app, 5.0);
    let image = capture(&mut app);
    assert!(dir.join("manifest.json").exists());

    let cornell = bevy_radiosity::scenes::cornell::cornell_box();
    let mean_x = |prefix: &str| {
        let s: Vec<f64> = cornell
            .surfaces
            .iter()
            .filter(|s| s.name.starts_with(prefix))
            .flat_map(|s| s.vertices.iter().map(|v| v.x))
            .collect();
        s.iter().sum::<f64>() / s.len() as f64
    };
    let (red_x, green_x) = (mean_x("red_wall") as f32, mean_x("green_wall") as f32);
    let inward = (green_x - red_x).signum();
    // Front floor, 4 cm from each side wall.
    let near_red = pixel_at(
        &image,
        &options,
        Vec3::new(red_x + 0.04 * inward, 0.0, 0.06),
    );
    let near_green = pixel_at(
        &image,
        &options,
        Vec3::new(green_x - 0.04 * inward, 0.0, 0.06),
    );
    let redness = |c: Vec3| c.x / c.y.max(1e-6);
    assert!(near_red.max_element() > 0.01 && near_green.max_element() > 0.01);
    assert!(
        redness(near_red) > 1.15 * redness(near_green),
        "red side {near_red}, green side {near_green}"
    );
    // Floor points the light cannot see (behind the blocks) against points it sees whole,
    // found with the core's own shadow rays, each seen unoccluded by the camera.
    let receivers = bevy_radiosity::core::formfactor::ReceiverSet::new(
        cornell
            .surfaces
            .iter()
            .enumerate()
            .map(|(i, s)| {
                bevy_radiosity::core::formfactor::Receiver::new(&s.vertices, i as u32, i as u32)
            })
            .collect(),
    );
    let floor = cornell
        .surfaces
        .iter()
        .position(|s| s.name.starts_with("floor"))
        .unwrap() as u32;
    let light = cornell.surfaces.iter().find(|s| s.name == "light").unwrap();
    let light_points: Vec<DVec3> = bevy_radiosity::core::geometry::stratified_points(
        &light.vertices,
        9,
        bevy_radiosity::core::geometry::Placement::Centroid,
    )
    .into_iter()
    .map(|w| w.position)
    .collect();
    let eye = options.eye.as_dvec3();
    let (mut dark, mut open) = (Vec::new(), Vec::new());
    for i in 1..28 {
        for j in 1..28 {
            let p = DVec3::new(i as f64 * 0.02, 1e-4, j as f64 * 0.02);
            if receivers.occluded(eye, p - eye, 1.0, [Some(floor), None]) {
                continue;
            }
            let seen = light_points
                .iter()
                .filter(|q| !receivers.occluded(p, **q - p, 1.0, [Some(floor), None]))
                .count();
            if seen == 0 {
                dark.push(p);
            } else if seen == light_points.len() {
                open.push(p);
            }
        }
    }
    assert!(
        dark.len() >= 3 && open.len() >= 10,
        "{} dark, {} open",
        dark.len(),
        open.len()
    );
    let mean_luminance = |points: &[DVec3]| {
        points
            .iter()
            .map(|p| pixel_at(&image, &options, p.as_vec3()).dot(Vec3::new(0.2126, 0.7152, 0.0722)))
            .sum::<f32>()
            / points.len() as f32
    };
    let (shadow, lit) = (mean_luminance(&dark), mean_luminance(&open));
    assert!(
        shadow < 0.6 * lit,
        "shadowed floor {shadow} vs open floor {lit}"
    );
}

#[test]
fn a_baked_point_light_renders_like_bevys_realtime_point_light() {
    // A grey floor under a KHR point light, camera straight above: first Bevy's realtime light,
    // then the bake (full mode: the light stops lighting lightmapped diffuse, keeps its specular).
    let dir = temp_dir("parity");
    let floor = Scene::new(vec![Surface::new(
        "floor",
        vec![
            DVec3::new(-2.0, 0.0, 2.0),
            DVec3::new(2.0, 0.0, 2.0),
            DVec3::new(2.0, 0.0, -2.0),
            DVec3::new(-2.0, 0.0, -2.0),
        ],
        DVec3::splat(0.5),
        DVec3::ZERO,
    )]);
    let light = ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour: [1.0, 1.0, 1.0],
        intensity: 2.0,
        range: Some(20.0),
        cone: None,
        position: DVec3::new(0.1, 1.0, 0.0),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let name = format!("test_parity_{}.glb", std::process::id());
    std::fs::write(assets.join(&name), glb_bytes(&from_scene(&floor, &[light]))).unwrap();
    // Removed however the test ends: a failed run must leave no scene in assets/.
    struct RemoveOnDrop(std::path::PathBuf);
    impl Drop for RemoveOnDrop {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
    let _scene_file = RemoveOnDrop(assets.join(&name));
    let mut options = DemoOptions::cornell_box();
    options.scene = name.clone();
    options.headless = true;
    options.bake_on_load = false;
    options.size = (128, 128);
    options.eye = Vec3::new(0.0, 2.0, 0.0);
    options.target = Vec3::ZERO;
    options.up = Vec3::Z;
    options.vertical_fov_degrees = 40.0;
    options.ev100 = 0.0;
    options.tonemapping = Some(Tonemapping::None);
    options.settings.output_dir = Some(dir);
    options.settings.texels_per_unit = Some(32.0);
    let mut app = start(options.clone());
    let mut marked = app.world_mut().query::<&BakeLightmap>();
    run_until(&mut app, Duration::from_secs(120), "the scene", |w| {
        marked.iter(w).count() > 0
    });
    settle(&mut app, 3.0);
    let realtime = capture(&mut app);
    app.world_mut().trigger(BakeLightmaps);
    run_until(&mut app, Duration::from_secs(300), "the bake", |w| {
        w.resource::<BakeStatus>().completed > 0
    });
    settle(&mut app, 3.0);
    let baked = capture(&mut app);

    let mut worst: f32 = 0.0;
    let mut count = 0;
    for i in -4..=4 {
        for j in -4..=4 {
            // Within 0.4 m of the light's foot: light and view within ~22° of the normal.
            let p = Vec3::new(0.1 + i as f32 * 0.05, 0.0, j as f32 * 0.05);
            let a = pixel_at(&realtime, &options, p).x;
            let b = pixel_at(&baked, &options, p).x;
            assert!(a > 0.05, "realtime pixel {a} at {p}");
            worst = worst.max((a - b).abs() / a);
            count += 1;
        }
    }
    eprintln!("unit parity: worst relative pixel difference {worst:.4} over {count} pixels");
    assert!(worst < 0.05, "worst relative difference {worst}");
}

/// The bundled Cornell box baked by the library (the CLI's path) at 1e-2 unshot, with the
/// volumes `volumes`, into `assets/baked/<name>_<pid>/`; then a headless app (128², linear
/// pixels) that shows it the way a game does, through the runtime plugin alone from
/// lightmapped.glb and the manifest. Returns the app, its options and the bake's folder.
fn shipped_cornell(
    name: &str,
    volumes: &[bevy_radiosity::bake::VolumeBox],
) -> (App, DemoOptions, std::path::PathBuf) {
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let scene = bevy_radiosity::io::gltf_import::load(&assets.join("cornell_box.glb")).unwrap();
    let settings = bevy_radiosity::bake::BakeSettings::default();
    let (app, options, out, _) = shipped(name, &scene, settings, volumes);
    (app, options, out)
}

/// [`shipped_cornell`] for any scene framed like the Cornell box, with `settings` (at 1e-2
/// unshot); also returns the bake.
fn shipped(
    name: &str,
    scene: &bevy_radiosity::io::gltf_import::ImportedScene,
    mut settings: bevy_radiosity::bake::BakeSettings,
    volumes: &[bevy_radiosity::bake::VolumeBox],
) -> (
    App,
    DemoOptions,
    std::path::PathBuf,
    bevy_radiosity::bake::Baked,
) {
    let folder = format!("baked/{name}_{}", std::process::id());
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let out = assets.join(&folder);
    settings.solver.convergence = 1e-2;
    let read_outs = bevy_radiosity::bake::ReadOuts {
        probes: &[],
        volumes,
    };
    let baked = bevy_radiosity::bake::bake_with(scene, &settings, read_outs, |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let (app, options) = ship(&folder, scene, &baked, &settings, Default::default());
    (app, options, out, baked)
}

/// Writes `baked` in `formats` under `assets/{folder}` and starts an app that ships it.
fn ship(
    folder: &str,
    scene: &bevy_radiosity::io::gltf_import::ImportedScene,
    baked: &bevy_radiosity::bake::Baked,
    settings: &bevy_radiosity::bake::BakeSettings,
    formats: bevy_radiosity::io::output::OutputFormats,
) -> (App, DemoOptions) {
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(folder);
    let files =
        bevy_radiosity::io::output::render_bake_files(scene, baked, settings, formats).unwrap();
    bevy_radiosity::io::output::write_bake_files(&out, &files).unwrap();
    let mut options = DemoOptions::cornell_box();
    options.scene = format!("{folder}/lightmapped.glb");
    options.apply_bake = Some(folder.to_string());
    options.headless = true;
    options.size = (128, 128);
    options.tonemapping = Some(Tonemapping::None);
    (start(options.clone()), options)
}

/// Steps a shipped app until the runtime plugin has applied its manifest; what it applied.
fn applied_report(app: &mut App) -> bevy_radiosity::bevy::runtime::AppliedBakedLightmaps {
    let mut applied = app
        .world_mut()
        .query::<&bevy_radiosity::bevy::runtime::AppliedBakedLightmaps>();
    run_until(app, Duration::from_secs(120), "the manifest", |w| {
        applied.iter(w).count() > 0
    });
    applied.iter(app.world()).next().unwrap().clone()
}

#[test]
fn a_shipped_bake_applies_by_name_and_hot_reloads_when_its_ktx2_is_rewritten() {
    let (mut app, options, out) = shipped_cornell("test_runtime", &[]);
    let report = applied_report(&mut app);
    assert_eq!(report.applied, 8, "{report:?}");
    assert!(
        report.missing_nodes.is_empty() && report.stale.is_empty(),
        "{report:?}"
    );
    settle(&mut app, 3.0);
    let before = capture(&mut app);
    let floor = Vec3::new(0.28, 0.0, 0.1);
    let a = pixel_at(&before, &options, floor);
    assert!(a.max_element() > 0.02, "floor pixel {a}");

    // Rewrite the floor's lightmap at half brightness (atomically, as a bake does).
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let entry = manifest
        .lightmaps
        .iter()
        .find(|e| e.node == "floor")
        .unwrap();
    // The runtime loads the KTX2 (RGB9E5), the format a game ships; no EXR unless asked.
    assert!(entry.file.ends_with(".ktx2") && entry.exr.is_none());
    let shipped = out.join(&entry.file);
    let mut map = bevy_radiosity::io::ktx2::read_ktx2(&std::fs::read(&shipped).unwrap()).unwrap();
    for t in &mut map.texels {
        *t *= 0.5;
    }
    bevy_radiosity::io::output::write_atomic(
        &shipped,
        &bevy_radiosity::io::ktx2::ktx2_bytes(&map).unwrap(),
    )
    .unwrap();
    let start_time = Instant::now();
    let mut after;
    let mut frames_waited = 0;
    loop {
        frames(&mut app, 10);
        frames_waited += 10;
        after = capture(&mut app);
        let b = pixel_at(&after, &options, floor);
        if (b.x / a.x - 0.5).abs() < 0.1 {
            break;
        }
        assert!(
            start_time.elapsed() < Duration::from_secs(60),
            "no reload after {frames_waited} frames: {a} → {b}"
        );
    }
    eprintln!("hot reload: the new lightmap showed after {frames_waited} frames");

    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn atlas_pages_render_like_one_lightmap_per_mesh() {
    use bevy_radiosity::io::output::{LightmapPages, OutputFormats};
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let scene = bevy_radiosity::io::gltf_import::load(&assets.join("cornell_box.glb")).unwrap();
    let mut settings = bevy_radiosity::bake::BakeSettings::default();
    settings.solver.convergence = 1e-2;
    let baked = bevy_radiosity::bake::bake(&scene, &settings, &[], |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let mut shown = Vec::new();
    for pages in [LightmapPages::Shared, LightmapPages::PerInstance] {
        let folder = format!("baked/test_pages_{pages:?}_{}", std::process::id());
        let formats = OutputFormats { exr: false, pages };
        let (mut app, _) = ship(&folder, &scene, &baked, &settings, formats);
        let report = applied_report(&mut app);
        assert_eq!(report.applied, 8, "{report:?}");
        let manifest: bevy_radiosity::io::output::Manifest = serde_json::from_slice(
            &std::fs::read(assets.join(&folder).join("manifest.json")).unwrap(),
        )
        .unwrap();
        let mut files: Vec<&str> = manifest.lightmaps.iter().map(|e| e.file.as_str()).collect();
        files.sort_unstable();
        files.dedup();
        // The Cornell box's eight maps fit one page.
        assert_eq!(
            files.len(),
            if pages == LightmapPages::Shared { 1 } else { 8 }
        );
        settle(&mut app, 3.0);
        shown.push(capture(&mut app));
        drop(app);
        let _ = std::fs::remove_dir_all(assets.join(&folder));
    }
    // Every pixel the same, to what moving a rectangle by Bevy's 16-bit uv_rect does to a
    // bilinear read (thousandths of a texel here) and the 8-bit capture's rounding.
    let (width, height) = (shown[0].width(), shown[0].height());
    let (mut worst, mut lit, mut off) = (0u8, 0usize, 0usize);
    for y in 0..height {
        for x in 0..width {
            let [a, b] = [&shown[0], &shown[1]].map(|image| {
                let c = image.get_color_at(x, y).unwrap().to_srgba();
                [c.red, c.green, c.blue].map(|v| (v * 255.0).round() as u8)
            });
            let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap();
            worst = worst.max(d);
            off += usize::from(d > 0);
            lit += usize::from(b.iter().any(|v| *v > 25));
        }
    }
    eprintln!(
        "pages against per-instance maps: {lit} lit pixels, {off} differ, by at most {worst}"
    );
    assert!(lit > (width * height / 2) as usize, "{lit} lit pixels");
    assert!(
        worst <= 1 && off * 100 < lit,
        "{off} pixels differ, by up to {worst} of 255"
    );
}

#[test]
fn a_rebake_that_packs_the_pages_anew_moves_each_mesh_to_its_new_rectangle() {
    use bevy_radiosity::io::output::{Manifest, read_entry_lightmaps, write_atomic};
    use bevy_radiosity::io::pages::PageLayout;
    let (mut app, options, out) = shipped_cornell("test_repack", &[]);
    applied_report(&mut app);
    settle(&mut app, 3.0);
    let floor = Vec3::new(0.28, 0.0, 0.1);
    let before = pixel_at(&capture(&mut app), &options, floor);
    // The same lightmaps packed in the reverse order: the five 39 × 39 maps (floor, ceiling and
    // walls) trade places, so the floor's rectangle now holds another wall's light. The page
    // first, then the manifest, as a bake writes them.
    let mut manifest: Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let floor_rect_of = |m: &Manifest| {
        m.lightmaps
            .iter()
            .find(|e| e.node == "floor")
            .unwrap()
            .uv_rect
    };
    let floor_before = floor_rect_of(&manifest);
    let files: Vec<String> = manifest.lightmaps.iter().map(|e| e.file.clone()).collect();
    let maps = read_entry_lightmaps(&out, &manifest.lightmaps, &files).unwrap();
    let reversed: Vec<_> = maps.iter().rev().collect();
    let sizes: Vec<[u32; 2]> = reversed.iter().map(|m| [m.width, m.height]).collect();
    let layout = PageLayout::pack(&sizes, 4096);
    assert_eq!(layout.pages.len(), 1);
    let n = maps.len();
    let moved =
        (0..n).filter(|&k| layout.placements[n - 1 - k].offset != manifest.lightmaps[k].offset);
    assert!(moved.count() >= 2, "the repack moves some maps");
    for (k, entry) in manifest.lightmaps.iter_mut().enumerate() {
        entry.offset = layout.placements[n - 1 - k].offset;
        entry.uv_rect = layout.uv_rect(n - 1 - k);
    }
    let page = layout.compose(0, &reversed);
    write_atomic(
        &out.join(&files[0]),
        &bevy_radiosity::io::ktx2::ktx2_bytes(&page).unwrap(),
    )
    .unwrap();
    write_atomic(
        &out.join("manifest.json"),
        &serde_json::to_vec_pretty(&manifest).unwrap(),
    )
    .unwrap();
    // Wait for the page's reload and the floor's new rectangle (its mesh entity is a child of
    // the node entity named after it)...
    let floor_rect = floor_rect_of(&manifest);
    assert_ne!(floor_rect, floor_before, "the floor moved");
    let want: Vec<u8> = page
        .texels
        .iter()
        .flat_map(|t| bevy_radiosity::io::ktx2::encode_rgb9e5(*t).to_le_bytes())
        .collect();
    run_until(
        &mut app,
        Duration::from_secs(90),
        "the repacked page",
        |world| {
            let mut query = world.query::<(&bevy::pbr::Lightmap, &ChildOf)>();
            let floor: Vec<_> = query
                .iter(world)
                .filter(|(_, parent)| {
                    world
                        .get::<Name>(parent.parent())
                        .is_some_and(|n| n.as_str() == "floor")
                })
                .map(|(l, _)| l.clone())
                .collect();
            let Some(lightmap) = floor.first() else {
                return false;
            };
            let r = lightmap.uv_rect;
            let moved = [r.min.x, r.min.y, r.max.x, r.max.y]
                .iter()
                .zip(floor_rect)
                .all(|(a, b)| (a - b).abs() < 1e-6);
            let reloaded = world
                .resource::<Assets<Image>>()
                .get(&lightmap.image)
                .and_then(|i| i.data.as_ref())
                .is_some_and(|d| *d == want);
            moved && reloaded
        },
    );
    // ...and it shows its own light again.
    settle(&mut app, 2.0);
    let after = pixel_at(&capture(&mut app), &options, floor);
    assert!(
        (after - before).abs().max_element() <= 0.02 * before.max_element() + 2.0 / 255.0,
        "the floor shows {after}, not its own {before}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// The lightmap images the baked entities show now, by entity.
fn shown_lightmaps(app: &mut App) -> Vec<(Entity, Vec<u8>)> {
    let mut query = app
        .world_mut()
        .query_filtered::<(Entity, &bevy::pbr::Lightmap), With<BakeLightmap>>();
    let handles: Vec<(Entity, Handle<Image>)> = query
        .iter(app.world())
        .map(|(e, l)| (e, l.image.clone()))
        .collect();
    let images = app.world().resource::<Assets<Image>>();
    let mut shown: Vec<(Entity, Vec<u8>)> = handles
        .into_iter()
        .map(|(e, h)| {
            (
                e,
                images
                    .get(&h)
                    .and_then(|i| i.data.clone())
                    .unwrap_or_default(),
            )
        })
        .collect();
    shown.sort_by_key(|(e, _)| *e);
    shown
}

/// A headless Cornell-box app's options: 128², linear pixels, files into `dir`, bakes at 1e-2
/// unshot without previews.
fn cornell_options(dir: &std::path::Path) -> DemoOptions {
    let mut options = DemoOptions::cornell_box();
    options.headless = true;
    options.size = (128, 128);
    options.tonemapping = Some(Tonemapping::None);
    options.settings.output_dir = Some(dir.to_path_buf());
    options.settings.convergence = 1e-2;
    options.settings.preview_every_shots = 0;
    options
}

/// A headless Cornell-box app (128², linear pixels, files into a fresh `name` folder) that has
/// finished one bake at 1e-2 unshot, without previews.
fn baked_cornell(name: &str) -> (App, DemoOptions, std::path::PathBuf) {
    let dir = temp_dir(name);
    let options = cornell_options(&dir);
    let mut app = start(options.clone());
    run_until(&mut app, Duration::from_secs(600), "the first bake", |w| {
        w.resource::<BakeStatus>().completed > 0
    });
    (app, options, dir)
}

#[test]
fn previews_show_the_light_spreading_and_a_cancelled_bake_puts_the_last_good_lightmaps_back() {
    let (mut app, options, dir) = baked_cornell("preview");
    frames(&mut app, 3);
    let good = shown_lightmaps(&mut app);
    assert_eq!(good.len(), 8);
    let files = snapshot(&dir);

    // A bake that never converges (no unshot power is below −1 × the emitted), previewed every 5
    // shots, until it is cancelled.
    {
        let mut settings = app.world_mut().resource_mut::<RadiositySettings>();
        settings.convergence = -1.0;
        settings.preview_every_shots = 5;
    }
    app.world_mut().trigger(BakeLightmaps);
    run_until(&mut app, Duration::from_secs(300), "two previews", |w| {
        w.resource::<BakeStatus>().previews >= 2
    });
    frames(&mut app, 3);
    assert!(app.world().resource::<BakeStatus>().running);
    let preview = shown_lightmaps(&mut app);
    assert_eq!(preview.len(), good.len());
    assert_ne!(
        preview, good,
        "the preview shows the solve so far, not the last bake"
    );
    // The preview renders: the open floor is lit while the bake runs, and previews keep coming.
    let seen = app.world().resource::<BakeStatus>().previews;
    settle(&mut app, 1.0);
    let image = capture(&mut app);
    let floor = pixel_at(&image, &options, Vec3::new(0.28, 0.0, 0.1));
    assert!(
        floor.max_element() > 0.02,
        "floor pixel {floor} during the preview"
    );
    let status = app.world().resource::<BakeStatus>().clone();
    assert!(status.running && status.previews > seen, "{status:?}");

    // Cancel: the last good lightmaps come back, on screen and on disk.
    app.world_mut().trigger(CancelBake);
    run_until(&mut app, Duration::from_secs(120), "the cancel", |w| {
        !w.resource::<BakeStatus>().running
    });
    frames(&mut app, 3);
    assert_eq!(shown_lightmaps(&mut app), good);
    assert_eq!(snapshot(&dir), files);
}

/// One Bevy Remote Protocol request through BRP's own channel (what every transport feeds),
/// stepping the app until the reply comes.
#[cfg(feature = "remote")]
fn remote_call(
    app: &mut App,
    method: &str,
    params: Option<serde_json::Value>,
) -> Result<serde_json::Value, bevy_remote::BrpError> {
    let (reply, replies) = async_channel::bounded(1);
    let sender: async_channel::Sender<bevy_remote::BrpMessage> =
        (**app.world().resource::<bevy_remote::BrpSender>()).clone();
    sender
        .try_send(bevy_remote::BrpMessage {
            method: method.into(),
            params,
            sender: reply,
        })
        .unwrap();
    let start = Instant::now();
    loop {
        app.update();
        if let Ok(result) = replies.try_recv() {
            return result;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no reply to {method}"
        );
    }
}

#[cfg(feature = "remote")]
#[test]
fn bakes_start_report_and_cancel_over_the_bevy_remote_protocol() {
    use bevy_radiosity::bevy::remote::{BAKE_METHOD, CANCEL_METHOD, STATUS_METHOD};
    let dir = temp_dir("remote");
    let mut options = DemoOptions::cornell_box();
    options.headless = true;
    options.size = (64, 64);
    options.bake_on_load = false;
    options.settings.output_dir = Some(dir.clone());
    let mut app = demo_app(options);
    app.add_plugins((
        bevy_remote::RemotePlugin::default(),
        bevy_radiosity::bevy::remote::RadiosityRemotePlugin,
    ));
    app.finish();
    app.cleanup();
    // Wait for the scene's meshes to carry BakeLightmap.
    run_until(&mut app, Duration::from_secs(60), "the scene", |w| {
        w.query::<&BakeLightmap>().iter(w).count() == 8
    });
    let idle = remote_call(&mut app, STATUS_METHOD, None).unwrap();
    assert_eq!(idle["running"], false);
    assert_eq!(idle["completed"], 0);

    // A bad param changes nothing.
    let error = remote_call(
        &mut app,
        BAKE_METHOD,
        Some(serde_json::json!({"mode": "both"})),
    )
    .unwrap_err();
    assert_eq!(error.code, bevy_remote::error_codes::INVALID_PARAMS);
    assert!(!app.world().resource::<BakeStatus>().running);

    // Start a bake (adaptive elements); a second request while it runs is refused; it finishes
    // and writes files.
    let started = remote_call(
        &mut app,
        BAKE_METHOD,
        Some(
            serde_json::json!({"convergence": 0.01, "preview_every_shots": 0,
            "subdivision": "adaptive", "max_elements": 2000}),
        ),
    )
    .unwrap();
    assert_eq!(started["started"], true);
    assert_eq!(
        app.world().resource::<RadiositySettings>().convergence,
        0.01
    );
    assert_eq!(
        app.world().resource::<RadiositySettings>().subdivision,
        bevy_radiosity::core::refine::SubdivisionMode::Adaptive
    );
    let running = remote_call(&mut app, STATUS_METHOD, None).unwrap();
    assert_eq!(running["running"], true, "{running}");
    assert!(remote_call(&mut app, BAKE_METHOD, None).is_err());
    run_until(&mut app, Duration::from_secs(300), "the bake", |w| {
        w.resource::<BakeStatus>().completed > 0
    });
    let done = remote_call(&mut app, STATUS_METHOD, None).unwrap();
    assert_eq!(done["completed"], 1, "{done}");
    assert!(dir.join("manifest.json").exists());

    // A bake that never converges, cancelled remotely: files untouched.
    let files = snapshot(&dir);
    remote_call(
        &mut app,
        BAKE_METHOD,
        Some(serde_json::json!({"convergence": -1.0})),
    )
    .unwrap();
    let cancelled = remote_call(&mut app, CANCEL_METHOD, None).unwrap();
    assert_eq!(cancelled["cancelled"], true);
    run_until(&mut app, Duration::from_secs(60), "the cancel", |w| {
        !w.resource::<BakeStatus>().running
    });
    let after = remote_call(&mut app, STATUS_METHOD, None).unwrap();
    assert_eq!(after["completed"], 1, "{after}");
    assert_eq!(snapshot(&dir), files);
    let none = remote_call(&mut app, CANCEL_METHOD, None).unwrap();
    assert_eq!(none["cancelled"], false);
}

#[test]
fn a_rebake_whose_lightmaps_change_size_renders_the_new_ones() {
    let (mut app, options, _) = baked_cornell("resize");
    settle(&mut app, 1.0);
    // Open floor, away from the blocks' outlines: where texels a lightmap of half the density
    // puts on either side of an outline would change the pixel, not the light.
    let floor = Vec3::new(0.45, 0.0, 0.12);
    let first = pixel_at(&capture(&mut app), &options, floor);
    let sizes = |app: &mut App| -> Vec<UVec2> {
        let mut query = app
            .world_mut()
            .query_filtered::<&bevy::pbr::Lightmap, With<BakeLightmap>>();
        let handles: Vec<Handle<Image>> =
            query.iter(app.world()).map(|l| l.image.clone()).collect();
        let images = app.world().resource::<Assets<Image>>();
        handles
            .iter()
            .map(|h| images.get(h).unwrap().size())
            .collect()
    };
    let before = sizes(&mut app);
    // Half the texel density: every lightmap changes size; the light is the same, so the
    // rendered floor must stay as bright.
    app.world_mut()
        .resource_mut::<RadiositySettings>()
        .texels_per_unit = Some(32.0);
    app.world_mut().trigger(BakeLightmaps);
    run_until(&mut app, Duration::from_secs(600), "the second bake", |w| {
        w.resource::<BakeStatus>().completed > 1
    });
    frames(&mut app, 5);
    let after = sizes(&mut app);
    assert_eq!(after.len(), before.len());
    assert!(
        after.iter().zip(&before).all(|(a, b)| a != b),
        "{before:?} → {after:?}"
    );
    settle(&mut app, 1.0);
    let second = pixel_at(&capture(&mut app), &options, floor);
    assert!(
        (second.x / first.x - 1.0).abs() < 0.1,
        "floor {first} before, {second} after the resized re-bake"
    );
}

#[test]
fn a_sphere_moving_through_a_baked_irradiance_volume_takes_the_walls_colours() {
    // The Cornell box baked with an irradiance volume over its air (the library path the CLI's
    // `--irradiance-volume` takes), shipped and applied by the runtime plugin; a white sphere
    // with no lightmap, and no other light in the app, is lit by the volume alone.
    let volume = bevy_radiosity::bake::VolumeBox {
        rays: Some(256),
        ..bevy_radiosity::bake::VolumeBox::axis_aligned(
            "air",
            DVec3::new(0.01, 0.01, 0.0),
            DVec3::new(0.545, 0.54, 0.55),
        )
    };
    let (mut app, options, out) = shipped_cornell("test_volume", std::slice::from_ref(&volume));
    // Bevy's CPU clustering of light probes: on lavapipe, with Bevy 0.19's GPU clustering (its
    // default where compute shaders are available) no irradiance volume lit anything in this
    // test, the sphere staying black; with CPU clustering the same app shows the volume.
    app.world_mut()
        .resource_mut::<bevy::light::cluster::GlobalClusterSettings>()
        .gpu_clustering = None;
    let report = applied_report(&mut app);
    assert_eq!(report.volumes, 1, "{report:?}");
    let radius = 0.06;
    let near_red = Vec3::new(0.42, 0.30, 0.15);
    let sphere = {
        let world = app.world_mut();
        let mesh = world
            .resource_mut::<Assets<Mesh>>()
            .add(Sphere::new(radius).mesh().uv(32, 16));
        let material = world
            .resource_mut::<Assets<StandardMaterial>>()
            .add(StandardMaterial {
                base_color: Color::WHITE,
                perceptual_roughness: 1.0,
                reflectance: 0.0,
                ..default()
            });
        world
            .spawn((
                Mesh3d(mesh),
                MeshMaterial3d(material),
                Transform::from_translation(near_red),
            ))
            .id()
    };
    settle(&mut app, 3.0);
    let image = capture(&mut app);
    let redness = |c: Vec3| c.x / c.y.max(1e-6);
    // Its side toward the red wall (+x) and its side toward the green wall, both half turned
    // to the camera.
    let side = |centre: Vec3, x: f32| centre + radius * 0.98 * Vec3::new(0.8 * x, 0.0, -0.6);
    let (red_side, green_side) = (
        pixel_at(&image, &options, side(near_red, 1.0)),
        pixel_at(&image, &options, side(near_red, -1.0)),
    );
    eprintln!(
        "beside the red wall: +x side {red_side} (R/G {:.2}), −x side {green_side} (R/G {:.2})",
        redness(red_side),
        redness(green_side)
    );
    assert!(
        red_side.max_element() > 0.01,
        "the sphere is lit: {red_side}"
    );
    assert!(
        redness(red_side) > 1.3 * redness(green_side),
        "+x side {red_side}, −x side {green_side}"
    );
    let front = |centre: Vec3| centre - Vec3::Z * radius * 0.98;
    let red_front = pixel_at(&image, &options, front(near_red));

    // Moved beside the green wall, the sphere takes its colour.
    let near_green = Vec3::new(0.13, 0.30, 0.15);
    app.world_mut()
        .entity_mut(sphere)
        .insert(Transform::from_translation(near_green));
    frames(&mut app, 10);
    let image = capture(&mut app);
    let green_front = pixel_at(&image, &options, front(near_green));
    eprintln!(
        "front: beside the red wall {red_front} (R/G {:.2}), beside the green wall \
         {green_front} (R/G {:.2})",
        redness(red_front),
        redness(green_front)
    );
    assert!(green_front.max_element() > 0.01, "{green_front}");
    assert!(
        redness(red_front) > 1.3 * redness(green_front),
        "beside red {red_front}, beside green {green_front}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_in_app_bake_gives_each_bake_irradiance_volume_entity_its_volume() {
    use bevy_radiosity::bevy::plugin::BakeIrradianceVolume;
    let dir = temp_dir("in-app-volume");
    let mut options = DemoOptions::cornell_box();
    options.headless = true;
    options.size = (64, 64);
    options.settings.output_dir = Some(dir.clone());
    options.settings.convergence = 1e-2;
    options.settings.preview_every_shots = 0;
    let mut app = start(options);
    // Spawned before the scene is ready, so the bake it triggers includes it.
    let volume = app
        .world_mut()
        .spawn((
            BakeIrradianceVolume {
                resolution: Some(UVec3::new(2, 3, 4)),
                rays: Some(64),
            },
            Transform::from_xyz(0.28, 0.27, 0.28).with_scale(Vec3::splat(0.5)),
        ))
        .id();
    run_until(&mut app, Duration::from_secs(600), "the bake", |w| {
        w.resource::<BakeStatus>().completed > 0
    });
    frames(&mut app, 1);
    let irradiance = app
        .world()
        .get::<bevy::light::IrradianceVolume>(volume)
        .expect("the entity got its volume")
        .clone();
    assert_eq!(irradiance.intensity, 1.0);
    assert!(!irradiance.affects_lightmapped_meshes);
    let images = app.world().resource::<Assets<Image>>();
    let image = images.get(&irradiance.voxels).unwrap();
    let size = image.texture_descriptor.size;
    assert_eq!(
        (size.width, size.height, size.depth_or_array_layers),
        (2, 6, 12)
    );
    assert_eq!(
        image.texture_descriptor.dimension,
        bevy::render::render_resource::TextureDimension::D3
    );
    let data = image.data.as_ref().unwrap();
    assert!(data.chunks_exact(4).any(|t| t != [0, 0, 0, 0]));
    // The manifest names it, and its file is there.
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.irradiance_volumes.len(), 1);
    assert!(dir.join(&manifest.irradiance_volumes[0].file).exists());
}

#[test]
fn an_edited_light_rebakes_by_itself_from_the_last_bakes_solve() {
    let (mut app, _, _) = baked_cornell("rebake-on-change");
    assert!(!app.world().resource::<BakeStatus>().resumed);
    let mean = |bytes: &[u8]| {
        let values: Vec<f32> = bytes
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect();
        values.iter().sum::<f32>() / values.len() as f32
    };
    let before: Vec<f32> = shown_lightmaps(&mut app)
        .iter()
        .map(|(_, b)| mean(b))
        .collect();
    app.world_mut()
        .resource_mut::<RadiositySettings>()
        .rebake_on_change = true;
    frames(&mut app, 3);
    assert_eq!(
        app.world().resource::<BakeStatus>().completed,
        1,
        "nothing changed, no re-bake"
    );
    // The ceiling panel twice as bright: every lightmap follows, from a re-bake that resumed.
    let material = {
        let materials = app.world().resource::<Assets<StandardMaterial>>();
        let emissive: Vec<_> = materials
            .iter()
            .filter(|(_, m)| m.emissive.to_vec3().max_element() > 0.0)
            .map(|(id, _)| id)
            .collect();
        assert_eq!(emissive.len(), 1, "one emissive material, the panel's");
        emissive[0]
    };
    {
        let mut materials = app.world_mut().resource_mut::<Assets<StandardMaterial>>();
        let mut m = materials.get_mut(material).unwrap();
        m.emissive = LinearRgba::from_vec3(m.emissive.to_vec3() * 2.0);
    }
    run_until(&mut app, Duration::from_secs(600), "the re-bake", |w| {
        w.resource::<BakeStatus>().completed > 1
    });
    let status = app.world().resource::<BakeStatus>().clone();
    assert!(status.resumed, "{}", status.message);
    frames(&mut app, 3);
    let after: Vec<f32> = shown_lightmaps(&mut app)
        .iter()
        .map(|(_, b)| mean(b))
        .collect();
    for (b, a) in before.iter().zip(&after) {
        // Alpha (1) is a quarter of the values: the light's part is the other three.
        let ratio = (a - 0.25) / (b - 0.25);
        assert!((ratio - 2.0).abs() < 0.1, "{b} → {a}: {ratio}");
    }
}

#[test]
fn an_in_app_bake_with_layers_shows_each_lights_share_by_its_weight() {
    use bevy_radiosity::bevy::light_layers::BakedLightLayer;
    // The Cornell box baked in the app with per-light layers, a blue bulb added beside its
    // ceiling panel: two layers, each weighed on its first source.
    let dir = temp_dir("in-app-layers");
    let mut options = cornell_options(&dir);
    options.settings.layers = bevy_radiosity::bake::LightLayers::PerLight;
    let mut app = start(options);
    app.world_mut().spawn((
        PointLight {
            color: Color::srgb(0.2, 0.4, 1.0),
            intensity: 3.0,
            range: 10.0,
            ..Default::default()
        },
        Transform::from_xyz(0.15, 0.4, 0.15),
        Name::new("bulb"),
    ));
    run_until(
        &mut app,
        Duration::from_secs(600),
        "the layered bake",
        |w| w.resource::<BakeStatus>().completed > 0,
    );
    frames(&mut app, 3);
    let layers = app
        .world()
        .resource::<bevy_radiosity::bevy::plugin::InAppLightLayers>()
        .len();
    assert_eq!(layers, 2);
    let weighed: Vec<(Entity, Option<String>)> = app
        .world_mut()
        .query::<(Entity, &BakedLightLayer, Option<&Name>)>()
        .iter(app.world())
        .map(|(e, _, n)| (e, n.map(|n| n.to_string())))
        .collect();
    assert_eq!(weighed.len(), 2, "{weighed:?}");
    let bulb = weighed
        .iter()
        .find(|(_, n)| n.as_deref() == Some("bulb"))
        .unwrap()
        .0;
    let panel = weighed.iter().find(|(e, _)| *e != bulb).unwrap().0;
    // Written beside the lightmaps too.
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.layers.len(), 2);
    let shown_at = |app: &mut App, bulb_weight: f32, panel_weight: f32| {
        for (entity, weight) in [(bulb, bulb_weight), (panel, panel_weight)] {
            app.world_mut()
                .get_mut::<BakedLightLayer>(entity)
                .unwrap()
                .weight = weight;
        }
        frames(app, 2);
        shown_lightmaps(app)
            .into_iter()
            .map(|(_, bytes)| {
                bytes
                    .chunks_exact(2)
                    .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect::<Vec<f32>>()
            })
            .collect::<Vec<_>>()
    };
    let both = shown_at(&mut app, 1.0, 1.0);
    let panel_only = shown_at(&mut app, 0.0, 1.0);
    let bulb_only = shown_at(&mut app, 1.0, 0.0);
    let again = shown_at(&mut app, 1.0, 1.0);
    // Each layer's share adds up to what the bake showed, to half floats' rounding; the bulb
    // lit the walls, and weight 1 gives the bake back.
    let (mut worst, mut bulb_light) = (0.0f32, 0.0f32);
    for (m, whole) in both.iter().enumerate() {
        for (t, value) in whole.iter().enumerate() {
            if t % 4 == 3 {
                continue;
            }
            let sum = panel_only[m][t] + bulb_only[m][t];
            worst = worst.max((sum - value).abs() / value.abs().max(1e-3));
            bulb_light = bulb_light.max(bulb_only[m][t]);
            assert!((again[m][t] - value).abs() <= 2e-3 * value.abs() + 1e-6);
        }
    }
    // And each weight drives its own layer: the bulb's is blue, the panel's warm.
    let channel_sums = |maps: &[Vec<f32>]| {
        let mut sums = [0.0f64; 3];
        for map in maps {
            for (t, v) in map.iter().enumerate() {
                if t % 4 < 3 {
                    sums[t % 4] += *v as f64;
                }
            }
        }
        sums
    };
    let (bulb_rgb, panel_rgb) = (channel_sums(&bulb_only), channel_sums(&panel_only));
    assert!(bulb_rgb[2] > 2.0 * bulb_rgb[0], "{bulb_rgb:?}");
    assert!(panel_rgb[0] > panel_rgb[2], "{panel_rgb:?}");
    eprintln!(
        "in-app layers: sum against the bake {worst:.2e} at worst; bulb's brightest {bulb_light}"
    );
    assert!(worst < 3e-3, "{worst}");
    assert!(bulb_light > 1e-3, "the bulb lit nothing: {bulb_light}");
    assert_ne!(panel_only, both);
}

#[test]
fn switching_a_lights_layer_off_takes_its_share_out_of_the_walls_it_lit() {
    // The Cornell box with a blue bulb in front of the tall block, baked with per-light layers
    // (the ceiling panel's and the bulb's) and shipped; the runtime plugin gives the bulb's
    // light entity its layer's weight.
    let dir = temp_dir("layers-scene");
    let bulb = ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour: [0.2, 0.4, 1.0],
        // Dim enough that no channel of the lit walls clips at 1 (linear pixels).
        intensity: 0.25,
        range: Some(10.0),
        cone: None,
        position: DVec3::new(0.15, 0.4, 0.15),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    let glb = dir.join("cornell_bulb.glb");
    let cornell = bevy_radiosity::scenes::cornell::cornell_box();
    std::fs::write(&glb, glb_bytes(&from_scene(&cornell, &[bulb]))).unwrap();
    let scene = bevy_radiosity::io::gltf_import::load(&glb).unwrap();
    let settings = bevy_radiosity::bake::BakeSettings {
        layers: bevy_radiosity::bake::LightLayers::PerLight,
        ..Default::default()
    };
    let (mut app, options, out, baked) = shipped("test_layers", &scene, settings, &[]);
    assert_eq!(baked.layers.len(), 2);
    let report = applied_report(&mut app);
    assert!(report.missing_nodes.is_empty(), "{report:?}");
    // Only the baked light is measured: the bulb's realtime light (which in full mode lights
    // no lightmapped diffuse) would add its specular highlight.
    for mut light in app
        .world_mut()
        .query::<&mut PointLight>()
        .iter_mut(app.world_mut())
    {
        light.intensity = 0.0;
    }
    settle(&mut app, 3.0);
    let before = capture(&mut app);
    // The back wall behind the bulb, and the floor before the short block.
    let (instance_of, points) = (
        |node: &str| {
            baked
                .lightmaps
                .iter()
                .position(|l| scene.instances[l.instance].node_name.starts_with(node))
                .unwrap()
        },
        [
            ("back_wall", Vec3::new(0.15, 0.38, 0.5589)),
            ("floor", Vec3::new(0.33, 0.0, 0.1)),
        ],
    );
    let bulb = {
        let world = app.world_mut();
        let mut lights = world.query::<(
            Entity,
            &Name,
            &bevy_radiosity::bevy::light_layers::BakedLightLayer,
        )>();
        let found: Vec<(Entity, String)> = lights
            .iter(world)
            .map(|(e, n, _)| (e, n.to_string()))
            .collect();
        assert_eq!(
            found.len(),
            2,
            "the panel and the bulb carry layers: {found:?}"
        );
        found.iter().find(|(_, n)| n == "bulb").unwrap().0
    };
    app.world_mut()
        .entity_mut(bulb)
        .insert(bevy_radiosity::bevy::light_layers::BakedLightLayer {
            weight: 0.0,
            ..Default::default()
        });
    frames(&mut app, 10);
    let after = capture(&mut app);
    for (node, p) in points {
        let k = instance_of(node);
        // The layers' values at the texel nearest the point.
        let lightmap = &baked.lightmaps[k];
        let (texel, _) = lightmap
            .texel_points(&scene.instances[lightmap.instance])
            .into_iter()
            .min_by(|a, b| {
                let d = |q: DVec3| (q - p.as_dvec3()).length();
                d(a.1).total_cmp(&d(b.1))
            })
            .unwrap();
        let panel = baked.layers[0].lightmaps[k].texels[texel].as_vec3();
        let bulb_share = baked.layers[1].lightmaps[k].texels[texel].as_vec3();
        let expected = panel / (panel + bulb_share);
        let (a, b) = (
            pixel_at(&before, &options, p),
            pixel_at(&after, &options, p),
        );
        let ratio = b / a;
        eprintln!(
            "{node}: {a} → {b}, ratio {ratio} against the layers' {expected} (bulb's share {})",
            Vec3::ONE - expected
        );
        assert!(a.max_element() > 0.01, "{node} is lit: {a}");
        for c in 0..3 {
            assert!(
                // 8-bit pixels and RGB9E5 layers: a few thousandths.
                (ratio[c] - expected[c]).abs() < 0.02,
                "{node} channel {c}: {ratio} against {expected}"
            );
        }
    }
    // The bulb is a real share of the back wall's blue.
    let wall_share: f32 = {
        let (a, b) = (
            pixel_at(&before, &options, points[0].1),
            pixel_at(&after, &options, points[0].1),
        );
        1.0 - b.z / a.z
    };
    assert!(
        wall_share > 0.2,
        "the bulb's share of the wall's blue: {wall_share}"
    );
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&dir);
}
