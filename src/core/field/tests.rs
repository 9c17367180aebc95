//! Tests of the element field: linear light reproduced, continuity, conserved means.

use super::*;
use crate::core::patches::{Discretization, SubdivisionSettings};
use crate::core::refine::split_element;
use crate::core::scene::{Scene, Surface};

fn quad(a: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
    vec![a, a + u, a + u + v, a + v]
}

/// A unit wall in z = 0, one patch cut `per_edge` × `per_edge`.
fn unit_wall(per_edge: usize) -> Discretization {
    let scene = Scene::new(vec![Surface::new(
        "wall",
        quad(DVec3::ZERO, DVec3::X, DVec3::Y),
        DVec3::splat(0.5),
        DVec3::ZERO,
    )]);
    let settings = SubdivisionSettings {
        patch_size: Some(1.0),
        elements_per_patch_edge: per_edge,
        ..SubdivisionSettings::default()
    };
    Discretization::uniform(&scene, &settings).unwrap()
}

/// Deterministic, uneven values: a field with steps everywhere.
fn values(n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|j| DVec3::splat(((j * 7919) % 13) as f64 + 1.0))
        .collect()
}

#[test]
fn the_field_reproduces_linear_light_on_a_graded_mesh_out_to_its_outline() {
    // A unit wall cut 4 × 4, an element on its outline split twice over (T-junctions, elements of three
    // sizes), each element valued at a linear function's centroid value — its exact mean.
    // Carried along least-squares gradients, the nodes take the function's own values:
    // inside, at the T-junctions and on the outline, where a mean of the elements there
    // would stop half an element short.
    let light = |p: DVec3| DVec3::new(3.0 + 2.0 * p.x - p.y, 1.0 + p.y, 2.0 - 0.5 * p.x);
    let mut d = unit_wall(4);
    assert_eq!((d.patches.len(), d.elements.len()), (1, 16));
    let mut children = split_element(&d.elements[1]);
    let grandchildren = split_element(&children[2]);
    children.remove(2);
    children.extend(grandchildren);
    d.elements.splice(1..2, children);
    d.patches[0].element_count = d.elements.len() as u32;
    let per_element: Vec<DVec3> = d.elements.iter().map(|e| light(e.centroid)).collect();
    // The conserving rule's residuals are zero there: it keeps the gradient rule's field.
    for rule in [NodalRule::Gradient, NodalRule::Conserving] {
        let field = ElementField::new(&d, 1, &per_element, &[], rule);
        for i in 0..=40 {
            for j in 0..=40 {
                let p = DVec3::new(i as f64 / 40.0, j as f64 / 40.0, 0.0);
                let (value, truth) = (field.sample(0, p), light(p));
                assert!(
                    (value - truth).abs().max_element() < 1e-5,
                    "{rule:?} at {p}: {value} vs {truth}"
                );
            }
        }
    }
}

#[test]
fn a_ring_of_facets_round_a_tapered_mesh_keeps_its_rims_within_its_light() {
    // A flower pot's side (radius 0.12 → 0.16 m over 0.3 m, 64 facets), each facet one
    // element: the facets' centroids form a ring, each element's two smooth neighbours
    // stand 1.4 cm to either side and 0.09 mm across the ring's line (the taper). One facet
    // darker than the rest (1.0 against 1.2) is darker than both its neighbours. Fitted in
    // 2-D, that read as a slope up the facet, and its rims, 15 cm from the centroid, took
    // it a thousandfold (83 here; a room's pot came out 70× too bright). Fitted along the
    // ring, the field stays within the light's range, widened by what extrapolating the
    // dark facet's neighbours half a facet along the ring adds (a quarter of the step).
    let mut surfaces = Vec::new();
    crate::scenes::room::lathe(
        "pot",
        DVec3::ZERO,
        &[(0.12, 0.0), (0.16, 0.3)],
        64,
        DVec3::splat(0.5),
        &mut surfaces,
    );
    let scene = Scene::new(surfaces);
    let settings = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 1,
        ..SubdivisionSettings::default()
    };
    let d = Discretization::uniform(&scene, &settings).unwrap();
    assert_eq!(d.elements.len(), 64);
    let per_element: Vec<DVec3> = d
        .elements
        .iter()
        .map(|e| DVec3::splat(if e.surface == 0 { 1.0 } else { 1.2 }))
        .collect();
    for rule in [NodalRule::Gradient, NodalRule::Conserving] {
        let field = ElementField::new(&d, 64, &per_element, &[], rule);
        for e in &d.elements {
            for &p in e.vertices() {
                // A hair inside the facet, towards its centroid.
                let value = field.sample(e.surface as usize, p + (e.centroid - p) * 1e-3);
                assert!(
                    value.min_element() >= 1.0 - 0.05 && value.max_element() <= 1.2 + 0.05,
                    "{rule:?}, facet {} at {p}: {value}",
                    e.surface
                );
            }
        }
    }
}

