//! Tests of adaptive refinement: marks, splits, budgets and the mesh's conformity.

use super::*;
use crate::core::patches::SubdivisionSettings;
use crate::core::scene::Surface;

fn quad(a: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
    vec![a, a + u, a + u + v, a + v]
}

#[test]
fn children_tile_their_parent_and_keep_its_angles() {
    let scene = Scene::new(vec![
        Surface::new(
            "parallelogram",
            quad(DVec3::ZERO, DVec3::X, DVec3::new(0.3, 0.0, 0.8)),
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
        Surface::new(
            "triangle",
            vec![
                DVec3::Y,
                DVec3::new(1.0, 1.0, 0.0),
                DVec3::new(0.2, 1.0, 0.7),
            ],
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
        Surface::new(
            "trapezoid",
            vec![
                DVec3::new(0.0, 2.0, 0.0),
                DVec3::new(1.0, 2.0, 0.0),
                DVec3::new(0.7, 2.0, 0.5),
                DVec3::new(0.2, 2.0, 0.5),
            ],
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
    ]);
    let settings = SubdivisionSettings {
        patch_size: Some(10.0),
        elements_per_patch_edge: 1,
        ..SubdivisionSettings::default()
    };
    let d = Discretization::uniform(&scene, &settings).unwrap();
    for e in &d.elements {
        let bound = angle_bound_of(e);
        let mut generation = vec![*e];
        for depth in 1..=4u8 {
            generation = generation.iter().flat_map(split_element).collect();
            let area: f64 = generation.iter().map(|c| c.area).sum();
            assert!((area - e.area).abs() < 1e-12 * e.area.max(1.0));
            for c in &generation {
                assert_eq!(c.level, depth);
                assert_eq!((c.surface, c.patch), (e.surface, e.patch));
                assert!(
                    c.normal.dot(e.normal) > 1.0 - 1e-12,
                    "children keep the plane"
                );
                assert!(min_angle(c.vertices()) >= bound - 1e-9, "no sliver");
            }
        }
    }
}

/// A floor (y = 0, up) under a light, and a closed block standing on it at `offset` (1 puts
/// its sides on the floor's patch grid).
fn open_box_with_block(offset: f64) -> Scene {
    let grey = DVec3::splat(0.5);
    let floor = Surface::new(
        "floor",
        quad(DVec3::ZERO, DVec3::Z * 4.0, DVec3::X * 4.0),
        grey,
        DVec3::ZERO,
    );
    let light = Surface::new(
        "light",
        quad(DVec3::new(1.5, 3.0, 1.5), DVec3::X, DVec3::Z),
        DVec3::ZERO,
        DVec3::splat(10.0),
    );
    let lo = DVec3::new(offset, 0.0, offset);
    let hi = lo + DVec3::ONE;
    let faces = [
        ("block bottom", quad(lo, DVec3::X, DVec3::Z)),
        (
            "block top",
            quad(DVec3::new(lo.x, hi.y, lo.z), DVec3::Z, DVec3::X),
        ),
        ("block -x", quad(lo, DVec3::Z, DVec3::Y)),
        (
            "block +x",
            quad(DVec3::new(hi.x, 0.0, lo.z), DVec3::Y, DVec3::Z),
        ),
        ("block -z", quad(lo, DVec3::Y, DVec3::X)),
        (
            "block +z",
            quad(DVec3::new(lo.x, 0.0, hi.z), DVec3::X, DVec3::Y),
        ),
    ];
    let mut surfaces = vec![floor, light];
    surfaces.extend(
        faces
            .into_iter()
            .map(|(n, v)| Surface::new(n, v, grey, DVec3::ZERO)),
    );
    Scene::new(surfaces)
}

fn coarse(scene: &Scene) -> Discretization {
    // Not cut at contacts: these tests need elements that straddle the block's outline.
    let settings = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 1,
        cut_at_contacts: false,
        ..SubdivisionSettings::default()
    };
    Discretization::uniform(scene, &settings).unwrap()
}

fn mesh<'a>(scene: &Scene, geometry: &'a ReceiverSet, occluder_only: &[bool]) -> AdaptiveMesh<'a> {
    AdaptiveMesh::new(
        scene,
        coarse(scene),
        occluder_only,
        &[],
        geometry,
        RefinementSettings::default(),
    )
}

