//! Area-to-area form factors from point form factors.
//!
//! F(A_i → A_j) = (1/A_i) ∫_{A_i} F(dA_i → A_j) dA_i, estimated by the midpoint rule on stratified
//! equal-area strata of A_i, each point shot with its own seed (so its own dome rotation). Shooting
//! from the centre alone is the classic shortcut and is badly biased near the receiver: for unit
//! squares at distance 1 the centre sees F = 0.2395 against the true 0.1998 (+20%).
//!
//! Near-field correction: the midpoint rule's error grows as a receiver nears the shooter — at a
//! contact (a wall meeting the floor) F(dA_i → A_j) has a logarithmic ridge along the shared edge
//! that a few points cannot resolve — while far receivers need few points. So a shot uses few
//! points for everything (visibility and the far field), and for each receiver closer than two
//! shooter diameters (a diameter: twice the largest distance from the shooter's centroid to a
//! vertex) adds the quadrature error of those points, measured with Lambert's exact unoccluded
//! formula (a control variate):
//!   F_ij ≈ F̂_ij + V_ij (L_ij(fine) − L_ij(shot points)),   V_ij = F̂_ij / L_ij(shot points) ∈ [0, 1],
//! where F̂ is the projector's estimate at the shot points, L the area average of Lambert's
//! point-to-polygon value over a point set, and V the visible fraction seen at the shot points
//! (so an occluded contact is not lit through its occluder).
//!
//! Receivers smaller than one of the fine points' strata, within a stratum's side of the
//! shooter (a contact: an element at a wall's foot), draw their light from a part of the shooter
//! no fine point samples, and the correction misses most of it (the estimate is −82% for a 1 cm
//! strip on a floor's edge with 64 points). With `reciprocal_near_field` their L(fine) gets the
//! strata's geometric error removed by reciprocity, F_ij = (A_j / A_i) F_ji, from points on the
//! receiver (`correct_near_field`).

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Projector, Receiver, ReceiverSet, Shooter, ShotLoss, SparseFormFactors, mix_seed};
use crate::core::geometry::{
    Placement, WeightedPoint, centroid, newell, point_to_polygon_form_factor, stratified_points,
};

/// How a shooting polygon is sampled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AreaSampling {
    /// Stratified shooting points (each one a projector shot).
    pub points: usize,
    /// Lambert quadrature points for the near-field correction; 0 turns it off.
    pub near_field_points: usize,
    /// Near receivers smaller than one of those points' strata get the strata's error removed
    /// from the correction's fine value by reciprocity, from points on the receiver (the module
    /// docs); off by default.
    #[serde(default)]
    pub reciprocal_near_field: bool,
}

impl Default for AreaSampling {
    fn default() -> Self {
        Self {
            points: 4,
            near_field_points: 64,
            reciprocal_near_field: false,
        }
    }
}

/// F(from → each receiver id it reaches; 0 for the rest), averaged over the shooting points of
/// `sampling` placed by `placement` — weighted by `density` (the shooter's unshot radiosity at a
/// point, any scale; zero where the shooter cannot shoot from, see `shooting_samples`) when
/// given, uniformly by area when `None` — with the losses averaged the same way.
/// Deterministic for a given `seed`, whatever the thread count.
#[allow(clippy::too_many_arguments)]
pub fn area_form_factors(
    projector: &dyn Projector,
    from: &[DVec3],
    from_surface: Option<u32>,
    receivers: &ReceiverSet,
    sampling: &AreaSampling,
    placement: Placement,
    density: Option<&(dyn Fn(DVec3) -> f64 + Sync)>,
    seed: u64,
) -> (SparseFormFactors, ShotLoss) {
    let normal = newell(from).normalize();
    let samples = shooting_samples(from, sampling, placement, density);
    let per_point: Vec<(SparseFormFactors, ShotLoss)> = samples
        .par_iter()
        .enumerate()
        .map(|(k, p)| {
            let shooter = Shooter {
                origin: p.position,
                normal,
                surface: from_surface,
                seed: mix_seed(seed, k as u64),
            };
            let mut hits = Vec::new();
            let loss = projector.shoot_hits(&shooter, receivers, &mut hits);
            (SparseFormFactors::from_hits(hits), loss)
        })
        .collect();
    let mut loss = ShotLoss::default();
    for ((_, shot_loss), p) in per_point.iter().zip(&samples) {
        loss.escaped += p.weight * shot_loss.escaped;
        loss.back_face += p.weight * shot_loss.back_face;
    }
    let weighted: Vec<(f64, SparseFormFactors)> = per_point
        .into_iter()
        .zip(&samples)
        .map(|((form_factors, _), p)| (p.weight, form_factors))
        .collect();
    let mut total = SparseFormFactors::weighted_sum(&weighted);
    if sampling.near_field_points > sampling.points {
        correct_near_field(
            from,
            from_surface,
            normal,
            receivers,
            &samples,
            sampling.near_field_points,
            sampling.reciprocal_near_field,
            density,
            &mut total,
            &mut loss,
        );
    }
    (total, loss)
}

