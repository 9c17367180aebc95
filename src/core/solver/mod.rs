//! Progressive refinement radiosity (Cohen, Chen, Wallace & Greenberg 1988, "A Progressive
//! Refinement Approach to Fast Radiosity Image Generation").
//!
//! Each shot takes the patch i with the largest unshot power ΔB_i A_i, computes its form factors to
//! every element j (patch-to-element, averaged over stratified shooting points), and distributes:
//!   ΔB_j += ρ_j ΔB_i F_ij A_i / A_j          (reciprocity: F_ji = F_ij A_i / A_j)
//! Each element's gain joins its patch's unshot radiosity; then ΔB_i = 0. Per channel, RGB.
//! Each element also keeps its own share ΔB_j of that unshot radiosity, and a patch shoots its
//! power spread as its elements' shares are (its shooting and near-field points weighted by the
//! element under them): F_ij above is then (1/Φ_i) ∫_{A_i} ΔB(x) F(dA_x → A_j) dA_x, which for a
//! patch lit unevenly — the top of a wall under a ceiling is darker than the wall's mean — is
//! what a receiver near its dark part sees (`SolverSettings::shoot_element_distribution`).
//! A patch never shoots from where it is sealed ([`crate::core::sealing`]: under a light panel, inside
//! a bottomless box): the density is zero there, and a patch whose shooting points all lie there
//! shoots from its open part instead (`formfactor::area`); otherwise those rays end on the backs
//! of the sealing surfaces and the patch's open part loses its power.
//!
//! Stopping: when the unshot power Σ ΔB_i A_i falls to `convergence` × the emitted power (default
//! 1e-3), at `max_shots`, or when the per-shot callback asks; [`StopReason`] says which.
//!
//! Energy is booked exactly: the power of every shot is split into what elements absorb
//! ((1 − ρ_j) of what they receive), what they reflect (it becomes unshot), what escapes the scene
//! and what lands on back faces, so emitted = absorbed + escaped + back-face + unshot at every step.
//!
//! Direct light computed elsewhere (the baker's exact Lambert and punctual-light irradiance) enters
//! through [`Solver::add_direct_irradiance`] and [`Solver::replace_emission_with`]; the solver
//! keeps each element's directly received part apart ([`Solution::direct_irradiance`]) so that a
//! reconstruction can recompute it exactly and interpolate only the smooth indirect rest.
//!
//! Resolution by power: a shot's form-factor noise reaches the solution scaled by its power P_s,
//! so the solution's variance is Σ_s P_s² σ²(C_s) with σ² ∝ 1/C_s for C_s dome cells (hemicube
//! pixels, rays). Minimizing Σ P_s²/C_s at a fixed total cost Σ C_s gives C_s ∝ P_s (Lagrange):
//! cells in proportion to the power shot. With `weak_shot_resolution` = m < 1 a shot uses the
//! configured resolution scaled by s = clamp(√(P_s / P_first), m, 1) on each side (so cells scale
//! by s²), quantized to steps of 1/√2; P_first is the first shot's power, the largest there is in
//! progressive refinement. Each shot stays unbiased (the dome's random rotation); weak shots are
//! only noisier, in proportion to how little they carry.
//!
//! Fine receivers raise the floor ([`SolverSettings::for_receivers`]). The cells a shot lands on
//! an element of edge h number about C_s h², so the shot's noise on it has a relative spread
//! ∝ 1/√(C_s h²) ∝ 1/(s h): halving the elements doubles it. For the noise to fall as fast as
//! the elements' own error, which is first order in h where light bends (a penumbra, a
//! contact), s must grow as 1/h². So the floor m holds for the default subdivision's elements
//! (two to a patch edge), and elements n to a patch edge get min(1, m (n/2)²). Measured on the
//! Cornell box (docs/studies/adaptive.md): with m held at 0.125 the probe error rose from 2.01% at 2 per
//! patch edge to 2.67% at 6, the weak shots' noise outgrowing what the finer mesh resolves.
//!
//! The ambient term (ibid. §4) is for intermediate display only; the solution never includes it:
//!   ambient = R · Σ ΔB_i A_i / Σ A_i,  R = 1 / (1 − ρ_avg),  ρ_avg = Σ ρ_i A_i / Σ A_i.
//!
//! Determinism: the patch choice is a pure function of the state (ties to the lower index), the
//! projectors are deterministic per seed, and every sum runs in a fixed order, so the result is
//! byte-identical whatever rayon's thread count.