#[test]
fn sealed_and_unseen_faces_are_skipped_and_occluders_stay_coarse() {
    let scene = open_box_with_block(1.0);
    let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
    let mut occluder_only = vec![false; scene.surfaces.len()];
    occluder_only[3] = true; // the block's top
    let aligned = mesh(&scene, &geometry, &occluder_only);
    // The floor under the block (4 of its 64 patches) and the block's bottom (4) are sealed.
    assert_eq!(aligned.skipped.sealed_elements, 8);
    // Only the block's bottom faces nothing (it looks down under the floor); flip the light
    // to face the sky and it faces nothing too.
    assert_eq!(aligned.skipped.unseen_surfaces, 1);
    assert_eq!(aligned.skipped.occluder_only_surfaces, 1);
    assert!(
        aligned
            .frozen
            .iter()
            .zip(&aligned.discretization.elements)
            .all(|(f, e)| *f || e.surface != 3)
    );
    // On the grid, no element straddles the block's outline: no contact to split.
    assert_eq!(aligned.mark_contacts().marked.len(), 0);
    let mut flipped = scene.clone();
    flipped.surfaces[1].vertices.reverse();
    let flipped_geometry = ReceiverSet::from_elements(&coarse(&flipped).elements);
    assert_eq!(
        mesh(&flipped, &flipped_geometry, &occluder_only)
            .skipped
            .unseen_surfaces,
        2
    );

    // Off the grid, the floor elements the outline crosses are marked, and only they.
    let scene = open_box_with_block(1.1);
    let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
    let shifted = mesh(&scene, &geometry, &occluder_only);
    // One floor patch lies wholly under the block, plus the block's bottom.
    assert_eq!(shifted.skipped.sealed_elements, 5);
    let marks = shifted.mark_contacts();
    let straddling: Vec<u32> = (0..shifted.element_count() as u32)
        .filter(|&j| {
            let e = &shifted.discretization.elements[j as usize];
            let crosses = |x: f64| {
                (1.1..2.1).contains(&x) || (x - 1.1).abs() < 0.25 || (x - 2.1).abs() < 0.25
            };
            let on_line = |x: f64| (x - 1.1).abs() < 0.25 || (x - 2.1).abs() < 0.25;
            let c = e.centroid;
            e.surface == 0 && crosses(c.x) && crosses(c.z) && (on_line(c.x) || on_line(c.z))
        })
        .collect();
    let mut marked: Vec<u32> = marks.marked.iter().map(|m| m.0).collect();
    marked.sort_unstable();
    assert_eq!(marked, straddling);
    assert_eq!(marked.len(), 8);
}

#[test]
fn splitting_respects_the_budget_and_the_minimum_size_and_is_deterministic() {
    let scene = open_box_with_block(1.1);
    let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
    let run = |max_elements: usize, min_element_size: f64| {
        let settings = RefinementSettings {
            mode: SubdivisionMode::Adaptive,
            max_elements,
            min_element_size,
            ..RefinementSettings::default()
        };
        let mut mesh = AdaptiveMesh::new(&scene, coarse(&scene), &[], &[], &geometry, settings);
        for _ in 0..6 {
            let marks = mesh.mark_contacts();
            mesh.split(&marks, usize::MAX);
        }
        mesh
    };
    let initial = coarse(&scene).elements.len();
    let budget = initial + 60;
    let a = run(budget, 0.0);
    assert!(a.element_count() <= budget && a.element_count() > initial);
    let b = run(budget, 0.0);
    assert_eq!(a.discretization.elements, b.discretization.elements);
    // Children never cover less than min_element_size².
    let c = run(100_000, 0.1);
    assert!(
        c.discretization
            .elements
            .iter()
            .all(|e| e.area >= 0.01 - 1e-12)
    );
    assert!(c.element_count() > initial);
    // Patches keep contiguous element ranges covering their area.
    for patch in &c.discretization.patches {
        let range =
            patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
        let area: f64 = c.discretization.elements[range]
            .iter()
            .map(|e| e.area)
            .sum();
        assert!((area - patch.area).abs() < 1e-9);
    }
}

