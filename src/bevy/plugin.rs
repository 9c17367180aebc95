//! `RadiosityPlugin`: bake lightmaps from inside a running Bevy app and show them.
//!
//! Data flow: entities with [`BakeLightmap`], a `Mesh3d` and a `MeshMaterial3d<StandardMaterial>`,
//! and Bevy's point, spot and directional lights, are read from the `World` into the core's
//! [`ImportedScene`] (meshes under their `GlobalTransform`; albedo = base colour × (1 − metallic);
//! emitted radiance = `emissive`, in Bevy's units, nits; lights converted back to glTF's units:
//! candela = lumens / 4π, lux as is, colours linear) → [`crate::bake::bake`] runs on a thread of
//! its own (its inner loops on rayon's pool), so frames keep rendering → the files are written
//! atomically under
//! [`RadiositySettings::output_dir`] → each entity gets a mesh with `ATTRIBUTE_UV_1` and a
//! [`Lightmap`] whose image holds irradiance / π, and lights stop lighting baked diffuse twice
//! (`affects_lightmapped_mesh_diffuse`) when the lightmaps hold their direct light.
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
//! Limits: base colour textures are not sampled here (the glTF path of `radiosity bake` does
//! that); a re-bake whose lightmap changes size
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
    BakeMode, BakeProgress, BakeSettings, Baked, GatherScope, InstanceLightmap, Quality, bake,
};
use crate::bevy::runtime::{LightmapSwap, LightmapSwapPlugin, LightmapSwaps, swap_lightmap};
use crate::core::formfactor::Method;
use crate::core::lights::{LightKind, PunctualLight};
use crate::core::refine::SubdivisionMode;
use crate::io::gltf_import::{ImportedScene, Material, MeshInstance, Primitive};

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
    pub texels_per_unit: f32,
    /// Full: direct and indirect light (realtime lights then skip lightmapped diffuse);
    /// indirect: everything but punctual lights' direct light, which Bevy keeps drawing.
    pub mode: BakeMode,
    /// Where the files go (EXR, PNG previews, manifest, glb), e.g. `assets/lightmaps`; `None`
    /// keeps the bake in memory only.
    pub output_dir: Option<PathBuf>,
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
    /// Far slower, more accurate on any mesh; the status shows its progress.
    pub final_gather_rays: usize,
    /// Which texels the final gather gathers.
    pub final_gather_scope: GatherScope,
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
            hotkey: Some(KeyCode::F9),
            preview_every_shots: 25,
            subdivision: core.refinement.mode,
            max_elements: core.refinement.max_elements,
            final_gather_rays: core.final_gather_rays,
            final_gather_scope: core.final_gather_scope,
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
            ..self.quality.settings()
        };
        settings.solver.method = self.method;
        settings.solver.dome.frequency = self.dome_frequency;
        settings.solver.convergence = self.convergence;
        settings.refinement.mode = self.subdivision;
        settings.refinement.max_elements = self.max_elements;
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
    progress: Arc<Mutex<(String, usize, f64)>>,
    /// The latest preview not yet shown (older ones are dropped: only the newest matters).
    preview: Arc<Mutex<Option<Vec<InstanceLightmap>>>>,
    cancel: Arc<AtomicBool>,
    mode: BakeMode,
    /// What the app showed before the first preview changed it, to put back on failure.
    before: Option<Shown>,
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
            .register_type::<RadiositySettings>()
            .register_type::<BakeStatus>()
            .init_resource::<RadiositySettings>()
            .init_resource::<BakeStatus>()
            .add_observer(start_bake)
            .add_observer(cancel_bake)
            .add_systems(
                Update,
                (bake_hotkey, poll_bake).chain().after(LightmapSwaps),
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

fn cancel_bake(_: On<CancelBake>, running: Option<Res<RunningBake>>) {
    if let Some(running) = running {
        running.cancel.store(true, Ordering::Relaxed);
    }
}

/// A Bevy mesh as the core's primitive (local space).
pub fn primitive_from_mesh(name: &str, mesh: &Mesh) -> Result<Primitive, String> {
    use bevy::mesh::PrimitiveTopology;
    if mesh.primitive_topology() != PrimitiveTopology::TriangleList {
        return Err(format!("mesh {name:?}: only triangle lists can be baked"));
    }
    let positions = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
        Ok(Some(VertexAttributeValues::Float32x3(p))) => p.clone(),
        Ok(_) => return Err(format!("mesh {name:?}: no Float32x3 positions")),
        Err(_) => {
            return Err(format!(
                "mesh {name:?}: its data is in the render world only (keep RenderAssetUsages::MAIN_WORLD)"
            ));
        }
    };
    let indices: Vec<u32> = match mesh.indices() {
        Some(i) => i.iter().map(|k| k as u32).collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) || indices.iter().any(|&i| i as usize >= positions.len()) {
        return Err(format!("mesh {name:?}: bad indices"));
    }
    let normals = match mesh.attribute(Mesh::ATTRIBUTE_NORMAL) {
        Some(VertexAttributeValues::Float32x3(n)) => Some(n.clone()),
        _ => None,
    };
    let uv0 = match mesh.attribute(Mesh::ATTRIBUTE_UV_0) {
        Some(VertexAttributeValues::Float32x2(uv)) => Some(uv.clone()),
        _ => None,
    };
    Ok(Primitive {
        positions,
        normals,
        uv0,
        uv1: None,
        indices,
        material: None,
    })
}

