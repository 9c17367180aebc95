//! Texels: which texels of each atlas its triangles cover, the world point each stands for,
//! its exact direct light and whether it is sealed — planned once, before the solve — and the
//! lightmaps made from them once the reflected light is known.
//!
//! Data flow: atlases ([`super::unwrap`]) → [`TexelPlans`] (per texel: surface, point, direct
//! light, sealed) → with each open texel's reflected light (the element field's, or the final
//! gather's) → E / π per texel, dilated into the padding and the sealed texels → one
//! [`InstanceLightmap`] per instance with an atlas.

use glam::DVec3;
use rayon::prelude::*;

use super::lightmap::{Lightmap, cover, dilate};
use super::unwrap::Atlas;
use super::{BakeContext, DirectLighting, InstanceLightmap, geometry_hash};
use crate::io::gltf_import::MeshInstance;

/// Each open texel's reflected light, `indirect(instance, texel, planned)`.
pub(crate) type Indirect<'a> = dyn Fn(usize, usize, &PlannedTexel) -> DVec3 + Sync + 'a;

/// Every instance's atlas and texel plan (`None` for occluder-only instances), with the
/// instances' geometry hashes (once per instance, not per preview).
pub(crate) struct TexelPlans {
    atlases: Vec<Option<Atlas>>,
    pub plans: Vec<Option<TexelPlan>>,
    hashes: Vec<String>,
}

impl TexelPlans {
    /// Plans every atlas's texels: the direct light the mode bakes where texels carry it (with
    /// [`DirectLighting::Elements`] the field carries it instead).
    pub fn new(ctx: &BakeContext, atlases: Vec<Option<Atlas>>) -> Self {
        let s = ctx.surfaces;
        let plans = atlases
            .iter()
            .enumerate()
            .map(|(index, atlas)| {
                let atlas = atlas.as_ref()?;
                Some(plan_texels(
                    &ctx.scene.instances[index],
                    atlas,
                    &s.triangle_surface[index],
                    &|surface, point| s.lit_as(surface, point),
                    &s.normals,
                    &|point, normal, surface| match ctx.settings.direct_light {
                        DirectLighting::Elements => (DVec3::ZERO, Box::default()),
                        DirectLighting::Texels => ctx.direct_by_layer(point, normal, surface),
                    },
                    &|point, normal, surface| ctx.is_sealed(point, normal, surface),
                ))
            })
            .collect();
        Self {
            atlases,
            plans,
            hashes: ctx.scene.instances.iter().map(geometry_hash).collect(),
        }
    }

    /// The lightmaps, given each open texel's reflected light: of all the light, or with
    /// `layer` of that layer's ([`super::layers`]; `indirect` is then that layer's too).
    pub fn lightmaps(
        &self,
        layer: Option<usize>,
        indirect: &Indirect,
        padding: u32,
    ) -> Vec<InstanceLightmap> {
        self.plans
            .iter()
            .zip(&self.atlases)
            .enumerate()
            .filter_map(|(index, (plan, atlas))| {
                Some(InstanceLightmap {
                    instance: index,
                    lightmap: plan.as_ref()?.lightmap(
                        layer,
                        &|texel, t| indirect(index, texel, t),
                        padding,
                    ),
                    primitives: atlas.as_ref()?.primitives.clone(),
                    geometry_hash: self.hashes[index].clone(),
                })
            })
            .collect()
    }
}

/// One covered texel: the surface and world point it samples, its exact direct irradiance
/// (and in a layered bake each layer's, which sum to it), and whether another surface lies
/// against it (then it gets no indirect light either).
pub(crate) struct PlannedTexel {
    pub surface: u32,
    pub point: DVec3,
    pub direct: DVec3,
    pub layer_direct: Box<[DVec3]>,
    pub sealed: bool,
}