#[test]
fn an_element_without_neighbours_to_fit_is_scored_by_the_light_across_it() {
    // The block's faces are one element each (no smooth neighbours), the floor's 16 have
    // three or more; the floor is the only bright patch and the field is flat everywhere,
    // so no neighbour can show a departure: only the faces whose corners see the floor
    // differently (its sides: the bottom sees half of it, the top far less) are marked.
    let scene = open_box_with_block(1.1);
    let settings = SubdivisionSettings {
        patch_size: Some(1.0),
        elements_per_patch_edge: 1,
        ..SubdivisionSettings::default()
    };
    let marks_at = |per_edge: usize| {
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                elements_per_patch_edge: per_edge,
                ..settings
            },
        )
        .unwrap();
        let geometry = ReceiverSet::from_elements(&d.elements);
        let refinement = RefinementSettings {
            mode: SubdivisionMode::Adaptive,
            contact_weight: 0.0,
            visibility_sources: 64,
            ..RefinementSettings::default()
        };
        let mesh = AdaptiveMesh::new(&scene, d.clone(), &[], &[], &geometry, refinement);
        let field = vec![DVec3::ONE; d.elements.len()];
        let radiosity: Vec<DVec3> = d
            .elements
            .iter()
            .map(|e| {
                if e.surface == 0 {
                    DVec3::ONE
                } else {
                    DVec3::ZERO
                }
            })
            .collect();
        let marks = mesh.mark(&scene, &field, &radiosity, None);
        marks
            .marked
            .iter()
            .map(|&(j, _, reason)| (d.elements[j as usize].surface, reason))
            .collect::<Vec<_>>()
    };
    let one = marks_at(1);
    let mut sides: Vec<u32> = one
        .iter()
        .filter(|(_, reason)| *reason == Reason::Gradient)
        .map(|(s, _)| *s)
        .collect();
    sides.sort_unstable();
    assert_eq!(
        sides,
        vec![4, 5, 6, 7],
        "the block's four sides, nothing else"
    );
    // Two elements per patch edge: every element has three neighbours or more, the field is
    // flat, and nothing departs from it.
    let two = marks_at(2);
    assert!(two.iter().all(|(_, reason)| *reason != Reason::Gradient));
}

#[test]
fn a_single_element_patch_splits_with_its_element_as_often_as_allowed() {
    let scene = open_box_with_block(1.1);
    let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
    let settings = RefinementSettings {
        mode: SubdivisionMode::Adaptive,
        patch_splits: 1,
        ..RefinementSettings::default()
    };
    let mut mesh = AdaptiveMesh::new(&scene, coarse(&scene), &[], &[], &geometry, settings);
    let (patches, elements) = (
        mesh.discretization.patches.len(),
        mesh.discretization.elements.len(),
    );
    assert_eq!(patches, elements, "one element per patch");
    let first = (0..elements as u32)
        .find(|&j| !mesh.frozen[j as usize])
        .expect("an open element");
    let mark = |j: u32| Marks {
        marked: vec![(j, 1.0, Reason::Gradient)],
    };
    assert_eq!(mesh.split(&mark(first), usize::MAX), 1);
    let d = &mesh.discretization;
    // Its four children are four patches, each its own single element.
    assert_eq!(
        (d.patches.len(), d.elements.len()),
        (patches + 3, elements + 3)
    );
    for (p, patch) in d.patches.iter().enumerate() {
        assert_eq!(patch.element_count, 1);
        let e = &d.elements[patch.first_element as usize];
        assert_eq!(e.patch as usize, p);
        assert_eq!(e.vertices(), patch.vertices.as_slice());
        assert!((e.area - patch.area).abs() < 1e-12);
    }
    // A child is at the limit: it splits as an element, its patch stays whole.
    let child = d.elements.iter().position(|e| e.level == 1).unwrap() as u32;
    assert_eq!(mesh.split(&mark(child), usize::MAX), 1);
    let d = &mesh.discretization;
    assert_eq!(
        (d.patches.len(), d.elements.len()),
        (patches + 3, elements + 6)
    );
    let split = &d.patches[d.elements[child as usize].patch as usize];
    assert_eq!(split.element_count, 4);
    for (j, e) in d.elements.iter().enumerate() {
        let patch = &d.patches[e.patch as usize];
        assert!(
            (patch.first_element..patch.first_element + patch.element_count).contains(&(j as u32))
        );
    }
}