#[test]
fn a_gradient_fit_on_one_line_follows_the_line_and_is_zero_across_it() {
    let normal = DVec3::Z;
    // Four neighbours on the x axis (a strip of elements), light rising 2 per unit along
    // it with some scatter; and the same four 1/1000 of their spacing off the axis, all
    // on one side (a tapered ring), both 0.1 brighter than a straight line would have them.
    let scatter = [0.01, -0.02, 0.015, -0.005];
    for off_axis in [0.0, 1e-3] {
        let offsets: Vec<(DVec3, DVec3)> = [-2.0, -1.0, 1.0, 2.0]
            .iter()
            .zip(scatter)
            .map(|(&x, e)| {
                (
                    DVec3::new(x, off_axis, 0.0),
                    DVec3::splat(2.0 * x + e + 10.0 * off_axis.signum() * 0.01),
                )
            })
            .collect();
        for fit in [GradientFit::Smoothed, GradientFit::Anchored] {
            let g = least_squares_gradient(normal, &offsets, fit);
            for channel in g {
                assert!(
                    (channel.x - 2.0).abs() < 0.05,
                    "{fit:?}, {off_axis}: {channel}"
                );
                assert_eq!(channel.y, 0.0, "{fit:?}, {off_axis}: {channel}");
                assert_eq!(channel.z, 0.0);
            }
        }
    }
    // Points spread in 2-D are fitted in 2-D: a plane's gradient, exactly.
    let plane = |x: f64, y: f64| DVec3::splat(2.0 * x - 3.0 * y);
    let offsets: Vec<(DVec3, DVec3)> = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.5), (0.5, -1.0)]
        .iter()
        .map(|&(x, y)| (DVec3::new(x, y, 0.0), plane(x, y)))
        .collect();
    for fit in [GradientFit::Smoothed, GradientFit::Anchored] {
        for channel in least_squares_gradient(normal, &offsets, fit) {
            assert!(
                (channel - DVec3::new(2.0, -3.0, 0.0)).length() < 1e-5,
                "{channel}"
            );
        }
    }
}

