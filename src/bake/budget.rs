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
//!   patch do not shrink in number, so it takes a few steps on a finely tessellated scene.
//!
//! Either change is a warning in the report, naming the flag that sets the size by hand; sizes
//! the user gave are kept whatever they cost (the memory limit still applies).

use super::subdivide::Built;
use super::{BakeReport, BakeSettings, unwrap};
use crate::core::patches::element_count;
use crate::io::gltf_import::ImportedScene;

/// The most texels the default density gives a scene's lightmaps.
pub const DEFAULT_TEXEL_BUDGET: u64 = 16 * 1024 * 1024;

/// The most uniform elements the default patch size gives a scene: the furnished room bakes with
/// 43,648; a level at this count solves in about two minutes on 2 cores
/// (`radiosity bench-levels`, docs/scaling.md).
pub const DEFAULT_ELEMENT_BUDGET: u64 = 250_000;

/// How many times the patch size may grow while the element count is above its budget.
const PATCH_STEPS: usize = 6;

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
        let size = resolved.subdivision.patch_size_in(report.unit_scale);
        for _ in 0..PATCH_STEPS {
            let elements = element_count(built.scene(), &resolved.subdivision);
            if elements <= DEFAULT_ELEMENT_BUDGET {
                break;
            }
            let scale = (elements as f64 / DEFAULT_ELEMENT_BUDGET as f64).sqrt();
            let current = resolved.subdivision.patch_size_in(report.unit_scale);
            resolved.subdivision.patch_size = Some(current * scale);
        }
        let grown = resolved.subdivision.patch_size_in(report.unit_scale);
        if grown > size {
            report.warnings.push(format!(
                "the patch size was raised from {size:.3} to {grown:.3} units to keep the elements \
                 within about {DEFAULT_ELEMENT_BUDGET} ({} now); --patch-size sets it",
                element_count(built.scene(), &resolved.subdivision)
            ));
        }
    }
    resolved
}
