//! Clusters: the shooting groups of [`super::Discretization::uniform`]. Facets smaller than a
//! patch that curve gently, and the patch-sized pieces of surfaces thinner than an element, are
//! grown into one shooting patch each (breadth first over shared vertices, in index order), never
//! across a contact line ([`ContactCuts::separates`]); coplanar members that tile a rectangle
//! shoot from it ([`tiled_rectangle`]).

use glam::{DVec2, DVec3};

use super::polygons::{longest_edge, split_polygon};
use crate::core::cuts::ContactCuts;
use crate::core::geometry::{centroid, newell};
use crate::core::scene::Scene;

/// One member of a shooting group: a whole surface (`piece` none), or one patch-sized piece of
/// a surface thinner than an element (a strip of a floor laid in slivers).
#[derive(Clone, Debug)]
pub(super) struct Member {
    pub(super) surface: u32,
    pub(super) piece: Option<Vec<DVec3>>,
}

impl Member {
    pub(super) fn polygon<'a>(&'a self, scene: &'a Scene) -> &'a [DVec3] {
        self.piece
            .as_deref()
            .unwrap_or(&scene.surfaces[self.surface as usize].vertices)
    }
}

/// Whether a polygon's mean width across its longest edge (its area over that edge) is under
/// `size`: cut into patches, it would give patches narrower than an element, each shooting on
/// its own.
fn is_thin(vertices: &[DVec3], size: f64) -> bool {
    0.5 * newell(vertices).length() < size * longest_edge(vertices)
}