/// The shooting points with their weights: the strata of `sampling.points` weighted by
/// `density` (points where it vanishes are dropped: they would shoot nothing). Should it vanish
/// at all of them — a patch whose strata centres lie where it is sealed off (under a light panel,
/// inside a bottomless box) while it still holds power on its open part — the points come from
/// the open part instead: the near-field quadrature's points where the density does not vanish,
/// in `sampling.points` runs of consecutive strata, each shot from its densest point with the
/// run's weight. Shooting from a sealed point would send the patch's whole power into the backs
/// of the surfaces that seal it.
fn shooting_samples(
    from: &[DVec3],
    sampling: &AreaSampling,
    placement: Placement,
    density: Option<&(dyn Fn(DVec3) -> f64 + Sync)>,
) -> Vec<WeightedPoint> {
    let strata = stratified_points(from, sampling.points, placement);
    let Some(density) = density else {
        return strata;
    };
    if let Some((chosen, _)) = weighted(&strata, density) {
        return chosen;
    }
    let grid = stratified_points(
        from,
        sampling.near_field_points.max(OPEN_SEARCH_POINTS),
        Placement::Centroid,
    );
    let Some((open, _)) = weighted(&grid, density) else {
        return strata;
    };
    let runs = sampling.points.clamp(1, open.len());
    (0..runs)
        .map(|r| {
            let run = &open[r * open.len() / runs..(r + 1) * open.len() / runs];
            let densest = run
                .iter()
                .copied()
                .reduce(|best, p| if p.weight > best.weight { p } else { best })
                .expect("a run holds at least one point");
            WeightedPoint {
                position: densest.position,
                weight: run.iter().map(|p| p.weight).sum(),
            }
        })
        .collect()
}

/// The least number of points searched for a patch's open part (see [`shooting_samples`]).
const OPEN_SEARCH_POINTS: usize = 64;

/// Strata weights times a power density over the shooter, renormalized to sum to one: the
/// quadrature of (1/Φ) ∫ B(x) F(dA_x → A_j) dA_x for a shooter whose radiosity B varies; with
/// them the density's mean ρ̄ = Σ w_k ρ(x_k) they were divided by. The points where the density
/// vanishes are left out (they carry nothing); `None` where it vanishes at every point.
fn weighted(
    points: &[WeightedPoint],
    density: &(dyn Fn(DVec3) -> f64 + Sync),
) -> Option<(Vec<WeightedPoint>, f64)> {
    let mut dense: Vec<WeightedPoint> = points
        .iter()
        .map(|p| WeightedPoint {
            weight: p.weight * density(p.position),
            ..*p
        })
        .filter(|p| p.weight > 0.0 && p.weight.is_finite())
        .collect();
    let sum: f64 = dense.iter().map(|p| p.weight).sum();
    if !(sum > 0.0 && sum.is_finite()) {
        return None;
    }
    for p in &mut dense {
        p.weight /= sum;
    }
    Some((dense, sum))
}

