//! Form factors by the geodesic dome (the paper, §3.2–3.3), with an item buffer for visibility.
//!
//! Per shot: turn the receivers into the shooter's frame; clip each at the horizon; project it on
//! the dome as a [`SphericalRegion`]; the 2D tree returns the cells inside its base rectangle and
//! the exact test keeps the covered ones; each covered cell keeps the nearest receiver along its
//! centre direction, at the exact ray–plane distance t = (n_j·(v_j − o)) / (n_j·d). Each cell's
//! delta form factor then goes to the receiver it sees: F(dA_i → A_j) = Σ_{cells seeing j} ΔF.
//!
//! Aliasing: a fixed set of cell centres samples every shot the same way, so a receiver smaller
//! than a cell can fall between centres in every shot (the hemicube's known drop-out). Each shot
//! therefore picks one of several pre-built domes whose icosahedra are turned by uniformly random
//! rotations, and turns it by a random angle about the normal: over shots, each centre is then
//! spread over the hemisphere and the estimate is unbiased noise rather than a systematic error.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::item_buffer::shoot_with_item_buffer;
use super::{mix_seed, Projector, ReceiverSet, Shooter, ShotLoss};
use crate::dome::{orientations, DeltaRule, Dome, SphericalRegion};
use crate::geometry::SmallPolygon;

/// Dome parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomeSettings {
    /// Icosahedron subdivision frequency: about 10·f² cells above the horizon.
    pub frequency: u32,
    /// How many differently oriented domes the shots choose from (1: always the same dome).
    pub orientations: u32,
    /// Turn the dome by a random angle about the normal on every shot.
    pub rotate: bool,
    pub delta_rule: DeltaRule,
}

impl Default for DomeSettings {
    fn default() -> Self {
        Self { frequency: 32, orientations: 16, rotate: true, delta_rule: DeltaRule::Exact }
    }
}

/// The dome method: a pool of domes built once.
pub struct DomeProjector {
    domes: Vec<Dome>,
    settings: DomeSettings,
}

impl DomeProjector {
    pub fn new(settings: DomeSettings) -> Self {
        let domes = orientations(settings.orientations.max(1) as usize, 0xd0e5)
            .into_iter()
            .map(|q| Dome::new(settings.frequency, q, settings.delta_rule))
            .collect();
        Self { domes, settings }
    }

    pub fn domes(&self) -> &[Dome] {
        &self.domes
    }

    pub fn settings(&self) -> &DomeSettings {
        &self.settings
    }

    fn dome_for(&self, shooter: &Shooter) -> &Dome {
        &self.domes[(mix_seed(shooter.seed, 0xd0) % self.domes.len() as u64) as usize]
    }
}

impl Projector for DomeProjector {
    fn shoot(&self, shooter: &Shooter, receivers: &ReceiverSet, form_factors: &mut [f64]) -> ShotLoss {
        let dome = self.dome_for(shooter);
        let frame = shooter.frame(self.settings.rotate);
        shoot_with_item_buffer(dome.len(), &dome.deltas, shooter, receivers, form_factors, |receiver, index, buffer| {
            let Some((local, height, normal)) = to_local_above_horizon(receiver.vertices(), receiver.normal, shooter.origin, &frame)
            else {
                return;
            };
            let Some(region) = SphericalRegion::new(&local) else { return };
            dome.covered_cells(&region, |slot| {
                let d = dome.directions[slot];
                // Distance along d to the receiver's plane: n·(o + t d − v0) = 0.
                let t = height / normal.dot(d);
                buffer.offer(slot, t, index);
            });
        })
    }

    fn name(&self) -> &'static str {
        "dome"
    }
}

/// The receiver in the shooter's frame, clipped to z ≥ 0, with its plane's height above the
/// shooter (n·(v0 − o), negative when its front faces the shooter) and its local normal. `None`
/// when nothing is above the horizon or the shooter lies in the receiver's plane.
#[inline]
pub(crate) fn to_local_above_horizon(
    vertices: &[DVec3],
    normal: DVec3,
    origin: DVec3,
    frame: &crate::geometry::Frame,
) -> Option<(SmallPolygon, f64, DVec3)> {
    let mut local = [DVec3::ZERO; 4];
    let mut any_above = false;
    let mut extent: f64 = 0.0;
    for (l, v) in local.iter_mut().zip(vertices) {
        *l = frame.to_local(*v - origin);
        any_above |= l.z > 0.0;
        extent = extent.max(l.abs().max_element());
    }
    if !any_above {
        return None;
    }
    let local_normal = frame.to_local(normal);
    let height = local_normal.dot(local[0]);
    // Seen edge-on (the shooter in the receiver's plane, up to rounding): zero solid angle.
    if !(height.abs() > 1e-12 * extent) {
        return None;
    }
    let clipped = SmallPolygon::from_slice(&local[..vertices.len()]).clip_through_origin(DVec3::Z);
    if clipped.is_empty() {
        return None;
    }
    Some((clipped, height, local_normal))
}
