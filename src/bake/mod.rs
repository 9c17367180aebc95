//! The lightmap bake: a glTF scene in, one lightmap per mesh instance out, as a pipeline of
//! named phases over the core ([`Phase`]), shared by the CLI and the Bevy plugin.
//!
//! Data flow, one phase after another, each a function with its own inputs and outputs:
//! 1. **validate** — settings the phases cannot honour are refused before any work; sizes left to
//!    the scene follow its unit and, within texel and element budgets, its size ([`budget`]);
//! 2. **unwrap** ([`unwrap`]) — each mesh instance's primitives go into one xatlas atlas in world
//!    space at `texels_per_unit` (or keep their TEXCOORD_1 with `keep_uv1`), shrunk if the atlas
//!    would exceed `max_atlas_size`;
//! 3. **subdivide** ([`surfaces`], [`subdivide`]) — triangles become radiosity surfaces, cut
//!    into patches and elements ([`crate::core::patches`]); with `refinement.mode` adaptive,
//!    contact outlines are split before any solve;
//! 4. **direct** ([`direct`], [`texels`]) — exact direct light at every texel (Lambert × shadow
//!    rays for emitting patches, Bevy's falloffs for punctual lights), planned once;
//! 5. **solve** ([`solve`]) — the elements' direct light, then progressive refinement of the
//!    reflected light to convergence; adaptive bakes repeat solve → mark → split
//!    ([`crate::core::refine`]) and the last solve, finished to the final tolerance, is the result;
//! 6. **gather** ([`final_gather`], optional) — reflected light gathered per texel over its
//!    hemisphere instead of read from the element field;
//! 7. **texels** ([`texels`], [`probes`]) — every covered texel gets E / π at the surface point
//!    it stands for (exact direct + interpolated or gathered indirect, none where the point is
//!    sealed), the padding and sealed texels are filled by dilation, and probes are read the
//!    same way;
//! 8. **volumes** ([`irradiance_volume`], where [`ReadOuts::volumes`] names boxes) — ambient
//!    cubes at every voxel of each box, for objects that move. Writing files is
//!    [`crate::io::output`]'s.
//!
//! Modes: `full` bakes all light; `indirect` leaves out the direct light of punctual lights,
//! which Bevy's realtime lights draw at runtime (emissive surfaces have no realtime counterpart:
//! their direct light stays baked). Probes follow the same mode.
//!
//! Determinism: every phase is a pure function of the scene and the settings; parallel loops
//! (rayon) write by index and every reduction runs in a fixed order.

pub mod budget;
pub mod direct;
pub mod final_gather;
pub mod gather;
pub mod irradiance_cache;
pub mod irradiance_volume;
pub mod layers;
pub mod lightmap;
pub mod memory;
pub mod probes;
pub mod report;
pub mod settings;
pub mod solve;
pub mod state;
pub mod subdivide;
pub mod surfaces;
pub mod texels;
pub mod unwrap;
pub mod xatlas;

use glam::DVec3;
use std::ops::ControlFlow;
use std::time::Instant;

use crate::io::gltf_import::{ImportedScene, MeshInstance};
use direct::DirectLight;
use lightmap::Lightmap;

pub use crate::io::manifest::BakeMode;
pub use irradiance_volume::{BakedVolume, VolumeBox};
pub use layers::BakedLayer;
pub use probes::{Probe, ProbeResult};
pub use report::{BakeError, BakeProgress, BakeReport, Phase, PhaseSeconds, RefinementPass};
pub use settings::{BakeSettings, DirectLighting, GatherScope, LightLayers, Quality};
pub use state::BakeState;
pub use subdivide::radiosity_scene;
pub use unwrap::UnwrappedPrimitive;

/// One mesh instance's lightmap and the UVs that address it.
#[derive(Clone, Debug)]
pub struct InstanceLightmap {
    /// Index into [`ImportedScene::instances`].
    pub instance: usize,
    pub lightmap: Lightmap,
    /// Per primitive: the unwrapped vertices (each refers to an input vertex) and triangles.
    pub primitives: Vec<UnwrappedPrimitive>,
    /// blake3 of the instance's local-space triangle corners (see [`geometry_hash`]).
    pub geometry_hash: String,
}

