//! A ready-made app around [`RadiosityPlugin`]: loads a glTF scene, marks every mesh for baking,
//! bakes once the scene is spawned, shows the result (windowed, with a camera the arrow keys orbit),
//! or renders it headless into an image and saves a screenshot. The `cornell_box` example and the
//! render tests are this app.
//!
//! Headless runs use no window and no winit: the camera renders into an `Image` target (which
//! works on Mesa's lavapipe), and `Screenshot::image` reads it back.

use bevy::app::{AppExit, ScheduleRunnerPlugin};
use bevy::camera::{Exposure, RenderTarget};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::gltf::GltfAssetLabel;
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::window::ExitCondition;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use crate::bevy::plugin::{
    BakeLightmap, BakeLightmaps, BakeStatus, RadiosityPlugin, RadiositySettings,
};
use crate::bevy::runtime::{ApplyBakedLightmaps, BakedLightmapsPlugin};

/// What the demo app shows and does.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// Asset path of the glTF scene, e.g. `cornell_box.glb`.
    pub scene: String,
    pub headless: bool,
    /// Save a screenshot here once the bake is applied.
    pub screenshot: Option<PathBuf>,
    /// Quit after the screenshot (headless runs always do).
    pub exit_after_screenshot: bool,
    /// Bake when the scene has spawned.
    pub bake_on_load: bool,
    /// Instead of baking: show a previous bake, `scene` being its `lightmapped.glb` and this
    /// its folder (asset paths), through [`BakedLightmapsPlugin`] as a shipped game would.
    pub apply_bake: Option<String>,
    pub size: (u32, u32),
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub vertical_fov_degrees: f32,
    /// Camera exposure; Bevy's pixel value is radiance / (1.2 · 2^ev100).
    pub ev100: f32,
    /// `None`: Bevy's default tonemapper; `Some(Tonemapping::None)` keeps pixels linear in
    /// radiance (tests compare numbers).
    pub tonemapping: Option<Tonemapping>,
    pub settings: RadiositySettings,
}

impl DemoOptions {
    /// The bundled Cornell box from Cornell's published camera.
    pub fn cornell_box() -> Self {
        Self {
            scene: "cornell_box.glb".into(),
            headless: false,
            screenshot: None,
            exit_after_screenshot: false,
            bake_on_load: true,
            apply_bake: None,
            size: (512, 512),
            eye: Vec3::new(0.278, 0.273, -0.8),
            target: Vec3::new(0.278, 0.273, 0.0),
            up: Vec3::Y,
            vertical_fov_degrees: 39.3,
            ev100: -1.0,
            tonemapping: None,
            settings: RadiositySettings {
                output_dir: Some(PathBuf::from("assets/baked/cornell_box")),
                ..Default::default()
            },
        }
    }
}

/// The last screenshot, shared with whoever built the app (tests read pixels from it).
#[derive(Resource, Clone, Default)]
pub struct Captured(pub Arc<Mutex<Option<Image>>>);

#[derive(Resource)]
struct Demo {
    options: DemoOptions,
    render_target: Option<Handle<Image>>,
    frames_since_bake: u32,
    requested: bool,
    stage: ScreenshotStage,
    /// The next capture is the one to save to the screenshot path.
    save: bool,
}

/// Bevy's `DefaultPlugins` with this window, or headless with `None`: no window and no winit
/// (cameras render into `Image` targets), the schedule run in a loop.
pub fn add_default_plugins(app: &mut App, window: Option<Window>) {
    match window {
        Some(window) => {
            app.add_plugins(DefaultPlugins.set(WindowPlugin {
                primary_window: Some(window),
                ..default()
            }));
        }
        None => {
            app.add_plugins(
                DefaultPlugins
                    .set(WindowPlugin {
                        primary_window: None,
                        exit_condition: ExitCondition::DontExit,
                        ..default()
                    })
                    .disable::<bevy::winit::WinitPlugin>(),
            )
            .add_plugins(ScheduleRunnerPlugin::run_loop(
                std::time::Duration::from_millis(5),
            ));
        }
    }
}

