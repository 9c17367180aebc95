//! Monte Carlo form factors by ray casting: Malley's method.
//!
//! A ray leaving dA_i in a cosine-distributed direction lands on A_j first with probability exactly
//! F(dA_i → A_j), occlusion included, so the fraction of R such rays hitting j is an unbiased
//! estimate with variance F(1 − F)/R — bounded, unlike point-pair shadow-ray estimators whose
//! 1/r² weight blows up where surfaces touch. Directions are stratified: a √R × √R jittered grid
//! on the unit square, mapped to the disk by Shirley & Chiu's concentric map and lifted to the
//! hemisphere (Malley: z = √(1 − x² − y²)).
//!
//! Rays are traced through a BVH over the receivers (obvhs, f32 bounds) and intersected with the
//! receivers' exact f64 planes, so the only f32 step is culling boxes, padded by one ulp-ish margin.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::{Hit, Projector, ReceiverSet, Shooter, ShotLoss};

/// Ray-casting parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RayCastSettings {
    /// Rays per shooting point.
    pub rays: u32,
}

impl Default for RayCastSettings {
    fn default() -> Self {
        Self { rays: 4096 }
    }
}

pub struct RayCastProjector {
    settings: RayCastSettings,
}

impl RayCastProjector {
    pub fn new(settings: RayCastSettings) -> Self {
        Self { settings }
    }
}

impl Projector for RayCastProjector {
    fn shoot_hits(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss {
        let frame = shooter.frame(false);
        let side = (self.settings.rays.max(1) as f64).sqrt().ceil() as usize;
        let weight = 1.0 / (side * side) as f64;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(shooter.seed);
        let mut loss = ShotLoss::default();
        for j in 0..side {
            for i in 0..side {
                let u = (i as f64 + rng.random::<f64>()) / side as f64;
                let v = (j as f64 + rng.random::<f64>()) / side as f64;
                let (x, y) = concentric_disk(u, v);
                let z = (1.0 - x * x - y * y).max(0.0).sqrt();
                let direction = frame.to_world(DVec3::new(x, y, z));
                match receivers.nearest(shooter.origin, direction, shooter.surface) {
                    None => loss.escaped += weight,
                    Some(index) => {
                        let receiver = &receivers.receivers()[index];
                        if receiver.height_of(shooter.origin) > 0.0 {
                            hits.push((receiver.id, weight));
                        } else {
                            loss.back_face += weight;
                        }
                    }
                }
            }
        }
        loss
    }

    fn name(&self) -> &'static str {
        "raycast"
    }
}

/// Shirley & Chiu 1997: the unit square to the unit disk, area-preserving and low-distortion.
pub fn concentric_disk(u: f64, v: f64) -> (f64, f64) {
    let (a, b) = (2.0 * u - 1.0, 2.0 * v - 1.0);
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let quarter = std::f64::consts::FRAC_PI_4;
    let (r, theta) = if a.abs() > b.abs() {
        (a, quarter * (b / a))
    } else {
        (b, 2.0 * quarter - quarter * (a / b))
    };
    (r * theta.cos(), r * theta.sin())
}
