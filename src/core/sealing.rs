//! Sealing: where no light can arrive. A point is sealed when another surface lies against it
//! (the floor under a box's bottom, a ceiling half a millimetre above a light panel) or
//! encloses it (the floor inside a box that has no bottom). Sealed points get no light, so:
//! texels there get no indirect light ([`crate::core::field`]); an element partly sealed holds
//! its power on its open part ([`sealed_fraction`]); refinement skips wholly sealed elements
//! and splits along sealed outlines ([`crate::core::refine`]); and a patch never shoots from its
//! sealed part ([`crate::core::solver`]), whose rays would all end on the backs of the surfaces that
//! seal it.
//!
//! Limits: the tests are ray casts against the elements, so a gap narrower than
//! [`sealing_gap`] counts as contact, and an opening narrower than the hemisphere's 24 test
//! rays can miss leaves an enclosure unsealed.

use glam::DVec3;
use rayon::prelude::*;

use crate::core::formfactor::ReceiverSet;
use crate::core::geometry::{Frame, Placement, hemisphere_strata, stratified_points};
use crate::core::patches::Element;
use crate::core::scene::Scene;

/// The sealing tolerance of a scene: 1e-3 of its extent, the longest side of its bounding box
/// (a light panel half a millimetre under a 0.55 m ceiling lies against it). The extent, not
/// the coordinates' size, so that a scene bakes alike wherever it is placed.
pub fn sealing_gap(scene: &Scene) -> f64 {
    let (lo, hi) = scene
        .surfaces
        .iter()
        .flat_map(|s| &s.vertices)
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let extent = (hi - lo).max_element();
    1e-3 * if extent.is_finite() {
        extent.max(1e-9)
    } else {
        1e-9
    }
}

/// Whether `point` (on `surface`, facing `normal`) is sealed off from all light: another surface
/// lies against its front (a ray along the normal meets one within `gap`: the floor under a
/// box's bottom, the ceiling above a light panel), or it is enclosed (every ray over its
/// hemisphere meets the back of a surface: the floor inside a box that has no bottom). Such a
/// point gets no light at all, whatever the elements around it hold. The ray starts a hundredth
/// of `gap` behind the point, so that a surface coincident with it seals it, but one behind it
/// does not: a rug lying on a floor, or either face of a wall thinner than `gap`, is open.
pub fn point_is_sealed(
    point: DVec3,
    normal: DVec3,
    surface: u32,
    geometry: &ReceiverSet,
    gap: f64,
) -> bool {
    let behind = 0.01 * gap;
    let Some((index, t)) = geometry.nearest_hit(point - normal * behind, normal, Some(surface))
    else {
        return false;
    };
    if t <= behind + gap {
        return true;
    }
    // Along the normal a back face, so perhaps enclosed: the whole hemisphere must agree.
    let back =
        |index: usize, direction: DVec3| geometry.receivers()[index].normal.dot(direction) > 0.0;
    if !back(index, normal) {
        return false;
    }
    let origin = point + normal * (0.01 * gap);
    hemisphere_strata(&Frame::from_normal(normal), 3, 8).all(|d| {
        geometry
            .nearest_hit(origin, d, Some(surface))
            .is_some_and(|(index, _)| back(index, d))
    })
}

/// How much of an element (area fraction) is sealed off from all light (see
/// [`point_is_sealed`]): 16 stratified points decide, and where they disagree — an outline of a
/// sealed region crosses the element — 256 do. The fraction scales the open part's value by
/// 1 / (1 − fraction), so its error is the value's: with 16 points, a 4 × 4 grid, an outline
/// cutting the element between the rows is off by up to 1/8 of its area (the Cornell box's
/// ceiling beside the light panel: up to 12% too dark, at 3 elements per 0.25 m patch edge).
pub fn sealed_fraction(e: &Element, geometry: &ReceiverSet, gap: f64) -> f64 {
    let fraction = |points: usize| {
        stratified_points(e.vertices(), points, Placement::Centroid)
            .iter()
            .filter(|w| point_is_sealed(w.position, e.normal, e.surface, geometry, gap))
            .map(|w| w.weight)
            .sum::<f64>()
            .clamp(0.0, 1.0)
    };
    let coarse = fraction(COARSE_POINTS);
    if coarse <= 1e-9 || coarse >= 1.0 - 1e-9 {
        coarse
    } else {
        fraction(OUTLINE_POINTS)
    }
}