use glam::DVec3;
use rayon::prelude::*;
use std::ops::ControlFlow;

use crate::core::formfactor::area::{AreaSampling, area_form_factors};
use crate::core::formfactor::{Projector, ReceiverSet, mix_seed};
use crate::core::geometry::Placement;
use crate::core::patches::Discretization;
use crate::core::scene::Scene;
use crate::core::sealing::{point_is_sealed, sealing_gap};
use element_books::ElementBooks;

mod books;
mod element_books;
mod layers;
mod resume;
mod settings;

pub use books::{EnergyBalance, Progress, Solution, StopReason};
pub use layers::layer_sum;
pub use resume::{SolverState, SourceChange, emitter_power};
pub use settings::SolverSettings;
pub(crate) use settings::yes;

/// Patches per parallel task when looking for the brightest.
const PATCHES_PER_TASK: usize = 8192;

/// The solver's state; [`Solver::solve`] runs it, and it can be inspected or resumed between runs.
pub struct Solver {
    discretization: Discretization,
    receivers: ReceiverSet,
    /// Projectors by resolution level (0: the configured one), built when first needed.
    projectors: Vec<Option<Box<dyn Projector>>>,
    /// The first shot's power (channels summed), the reference of resolution by power.
    first_shot_power: Option<f64>,
    /// Shots per resolution level.
    shots_by_level: Vec<usize>,
    settings: SolverSettings,
    element_albedo: Vec<DVec3>,
    /// The light per element and patch: radiosity, irradiance, unshot radiosity.
    books: ElementBooks,
    energy: EnergyBalance,
    shots: usize,
    /// The scene's sealing tolerance ([`sealing_gap`]).
    sealing_gap: f64,
    /// Whether unshot power may be negative (a solve resumed from another's state,
    /// [`resume`]): patches are then chosen, and convergence judged, by its magnitude.
    signed: bool,
    /// The shots of the state this solve resumed from (0 for a fresh one): `max_shots` caps
    /// the shots added since, and seeds keep counting on so no two shots share one.
    resumed_shots: usize,
    /// Per layer, its share of the books ([`layers`]); empty: one solution.
    layers: Vec<ElementBooks>,
}

impl Solver {
    /// Builds the receivers and the projector for an already discretized scene.
    pub fn new(scene: &Scene, discretization: Discretization, settings: SolverSettings) -> Self {
        let receivers = ReceiverSet::from_elements(&discretization.elements);
        let element_albedo: Vec<DVec3> = discretization
            .elements
            .iter()
            .map(|e| scene.surfaces[e.surface as usize].albedo)
            .collect();
        let books = ElementBooks::emitting(scene, &discretization, &|_| true);
        let emitted: DVec3 = discretization
            .patches
            .iter()
            .zip(&books.patch_unshot)
            .map(|(p, b)| *b * p.area)
            .sum();
        Self {
            projectors: (0..=settings.coarsest_level()).map(|_| None).collect(),
            first_shot_power: None,
            shots_by_level: vec![0; settings.coarsest_level() as usize + 1],
            receivers,
            settings,
            element_albedo,
            books,
            energy: EnergyBalance {
                emitted,
                unshot: emitted,
                ..Default::default()
            },
            shots: 0,
            sealing_gap: sealing_gap(scene),
            signed: false,
            resumed_shots: 0,
            layers: Vec::new(),
            discretization,
        }
    }

    /// Per element, its albedo.
    pub fn element_albedo(&self) -> &[DVec3] {
        &self.element_albedo
    }

    /// Replaces the per-surface albedo with one per element (e.g. a texture averaged over each
    /// element's footprint). Only before the first shot: what was shot already used the old one.
    pub fn set_element_albedo(&mut self, albedo: Vec<DVec3>) {
        assert_eq!(
            albedo.len(),
            self.element_albedo.len(),
            "one albedo per element"
        );
        assert_eq!(self.shots, 0, "albedo must be set before shooting");
        self.element_albedo = albedo;
    }