/// The shooting groups, in order of their first member: one surface alone, or a cluster of
/// small facets and thin pieces (see [`super::Discretization::uniform`]). A thin surface's pieces are
/// members of their own; one a contact cuts is a group alone.
pub(super) fn clusters(
    scene: &Scene,
    cuts: &ContactCuts,
    patch_size: f64,
    element_size: f64,
    angle_degrees: f64,
) -> Vec<Vec<Member>> {
    let surfaces = &scene.surfaces;
    let mut units: Vec<(Member, bool)> = Vec::with_capacity(surfaces.len());
    for (index, s) in surfaces.iter().enumerate() {
        let surface = index as u32;
        let plain = angle_degrees > 0.0 && s.vertices.len() <= 4 && s.emission == DVec3::ZERO;
        if plain && longest_edge(&s.vertices) > patch_size && is_thin(&s.vertices, element_size) {
            for piece in split_polygon(&s.vertices, patch_size) {
                let clusterable = cuts.cut(index, &piece).is_none();
                let member = Member {
                    surface,
                    piece: Some(piece),
                };
                units.push((member, clusterable));
            }
        } else {
            let clusterable = plain && longest_edge(&s.vertices) <= patch_size;
            units.push((
                Member {
                    surface,
                    piece: None,
                },
                clusterable,
            ));
        }
    }
    if !units.iter().any(|(_, clusterable)| *clusterable) {
        return units.into_iter().map(|(member, _)| vec![member]).collect();
    }
    // Members by shared (quantized) vertex.
    let extent = surfaces
        .iter()
        .flat_map(|s| &s.vertices)
        .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
        .max(1e-9);
    let quantum = extent * 1e-7;
    let key = |p: DVec3| {
        let q = (p / quantum).round();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    let mut by_vertex: std::collections::HashMap<[i64; 3], Vec<u32>> = Default::default();
    for (index, (member, clusterable)) in units.iter().enumerate() {
        if *clusterable {
            for v in member.polygon(scene) {
                by_vertex.entry(key(*v)).or_default().push(index as u32);
            }
        }
    }
    let min_cos = angle_degrees.to_radians().cos();
    let radius = 0.5 * patch_size;
    let normal = |unit: usize| surfaces[units[unit].0.surface as usize].normal();
    let centre = |unit: usize| centroid(units[unit].0.polygon(scene));
    // Whether a contact line parts unit `n` from any of `members`: never across a wall's foot
    // (though the wall stands on a seam), nor around a wall's end.
    let parted = |members: &[usize], n: usize| {
        let (candidate, candidate_centre) = (units[n].0.surface as usize, centre(n));
        members.iter().any(|&m| {
            let (member, member_centre) = (units[m].0.surface as usize, centre(m));
            cuts.separates(member, member_centre, candidate_centre, min_cos)
                || cuts.separates(candidate, member_centre, candidate_centre, min_cos)
        })
    };
    let mut assigned = vec![false; units.len()];
    let mut groups = Vec::new();
    for seed in 0..units.len() {
        if assigned[seed] {
            continue;
        }
        assigned[seed] = true;
        if !units[seed].1 {
            groups.push(vec![seed]);
            continue;
        }
        let (seed_normal, seed_centre) = (normal(seed), centre(seed));
        let mut members = vec![seed];
        // A surface's pieces join a cluster one at most: the pieces of one thin triangle,
        // together, are no rectangle and would shoot as though they were one surface's patch.
        let seed_unit = &units[seed].0;
        let mut pieces_of: Vec<u32> = seed_unit.piece.iter().map(|_| seed_unit.surface).collect();
        let mut next = 0;
        while next < members.len() {
            let current = members[next];
            next += 1;
            let mut neighbours: Vec<u32> = units[current]
                .0
                .polygon(scene)
                .iter()
                .flat_map(|v| by_vertex.get(&key(*v)).into_iter().flatten().copied())
                .collect();
            neighbours.sort_unstable();
            neighbours.dedup();
            for n in neighbours.into_iter().map(|n| n as usize) {
                let (candidate, candidate_centre) = (&units[n].0, centre(n));
                let is_piece = candidate.piece.is_some();
                if assigned[n]
                    || normal(n).dot(seed_normal) < min_cos
                    || (candidate_centre - seed_centre).length() > radius
                    || (is_piece && pieces_of.contains(&candidate.surface))
                    || parted(&members, n)
                {
                    continue;
                }
                if is_piece {
                    pieces_of.push(candidate.surface);
                }
                assigned[n] = true;
                members.push(n);
            }
        }
        groups.push(members);
    }
    let mut units: Vec<Option<Member>> = units.into_iter().map(|(m, _)| Some(m)).collect();
    groups
        .into_iter()
        .map(|group| {
            group
                .into_iter()
                .map(|unit| units[unit].take().expect("each unit in one group"))
                .collect()
        })
        .collect()
}

/// The rectangle that `polygons` tile, when they lie in one plane with normal `normal` and their
/// `area` fills the rectangle of their extent (to 1e-6): the outline a cluster of coplanar
/// pieces shoots from, instead of one member's. Its sides are tried along each edge of the
/// first polygon. The area test assumes the members do not overlap (coincident faces are left
/// out before: [`ContactCuts::is_covered`]).
pub(super) fn tiled_rectangle(
    polygons: &[&[DVec3]],
    normal: DVec3,
    area: f64,
) -> Option<Vec<DVec3>> {
    let origin = *polygons.first()?.first()?;
    let points = || polygons.iter().flat_map(|p| p.iter().copied());
    let extent = points().fold(0.0f64, |m, v| m.max((v - origin).length()));
    if area.is_nan()
        || area <= 0.0
        || points().any(|v| (v - origin).dot(normal).abs() > 1e-9 * extent)
    {
        return None;
    }
    let first = polygons[0];
    (0..first.len()).find_map(|k| {
        let u = (first[(k + 1) % first.len()] - first[k])
            .reject_from_normalized(normal)
            .normalize_or_zero();
        if u == DVec3::ZERO {
            return None;
        }
        let w = normal.cross(u);
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for v in points() {
            let p = DVec2::new((v - origin).dot(u), (v - origin).dot(w));
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let size = hi - lo;
        // Lifted off the members' plane by far more than rounding (and far less than anything
        // seen): a ray shot from inside another member's outline would otherwise hit that
        // member at t ≈ 0 on a tilted plane, where its points lie a rounding off the plane.
        let lift = normal * (1e-9 * points().fold(0.0f64, |m, v| m.max(v.abs().max_element())));
        let corner = |a: f64, b: f64| origin + u * a + w * b + lift;
        ((size.x * size.y - area).abs() <= 1e-6 * area).then(|| {
            vec![
                corner(lo.x, lo.y),
                corner(hi.x, lo.y),
                corner(hi.x, hi.y),
                corner(lo.x, hi.y),
            ]
        })
    })
}

#[cfg(test)]
mod tests {
    use super::super::polygons::is_parallelogram;
    use super::super::*;
    use crate::core::scene::Surface;

    #[test]
    fn facets_of_a_curved_mesh_cluster_into_patches_within_the_angle() {
        let mut surfaces = Vec::new();
        crate::scenes::room::lathe(
            "ball",
            DVec3::ZERO,
            &(0..=16)
                .map(|k| {
                    let polar = std::f64::consts::PI * k as f64 / 16.0;
                    let r = if k == 0 || k == 16 {
                        0.0
                    } else {
                        0.3 * polar.sin()
                    };
                    (r, 0.3 * (1.0 - polar.cos()))
                })
                .collect::<Vec<_>>(),
            32,
            DVec3::splat(0.5),
            &mut surfaces,
        );
        let scene = Scene::new(surfaces);
        // A ball of 0.3 m in a room of 0.25 m patches (alone, its 6 cm facets would read as
        // kilometres: `Scene::unit_scale`).
        let settings = SubdivisionSettings {
            patch_size: Some(0.25),
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        // Every facet is one element (all are smaller than an element), each in one patch.
        assert_eq!(d.elements.len(), scene.surfaces.len());
        let mut seen = vec![0; scene.surfaces.len()];
        for e in &d.elements {
            seen[e.surface as usize] += 1;
        }
        assert!(seen.iter().all(|n| *n == 1));
        assert!(
            d.patches.len() * 8 < scene.surfaces.len(),
            "{} patches",
            d.patches.len()
        );
        let min_cos = (2.0 * settings.cluster_angle_degrees).to_radians().cos();
        for (p, patch) in d.patches.iter().enumerate() {
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            let members = &d.elements[range];
            assert!(members.iter().all(|e| e.patch == p as u32));
            let area: f64 = members.iter().map(|e| e.area).sum();
            assert!((area - patch.area).abs() < 1e-12 * area.max(1e-12));
            // The shooter is a member, with its own plane; members turn at most twice the angle
            // from each other (each at most the angle from the first).
            assert!(members.iter().any(|e| e.surface == patch.surface));
            assert_eq!(
                patch.normal,
                scene.surfaces[patch.surface as usize].normal()
            );
            for a in members {
                for b in members {
                    assert!(a.normal.dot(b.normal) >= min_cos - 1e-12);
                }
            }
        }
        // Off, every facet shoots on its own.
        let single = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                cluster_angle_degrees: 0.0,
                ..settings
            },
        )
        .unwrap();
        assert_eq!(single.patches.len(), scene.surfaces.len());
        // Deterministic.
        let again = Discretization::uniform(&scene, &settings).unwrap();
        assert_eq!(again.patches, d.patches);
    }

    #[test]
    fn thin_strips_cluster_into_patches_shot_from_the_rectangle_they_tile() {
        // A unit floor laid in 100 strips 1 cm wide, in 0.25 m patches: each strip alone would
        // be 4 patches 1 cm wide, 400 in all.
        let grey = DVec3::splat(0.5);
        let strip = |i: usize| {
            let (x0, x1) = (i as f64 * 0.01, (i + 1) as f64 * 0.01);
            Surface::new(
                format!("strip {i}"),
                vec![
                    DVec3::new(x0, 0.0, 0.0),
                    DVec3::new(x0, 0.0, 1.0),
                    DVec3::new(x1, 0.0, 1.0),
                    DVec3::new(x1, 0.0, 0.0),
                ],
                grey,
                DVec3::ZERO,
            )
        };
        let scene = Scene::new((0..100).map(strip).collect());
        let settings = SubdivisionSettings {
            patch_size: Some(0.25),
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        // Strips within half a patch of a cluster's first: 0.25 m by 0.13 m, 4 × 8 of them.
        assert_eq!(d.patches.len(), 32);
        assert_eq!(d.elements.len() as u64, element_count(&scene, &settings));
        let total: f64 = d.patches.iter().map(|p| p.area).sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        for (p, patch) in d.patches.iter().enumerate() {
            // Each shoots from the rectangle its strips tile, facing up like them.
            assert_eq!(patch.vertices.len(), 4);
            assert!(is_parallelogram(&patch.vertices));
            let outline = newell(&patch.vertices);
            assert!((0.5 * outline.length() - patch.area).abs() < 1e-9 * patch.area);
            assert!(outline.normalize().dot(patch.normal) > 1.0 - 1e-12);
            assert_eq!(patch.normal, DVec3::Y);
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            let (lo, hi) = patch
                .vertices
                .iter()
                .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(*v), hi.max(*v))
                });
            // Lifted off the floor by a rounding's worth, no more.
            assert!(lo.y > 0.0 && hi.y < 1e-8, "{lo} {hi}");
            for e in &d.elements[range] {
                assert_eq!(e.patch, p as u32);
                let c = e.centroid;
                assert!(c.x >= lo.x && c.x <= hi.x && c.z >= lo.z && c.z <= hi.z);
            }
        }
        // Not tiling a rectangle (a 1 cm tile beside the first strip's corner), a cluster shoots
        // from a member, as curved facets do.
        let mut notched: Vec<Surface> = (0..100).map(strip).collect();
        notched.push(Surface::new(
            "tile",
            vec![
                DVec3::new(-0.01, 0.0, 0.0),
                DVec3::new(-0.01, 0.0, 0.01),
                DVec3::new(0.0, 0.0, 0.01),
                DVec3::ZERO,
            ],
            grey,
            DVec3::ZERO,
        ));
        let d = Discretization::uniform(&Scene::new(notched), &settings).unwrap();
        assert_eq!(d.patches.len(), 32);
        assert!(d.patches.iter().any(|p| {
            let area = 0.5 * newell(&p.vertices).length();
            (area - 0.0025).abs() < 1e-12 && p.area > 0.003
        }));
        // With clustering off, every piece shoots alone.
        let alone = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                cluster_angle_degrees: 0.0,
                ..settings
            },
        )
        .unwrap();
        assert_eq!(alone.patches.len(), 400);
    }
}
