//! The solve phase: per-element direct light, then progressive refinement of the reflected
//! light ([`crate::core::solver`]), with previews; adaptive bakes solve, mark and split
//! ([`crate::core::refine`]) until nothing is marked or the budget or the passes run out.
//!
//! Data flow: an [`ElementMesh`] → per element its direct light (the mean over its stratified
//! points, exact per point) → [`Solver`] → a [`SolvedPass`]: the solver with its final mesh and
//! albedos, the solution, and what the texels' field needs from it ([`SolvedPass::field`]).
//!
//! A pass that will be refined again only needs the solution well enough to see where light
//! changes: it converges to ten times the final tolerance, at the configured weak-shot floor;
//! only the final mesh's solve takes the floor its finest elements ask for
//! ([`BakeSettings::solver_for`]): raising it in every pass solved the furnished room's adaptive
//! bakes twice as long for no accuracy on the whole (docs/studies/adaptive.md).

use glam::DVec3;
use rayon::prelude::*;
use std::ops::ControlFlow;
use std::time::Instant;

use super::direct::element_direct_mean;
use super::state::{BakeState, mesh_hash};
use super::subdivide::ElementMesh;
use super::surfaces::element_albedo;
use super::texels::{PlannedTexel, TexelPlans};
use super::{
    BakeContext, BakeError, BakeMode, BakeProgress, BakeReport, BakeSettings, DirectLighting,
    Phase, RefinementPass,
};
use crate::core::field::ElementField;
use crate::core::geometry::{Placement, stratified_points};
use crate::core::patches::Discretization;
use crate::core::refine::{AdaptiveMesh, DirectCheck, Reason};
use crate::core::sealing::{point_is_sealed, sealed_fractions};
use crate::core::solver::{
    Solution, Solver, SolverSettings, SourceChange, StopReason, emitter_power, layer_sum,
};

/// The progress callback, as the phases share it.
pub(crate) type OnProgress<'p> = dyn FnMut(BakeProgress) -> ControlFlow<()> + 'p;

/// What a solve starts from: a new element mesh, a solve to finish at another tolerance, or
/// the kept state of an earlier bake on the same mesh ([`super::state`]).
enum PassStart<'s> {
    Mesh(Discretization),
    Resume(Box<SolvedPass>),
    State(Discretization, &'s BakeState),
}

/// One solve's outcome: the solver, its solution, the elements' sealed fractions when a
/// preview or element-borne direct light needed them, and each element's direct irradiance
/// from punctual lights.
pub(crate) struct SolvedPass {
    pub solver: Solver,
    pub solution: Solution,
    pub sealed: Option<Vec<f64>>,
    pub from_lights: Vec<DVec3>,
    /// Each element's direct irradiance from emitting surfaces (what a re-bake compares).
    pub from_emitters: Vec<DVec3>,
    /// In a layered bake, per layer its part of `from_lights`; empty otherwise.
    pub layer_lights: Vec<Vec<DVec3>>,
}

/// Per element, what the texels interpolate: the reflected light when direct light is exact
/// per texel; with [`DirectLighting::Elements`] all of it, less the punctual lights' direct
/// light in [`BakeMode::Indirect`] (Bevy draws that at runtime).
pub(crate) fn field_values(
    solution: &Solution,
    from_lights: &[DVec3],
    settings: &BakeSettings,
) -> Vec<DVec3> {
    match (settings.direct_light, settings.mode) {
        (DirectLighting::Texels, _) => indirect_part(solution),
        (DirectLighting::Elements, BakeMode::Full) => solution.irradiance.clone(),
        (DirectLighting::Elements, BakeMode::Indirect) => solution
            .irradiance
            .iter()
            .zip(from_lights)
            .map(|(h, l)| (*h - *l).max(DVec3::ZERO))
            .collect(),
    }
}

/// Per element, the irradiance that did not come straight from a light: what the field
/// interpolates when direct light is exact per texel.
pub(crate) fn indirect_part(solution: &Solution) -> Vec<DVec3> {
    solution
        .irradiance
        .iter()
        .zip(&solution.direct_irradiance)
        .map(|(h, d)| (*h - *d).max(DVec3::ZERO))
        .collect()
}

