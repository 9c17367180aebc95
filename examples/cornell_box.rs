//! The bundled Cornell box, baked in the running app and shown with its lightmaps.
//!
//! `cargo run --release --example cornell_box` opens a window; the bake starts when the scene
//! has loaded (F9 bakes again), the arrow keys orbit the camera.
//! `cargo run --release --example cornell_box -- --headless --screenshot OUT.png` renders one
//! frame after the bake without a window and exits. The lightmaps, manifest and glb go to
//! `assets/baked/cornell_box/`.

use bevy_radiosity::bevy::demo::{DemoOptions, demo_app};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut options = DemoOptions::cornell_box();
    options.headless = args.iter().any(|a| a == "--headless");
    if let Some(i) = args.iter().position(|a| a == "--screenshot") {
        let path = args.get(i + 1).expect("--screenshot needs a path");
        options.screenshot = Some(path.into());
        options.exit_after_screenshot = true;
    }
    demo_app(options).run();
}
