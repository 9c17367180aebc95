//! Coincident surfaces: a face lying exactly on another face of the same facing — a decal drawn
//! on a floor, a floor tile over a larger floor, a mesh exported twice. A renderer shows either
//! one (z-fighting), so both must show the same light; but to rays they are two surfaces at one
//! depth. Each would seal the other (the ray a sealing test casts from just behind a point meets
//! the twin at once: [`crate::core::sealing`]), each would shadow the other's points, and the
//! light falling on the overlap would be split between them by rounding, so both would read about
//! half of it.
//!
//! So of two coincident faces only one is modelled where they overlap, and points of the other
//! there are lit as points of it (direct light, sealing and the element field all read at the
//! same point of the modelled one):
//! - a surface wholly covered by another is dropped from the radiosity scene, its triangles lit
//!   as the surface that covers it ([`covering_surfaces`], applied by the bake's surface build,
//!   `crate::bake::subdivide`);
//! - where two overlap in part (floor tiles that overlap, a decal across two tiles), the one of
//!   higher index (or the one that does not emit) is cut along the other's outline (a contact
//!   line, [`crate::core::cuts`]) and its pieces under the other are not modelled ([`Covers`]);
//!   its texels and probes there are lit as the other's.
//!
//! Data flow: [`Scene`] → [`covering_surfaces`] → the bake drops the wholly covered surfaces
//! and maps their triangles onto their covers; the rest → [`Covers::find`] (inside
//! [`crate::core::cuts::ContactCuts::find`]) → the discretization leaves out covered pieces
//! ([`crate::core::patches`]) → texels and probes on them are lit as the cover
//! ([`Covers::covering`]).
//!
//! Limits: faces count as coincident within [`COINCIDENT_FRACTION`] of the sealing gap of each
//! other's plane; partial overlaps are handled only where contact cuts are made (the default),
//! and a piece is judged by its centroid (a patch past [`crate::core::cuts::MAX_PIECES`] is kept
//! or left out whole); emitters are always modelled whole. A face occluder-only for the bake can
//! cover a lightmapped one. The covered face's bounce light is the cover's: its own albedo does
//! not colour the light it reflects.

use glam::DVec3;
use rayon::prelude::*;

use crate::core::cuts::BoundsGrid;
use crate::core::geometry::inside_convex;
use crate::core::scene::Scene;

/// Faces this fraction of the sealing gap ([`crate::core::sealing::sealing_gap`]) or less apart
/// are coincident: the distance a sealing test starts behind a point, so a face that close is
/// one the test cannot tell from the point's own.
pub const COINCIDENT_FRACTION: f64 = 0.01;

/// Unit normals closer than this (cosine) face the same way.
const SAME_FACING_COS: f64 = 0.9999;

/// Per surface, the surface that covers it and whose light it takes (see the module docs), or
/// `None`; the cover is never itself covered, and a surface that emits is never covered. Of two
/// faces that cover each other (a
/// duplicate), the lower index is kept. `gap` is the scene's sealing gap.
pub fn covering_surfaces(scene: &Scene, gap: f64) -> Vec<Option<u32>> {
    let tolerance = COINCIDENT_FRACTION * gap;
    let grid = BoundsGrid::new(scene, tolerance);
    let normals: Vec<DVec3> = scene.surfaces.iter().map(|s| s.normal()).collect();
    let inside = |s: usize, t: usize| lies_on(scene, &normals, s, t, tolerance);
    let direct: Vec<Option<u32>> = (0..scene.surfaces.len())
        .into_par_iter()
        .map(|s| {
            // An emitter is never dropped: its light would go with it.
            if scene.surfaces[s].emission != DVec3::ZERO {
                return None;
            }
            grid.near(scene, s)
                .into_iter()
                .map(|t| t as usize)
                .filter(|&t| t != s && inside(s, t))
                // A duplicate: the lower index keeps both.
                .find(|&t| t < s || !inside(t, s))
                .map(|t| t as u32)
        })
        .collect();
    // Follow each chain (a tile on a tile on a floor) to a surface nothing covers; a cycle,
    // which rounding could make of near-duplicates, keeps the surface where it is.
    (0..direct.len())
        .map(|s| {
            let mut at = direct[s]?;
            for _ in 0..direct.len() {
                match direct[at as usize] {
                    None => return Some(at),
                    Some(next) => at = next,
                }
            }
            None
        })
        .collect()
}