    /// Adds irradiance that arrives from outside the patch model (punctual lights), per element:
    /// it is received (H_j += E_j), reflected (ΔB_j += ρ_j E_j, into the element's patch's unshot
    /// radiosity) and booked as emitted power Σ E_j A_j, so the ledger and the convergence test
    /// include it. Counted as direct light.
    pub fn add_direct_irradiance(&mut self, per_element: &[DVec3]) {
        assert_eq!(
            per_element.len(),
            self.books.irradiance.len(),
            "one value per element"
        );
        for (j, e) in per_element.iter().enumerate() {
            if *e == DVec3::ZERO {
                continue;
            }
            let rho = self.element_albedo[j];
            let incident = *e * self.discretization.elements[j].area;
            self.books
                .receive_direct_at(&self.discretization, j, *e, rho);
            self.energy.emitted += incident;
            self.energy.unshot += rho * incident;
            self.energy.absorbed += (DVec3::ONE - rho) * incident;
        }
    }

    /// Replaces the first shots of the emitters by irradiance computed elsewhere (exactly, by the
    /// baker: Lambert's formula with shadow rays), per element: every emitting patch's own
    /// emission is taken out of the unshot radiosity, `per_element` is received as in
    /// [`Solver::add_direct_irradiance`], and the emitted power that lands nowhere is booked as
    /// escaped, so the ledger stays exact. Only before the first shot.
    pub fn replace_emission_with(&mut self, per_element: &[DVec3]) {
        assert_eq!(
            self.shots, 0,
            "emission can be replaced only before shooting"
        );
        let emitted = self.books.take_emission(&self.discretization);
        self.energy.unshot -= emitted;
        let landed: DVec3 = per_element
            .iter()
            .zip(&self.discretization.elements)
            .map(|(e, element)| *e * element.area)
            .sum();
        let before = self.energy.emitted;
        self.add_direct_irradiance(per_element);
        // add_direct_irradiance booked the landed power as new emission: it is not.
        self.energy.emitted = before;
        self.energy.escaped += emitted - landed;
    }

    pub fn discretization(&self) -> &Discretization {
        &self.discretization
    }

    /// The elements as ray-traceable receivers (shadow rays for texels and probes).
    pub fn receivers(&self) -> &ReceiverSet {
        &self.receivers
    }

    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    /// Changes the convergence tolerance, e.g. to finish at a tighter one a solve that was run
    /// to a looser one: [`Solver::solve`] then resumes with the same state and shots.
    pub fn set_convergence(&mut self, convergence: f64) {
        self.settings.convergence = convergence;
    }

    /// The shots of the state this solve resumed from ([`Solver::from_state`]; 0 for a fresh
    /// solve): [`Solution::shots`] less this is what this solve added.
    pub fn resumed_shots(&self) -> usize {
        self.resumed_shots
    }

    /// Shots so far at each resolution level: level k scales each side of the configured
    /// resolution by 2^(−k/2) (see the module docs).
    pub fn shots_by_level(&self) -> &[usize] {
        &self.shots_by_level
    }

    /// Shoots until converged, capped or cancelled; `on_shot` runs after every shot and may stop
    /// the run by returning `ControlFlow::Break(())` (the state stays valid and can be resumed).
    pub fn solve(&mut self, mut on_shot: impl FnMut(&Progress) -> ControlFlow<()>) -> Solution {
        let emitted = self.energy.emitted.element_sum();
        let stop = loop {
            let unshot = self.unshot_magnitude();
            if unshot <= self.settings.convergence * emitted {
                break StopReason::Converged;
            }
            if self.shots - self.resumed_shots >= self.settings.max_shots {
                break StopReason::ShotCap;
            }
            let patch = self.brightest_patch();
            self.shoot(patch);
            let progress = Progress {
                shots: self.shots,
                patch,
                unshot_fraction: self.unshot_magnitude() / emitted,
                energy: self.energy,
            };
            if on_shot(&progress).is_break() {
                break StopReason::Cancelled;
            }
        };
        self.solution(stop)
    }

