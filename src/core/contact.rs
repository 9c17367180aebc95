//! Contacts: where another surface comes near a point — a wall at a corner, the side of a box
//! standing on a floor, a surface lying against it. There light changes within millimetres, faster
//! than an element's interpolation follows: adaptive refinement splits elements near contacts
//! ([`crate::core::refine`]), and the final gather's `Contacts` scope gathers the texels within an
//! element's size of one (`crate::bake::GatherScope`).
//!
//! Data flow: a point, its normal and surface, a radius → the surfaces' elements near it
//! ([`ReceiverSet::near`]) → the nearest one lying against its front and the nearest one reaching
//! in front of it from elsewhere.
//!
//! Limits: distances are to the elements' polygons (the scene as meshed); a surface wholly
//! behind the point's plane, or in its plane and facing the same way (a neighbour on the same
//! floor), is no contact.

use glam::DVec3;

use crate::core::formfactor::ReceiverSet;

/// Distances to the nearest contacts of a point (see [`nearest_contacts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Contacts {
    /// A surface lying against the point's front, in its plane and facing back at it.
    pub against: Option<f64>,
    /// A surface reaching in front of the point from elsewhere: a wall at a corner, a block's
    /// side at its foot.
    pub corner: Option<f64>,
}

/// The nearest other surfaces within `radius` of `point` (on `surface`, unit `normal`): one lying
/// against its front (coplanar within `gap`, facing back at it), and one reaching in front of it
/// from elsewhere. The point is lifted a hundredth of `gap` off its surface, as sealing's rays
/// are ([`crate::core::sealing::point_is_sealed`]).
pub fn nearest_contacts(
    geometry: &ReceiverSet,
    point: DVec3,
    normal: DVec3,
    surface: u32,
    radius: f64,
    gap: f64,
) -> Contacts {
    let c = point + normal * (0.01 * gap);
    let mut out = Contacts::default();
    for k in geometry.near(c, radius) {
        let other = &geometry.receivers()[k];
        if other.surface == surface {
            continue;
        }
        let heights: Vec<f64> = other
            .vertices()
            .iter()
            .map(|v| normal.dot(*v - point))
            .collect();
        let coplanar = heights.iter().all(|h| h.abs() <= gap);
        let against = coplanar && other.normal.dot(normal) < 0.0;
        // A neighbour in the same plane facing the same way, or a surface wholly behind.
        if !against && (coplanar || heights.iter().all(|h| *h <= gap)) {
            continue;
        }
        let distance = distance_to_polygon(c, other.vertices());
        if distance >= radius {
            continue;
        }
        let slot = if against {
            &mut out.against
        } else {
            &mut out.corner
        };
        if slot.is_none_or(|b| distance < b) {
            *slot = Some(distance);
        }
    }
    out
}

/// The distance from `p` to a convex polygon.
pub fn distance_to_polygon(p: DVec3, vertices: &[DVec3]) -> f64 {
    let normal = crate::core::geometry::newell(vertices).normalize_or_zero();
    let height = normal.dot(p - vertices[0]);
    let on_plane = p - normal * height;
    let n = vertices.len();
    let inside = (0..n).all(|k| {
        let (a, b) = (vertices[k], vertices[(k + 1) % n]);
        (b - a).cross(on_plane - a).dot(normal) >= 0.0
    });
    if inside {
        return height.abs();
    }
    (0..n)
        .map(|k| {
            let (a, b) = (vertices[k], vertices[(k + 1) % n]);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared().max(1e-300)).clamp(0.0, 1.0);
            (p - (a + ab * t)).length()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::patches::{Discretization, SubdivisionSettings};

    /// A floor with a wall standing on it along x = 0 and a plate lying face down on the floor.
    #[test]
    fn a_corner_and_a_surface_lying_against_a_point_are_found_at_their_distances() {
        let quad = |a: DVec3, u: DVec3, v: DVec3| vec![a, a + u, a + u + v, a + v];
        let scene = crate::core::scene::Scene {
            surfaces: vec![
                // The floor, facing up.
                crate::core::scene::Surface::new(
                    "floor",
                    quad(DVec3::ZERO, DVec3::Z, DVec3::X),
                    DVec3::splat(0.5),
                    DVec3::ZERO,
                ),
                // A wall at x = 0, facing +x.
                crate::core::scene::Surface::new(
                    "wall",
                    quad(DVec3::ZERO, DVec3::Y, DVec3::Z),
                    DVec3::splat(0.5),
                    DVec3::ZERO,
                ),
                // A plate face down on the floor, x in [0.6, 0.8].
                crate::core::scene::Surface::new(
                    "plate",
                    quad(DVec3::new(0.6, 0.0, 0.2), DVec3::X * 0.2, DVec3::Z * 0.2),
                    DVec3::splat(0.5),
                    DVec3::ZERO,
                ),
            ],
        };
        let d = Discretization::uniform(&scene, &SubdivisionSettings::default()).expect("valid");
        let geometry = ReceiverSet::from_elements(&d.elements);
        let gap = 1e-3;
        let at = |p: DVec3, radius: f64| nearest_contacts(&geometry, p, DVec3::Y, 0, radius, gap);
        // 3 cm from the wall: a corner 3 cm away, nothing against.
        let near_wall = at(DVec3::new(0.03, 0.0, 0.5), 0.1);
        assert!(
            (near_wall.corner.unwrap() - 0.03).abs() < 1e-4,
            "{near_wall:?}"
        );
        assert_eq!(near_wall.against, None);
        // Beyond the radius: none.
        assert_eq!(at(DVec3::new(0.03, 0.0, 0.5), 0.02), Contacts::default());
        // Under the plate: it lies against the point.
        let under = at(DVec3::new(0.7, 0.0, 0.3), 0.1);
        assert!(under.against.unwrap() < 1e-4, "{under:?}");
        assert_eq!(under.corner, None);
        // The floor itself is never a contact of a floor point, nor is the wall's back side
        // seen from behind it: a point on the wall's far side would face -x.
        let open = at(DVec3::new(0.4, 0.0, 0.5), 0.15);
        assert_eq!(open, Contacts::default());
    }
}
