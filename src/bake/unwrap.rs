//! The unwrap phase: each mesh instance's primitives become one lightmap atlas, unwrapped by
//! xatlas in world space at `texels_per_unit` ([`super::xatlas`]), or kept from the mesh's own
//! TEXCOORD_1 with `keep_uv1`.
//!
//! Limits: an atlas larger than `max_atlas_size` is re-packed at a lower density (at most eight
//! tries); occluder-only instances get no atlas.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::lightmap::barycentric;
use super::xatlas::{MeshInput, UnwrapSettings, unwrap};
use super::{BakeError, BakeSettings};
use crate::io::gltf_import::{ImportedScene, MeshInstance};

/// Every instance's atlas, in the scene's order; `None` for occluder-only instances, which block
/// and reflect light but get no lightmap.
pub(crate) fn unwrap_scene(
    scene: &ImportedScene,
    settings: &BakeSettings,
) -> Result<Vec<Option<Atlas>>, BakeError> {
    // In parallel: atlases are independent (one per instance). Collected in order first, so
    // that of several failures the first instance's is reported, whatever the thread count.
    let atlases: Vec<Result<Option<Atlas>, BakeError>> = scene
        .instances
        .par_iter()
        .map(|instance| {
            (!instance.occluder_only)
                .then(|| unwrap_instance(instance, settings))
                .transpose()
        })
        .collect();
    atlases.into_iter().collect()
}

/// A primitive after unwrapping: xatlas splits vertices along chart seams.
#[derive(Clone, Debug, PartialEq)]
pub struct UnwrappedPrimitive {
    /// Input vertex of each output vertex.
    pub xref: Vec<u32>,
    /// TEXCOORD_1, normalized to [0, 1] (v down, as glTF).
    pub uv1: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
}

/// The texels the atlases will hold, estimated from the instances' areas before unwrapping:
/// charts of area × density² (the density [`fitting_density`] leaves), packed at best
/// [`BEST_PACKING`], no atlas above `max_atlas_size` a side.
pub(crate) fn texel_estimate(scene: &ImportedScene, settings: &BakeSettings) -> u64 {
    let side = settings.max_atlas_size.max(1) as f64;
    scene
        .instances
        .iter()
        .filter(|instance| !instance.occluder_only)
        .map(|instance| {
            let area = world_area(instance);
            let density = fitting_density(area, settings) as f64;
            let charts = area * density * density / BEST_PACKING;
            charts.min(side * side).max(1.0) as u64
        })
        .sum()
}

/// An instance's surface area in world units (its non-finite triangles left out).
fn world_area(instance: &MeshInstance) -> f64 {
    instance
        .primitives
        .iter()
        .flat_map(|p| {
            p.indices.chunks_exact(3).map(|t| {
                let w = |k: usize| instance.world_position(p.positions[t[k] as usize]);
                0.5 * (w(1) - w(0)).cross(w(2) - w(0)).length()
            })
        })
        .filter(|a| a.is_finite())
        .sum()
}

/// One line per instance whose density the unwrap lowered below `texels_per_unit` to fit
/// `max_atlas_size`, for the report.
pub(crate) fn lowered_densities(
    scene: &ImportedScene,
    settings: &BakeSettings,
    atlases: &[Option<Atlas>],
) -> Vec<String> {
    let asked = settings.texel_density() as f64;
    scene
        .instances
        .iter()
        .zip(atlases)
        .filter_map(|(instance, atlas)| {
            let got = 1.0 / atlas.as_ref()?.texel;
            (!settings.keep_uv1 && got < asked * (1.0 - 1e-6)).then(|| {
                format!(
                    "{}: {got:.4} texels per unit instead of {asked} to fit --max-atlas-size {}",
                    instance.node_name, settings.max_atlas_size
                )
            })
        })
        .collect()
}

/// The share of an atlas's area xatlas fills with charts at best; below it an atlas of the
/// instance's area cannot fit.
const BEST_PACKING: f64 = 0.8;