impl SolvedPass {
    /// The field the texels read: the elements' [`field_values`] made continuous over each
    /// surface, with the elements' sealed fractions (computed now, and kept for the probes,
    /// where no preview or element-borne direct light needed them during the solve).
    pub fn field(&mut self, ctx: &BakeContext) -> ElementField {
        let s = ctx.surfaces;
        let elements = &self.solver.discretization().elements;
        let sealed = self
            .sealed
            .get_or_insert_with(|| sealed_fractions(elements, &s.geometry, s.gap));
        ElementField::new(
            self.solver.discretization(),
            ctx.surfaces.scene.surfaces.len(),
            &field_values(&self.solution, &self.from_lights, ctx.settings),
            sealed,
            ctx.settings.field_rule(),
        )
    }

    /// Layer `layer`'s field ([`super::layers`]), after [`Self::field`] (whose sealed fractions
    /// it shares).
    pub fn layer_field(&self, ctx: &BakeContext, layer: usize) -> ElementField {
        // Guided by the whole's values, so the layers' fields sum to the whole's.
        let solution = self.solver.layer_solution(layer, self.solution.stop);
        ElementField::guided(
            self.solver.discretization(),
            ctx.surfaces.scene.surfaces.len(),
            &field_values(&solution, &self.layer_lights[layer], ctx.settings),
            Some(&field_values(
                &self.solution,
                &self.from_lights,
                ctx.settings,
            )),
            self.sealed.as_deref().unwrap_or_default(),
            ctx.settings.field_rule(),
        )
    }
}

/// Solves `mesh` to the final tolerance (refining it first where it is adaptive), resuming
/// from `previous` where it was solved on the same mesh; the books, the seconds and whether it
/// resumed (or why not) go to `report`.
pub(crate) fn solve(
    ctx: &BakeContext,
    mesh: ElementMesh,
    texels: &TexelPlans,
    previous: Option<&BakeState>,
    on_progress: &mut OnProgress,
    report: &mut BakeReport,
) -> Result<SolvedPass, BakeError> {
    let settings = ctx.settings;
    let mut passes = Passes {
        ctx,
        texels,
        on_progress,
        direct_seconds: 0.0,
        solve_seconds: 0.0,
        full_bake_reason: None,
    };
    let (solved, mesh) = match mesh {
        ElementMesh::Uniform(discretization) => {
            let solver_settings = settings.solver_for(&discretization);
            let surfaces = ctx.surfaces.scene.surfaces.len();
            let start = match previous {
                Some(state)
                    if state.mesh_hash == mesh_hash(&discretization)
                        && state.fits(&discretization, surfaces) =>
                {
                    report.resumed_from_state = true;
                    PassStart::State(discretization, state)
                }
                Some(_) => {
                    report.full_bake_reason = Some(
                        "the element mesh differs from the one the kept state was solved on \
                         (geometry, units or subdivision changed): a full bake"
                            .into(),
                    );
                    PassStart::Mesh(discretization)
                }
                None => PassStart::Mesh(discretization),
            };
            let solved = passes.pass(start, solver_settings)?;
            (solved, None)
        }
        ElementMesh::Adaptive(mut mesh) => {
            if previous.is_some() {
                report.full_bake_reason = Some(
                    "an adaptive element mesh follows the light it was refined for: a full bake"
                        .into(),
                );
            }
            let solved = refine(&mut passes, &mut mesh, report)?;
            (solved, Some(mesh))
        }
    };
    let solution = &solved.solution;
    report.elements = solution.radiosity.len();
    report.uniform_equivalent_elements = mesh.as_ref().map(AdaptiveMesh::uniform_equivalent);
    if let Some(mesh) = &mesh {
        report.skipped = mesh.skipped;
    }
    if let Some(reason) = passes.full_bake_reason.take() {
        report.resumed_from_state = false;
        report.full_bake_reason = Some(reason);
    }
    report.seconds.direct += passes.direct_seconds;
    report.seconds.solve = passes.solve_seconds;
    // The shots this bake shot (a resumed solve counts on from its state's).
    report.shots = solution.shots - solved.solver.resumed_shots();
    report.shots_by_resolution = solved.solver.shots_by_level().to_vec();
    report.weak_shot_resolution = solved.solver.settings().weak_shot_resolution;
    report.stop = Some(solution.stop);
    report.energy = solution.energy;
    report.energy_relative_error = solution.energy.relative_error();
    let emitted = solution.energy.emitted.element_sum();
    report.unshot_fraction = if emitted > 0.0 {
        solution.energy.unshot.element_sum() / emitted
    } else {
        0.0
    };
    Ok(solved)
}

