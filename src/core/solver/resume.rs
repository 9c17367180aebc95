//! Re-solving from an old solution: the energy-delta re-bake. Radiosity is linear in the light
//! the sources put on the elements, and progressive refinement converges from any state whose
//! books are right, so a solve can start from the converged solution of other sources (a light
//! made brighter, recoloured or moved, an emitter or an albedo changed) and shoot only the
//! difference — signed: where a light was dimmed or moved away, the difference is negative
//! power, shot like any other and taking back what the old light had put there.
//!
//! Per element j with albedo ρ_j the state keeps B_j = π L_j + ρ_j H_j and H_j, the light
//! already shot from it (ρ_j H_j − ΔB_j) and its unshot share ΔB_j. A change of the sources'
//! direct irradiance ΔE_j is received as new light is (H_j += ΔE_j, B_j += ρ_j ΔE_j,
//! ΔB_j += ρ_j ΔE_j); a change of albedo ρ_j → ρ'_j makes B_j = π L_j + ρ'_j H_j, and the light
//! the element should have reflected but did not, (ρ'_j − ρ_j) H_j, unshot. Shooting then
//! brings every ΔB back to within the tolerance; the result is the new sources' solution up to
//! that tolerance and the form factors' noise, as a fresh solve is.
//!
//! Data flow: [`Solver::state`] after a solve → [`SolverState`] (kept by the bake, see
//! `crate::bake::state`) → [`Solver::from_state`] on the same discretization, with the new
//! scene's albedos → [`Solver::change_sources`] with the old and new per-element direct light →
//! [`Solver::solve`].
//!
//! Limits: the discretization must be the one the state was solved on (the bake checks a hash of
//! it); the noise of the old shots stays in the solution (a re-bake is not bit-identical to a
//! fresh bake, only as close as two solves are).

use glam::DVec3;

use super::{EnergyBalance, Solver, SolverSettings};
use crate::core::patches::Discretization;
use crate::core::scene::Scene;

/// What a solve leaves behind that a later solve can resume from.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverState {
    /// Per element: albedo, B, H, its directly received part, and its unshot share ΔB.
    pub element_albedo: Vec<DVec3>,
    pub radiosity: Vec<DVec3>,
    pub irradiance: Vec<DVec3>,
    pub direct_irradiance: Vec<DVec3>,
    pub element_unshot: Vec<DVec3>,
    /// Per patch, its unshot radiosity.
    pub patch_unshot: Vec<DVec3>,
    /// Per surface, the emitted radiance L the state was solved with.
    pub surface_emission: Vec<DVec3>,
    pub energy: EnergyBalance,
    pub shots: usize,
    pub first_shot_power: Option<f64>,
    pub shots_by_level: Vec<usize>,
}

/// Per element, the direct irradiance the sources gave before and give now: from emitting
/// surfaces (exact, what [`Solver::replace_emission_with`] took) and from punctual lights (what
/// [`Solver::add_direct_irradiance`] took).
pub struct SourceChange<'a> {
    /// Per surface, the emitted radiance the state was solved with ([`SolverState::surface_emission`]).
    pub old_surface_emission: &'a [DVec3],
    pub old_emitters: &'a [DVec3],
    pub new_emitters: &'a [DVec3],
    pub old_lights: &'a [DVec3],
    pub new_lights: &'a [DVec3],
}

impl Solver {
    /// The state to resume from later (see the module docs); `None` while an emitter's own
    /// emission is still to be shot (a resumed solve would not know it), which never holds
    /// once [`Solver::replace_emission_with`] took it. Shots planned in a batch and not booked
    /// are not part of it: a solve resumed from it plans afresh.
    pub fn state(&self, scene: &Scene) -> Option<SolverState> {
        if self
            .books
            .patch_unshot_emitted
            .iter()
            .any(|e| *e != DVec3::ZERO)
        {
            return None;
        }
        Some(SolverState {
            element_albedo: self.element_albedo.clone(),
            radiosity: self.books.radiosity.clone(),
            irradiance: self.books.irradiance.clone(),
            direct_irradiance: self.books.direct_irradiance.clone(),
            element_unshot: self.books.element_unshot.clone(),
            patch_unshot: self.books.patch_unshot.clone(),
            surface_emission: scene.surfaces.iter().map(|s| s.emission).collect(),
            energy: self.energy,
            shots: self.shots,
            first_shot_power: self.first_shot_power,
            shots_by_level: self.shots_by_level.clone(),
        })
    }

