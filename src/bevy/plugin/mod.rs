//! `RadiosityPlugin`: bake lightmaps from inside a running Bevy app and show them.
//!
//! Data flow: entities with [`BakeLightmap`], a `Mesh3d` and a `MeshMaterial3d<StandardMaterial>`,
//! and Bevy's point, spot and directional lights, are read from the `World` into the core's
//! [`ImportedScene`] (meshes under their `GlobalTransform`; albedo = base colour × base colour
//! texture × (1 − metallic);
//! emitted radiance = `emissive` × emissive texture, in Bevy's units, nits; lights converted back to glTF's units:
//! candela = lumens / 4π, lux as is, colours linear) → [`crate::bake::bake`] runs on a thread of
//! its own (its inner loops on rayon's pool), so frames keep rendering → the files are written
//! atomically under
//! [`RadiositySettings::output_dir`] → each entity gets a mesh with `ATTRIBUTE_UV_1` and a
//! [`Lightmap`] whose image holds irradiance / π, and lights stop lighting baked diffuse twice
//! (`affects_lightmapped_mesh_diffuse`) when the lightmaps hold their direct light.
//!
//! Irradiance volumes: an entity with [`BakeIrradianceVolume`] and a `Transform` (Bevy's
//! light-probe box, the unit cube under it) is baked with the lightmaps from the same solution
//! ([`crate::bake::irradiance_volume`]), and gets an `IrradianceVolume` (with its `LightProbe`)
//! whose 3D image holds the ambient cubes, so objects that move through it take the baked light.
//! It does not light the lightmapped meshes (their lightmaps hold that light already).
//!
//! Re-bakes resume: the last finished bake's solve is kept ([`crate::bake::BakeState`]), and a
//! bake of the same meshes after an edit of lights, emission or base colours starts from it and
//! shoots only the change of light ([`crate::bake::bake_from`]; [`BakeStatus::resumed`] says
//! whether it could). With [`RadiositySettings::rebake_on_change`] such an edit starts the
//! re-bake by itself.
//!
//! Start a bake with `commands.trigger(BakeLightmaps)` or the hotkey ([`RadiositySettings::hotkey`],
//! default F9); cancel with `commands.trigger(CancelBake)`. A request while a bake runs is refused
//! with a warning. [`BakeStatus`] has the phase, shots and unshot fraction.
//!
//! Live preview: every [`RadiositySettings::preview_every_shots`] shots the core hands over the
//! lightmaps of the solution so far, with the ambient term for the light still unshot (Cohen et
//! al. 1988 §4), and the app shows them at once: the meshes get their UV_1 and `Lightmap` at the
//! first preview, and later previews (and the result, which has the same size) are written into
//! those images in place, so the light spreads through the scene as it is shot. What the app
//! showed before the bake is kept aside; a bake that fails or is cancelled puts it back (meshes,
//! lightmaps, lights), so only a finished bake replaces the last good lightmaps, on screen and on
//! disk.
//!
//! Textures: a `StandardMaterial`'s `base_color_texture` and `emissive_texture` (any format
//! `Image::get_color_at` reads, on the UV sets their channels name, after `uv_transform`) are
//! sampled as the glTF path of `radiosity bake` samples glTF's: the base colour per element,
//! the emission per surface (an emissive texture is a light source); one that is not loaded or
//! not readable (block-compressed) is warned about and left out.
//!
//! Limits: an emissive texture's detail within one triangle (or merged quad) is averaged away;
//! a re-bake whose lightmap changes size
//! re-inserts the `Lightmap` a frame later (bevy#20299: extraction skips entities already
//! extracted), one of the same size is written into the existing image in place.

use bevy::asset::RenderAssetUsages;
use bevy::image::Image;
use bevy::light::{DirectionalLight, PointLight, SpotLight};
use bevy::math::Rect;
use bevy::mesh::{Indices, Mesh, Mesh3d, VertexAttributeValues};
use bevy::pbr::{Lightmap, MeshMaterial3d, StandardMaterial};
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use glam::{DMat4, DVec3};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use crate::bake::{
    BakeMode, BakeProgress, BakeSettings, Baked, GatherScope, InstanceLightmap, Quality, ReadOuts,
    VolumeBox, bake_from,
};
use crate::bevy::runtime::{
    LightmapSwap, LightmapSwapPlugin, LightmapSwaps, swap_lightmap, visibility_to_keep,
};
use crate::core::formfactor::Method;
use crate::core::lights::{LightKind, PunctualLight};
use crate::core::refine::SubdivisionMode;
use crate::io::gltf_import::{ImportedScene, Material, MeshInstance, Primitive, Texture};