/// Bevy's material as the core's (albedo, emission; textures not sampled).
pub fn material_from_standard(name: &str, m: &StandardMaterial) -> Material {
    let base = m.base_color.to_linear();
    let emissive = m.emissive;
    Material {
        name: name.into(),
        base_colour: DVec3::new(base.red as f64, base.green as f64, base.blue as f64),
        base_colour_texture: None,
        emission: DVec3::new(
            emissive.red as f64,
            emissive.green as f64,
            emissive.blue as f64,
        )
        .max(DVec3::ZERO),
        emissive_factor: [emissive.red, emissive.green, emissive.blue],
        emissive_strength: 1.0,
        base_colour_factor: [base.red, base.green, base.blue, base.alpha],
        metallic: m.metallic,
        roughness: m.perceptual_roughness,
    }
}

fn linear(color: Color) -> DVec3 {
    let c = color.to_linear();
    DVec3::new(c.red as f64, c.green as f64, c.blue as f64)
}

fn world_matrix(transform: &GlobalTransform) -> DMat4 {
    transform.to_matrix().as_dmat4()
}

/// What a [`BakeLightmap`] entity contributes.
type BakeTarget = (
    Entity,
    &'static Mesh3d,
    &'static MeshMaterial3d<StandardMaterial>,
    &'static GlobalTransform,
    &'static BakeLightmap,
    Option<&'static Name>,
);

#[allow(clippy::too_many_arguments)]
fn start_bake(
    _: On<BakeLightmaps>,
    mut commands: Commands,
    running: Option<Res<RunningBake>>,
    mut status: ResMut<BakeStatus>,
    settings: Res<RadiositySettings>,
    targets: Query<BakeTarget>,
    meshes: Res<Assets<Mesh>>,
    materials: Res<Assets<StandardMaterial>>,
    points: Query<(&PointLight, &GlobalTransform, Option<&Name>)>,
    spots: Query<(&SpotLight, &GlobalTransform, Option<&Name>)>,
    suns: Query<(&DirectionalLight, &GlobalTransform, Option<&Name>)>,
) {
    if running.is_some() {
        warn!("radiosity: a bake is already running; request refused");
        status.message = "refused: a bake is already running".into();
        return;
    }
    let mut scene = ImportedScene::default();
    let mut entities = Vec::new();
    let mut densities = Vec::new();
    // A fixed order (by entity) so the same scene bakes the same files.
    let mut targets: Vec<_> = targets.iter().collect();
    targets.sort_by_key(|t| t.0);
    for (entity, mesh, material, transform, marker, name) in targets {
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
        let material = materials
            .get(&material.0)
            .map(|m| material_from_standard(&name, m))
            .unwrap_or_default();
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
        });
        entities.push(entity);
        densities.push(marker.texel_density_scale);
    }
    scene.lights = lights_from_world(&points, &spots, &suns);
    if scene.instances.is_empty() {
        warn!("radiosity: nothing to bake (no BakeLightmap entity with a loaded mesh)");
        status.message = "nothing to bake".into();
        return;
    }
    let mut bake_settings = settings.bake_settings();
    // One density for the bake: the largest scale asked for (per-mesh densities would need one
    // atlas setting per instance, which the core takes per bake).
    let scale = densities.iter().cloned().fold(0.0f32, f32::max).max(1e-3);
    bake_settings.texels_per_unit *= scale;
    let progress = Arc::new(Mutex::new(("unwrap".to_string(), 0usize, 1.0f64)));
    let preview = Arc::new(Mutex::new(None));
    let cancel = Arc::new(AtomicBool::new(false));
    let spawned = spawn_bake(
        scene,
        bake_settings,
        settings.output_dir.clone(),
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
        progress,
        preview,
        cancel,
        mode: settings.mode,
        before: None,
    });
}

