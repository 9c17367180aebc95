//! What a solve reports: its solution, why it stopped, its progress after each shot and its
//! energy books (emitted = absorbed + escaped + unshot, per channel).

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Unshot power fell to the convergence threshold.
    Converged,
    /// The shot cap was reached first.
    ShotCap,
    /// The callback asked to stop.
    Cancelled,
}

/// The power ledger, per channel; emitted = absorbed + escaped + back_face + unshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBalance {
    pub emitted: DVec3,
    pub absorbed: DVec3,
    pub escaped: DVec3,
    pub back_face: DVec3,
    pub unshot: DVec3,
}

impl EnergyBalance {
    /// |emitted − (absorbed + escaped + back_face + unshot)| / emitted, summed over channels.
    pub fn relative_error(&self) -> f64 {
        let accounted = self.absorbed + self.escaped + self.back_face + self.unshot;
        let emitted = self.emitted.element_sum();
        if emitted > 0.0 {
            (self.emitted - accounted).abs().element_sum() / emitted
        } else {
            0.0
        }
    }
}

/// What the callback sees after each shot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub shots: usize,
    /// The patch just shot.
    pub patch: usize,
    /// Unshot power over emitted power (channels summed).
    pub unshot_fraction: f64,
    pub energy: EnergyBalance,
}

/// The converged (or stopped) solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// Per element, B_j = π L_emitted + ρ_j H_j.
    pub radiosity: Vec<DVec3>,
    /// Per element, incident irradiance H_j (direct + indirect).
    pub irradiance: Vec<DVec3>,
    /// Per element, the part of H_j received straight from emitting surfaces' emission, and
    /// from light added with [`Solver::add_direct_irradiance`].
    pub direct_irradiance: Vec<DVec3>,
    /// Per element, the ambient correction ρ_j · ambient for display of an unconverged state.
    pub ambient: Vec<DVec3>,
    pub shots: usize,
    pub stop: StopReason,
    pub energy: EnergyBalance,
}