#[test]
fn the_conserving_rule_keeps_the_elements_means_across_a_penumbra() {
    // A unit wall cut 8 × 8 under a penumbra 0.25 wide (a ramp from dark to lit, two
    // elements wide, its ends inside elements), each element valued at the ramp's exact
    // mean over it: light that bends inside elements, as direct light carried by elements
    // does. The gradient rule's nodes follow the elements' gradients, which a bend
    // misleads; the conserving rule moves them until each element's interpolated mean is
    // its value again.
    let light = |x: f64| ((x - 0.40) / 0.25).clamp(0.0, 1.0);
    let d = unit_wall(8);
    // The mean of f over [a, b] by the midpoint rule on 4,096 strips (exact to ~1e-7).
    let mean_over = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
        (0..4096)
            .map(|k| f(a + (b - a) * (k as f64 + 0.5) / 4096.0))
            .sum::<f64>()
            / 4096.0
    };
    let span = |e: &crate::core::patches::Element| {
        let xs = e.vertices().iter().map(|v| v.x);
        (
            xs.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let per_element: Vec<DVec3> = d
        .elements
        .iter()
        .map(|e| {
            let (a, b) = span(e);
            DVec3::splat(mean_over(&light, a, b))
        })
        .collect();
    // Per rule: the largest |interpolated mean − value| over the elements (the mean of the
    // field over an element by the midpoint rule on 32 × 32 points).
    let worst = |rule: NodalRule| {
        let field = ElementField::new(&d, 1, &per_element, &[], rule);
        d.elements
            .iter()
            .zip(&per_element)
            .map(|(e, value)| {
                let (a, b) = span(e);
                let (lo, hi) = e
                    .vertices()
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |m, v| {
                        (m.0.min(v.y), m.1.max(v.y))
                    });
                let mut sum = 0.0;
                for i in 0..32 {
                    for j in 0..32 {
                        let x = a + (b - a) * (i as f64 + 0.5) / 32.0;
                        let y = lo + (hi - lo) * (j as f64 + 0.5) / 32.0;
                        sum += field.sample(0, DVec3::new(x, y, 0.0)).x;
                    }
                }
                (sum / 1024.0 - value.x).abs()
            })
            .fold(0.0f64, f64::max)
    };
    // Per rule: the field's RMS error against the light itself, along the wall's middle.
    let field_error = |rule: NodalRule| {
        let field = ElementField::new(&d, 1, &per_element, &[], rule);
        let sum: f64 = (0..400)
            .map(|i| {
                let x = (i as f64 + 0.5) / 400.0;
                (field.sample(0, DVec3::new(x, 0.5, 0.0)).x - light(x)).powi(2)
            })
            .sum();
        (sum / 400.0).sqrt()
    };
    let (gradient, conserving) = (worst(NodalRule::Gradient), worst(NodalRule::Conserving));
    let (gradient_rms, conserving_rms) = (
        field_error(NodalRule::Gradient),
        field_error(NodalRule::Conserving),
    );
    println!(
        "largest element-mean error: gradient {gradient:.4}, conserving {conserving:.4}; \
         field RMS error: gradient {gradient_rms:.4}, conserving {conserving_rms:.4}"
    );
    // Measured: 0.0441 → 0.0188 and 0.0260 → 0.0182.
    assert!(
        gradient > 0.03,
        "the bend misleads the gradients: {gradient}"
    );
    assert!(
        conserving < 0.5 * gradient,
        "element means: conserving {conserving} against gradient {gradient}"
    );
    assert!(
        conserving_rms < 0.8 * gradient_rms,
        "field: conserving {conserving_rms} against gradient {gradient_rms}"
    );
}

