//! Probes: irradiance read at points the caller names, the way the texels read it — the
//! accuracy studies' and the tests' window on a bake.
//!
//! Data flow: a [`Probe`] (point and normal) → the nearest surface within a small tolerance
//! whose polygon holds it and whose normal agrees → the bake's irradiance there (direct light,
//! plus the field, the final gather or a gather of the probe's own) → a [`ProbeResult`].

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::final_gather::{FinalGather, point_seed};
use super::gather::{GatherScene, HitVisibility};
use super::solve::{SolvedPass, indirect_part};
use super::{BakeContext, BakeMode, BakeSettings, DirectLighting};
use crate::core::field::ElementField;
use crate::core::geometry::inside_convex;
use crate::core::scene::Scene;

/// Every probe's answer, read as the texels read light: exact direct light plus the field's
/// (or the final gather's) reflected light, none where the point is sealed; with
/// `probe_gather_rays` a gather of the probe's own instead, for references.
pub(crate) fn evaluate_all(
    ctx: &BakeContext,
    solved: &SolvedPass,
    field: &ElementField,
    final_gather: &FinalGather,
    probes: &[Probe],
) -> Vec<ProbeResult> {
    let (settings, s) = (ctx.settings, ctx.surfaces);
    let indirect_field = (settings.probe_gather_rays > 0)
        .then(|| indirect_field(ctx, solved))
        .flatten();
    let probe_gather = GatherScene {
        field: indirect_field.as_ref().unwrap_or(field),
        hit_visibility: HitVisibility::Resolved,
        ..final_gather.scene
    };
    let irradiance_at = |point: DVec3, surface: u32| -> DVec3 {
        let normal = s.normals[surface as usize];
        let gathering = settings.probe_gather_rays > 0;
        let sealed = ctx.is_sealed(point, normal, surface);
        if settings.direct_light == DirectLighting::Elements && !gathering {
            // What the texels store: the field alone carries direct light.
            return if sealed {
                DVec3::ZERO
            } else {
                field.sample(surface as usize, point)
            };
        }
        let d = ctx.direct.at(point, normal, surface);
        let mut e = d.emitters;
        if !sealed {
            e += if gathering {
                // Seeded by the point, so a probe's answer does not depend on the others.
                let seed = point_seed(settings.solver.seed, point);
                probe_gather
                    .gather(point, normal, surface, settings.probe_gather_rays, seed)
                    .irradiance
            } else if final_gather.rays > 0 {
                final_gather.at(point, normal, surface).0
            } else {
                field.sample(surface as usize, point)
            };
        }
        if settings.mode == BakeMode::Full {
            e += d.lights;
        }
        e
    };
    // A probe may sit this far off its surface: 1e-4 of the scene's extent.
    let tolerance = 1e-4
        * s.scene
            .surfaces
            .iter()
            .flat_map(|s| &s.vertices)
            .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
            .max(1e-9);
    probes
        .par_iter()
        .map(|probe| {
            evaluate_probe(probe, &s.scene, &s.normals, tolerance, &|point, surface| {
                irradiance_at(point, s.lit_as(surface, point))
            })
        })
        .collect()
}

/// The field a gather of the caller's own (a probe's, an irradiance volume's voxel's) reads,
/// where the bake's field does not fit: a gather adds the exact direct light at each hit to the
/// field's light reflected more than once, so it reads an indirect-only field whatever
/// `direct_light` is, built by the rule for reflected light alone. `None`: the bake's field is
/// that already (direct light per texel).
pub(crate) fn indirect_field(ctx: &BakeContext, solved: &SolvedPass) -> Option<ElementField> {
    let settings = ctx.settings;
    (settings.direct_light == DirectLighting::Elements).then(|| {
        ElementField::new(
            solved.solver.discretization(),
            ctx.surfaces.scene.surfaces.len(),
            &indirect_part(&solved.solution),
            solved.sealed.as_deref().unwrap_or_default(),
            BakeSettings {
                direct_light: DirectLighting::Texels,
                ..*settings
            }
            .field_rule(),
        )
    })
}

/// A probe point: position and unit normal, in the glTF's world coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    pub p: DVec3,
    pub n: DVec3,
}

/// A probe's answer: incident irradiance (glTF emission units × sr), or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeResult {
    pub p: DVec3,
    pub n: DVec3,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub irradiance: Option<DVec3>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The probe's surface: the nearest plane within a small distance whose polygon holds the point
/// and whose normal agrees with the probe's.
fn evaluate_probe(
    probe: &Probe,
    scene: &Scene,
    normals: &[DVec3],
    tolerance: f64,
    irradiance_at: &impl Fn(DVec3, u32) -> DVec3,
) -> ProbeResult {
    let mut out = ProbeResult {
        p: probe.p,
        n: probe.n,
        irradiance: None,
        surface: None,
        error: None,
    };
    let n = probe.n.normalize_or_zero();
    if !probe.p.is_finite() || n == DVec3::ZERO || !n.is_finite() {
        out.error = Some("the point or normal is not finite, or the normal is zero".into());
        return out;
    }
    let mut best: Option<(f64, usize)> = None;
    for (index, (surface, &normal)) in scene.surfaces.iter().zip(normals).enumerate() {
        if normal.dot(n) < 0.9 {
            continue;
        }
        let height = normal.dot(probe.p - surface.vertices[0]);
        if height.abs() > tolerance {
            continue;
        }
        let inside = inside_convex(&surface.vertices, normal, probe.p, tolerance);
        if inside && best.is_none_or(|(h, _)| height.abs() < h) {
            best = Some((height.abs(), index));
        }
    }
    match best {
        Some((_, index)) => {
            let (surface, normal) = (&scene.surfaces[index], normals[index]);
            let on_plane = probe.p - normal * normal.dot(probe.p - surface.vertices[0]);
            out.irradiance = Some(irradiance_at(on_plane, index as u32));
            out.surface = Some(surface.name.clone());
        }
        None => {
            out.error = Some(format!(
                "no surface facing {:?} within {tolerance:.2e} of the point",
                n.to_array()
            ));
        }
    }
    out
}