mod apply;
mod scene;

use apply::poll_bake;
pub use apply::{InAppLightLayers, lightmap_image, mesh_with_uv1, volume_image};
use scene::{attach_textures, lights_from_world, world_matrix};
pub use scene::{material_from_standard, primitive_from_mesh, texture_from_image};

/// Bakes and applies lightmaps; see the module docs.
pub struct RadiosityPlugin;

/// Marks a static mesh entity for baking.
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Component)]
pub struct BakeLightmap {
    /// Multiplies [`RadiositySettings::texels_per_unit`] for this mesh.
    pub texel_density_scale: f32,
}

impl Default for BakeLightmap {
    fn default() -> Self {
        Self {
            texel_density_scale: 1.0,
        }
    }
}

/// On a light or a [`BakeLightmap`] entity: with per-light layers
/// ([`RadiositySettings::layers`]), its light goes into the layer of this name, with every
/// light and mesh so named (a room's lamps switched as one) — the glTF node extras
/// `{"radiosity": {"layer": NAME}}` of the CLI's scenes.
#[derive(Component, Reflect, Clone, Debug, PartialEq, Eq)]
#[reflect(Component)]
pub struct LightLayerGroup(pub String);

/// A light kind's entities as the bake reads them.
pub(crate) type BakedLights<'w, 's, L> = Query<
    'w,
    's,
    (
        Entity,
        &'static L,
        &'static GlobalTransform,
        Option<&'static Name>,
        Option<&'static LightLayerGroup>,
    ),
>;

/// On an entity with a `Transform`: bake an irradiance volume over its light-probe box (the
/// unit cube [−½, ½]³ under the entity's `GlobalTransform`) with the lightmaps, and give the
/// entity the `IrradianceVolume` it makes (see the module docs).
#[derive(Component, Reflect, Clone, Copy, Debug, Default, PartialEq)]
#[reflect(Component)]
#[require(Transform)]
pub struct BakeIrradianceVolume {
    /// Voxels along the box's x, y and z; `None`: about one an element size, at least 2 a side
    /// and at most 4,096 voxels.
    pub resolution: Option<UVec3>,
    /// Rays each voxel face gathers; `None`: [`crate::bake::irradiance_volume::DEFAULT_VOLUME_RAYS`].
    pub rays: Option<usize>,
}

/// How bakes run: a [`Quality`] preset, and the knobs an app most often sets over it.
///
/// [`RadiositySettings::from_quality`] fills the knobs from a preset; [`Default`] is the
/// `Default` preset. The core's own setting types (form-factor method, mode, subdivision,
/// gather scope) are used as they are: they derive `Reflect` with the `bevy` feature.
#[derive(Resource, Reflect, Clone, Debug, PartialEq)]
#[reflect(Resource)]
pub struct RadiositySettings {
    /// The preset the other knobs start from ([`RadiositySettings::bake_settings`]).
    pub quality: Quality,
    pub method: Method,
    pub dome_frequency: u32,
    /// Stop when unshot power ≤ this × emitted power.
    pub convergence: f64,
    /// Lightmap texels per world unit; `None`: the core's default, 64 per metre in the scene's
    /// units (`BakeSettings::for_scene`).
    pub texels_per_unit: Option<f32>,
    /// Full: direct and indirect light (realtime lights then skip lightmapped diffuse);
    /// indirect: everything but punctual lights' direct light, which Bevy keeps drawing.
    pub mode: BakeMode,
    /// Where the files go (KTX2 lightmaps, PNG previews, manifest, glb), e.g.
    /// `assets/lightmaps`; `None` keeps the bake in memory only.
    pub output_dir: Option<PathBuf>,
    /// Also write each lightmap as a half-float EXR there (for Blender and inspection).
    pub write_exr: bool,
    /// The written lightmaps packed into shared atlas pages (default), or one file per mesh.
    /// The running app shows each mesh's own image either way.
    pub lightmap_pages: crate::io::output::LightmapPages,
    /// Key that starts a bake; `None` turns the hotkey off.
    pub hotkey: Option<KeyCode>,
    /// Show the solution so far every this many shots (live preview); 0 turns previews off.
    pub preview_every_shots: usize,
    /// Uniform elements, or adaptive refinement within `max_elements` (see
    /// [`crate::core::refine`]).
    pub subdivision: SubdivisionMode,
    /// The element budget of adaptive refinement.
    pub max_elements: usize,
    /// Final gather: each texel gathers its reflected light over its hemisphere with this many
    /// rays instead of reading the element field (`BakeSettings::final_gather_rays`); 0 is off.
    /// Slower, more accurate on any mesh; the status shows its progress. The default preset's
    /// 256 rays beside contacts (and on surfaces smaller than an element) are held to the
    /// preset's budget of ray casts (`BakeSettings::final_gather_budget`: a large scene gathers
    /// with fewer rays, or not).
    pub final_gather_rays: usize,
    /// Which texels the final gather gathers.
    pub final_gather_scope: GatherScope,
    /// The most memory a bake may need, bytes (`BakeSettings::memory_limit`): over it the bake
    /// fails before allocating, and the last good lightmaps stay; `None`: three quarters of the
    /// machine's memory.
    pub memory_limit: Option<u64>,
    /// After a finished bake, re-bake by itself when a light (its colour, intensity, range,
    /// cone or place) or a baked mesh's material (base colour, metallic, emissive) changes; the
    /// re-bake resumes from the last one's solve. Off by default: an app that animates its
    /// lights would re-bake every frame it changes them.
    pub rebake_on_change: bool,
    /// Per-light layers: each light (or [`LightLayerGroup`]) and emissive mesh baked into a
    /// layer of its own as well, and the lightmaps shown as Σ weight × colour × layer, each
    /// weight on its first source's [`crate::bevy::light_layers::BakedLightLayer`] (the
    /// shipping runtime's, for the same weights live); written beside the lightmaps where
    /// there is an `output_dir`. Off (one layer) by default.
    pub layers: crate::bake::LightLayers,
}