impl InstanceLightmap {
    /// Per texel whose centre lies inside one of the instance's triangles (in the lightmap's
    /// UV_1): its index in `lightmap.texels` and the world point it stands for. `instance` is
    /// the scene's instance [`InstanceLightmap::instance`] names. For tests and studies that
    /// hold texels to an answer known in the world.
    pub fn texel_points(&self, instance: &MeshInstance) -> Vec<(usize, DVec3)> {
        let (w, h) = (self.lightmap.width as usize, self.lightmap.height as usize);
        let mut out = Vec::new();
        for (p, unwrapped) in self.primitives.iter().enumerate() {
            let primitive = &instance.primitives[p];
            for (t, corners) in unwrapped.indices.chunks_exact(3).enumerate() {
                let uv = [0, 1, 2].map(|k| {
                    let c = corners[k];
                    let [u, v] = unwrapped.uv1[c as usize];
                    glam::DVec2::new(u as f64 * w as f64, v as f64 * h as f64)
                });
                let world = [0, 1, 2].map(|k| {
                    let i = primitive.indices[3 * t + k];
                    instance.world_position(primitive.positions[i as usize])
                });
                let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
                for y in 0..h {
                    for x in 0..w {
                        let c = glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                        let l0 = (uv[2] - uv[1]).perp_dot(c - uv[1]) / area;
                        let l1 = (uv[0] - uv[2]).perp_dot(c - uv[2]) / area;
                        let l2 = 1.0 - l0 - l1;
                        if l0 > 1e-6 && l1 > 1e-6 && l2 > 1e-6 {
                            out.push((y * w + x, world[0] * l0 + world[1] * l1 + world[2] * l2));
                        }
                    }
                }
            }
        }
        out
    }
}

/// The bake's result, in memory.
pub struct Baked {
    pub lightmaps: Vec<InstanceLightmap>,
    /// With [`LightLayers::PerLight`], each light's layer ([`layers`]): `lightmaps` is their sum.
    pub layers: Vec<BakedLayer>,
    /// With layers, what a later change of the lights' brightness reweighs them by
    /// ([`reweigh`]).
    pub layer_record: Option<layers::LayerRecord>,
    pub probes: Vec<ProbeResult>,
    /// One per [`ReadOuts::volumes`] box, in its order.
    pub volumes: Vec<BakedVolume>,
    /// What a later re-bake of an edited scene resumes from ([`bake_from`]); `None` for an
    /// adaptive element mesh.
    pub state: Option<BakeState>,
    pub report: BakeReport,
}

impl Baked {
    /// This bake with its lightmaps as its layers make them at `weights` (linear RGB, one per
    /// layer): Σ weight ⊙ layer (× the layer's scale), texel by texel — what the runtime shows
    /// at those weights. For tests and studies of layered bakes; a bake without layers keeps
    /// its lightmaps.
    pub fn at_layer_weights(&self, weights: &[DVec3]) -> Baked {
        let mut lightmaps = self.lightmaps.clone();
        if !self.layers.is_empty() {
            assert_eq!(weights.len(), self.layers.len(), "one weight per layer");
            for (k, lightmap) in lightmaps.iter_mut().enumerate() {
                lightmap.lightmap.texels = layers::weighted_texels(
                    self.layers
                        .iter()
                        .zip(weights)
                        .map(|(layer, w)| (&layer.lightmaps[k], *w * layer.scale)),
                    lightmap.lightmap.texels.len(),
                );
            }
        }
        Baked {
            lightmaps,
            layers: Vec::new(),
            layer_record: None,
            probes: Vec::new(),
            volumes: Vec::new(),
            state: None,
            report: self.report.clone(),
        }
    }

