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

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Projector, ReceiverSet, Shooter, ShotLoss, mix_seed};
use crate::geometry::{
    Placement, WeightedPoint, centroid, newell, point_to_polygon_form_factor, stratified_points,
};

/// How a shooting polygon is sampled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AreaSampling {
    /// Stratified shooting points (each one a projector shot).
    pub points: usize,
    /// Lambert quadrature points for the near-field correction; 0 turns it off.
    pub near_field_points: usize,
}

impl Default for AreaSampling {
    fn default() -> Self {
        Self {
            points: 4,
            near_field_points: 64,
        }
    }
}

/// F(from → every receiver id), averaged over the shooting points of `sampling` placed by
/// `placement` — weighted by `density` (the shooter's unshot radiosity at a point, any scale;
/// zero where the shooter cannot shoot from, see `shooting_samples`) when given, uniformly by
/// area when `None` — with the losses averaged the same way.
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
) -> (Vec<f64>, ShotLoss) {
    let normal = newell(from).normalize();
    let samples = shooting_samples(from, sampling, placement, density);
    let per_point: Vec<(Vec<f64>, ShotLoss)> = samples
        .par_iter()
        .enumerate()
        .map(|(k, p)| {
            let shooter = Shooter {
                origin: p.position,
                normal,
                surface: from_surface,
                seed: mix_seed(seed, k as u64),
            };
            let mut form_factors = vec![0.0; receivers.id_count()];
            let loss = projector.shoot(&shooter, receivers, &mut form_factors);
            (form_factors, loss)
        })
        .collect();
    let mut total = vec![0.0; receivers.id_count()];
    let mut loss = ShotLoss::default();
    for ((form_factors, shot_loss), p) in per_point.iter().zip(&samples) {
        for (t, f) in total.iter_mut().zip(form_factors) {
            *t += p.weight * f;
        }
        loss.escaped += p.weight * shot_loss.escaped;
        loss.back_face += p.weight * shot_loss.back_face;
    }
    if sampling.near_field_points > sampling.points {
        correct_near_field(
            from,
            from_surface,
            normal,
            receivers,
            &samples,
            sampling.near_field_points,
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
    if let Some(chosen) = weighted(&strata, density) {
        return chosen;
    }
    let grid = stratified_points(
        from,
        sampling.near_field_points.max(OPEN_SEARCH_POINTS),
        Placement::Centroid,
    );
    let Some(open) = weighted(&grid, density) else {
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
/// quadrature of (1/Φ) ∫ B(x) F(dA_x → A_j) dA_x for a shooter whose radiosity B varies. The
/// points where the density vanishes are left out (they carry nothing); `None` where it
/// vanishes at every point.
fn weighted(
    points: &[WeightedPoint],
    density: &(dyn Fn(DVec3) -> f64 + Sync),
) -> Option<Vec<WeightedPoint>> {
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
    Some(dense)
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
    density: Option<&(dyn Fn(DVec3) -> f64 + Sync)>,
    total: &mut [f64],
    loss: &mut ShotLoss,
) {
    let centre = centroid(from);
    let diameter = 2.0
        * from
            .iter()
            .map(|v| (*v - centre).length())
            .fold(0.0, f64::max);
    // Area weights where there is no density or it vanishes everywhere.
    let grid = stratified_points(from, fine_points, Placement::Centroid);
    let fine = density
        .and_then(|density| weighted(&grid, density))
        .unwrap_or(grid);
    let lambert = |points: &[WeightedPoint], vertices: &[DVec3]| -> f64 {
        points
            .iter()
            .map(|p| p.weight * point_to_polygon_form_factor(p.position, normal, vertices))
            .sum()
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
        .map(|r| {
            (
                r.id,
                lambert(&fine, r.vertices()),
                lambert(shot_points, r.vertices()),
            )
        })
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
        let estimate = total[id as usize];
        let visible = if coarse > 0.0 {
            (estimate / coarse).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let corrected = (estimate + visible * (fine - coarse)).max(0.0);
        added += corrected - estimate;
        total[id as usize] = corrected;
    }
    // Keep the books exact: what the correction adds comes out of what escaped; should that not
    // suffice (a closed scene), scale the form factors so that everything still sums to one.
    loss.escaped -= added;
    if loss.escaped < 0.0 {
        let received: f64 = total.iter().sum();
        let scale = (1.0 - loss.back_face).max(0.0) / received;
        total.iter_mut().for_each(|f| *f *= scale);
        loss.escaped = 0.0;
    }
}

/// Distance from `p` to a convex planar polygon (to its plane inside it, else to its nearest edge).
fn distance_to_polygon(p: DVec3, vertices: &[DVec3], normal: DVec3) -> f64 {
    let n = vertices.len();
    let projected = p - normal * normal.dot(p - vertices[0]);
    let inside = (0..n).all(|k| {
        (vertices[(k + 1) % n] - vertices[k])
            .cross(projected - vertices[k])
            .dot(normal)
            >= 0.0
    });
    if inside {
        return normal.dot(p - vertices[0]).abs();
    }
    (0..n)
        .map(|k| {
            let (a, b) = (vertices[k], vertices[(k + 1) % n]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            (p - (a + (b - a) * t)).length()
        })
        .fold(f64::INFINITY, f64::min)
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