/// Points that decide whether an element is sealed at all.
const COARSE_POINTS: usize = 16;
/// Points that measure the sealed part of an element an outline crosses.
const OUTLINE_POINTS: usize = 256;

/// Per element, its [`sealed_fraction`].
pub fn sealed_fractions(elements: &[Element], geometry: &ReceiverSet, gap: f64) -> Vec<f64> {
    elements
        .par_iter()
        .map(|e| sealed_fraction(e, geometry, gap))
        .collect()
}

/// Wholly sealed: every sample point is.
pub(crate) fn is_sealed(e: &Element, geometry: &ReceiverSet, gap: f64) -> bool {
    sealed_fraction(e, geometry, gap) >= 1.0 - 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::patches::{Discretization, SubdivisionSettings};
    use crate::core::scene::Surface;

    #[test]
    fn the_gap_follows_the_scenes_extent_not_its_place() {
        let square = |offset: DVec3| {
            Scene::new(vec![Surface::new(
                "floor",
                vec![
                    offset,
                    offset + DVec3::Z * 2.0,
                    offset + DVec3::new(2.0, 0.0, 2.0),
                    offset + DVec3::X * 2.0,
                ],
                DVec3::splat(0.5),
                DVec3::ZERO,
            )])
        };
        let at_origin = sealing_gap(&square(DVec3::ZERO));
        assert!((at_origin - 2e-3).abs() < 1e-15);
        for offset in [DVec3::splat(-1.0), DVec3::new(500.0, 3.0, -700.0)] {
            let moved = sealing_gap(&square(offset));
            assert!((moved - at_origin).abs() < 1e-12, "{moved} at {offset}");
        }
    }

    #[test]
    fn an_outline_crossing_an_element_is_measured_finely() {
        // A unit floor (y up) with a plate lying on it over x < 0.3: 30% of the floor is sealed.
        // A 4 × 4 grid of points sees 25% (the outline falls between its columns); the finer
        // count, used because the grid's points disagree, sees 5/16 = 31.25%.
        let quad = |x0: f64, x1: f64, y: f64| {
            vec![
                DVec3::new(x0, y, 0.0),
                DVec3::new(x0, y, 1.0),
                DVec3::new(x1, y, 1.0),
                DVec3::new(x1, y, 0.0),
            ]
        };
        let scene = Scene::new(vec![
            Surface::new("floor", quad(0.0, 1.0, 0.0), DVec3::splat(0.5), DVec3::ZERO),
            Surface::new(
                "plate",
                quad(0.0, 0.3, 1e-4),
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
        ]);
        scene.validate().expect("a valid scene");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size: Some(1.0),
                elements_per_patch_edge: 1,
                // Uncut, so that the plate's outline crosses the floor's element.
                cut_at_contacts: false,
                ..SubdivisionSettings::default()
            },
        )
        .expect("a valid scene");
        let geometry = ReceiverSet::from_elements(&d.elements);
        let gap = sealing_gap(&scene);
        let floor = d.elements.iter().find(|e| e.surface == 0).unwrap();
        let fraction = sealed_fraction(floor, &geometry, gap);
        assert!((fraction - 5.0 / 16.0).abs() < 1e-9, "{fraction}");
        // The plate's top is open: the floor lies behind it, not in front.
        let plate = d.elements.iter().find(|e| e.surface == 1).unwrap();
        assert_eq!(sealed_fraction(plate, &geometry, gap), 0.0);
        assert!(!is_sealed(floor, &geometry, gap));
    }
}
