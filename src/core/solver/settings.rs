//! Everything that decides a solution: the form-factor method and its settings, shooting and
//! near-field points, the weak-shot floor of resolution by power, and when to stop.

use serde::{Deserialize, Serialize};

use crate::core::formfactor::{
    DomeProjector, DomeSettings, HemicubeProjector, HemicubeSettings, Method, Projector,
    RayCastProjector, RayCastSettings,
};
use crate::core::patches::SubdivisionSettings;

/// Patches per shot of a batch when [`SolverSettings::batch_shots`] is 0.
pub const PATCHES_PER_BATCHED_SHOT: usize = 256;
/// The most shots a batch holds when [`SolverSettings::batch_shots`] is 0.
pub const MAX_BATCH_SHOTS: usize = 16;

/// Everything that decides a solution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    pub method: Method,
    pub dome: DomeSettings,
    pub hemicube: HemicubeSettings,
    pub raycast: RayCastSettings,
    /// Stratified shooting points per patch and shot.
    pub shooting_points: usize,
    /// Lambert quadrature points of the near-field correction for receivers within a patch
    /// diameter of the shooter (see [`crate::core::formfactor::area`]); 0 turns it off.
    pub near_field_points: usize,
    /// Near-field receivers smaller than one of the correction's strata get the strata's error
    /// removed from its fine value by reciprocity, from points on the receiver (see
    /// [`crate::core::formfactor::area`]): at a contact the strata miss where the light comes from.
    #[serde(default)]
    pub reciprocal_near_field: bool,
    /// Jitter the shooting points within their strata on every shot (see [`Placement`]) instead
    /// of using the strata's centroids. Unbiased, but near contacts its noise is far larger than
    /// the midpoint rule's bias (measured in docs/design.md), so it is off by default.
    pub jitter: bool,
    /// The smallest fraction of the configured resolution (dome frequency, hemicube side; rays
    /// scale by its square) a weak shot uses — see the module docs. 1 shoots everything at the
    /// configured resolution.
    #[serde(default = "full_resolution")]
    pub weak_shot_resolution: f64,
    /// A patch shoots its power spread over its area as its elements' unshot radiosity is
    /// (each shooting and near-field point weighted by the element under it), instead of
    /// uniformly: near a shooter, what a receiver sees depends on which part of it is bright —
    /// the top of a wall under a ceiling is darker than the wall's mean.
    #[serde(default = "yes")]
    pub shoot_element_distribution: bool,
    /// Stop when unshot power ≤ this × emitted power.
    pub convergence: f64,
    /// Stop after this many shots whatever the unshot power: a guard against solves that
    /// converge too slowly (albedos near 1 in a closed scene), not a budget — a scene at the
    /// bake's element budget converges in about 3.5 shots a patch, some 200,000 shots.
    pub max_shots: usize,
    pub seed: u64,
    /// Shots whose form factors are computed together, in parallel (see
    /// [`crate::core::solver::Solver::solve`]);
    /// 0 picks by the patch count ([`SolverSettings::batch_for`]), 1 shoots one at a time. The
    /// result depends on it, never on the thread count.
    #[serde(default)]
    pub batch_shots: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            method: Method::Dome,
            dome: DomeSettings::default(),
            hemicube: HemicubeSettings::default(),
            raycast: RayCastSettings::default(),
            shooting_points: 4,
            near_field_points: 64,
            reciprocal_near_field: false,
            jitter: false,
            weak_shot_resolution: 1.0,
            shoot_element_distribution: true,
            convergence: 1e-3,
            max_shots: 1_000_000,
            seed: 0x5ad1_0517,
            batch_shots: 0,
        }
    }
}

fn full_resolution() -> f64 {
    1.0
}

/// `true`, for serde defaults.
pub(crate) fn yes() -> bool {
    true
}

impl SolverSettings {
    /// The projector these settings name.
    pub fn projector(&self) -> Box<dyn Projector> {
        self.projector_at_level(0)
    }