/// `texels_per_unit`, lowered where charts of `world_area` could not fit a `max_atlas_size`
/// atlas even if packed without waste (an atlas holds at most BEST_PACKING × side² texels of
/// chart, and the charts need world area × density²). Checked before xatlas sees the sizes: a
/// density far too high for the scene's units (a millimetre scene at texels per metre) would
/// otherwise ask xatlas for charts of tens of thousands of texels a side.
fn fitting_density(world_area: f64, settings: &BakeSettings) -> f32 {
    let side = settings
        .max_atlas_size
        .saturating_sub(2 * settings.padding)
        .max(1) as f64;
    let most = (BEST_PACKING * side * side / world_area.max(f64::MIN_POSITIVE)).sqrt();
    let density = settings.texel_density() as f64;
    if density.is_finite() && density > 0.0 {
        density.min(most) as f32
    } else {
        most.min(f32::MAX as f64) as f32
    }
}

pub(crate) struct Atlas {
    pub width: u32,
    pub height: u32,
    /// The world size of one texel: 1 / `texels_per_unit`, or more where the atlas was shrunk
    /// to fit `max_atlas_size` (or, kept from TEXCOORD_1, its UV area's share of the world's).
    pub texel: f64,
    pub primitives: Vec<UnwrappedPrimitive>,
    /// Why the instance's own TEXCOORD_1 was not kept where `keep_uv1` asked for it (this atlas
    /// is xatlas's instead), for the report ([`refused_uv1`]).
    refused_uv1: Option<Uv1Refused>,
}

impl Atlas {
    /// Every unwrapped triangle in texel coordinates, with its (primitive, triangle) indices.
    pub fn texel_triangles(&self) -> (Vec<[DVec2; 3]>, Vec<(usize, usize)>) {
        let mut triangles = Vec::new();
        let mut owners = Vec::new();
        for (p, primitive) in self.primitives.iter().enumerate() {
            for (t, corners) in primitive.indices.chunks_exact(3).enumerate() {
                let uv = |k: usize| {
                    let [u, v] = primitive.uv1[corners[k] as usize];
                    DVec2::new(u as f64 * self.width as f64, v as f64 * self.height as f64)
                };
                triangles.push([uv(0), uv(1), uv(2)]);
                owners.push((p, t));
            }
        }
        (triangles, owners)
    }

    /// Per texel, whether a triangle that became a radiosity surface covers it
    /// ([`super::lightmap::cover`]; `triangle_surface`: per primitive and triangle, its
    /// surface), as the texel plans have it.
    pub fn covered_texels(&self, triangle_surface: &[Vec<Option<u32>>]) -> Vec<bool> {
        let (triangles, owners) = self.texel_triangles();
        super::lightmap::cover(self.width, self.height, &triangles)
            .iter()
            .map(|sample| {
                sample.is_some_and(|s| {
                    let (p, t) = owners[s.triangle as usize];
                    triangle_surface[p][t].is_some()
                })
            })
            .collect()
    }
}

/// Why an instance's own TEXCOORD_1 was not kept under `keep_uv1` (it is unwrapped anew).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Uv1Refused {
    /// A primitive has none, or one outside [0, 1] or not finite.
    Missing,
    /// Charts overlap: this many texel centres lie inside two triangles, which would bake two
    /// places' light into one texel.
    Overlapping(usize),
}