/// The app, ready to `run()` (or to `update()` step by step).
pub fn demo_app(options: DemoOptions) -> App {
    let mut app = App::new();
    let window = (!options.headless).then(|| Window {
        title: "bevy_radiosity".into(),
        resolution: (options.size.0, options.size.1).into(),
        ..default()
    });
    add_default_plugins(&mut app, window);
    app.add_plugins((RadiosityPlugin, BakedLightmapsPlugin))
        .insert_resource(options.settings.clone())
        .insert_resource(Demo {
            options,
            render_target: None,
            frames_since_bake: 0,
            requested: false,
            stage: ScreenshotStage::Probing,
            save: false,
        })
        .init_resource::<Captured>()
        // The bake is all the indirect light there is: no constant ambient on top.
        .insert_resource(GlobalAmbientLight {
            brightness: 0.0,
            ..default()
        })
        .add_observer(capture_frame)
        .add_systems(Startup, setup)
        .add_systems(Update, (orbit_camera, screenshot_after_bake));
    app
}

fn setup(
    mut commands: Commands,
    mut demo: ResMut<Demo>,
    mut images: ResMut<Assets<Image>>,
    asset_server: Res<AssetServer>,
) {
    let o = demo.options.clone();
    let mut camera = commands.spawn((
        Camera3d::default(),
        Projection::Perspective(PerspectiveProjection {
            fov: o.vertical_fov_degrees.to_radians(),
            ..default()
        }),
        Transform::from_translation(o.eye).looking_at(o.target, o.up),
        Exposure { ev100: o.ev100 },
    ));
    if let Some(t) = o.tonemapping {
        camera.insert(t);
    }
    if o.headless {
        let image =
            Image::new_target_texture(o.size.0, o.size.1, TextureFormat::Rgba8UnormSrgb, None);
        let handle = images.add(image);
        camera.insert(RenderTarget::Image(handle.clone().into()));
        demo.render_target = Some(handle);
    }
    let root =
        WorldAssetRoot(asset_server.load(GltfAssetLabel::Scene(0).from_asset(o.scene.clone())));
    if let Some(folder) = o.apply_bake {
        commands.spawn((root, ApplyBakedLightmaps { folder }));
        return;
    }
    let bake = o.bake_on_load;
    commands.spawn(root).observe(
        move |ready: On<WorldInstanceReady>,
              children: Query<&Children>,
              meshes: Query<(), With<Mesh3d>>,
              mut commands: Commands| {
            for entity in children.iter_descendants(ready.entity) {
                if meshes.contains(entity) {
                    commands.entity(entity).insert(BakeLightmap::default());
                }
            }
            if bake {
                commands.trigger(BakeLightmaps);
            }
        },
    );
}

/// Arrow keys orbit the camera around its target (windowed runs).
fn orbit_camera(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    time: Res<Time>,
    demo: Res<Demo>,
    mut cameras: Query<&mut Transform, With<Camera3d>>,
) {
    let Some(keys) = keys else { return };
    let mut yaw = 0.0;
    let mut pitch = 0.0;
    if keys.pressed(KeyCode::ArrowLeft) {
        yaw += 1.0;
    }
    if keys.pressed(KeyCode::ArrowRight) {
        yaw -= 1.0;
    }
    if keys.pressed(KeyCode::ArrowUp) {
        pitch += 1.0;
    }
    if keys.pressed(KeyCode::ArrowDown) {
        pitch -= 1.0;
    }
    if yaw == 0.0 && pitch == 0.0 {
        return;
    }
    let target = demo.options.target;
    let angle = time.delta_secs();
    for mut t in &mut cameras {
        let offset = t.translation - target;
        let right = t.right().as_vec3();
        let rotation = Quat::from_axis_angle(Vec3::Y, yaw * angle)
            * Quat::from_axis_angle(right, pitch * angle);
        t.translation = target + rotation * offset;
        t.look_at(target, Vec3::Y);
    }
}