    /// The current state as a solution (with the ambient term for display).
    pub fn solution(&self, stop: StopReason) -> Solution {
        Solution {
            radiosity: self.books.radiosity.clone(),
            irradiance: self.books.irradiance.clone(),
            direct_irradiance: self.books.direct_irradiance.clone(),
            ambient: self.ambient(),
            shots: self.shots,
            stop,
            energy: self.energy,
        }
    }

    /// Per element ρ_j · ambient (Cohen et al. 1988 §4), zero once converged.
    pub fn ambient(&self) -> Vec<DVec3> {
        let ambient = self.ambient_irradiance();
        self.element_albedo
            .iter()
            .map(|rho| *rho * ambient)
            .collect()
    }

    /// The ambient term as irradiance, the same on every element (Cohen et al. 1988 §4): the
    /// unshot power spread over all the area and reflected on and on at the mean albedo,
    ///   ambient = R · Σ ΔB_i A_i / Σ A_i,  R = 1 / (1 − ρ_avg).
    pub fn ambient_irradiance(&self) -> DVec3 {
        let elements = &self.discretization.elements;
        let total_area: f64 = elements.iter().map(|e| e.area).sum();
        let rho_avg: DVec3 = elements
            .iter()
            .zip(&self.element_albedo)
            .map(|(e, rho)| *rho * e.area)
            .sum::<DVec3>()
            / total_area;
        let interreflection = (DVec3::ONE - rho_avg).recip();
        interreflection * self.energy.unshot / total_area
    }

    /// The unshot power the convergence test weighs, channels summed: the books' own where it
    /// cannot be negative; for a signed solve the sum of its magnitudes over patches and
    /// channels (positive and negative power left would otherwise cancel in the books).
    fn unshot_magnitude(&self) -> f64 {
        if !self.signed {
            return self.energy.unshot.element_sum();
        }
        // In patch order, so the sum does not depend on the thread count.
        self.discretization
            .patches
            .iter()
            .zip(&self.books.patch_unshot)
            .map(|(patch, unshot)| unshot.abs().element_sum() * patch.area)
            .sum()
    }