impl Default for RadiositySettings {
    fn default() -> Self {
        Self::from_quality(Quality::Default)
    }
}

impl RadiositySettings {
    /// The knobs of `quality`'s preset, with the app's defaults for output, hotkey and previews.
    pub fn from_quality(quality: Quality) -> Self {
        let core = quality.settings();
        Self {
            quality,
            method: core.solver.method,
            dome_frequency: core.solver.dome.frequency,
            convergence: core.solver.convergence,
            texels_per_unit: core.texels_per_unit,
            mode: core.mode,
            output_dir: Some(PathBuf::from("assets/lightmaps")),
            write_exr: false,
            lightmap_pages: Default::default(),
            hotkey: Some(KeyCode::F9),
            preview_every_shots: 25,
            subdivision: core.refinement.mode,
            max_elements: core.refinement.max_elements,
            final_gather_rays: core.final_gather_rays,
            final_gather_scope: core.final_gather_scope,
            memory_limit: core.memory_limit,
            rebake_on_change: false,
            layers: Default::default(),
        }
    }

    /// The core's settings: the preset's, with these knobs over it.
    pub fn bake_settings(&self) -> BakeSettings {
        let mut settings = BakeSettings {
            texels_per_unit: self.texels_per_unit,
            mode: self.mode,
            preview_every_shots: self.preview_every_shots,
            final_gather_rays: self.final_gather_rays,
            final_gather_scope: self.final_gather_scope,
            memory_limit: self.memory_limit,
            ..self.quality.settings()
        };
        settings.solver.method = self.method;
        settings.solver.dome.frequency = self.dome_frequency;
        settings.solver.convergence = self.convergence;
        settings.refinement.mode = self.subdivision;
        settings.refinement.max_elements = self.max_elements;
        settings.layers = self.layers;
        settings
    }
}

/// Starts a bake of every [`BakeLightmap`] entity (refused while one runs).
#[derive(Event, Clone, Copy, Debug, Default)]
pub struct BakeLightmaps;

/// Cancels the running bake; the previous lightmaps and files stay as they were.
#[derive(Event, Clone, Copy, Debug, Default)]
pub struct CancelBake;

/// Where the bake stands.
#[derive(Resource, Reflect, Clone, Debug, Default, PartialEq)]
#[reflect(Resource)]
pub struct BakeStatus {
    pub running: bool,
    /// "unwrap", "subdivide", "direct", "solve", "gather 0%" … "gather 100%" (the final
    /// gather, when the settings ask for one), "texels", "write", or "" when idle.
    pub phase: String,
    pub shots: usize,
    pub unshot_fraction: f64,
    /// Previews shown during the running (or last) bake.
    pub previews: u32,
    /// Bakes finished and applied since the app started.
    pub completed: u32,
    /// Whether the last finished bake resumed from the one before it (only the change of light
    /// shot), rather than baking afresh; false while a bake runs.
    pub resumed: bool,
    /// The last bake's outcome, for a UI or a log.
    pub message: String,
}

