//! Writes the bundled scenes under `assets/` from the code that defines them:
//! `cargo run --example write_assets`.

fn main() -> std::io::Result<()> {
    let scene = bevy_radiosity::cornell::cornell_box();
    scene.validate().expect("the Cornell box is valid");
    let json = serde_json::to_string_pretty(&scene).expect("a scene serializes");
    std::fs::create_dir_all("assets")?;
    std::fs::write("assets/cornell_box.json", json + "\n")?;
    println!(
        "wrote assets/cornell_box.json ({} surfaces)",
        scene.surfaces.len()
    );
    let room = bevy_radiosity::room::furnished_room(60);
    room.validate().expect("the furnished room is valid");
    let json = serde_json::to_string(&room).expect("a scene serializes");
    std::fs::write("assets/furnished_room.json", json + "\n")?;
    println!(
        "wrote assets/furnished_room.json ({} surfaces)",
        room.surfaces.len()
    );
    Ok(())
}
