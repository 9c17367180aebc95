//! Area-to-area form factors from point form factors.
//!
//! F(A_i → A_j) = (1/A_i) ∫_{A_i} F(dA_i → A_j) dA_i, estimated by the midpoint rule on stratified
//! equal-area strata of A_i, each point shot with its own seed (so its own dome rotation). Shooting
//! from the centre alone is the classic shortcut and is badly biased near the receiver: for unit
//! squares at distance 1 the centre sees F = 0.2395 against the true 0.1998 (+20%).

use glam::DVec3;
use rayon::prelude::*;

use super::{mix_seed, Projector, ReceiverSet, Shooter, ShotLoss};
use crate::geometry::{newell, stratified_points, Placement};

/// F(from → every receiver id), averaged over about `points` stratified shooting points placed by
/// `placement`, with the losses averaged the same way. Deterministic for a given `seed`, whatever
/// the thread count.
pub fn area_form_factors(
    projector: &dyn Projector,
    from: &[DVec3],
    from_surface: Option<u32>,
    receivers: &ReceiverSet,
    points: usize,
    placement: Placement,
    seed: u64,
) -> (Vec<f64>, ShotLoss) {
    let normal = newell(from).normalize();
    let samples = stratified_points(from, points, placement);
    let per_point: Vec<(Vec<f64>, ShotLoss)> = samples
        .par_iter()
        .enumerate()
        .map(|(k, p)| {
            let shooter = Shooter { origin: p.position, normal, surface: from_surface, seed: mix_seed(seed, k as u64) };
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
    (total, loss)
}