#[derive(Resource)]
struct RunningBake {
    /// The bake runs on its own thread, not a task of Bevy's `AsyncComputeTaskPool`: a bake
    /// holds its thread for seconds to minutes, and that pool (one thread on a two-core
    /// machine) also compiles Bevy's render pipelines and reads screenshots back, which would
    /// wait for the whole bake (seen in the preview render test).
    task: Option<std::thread::JoinHandle<Result<(ImportedScene, Baked), String>>>,
    entities: Vec<Entity>,
    /// The [`BakeIrradianceVolume`] entities, in the order of the bake's volumes.
    volume_entities: Vec<Entity>,
    progress: Arc<Mutex<(String, usize, f64)>>,
    /// The latest preview not yet shown (older ones are dropped: only the newest matters).
    preview: Arc<Mutex<Option<Vec<InstanceLightmap>>>>,
    cancel: Arc<AtomicBool>,
    mode: BakeMode,
    /// What the app showed before the first preview changed it, to put back on failure.
    before: Option<Shown>,
    /// The lights and materials this bake reads ([`sources_fingerprint`]).
    sources: String,
    /// The light entities, in the order of the bake's scene's lights.
    light_entities: Vec<Entity>,
}

/// What the last finished bake leaves for the next: its solve's state, which a re-bake of the
/// same meshes resumes from, and the lights and materials it baked ([`sources_fingerprint`]).
#[derive(Resource, Default)]
pub(crate) struct LastBake {
    state: Option<crate::bake::BakeState>,
    sources: Option<String>,
    /// The entities it baked, in its order: a change is looked for in their materials only
    /// (an entity the bake skipped would otherwise differ every frame).
    entities: Vec<Entity>,
}

/// The lights and materials a bake of `scene` reads, as text to compare: a change of any of
/// them (and nothing else) is what a resumed re-bake is for.
fn sources_fingerprint(scene: &ImportedScene) -> String {
    format!("{:?}|{:?}", scene.lights, scene.materials)
}

/// The meshes, lightmaps (with their images' contents) and light flags the app showed.
struct Shown {
    meshes: Vec<ShownMesh>,
    lights: Vec<(Entity, bool)>,
}

/// One entity's mesh and lightmap, with a copy of the lightmap's image.
struct ShownMesh {
    entity: Entity,
    mesh: Handle<Mesh>,
    lightmap: Option<(Lightmap, Option<Image>)>,
}

impl Plugin for RadiosityPlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<LightmapSwapPlugin>() {
            app.add_plugins(LightmapSwapPlugin);
        }
        app.register_type::<BakeLightmap>()
            .register_type::<BakeIrradianceVolume>()
            .register_type::<LightLayerGroup>()
            .register_type::<crate::bevy::light_layers::BakedLightLayer>()
            .register_type::<RadiositySettings>()
            .register_type::<BakeStatus>()
            .init_resource::<RadiositySettings>()
            .init_resource::<BakeStatus>()
            .init_resource::<LastBake>()
            .add_observer(start_bake)
            .add_observer(cancel_bake)
            .add_systems(
                Update,
                (
                    bake_hotkey,
                    rebake_on_change,
                    poll_bake,
                    apply::recombine_in_app_layers,
                )
                    .chain()
                    .after(LightmapSwaps),
            );
    }
}

fn bake_hotkey(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    settings: Res<RadiositySettings>,
    mut commands: Commands,
) {
    if let (Some(keys), Some(key)) = (keys, settings.hotkey)
        && keys.just_pressed(key)
    {
        commands.trigger(BakeLightmaps);
    }
}

