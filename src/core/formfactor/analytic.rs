//! Exact unoccluded form factors: Lambert's point-to-polygon formula, and its average over a
//! shooting polygon for area-to-area values.
//!
//! F(dA → A_j) = (1/2π) |Σ_k γ_k n·(r_k × r_{k+1}) / |r_k × r_{k+1}||  (Lambert; Baum et al. 1989),
//! with A_j first clipped to the upper half-space of dA so a receiver straddling the horizon counts
//! only the part above it. It ignores occlusion: use it where nothing lies between the two.

use glam::DVec3;

pub use crate::core::geometry::point_to_polygon_form_factor;
use crate::core::geometry::{Placement, newell, stratified_points};

/// Area-averaged F(from → to) = (1/A_from) ∫_from F(dA → to) dA by the midpoint rule on `points`
/// equal-area strata (error O(1/points) for smooth integrands).
pub fn area_to_polygon_form_factor(from: &[DVec3], to: &[DVec3], points: usize) -> f64 {
    let normal = newell(from).normalize();
    stratified_points(from, points, Placement::Centroid)
        .iter()
        .map(|p| p.weight * point_to_polygon_form_factor(p.position, normal, to))
        .sum()
}