/// Captures the next rendered frame into [`Captured`] (and the screenshot file, if any).
#[derive(Event, Clone, Copy, Debug, Default)]
pub struct CaptureFrame;

fn capture_frame(
    _: On<CaptureFrame>,
    mut commands: Commands,
    mut demo: ResMut<Demo>,
    captured: Res<Captured>,
) {
    *captured.0.lock().expect("capture lock") = None;
    let screenshot = match &demo.render_target {
        Some(handle) => Screenshot::image(handle.clone()),
        None => Screenshot::primary_window(),
    };
    // Only the capture the demo marked final goes to the screenshot file.
    let path = if std::mem::take(&mut demo.save) {
        demo.options.screenshot.clone()
    } else {
        None
    };
    let shared = captured.0.clone();
    commands
        .spawn(screenshot)
        .observe(move |shot: On<ScreenshotCaptured>| {
            if let Some(path) = &path {
                match shot.image.clone().try_into_dynamic() {
                    Ok(image) => match image.to_rgb8().save(path) {
                        Ok(()) => info!("screenshot saved to {}", path.display()),
                        Err(e) => error!("screenshot {}: {e}", path.display()),
                    },
                    Err(e) => error!("screenshot: {e:?}"),
                }
            }
            *shared.lock().expect("capture lock") = Some(shot.image.clone());
        });
}

/// Whether an image shows more than one flat colour (shader pipelines compile in the background,
/// slowly on a software rasterizer, and until then only the clear colour is drawn).
pub fn is_drawn(image: &Image) -> bool {
    let Ok(first) = image.get_color_at(0, 0).map(|c| c.to_linear()) else {
        return false;
    };
    (0..image.width()).step_by(5).any(|x| {
        (0..image.height()).step_by(5).any(|y| {
            image.get_color_at(x, y).is_ok_and(|c| {
                let c = c.to_linear();
                (c.red - first.red).abs()
                    + (c.green - first.green).abs()
                    + (c.blue - first.blue).abs()
                    > 0.01
            })
        })
    })
}

/// With a screenshot path: once the bake is applied, probes a frame every 10 until one is drawn,
/// waits 2 s more for the remaining pipelines, saves the final frame, and quits 30 frames later
/// if asked to.
fn screenshot_after_bake(
    mut commands: Commands,
    mut demo: ResMut<Demo>,
    status: Res<BakeStatus>,
    captured: Res<Captured>,
    mut exit: MessageWriter<AppExit>,
) {
    let waiting = demo.options.apply_bake.is_none() && demo.options.bake_on_load;
    if demo.options.screenshot.is_none() || (waiting && status.completed == 0) {
        return;
    }
    demo.frames_since_bake += 1;
    let latest = captured.0.lock().expect("capture lock").clone();
    match demo.stage {
        ScreenshotStage::Probing => {
            if latest.as_ref().is_some_and(is_drawn) {
                demo.stage = ScreenshotStage::Settling(std::time::Instant::now());
            } else if demo.frames_since_bake.is_multiple_of(10)
                && (latest.is_some() || !demo.requested)
            {
                demo.requested = true;
                commands.trigger(CaptureFrame);
            }
        }
        ScreenshotStage::Settling(since) => {
            if since.elapsed().as_secs_f32() > 2.0 {
                demo.stage = ScreenshotStage::Saving;
                demo.save = true;
                commands.trigger(CaptureFrame);
            }
        }
        ScreenshotStage::Saving => {
            if latest.is_some() {
                demo.stage = ScreenshotStage::Done;
                demo.frames_since_bake = 0;
            }
        }
        ScreenshotStage::Done => {
            if demo.options.exit_after_screenshot && demo.frames_since_bake > 30 {
                exit.write(AppExit::Success);
            }
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum ScreenshotStage {
    Probing,
    Settling(std::time::Instant),
    Saving,
    Done,
}
