//! Progressive refinement radiosity (Cohen, Chen, Wallace & Greenberg 1988, "A Progressive
//! Refinement Approach to Fast Radiosity Image Generation").
//!
//! Each shot takes the patch i with the largest unshot power ΔB_i A_i, computes its form factors to
//! every element j (patch-to-element, averaged over stratified shooting points), and distributes:
//!   ΔB_j += ρ_j ΔB_i F_ij A_i / A_j          (reciprocity: F_ji = F_ij A_i / A_j)
//! Each element's gain joins its patch's unshot radiosity; then ΔB_i = 0 (less what the patch
//! received since its form factors were computed, in a batch: [`Solver::solve`]). Per channel, RGB.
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
//! Determinism: each batch's patches are a pure function of the state (ties to the lower index),
//! the shots of a batch a run stopped in are booked first when it resumes, the projectors are
//! deterministic per seed, and every sum runs in a fixed order, so the result is byte-identical
//! whatever rayon's thread count, and whether a solve runs through or stops and resumes
//! (previews).

use glam::DVec3;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::ops::ControlFlow;

use crate::core::formfactor::area::{AreaSampling, area_form_factors};
use crate::core::formfactor::{Projector, ReceiverSet, ShotLoss, SparseFormFactors, mix_seed};
use crate::core::geometry::{Placement, newell};
use crate::core::patches::Discretization;
use crate::core::scene::Scene;
use crate::core::sealing::{point_is_sealed, sealing_gap};
use element_books::{ElementBooks, Unshot};
use queue::PowerQueue;

mod books;
mod element_books;
mod layers;
mod queue;
mod resume;
mod settings;