/// Adaptive: solve, mark, split, until nothing is marked or the budget or the passes run out.
fn refine(
    passes: &mut Passes,
    mesh: &mut AdaptiveMesh,
    report: &mut BakeReport,
) -> Result<SolvedPass, BakeError> {
    let (ctx, settings) = (passes.ctx, passes.ctx.settings);
    let surface_count = ctx.surfaces.scene.surfaces.len();
    let nodal_rule = settings.field_rule();
    let exact =
        |point: DVec3, normal: DVec3, surface: u32| ctx.direct_in_mode(point, normal, surface);
    let mut done = 0;
    loop {
        let refining = done < settings.refinement.passes;
        let discretization = mesh.discretization.clone();
        if !refining {
            let solver_settings = settings.solver_for(&discretization);
            return passes.pass(PassStart::Mesh(discretization), solver_settings);
        }
        let solver_settings = SolverSettings {
            convergence: (settings.solver.convergence * 10.0).min(0.05),
            ..settings.solver
        };
        let pass = passes.pass(PassStart::Mesh(discretization), solver_settings)?;
        let solution = &pass.solution;
        // Refinement follows what the texels will interpolate; with exact per-texel direct
        // light an emitter's own light is no visibility source either.
        let direct_field = (settings.direct_light == DirectLighting::Elements).then(|| {
            let direct_part: Vec<DVec3> = solution
                .direct_irradiance
                .iter()
                .zip(&pass.from_lights)
                .map(|(d, l)| match settings.mode {
                    BakeMode::Full => *d,
                    BakeMode::Indirect => (*d - *l).max(DVec3::ZERO),
                })
                .collect();
            ElementField::new(
                pass.solver.discretization(),
                surface_count,
                &direct_part,
                &[],
                nodal_rule,
            )
        });
        let marks = mesh.mark(
            &ctx.surfaces.scene,
            &field_values(solution, &pass.from_lights, settings),
            &solution.radiosity,
            direct_field.as_ref().map(|field| DirectCheck {
                field,
                exact: &exact,
            }),
        );
        // Spread what is left of the budget over the passes left, so refinement can go
        // deep where it matters instead of one level everywhere.
        let left = settings.refinement.passes - done;
        let pass_limit = settings
            .refinement
            .max_elements
            .saturating_sub(mesh.element_count())
            .div_ceil(left as usize);
        let split = mesh.split(&marks, pass_limit);
        report.refinement.push(RefinementPass {
            elements: solution.radiosity.len(),
            shots: solution.shots,
            gradient: marks.count(Reason::Gradient),
            visibility: marks.count(Reason::Visibility),
            direct: marks.count(Reason::Direct),
            split,
            ..Default::default()
        });
        done += 1;
        if split > 0 {
            continue;
        }
        // Nothing left to split: this mesh is the result, but its solve stopped at the
        // looser tolerance of a pass meant to be refined (ending there left early-stopping
        // adaptive bakes about 1% too dark), and at the configured weak-shot floor. It
        // resumes to the final tolerance, or solves again where its elements raise the
        // floor: the weak shots already shot would keep their noise.
        let final_settings = settings.solver_for(pass.solver.discretization());
        if final_settings.weak_shot_resolution == pass.solver.settings().weak_shot_resolution {
            return passes.pass(PassStart::Resume(Box::new(pass)), final_settings);
        }
        let discretization = pass.solver.discretization().clone();
        return passes.pass(PassStart::Mesh(discretization), final_settings);
    }
}

