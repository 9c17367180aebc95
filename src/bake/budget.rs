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
//! - and from below, elements: a scene smaller than a room (a Cornell box, a prop, a diorama)
//!   would get only a few elements a wall from the metre's patch size, and its light would be
//!   read from elements as large as its blocks. The patch size falls, to at most a quarter of
//!   the unit's, until the uniform subdivision gives [`BakeSettings::min_elements`] (default
//!   [`DEFAULT_MIN_ELEMENTS`]; by the same bisection, a size just below the crossing), so a
//!   small scene costs about what the floor costs. Adaptive refinement places its elements
//!   itself, within its own budget: it starts from the unit's patches. Elements k times finer
//!   (k² as many) catch k² fewer cells of each shot, so the solver's weak-shot floor m rises
//!   with them, to min(1, m k): half the rise that would keep each element's form-factor noise
//!   (m k², as [`crate::core::solver::SolverSettings::for_receivers`] does for elements finer
//!   within a patch), whose weak shots' cells would grow as the elements' count and the solve's
//!   cost with them. The draft preset keeps the unit's patches (a floor of 0). The floor stops
//!   at a quarter of the unit's size, so a very small scene may stay below it, and a scene whose
//!   facets are all smaller than an element keeps its patches.
//!
//! A raise or a cap is a warning in the report, and a lowering for a small scene a note, each
//! naming the flag that sets the size by hand; sizes the user gave are kept whatever they cost
//! (the memory limit still applies).

use super::subdivide::Built;
use super::{BakeReport, BakeSettings, unwrap};
use crate::core::refine::SubdivisionMode;
use crate::io::gltf_import::ImportedScene;

/// The most texels the default density gives a scene's lightmaps.
pub const DEFAULT_TEXEL_BUDGET: u64 = 16 * 1024 * 1024;

/// The most uniform elements the default patch size gives a scene: the furnished room bakes with
/// 43,648; a level at this count solves in about two minutes on 2 cores
/// (`radiosity bench-levels`, docs/scaling.md).
pub const DEFAULT_ELEMENT_BUDGET: u64 = 250_000;

/// The fewest uniform elements the default patch size gives a scene
/// ([`BakeSettings::min_elements`]): set on the bundled Cornell box, whose 648 elements at the
/// metre's patch size gave 1.43% texel RMS against 0.97% at this floor's 2,060
/// (docs/accuracy.md, "The presets"; no other value was swept).
pub const DEFAULT_MIN_ELEMENTS: u64 = 2_000;

/// How far the element floor may shrink the unit's patch size.
const MIN_PATCH_FRACTION: f64 = 0.25;

/// How many times the patch size may grow while the element count is above its budget, and how
/// many halvings (on a log scale) then find the smallest size that fits.
const PATCH_STEPS: usize = 6;
const BISECTION_STEPS: usize = 10;

/// `resolved` (the requested settings with the unit's defaults filled in) with the sizes the
/// user did not give in `requested` fitted to the budgets, and a small scene's patches to its
/// floor of elements (with the weak-shot floor raised to match); warnings and notes go to
/// `report`.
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
        let at_size = count(size);
        // The largest size known to give too many elements, the size tried now and its count.
        let (mut too_fine, mut current, mut elements) = (None, size, at_size);
        for _ in 0..PATCH_STEPS {
            if elements <= DEFAULT_ELEMENT_BUDGET {
                break;
            }
            too_fine = Some(current);
            // At least a quarter larger: just above the budget the square root's step is too
            // small to cross the next fall of the counts (a 16-room level stayed at 256,704).
            current *= (elements as f64 / DEFAULT_ELEMENT_BUDGET as f64)
                .sqrt()
                .max(1.25);
            elements = count(current);
        }
        // A growth step overshoots (counts fall in steps, as ⌈length / size⌉ does, and facets
        // below a patch do not fall at all): the smallest size in between that fits, by
        // bisection on a log scale.
        if let Some(mut fine) = too_fine
            && elements <= DEFAULT_ELEMENT_BUDGET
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
                "the patch size was raised from {} to {} units to keep the elements within \
                 about {DEFAULT_ELEMENT_BUDGET} ({} now); --patch-size sets it",
                size_text(size),
                size_text(current),
                count(current)
            ));
        } else if resolved.refinement.mode == SubdivisionMode::Uniform
            && let Some((finer, after)) =
                floor_patch_size(size, at_size, resolved.min_elements, &count)
        {
            resolved.subdivision.patch_size = Some(finer);
            let before = at_size;
            let m = resolved.solver.weak_shot_resolution;
            if resolved.weak_shots_follow_elements {
                // Elements k times finer (by their count: facets already below a patch do not
                // shrink) raise the weak-shot floor to m k, the module docs' half-way rise.
                let k = (after as f64 / before.max(1) as f64).sqrt();
                resolved.solver = resolved.solver.with_weak_shot_floor_raised(k);
            }
            let raised = if resolved.solver.weak_shot_resolution != m {
                format!(
                    ", and the weak-shot floor raised from {m} to {:.3}",
                    resolved.solver.weak_shot_resolution
                )
            } else {
                String::new()
            };
            report.notes.push(format!(
                "the patch size was lowered from {} to {} units to give this small scene more \
                 elements: {after} now (the floor is {}), {before} at the unit's size{raised}; \
                 --patch-size sets the size, --min-elements 0 keeps the unit's",
                size_text(size),
                size_text(finer),
                resolved.min_elements,
            ));
        }
    }
    resolved
}