    /// A solver on `discretization` (the one `state` was solved on) that resumes from `state`,
    /// with `scene`'s emission and `element_albedo` (one per element) taking the old ones'
    /// place: an emitter's own radiosity follows its new radiance, and a changed albedo's
    /// missing (or surplus) reflected light becomes unshot. Errors where the sizes disagree.
    pub fn from_state(
        scene: &Scene,
        discretization: Discretization,
        settings: SolverSettings,
        state: &SolverState,
        element_albedo: Vec<DVec3>,
    ) -> Result<Self, String> {
        let (elements, patches) = (discretization.elements.len(), discretization.patches.len());
        if !state.fits(&discretization, scene.surfaces.len()) || element_albedo.len() != elements {
            return Err(format!(
                "the saved solve does not fit this element mesh ({elements} elements, {patches} \
                 patches, {} surfaces)",
                scene.surfaces.len()
            ));
        }
        let mut solver = Solver::new(scene, discretization, settings);
        solver.books.radiosity = state.radiosity.clone();
        solver.books.irradiance = state.irradiance.clone();
        solver.books.direct_irradiance = state.direct_irradiance.clone();
        solver.books.element_unshot = state.element_unshot.clone();
        solver.books.patch_unshot = state.patch_unshot.clone();
        solver.books.patch_unshot_emitted = vec![DVec3::ZERO; patches];
        solver.energy = state.energy;
        solver.shots = state.shots;
        solver.resumed_shots = state.shots;
        solver.first_shot_power = state.first_shot_power;
        for (k, n) in state.shots_by_level.iter().enumerate() {
            if let Some(level) = solver.shots_by_level.get_mut(k) {
                *level = *n;
            }
        }
        solver.element_albedo = state.element_albedo.clone();
        solver.signed = true;
        let pi = std::f64::consts::PI;
        let (elements, patches) = (
            &solver.discretization.elements,
            &solver.discretization.patches,
        );
        for (j, element) in elements.iter().enumerate() {
            let surface = element.surface as usize;
            let (old_rho, new_rho) = (solver.element_albedo[j], element_albedo[j]);
            // An emitter's own radiosity, πL, follows its new radiance (it is displayed, never
            // shot: exact direct light took its place).
            solver.books.radiosity[j] +=
                (scene.surfaces[surface].emission - state.surface_emission[surface]) * pi;
            if old_rho != new_rho {
                let change = (new_rho - old_rho) * solver.books.irradiance[j];
                solver.books.radiosity[j] += change;
                solver.books.element_unshot[j] += change;
                let p = element.patch as usize;
                solver.books.patch_unshot[p] += change * (element.area / patches[p].area);
                solver.energy.unshot += change * element.area;
                solver.energy.absorbed -= change * element.area;
            }
        }
        solver.element_albedo = element_albedo;
        Ok(solver)
    }

    /// Takes the sources' change of direct light on the elements (see the module docs): the
    /// difference is received, reflected and left unshot, signed, and the books follow — the
    /// emitters' emitted power is the new scene's, what of it lands nowhere escaped, and the
    /// punctual lights' landed power counts as emitted, as in a fresh solve.
    pub fn change_sources(&mut self, scene: &Scene, change: &SourceChange) {
        let n = self.books.irradiance.len();
        assert!(
            [
                change.old_emitters.len(),
                change.new_emitters.len(),
                change.old_lights.len(),
                change.new_lights.len(),
            ]
            .iter()
            .all(|&k| k == n),
            "one value per element"
        );
        self.books_changed();
        let old_power = emitter_power(&self.discretization, |s| change.old_surface_emission[s]);
        let new_power = emitter_power(&self.discretization, |s| scene.surfaces[s].emission);
        let (mut landed_emitters, mut landed_lights) = (DVec3::ZERO, DVec3::ZERO);
        for j in 0..n {
            let element = &self.discretization.elements[j];
            let from_emitters = change.new_emitters[j] - change.old_emitters[j];
            let from_lights = change.new_lights[j] - change.old_lights[j];
            let e = from_emitters + from_lights;
            if e == DVec3::ZERO {
                continue;
            }
            let rho = self.element_albedo[j];
            self.books
                .receive_direct_at(&self.discretization, j, e, rho);
            self.energy.unshot += rho * e * element.area;
            self.energy.absorbed += (DVec3::ONE - rho) * e * element.area;
            landed_emitters += from_emitters * element.area;
            landed_lights += from_lights * element.area;
        }
        self.energy.emitted += (new_power - old_power) + landed_lights;
        self.energy.escaped += (new_power - old_power) - landed_emitters;
    }
}

/// The power the emitting surfaces emit over `discretization`'s patches, Σ π L A, with
/// `emission` the radiance of each surface.
pub fn emitter_power(discretization: &Discretization, emission: impl Fn(usize) -> DVec3) -> DVec3 {
    let pi = std::f64::consts::PI;
    discretization
        .patches
        .iter()
        .map(|p| emission(p.surface as usize) * pi * p.area)
        .sum()
}

impl SolverState {
    /// Whether the state's arrays have the sizes of `discretization` and of a scene of
    /// `surfaces` surfaces.
    pub fn fits(&self, discretization: &Discretization, surfaces: usize) -> bool {
        let n = discretization.elements.len();
        [
            self.element_albedo.len(),
            self.radiosity.len(),
            self.irradiance.len(),
            self.direct_irradiance.len(),
            self.element_unshot.len(),
        ]
        .iter()
        .all(|&k| k == n)
            && self.patch_unshot.len() == discretization.patches.len()
            && self.surface_emission.len() == surfaces
    }
}