    /// How far `other` (a bake of the same scene with the same unwrap) is from this bake: the
    /// mean and the largest relative difference over this bake's covered texels, each texel's
    /// channel-summed difference over the larger of the two values and a floor of this bake's
    /// mean covered texel (texels in the dark count for what they add, not for their ratio).
    /// For re-bakes against fresh bakes, and seeds against seeds.
    pub fn texel_difference(&self, other: &Baked) -> (f64, f64) {
        let covered: Vec<f64> = self
            .lightmaps
            .iter()
            .flat_map(|l| l.lightmap.texels.iter().zip(&l.lightmap.covered))
            .filter(|(_, c)| **c)
            .map(|(t, _)| t.element_sum())
            .collect();
        let floor = covered.iter().sum::<f64>() / covered.len().max(1) as f64;
        let (mut sum, mut count, mut worst) = (0.0, 0usize, 0.0f64);
        for (x, y) in self.lightmaps.iter().zip(&other.lightmaps) {
            let pairs = x.lightmap.texels.iter().zip(&y.lightmap.texels);
            for ((p, q), covered) in pairs.zip(&x.lightmap.covered) {
                if !covered {
                    continue;
                }
                let scale = p.element_sum().max(q.element_sum()).max(floor);
                let e = if scale > 0.0 {
                    (*p - *q).abs().element_sum() / scale
                } else {
                    0.0
                };
                sum += e;
                count += 1;
                worst = worst.max(e);
            }
        }
        (sum / count.max(1) as f64, worst)
    }
}

/// What a bake reads from its solution besides the lightmaps: irradiance at probe points, and
/// irradiance volumes for objects that move.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReadOuts<'a> {
    pub probes: &'a [Probe],
    pub volumes: &'a [VolumeBox],
}

/// blake3 over an instance's triangles' corner positions (local space, f32 little-endian, in
/// triangle order), hex: unchanged by re-indexing or seam splitting, changed by any edit of
/// the geometry.
pub fn geometry_hash(instance: &MeshInstance) -> String {
    let mut hasher = blake3::Hasher::new();
    for primitive in &instance.primitives {
        for &i in &primitive.indices {
            for c in primitive.positions[i as usize] {
                hasher.update(&c.to_le_bytes());
            }
        }
    }
    hasher.finalize().to_hex().to_string()
}

/// What every phase after subdivision reads: the bake's inputs, the radiosity scene cut from
/// them, and the exact direct light.
#[derive(Clone, Copy)]
pub(crate) struct BakeContext<'a> {
    pub scene: &'a ImportedScene,
    pub settings: &'a BakeSettings,
    pub surfaces: &'a subdivide::Surfaces,
    pub direct: &'a DirectLight<'a>,
    /// In a layered bake ([`layers`]), per layer the view of `direct` that adds up its sources;
    /// empty otherwise.
    pub layer_direct: &'a [DirectLight<'a>],
    /// In a layered bake, which layer each source is in.
    pub layer_plan: Option<&'a layers::LayerPlan>,
}

impl<'a> BakeContext<'a> {
    /// The direct light the mode bakes at a point: punctual lights' only in full mode.
    pub fn direct_in_mode(&self, point: DVec3, normal: DVec3, surface: u32) -> DVec3 {
        self.in_mode(self.direct, point, normal, surface)
    }

    fn in_mode(&self, direct: &DirectLight, point: DVec3, normal: DVec3, surface: u32) -> DVec3 {
        let d = direct.at(point, normal, surface);
        match self.settings.mode {
            BakeMode::Full => d.emitters + d.lights,
            BakeMode::Indirect => d.emitters,
        }
    }

    /// [`Self::direct_in_mode`], and in a layered bake each layer's part of it (the whole is
    /// then their sum, in layer order).
    pub fn direct_by_layer(
        &self,
        point: DVec3,
        normal: DVec3,
        surface: u32,
    ) -> (DVec3, Box<[DVec3]>) {
        if self.layer_direct.is_empty() {
            return (self.direct_in_mode(point, normal, surface), Box::default());
        }
        let parts: Box<[DVec3]> = self
            .layer_direct
            .iter()
            .map(|view| self.in_mode(view, point, normal, surface))
            .collect();
        (parts.iter().sum(), parts)
    }

