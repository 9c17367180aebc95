//! Form factors from a differential shooting area to every receiving element, with occlusion.
//!
//! The point form factor from dA_i to element j is F(dA_i → A_j) = ∫_{A_j} cosθ_i cosθ_j V / (π r²) dA_j,
//! the fraction of the power leaving dA_i diffusely that lands on j. Three [`Projector`]s estimate
//! it for all j at once, behind one interface so one harness can swap them:
//! - [`DomeProjector`]: the paper's geodesic dome with a 2D tree and a per-cell item buffer;
//! - [`HemicubeProjector`]: Cohen & Greenberg's hemicube with a z-buffer, the baseline;
//! - [`RayCastProjector`]: cosine-distributed rays through a BVH (Malley's method), the Monte
//!   Carlo reference for occluded cases.
//!
//! [`analytic`] holds Lambert's exact point-to-polygon formula (unoccluded), [`closed_form`] the
//! textbook configurations used as ground truth, and [`area`] averages point form factors over a
//! shooting polygon at stratified points to get area-to-area form factors; [`small_receivers`]
//! replaces the dome's estimate for receivers smaller than its cells (opt-in).
//!
//! Data flow: elements → [`ReceiverSet`] (polygons, planes, BVH) → `Projector::shoot_hits` for
//! each shooting point → the elements it reached with their form factors ([`sparse`]) and the
//! fractions that escaped or hit a back face.
//!
//! Visibility: every receiver occludes, whichever side faces the shooter; only a receiver whose
//! front faces the shooter receives. Power that hits a back face is reported as `back_face` (in a
//! closed, consistently wound scene it is zero).

pub mod analytic;
pub mod area;
pub mod closed_form;
mod dome_projector;
mod hemicube;
mod item_buffer;
mod raycast;
pub mod small_receivers;
pub mod sparse;

pub use dome_projector::{
    DomeProjector, DomeRotation, DomeSettings, DomeVisibility, TRACE_ABOVE_RECEIVERS_PER_CELL,
};
pub use hemicube::{HemicubeProjector, HemicubeSettings};
pub use raycast::{RayCastProjector, RayCastSettings, concentric_disk};
pub use sparse::{Hit, SparseFormFactors};

// Every projector shoots at receivers; their polygons and BVH are the scene's visibility.
pub use crate::core::visibility::{Receiver, ReceiverSet};

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::core::geometry::Frame;

/// One shooting point: a differential area at `origin` facing `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shooter {
    pub origin: DVec3,
    /// Unit normal.
    pub normal: DVec3,
    /// Receivers on this surface are skipped: they are coplanar with the shooter (F = 0), and
    /// skipping them spares rays that would start on them.
    pub surface: Option<u32>,
    /// Seeds the per-shot randomization (dome rotation, ray directions).
    pub seed: u64,
}

impl Shooter {
    /// The shooter's frame turned by a seeded angle about the normal, so that the aliasing of a
    /// fixed cell or pixel layout turns into unbiased noise across shots.
    pub fn frame(&self, rotate: bool) -> Frame {
        let frame = Frame::from_normal(self.normal);
        if rotate {
            frame.rotated(unit_interval(mix_seed(self.seed, 0x5eed)) * std::f64::consts::TAU)
        } else {
            frame
        }
    }
}

/// What left the shooter and did not land on a receiving front face.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ShotLoss {
    /// Fraction that left the scene.
    pub escaped: f64,
    /// Fraction that hit a receiver from behind (absorbed there, not reflected).
    pub back_face: f64,
}

/// A form-factor method.
pub trait Projector: Send + Sync {
    /// Appends to `hits` what the shot found, with occlusion: (receiver id, ΔF) per cell (pixel,
    /// ray) that lands on a receiver's front face, in a fixed order, so that F(shooter →
    /// receiver) is the sum of its id's hits; returns what was lost. The work is proportional to
    /// what the shot reaches, not to the number of receivers ([`sparse`]).
    fn shoot_hits(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss;

    /// Adds F(shooter → receiver) into `form_factors[receiver.id]` for every receiver, with
    /// occlusion, and returns what was lost. `form_factors.len()` must be `receivers.id_count()`.
    fn shoot(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        form_factors: &mut [f64],
    ) -> ShotLoss {
        let mut hits = Vec::new();
        let loss = self.shoot_hits(shooter, receivers, &mut hits);
        for (id, f) in hits {
            form_factors[id as usize] += f;
        }
        loss
    }

    /// A short name for reports.
    fn name(&self) -> &'static str;
}

/// Which projector, for settings and the CLI.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "lowercase")]
pub enum Method {
    #[default]
    Dome,
    Hemicube,
    Raycast,
}

/// splitmix64 of `seed` and `index` (Steele, Lea & Flood 2014): independent-looking streams
/// from one seed, the same on every platform and thread count.
pub fn mix_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed
        ^ index
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A u64 mapped to [0, 1) with 53 bits.
pub fn unit_interval(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn receiver_intersection_includes_borders_and_rejects_outside() {
        let r = Receiver::new(
            &[DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y],
            0,
            0,
        );
        let down = -DVec3::Z;
        assert_eq!(r.intersect(DVec3::new(0.5, 0.5, 2.0), down), Some(2.0));
        assert_eq!(r.intersect(DVec3::new(1.0, 0.5, 1.0), down), Some(1.0));
        assert_eq!(r.intersect(DVec3::new(1.5, 0.5, 1.0), down), None);
        assert_eq!(r.intersect(DVec3::new(0.5, 0.5, -1.0), down), None);
        assert_eq!(r.intersect(DVec3::new(0.5, 0.5, 1.0), DVec3::X), None);
        assert!(r.height_of(DVec3::new(0.0, 0.0, 3.0)) == 3.0);
    }

    #[test]
    fn seeds_are_spread() {
        let a: Vec<f64> = (0..1000).map(|i| unit_interval(mix_seed(1, i))).collect();
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!((mean - 0.5).abs() < 0.05);
        assert!(a.iter().all(|x| (0.0..1.0).contains(x)));
        assert_ne!(mix_seed(1, 2), mix_seed(2, 1));
    }
}