/// Per surface, the coincident surfaces facing the same way that lie over part of it and take
/// precedence: those of lower index, and any that emits (a light panel drawn flush in a
/// ceiling). A piece of it under one of them is not modelled, and its points are lit as that
/// surface's (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct Covers {
    /// Per surface (no entries where none has covers), its covers in index order.
    per_surface: Vec<Vec<Cover>>,
    /// How far outside a cover's outline a point still counts as under it: the coincidence
    /// tolerance, so that a point on the seam between two covers finds one.
    tolerance: f64,
}

/// A coincident surface over part of another: its index, outline and unit normal.
#[derive(Clone, Debug)]
struct Cover {
    surface: u32,
    vertices: Vec<DVec3>,
    normal: DVec3,
}

impl Covers {
    /// The covers of every surface of `scene` (`gap`: its sealing gap), in index order; an
    /// emitter has none, so it is modelled whole.
    pub fn find(scene: &Scene, gap: f64) -> Self {
        let tolerance = COINCIDENT_FRACTION * gap;
        let grid = BoundsGrid::new(scene, tolerance);
        let normals: Vec<DVec3> = scene.surfaces.iter().map(|s| s.normal()).collect();
        let per_surface: Vec<Vec<Cover>> = (0..scene.surfaces.len())
            .into_par_iter()
            .map(|s| {
                let surface = &scene.surfaces[s];
                if surface.emission != DVec3::ZERO || surface.vertices.len() < 3 {
                    return Vec::new();
                }
                grid.near(scene, s)
                    .into_iter()
                    .filter(|&t| {
                        (t as usize) < s || scene.surfaces[t as usize].emission != DVec3::ZERO
                    })
                    .filter(|&t| {
                        let other = &scene.surfaces[t as usize];
                        normals[t as usize].dot(normals[s]) >= SAME_FACING_COS
                            && other.vertices.len() >= 3
                            && other.vertices.iter().all(|&p| {
                                normals[s].dot(p - surface.vertices[0]).abs() <= tolerance
                            })
                    })
                    .map(|t| Cover {
                        surface: t,
                        vertices: scene.surfaces[t as usize].vertices.clone(),
                        normal: normals[t as usize],
                    })
                    .collect()
            })
            .collect();
        if per_surface.iter().all(Vec::is_empty) {
            return Self::default();
        }
        Self {
            per_surface,
            tolerance,
        }
    }

    /// Whether surface `surface` has any cover.
    pub fn has_covers(&self, surface: usize) -> bool {
        self.per_surface.get(surface).is_some_and(|c| !c.is_empty())
    }

    /// The first cover of `surface` whose outline holds `point` (a point of the surface's
    /// plane), if any: the surface whose light the point takes.
    pub fn covering(&self, surface: usize, point: DVec3) -> Option<u32> {
        self.per_surface
            .get(surface)?
            .iter()
            .find(|cover| inside_convex(&cover.vertices, cover.normal, point, self.tolerance))
            .map(|cover| cover.surface)
    }
}