/// A solver ready to shoot, the elements' sealed fractions (where computed), their direct
/// light from punctual lights and from emitters, and in a layered bake each layer's light from
/// punctual lights.
type Started = (
    Solver,
    Option<Vec<f64>>,
    Vec<DVec3>,
    Vec<DVec3>,
    Vec<Vec<DVec3>>,
);

/// A re-bake resumes at most this many times in a row from resumed states: each resume keeps
/// the old shots' noise and adds its own.
pub const MAX_CHAINED_RESUMES: u32 = 8;

/// A resumed solve's emitted power may fall to this share of the state's at least: below it the
/// old shots' noise, and the tolerance set by the old power, would outweigh the new light.
pub const LEAST_RESUMED_POWER: f64 = 0.1;

/// Why `state` cannot be resumed for the new sources (`from_lights`, and `scene`'s emission),
/// if it cannot.
fn resume_refused(
    state: &BakeState,
    scene: &crate::core::scene::Scene,
    discretization: &Discretization,
    from_lights: &[DVec3],
) -> Option<String> {
    if state.resumes >= MAX_CHAINED_RESUMES {
        return Some(format!(
            "the kept state was itself resumed {} times in a row: a full bake, so old shots' \
             noise does not pile up",
            state.resumes
        ));
    }
    let emitters = emitter_power(discretization, |s| scene.surfaces[s].emission);
    let lights: DVec3 = from_lights
        .iter()
        .zip(&discretization.elements)
        .map(|(e, element)| *e * element.area)
        .sum();
    let new = (emitters + lights).element_sum();
    let old = state.solver.energy.emitted.element_sum();
    // NaN (no light before or now) counts as fallen.
    let kept = new >= LEAST_RESUMED_POWER * old;
    (!kept).then(|| {
        format!(
            "the emitted power fell to {:.1}% of the kept state's (below {}%): a full bake",
            100.0 * new / old,
            100.0 * LEAST_RESUMED_POWER
        )
    })
}

/// The solves of one bake, and their seconds.
struct Passes<'a, 'p> {
    ctx: &'a BakeContext<'a>,
    texels: &'a TexelPlans,
    on_progress: &'a mut OnProgress<'p>,
    direct_seconds: f64,
    solve_seconds: f64,
    /// Why a state given to resume from was not used after all.
    full_bake_reason: Option<String>,
}

impl Passes<'_, '_> {
    /// One solve on one element mesh: per-element direct light, then progressive refinement
    /// with previews.
    fn pass(
        &mut self,
        start: PassStart,
        solver_settings: SolverSettings,
    ) -> Result<SolvedPass, BakeError> {
        let (mut solver, sealed, from_lights, from_emitters, layer_lights) = match start {
            PassStart::Mesh(discretization) => {
                let clock = Instant::now();
                let solved = self.start(discretization, solver_settings, None)?;
                self.direct_seconds += clock.elapsed().as_secs_f64();
                solved
            }
            PassStart::State(discretization, state) => {
                let clock = Instant::now();
                let solved = self.start(discretization, solver_settings, Some(state))?;
                self.direct_seconds += clock.elapsed().as_secs_f64();
                solved
            }
            PassStart::Resume(pass) => {
                let SolvedPass {
                    mut solver,
                    sealed,
                    from_lights,
                    from_emitters,
                    layer_lights,
                    ..
                } = *pass;
                solver.set_convergence(solver_settings.convergence);
                (solver, sealed, from_lights, from_emitters, layer_lights)
            }
        };
        let _ = (self.on_progress)(BakeProgress::Phase(Phase::Solve));
        let clock = Instant::now();
        let solution = self.shoot(&mut solver, sealed.as_deref(), &from_lights)?;
        self.solve_seconds += clock.elapsed().as_secs_f64();
        Ok(SolvedPass {
            solver,
            solution,
            sealed,
            from_lights,
            from_emitters,
            layer_lights,
        })
    }

