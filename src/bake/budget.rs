//! Default sizes that fit the scene's size, not only its units.
//!
//! The unit-free defaults ([`BakeSettings::for_unit`]) give every scene the same texel and patch
//! size per metre: right for a room, but a level a hundred times its area would get a hundred
//! times its texels and elements (a 262k-triangle level: 50.6 M texels and 6.1 M elements), far
//! beyond what a game ships or a solve converges on in minutes. Where the user left a size to
//! the scene, it is therefore also capped by a budget:
//! - texels: the density falls until the lightmaps' estimated texels fit
//!   [`DEFAULT_TEXEL_BUDGET`] (16 Mi texels: 64 MiB in a 4-byte HDR format), d' = d √(budget /
//!   estimate), since a chart's texels grow as the density squared;
//! - elements: the patch size grows until the uniform subdivision's element count fits
//!   [`DEFAULT_ELEMENT_BUDGET`], by √(count / budget) a step — facets already smaller than a
//!   patch do not shrink in number, so it takes a few steps on a finely tessellated scene — and
//!   a bisection between the last two sizes then finds the smallest that fits, so a level gets
//!   close to the budget's elements rather than whatever a step overshot to.
//!
//! Either change is a warning in the report, naming the flag that sets the size by hand; sizes
//! the user gave are kept whatever they cost (the memory limit still applies).

use super::subdivide::Built;
use super::{BakeReport, BakeSettings, unwrap};
use crate::io::gltf_import::ImportedScene;

/// The most texels the default density gives a scene's lightmaps.
pub const DEFAULT_TEXEL_BUDGET: u64 = 16 * 1024 * 1024;

/// The most uniform elements the default patch size gives a scene: the furnished room bakes with
/// 43,648; a level at this count solves in about two minutes on 2 cores
/// (`radiosity bench-levels`, docs/scaling.md).
pub const DEFAULT_ELEMENT_BUDGET: u64 = 250_000;

/// How many times the patch size may grow while the element count is above its budget, and how
/// many halvings (on a log scale) then find the smallest size that fits.
const PATCH_STEPS: usize = 6;
const BISECTION_STEPS: usize = 10;