    /// This context with layer `layer`'s direct light in place of all of it.
    pub fn for_layer(&self, layer: usize) -> BakeContext<'a> {
        BakeContext {
            direct: &self.layer_direct[layer],
            layer_direct: &[],
            layer_plan: None,
            ..*self
        }
    }

    /// Whether another surface lies against the point or encloses it (it then gets no
    /// reflected light, [`crate::core::sealing::point_is_sealed`]).
    pub fn is_sealed(&self, point: DVec3, normal: DVec3, surface: u32) -> bool {
        let s = self.surfaces;
        crate::core::sealing::point_is_sealed(point, normal, surface, &s.geometry, s.gap)
    }
}

/// Refuses settings the phases cannot honour together, and boxes no volume can be baked in.
fn validate(settings: &BakeSettings, read_outs: &ReadOuts) -> Result<(), BakeError> {
    for volume in read_outs.volumes {
        volume.validate().map_err(BakeError::Settings)?;
    }
    if let Some(refused) = layers::refused(settings) {
        return Err(BakeError::Settings(refused));
    }
    // A budgeted (default) gather gives way to direct light on the elements instead
    // (`FinalGather`, with a warning); an explicit one is refused.
    if settings.final_gather_rays > 0
        && settings.final_gather_budget.is_none()
        && settings.direct_light == DirectLighting::Elements
    {
        return Err(BakeError::Settings(
            "the final gather needs direct light per texel (direct_light: texels): it adds the \
             exact direct light at every hit, which elements carrying direct light would count twice"
                .into(),
        ));
    }
    Ok(())
}

