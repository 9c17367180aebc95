//! Writes the bundled scenes under `assets/` from the code that defines them:
//! `cargo run --example write_assets`. Each scene is written as radiosity JSON (for
//! `radiosity solve`) and as glTF binary (for `radiosity bake` and Bevy).

use bevy_radiosity::io::gltf_export::{ExportLight, from_scene, glb_bytes};
use glam::DVec3;

fn main() -> std::io::Result<()> {
    std::fs::create_dir_all("assets")?;
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    scene.validate().expect("the Cornell box is valid");
    let json = serde_json::to_string_pretty(&scene).expect("a scene serializes");
    std::fs::write("assets/cornell_box.json", json + "\n")?;
    let glb = glb_bytes(&from_scene(&scene, &[]));
    std::fs::write("assets/cornell_box.glb", glb)?;
    println!(
        "wrote assets/cornell_box.json and .glb ({} surfaces)",
        scene.surfaces.len()
    );

    let room = bevy_radiosity::scenes::room::furnished_room(
        60,
        Some(bevy_radiosity::scenes::room::ROUND_DETAIL),
    );
    room.validate().expect("the furnished room is valid");
    let json = serde_json::to_string(&room).expect("a scene serializes");
    std::fs::write("assets/furnished_room.json", json + "\n")?;
    // A warm reading lamp by the bed, as a KHR_lights_punctual point light (candela).
    let lamp = ExportLight {
        name: "reading_lamp".into(),
        kind: "point",
        colour: [1.0, 0.85, 0.6],
        intensity: 15.0,
        range: Some(20.0),
        cone: None,
        position: DVec3::new(4.2, 1.4, 2.9),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    let glb = glb_bytes(&from_scene(&room, &[lamp]));
    std::fs::write("assets/furnished_room.glb", glb)?;
    println!(
        "wrote assets/furnished_room.json and .glb ({} surfaces)",
        room.surfaces.len()
    );
    Ok(())
}