#[test]
fn the_field_is_continuous_across_refinement_t_junctions_and_smooth_creases() {
    // Two coplanar quads sharing the edge x = 1 (two surfaces, as two charts of a mesh
    // would be), and a third folded 20° down from the right one's far edge x = 2 (a crease
    // of a curved mesh).
    let grey = DVec3::splat(0.5);
    let fold = 20f64.to_radians();
    let scene = Scene::new(vec![
        Surface::new(
            "left",
            quad(DVec3::ZERO, DVec3::X, DVec3::Y),
            grey,
            DVec3::ZERO,
        ),
        Surface::new(
            "right",
            quad(DVec3::X, DVec3::X, DVec3::Y),
            grey,
            DVec3::ZERO,
        ),
        Surface::new(
            "folded",
            quad(
                DVec3::X * 2.0,
                DVec3::new(fold.cos(), 0.0, -fold.sin()),
                DVec3::Y,
            ),
            grey,
            DVec3::ZERO,
        ),
    ]);
    let settings = SubdivisionSettings {
        patch_size: Some(10.0),
        elements_per_patch_edge: 1,
        ..SubdivisionSettings::default()
    };
    let mut d = Discretization::uniform(&scene, &settings).unwrap();
    // Refine the left quad twice near the seam and once elsewhere: hanging nodes at 1/4,
    // 1/2 and 3/4 of the shared edge.
    let left = d.elements[0];
    let mut pieces = split_element(&left);
    let near_seam = pieces
        .iter()
        .position(|e| e.centroid.x > 0.5 && e.centroid.y > 0.5)
        .unwrap();
    let grand = split_element(&pieces[near_seam]);
    pieces.remove(near_seam);
    pieces.extend(grand);
    let count = pieces.len() as u32;
    d.elements.splice(0..1, pieces);
    d.patches[0].element_count = count;
    for p in &mut d.patches[1..] {
        p.first_element += count - 1;
    }
    let field = ElementField::new(&d, 3, &values(d.elements.len()), &[], NodalRule::Gradient);
    for k in 0..=64 {
        let y = k as f64 / 64.0;
        let seam = DVec3::new(1.0, y, 0.0);
        let (a, b) = (field.sample(0, seam), field.sample(1, seam));
        assert!(
            (a - b).abs().max_element() < 1e-9,
            "seam at y = {y}: {a} vs {b}"
        );
        let crease = DVec3::new(2.0, y, 0.0);
        let (b, c) = (field.sample(1, crease), field.sample(2, crease));
        assert!(
            (b - c).abs().max_element() < 1e-9,
            "crease at y = {y}: {b} vs {c}"
        );
    }
    // A sealed element gives its neighbours' nodes nothing: with the refined corner sealed,
    // the field along the seam is the right quad's own value where no open left element
    // meets it... and stays continuous.
    let mut sealed = vec![0.0; d.elements.len()];
    sealed[0] = 1.0;
    let field = ElementField::new(
        &d,
        3,
        &values(d.elements.len()),
        &sealed,
        NodalRule::Gradient,
    );
    for k in 0..=16 {
        let seam = DVec3::new(1.0, k as f64 / 16.0, 0.0);
        let (a, b) = (field.sample(0, seam), field.sample(1, seam));
        assert!((a - b).abs().max_element() < 1e-9);
    }
}

#[test]
fn a_t_junction_anywhere_along_an_edge_is_continuous() {
    // A unit square beside three strips a third as tall, in one plane: the strips' corners at
    // y = 1/3 and 2/3 lie inside the square's edge x = 1 (not at its midpoint), as where a
    // contact cut one patch and not its neighbour. Either side of that edge reads the same.
    let grey = DVec3::splat(0.5);
    let mut surfaces = vec![Surface::new(
        "square",
        quad(DVec3::ZERO, DVec3::X, DVec3::Y),
        grey,
        DVec3::ZERO,
    )];
    for k in 0..3 {
        surfaces.push(Surface::new(
            format!("strip {k}"),
            quad(
                DVec3::new(1.0, k as f64 / 3.0, 0.0),
                DVec3::X,
                DVec3::Y / 3.0,
            ),
            grey,
            DVec3::ZERO,
        ));
    }
    let scene = Scene::new(surfaces);
    let settings = SubdivisionSettings {
        patch_size: Some(1.0),
        elements_per_patch_edge: 1,
        ..SubdivisionSettings::default()
    };
    let d = Discretization::uniform(&scene, &settings).unwrap();
    assert_eq!(d.elements.len(), 4);
    let per_element = vec![
        DVec3::splat(1.0),
        DVec3::splat(4.0),
        DVec3::splat(2.0),
        DVec3::splat(7.0),
    ];
    for rule in [NodalRule::Mean, NodalRule::Gradient, NodalRule::Conserving] {
        let field = ElementField::new(&d, 4, &per_element, &[], rule);
        for j in 0..=60 {
            let y = j as f64 / 60.0;
            let strip = ((y * 3.0) as usize).min(2) + 1;
            let left = field.sample(0, DVec3::new(1.0 - 1e-12, y, 0.0));
            let right = field.sample(strip, DVec3::new(1.0 + 1e-12, y, 0.0));
            assert!(
                (left - right).abs().max_element() < 1e-9,
                "{rule:?} at y = {y}: {left} against {right}"
            );
        }
    }
}
