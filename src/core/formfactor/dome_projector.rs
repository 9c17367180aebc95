//! Form factors by the geodesic dome (the paper, §3.2–3.3), with an item buffer for visibility.
//!
//! Per shot: turn the receivers into the shooter's frame; clip each at the horizon; project it on
//! the dome as a [`SphericalRegion`]; the 2D tree returns the cells inside its base rectangle and
//! the exact test keeps the covered ones; each covered cell keeps the nearest receiver along its
//! centre direction, at the exact ray–plane distance t = (n_j·(v_j − o)) / (n_j·d). Each cell's
//! delta form factor then goes to the receiver it sees: F(dA_i → A_j) = Σ_{cells seeing j} ΔF.
//!
//! Aliasing: a fixed set of cell centres samples every shot the same way, so a receiver smaller
//! than a cell can fall between centres in every shot (the hemicube's known drop-out).
//! [`DomeRotation`] says how shots vary the dome:
//! - `Fixed`: the paper's dome, the same every shot;
//! - `Azimuth`: turned by a random angle about the normal — spreads centres in azimuth only, so a
//!   receiver whose polar band holds no centre still drops out;
//! - `Full` (default): the whole geodesic sphere turned by a uniformly random 3D rotation, the
//!   cells above the shooter's horizon forming the dome. Every centre is then uniformly spread over
//!   the sphere, and with ΔF_c = cosθ_c Ω_c / π the expected estimate is exactly
//!   Σ_c (cosθ Ω_c/π) · Ω_R/(4π) = cosθ Ω_R / π for any small receiver R: unbiased. Each shot's
//!   deltas are normalized to sum to 1 so that energy is conserved exactly shot by shot.
//!
//! With `Full`, a receiver's region is split at the sphere's equator and each part is queried in
//! its half's 2D tree; both halves keep the paper's base-plane tree.
//!
//! Receivers smaller than a cell catch all of one or none (relative spread about 1/√c for c cells
//! expected): `small_receiver_cells` > 0 gives those expected below it Lambert's exact value times
//! a shadow ray instead, the shot's books kept ([`super::small_receivers`]). Off by default here
//! (it weighs every receiver of a shot); `radiosity form-factor` turns it on
//! ([`crate::core::pair::PAIR_SMALL_RECEIVER_CELLS`]).
//!
//! [`DomeVisibility`] says how the item buffer is filled. `Project` is the paper's: every receiver
//! is projected and the 2D tree finds its cells, O(receivers) per shot whatever they cover.
//! `Trace` asks the other way round — one ray per cell along its centre direction, through the
//! receivers' BVH, which returns the nearest receiver at the same exact ray–plane distance — so a
//! shot costs O(cells · log receivers). Both give the same buffer (up to ties on shared edges, a
//! set of measure zero); `Auto` (default) projects while receivers are fewer than
//! [`TRACE_ABOVE_RECEIVERS_PER_CELL`] per cell and traces beyond (measured in docs/design.md).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::item_buffer::{shoot_with_item_buffer, shoot_with_rays};
use super::small_receivers::replace_small_receivers;
use super::{
    Hit, Projector, Receiver, ReceiverSet, Shooter, ShotLoss, SparseFormFactors, mix_seed,
    unit_interval,
};
use crate::core::dome::{DeltaRule, Dome, SphericalRegion, uniform_rotation};
use crate::core::geometry::{Frame, SmallPolygon};

/// How a dome varies from shot to shot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DomeRotation {
    Fixed,
    Azimuth,
    #[default]
    Full,
}

/// How a shot fills the dome's item buffer (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DomeVisibility {
    /// Project every receiver and query the 2D tree (the paper).
    Project,
    /// One ray per cell through the receivers' BVH.
    Trace,
    /// `Project` for small scenes, `Trace` for large ones.
    #[default]
    Auto,
}

/// With `Auto`, trace when there are more receivers than this many per cell of a shot. Measured
/// on the Cornell box and the furnished room (`cargo run --release --example dome_visibility`):
/// projection costs about the same per receiver as tracing per cell, with tracing winning from
/// roughly one receiver per cell up.
pub const TRACE_ABOVE_RECEIVERS_PER_CELL: f64 = 1.0;