    /// A solver on `discretization` with the elements' albedos and direct light: its sealed
    /// fractions where previews or element-borne direct light need them, and each element's
    /// direct light from punctual lights and from emitters. From `previous` (solved on the same
    /// mesh) it resumes that solve and takes only the change of albedo and direct light
    /// ([`crate::core::solver::SolverState`]).
    fn start(
        &mut self,
        discretization: Discretization,
        solver_settings: SolverSettings,
        previous: Option<&BakeState>,
    ) -> Result<Started, BakeError> {
        let (ctx, settings) = (self.ctx, self.ctx.settings);
        let s = ctx.surfaces;
        let element_albedo =
            element_albedo(ctx.scene, &s.scene, &s.sources, &discretization, settings);
        let sealed = self.element_sealed(&discretization);
        if !ctx.layer_direct.is_empty() {
            if previous.is_some() && self.full_bake_reason.is_none() {
                self.full_bake_reason =
                    Some("a layered bake keeps no state to resume from: a full bake".into());
            }
            return Ok(self.start_layered(discretization, solver_settings, element_albedo, sealed));
        }
        let (from_emitters, from_lights) =
            self.element_sources(&discretization, sealed.as_deref(), ctx.direct);
        let refused = previous
            .and_then(|state| resume_refused(state, &s.scene, &discretization, &from_lights));
        let previous = previous.filter(|_| refused.is_none());
        if refused.is_some() {
            self.full_bake_reason = refused;
        }
        let mut solver = match previous {
            Some(state) => Solver::from_state(
                &s.scene,
                discretization,
                solver_settings,
                &state.solver,
                element_albedo,
            )
            .map_err(BakeError::Settings)?,
            None => {
                let mut solver = Solver::new(&s.scene, discretization, solver_settings);
                solver.set_element_albedo(element_albedo);
                solver
            }
        };
        match previous {
            Some(state) => solver.change_sources(
                &s.scene,
                &SourceChange {
                    old_surface_emission: &state.solver.surface_emission,
                    old_emitters: &state.from_emitters,
                    new_emitters: &from_emitters,
                    old_lights: &state.from_lights,
                    new_lights: &from_lights,
                },
            ),
            None => {
                solver.replace_emission_with(&from_emitters);
                solver.add_direct_irradiance(&from_lights);
            }
        }
        Ok((solver, sealed, from_lights, from_emitters, Vec::new()))
    }

    /// [`Self::start`] for a layered bake ([`super::layers`]): each layer's direct light on the
    /// elements from its own view of the direct light, the whole their sum; never resumed
    /// from a kept state (a change of brightness reweighs the layers instead,
    /// [`super::reweigh`]).
    fn start_layered(
        &mut self,
        discretization: Discretization,
        solver_settings: SolverSettings,
        element_albedo: Vec<DVec3>,
        sealed: Option<Vec<f64>>,
    ) -> Started {
        let ctx = self.ctx;
        let s = ctx.surfaces;
        let (layer_emitters, layer_lights): (Vec<Vec<DVec3>>, Vec<Vec<DVec3>>) = ctx
            .layer_direct
            .iter()
            .map(|view| self.element_sources(&discretization, sealed.as_deref(), view))
            .unzip();
        let n = discretization.elements.len();
        let (from_emitters, from_lights) =
            (layer_sum(&layer_emitters, n), layer_sum(&layer_lights, n));
        let layers = ctx.layer_direct.len();
        let mut solver = Solver::new(&s.scene, discretization, solver_settings);
        solver.set_element_albedo(element_albedo);
        let plan = ctx.layer_plan.expect("a layered bake has its plan");
        solver.split_into_layers(&s.scene, layers, &|surface| plan.surface_layer(surface));
        solver.replace_emission_with_layers(&layer_emitters);
        solver.add_direct_irradiance_layers(&layer_lights);
        (solver, sealed, from_lights, from_emitters, layer_lights)
    }