/// Bevy's point, spot and directional lights in glTF's units (candela = lumens / 4π, lux as
/// is, colours linear).
fn lights_from_world(
    points: &Query<(&PointLight, &GlobalTransform, Option<&Name>)>,
    spots: &Query<(&SpotLight, &GlobalTransform, Option<&Name>)>,
    suns: &Query<(&DirectionalLight, &GlobalTransform, Option<&Name>)>,
) -> Vec<PunctualLight> {
    let mut lights = Vec::new();
    let name = |n: Option<&Name>, kind: &str| n.map_or_else(|| kind.to_string(), |n| n.to_string());
    let four_pi = 4.0 * std::f64::consts::PI;
    for (light, transform, n) in points {
        lights.push(PunctualLight {
            name: name(n, "point"),
            kind: LightKind::Point {
                position: transform.translation().as_dvec3(),
                range: light.range as f64,
            },
            // Bevy's lumens back to candela: its renderer divides by 4π too.
            intensity: linear(light.color) * (light.intensity as f64 / four_pi),
        });
    }
    for (light, transform, n) in spots {
        lights.push(PunctualLight {
            name: name(n, "spot"),
            kind: LightKind::Spot {
                position: transform.translation().as_dvec3(),
                direction: transform.forward().as_vec3().as_dvec3(),
                range: light.range as f64,
                inner_angle: light.inner_angle as f64,
                outer_angle: light.outer_angle as f64,
            },
            intensity: linear(light.color) * (light.intensity as f64 / four_pi),
        });
    }
    for (light, transform, n) in suns {
        lights.push(PunctualLight {
            name: name(n, "directional"),
            kind: LightKind::Directional {
                direction: transform.forward().as_vec3().as_dvec3(),
            },
            intensity: linear(light.color) * light.illuminance as f64,
        });
    }
    lights
}

/// What the bake thread shares with the app: its phase, shots and unshot fraction; the latest
/// preview; the cancel flag.
type Shared = (
    Arc<Mutex<(String, usize, f64)>>,
    Arc<Mutex<Option<Vec<InstanceLightmap>>>>,
    Arc<AtomicBool>,
);