/// The atlas of the instance's own TEXCOORD_1, where `keep_uv1` asks for it, every primitive
/// has one in [0, 1] and no two triangles cover one texel centre: sized for the density,
/// side = √(world area / UV area) × density. `Ok(None)`: not asked.
fn kept_uv1_atlas(
    instance: &MeshInstance,
    settings: &BakeSettings,
) -> Result<Option<Atlas>, Uv1Refused> {
    if !settings.keep_uv1 {
        return Ok(None);
    }
    let usable = instance.primitives.iter().all(|p| {
        p.uv1.as_ref().is_some_and(|uv| {
            uv.iter()
                .flatten()
                .all(|c| c.is_finite() && (0.0..=1.0).contains(c))
        })
    });
    if !usable {
        return Err(Uv1Refused::Missing);
    }
    // Size the existing atlas for the density: side = √(world area / UV area) × density.
    let (mut world_area, mut uv_area) = (0.0, 0.0);
    for p in &instance.primitives {
        let uv = p.uv1.as_ref().expect("checked above");
        for t in p.indices.chunks_exact(3) {
            let w = |k: usize| instance.world_position(p.positions[t[k] as usize]);
            world_area += 0.5 * (w(1) - w(0)).cross(w(2) - w(0)).length();
            let u = |k: usize| DVec2::from(uv[t[k] as usize].map(f64::from));
            uv_area += 0.5 * (u(1) - u(0)).perp_dot(u(2) - u(0)).abs();
        }
    }
    let side = if uv_area > 0.0 {
        ((world_area / uv_area).sqrt() * settings.texel_density() as f64).ceil() as u32
    } else {
        1
    };
    let side = side.clamp(1, settings.max_atlas_size);
    let overlapping = overlapping_texels(instance, side);
    if overlapping > 0 {
        return Err(Uv1Refused::Overlapping(overlapping));
    }
    // A texel covers 1 / side² of UV space: (world area / UV area) / side² of the world.
    let texel = if uv_area > 0.0 {
        (world_area / uv_area).sqrt() / side as f64
    } else {
        1.0 / settings.texel_density().max(1e-6) as f64
    };
    Ok(Some(Atlas {
        width: side,
        height: side,
        texel,
        refused_uv1: None,
        primitives: instance
            .primitives
            .iter()
            .map(|p| UnwrappedPrimitive {
                xref: (0..p.positions.len() as u32).collect(),
                uv1: p.uv1.clone().expect("checked above"),
                indices: p.indices.clone(),
            })
            .collect(),
    }))
}

/// How many texel centres of a `side` × `side` atlas lie strictly inside more than one of
/// `instance`'s TEXCOORD_1 triangles (neighbours sharing an edge share no texel centre inside
/// both). Every primitive must have a TEXCOORD_1.
fn overlapping_texels(instance: &MeshInstance, side: u32) -> usize {
    let n = side as usize;
    let mut covered = vec![0u8; n * n];
    for p in &instance.primitives {
        let uv = p.uv1.as_ref().expect("checked by the caller");
        for t in p.indices.chunks_exact(3) {
            let c = |k: usize| DVec2::from(uv[t[k] as usize].map(f64::from)) * side as f64;
            let triangle = [c(0), c(1), c(2)];
            let [a, b, d] = triangle;
            if (b - a).perp_dot(d - a).abs() <= 1e-12 {
                continue;
            }
            let (lo, hi) = (a.min(b).min(d), a.max(b).max(d));
            let range = |lo: f64, hi: f64| {
                let first = (lo - 0.5).ceil().max(0.0) as usize;
                let last = ((hi - 0.5).floor().max(-1.0) as isize).min(n as isize - 1);
                first..(last + 1).max(0) as usize
            };
            for y in range(lo.y, hi.y) {
                for x in range(lo.x, hi.x) {
                    let q = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                    // Strictly inside: on a shared edge a centre belongs to neither neighbour.
                    if barycentric(q, &triangle).is_some_and(|w| w.min_element() > 1e-6) {
                        let count = &mut covered[y * n + x];
                        *count = count.saturating_add(1);
                    }
                }
            }
        }
    }
    covered.iter().filter(|&&c| c > 1).count()
}

/// One line per instance whose TEXCOORD_1 `keep_uv1` could not keep (none, out of [0, 1], or
/// overlapping charts): it was unwrapped anew, and the report says so.
pub(crate) fn refused_uv1(scene: &ImportedScene, atlases: &[Option<Atlas>]) -> Vec<String> {
    scene
        .instances
        .iter()
        .zip(atlases)
        .filter_map(|(instance, atlas)| match atlas.as_ref()?.refused_uv1? {
            Uv1Refused::Missing => Some(format!(
                "{}: no TEXCOORD_1 within [0, 1] to keep; unwrapped anew",
                instance.node_name
            )),
            Uv1Refused::Overlapping(texels) => Some(format!(
                "{}: its TEXCOORD_1 charts overlap ({texels} texels would hold two places' \
                 light); unwrapped anew",
                instance.node_name
            )),
        })
        .collect()
}