/// With [`RadiositySettings::rebake_on_change`]: re-bake when the lights or the baked meshes'
/// materials differ from what the last finished bake read.
#[allow(clippy::too_many_arguments)]
fn rebake_on_change(
    settings: Res<RadiositySettings>,
    running: Option<Res<RunningBake>>,
    mut last: ResMut<LastBake>,
    targets: Query<BakeTarget>,
    materials: Res<Assets<StandardMaterial>>,
    points: BakedLights<PointLight>,
    spots: BakedLights<SpotLight>,
    suns: BakedLights<DirectionalLight>,
    mut commands: Commands,
) {
    if !settings.rebake_on_change || running.is_some() || last.sources.is_none() {
        return;
    }
    let mut scene = ImportedScene::default();
    for &entity in &last.entities {
        let Ok((entity, _, material, _, _, name, _)) = targets.get(entity) else {
            continue;
        };
        let name = name.map_or_else(|| format!("entity{}", entity.index()), |n| n.to_string());
        scene.materials.push(
            materials
                .get(&material.0)
                .map(|m| material_from_standard(&name, m))
                .unwrap_or_default(),
        );
    }
    scene.lights = lights_from_world(&points, &spots, &suns).0;
    let sources = sources_fingerprint(&scene);
    if last.sources.as_ref() != Some(&sources) {
        // Once per change: a failed re-bake is not retried every frame.
        last.sources = Some(sources);
        commands.trigger(BakeLightmaps);
    }
}

fn cancel_bake(_: On<CancelBake>, running: Option<Res<RunningBake>>) {
    if let Some(running) = running {
        running.cancel.store(true, Ordering::Relaxed);
    }
}

/// What a [`BakeLightmap`] entity contributes.
type BakeTarget = (
    Entity,
    &'static Mesh3d,
    &'static MeshMaterial3d<StandardMaterial>,
    &'static GlobalTransform,
    &'static BakeLightmap,
    Option<&'static Name>,
    Option<&'static LightLayerGroup>,
);

#[allow(clippy::too_many_arguments)]
fn start_bake(
    _: On<BakeLightmaps>,
    mut commands: Commands,
    running: Option<Res<RunningBake>>,
    mut status: ResMut<BakeStatus>,
    settings: Res<RadiositySettings>,
    targets: Query<BakeTarget>,
    last: Res<LastBake>,
    volumes: Query<(
        Entity,
        &GlobalTransform,
        &BakeIrradianceVolume,
        Option<&Name>,
    )>,
    meshes: Res<Assets<Mesh>>,
    materials: Res<Assets<StandardMaterial>>,
    images: Res<Assets<Image>>,
    points: BakedLights<PointLight>,
    spots: BakedLights<SpotLight>,
    suns: BakedLights<DirectionalLight>,
) {
    if running.is_some() {
        warn!("radiosity: a bake is already running; request refused");
        status.message = "refused: a bake is already running".into();
        return;
    }
    let mut scene = ImportedScene::default();
    let mut entities = Vec::new();
    let mut densities = Vec::new();
    let mut textures_read = Vec::new();
    // A fixed order (by entity) so the same scene bakes the same files.
    let mut targets: Vec<_> = targets.iter().collect();
    targets.sort_by_key(|t| t.0);
    for (entity, mesh, material, transform, marker, name, group) in targets {
        let name = name.map_or_else(|| format!("entity{}", entity.index()), |n| n.to_string());
        let Some(mesh) = meshes.get(&mesh.0) else {
            warn!("radiosity: {name}: mesh not loaded, skipped");
            continue;
        };
        let mut primitive = match primitive_from_mesh(&name, mesh) {
            Ok(p) => p,
            Err(e) => {
                warn!("radiosity: {e}; skipped");
                continue;
            }
        };
        let standard = materials.get(&material.0);
        let mut material = standard
            .map(|m| material_from_standard(&name, m))
            .unwrap_or_default();
        if let Some(standard) = standard
            && let Err(e) = attach_textures(
                standard,
                &images,
                &mut textures_read,
                &mut scene,
                &mut material,
                &mut primitive,
            )
        {
            warn!("radiosity: {name}: {e}");
        }
        primitive.material = Some(scene.materials.len());
        scene.materials.push(material);
        scene.instances.push(MeshInstance {
            node_index: scene.instances.len(),
            node_name: name.clone(),
            mesh_index: scene.instances.len(),
            mesh_name: name,
            world_from_local: world_matrix(transform),
            primitives: vec![primitive],
            occluder_only: false,
            light_layer: group.map(|g| g.0.clone()),
        });
        entities.push(entity);
        densities.push(marker.texel_density_scale);
    }
    let (lights, light_entities) = lights_from_world(&points, &spots, &suns);
    scene.lights = lights;
    if scene.instances.is_empty() {
        warn!("radiosity: nothing to bake (no BakeLightmap entity with a loaded mesh)");
        status.message = "nothing to bake".into();
        return;
    }
    let mut bake_settings = settings.bake_settings();
    // One density for the bake: the largest scale asked for (per-mesh densities would need one
    // atlas setting per instance, which the core takes per bake).
    let scale = densities.iter().cloned().fold(0.0f32, f32::max).max(1e-3);
    if scale != 1.0 {
        let resolved =
            bake_settings.for_scene(&crate::bake::radiosity_scene(&scene, &bake_settings));
        bake_settings.texels_per_unit = Some(resolved.texel_density() * scale);
    }
    let mut volumes: Vec<_> = volumes.iter().collect();
    volumes.sort_by_key(|v| v.0);
    let volume_entities: Vec<Entity> = volumes.iter().map(|v| v.0).collect();
    let boxes: Vec<VolumeBox> = volumes
        .into_iter()
        .map(|(entity, transform, volume, name)| VolumeBox {
            name: name.map_or_else(|| format!("volume{}", entity.index()), |n| n.to_string()),
            world_from_volume: glam::DAffine3::from_mat4(world_matrix(transform)),
            resolution: volume.resolution,
            rays: volume.rays,
        })
        .collect();
    let progress = Arc::new(Mutex::new(("unwrap".to_string(), 0usize, 1.0f64)));
    let preview = Arc::new(Mutex::new(None));
    let cancel = Arc::new(AtomicBool::new(false));
    let sources = sources_fingerprint(&scene);
    let spawned = spawn_bake(
        scene,
        boxes,
        last.state.clone(),
        bake_settings,
        settings.output_dir.clone().map(|dir| {
            (
                dir,
                crate::io::output::OutputFormats {
                    exr: settings.write_exr,
                    pages: settings.lightmap_pages,
                },
            )
        }),
        (progress.clone(), preview.clone(), cancel.clone()),
    );
    let task = match spawned {
        Ok(handle) => handle,
        Err(error) => {
            warn!("radiosity: could not start the bake thread: {error}");
            status.message = format!("could not start the bake thread: {error}");
            return;
        }
    };
    info!(
        "radiosity: baking {} meshes, {} lights",
        entities.len(),
        points.iter().count() + spots.iter().count() + suns.iter().count()
    );
    *status = BakeStatus {
        running: true,
        phase: "unwrap".into(),
        completed: status.completed,
        ..Default::default()
    };
    commands.insert_resource(RunningBake {
        task: Some(task),
        entities,
        volume_entities,
        progress,
        preview,
        cancel,
        mode: settings.mode,
        before: None,
        light_entities,
        sources,
    });
}