pub use books::{EnergyBalance, Progress, Solution, StopReason};
pub use layers::layer_sum;
pub use resume::{SolverState, SourceChange, emitter_power};
pub use settings::SolverSettings;
pub(crate) use settings::yes;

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
    /// The shots of the batch the last run stopped in, not yet booked: the next run books them
    /// first, so that stopping and resuming shoots what running through would. Anything else
    /// that changes the books drops them ([`Solver::books_changed`]).
    pending: VecDeque<PlannedShot>,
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
            pending: VecDeque::new(),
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
        self.books_changed();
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
        self.books_changed();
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
        self.books_changed();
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
    ///
    /// Shots go in batches ([`SolverSettings::batch_shots`]): the batch's patches are the
    /// brightest at its start, their form factors are computed in parallel for the unshot light
    /// each holds then (it sets the shooting density and resolution), and the shots are then
    /// booked one after the other, each taking that light. What an earlier shot of the batch
    /// gives a later one's patch stays unshot for a later batch: shot at once, it would leave
    /// from where the patch's earlier light was, not from where it landed, an error of place
    /// that no later shot undoes (on tests/solver.rs's uniform closed box, booked as planned,
    /// the largest element error is 0.40% in batches of 8 against 0.35% one shot at a time;
    /// `--nocapture` prints them). The stop tests run before every booked shot, as in a
    /// one-at-a-time solve; the shots of a batch a run stops in are kept and booked first by the
    /// next run (`pending`).
    pub fn solve(&mut self, mut on_shot: impl FnMut(&Progress) -> ControlFlow<()>) -> Solution {
        let emitted = self.energy.emitted.element_sum();
        let batch_size = self.settings.batch_for(self.discretization.patches.len());
        let mut queue =
            PowerQueue::new((0..self.discretization.patches.len()).map(|i| self.patch_power(i)));
        let stop_before_shot = |solver: &Self, queue: &PowerQueue| {
            if solver.converged(queue, emitted) {
                Some(StopReason::Converged)
            } else if solver.shots - solver.resumed_shots >= solver.settings.max_shots {
                Some(StopReason::ShotCap)
            } else {
                None
            }
        };
        let stop = 'solve: loop {
            if self.pending.is_empty() {
                if let Some(stop) = stop_before_shot(self, &queue) {
                    break stop;
                }
                let left = self.settings.max_shots - (self.shots - self.resumed_shots);
                // The brightest always, the others only where they hold power.
                let batch: Vec<usize> = queue
                    .brightest(batch_size.min(left))
                    .into_iter()
                    .enumerate()
                    .filter(|(k, (power, _))| *k == 0 || *power > 0.0)
                    .map(|(_, (_, patch))| patch)
                    .collect();
                if batch.is_empty() {
                    // No patches: nothing can ever be shot.
                    break StopReason::Converged;
                }
                let planned = self.plan_shots(&batch);
                self.pending.extend(planned);
            } else if let Some(stop) = stop_before_shot(self, &queue) {
                break stop;
            }
            while let Some(shot) = self.pending.pop_front() {
                let patch = shot.patch;
                self.book_shot(shot, &mut queue);
                let progress = Progress {
                    shots: self.shots,
                    patch,
                    unshot_fraction: self.unshot_magnitude(&queue) / emitted,
                    energy: self.energy,
                };
                if on_shot(&progress).is_break() {
                    break 'solve StopReason::Cancelled;
                }
                if !self.pending.is_empty()
                    && let Some(stop) = stop_before_shot(self, &queue)
                {
                    break 'solve stop;
                }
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

    /// Whether the unshot power is down to `convergence` × `emitted`. For a signed solve the
    /// queue's total decides unless it lies so near the threshold that summing the patches in
    /// order (rounded differently, by at most about P ε of the total) might decide otherwise;
    /// then that sum decides, so the stop is the same shot as with one patch summed after
    /// another.
    fn converged(&self, queue: &PowerQueue, emitted: f64) -> bool {
        let threshold = self.settings.convergence * emitted;
        let unshot = self.unshot_magnitude(queue);
        if !self.signed || (unshot - threshold).abs() > 1e-9 * unshot.max(threshold) {
            return unshot <= threshold;
        }
        let in_order: f64 = (0..self.discretization.patches.len())
            .map(|i| self.patch_power(i))
            .sum();
        in_order <= threshold
    }

    /// The unshot power the convergence test weighs, channels summed: the books' own where it
    /// cannot be negative; for a signed solve the sum of its magnitudes over patches and
    /// channels (positive and negative power left would otherwise cancel in the books), which
    /// `queue` keeps.
    fn unshot_magnitude(&self, queue: &PowerQueue) -> f64 {
        if self.signed {
            queue.total()
        } else {
            self.energy.unshot.element_sum()
        }
    }

    /// Patch `patch`'s unshot power as the one number shots are chosen and resolved by,
    /// channels summed: its magnitude for a signed solve, whichever its sign.
    fn patch_power(&self, patch: usize) -> f64 {
        let unshot = self.books.patch_unshot[patch];
        let radiosity = if self.signed {
            unshot.abs().element_sum()
        } else {
            unshot.element_sum()
        };
        radiosity * self.discretization.patches[patch].area
    }

    /// The form factors of the next shots, from `patches` in that order, computed in parallel
    /// (see [`Solver::solve`]); each shot's seed is its index among all shots, and its resolution
    /// follows the power its patch holds now.
    fn plan_shots(&mut self, patches: &[usize]) -> Vec<PlannedShot> {
        let levels: Vec<u32> = patches
            .iter()
            .map(|&i| {
                // A signed shot's resolution follows the power it moves, whichever its sign.
                let shot_power = self.books.patch_unshot[i] * self.discretization.patches[i].area;
                let power = if self.signed {
                    shot_power.abs().element_sum()
                } else {
                    shot_power.element_sum()
                };
                let first = *self.first_shot_power.get_or_insert(power);
                self.settings.level_for(power, first)
            })
            .collect();
        let settings = self.settings;
        for &level in &levels {
            self.projectors[level as usize]
                .get_or_insert_with(|| settings.projector_at_level(level));
        }
        let this = &*self;
        if let [patch] = patches {
            // On the calling thread: a pool hop per shot costs more than a weak shot.
            return vec![this.plan_shot(*patch, levels[0], this.shots)];
        }
        patches
            .par_iter()
            .zip(&levels)
            .enumerate()
            .map(|(k, (&patch, &level))| this.plan_shot(patch, level, this.shots + k))
            .collect()
    }

    /// The form factors of shot number `shot` from patch `patch_index` at resolution `level`.
    fn plan_shot(&self, patch_index: usize, level: u32, shot: usize) -> PlannedShot {
        let patch = &self.discretization.patches[patch_index];
        let taken = self.books.unshot_of(&self.discretization, patch_index);
        let layers_taken = self
            .layers
            .iter()
            .map(|books| books.unshot_of(&self.discretization, patch_index))
            .collect();
        let shot_radiosity = taken.radiosity;
        let settings = &self.settings;
        let seed = mix_seed(settings.seed, shot as u64);
        let projector = self.projectors[level as usize]
            .as_ref()
            .expect("plan_shots builds every level's projector");
        // The patch shoots its power spread as its elements' unshot radiosity is (each shooting
        // and near-field point weighs the density of the element under it), and never from
        // where it is sealed (`crate::core::sealing`): rays from under a light panel or inside a
        // bottomless box all end on the backs of the surfaces that seal the point, and with
        // them the power. (Cornell box, 0.25 m patches: 1.3% of the emitted power was lost so.)
        let members =
            patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
        let elements = &self.discretization.elements[members];
        let unshot = &taken.elements;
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
        // A cluster of pieces of several surfaces (see below) tests each point for sealing
        // against the surface of the element under it: that surface's own face, just behind
        // the point, does not seal it.
        let one_surface = elements.iter().all(|e| e.surface == surface);
        let density = |x: DVec3| -> f64 {
            let under = (by_element || !one_surface).then(|| element_under(elements, x));
            let own = match under {
                Some(k) if !one_surface => elements[k].surface,
                _ => surface,
            };
            if point_is_sealed(x, normal, own, receivers, gap) {
                0.0
            } else if let Some(k) = under.filter(|_| by_element) {
                (sign * unshot[k].element_sum()).max(0.0)
            } else {
                1.0
            }
        };
        // The density under a point is its element's where the elements tile the shooting
        // polygon: a surface's patch, or a cluster of coplanar pieces shooting from the
        // rectangle they tile. A cluster of facets shoots from one of them standing in for all
        // (see `Discretization::uniform`): its elements do not lie on that polygon, so it shoots
        // uniformly.
        let tiled = one_surface
            || ((0.5 * newell(&patch.vertices).length() - patch.area).abs() <= 1e-6 * patch.area
                && elements
                    .iter()
                    .all(|e| e.normal.dot(patch.normal) >= 1.0 - 1e-9));
        let density: Option<&(dyn Fn(DVec3) -> f64 + Sync)> = tiled.then_some(&density);
        let (form_factors, loss) = area_form_factors(
            projector.as_ref(),
            &patch.vertices,
            Some(patch.surface),
            &self.receivers,
            &AreaSampling {
                points: settings.shooting_points,
                near_field_points: settings.near_field_points_at_level(level),
                reciprocal_near_field: settings.reciprocal_near_field,
            },
            if settings.jitter {
                Placement::Jittered(mix_seed(seed, 0x717))
            } else {
                Placement::Centroid
            },
            density,
            seed,
        );
        PlannedShot {
            patch: patch_index,
            level,
            taken,
            layers_taken,
            form_factors,
            loss,
        }
    }

    /// Drops the pending shots (see the field): their form factors were computed for books that
    /// are no longer there.
    pub(super) fn books_changed(&mut self) {
        self.pending.clear();
    }

    /// Books a planned shot: the unshot light it took goes along its form factors. `queue`
    /// follows the patches whose power changed: the shooter's and its receivers'.
    fn book_shot(&mut self, shot: PlannedShot, queue: &mut PowerQueue) {
        let PlannedShot {
            patch: patch_index,
            level,
            taken,
            layers_taken,
            form_factors,
            loss,
        } = shot;
        self.shots_by_level[level as usize] += 1;
        let shot_power = self.books.shoot(
            &self.discretization,
            &self.element_albedo,
            patch_index,
            &taken,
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
        self.shoot_layers(patch_index, &layers_taken, &form_factors);
        self.shots += 1;
        queue.set(patch_index, self.patch_power(patch_index));
        // Hits come in element order, and a patch's elements are consecutive.
        let mut last = None;
        for (j, _) in form_factors.iter() {
            let patch = self.discretization.elements[j as usize].patch as usize;
            if last != Some(patch) {
                queue.set(patch, self.patch_power(patch));
                last = Some(patch);
            }
        }
    }
}

/// A shot whose form factors are computed and not yet booked.
struct PlannedShot {
    patch: usize,
    level: u32,
    /// The unshot light the form factors were computed for, which the shot takes.
    taken: Unshot,
    /// Each layer's share of it.
    layers_taken: Vec<Unshot>,
    form_factors: SparseFormFactors,
    loss: ShotLoss,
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