/// Bakes `scene` on a thread of its own and writes its files under `output_dir` (atomically,
/// so a failed or cancelled bake leaves the last good ones).
fn spawn_bake(
    scene: ImportedScene,
    bake_settings: BakeSettings,
    output_dir: Option<PathBuf>,
    (task_progress, task_preview, task_cancel): Shared,
) -> std::io::Result<std::thread::JoinHandle<Result<(ImportedScene, Baked), String>>> {
    std::thread::Builder::new()
        .name("radiosity bake".into())
        .spawn(move || {
            let baked = bake(&scene, &bake_settings, &[], |p| {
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
            if let Some(dir) = output_dir {
                task_progress.lock().expect("progress lock").0 = "write".into();
                let files = crate::io::output::render_bake_files(&scene, &baked, &bake_settings)?;
                crate::io::output::write_bake_files(&dir, &files)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            Ok((scene, baked))
        })
}

/// The lightmap as an `Rgba16Float` image (filterable everywhere), values clamped to half range.
pub fn lightmap_image(lightmap: &crate::bake::lightmap::Lightmap) -> Image {
    let mut data = Vec::with_capacity(lightmap.texels.len() * 8);
    for t in &lightmap.texels {
        for c in [t.x, t.y, t.z, 1.0] {
            let c = if c.is_finite() {
                c.clamp(0.0, 65504.0)
            } else {
                0.0
            };
            data.extend_from_slice(&half::f16::from_f64(c).to_le_bytes());
        }
    }
    Image::new(
        Extent3d {
            width: lightmap.width,
            height: lightmap.height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba16Float,
        RenderAssetUsages::default(),
    )
}

/// The mesh re-indexed by the unwrap (vertices split along chart seams: each output vertex
/// copies input vertex `xref`), with `ATTRIBUTE_UV_1`.
pub fn mesh_with_uv1(mesh: &Mesh, unwrapped: &crate::bake::UnwrappedPrimitive) -> Mesh {
    let mut out = Mesh::new(mesh.primitive_topology(), mesh.asset_usage);
    for (attribute, values) in mesh.attributes() {
        if attribute.id == Mesh::ATTRIBUTE_UV_1.id {
            continue;
        }
        out.insert_attribute(*attribute, remap(values, &unwrapped.xref));
    }
    // Bevy 0.19's pbr_fragment.wgsl reads `uv` whenever the mesh has UV_1 (VERTEX_UVS_B) but
    // declares it only with UV_0: a mesh with UV_1 and no UV_0 fails to compile its shader.
    if mesh.attribute(Mesh::ATTRIBUTE_UV_0).is_none() {
        out.insert_attribute(Mesh::ATTRIBUTE_UV_0, unwrapped.uv1.clone());
    }
    out.insert_attribute(Mesh::ATTRIBUTE_UV_1, unwrapped.uv1.clone());
    out.insert_indices(Indices::U32(unwrapped.indices.clone()));
    out
}

fn remap(values: &VertexAttributeValues, xref: &[u32]) -> VertexAttributeValues {
    use VertexAttributeValues as V;
    macro_rules! pick {
        ($($variant:ident),*) => {
            match values {
                $(V::$variant(v) => V::$variant(xref.iter().map(|&i| v[i as usize]).collect()),)*
            }
        };
    }
    pick!(
        Float32,
        Sint32,
        Uint32,
        Float32x2,
        Sint32x2,
        Uint32x2,
        Float32x3,
        Sint32x3,
        Uint32x3,
        Float32x4,
        Sint32x4,
        Uint32x4,
        Sint16x2,
        Snorm16x2,
        Uint16x2,
        Unorm16x2,
        Sint16x4,
        Snorm16x4,
        Uint16x4,
        Unorm16x4,
        Sint8x2,
        Snorm8x2,
        Uint8x2,
        Unorm8x2,
        Sint8x4,
        Snorm8x4,
        Uint8x4,
        Unorm8x4,
        Uint8,
        Sint8,
        Unorm8,
        Snorm8,
        Uint16,
        Sint16,
        Unorm16,
        Snorm16,
        Float16,
        Float16x2,
        Float16x4,
        Float64,
        Float64x2,
        Float64x3,
        Float64x4,
        Unorm10_10_10_2,
        Unorm8x4Bgra
    )
}

/// A baked entity as `poll_bake` sees it: mesh, lightmap, visibility, pending lightmap change.
type ShowTarget = (
    &'static Mesh3d,
    Option<&'static Lightmap>,
    Option<&'static Visibility>,
    Option<&'static LightmapSwap>,
);

/// What `poll_bake` changes in the world.
#[derive(bevy::ecs::system::SystemParam)]
struct Shows<'w, 's> {
    commands: Commands<'w, 's>,
    images: ResMut<'w, Assets<Image>>,
    meshes: ResMut<'w, Assets<Mesh>>,
    targets: Query<'w, 's, ShowTarget>,
    points: Query<'w, 's, (Entity, &'static mut PointLight)>,
    spots: Query<'w, 's, (Entity, &'static mut SpotLight)>,
    suns: Query<'w, 's, (Entity, &'static mut DirectionalLight)>,
}

impl Shows<'_, '_> {
    /// What the app shows now for `entities`, with copies of the lightmaps' images.
    fn snapshot(&self, entities: &[Entity]) -> Shown {
        let meshes = entities
            .iter()
            .filter_map(|&entity| {
                let (mesh, lightmap, _, _) = self.targets.get(entity).ok()?;
                let lightmap = lightmap.map(|l| (l.clone(), self.images.get(&l.image).cloned()));
                Some(ShownMesh {
                    entity,
                    mesh: mesh.0.clone(),
                    lightmap,
                })
            })
            .collect();
        let lights = self
            .points
            .iter()
            .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse))
            .chain(
                self.spots
                    .iter()
                    .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse)),
            )
            .chain(
                self.suns
                    .iter()
                    .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse)),
            )
            .collect();
        Shown { meshes, lights }
    }

    /// Shows `lightmaps` on `entities`: with `new_meshes`, each gets a mesh with UV_1 made from
    /// its current mesh (only once per bake: the unwrap refers to the mesh the bake read), then
    /// the lightmap, in place when an image of the same size is there (see the module docs on
    /// bevy#20299).
    fn show(&mut self, entities: &[Entity], lightmaps: &[InstanceLightmap], new_meshes: bool) {
        for lm in lightmaps {
            let entity = entities[lm.instance];
            let Ok((mesh3d, existing, visibility, pending)) = self.targets.get(entity) else {
                continue;
            };
            let visible = visibility_after_swaps(visibility, pending);
            let image = lightmap_image(&lm.lightmap);
            let same_size = existing
                .and_then(|l| self.images.get(&l.image))
                .is_some_and(|i| i.width() == image.width() && i.height() == image.height());
            if new_meshes {
                let Some(source) = self.meshes.get(&mesh3d.0) else {
                    continue;
                };
                let mesh = mesh_with_uv1(source, &lm.primitives[0]);
                let handle = self.meshes.add(mesh);
                self.commands.entity(entity).insert(Mesh3d(handle));
            }
            if same_size {
                let existing = existing.expect("checked above");
                let _ = self.images.insert(existing.image.id(), image);
            } else {
                let lightmap = Lightmap {
                    image: self.images.add(image),
                    uv_rect: Rect::new(0.0, 0.0, 1.0, 1.0),
                    bicubic_sampling: false,
                };
                let mut e = self.commands.entity(entity);
                if existing.is_some() {
                    swap_lightmap(&mut e, Some(lightmap), visible);
                } else {
                    // A preview's lightmap may still be swapping in: this one supersedes it.
                    e.remove::<LightmapSwap>().insert((lightmap, visible));
                }
            }
        }
    }

    /// With direct light baked in, realtime lights must not add it again to lightmapped diffuse.
    fn set_realtime_diffuse(&mut self, mode: BakeMode) {
        let realtime_diffuse = mode == BakeMode::Indirect;
        for (_, mut l) in &mut self.points {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
        for (_, mut l) in &mut self.spots {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
        for (_, mut l) in &mut self.suns {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
    }

    /// Puts back what a snapshot holds.
    fn restore(&mut self, shown: Shown) {
        for ShownMesh {
            entity,
            mesh,
            lightmap,
        } in shown.meshes
        {
            let (current, visible) = match self.targets.get(entity) {
                Ok((_, l, visibility, swap)) => {
                    (l.cloned(), visibility_after_swaps(visibility, swap))
                }
                Err(_) => (None, Visibility::default()),
            };
            let mut e = self.commands.entity(entity);
            e.insert(Mesh3d(mesh));
            match (lightmap, current) {
                (Some((lightmap, image)), Some(current)) if current.image == lightmap.image => {
                    if let Some(image) = image {
                        let _ = self.images.insert(lightmap.image.id(), image);
                    }
                }
                (Some((lightmap, image)), _) => {
                    if let Some(image) = image {
                        let _ = self.images.insert(lightmap.image.id(), image);
                    }
                    swap_lightmap(&mut e, Some(lightmap), visible);
                }
                (None, Some(_)) => swap_lightmap(&mut e, None, visible),
                (None, None) => {}
            }
        }
        for (entity, flag) in shown.lights {
            if let Ok((_, mut l)) = self.points.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            } else if let Ok((_, mut l)) = self.spots.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            } else if let Ok((_, mut l)) = self.suns.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            }
        }
    }
}

fn poll_bake(
    running: Option<ResMut<RunningBake>>,
    mut status: ResMut<BakeStatus>,
    mut shows: Shows,
) {
    let Some(mut running) = running else {
        return;
    };
    {
        let progress = running.progress.lock().expect("progress lock");
        status.phase = progress.0.clone();
        status.shots = progress.1;
        status.unshot_fraction = progress.2;
    }
    let preview = running.preview.lock().expect("preview lock").take();
    if let Some(lightmaps) = preview {
        let first = running.before.is_none();
        if first {
            running.before = Some(shows.snapshot(&running.entities));
        }
        shows.show(&running.entities, &lightmaps, first);
        shows.set_realtime_diffuse(running.mode);
        status.previews += 1;
    }
    if !running.task.as_ref().is_some_and(|t| t.is_finished()) {
        return;
    }
    let result = match running.task.take().map(std::thread::JoinHandle::join) {
        Some(Ok(result)) => result,
        _ => Err("the bake thread panicked".to_string()),
    };
    let entities = std::mem::take(&mut running.entities);
    let (mode, before) = (running.mode, running.before.take());
    shows.commands.remove_resource::<RunningBake>();
    status.running = false;
    status.phase.clear();
    let (_, baked) = match result {
        Ok(done) => done,
        Err(message) => {
            if let Some(before) = before {
                shows.restore(before);
            }
            warn!("radiosity: bake failed or cancelled ({message}); previous lightmaps kept");
            status.message = message;
            return;
        }
    };
    shows.show(&entities, &baked.lightmaps, before.is_none());
    shows.set_realtime_diffuse(mode);
    status.completed += 1;
    status.message = format!(
        "baked {} lightmaps: {} shots, unshot {:.1e}, {:.2} s solve",
        baked.lightmaps.len(),
        baked.report.shots,
        baked.report.unshot_fraction,
        baked.report.seconds.solve
    );
    info!("radiosity: {}", status.message);
}

/// The visibility an entity returns to once a running swap is done (or has now).
fn visibility_after_swaps(
    visibility: Option<&Visibility>,
    swap: Option<&LightmapSwap>,
) -> Visibility {
    swap.map_or_else(|| visibility.copied().unwrap_or_default(), |s| s.visibility)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::math::primitives::Cuboid;
    use bevy::mesh::{MeshBuilder, Meshable, PrimitiveTopology};

    #[test]
    fn a_scaled_turned_cuboid_becomes_six_outward_quads_of_the_right_area() {
        let mesh = Cuboid::new(1.0, 2.0, 3.0).mesh().build();
        let transform = GlobalTransform::from(
            Transform::from_xyz(5.0, 0.0, -1.0)
                .with_rotation(Quat::from_rotation_y(0.3))
                .with_scale(Vec3::splat(2.0)),
        );
        let mut primitive = primitive_from_mesh("box", &mesh).unwrap();
        assert_eq!(primitive.indices.len(), 36);
        let white = StandardMaterial {
            base_color: Color::WHITE,
            ..Default::default()
        };
        primitive.material = Some(0);
        let scene = ImportedScene {
            instances: vec![MeshInstance {
                node_index: 0,
                node_name: "box".into(),
                mesh_index: 0,
                mesh_name: "box".into(),
                world_from_local: world_matrix(&transform),
                primitives: vec![primitive],
                occluder_only: false,
            }],
            materials: vec![material_from_standard("white", &white)],
            ..Default::default()
        };
        // The bake's own path: its albedo cap, its quads.
        let settings = BakeSettings::default();
        let surfaces = crate::bake::radiosity_scene(&scene, &settings);
        assert_eq!(surfaces.surfaces.len(), 6);
        // 2·(1·2 + 2·3 + 1·3) = 22 m², scaled by 2² = 88 m².
        let area: f64 = surfaces.surfaces.iter().map(|s| s.area()).sum();
        assert!((area - 88.0).abs() < 1e-4, "{area}");
        let centre = DVec3::new(5.0, 0.0, -1.0);
        for s in &surfaces.surfaces {
            assert!(s.normal().dot(s.centroid() - centre) > 0.0, "{} faces inward", s.name);
            assert_eq!(s.albedo, DVec3::splat(settings.max_albedo));
        }
        surfaces.validate().unwrap();
    }

    #[test]
    fn unsupported_meshes_are_named_errors() {
        let points = Mesh::new(PrimitiveTopology::PointList, Default::default());
        let error = primitive_from_mesh("p", &points).unwrap_err();
        assert!(error.contains("\"p\"") && error.contains("triangle lists"), "{error}");
        let empty = Mesh::new(PrimitiveTopology::TriangleList, Default::default());
        assert!(primitive_from_mesh("e", &empty).unwrap_err().contains("positions"));
        let broken = Mesh::new(PrimitiveTopology::TriangleList, Default::default())
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_POSITION,
                vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            )
            .with_inserted_indices(Indices::U32(vec![0, 1, 7]));
        assert!(primitive_from_mesh("b", &broken).unwrap_err().contains("bad indices"));
        // Negative emission is no light.
        let dark = StandardMaterial {
            emissive: LinearRgba::new(-1.0, 0.0, 2.0, 1.0),
            ..Default::default()
        };
        assert_eq!(material_from_standard("d", &dark).emission, DVec3::new(0.0, 0.0, 2.0));
    }
}