/// The largest patch size at most `size` (which gives `at_size` elements) and at least
/// [`MIN_PATCH_FRACTION`] of it whose uniform subdivision gives `floor` elements (counts fall as
/// the size grows, in steps), by bisection on a log scale; the smallest where none does, if it
/// gives more than `size` does; with its count. `None` where `size` gives the floor already, or
/// no size in the range gives more elements (a scene of facets all smaller than an element).
fn floor_patch_size(
    size: f64,
    at_size: u64,
    floor: u64,
    count: &impl Fn(f64) -> u64,
) -> Option<(f64, u64)> {
    if at_size >= floor {
        return None;
    }
    let mut fine = size * MIN_PATCH_FRACTION;
    let mut at_fine = count(fine);
    if at_fine < floor {
        return (at_fine > at_size).then_some((fine, at_fine));
    }
    // `fine` gives enough elements, `coarse` too few.
    let mut coarse = size;
    for _ in 0..BISECTION_STEPS {
        let middle = (fine * coarse).sqrt();
        let at_middle = count(middle);
        if at_middle >= floor {
            (fine, at_fine) = (middle, at_middle);
        } else {
            coarse = middle;
        }
    }
    Some((fine, at_fine))
}

/// A size for a message: three decimals, or three significant digits where that would show
/// none (a scene in kilometres).
fn size_text(size: f64) -> String {
    if size >= 0.01 {
        format!("{size:.3}")
    } else {
        format!("{size:.3e}")
    }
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
    fn a_small_scene_gets_finer_patches_up_to_its_floor_of_elements_and_a_note() {
        let defaults = BakeSettings::default();
        // 1 m: 6 m² of faces, 384 elements at the metre's 0.25 m patches.
        let (small, _, elements, report) = fitted(&box_scene(1.0), &defaults);
        let size = small.subdivision.patch_size.unwrap();
        assert!((0.25 * MIN_PATCH_FRACTION..0.25).contains(&size), "{size}");
        assert!(elements >= DEFAULT_MIN_ELEMENTS, "{elements} elements");
        // A size just below the crossing that reaches the floor: a tenth larger falls short of it.
        let mut coarser = small.subdivision;
        coarser.patch_size = Some(size * 1.1);
        let built = Built::new(&box_scene(1.0), &defaults, &mut BakeReport::default()).unwrap();
        assert!(built.element_count(&coarser) < DEFAULT_MIN_ELEMENTS);
        assert!(report.notes[0].contains("2000"), "{:?}", report.notes);
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);

        // The weak-shot floor rises with the elements' shrinking k (by their count): m k.
        let k = (elements as f64 / 384.0).sqrt();
        let m = defaults.solver.weak_shot_resolution;
        assert!((small.solver.weak_shot_resolution - (m * k).min(1.0)).abs() < 1e-12);

        // 0.2 m: a quarter of the metre's patches still gives fewer, and it stops there.
        let (tiny, _, elements, _) = fitted(&box_scene(0.2), &defaults);
        assert_eq!(tiny.subdivision.patch_size, Some(0.25 * MIN_PATCH_FRACTION));
        assert!(elements < DEFAULT_MIN_ELEMENTS, "{elements} elements");

        // In millimetres the same box gets the same elements (the floor is a count).
        let (in_mm, _, elements_mm, _) = fitted(&box_scene(1000.0), &defaults);
        assert_eq!(elements_mm, elements_of(&box_scene(1.0), &small));
        assert!((in_mm.subdivision.patch_size.unwrap() / size - 1000.0).abs() < 1e-6);

        // Adaptive refinement and a floor of 0 keep the unit's patches; with the weak-shot floor
        // fixed, the patches shrink and it stays.
        let mut adaptive = defaults;
        adaptive.refinement.mode = SubdivisionMode::Adaptive;
        let mut off = defaults;
        off.min_elements = 0;
        for kept in [adaptive, off] {
            let (settings, _, _, report) = fitted(&box_scene(1.0), &kept);
            assert_eq!(settings.subdivision.patch_size, Some(0.25));
            assert!(report.notes.is_empty());
        }
        let mut fixed = defaults;
        fixed.weak_shots_follow_elements = false;
        let (settings, _, _, _) = fitted(&box_scene(1.0), &fixed);
        assert_eq!(
            settings.subdivision.patch_size,
            small.subdivision.patch_size
        );
        assert_eq!(settings.solver.weak_shot_resolution, m);

        // A size the user gave is kept.
        let mut given = defaults;
        given.subdivision.patch_size = Some(0.25);
        let (kept, _, _, report) = fitted(&box_scene(1.0), &given);
        assert_eq!(kept.subdivision.patch_size, Some(0.25));
        assert!(report.notes.is_empty());
    }

    #[test]
    fn the_floor_leaves_a_scene_whose_elements_no_patch_size_multiplies() {
        // Counts that stop growing below the unit's size (facets all smaller than an element).
        let flat = |_: f64| 500;
        assert_eq!(floor_patch_size(0.25, 500, 2000, &flat), None);
        // Counts that grow but never reach the floor: the quarter.
        let growing = |size: f64| (50.0 / size) as u64;
        assert_eq!(
            floor_patch_size(0.25, 200, 2000, &growing),
            Some((0.0625, 800))
        );
        // Reached already: nothing to do.
        assert_eq!(floor_patch_size(0.25, 200, 100, &growing), None);
        // Reached in between: a size within the bisection's step of the crossing, 0.1.
        let (crossing, elements) = floor_patch_size(0.25, 200, 500, &growing).unwrap();
        assert_eq!(elements, growing(crossing));
        assert!(
            growing(crossing) >= 500 && crossing > 0.1 * 0.998,
            "{crossing}"
        );
    }

    fn elements_of(scene: &ImportedScene, settings: &BakeSettings) -> u64 {
        let built = Built::new(scene, settings, &mut BakeReport::default()).unwrap();
        built.element_count(&settings.subdivision)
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