/// An instance's atlas, texel by texel, before the solve: everything a lightmap needs but the
/// indirect field.
pub(crate) struct TexelPlan {
    pub width: u32,
    pub height: u32,
    /// The world size of one of its texels ([`Atlas::texel`]).
    pub texel: f64,
    pub texels: Vec<Option<PlannedTexel>>,
}

impl TexelPlan {
    /// The lightmap: per covered texel (direct + indirect) / π — Bevy's `Lightmap` holds E/π —
    /// then dilation into the padding and the sealed texels. `indirect(index, texel)` is an open
    /// texel's reflected light (the field's, or the final gather's).
    fn lightmap(
        &self,
        layer: Option<usize>,
        indirect: &(dyn Fn(usize, &PlannedTexel) -> DVec3 + Sync),
        padding: u32,
    ) -> Lightmap {
        let texels: Vec<DVec3> = self
            .texels
            .par_iter()
            .enumerate()
            .map(|(index, t)| {
                t.as_ref().map_or(DVec3::ZERO, |t| {
                    let indirect = if t.sealed {
                        DVec3::ZERO
                    } else {
                        indirect(index, t)
                    };
                    let direct = layer.map_or(t.direct, |l| {
                        t.layer_direct.get(l).copied().unwrap_or_default()
                    });
                    (direct + indirect) / std::f64::consts::PI
                })
            })
            .collect();
        // Sealed texels are never seen (something lies on them or encloses them), but a
        // bilinear sampler blends them into their open neighbours: they are dilated like the
        // padding, so the open floor next to a box reads its own light, not a dark fringe.
        let mut lightmap = Lightmap {
            width: self.width,
            height: self.height,
            texels,
            covered: self
                .texels
                .iter()
                .map(|t| t.as_ref().is_some_and(|t| !t.sealed))
                .collect(),
        };
        dilate(&mut lightmap, padding.max(1));
        lightmap.covered = self.texels.iter().map(Option::is_some).collect();
        lightmap
    }
}

/// Which texels of `atlas` the instance's triangles cover, where they land in the world, and
/// their direct irradiance `direct(point, normal, surface)` (the whole, and per layer).
fn plan_texels(
    instance: &MeshInstance,
    atlas: &Atlas,
    triangle_surface: &[Vec<Option<u32>>],
    lit_as: &(dyn Fn(u32, DVec3) -> u32 + Sync),
    normals: &[DVec3],
    direct: &(dyn Fn(DVec3, DVec3, u32) -> (DVec3, Box<[DVec3]>) + Sync),
    sealed: &(dyn Fn(DVec3, DVec3, u32) -> bool + Sync),
) -> TexelPlan {
    let (triangles, owners) = atlas.texel_triangles();
    let samples = cover(atlas.width, atlas.height, &triangles);
    let texels = samples
        .par_iter()
        .map(|sample| {
            let sample = (*sample)?;
            let (p, t) = owners[sample.triangle as usize];
            let surface = triangle_surface[p][t]?;
            let source = &instance.primitives[p];
            let corners = &source.indices[3 * t..3 * t + 3];
            let world = |k: usize| instance.world_position(source.positions[corners[k] as usize]);
            // A hair inside the triangle: a point exactly on an edge lies in the plane of the
            // neighbouring face, which Lambert's formula then sees edge-on (zero), while every
            // point near the edge sees it at full size.
            let inset = 1e-4;
            let b = sample.barycentric * (1.0 - inset) + DVec3::splat(inset / 3.0);
            let point = world(0) * b.x + world(1) * b.y + world(2) * b.z;
            // Under a coincident face, the point is lit as that face's.
            let surface = lit_as(surface, point);
            let normal = normals[surface as usize];
            let (direct, layer_direct) = direct(point, normal, surface);
            Some(PlannedTexel {
                surface,
                point,
                direct,
                layer_direct,
                sealed: sealed(point, normal, surface),
            })
        })
        .collect();
    TexelPlan {
        width: atlas.width,
        height: atlas.height,
        texel: atlas.texel,
        texels,
    }
}