    /// The patch with the most unshot power, ties to the lower index. In parallel over patches:
    /// the maximum under that order is associative and commutative, so the choice does not depend
    /// on the thread count.
    fn brightest_patch(&self) -> usize {
        let better = |a: (f64, usize), b: (f64, usize)| {
            if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                b
            } else {
                a
            }
        };
        self.discretization
            .patches
            .par_iter()
            .zip(&self.books.patch_unshot)
            .enumerate()
            .with_min_len(PATCHES_PER_TASK)
            .map(|(i, (patch, unshot))| {
                let power = if self.signed {
                    unshot.abs().element_sum()
                } else {
                    unshot.element_sum()
                };
                (power * patch.area, i)
            })
            .reduce(|| (f64::NEG_INFINITY, 0), better)
            .1
    }

    fn shoot(&mut self, patch_index: usize) {
        let patch = &self.discretization.patches[patch_index];
        let shot_radiosity = self.books.patch_unshot[patch_index];
        let shot_power = shot_radiosity * patch.area;
        let seed = mix_seed(self.settings.seed, self.shots as u64);
        // A signed shot's resolution follows the power it moves, whichever its sign.
        let power = if self.signed {
            shot_power.abs().element_sum()
        } else {
            shot_power.element_sum()
        };
        let first = *self.first_shot_power.get_or_insert(power);
        let level = self.settings.level_for(power, first);
        self.shots_by_level[level as usize] += 1;
        let settings = self.settings;
        let projector = self.projectors[level as usize]
            .get_or_insert_with(|| settings.projector_at_level(level));
        // The patch shoots its power spread as its elements' unshot radiosity is (each shooting
        // and near-field point weighs the density of the element under it), and never from
        // where it is sealed (`crate::core::sealing`): rays from under a light panel or inside a
        // bottomless box all end on the backs of the surfaces that seal the point, and with
        // them the power. (Cornell box, 0.25 m patches: 1.3% of the emitted power was lost so.)
        let members =
            patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
        let elements = &self.discretization.elements[members.clone()];
        let unshot = &self.books.element_unshot[members.clone()];
        // A signed shot is spread by its elements' shares of its sign; one whose channels
        // disagree in sign (a recoloured light) has no one density and shoots uniformly.
        let sign = if shot_radiosity.cmpge(DVec3::ZERO).all() {
            1.0
        } else if shot_radiosity.cmple(DVec3::ZERO).all() {
            -1.0
        } else {
            0.0
        };
        let by_element = settings.shoot_element_distribution && elements.len() > 1 && sign != 0.0;
        let (normal, surface, receivers, gap) = (
            patch.normal,
            patch.surface,
            &self.receivers,
            self.sealing_gap,
        );
        let density = |x: DVec3| -> f64 {
            if point_is_sealed(x, normal, surface, receivers, gap) {
                0.0
            } else if by_element {
                (sign * unshot[element_under(elements, x)].element_sum()).max(0.0)
            } else {
                1.0
            }
        };
        // A cluster of facets shoots from one of them standing in for all (see
        // `Discretization::uniform`): its elements do not lie on the shooting polygon, so it
        // shoots uniformly.
        let one_plane = elements.iter().all(|e| e.surface == patch.surface);
        let density: Option<&(dyn Fn(DVec3) -> f64 + Sync)> = one_plane.then_some(&density);
        let (form_factors, loss) = area_form_factors(
            projector.as_ref(),
            &patch.vertices,
            Some(patch.surface),
            &self.receivers,
            &AreaSampling {
                points: self.settings.shooting_points,
                near_field_points: self.settings.near_field_points_at_level(level),
                reciprocal_near_field: self.settings.reciprocal_near_field,
            },
            if self.settings.jitter {
                Placement::Jittered(mix_seed(seed, 0x717))
            } else {
                Placement::Centroid
            },
            density,
            seed,
        );
        let shot_power = self.books.shoot(
            &self.discretization,
            &self.element_albedo,
            patch_index,
            &form_factors,
        );
        // The books follow each receiver: what it absorbs, and what it reflects (now unshot).
        self.energy.unshot -= shot_power;
        for (j, f) in form_factors.iter() {
            if f == 0.0 {
                continue;
            }
            let rho = self.element_albedo[j as usize];
            let incident = shot_power * f;
            self.energy.unshot += rho * incident;
            self.energy.absorbed += (DVec3::ONE - rho) * incident;
        }
        self.energy.escaped += shot_power * loss.escaped;
        self.energy.back_face += shot_power * loss.back_face;
        self.shoot_layers(patch_index, &form_factors);
        self.shots += 1;
    }
}

/// The element of a patch's `elements` that holds `x` (a point of the patch's plane): the one
/// it lies least outside of, so points on shared edges and rounding go to a neighbour.
fn element_under(elements: &[crate::core::patches::Element], x: DVec3) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (k, e) in elements.iter().enumerate() {
        let v = e.vertices();
        let outside = (0..v.len())
            .map(|i| {
                let (a, b) = (v[i], v[(i + 1) % v.len()]);
                // Signed distance outside edge a→b (counter-clockwise about the normal).
                let edge = b - a;
                -(edge.cross(x - a).dot(e.normal)) / edge.length()
            })
            .fold(f64::NEG_INFINITY, f64::max);
        if outside <= 0.0 {
            return k;
        }
        if outside < best.0 {
            best = (outside, k);
        }
    }
    best.1
}

/// Area-weighted mean of a per-element quantity over each surface (zero for a surface with no
/// elements).
pub fn surface_means(
    discretization: &Discretization,
    surfaces: usize,
    per_element: &[DVec3],
) -> Vec<DVec3> {
    let mut sums = vec![DVec3::ZERO; surfaces];
    let mut areas = vec![0.0; surfaces];
    for (element, value) in discretization.elements.iter().zip(per_element) {
        sums[element.surface as usize] += *value * element.area;
        areas[element.surface as usize] += element.area;
    }
    sums.iter()
        .zip(&areas)
        .map(|(s, a)| if *a > 0.0 { *s / *a } else { DVec3::ZERO })
        .collect()
}
