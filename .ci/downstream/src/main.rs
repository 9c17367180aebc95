//! `downstream SCENE.glb OUT_DIR`: bakes a scene with the default settings through the library,
//! writes the lightmaps and the manifest, and exits.

use std::ops::ControlFlow;
use std::path::PathBuf;

use bevy_radiosity::bake::{BakeSettings, bake};
use bevy_radiosity::io::{gltf_import, output};

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let (Some(scene_path), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: downstream SCENE.glb OUT_DIR".into());
    };
    let scene = gltf_import::load(&scene_path).map_err(|e| e.to_string())?;
    let settings = BakeSettings::default();
    let baked =
        bake(&scene, &settings, &[], |_| ControlFlow::Continue(())).map_err(|e| e.to_string())?;
    let files = output::render_bake_files(&scene, &baked, &settings, Default::default())?;
    let written = output::write_bake_files(&out, &files).map_err(|e| e.to_string())?;
    println!(
        "baked {} lightmaps, {} files written to {}",
        baked.lightmaps.len(),
        written.len(),
        out.display()
    );
    Ok(())
}