/// Bakes `scene`'s lightmaps and reads `probes`; `on_progress` may cancel during the solve and
/// the gather by returning `Break`.
pub fn bake(
    scene: &ImportedScene,
    settings: &BakeSettings,
    probes: &[Probe],
    on_progress: impl FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<Baked, BakeError> {
    bake_with(
        scene,
        settings,
        ReadOuts {
            probes,
            volumes: &[],
        },
        on_progress,
    )
}

/// [`bake`], reading the probes and the irradiance volumes `read_outs` names.
pub fn bake_with(
    scene: &ImportedScene,
    settings: &BakeSettings,
    read_outs: ReadOuts,
    on_progress: impl FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<Baked, BakeError> {
    bake_from(scene, settings, read_outs, None, on_progress)
}

/// The phases every bake starts with: the radiosity scene built (not cut), the sizes left to
/// the scene resolved, the memory checked (with `solves` false, a bake that cuts no elements:
/// a reweigh), the unwrap.
struct Unwrapped {
    settings: BakeSettings,
    built: subdivide::Built,
    atlases: Vec<Option<unwrap::Atlas>>,
    built_seconds: f64,
}

fn unwrapped(
    scene: &ImportedScene,
    settings: &BakeSettings,
    solves: bool,
    report: &mut BakeReport,
    on_progress: &mut dyn FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<Unwrapped, BakeError> {
    // The radiosity scene first (cheap): its element count and the atlases' area tell the
    // memory the bake needs before either is allocated.
    let clock = Instant::now();
    let built = subdivide::Built::new(scene, settings, report)?;
    // Sizes the user left to the scene follow its units from here on.
    let unit_scale = built.scene().unit_scale();
    report.unit_scale = unit_scale;
    // And its size: within the texel and element budgets where the user gave no size.
    let settings = budget::fit(
        settings,
        settings.for_unit(unit_scale),
        scene,
        &built,
        report,
    );
    report.texels_per_unit = settings.texel_density();
    report.patch_size = settings.subdivision.patch_size_in(unit_scale);
    let limit = memory::limit(&settings);
    let elements = if solves {
        built.element_estimate(&settings)
    } else {
        0
    };
    let layers = layers::count(scene, settings.layers);
    memory::Estimate {
        elements,
        texels: unwrap::texel_estimate(scene, &settings),
        layers,
    }
    .check(limit)?;
    let built_seconds = clock.elapsed().as_secs_f64();

    let _ = on_progress(BakeProgress::Phase(Phase::Unwrap));
    let clock = Instant::now();
    let atlases = unwrap::unwrap_scene(scene, &settings)?;
    report
        .warnings
        .extend(unwrap::lowered_densities(scene, &settings, &atlases));
    report.warnings.extend(unwrap::refused_uv1(scene, &atlases));
    let texels: u64 = atlases
        .iter()
        .flatten()
        .map(|a| a.width as u64 * a.height as u64)
        .sum();
    let estimate = memory::Estimate {
        elements,
        texels,
        layers,
    };
    report.memory_estimate_bytes = estimate.bytes();
    report.memory_limit_bytes = limit;
    estimate.check(limit)?;
    report.seconds.unwrap = clock.elapsed().as_secs_f64();
    Ok(Unwrapped {
        settings,
        built,
        atlases,
        built_seconds,
    })
}

/// Re-bakes a layered bake of `scene` before an edit of its lights' brightness by reweighting
/// its layers ([`layers`]): `record` is that bake's, `layer_lightmaps` its layers' lightmaps
/// (per layer, per lightmap in [`Baked::lightmaps`]' order, as its manifest lists them) and
/// `scales` what [`layers::scales`] found for `scene`. The unwrap runs again (to give the
/// lightmaps their UVs); nothing is solved. The layers stay as baked, each shown at its scale
/// ([`BakedLayer::scale`]). An error where the unwrap no longer matches.
pub fn reweigh(
    scene: &ImportedScene,
    record: &layers::LayerRecord,
    scales: &[DVec3],
    layer_lightmaps: &[Vec<Lightmap>],
) -> Result<Baked, BakeError> {
    let clock = Instant::now();
    let mut report = BakeReport {
        reweighed_layers: true,
        ..BakeReport::of_scene(scene)
    };
    let mismatch = |what: String| {
        BakeError::Settings(format!(
            "the kept layers do not fit this scene's unwrap ({what}): bake it afresh"
        ))
    };
    if scales.len() != record.layers.len() || layer_lightmaps.len() != record.layers.len() {
        return Err(mismatch("another number of layers".into()));
    }
    let Unwrapped {
        atlases,
        built,
        built_seconds,
        ..
    } = unwrapped(scene, &record.settings, false, &mut report, &mut |_| {
        ControlFlow::Continue(())
    })?;
    let mut lightmaps = Vec::new();
    let mut layers: Vec<BakedLayer> = record
        .layers
        .iter()
        .zip(scales)
        .map(|(l, scale)| BakedLayer {
            name: l.name.clone(),
            lights: l
                .sources
                .lights
                .iter()
                .filter_map(|&i| Some(scene.lights.get(i)?.name.clone()))
                .collect(),
            emissive_nodes: l
                .sources
                .instances
                .iter()
                .filter_map(|&i| Some(scene.instances.get(i)?.node_name.clone()))
                .collect(),
            lightmaps: Vec::new(),
            scale: *scale,
        })
        .collect();
    for (index, atlas) in atlases.iter().enumerate() {
        let Some(atlas) = atlas else {
            continue;
        };
        let k = lightmaps.len();
        let kept: Vec<&Lightmap> = layer_lightmaps
            .iter()
            .map(|layer| {
                layer
                    .get(k)
                    .filter(|m| m.width == atlas.width && m.height == atlas.height)
                    .ok_or_else(|| mismatch(format!("lightmap {k}'s size")))
            })
            .collect::<Result<_, _>>()?;
        let texels = layers::weighted_texels(
            kept.iter().copied().zip(scales.iter().copied()),
            atlas.width as usize * atlas.height as usize,
        );
        // Kept as baked, shown at its scale: reweighs do not compound the files' rounding.
        for (layer, kept) in layers.iter_mut().zip(kept) {
            layer.lightmaps.push(kept.clone());
        }
        let covered = atlas.covered_texels(&built.triangle_surface()[index]);
        report.covered_texels += covered.iter().filter(|c| **c).count();
        report.texels += texels.len();
        lightmaps.push(InstanceLightmap {
            instance: index,
            lightmap: Lightmap {
                width: atlas.width,
                height: atlas.height,
                texels,
                covered,
            },
            primitives: atlas.primitives.clone(),
            geometry_hash: geometry_hash(&scene.instances[index]),
        });
    }
    if layer_lightmaps.iter().any(|l| l.len() != lightmaps.len()) {
        return Err(mismatch("another number of lightmaps".into()));
    }
    // The brightness as baked stays the reference of the next reweigh.
    let record = record.clone();
    report.seconds.subdivide = built_seconds;
    report.seconds.texels = clock.elapsed().as_secs_f64() - report.seconds.unwrap - built_seconds;
    Ok(Baked {
        lightmaps,
        layers,
        layer_record: Some(record),
        probes: Vec::new(),
        volumes: Vec::new(),
        state: None,
        report,
    })
}

/// [`bake_with`], resuming from `previous` — the kept state of a bake of this scene before an
/// edit of its lights, emission or albedos — when its element mesh is this bake's: only the
/// change of light is shot (an energy-delta re-bake, [`state`]). Otherwise, or without one, a
/// full bake; the report says which, and why.
pub fn bake_from(
    scene: &ImportedScene,
    settings: &BakeSettings,
    read_outs: ReadOuts,
    previous: Option<&BakeState>,
    mut on_progress: impl FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<Baked, BakeError> {
    let asked = *settings;
    let mut report = BakeReport::of_scene(scene);
    validate(settings, &read_outs)?;
    let Unwrapped {
        settings,
        built,
        atlases,
        built_seconds,
    } = unwrapped(scene, settings, true, &mut report, &mut on_progress)?;
    let settings = &settings;

    let _ = on_progress(BakeProgress::Phase(Phase::Subdivide));
    let clock = Instant::now();
    let (surfaces, initial) = subdivide::Surfaces::cut(built, settings, &mut report)?;
    let mesh = subdivide::ElementMesh::new(scene, settings, &surfaces, initial, &mut report);
    report.seconds.subdivide = built_seconds + clock.elapsed().as_secs_f64();

    let _ = on_progress(BakeProgress::Phase(Phase::Direct));
    let clock = Instant::now();
    // Only the patches are read, and refinement leaves them as they are.
    let mut direct = DirectLight::new(
        &surfaces.scene,
        mesh.discretization(),
        &scene.lights,
        &surfaces.geometry,
        settings.visibility_points,
    );
    let layer_plan = layers::LayerPlan::new(scene, &surfaces, settings.layers);
    if settings.layers != LightLayers::Single && layer_plan.is_none() {
        report
            .warnings
            .push("per-light layers asked for, but the scene has no light: one layer".into());
    }
    let layer_direct = layer_plan
        .as_ref()
        .map_or_else(Vec::new, |plan| plan.views(&mut direct));
    let ctx = BakeContext {
        scene,
        settings,
        surfaces: &surfaces,
        direct: &direct,
        layer_direct: &layer_direct,
        layer_plan: layer_plan.as_ref(),
    };
    let texels = texels::TexelPlans::new(&ctx, atlases);
    report.seconds.direct = clock.elapsed().as_secs_f64();

    let adaptive = matches!(mesh, subdivide::ElementMesh::Adaptive(_));
    let mut solved = solve::solve(&ctx, mesh, &texels, previous, &mut on_progress, &mut report)?;
    let state = if adaptive || layer_plan.is_some() {
        None
    } else {
        solved
            .solver
            .state(&surfaces.scene)
            .map(|solver| BakeState {
                settings: asked,
                volumes: read_outs.volumes.to_vec(),
                mesh_hash: state::mesh_hash(solved.solver.discretization()),
                resumes: match previous {
                    Some(p) if report.resumed_from_state => p.resumes + 1,
                    _ => 0,
                },
                from_emitters: solved.from_emitters.clone(),
                from_lights: solved.from_lights.clone(),
                solver,
            })
    };

    // The texels' phase: the field, then (after the final gather, timed apart) the lightmaps.
    let field_clock = Instant::now();
    let field = solved.field(&ctx);
    let field_seconds = field_clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let mut gather = final_gather::FinalGather::new(&ctx, &solved, &field);
    let mut texel_seconds = 0.0;
    let (lightmaps, layers) = match &layer_plan {
        None => {
            let gathered = gather.gather_texels(&texels, &mut on_progress, &mut report)?;
            report.seconds.gather = clock.elapsed().as_secs_f64();
            let _ = on_progress(BakeProgress::Phase(Phase::Texels));
            let clock = Instant::now();
            let lightmaps = texel_lightmaps(&texels, None, gathered.as_deref(), &field, settings);
            texel_seconds += clock.elapsed().as_secs_f64();
            (lightmaps, Vec::new())
        }
        Some(plan) => {
            let mut per_layer = Vec::with_capacity(plan.layers.len());
            for layer in 0..plan.layers.len() {
                let ctx = ctx.for_layer(layer);
                let field = solved.layer_field(&ctx, layer);
                let mut layer_gather = final_gather::FinalGather::new(&ctx, &solved, &field);
                // The counts and warnings once: every layer gathers the same texels.
                let mut scratch = BakeReport::default();
                let layer_report = if layer == 0 {
                    &mut report
                } else {
                    &mut scratch
                };
                let gathered =
                    layer_gather.gather_texels(&texels, &mut on_progress, layer_report)?;
                // Probes and volumes gather at the rays the budget left the texels.
                gather.rays = layer_gather.rays;
                let texel_clock = Instant::now();
                per_layer.push(texel_lightmaps(
                    &texels,
                    Some(layer),
                    gathered.as_deref(),
                    &field,
                    settings,
                ));
                texel_seconds += texel_clock.elapsed().as_secs_f64();
            }
            report.seconds.gather = clock.elapsed().as_secs_f64() - texel_seconds;
            let _ = on_progress(BakeProgress::Phase(Phase::Texels));
            let clock = Instant::now();
            let lightmaps = layers::sum_of(&per_layer);
            texel_seconds += clock.elapsed().as_secs_f64();
            let layers = plan
                .layers
                .iter()
                .zip(per_layer)
                .map(|(layer, maps)| BakedLayer {
                    lightmaps: maps.into_iter().map(|l| l.lightmap).collect(),
                    ..layer.clone()
                })
                .collect();
            (lightmaps, layers)
        }
    };
    let clock = Instant::now();
    for lightmap in &lightmaps {
        report.covered_texels += lightmap.lightmap.covered.iter().filter(|c| **c).count();
        report.texels += lightmap.lightmap.texels.len();
    }
    drop(texels);
    let probes = probes::evaluate_all(&ctx, &solved, &field, &gather, read_outs.probes);
    report.seconds.texels = field_seconds + texel_seconds + clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let volumes = irradiance_volume::bake_volumes(
        &ctx,
        &solved,
        &field,
        &gather,
        read_outs.volumes,
        report.patch_size / settings.subdivision.elements_per_patch_edge.max(1) as f64,
        &mut on_progress,
    )?;
    for volume in &volumes {
        report.volume_voxels += volume.voxels.len();
        report.volume_voxels_inside_solids += volume.inside_solid;
    }
    report.seconds.volumes = clock.elapsed().as_secs_f64();
    let layer_record = layer_plan
        .as_ref()
        .map(|plan| layers::LayerRecord::new(scene, &asked, plan, read_outs.volumes));
    Ok(Baked {
        lightmaps,
        layers,
        layer_record,
        probes,
        volumes,
        state,
        report,
    })
}

/// The lightmaps (of all the light, or of `layer`'s) from each open texel's reflected light:
/// `gathered`'s where the final gather ran (every plan with a lightmap was gathered), the
/// field's otherwise.
fn texel_lightmaps(
    texels: &texels::TexelPlans,
    layer: Option<usize>,
    gathered: Option<&[Option<Vec<DVec3>>]>,
    field: &crate::core::field::ElementField,
    settings: &BakeSettings,
) -> Vec<InstanceLightmap> {
    match gathered {
        Some(gathered) => texels.lightmaps(
            layer,
            &|instance, texel, _| {
                gathered[instance]
                    .as_ref()
                    .map_or(DVec3::ZERO, |g| g[texel])
            },
            settings.padding,
        ),
        None => texels.lightmaps(
            layer,
            &|_, _, t| field.sample(t.surface as usize, t.point),
            settings.padding,
        ),
    }
}