/// Whether surface `s` lies on surface `t`: the same facing, every vertex within `tolerance` of
/// `t`'s plane and inside its (convex) outline.
fn lies_on(scene: &Scene, normals: &[DVec3], s: usize, t: usize, tolerance: f64) -> bool {
    let (a, b) = (&scene.surfaces[s].vertices, &scene.surfaces[t].vertices);
    let normal = normals[t];
    if b.len() < 3 || normals[s].dot(normal) < SAME_FACING_COS {
        return false;
    }
    a.iter()
        .all(|&p| normal.dot(p - b[0]).abs() <= tolerance && inside_convex(b, normal, p, tolerance))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::scene::Surface;

    /// A square in y = `y` over [x0, x1] × [z0, z1], facing +y (`up`) or −y.
    fn square(name: &str, x0: f64, x1: f64, z0: f64, z1: f64, y: f64, up: bool) -> Surface {
        let mut v = vec![
            DVec3::new(x0, y, z0),
            DVec3::new(x0, y, z1),
            DVec3::new(x1, y, z1),
            DVec3::new(x1, y, z0),
        ];
        if !up {
            v.reverse();
        }
        Surface::new(name, v, DVec3::splat(0.5), DVec3::ZERO)
    }

    #[test]
    fn a_decal_and_a_duplicate_are_covered_and_nothing_else_is() {
        let scene = Scene::new(vec![
            square("floor", 0.0, 1.0, 0.0, 1.0, 0.0, true),
            // Inside the floor, in its plane: covered by it.
            square("decal", 0.2, 0.8, 0.2, 0.8, 0.0, true),
            // The floor again: a duplicate, covered by the first (lower index).
            square("floor again", 0.0, 1.0, 0.0, 1.0, 0.0, true),
            // A tile on the decal: covered, through the decal, by the floor.
            square("tile", 0.3, 0.4, 0.3, 0.4, 0.0, true),
            // Overhanging the floor's edge, facing down, and a millimetre up: none is covered.
            square("overhang", 0.9, 1.2, 0.0, 1.0, 0.0, true),
            square("underside", 0.2, 0.8, 0.2, 0.8, 0.0, false),
            square("rug", 0.2, 0.8, 0.2, 0.8, 1e-3, true),
            // A light panel drawn in the floor's plane: kept, it emits.
            Surface::new(
                "panel",
                square("", 0.4, 0.6, 0.4, 0.6, 0.0, true).vertices,
                DVec3::ZERO,
                DVec3::ONE,
            ),
        ]);
        let gap = crate::core::sealing::sealing_gap(&scene);
        assert_eq!(
            covering_surfaces(&scene, gap),
            vec![None, Some(0), Some(0), Some(0), None, None, None, None]
        );
    }

    #[test]
    fn of_two_tiles_that_overlap_the_second_is_not_modelled_under_the_first() {
        use crate::core::patches::{Discretization, SubdivisionSettings};
        let scene = Scene::new(vec![
            square("a", 0.0, 0.6, 0.0, 1.0, 0.0, true),
            square("b", 0.4, 1.0, 0.0, 1.0, 0.0, true),
        ]);
        let d = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
        let area = |s: u32| -> f64 {
            d.elements
                .iter()
                .filter(|e| e.surface == s)
                .map(|e| e.area)
                .sum()
        };
        assert!((area(0) - 0.6).abs() < 1e-12, "{}", area(0));
        assert!((area(1) - 0.4).abs() < 1e-12, "{}", area(1));
        assert!(d.elements.iter().all(
            |e| e.surface == 0 || crate::core::geometry::centroid(e.vertices()).x > 0.6 - 1e-12
        ));
        let gap = crate::core::sealing::sealing_gap(&scene);
        let cuts = SubdivisionSettings::default().contact_cuts(&scene);
        assert_eq!(cuts.covering(1, DVec3::new(0.5, 0.0, 0.5)), Some(0));
        assert_eq!(cuts.covering(1, DVec3::new(0.7, 0.0, 0.5)), None);
        assert_eq!(cuts.covering(0, DVec3::new(0.5, 0.0, 0.5)), None);
        // Neither is wholly covered.
        assert_eq!(covering_surfaces(&scene, gap), vec![None, None]);
        // Uncut, both are whole.
        let uncut = SubdivisionSettings {
            cut_at_contacts: false,
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &uncut).unwrap();
        let b: f64 = d
            .elements
            .iter()
            .filter(|e| e.surface == 1)
            .map(|e| e.area)
            .sum();
        assert!((b - 0.6).abs() < 1e-12);
    }

    #[test]
    fn a_decal_listed_before_its_floor_is_still_the_covered_one() {
        let scene = Scene::new(vec![
            square("decal", 0.2, 0.8, 0.2, 0.8, 0.0, true),
            square("floor", 0.0, 1.0, 0.0, 1.0, 0.0, true),
        ]);
        let gap = crate::core::sealing::sealing_gap(&scene);
        assert_eq!(covering_surfaces(&scene, gap), vec![Some(1), None]);
    }
}