    /// The projector at resolution level `level`: each side scaled by 2^(−level/2).
    pub(super) fn projector_at_level(&self, level: u32) -> Box<dyn Projector> {
        let side = 0.5f64.powf(level as f64 / 2.0);
        let scale = |n: u32, least: u32| ((n as f64 * side).round() as u32).max(least);
        match self.method {
            Method::Dome => Box::new(DomeProjector::new(DomeSettings {
                frequency: scale(self.dome.frequency, 1),
                ..self.dome
            })),
            Method::Hemicube => Box::new(HemicubeProjector::new(HemicubeSettings {
                // The side faces are half as tall as the top face is wide: keep it even.
                resolution: scale(self.hemicube.resolution / 2, 1) * 2,
                ..self.hemicube
            })),
            Method::Raycast => Box::new(RayCastProjector::new(RayCastSettings {
                rays: ((self.raycast.rays as f64 * side * side).round() as u32).max(1),
            })),
        }
    }

    /// The near-field correction's points at `level`, scaled like a side of the resolution: the
    /// correction removes the shooting points' quadrature bias near the shooter, which matters in
    /// proportion to the shot's power too.
    pub(super) fn near_field_points_at_level(&self, level: u32) -> usize {
        let n = self.near_field_points;
        if level == 0 || n <= self.shooting_points {
            return n;
        }
        let side = 0.5f64.powf(level as f64 / 2.0);
        ((n as f64 * side).round() as usize).max(self.shooting_points + 1)
    }

    /// These settings for receivers `per_patch_edge` elements to a patch edge (the finest
    /// there are): a weak-shot floor m < 1, meant for the default subdivision's two, becomes
    /// min(1, m (n/2)²) for n = `per_patch_edge` above two (the module docs); m ≥ 1 and coarser
    /// receivers keep m.
    pub fn for_receivers(self, per_patch_edge: f64) -> Self {
        let default = SubdivisionSettings::default().elements_per_patch_edge as f64;
        if per_patch_edge > default {
            self.with_weak_shot_floor_raised((per_patch_edge / default).powi(2))
        } else {
            self
        }
    }

    /// These settings with a weak-shot floor m < 1 raised to min(1, m · `factor`) (`factor` ≥ 1;
    /// m ≥ 1, full resolution, and m ≤ 0 are kept): what finer receivers need, by
    /// [`Self::for_receivers`] or a small scene's finer patches (`bake::budget`).
    pub fn with_weak_shot_floor_raised(mut self, factor: f64) -> Self {
        let m = self.weak_shot_resolution;
        if m > 0.0 && m < 1.0 && factor > 1.0 {
            self.weak_shot_resolution = (m * factor).min(1.0);
        }
        self
    }

    /// The coarsest level `weak_shot_resolution` allows.
    pub(super) fn coarsest_level(&self) -> u32 {
        let m = self.weak_shot_resolution;
        if !(m > 0.0 && m < 1.0) {
            return 0;
        }
        (-2.0 * m.log2()).floor() as u32
    }

    /// The shots per batch for a scene of `patches` patches: `batch_shots` where set; else one
    /// shot per `PATCHES_PER_BATCHED_SHOT` (256) patches, from 1 to `MAX_BATCH_SHOTS` (16). A
    /// batch's later shots go out before what its earlier shots gave to patches outside it is
    /// shot, a reordering of progressive refinement that stays small while the batch is a small
    /// part of the patches.
    pub fn batch_for(&self, patches: usize) -> usize {
        if self.batch_shots > 0 {
            return self.batch_shots;
        }
        (patches / PATCHES_PER_BATCHED_SHOT).clamp(1, MAX_BATCH_SHOTS)
    }

    /// The level of a shot of power `power` when the first shot carried `first`.
    pub(super) fn level_for(&self, power: f64, first: f64) -> u32 {
        let coarsest = self.coarsest_level();
        if coarsest == 0 || !(power > 0.0 && first > 0.0) {
            return 0;
        }
        // s = √(P / P_first) = 2^(−level/2)  ⇒  level = −log2(P / P_first).
        let level = (-(power / first).log2()).floor();
        if level.is_nan() || level <= 0.0 {
            0
        } else {
            (level as u32).min(coarsest)
        }
    }
}