/// `resolved` (the requested settings with the unit's defaults filled in) with the sizes the
/// user did not give in `requested` lowered to fit the budgets; warnings go to `report`.
pub(crate) fn fit(
    requested: &BakeSettings,
    mut resolved: BakeSettings,
    scene: &ImportedScene,
    built: &Built,
    report: &mut BakeReport,
) -> BakeSettings {
    if requested.texels_per_unit.is_none() {
        let density = resolved.texel_density();
        for _ in 0..2 {
            let texels = unwrap::texel_estimate(scene, &resolved);
            if texels <= DEFAULT_TEXEL_BUDGET {
                break;
            }
            let scale = (DEFAULT_TEXEL_BUDGET as f64 / texels as f64).sqrt();
            resolved.texels_per_unit = Some((resolved.texel_density() as f64 * scale) as f32);
        }
        if resolved.texel_density() < density {
            report.warnings.push(format!(
                "the texel density was lowered from {density:.3} to {:.3} texels per unit to keep \
                 the lightmaps within about {} texels; --texels-per-unit sets it",
                resolved.texel_density(),
                DEFAULT_TEXEL_BUDGET
            ));
        }
    }
    if requested.subdivision.patch_size.is_none() {
        let base = resolved.subdivision;
        let count = |size: f64| {
            let mut subdivision = base;
            subdivision.patch_size = Some(size);
            built.element_count(&subdivision)
        };
        let size = resolved.subdivision.patch_size_in(report.unit_scale);
        // The largest size known to give too many elements, and the size tried now.
        let (mut too_fine, mut current) = (None, size);
        for _ in 0..PATCH_STEPS {
            let elements = count(current);
            if elements <= DEFAULT_ELEMENT_BUDGET {
                break;
            }
            too_fine = Some(current);
            // At least a quarter larger: just above the budget the square root's step is too
            // small to cross the next fall of the counts (a 16-room level stayed at 256,704).
            current *= (elements as f64 / DEFAULT_ELEMENT_BUDGET as f64)
                .sqrt()
                .max(1.25);
        }
        // A growth step overshoots (counts fall in steps, as ⌈length / size⌉ does, and facets
        // below a patch do not fall at all): the smallest size in between that fits, by
        // bisection on a log scale.
        if let Some(mut fine) = too_fine
            && count(current) <= DEFAULT_ELEMENT_BUDGET
        {
            for _ in 0..BISECTION_STEPS {
                let middle = (fine * current).sqrt();
                if count(middle) <= DEFAULT_ELEMENT_BUDGET {
                    current = middle;
                } else {
                    fine = middle;
                }
            }
        }
        if current > size {
            resolved.subdivision.patch_size = Some(current);
            report.warnings.push(format!(
                "the patch size was raised from {size:.3} to {current:.3} units to keep the \
                 elements within about {DEFAULT_ELEMENT_BUDGET} ({} now); --patch-size sets it",
                count(current)
            ));
        }
    }
    resolved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::gltf_import::{Material, MeshInstance, Primitive};
    use glam::{DMat4, DVec3};

    /// A closed box of `side` metres, each face its own instance (so its own atlas), lit by its
    /// emissive top.
    fn box_scene(side: f32) -> ImportedScene {
        let s = side;
        let faces: [[[f32; 3]; 4]; 6] = [
            [[0., 0., 0.], [s, 0., 0.], [s, 0., s], [0., 0., s]],
            [[0., s, 0.], [0., s, s], [s, s, s], [s, s, 0.]],
            [[0., 0., 0.], [0., 0., s], [0., s, s], [0., s, 0.]],
            [[s, 0., 0.], [s, s, 0.], [s, s, s], [s, 0., s]],
            [[0., 0., 0.], [0., s, 0.], [s, s, 0.], [s, 0., 0.]],
            [[0., 0., s], [s, 0., s], [s, s, s], [0., s, s]],
        ];
        let instances = faces
            .iter()
            .enumerate()
            .map(|(k, quad)| MeshInstance {
                node_index: k,
                node_name: format!("face{k}"),
                mesh_index: k,
                mesh_name: format!("face{k}"),
                world_from_local: DMat4::IDENTITY,
                primitives: vec![Primitive {
                    positions: quad.to_vec(),
                    normals: None,
                    uv0: None,
                    uv1: None,
                    indices: vec![0, 1, 2, 0, 2, 3],
                    material: Some(usize::from(k == 1)),
                }],
                occluder_only: false,
                light_layer: None,
            })
            .collect();
        let emitter = Material {
            emission: DVec3::ONE,
            ..Material::default()
        };
        ImportedScene {
            instances,
            materials: vec![Material::default(), emitter],
            textures: Vec::new(),
            lights: Vec::new(),
        }
    }

    fn fitted(
        scene: &ImportedScene,
        requested: &BakeSettings,
    ) -> (BakeSettings, u64, u64, BakeReport) {
        let mut report = BakeReport::default();
        let built = Built::new(scene, requested, &mut report).unwrap();
        report.unit_scale = built.scene().unit_scale();
        let settings = fit(
            requested,
            requested.for_unit(report.unit_scale),
            scene,
            &built,
            &mut report,
        );
        let texels = unwrap::texel_estimate(scene, &settings);
        let elements = built.element_count(&settings.subdivision);
        (settings, texels, elements, report)
    }

    #[test]
    fn a_room_keeps_the_defaults_and_a_hall_fits_the_budgets() {
        let defaults = BakeSettings::default();
        let (room, _, _, report) = fitted(&box_scene(4.0), &defaults);
        assert_eq!(room, defaults.for_unit(1.0));
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);

        // 60 m: 21,600 m² of faces, 88 M texels and 1.4 M elements at the metre defaults.
        let (hall, texels, elements, report) = fitted(&box_scene(60.0), &defaults);
        assert!(hall.texel_density() < 64.0);
        assert!(
            texels <= DEFAULT_TEXEL_BUDGET * 101 / 100,
            "{texels} texels"
        );
        assert!(texels >= DEFAULT_TEXEL_BUDGET / 2, "{texels} texels");
        // The bisection lands near the budget, not wherever a growth step overshot to.
        assert!(elements <= DEFAULT_ELEMENT_BUDGET, "{elements} elements");
        assert!(
            elements >= DEFAULT_ELEMENT_BUDGET * 9 / 10,
            "{elements} elements"
        );
        assert_eq!(report.warnings.len(), 2, "{:?}", report.warnings);

        // Sizes the user gave are kept, whatever they cost.
        let given = BakeSettings {
            texels_per_unit: Some(64.0),
            subdivision: crate::core::patches::SubdivisionSettings {
                patch_size: Some(0.25),
                ..defaults.subdivision
            },
            ..defaults
        };
        let (kept, _, elements, report) = fitted(&box_scene(60.0), &given);
        assert_eq!(kept.texels_per_unit, Some(64.0));
        assert_eq!(kept.subdivision.patch_size, Some(0.25));
        assert!(elements > DEFAULT_ELEMENT_BUDGET);
        assert!(report.warnings.is_empty());
    }
}