fn unwrap_instance(instance: &MeshInstance, settings: &BakeSettings) -> Result<Atlas, BakeError> {
    let fail = |error: String| BakeError::Unwrap {
        instance: instance.node_name.clone(),
        error,
    };
    let refused_uv1 = match kept_uv1_atlas(instance, settings) {
        Ok(Some(atlas)) => return Ok(atlas),
        Ok(None) => None,
        Err(refused) => Some(refused),
    };
    let world: Vec<Vec<DVec3>> = instance
        .primitives
        .iter()
        .map(|p| {
            p.positions
                .iter()
                .map(|v| instance.world_position(*v))
                .collect()
        })
        .collect();
    if world.iter().flatten().any(|c| !c.is_finite()) {
        return Err(fail("a vertex is not finite in world space".into()));
    }
    // xatlas sees positions in texels from the instance's lowest corner, at one texel a unit:
    // its own tolerances are absolute, so in world units a millimetre-sized scene and one far
    // from the origin would be unwrapped differently from the same scene in metres at it.
    let corner = world
        .iter()
        .flatten()
        .fold(DVec3::splat(f64::INFINITY), |m, v| m.min(*v));
    let mut density = fitting_density(world_area(instance), settings);
    for _ in 0..8 {
        let scale = density as f64;
        let texel_space: Vec<Vec<[f32; 3]>> = world
            .iter()
            .map(|p| {
                p.iter()
                    .map(|v| ((*v - corner) * scale).as_vec3().to_array())
                    .collect()
            })
            .collect();
        let inputs: Vec<MeshInput> = texel_space
            .iter()
            .zip(&instance.primitives)
            .map(|(positions, p)| MeshInput {
                positions,
                indices: &p.indices,
            })
            .collect();
        let atlas = unwrap(
            &inputs,
            &UnwrapSettings {
                texels_per_unit: 1.0,
                padding: settings.padding,
                max_chart_size: settings
                    .max_atlas_size
                    .saturating_sub(2 * settings.padding)
                    .max(1),
            },
        )
        .map_err(|e| fail(e.to_string()))?;
        let side = atlas.width.max(atlas.height);
        if side > settings.max_atlas_size {
            density *= settings.max_atlas_size as f32 / side as f32 * 0.95;
            continue;
        }
        let (w, h) = (atlas.width.max(1) as f32, atlas.height.max(1) as f32);
        return Ok(Atlas {
            width: atlas.width.max(1),
            height: atlas.height.max(1),
            texel: 1.0 / density.max(1e-6) as f64,
            refused_uv1,
            primitives: atlas
                .meshes
                .into_iter()
                .map(|m| UnwrappedPrimitive {
                    xref: m.vertices.iter().map(|v| v.xref).collect(),
                    uv1: m
                        .vertices
                        .iter()
                        .map(|v| [v.uv[0] / w, v.uv[1] / h])
                        .collect(),
                    indices: m.indices,
                })
                .collect(),
        });
    }
    Err(fail(format!(
        "no packing fits in {0}×{0} texels",
        settings.max_atlas_size
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::gltf_import::Primitive;
    use glam::DMat4;

    /// One square of side `size` in the z = 0 plane, as an instance.
    fn square(size: f32) -> MeshInstance {
        MeshInstance {
            node_index: 0,
            node_name: "square".into(),
            mesh_index: 0,
            mesh_name: "square".into(),
            world_from_local: DMat4::IDENTITY,
            primitives: vec![Primitive {
                positions: vec![
                    [0.0, 0.0, 0.0],
                    [size, 0.0, 0.0],
                    [size, size, 0.0],
                    [0.0, size, 0.0],
                ],
                normals: None,
                uv0: None,
                uv1: None,
                indices: vec![0, 1, 2, 0, 2, 3],
                material: None,
            }],
            occluder_only: false,
            light_layer: None,
        }
    }

    #[test]
    fn kept_uv1_must_be_there_and_its_charts_must_not_overlap() {
        let settings = BakeSettings {
            keep_uv1: true,
            texels_per_unit: Some(16.0),
            ..BakeSettings::default()
        };
        let mut instance = square(2.0);
        // The report's lines after unwrapping a scene of just this instance.
        let refused = |instance: &MeshInstance, settings: &BakeSettings| {
            let scene = ImportedScene {
                instances: vec![instance.clone()],
                materials: Vec::new(),
                textures: Vec::new(),
                lights: Vec::new(),
            };
            let atlases = unwrap_scene(&scene, settings).unwrap();
            refused_uv1(&scene, &atlases)
        };
        // None: unwrapped anew, and the report says why.
        assert_eq!(
            kept_uv1_atlas(&instance, &settings).err(),
            Some(Uv1Refused::Missing)
        );
        assert_eq!(refused(&instance, &settings).len(), 1);
        // The square's own chart: kept, 32 texels a side for 2 units at 16 per unit.
        instance.primitives[0].uv1 = Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        let atlas = kept_uv1_atlas(&instance, &settings).unwrap().unwrap();
        assert_eq!((atlas.width, atlas.height), (32, 32));
        assert!(refused(&instance, &settings).is_empty());
        // Both triangles on one half of the UV square: every texel centre of that half twice.
        instance.primitives[0].uv1 = Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 0.0]]);
        match kept_uv1_atlas(&instance, &settings) {
            // 32 × 32 texels (the UV area counted twice is the square's), the 512 centres
            // below the diagonal less those on it.
            Err(Uv1Refused::Overlapping(texels)) => assert!(texels > 450, "{texels}"),
            other => panic!("{:?}", other.map(|a| a.map(|a| a.width))),
        }
        let warnings = refused(&instance, &settings);
        assert!(warnings[0].contains("overlap"), "{warnings:?}");
        // And the bake unwraps it anew: an atlas of xatlas's, not the given UVs.
        let atlas = unwrap_instance(&instance, &settings).unwrap();
        assert_ne!(
            atlas.primitives[0].uv1,
            instance.primitives[0].uv1.clone().unwrap()
        );
        // Without keep_uv1 nothing is refused.
        let unkept = BakeSettings {
            keep_uv1: false,
            ..settings
        };
        assert!(refused(&instance, &unkept).is_empty());
    }

    #[test]
    fn a_density_too_high_for_the_atlas_is_lowered_before_xatlas_sees_it() {
        let settings = BakeSettings {
            texels_per_unit: Some(64.0),
            max_atlas_size: 1024,
            ..BakeSettings::default()
        };
        // A metre square keeps its density: 64 texels a side fit easily.
        assert_eq!(fitting_density(world_area(&square(1.0)), &settings), 64.0);
        // A kilometre square at 64 texels a metre would be a 64,000-texel chart: its density
        // falls to what a 1,020-texel side can hold packed at best.
        let lowered = fitting_density(world_area(&square(1000.0)), &settings);
        let most = (BEST_PACKING * 1020.0f64 * 1020.0 / 1e6).sqrt() as f32;
        assert!((lowered - most).abs() < 1e-6 * most, "{lowered} vs {most}");
        // So the unwrap fits the atlas at its first try.
        let atlas = unwrap_instance(&square(1000.0), &settings).unwrap();
        assert!(atlas.width <= 1024 && atlas.height <= 1024);
        assert!(atlas.texel >= 1.0 / most as f64 - 1e-9);
    }

    #[test]
    fn a_vertex_that_is_not_finite_is_an_error_not_a_crash() {
        let mut instance = square(1.0);
        instance.primitives[0].positions[2] = [f32::NAN, 0.0, 0.0];
        let error = unwrap_instance(&instance, &BakeSettings::default())
            .map(|_| ())
            .unwrap_err();
        assert!(error.to_string().contains("not finite"), "{error}");
    }
}