/// The control-variate correction of the module docs, for receivers within two shooter diameters.
#[allow(clippy::too_many_arguments)]
fn correct_near_field(
    from: &[DVec3],
    from_surface: Option<u32>,
    normal: DVec3,
    receivers: &ReceiverSet,
    shot_points: &[WeightedPoint],
    fine_points: usize,
    reciprocal: bool,
    density: Option<&(dyn Fn(DVec3) -> f64 + Sync)>,
    total: &mut SparseFormFactors,
    loss: &mut ShotLoss,
) {
    let centre = centroid(from);
    let diameter = 2.0
        * from
            .iter()
            .map(|v| (*v - centre).length())
            .fold(0.0, f64::max);
    // Area weights where there is no density or it vanishes everywhere; with them, the
    // density's mean ρ̄ over the grid.
    let grid = stratified_points(from, fine_points, Placement::Centroid);
    let density_weighted = density.and_then(|density| weighted(&grid, density));
    let mean_density = density_weighted.as_ref().map(|(_, mean)| *mean);
    let fine: &[WeightedPoint] = density_weighted
        .as_ref()
        .map_or(&grid, |(points, _)| points);
    let lambert = |points: &[WeightedPoint], vertices: &[DVec3]| -> f64 {
        points
            .iter()
            .map(|p| p.weight * point_to_polygon_form_factor(p.position, normal, vertices))
            .sum()
    };
    // A stratum of the grid: its area and side.
    let shooter_area = 0.5 * newell(from).length();
    let stratum_area = shooter_area / fine_points as f64;
    let stratum_side = stratum_area.sqrt();
    // Reciprocity, F_ij = (A_j / A_i) F_ji, as a control variate on the strata's geometric
    // error, the shooter's density taken as constant where that error lies:
    //   L_ij(fine) = L_ij(strata, ρ) + (ρ(x*) / ρ̄) [(A_j / A_i) Σ_m w_m F_L(dA_{y_m} → A_i) − L_ij(strata)],
    // L_ij(strata, ρ) and L_ij(strata) the strata's density-weighted and area-weighted values,
    // y_m stratified points of j, F_L Lambert's exact point-to-polygon value (unoccluded), and x*
    // the point of i in front of j's centroid at its height above i (clamped to i), where the
    // kernel cosθ_i cosθ_j / (π r²) peaks for a receiver standing on the shooter. The strata's
    // value alone where j is larger than a stratum or farther than a stratum's side from i:
    // there they resolve it.
    let fine_value = |r: &Receiver| -> f64 {
        let vertices = r.vertices();
        let strata = lambert(fine, vertices);
        let receiver_area = 0.5 * newell(vertices).length();
        let receiver_centre = centroid(vertices);
        if !reciprocal
            || receiver_area > stratum_area
            || distance_to_polygon(receiver_centre, from, normal) > stratum_side
        {
            return strata;
        }
        let height = normal.dot(receiver_centre - from[0]).max(0.0);
        let footprint = closest_point_of_polygon(receiver_centre + r.normal * height, from, normal);
        // Without a density the strata's value is already the area-weighted one.
        let (share, area_weighted) = match (density, mean_density) {
            (Some(density), Some(mean)) => {
                (density(footprint).max(0.0) / mean, lambert(&grid, vertices))
            }
            _ => (1.0, strata),
        };
        let seen: f64 = stratified_points(vertices, RECIPROCAL_POINTS, Placement::Centroid)
            .iter()
            .map(|p| p.weight * point_to_polygon_form_factor(p.position, r.normal, from))
            .sum();
        let geometric_error = receiver_area / shooter_area * seen - area_weighted;
        (strata + share * geometric_error).max(0.0)
    };
    // Per receiver id: Σ L(fine) and Σ L(shot points) over its pieces near the shooter.
    let list = receivers.receivers();
    let near: Vec<(u32, f64, f64)> = receivers
        .near(centre, 2.0 * diameter)
        .par_iter()
        .map(|&index| &list[index])
        .filter(|r| {
            // Exact prunings first: a receiver whose front no shooter point sees, or that lies
            // wholly below the shooter's plane, has F = 0 from every point, and so no error.
            Some(r.surface) != from_surface
                && from.iter().any(|v| r.height_of(*v) > 0.0)
                && r.vertices().iter().any(|v| normal.dot(*v - centre) > 0.0)
                && distance_to_polygon(centre, r.vertices(), r.normal) < 2.0 * diameter
        })
        .map(|r| (r.id, fine_value(r), lambert(shot_points, r.vertices())))
        .collect();
    let mut by_id: Vec<(u32, f64, f64)> = Vec::with_capacity(near.len());
    for (id, fine, coarse) in near {
        match by_id.last_mut() {
            Some(last) if last.0 == id => {
                last.1 += fine;
                last.2 += coarse;
            }
            _ => by_id.push((id, fine, coarse)),
        }
    }
    let mut added = 0.0;
    for (id, fine, coarse) in by_id {
        let estimate = total.get(id);
        let visible = if coarse > 0.0 {
            (estimate / coarse).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let corrected = (estimate + visible * (fine - coarse)).max(0.0);
        added += corrected - estimate;
        total.set(id, corrected);
    }
    // Keep the books exact: what the correction adds comes out of what escaped; should that not
    // suffice (a closed scene), scale the form factors so that everything still sums to one.
    loss.escaped -= added;
    if loss.escaped < 0.0 {
        let received = total.sum();
        let scale = (1.0 - loss.back_face).max(0.0) / received;
        total.scale(scale);
        loss.escaped = 0.0;
    }
}

/// Points on a near receiver for the reciprocal value of [`correct_near_field`].
const RECIPROCAL_POINTS: usize = 16;

/// The point of a convex planar polygon nearest to `p`'s projection on its plane: the projection
/// itself inside it, else the nearest point of its nearest edge.
fn closest_point_of_polygon(p: DVec3, vertices: &[DVec3], normal: DVec3) -> DVec3 {
    let n = vertices.len();
    let projected = p - normal * normal.dot(p - vertices[0]);
    let inside = (0..n).all(|k| {
        (vertices[(k + 1) % n] - vertices[k])
            .cross(projected - vertices[k])
            .dot(normal)
            >= 0.0
    });
    if inside {
        return projected;
    }
    (0..n)
        .map(|k| {
            let (a, b) = (vertices[k], vertices[(k + 1) % n]);
            let t = ((projected - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            a + (b - a) * t
        })
        .min_by(|x, y| {
            (*x - projected)
                .length()
                .total_cmp(&(*y - projected).length())
        })
        .unwrap_or(projected)
}

/// Distance from `p` to a convex planar polygon (to its plane inside it, else to its nearest edge).
fn distance_to_polygon(p: DVec3, vertices: &[DVec3], normal: DVec3) -> f64 {
    // |p − q|² = h² + |p' − q|² for p' the projection and q in the plane: the nearest point of
    // the polygon to p is the nearest to p'.
    (p - closest_point_of_polygon(p, vertices, normal)).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_square() -> Vec<DVec3> {
        vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]
    }

    #[test]
    fn points_where_the_density_vanishes_shoot_nothing() {
        // Power only on the right half: the two left strata centres drop out, the right two
        // share all the weight.
        let density = |x: DVec3| if x.x > 0.5 { 1.0 } else { 0.0 };
        let sampling = AreaSampling {
            points: 4,
            near_field_points: 64,
            reciprocal_near_field: false,
        };
        let points = shooting_samples(
            &unit_square(),
            &sampling,
            Placement::Centroid,
            Some(&density),
        );
        assert_eq!(points.len(), 2);
        assert!(points.iter().all(|p| p.position.x > 0.5));
        let total: f64 = points.iter().map(|p| p.weight).sum();
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_shooter_whose_strata_centres_are_all_sealed_shoots_from_its_open_part() {
        // Open only on a strip x > 0.8 that no centre of the 2 × 2 strata (x = 0.25, 0.75)
        // reaches, brighter at its top: the points come from the strip, in `points` runs, each
        // at its run's densest point, the weights its runs' shares of the strip's power.
        let density = |x: DVec3| if x.x > 0.8 { 1.0 + x.y } else { 0.0 };
        for points in [1, 4] {
            let sampling = AreaSampling {
                points,
                near_field_points: 64,
                reciprocal_near_field: false,
            };
            let chosen = shooting_samples(
                &unit_square(),
                &sampling,
                Placement::Centroid,
                Some(&density),
            );
            assert_eq!(chosen.len(), points);
            assert!(chosen.iter().all(|p| p.position.x > 0.8), "{chosen:?}");
            let total: f64 = chosen.iter().map(|p| p.weight).sum();
            assert!((total - 1.0).abs() < 1e-12);
        }
        // Nowhere open: the strata, by area, as without a density.
        let closed = |_: DVec3| 0.0;
        let sampling = AreaSampling::default();
        let chosen = shooting_samples(
            &unit_square(),
            &sampling,
            Placement::Centroid,
            Some(&closed),
        );
        assert_eq!(
            chosen,
            stratified_points(&unit_square(), sampling.points, Placement::Centroid)
        );
    }
}