/// Dome parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomeSettings {
    /// Icosahedron subdivision frequency: about 10·f² cells above the horizon.
    pub frequency: u32,
    pub rotation: DomeRotation,
    /// For `Fixed` and `Azimuth` (precomputed deltas); `Full` always uses cosθ·Ω/π.
    pub delta_rule: DeltaRule,
    #[serde(default)]
    pub visibility: DomeVisibility,
    /// Receivers expected to cover fewer than this many of a shot's cells get Lambert's exact
    /// unoccluded form factor times one shadow ray's visibility instead of the cells they
    /// catch, the shot's books kept ([`super::small_receivers`]); 0 (the default) keeps the
    /// cells' estimate for every receiver, as the paper does.
    #[serde(default)]
    pub small_receiver_cells: f64,
}

impl Default for DomeSettings {
    fn default() -> Self {
        Self {
            frequency: 32,
            rotation: DomeRotation::Full,
            delta_rule: DeltaRule::Exact,
            visibility: DomeVisibility::Auto,
            small_receiver_cells: 0.0,
        }
    }
}

/// The dome method.
pub struct DomeProjector {
    dome: Dome,
    settings: DomeSettings,
}

impl DomeProjector {
    pub fn new(settings: DomeSettings) -> Self {
        let dome = match settings.rotation {
            DomeRotation::Full => Dome::sphere(settings.frequency),
            _ => Dome::hemisphere(
                settings.frequency,
                glam::DQuat::IDENTITY,
                settings.delta_rule,
            ),
        };
        Self { dome, settings }
    }

    pub fn dome(&self) -> &Dome {
        &self.dome
    }

    /// Cells of one shot's dome (above the horizon): the hemisphere's, or half the sphere's.
    pub fn cells_per_shot(&self) -> usize {
        if self.dome.is_sphere() {
            self.dome.len() / 2
        } else {
            self.dome.len()
        }
    }

    pub fn settings(&self) -> &DomeSettings {
        &self.settings
    }

    /// Whether a shot at these receivers traces rays instead of projecting.
    fn traces(&self, receivers: &ReceiverSet) -> bool {
        match self.settings.visibility {
            DomeVisibility::Project => false,
            DomeVisibility::Trace => true,
            DomeVisibility::Auto => {
                receivers.receivers().len() as f64
                    > TRACE_ABOVE_RECEIVERS_PER_CELL * self.cells_per_shot() as f64
            }
        }
    }