/// What the bake thread shares with the app: its phase, shots and unshot fraction; the latest
/// preview; the cancel flag.
type Shared = (
    Arc<Mutex<(String, usize, f64)>>,
    Arc<Mutex<Option<Vec<InstanceLightmap>>>>,
    Arc<AtomicBool>,
);

/// Bakes `scene` on a thread of its own and writes its files in those formats under the output
/// folder (atomically, so a failed or cancelled bake leaves the last good ones).
fn spawn_bake(
    scene: ImportedScene,
    volumes: Vec<VolumeBox>,
    previous: Option<crate::bake::BakeState>,
    bake_settings: BakeSettings,
    output: Option<(PathBuf, crate::io::output::OutputFormats)>,
    (task_progress, task_preview, task_cancel): Shared,
) -> std::io::Result<std::thread::JoinHandle<Result<(ImportedScene, Baked), String>>> {
    std::thread::Builder::new()
        .name("radiosity bake".into())
        .spawn(move || {
            let read_outs = ReadOuts {
                probes: &[],
                volumes: &volumes,
            };
            let baked = bake_from(&scene, &bake_settings, read_outs, previous.as_ref(), |p| {
                let mut shared = task_progress.lock().expect("progress lock");
                match p {
                    BakeProgress::Phase(phase) => shared.0 = phase.name().into(),
                    BakeProgress::Shot(s) => {
                        shared.1 = s.shots;
                        shared.2 = s.unshot_fraction;
                    }
                    BakeProgress::Preview(lightmaps) => {
                        *task_preview.lock().expect("preview lock") = Some(lightmaps.to_vec());
                    }
                    BakeProgress::Gather { done, total } => {
                        shared.0 = format!("gather {}%", 100 * done / total.max(1));
                    }
                }
                if task_cancel.load(Ordering::Relaxed) {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            })
            .map_err(|e| e.to_string())?;
            if let Some((dir, formats)) = output {
                task_progress.lock().expect("progress lock").0 = "write".into();
                let files =
                    crate::io::output::render_bake_files(&scene, &baked, &bake_settings, formats)?;
                crate::io::output::write_bake_files(&dir, &files)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            Ok((scene, baked))
        })
}
