//! Re-baking at runtime: a room of blocks lit by a point light; bake, then move the light and
//! bake again, while the app keeps rendering.
//!
//! `cargo run --release --example in_game_bake`: the light starts on one side and is baked;
//! arrow keys move it (shown by a small emissive marker), Enter re-bakes (F9 too), and
//! `BakeStatus` is printed while a bake runs.
//! `cargo run --release --example in_game_bake -- --headless --screenshot OUT.png` bakes, moves
//! the light to the other side, re-bakes, saves a screenshot and exits.

use bevy::camera::{Exposure, RenderTarget};
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy_radiosity::bevy::demo::add_default_plugins;
use bevy_radiosity::bevy::plugin::{
    BakeLightmap, BakeLightmaps, BakeStatus, RadiosityPlugin, RadiositySettings,
};

#[derive(Resource)]
struct Script {
    headless: bool,
    screenshot: Option<String>,
    target: Option<Handle<Image>>,
    frame: u32,
    stage: u32,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let headless = args.iter().any(|a| a == "--headless");
    let screenshot = args
        .iter()
        .position(|a| a == "--screenshot")
        .and_then(|i| args.get(i + 1).cloned());
    let mut app = App::new();
    add_default_plugins(&mut app, (!headless).then(Window::default));
    app.add_plugins(RadiosityPlugin)
        .insert_resource(RadiositySettings {
            output_dir: Some("assets/baked/in_game_bake".into()),
            texels_per_unit: Some(16.0),
            ..default()
        })
        .insert_resource(GlobalAmbientLight {
            brightness: 0.0,
            ..default()
        })
        .insert_resource(Script {
            headless,
            screenshot,
            target: None,
            frame: 0,
            stage: 0,
        })
        .add_systems(Startup, setup)
        .add_systems(Update, (move_light, script))
        .run();
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut images: ResMut<Assets<Image>>,
    mut script: ResMut<Script>,
) {
    let grey = materials.add(StandardMaterial {
        base_color: Color::srgb(0.75, 0.75, 0.75),
        perceptual_roughness: 1.0,
        ..default()
    });
    let red = materials.add(StandardMaterial {
        base_color: Color::srgb(0.8, 0.1, 0.1),
        perceptual_roughness: 1.0,
        ..default()
    });
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(4.0, 4.0))),
        MeshMaterial3d(grey.clone()),
        BakeLightmap::default(),
        Name::new("floor"),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::new(Vec3::Z, Vec2::new(2.0, 1.0)).mesh())),
        MeshMaterial3d(red),
        Transform::from_xyz(0.0, 1.0, -2.0),
        BakeLightmap::default(),
        Name::new("back_wall"),
    ));
    for (i, x) in [-1.0f32, 0.0, 1.0].into_iter().enumerate() {
        commands.spawn((
            Mesh3d(meshes.add(Cuboid::new(0.4, 0.8, 0.4))),
            MeshMaterial3d(grey.clone()),
            Transform::from_xyz(x, 0.4, -0.5),
            BakeLightmap::default(),
            Name::new(format!("block{i}")),
        ));
    }
    commands.spawn((
        PointLight {
            intensity: 20_000.0,
            range: 20.0,
            ..default()
        },
        Transform::from_xyz(-1.5, 1.5, 0.5),
        Name::new("lamp"),
    ));
    let mut camera = commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 2.5, 4.0).looking_at(Vec3::new(0.0, 0.3, -0.5), Vec3::Y),
        Exposure { ev100: 4.0 },
    ));
    if script.headless {
        let handle = images.add(Image::new_target_texture(
            512,
            384,
            TextureFormat::Rgba8UnormSrgb,
            None,
        ));
        camera.insert(RenderTarget::Image(handle.clone().into()));
        script.target = Some(handle);
    }
}

fn move_light(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    time: Res<Time>,
    mut lights: Query<&mut Transform, With<PointLight>>,
    mut commands: Commands,
) {
    let Some(keys) = keys else { return };
    let mut step = Vec3::ZERO;
    for (key, dir) in [
        (KeyCode::ArrowLeft, Vec3::NEG_X),
        (KeyCode::ArrowRight, Vec3::X),
        (KeyCode::ArrowUp, Vec3::NEG_Z),
        (KeyCode::ArrowDown, Vec3::Z),
    ] {
        if keys.pressed(key) {
            step += dir;
        }
    }
    for mut t in &mut lights {
        t.translation += step * time.delta_secs();
    }
    if keys.just_pressed(KeyCode::Enter) {
        commands.trigger(BakeLightmaps);
    }
}

/// Bake on the second frame (transforms have propagated), move the light after the first bake,
/// bake again; headless, save a screenshot a few seconds after the second bake and quit.
fn script(
    mut script: ResMut<Script>,
    status: Res<BakeStatus>,
    mut lights: Query<&mut Transform, With<PointLight>>,
    mut commands: Commands,
    mut exit: MessageWriter<AppExit>,
    mut last: Local<String>,
) {
    script.frame += 1;
    if status.running && *last != status.phase {
        info!(
            "bake: {} ({} shots, unshot {:.2e})",
            status.phase, status.shots, status.unshot_fraction
        );
        *last = status.phase.clone();
    }
    match script.stage {
        0 if script.frame == 2 => {
            commands.trigger(BakeLightmaps);
            script.stage = 1;
        }
        1 if status.completed == 1 && script.headless => {
            for mut t in &mut lights {
                t.translation = Vec3::new(1.5, 1.5, 0.5);
            }
            script.stage = 2;
            script.frame = 0;
        }
        2 if script.frame == 2 => {
            commands.trigger(BakeLightmaps);
            script.stage = 3;
        }
        3 if status.completed == 2 => {
            script.stage = 4;
            script.frame = 0;
        }
        // A software rasterizer compiles pipelines slowly: give it a few hundred frames.
        4 if script.frame == 400 => {
            if let (Some(path), Some(target)) = (script.screenshot.clone(), script.target.clone()) {
                commands
                    .spawn(Screenshot::image(target))
                    .observe(save_to_disk(path));
            }
            script.stage = 5;
            script.frame = 0;
        }
        5 if script.frame == 60 && script.headless => {
            exit.write(AppExit::Success);
        }
        _ => {}
    }
}