    fn shoot_hemisphere(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss {
        let dome = &self.dome;
        let frame = shooter.frame(self.settings.rotation == DomeRotation::Azimuth);
        if self.traces(receivers) {
            return shoot_with_rays(&dome.deltas, shooter, receivers, hits, |cell| {
                frame.to_world(dome.directions[cell])
            });
        }
        shoot_with_item_buffer(
            dome.len(),
            &dome.deltas,
            shooter,
            receivers,
            hits,
            |receiver, index, buffer| {
                let Some((local, height, normal)) =
                    to_local_above_horizon(receiver, shooter.origin, &frame)
                else {
                    return;
                };
                let Some(region) = SphericalRegion::new(&local) else {
                    return;
                };
                dome.covered_cells(&region, |slot| {
                    // Distance along d to the receiver's plane: n·(o + t d − v0) = 0.
                    buffer.offer(slot, height / normal.dot(dome.directions[slot]), index);
                });
            },
        )
    }

    fn shoot_sphere(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss {
        let dome = &self.dome;
        let u = |k: u64| unit_interval(mix_seed(shooter.seed, k));
        let rotation = uniform_rotation(u(1), u(2), u(3));
        // The sphere's axes in world space: the shooter's frame composed with the rotation.
        let shooter_frame = Frame::from_normal(shooter.normal);
        let frame = Frame {
            tangent: shooter_frame.to_world(rotation * DVec3::X),
            bitangent: shooter_frame.to_world(rotation * DVec3::Y),
            normal: shooter_frame.to_world(rotation * DVec3::Z),
        };
        let horizon = frame.to_local(shooter.normal);
        // ΔF_c = cosθ_c Ω_c / π above the horizon, normalized to sum to 1 for this shot.
        let mut deltas: Vec<f64> = dome
            .directions
            .iter()
            .zip(&dome.deltas)
            .map(|(d, w)| horizon.dot(*d).max(0.0) * w)
            .collect();
        let sum: f64 = deltas.iter().sum();
        deltas.iter_mut().for_each(|d| *d /= sum);
        if self.traces(receivers) {
            return shoot_with_rays(&deltas, shooter, receivers, hits, |cell| {
                frame.to_world(dome.directions[cell])
            });
        }
        let mirror = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
        shoot_with_item_buffer(
            dome.len(),
            &deltas,
            shooter,
            receivers,
            hits,
            |receiver, index, buffer| {
                let Some((local, height, normal)) =
                    to_local_clipped(receiver, shooter.origin, &frame, horizon)
                else {
                    return;
                };
                let mut offer = |slot: usize| {
                    buffer.offer(slot, height / normal.dot(dome.directions[slot]), index)
                };
                let upper = local.clip_at_equator(1.0);
                if let Some(region) = SphericalRegion::new(&upper) {
                    dome.covered_cells(&region, &mut offer);
                }
                let lower = local.clip_at_equator(-1.0);
                if !lower.is_empty() {
                    let mut mirrored = [DVec3::ZERO; crate::core::geometry::SMALL_POLYGON_MAX];
                    for (m, v) in mirrored.iter_mut().zip(lower.vertices()) {
                        *m = mirror(*v);
                    }
                    let mirrored = SmallPolygon::from_slice(&mirrored[..lower.len()]);
                    if let Some(region) = SphericalRegion::new(&mirrored) {
                        dome.covered_cells_lower(&region, &mut offer);
                    }
                }
            },
        )
    }
}

impl Projector for DomeProjector {
    fn shoot_hits(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss {
        let cells = |hits: &mut Vec<Hit>| match self.settings.rotation {
            DomeRotation::Full => self.shoot_sphere(shooter, receivers, hits),
            _ => self.shoot_hemisphere(shooter, receivers, hits),
        };
        let small = self.settings.small_receiver_cells;
        if small.is_nan() || small <= 0.0 {
            return cells(hits);
        }
        // The replacement weighs every receiver of the shot (O(receivers) already), so it works
        // on the dense vector.
        let mut shot_hits = Vec::new();
        let mut loss = cells(&mut shot_hits);
        let mut shot = vec![0.0; receivers.id_count()];
        for (id, f) in shot_hits {
            shot[id as usize] += f;
        }
        replace_small_receivers(
            shooter,
            receivers,
            self.cells_per_shot(),
            small,
            &mut shot,
            &mut loss,
        );
        hits.extend(SparseFormFactors::from_dense(&shot).iter());
        loss
    }

    fn name(&self) -> &'static str {
        "dome"
    }
}

/// The receiver in the shooter's frame, clipped to z ≥ 0; see [`to_local_clipped`].
#[inline]
pub(crate) fn to_local_above_horizon(
    receiver: &Receiver,
    origin: DVec3,
    frame: &Frame,
) -> Option<(SmallPolygon, f64, DVec3)> {
    to_local_clipped(receiver, origin, frame, DVec3::Z)
}

/// The receiver in `frame`'s coordinates, clipped to the shooter's upper half-space
/// `horizon · v ≥ 0`, with its plane's height above the shooter (n·(v0 − o), negative when its
/// front faces the shooter) and its normal in the same coordinates. `None` when nothing is above
/// the horizon or the shooter lies in the receiver's plane.
#[inline]
pub(crate) fn to_local_clipped(
    receiver: &Receiver,
    origin: DVec3,
    frame: &Frame,
    horizon: DVec3,
) -> Option<(SmallPolygon, f64, DVec3)> {
    let (vertices, normal) = (receiver.vertices(), receiver.normal);
    let mut local = [DVec3::ZERO; 4];
    let mut any_above = false;
    let mut extent: f64 = 0.0;
    for (l, v) in local.iter_mut().zip(vertices) {
        *l = frame.to_local(*v - origin);
        any_above |= horizon.dot(*l) > 0.0;
        extent = extent.max(l.abs().max_element());
    }
    if !any_above {
        return None;
    }
    let local_normal = frame.to_local(normal);
    let height = local_normal.dot(local[0]);
    // Seen edge-on (the shooter in the receiver's plane, up to rounding): zero solid angle.
    if height.is_nan() || height.abs() <= 1e-12 * extent {
        return None;
    }
    let clipped = SmallPolygon::from_slice(&local[..vertices.len()]).clip_through_origin(horizon);
    if clipped.is_empty() {
        return None;
    }
    Some((clipped, height, local_normal))
}