    /// The elements' sealed fractions where previews or element-borne direct light need them:
    /// the field shows an element's value / (1 − sealed fraction), so its direct light must be
    /// the mean over the same open part (kept for the previews' and the result's fields).
    fn element_sealed(&self, discretization: &Discretization) -> Option<Vec<f64>> {
        let (s, settings) = (self.ctx.surfaces, self.ctx.settings);
        (settings.preview_every_shots > 0 || settings.direct_light == DirectLighting::Elements)
            .then(|| sealed_fractions(&discretization.elements, &s.geometry, s.gap))
    }

    /// Per element of `discretization`, the light `direct` gives it from emitters and from
    /// punctual lights (`sealed`: its sealed fractions, where computed).
    fn element_sources(
        &self,
        discretization: &Discretization,
        sealed: Option<&[f64]>,
        direct: &super::direct::DirectLight,
    ) -> (Vec<DVec3>, Vec<DVec3>) {
        let (ctx, settings) = (self.ctx, self.ctx.settings);
        let s = ctx.surfaces;
        let points = settings.solver.shooting_points.max(4);
        discretization
            .elements
            .par_iter()
            .enumerate()
            .map(|(j, e)| {
                let at = |point: DVec3| {
                    let d = direct.at(point, e.normal, e.surface);
                    (d.emitters, d.lights)
                };
                match (sealed, settings.direct_light) {
                    (Some(sealed), DirectLighting::Elements) => {
                        element_direct_mean(e.vertices(), points, sealed[j], &at, &|point| {
                            point_is_sealed(point, e.normal, e.surface, &s.geometry, s.gap)
                        })
                    }
                    // Per-texel direct light: the elements' own only feeds the light they
                    // reflect, where the coarse quadrature's error is second order.
                    _ => stratified_points(e.vertices(), points, Placement::Centroid)
                        .iter()
                        .fold((DVec3::ZERO, DVec3::ZERO), |sum, w| {
                            let (emitters, lights) = at(w.position);
                            (sum.0 + emitters * w.weight, sum.1 + lights * w.weight)
                        }),
                }
            })
            .unzip()
    }

    /// Progressive refinement to the solver's tolerance, a preview every
    /// `preview_every_shots` shots.
    fn shoot(
        &mut self,
        solver: &mut Solver,
        sealed: Option<&[f64]>,
        from_lights: &[DVec3],
    ) -> Result<Solution, BakeError> {
        let settings = self.ctx.settings;
        loop {
            let (mut cancelled, mut preview_due, mut shots_since) = (false, false, 0usize);
            let on_progress = &mut *self.on_progress;
            let solution = solver.solve(|progress| {
                if on_progress(BakeProgress::Shot(progress)).is_break() {
                    cancelled = true;
                    return ControlFlow::Break(());
                }
                shots_since += 1;
                if settings.preview_every_shots > 0 && shots_since >= settings.preview_every_shots {
                    preview_due = true;
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            });
            if cancelled {
                return Err(BakeError::Cancelled);
            }
            if !preview_due || solution.stop != StopReason::Cancelled {
                return Ok(solution);
            }
            self.preview(solver, &solution, sealed, from_lights);
        }
    }

    /// A preview: the indirect light so far plus the ambient term (what is still unshot,
    /// spread evenly), so the picture starts about as bright as it ends. Reading the state
    /// changes nothing: the solve resumes where it stopped, with the same shots.
    fn preview(
        &mut self,
        solver: &Solver,
        solution: &Solution,
        sealed: Option<&[f64]>,
        from_lights: &[DVec3],
    ) {
        let settings = self.ctx.settings;
        let ambient = solver.ambient_irradiance();
        let values: Vec<DVec3> = field_values(solution, from_lights, settings)
            .into_iter()
            .map(|h| h + ambient)
            .collect();
        let field = ElementField::new(
            solver.discretization(),
            self.ctx.surfaces.scene.surfaces.len(),
            &values,
            sealed.unwrap_or_default(),
            settings.field_rule(),
        );
        let from_field = |_, _, t: &PlannedTexel| field.sample(t.surface as usize, t.point);
        let lightmaps = self.texels.lightmaps(None, &from_field, settings.padding);
        let _ = (self.on_progress)(BakeProgress::Preview(&lightmaps));
    }
}
