//! The subdivide phase: the radiosity scene cut into patches (shooters) and elements
//! (receivers), uniformly or as the start of adaptive refinement.
//!
//! Data flow: [`ImportedScene`] → [`Surfaces`] (the radiosity scene, where each surface came
//! from, the surfaces' normals, one BVH over them for every ray outside the solver, and the
//! sealing gap) and the initial [`Discretization`] → [`ElementMesh`]: the uniform mesh the solve
//! takes as it is, or an [`AdaptiveMesh`] whose sealed outlines are already split (certain jumps
//! need no solve to be found).
//!
//! Limits: refinement never makes elements smaller than a texel (an element smaller holds less
//! than one texel's worth), and the contact passes spend at most half of the element budget.

use glam::DVec3;

use super::surfaces::{SurfaceSource, TriangleSurfaces, build_surfaces};
use super::{BakeError, BakeReport, BakeSettings, RefinementPass};
use crate::core::coincident::covering_surfaces;
use crate::core::cuts::ContactCuts;
use crate::core::formfactor::ReceiverSet;
use crate::core::patches::{Discretization, SubdivisionSettings, element_count_with};
use crate::core::refine::{AdaptiveMesh, Reason, RefinementSettings, SubdivisionMode};
use crate::core::scene::{Scene, Surface};
use crate::core::sealing::sealing_gap;
use crate::io::gltf_import::ImportedScene;

/// The scene as the core sees it, and what every later phase reads from it.
pub struct Surfaces {
    /// The radiosity scene.
    pub scene: Scene,
    /// Per surface, the triangles it came from.
    pub(crate) sources: Vec<SurfaceSource>,
    /// Per instance, primitive and triangle, the surface it became (none if degenerate).
    pub(crate) triangle_surface: TriangleSurfaces,
    /// Per surface, its unit normal (once per surface, not per texel).
    pub normals: Vec<DVec3>,
    /// One BVH over the initial elements for every ray outside the solver (direct light at
    /// texels, elements and probes; refinement's tests): refinement changes elements, not
    /// surfaces.
    pub geometry: ReceiverSet,
    /// The distance within which surfaces touch ([`sealing_gap`]).
    pub gap: f64,
    /// The contact cuts the initial mesh was cut with; they also say which points lie under a
    /// coincident face and take its light ([`ContactCuts::covering`]).
    pub(crate) cuts: ContactCuts,
}

/// The radiosity scene a bake of `scene` cuts its patches and elements from: its triangles as
/// surfaces, each merged with the next one of its primitive where the two form a planar convex
/// quad, albedos capped at `settings.max_albedo`, without the faces lying wholly on coincident
/// ones (for tools that measure a bake's mesh).
pub fn radiosity_scene(scene: &ImportedScene, settings: &BakeSettings) -> Scene {
    let (scene, sources, triangle_surface, _) = build_surfaces(scene, settings);
    drop_covered(scene, sources, triangle_surface).0
}

/// The radiosity scene before it is cut: what the memory check reads, and what
/// [`Surfaces::cut`] cuts.
pub(crate) struct Built {
    scene: Scene,
    sources: Vec<SurfaceSource>,
    triangle_surface: TriangleSurfaces,
    /// The contact cuts, found once: the budget's counts, the estimate and the cut all read
    /// them, and they depend on the scene and on whether cuts are made, not on sizes.
    cuts: std::sync::OnceLock<ContactCuts>,
}

impl Built {
    /// The radiosity scene of `scene`, validated; counts go to `report`. A scene with no light
    /// at all is an error: there would be nothing to bake.
    pub fn new(
        scene: &ImportedScene,
        settings: &BakeSettings,
        report: &mut BakeReport,
    ) -> Result<Self, BakeError> {
        let (radiosity_scene, sources, triangle_surface, stats) = build_surfaces(scene, settings);
        report.degenerate_triangles = stats.degenerate;
        report.albedo_capped_surfaces = stats.capped;
        report.surfaces = radiosity_scene.surfaces.len();
        if radiosity_scene.emitted_power() == DVec3::ZERO && scene.lights.is_empty() {
            return Err(BakeError::NoLight);
        }
        radiosity_scene.validate()?;
        let (radiosity_scene, sources, triangle_surface, covered) =
            drop_covered(radiosity_scene, sources, triangle_surface);
        report.coincident_surfaces = covered;
        report.surfaces = radiosity_scene.surfaces.len();
        Ok(Self {
            scene: radiosity_scene,
            sources,
            triangle_surface,
            cuts: Default::default(),
        })
    }

    /// The radiosity scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Per instance, primitive and triangle, the surface it became (none if degenerate).
    pub fn triangle_surface(&self) -> &TriangleSurfaces {
        &self.triangle_surface
    }

    /// The scene's contact cuts under `subdivision` ([`SubdivisionSettings::contact_cuts`]),
    /// found on the first call; a bake does not change `cut_at_contacts` between calls.
    pub fn contact_cuts(&self, subdivision: &SubdivisionSettings) -> &ContactCuts {
        self.cuts
            .get_or_init(|| subdivision.contact_cuts(&self.scene))
    }

    /// How many elements the uniform cut makes with `subdivision` ([`element_count_with`]).
    pub fn element_count(&self, subdivision: &SubdivisionSettings) -> u64 {
        element_count_with(&self.scene, subdivision, self.contact_cuts(subdivision))
    }

    /// The most elements the bake will hold: the uniform cut's, or an adaptive bake's budget
    /// where that is more.
    pub fn element_estimate(&self, settings: &BakeSettings) -> u64 {
        let elements = self.element_count(&settings.subdivision);
        match settings.refinement.mode {
            SubdivisionMode::Adaptive => elements.max(settings.refinement.max_elements as u64),
            SubdivisionMode::Uniform => elements,
        }
    }
}

/// The scene without the surfaces that lie wholly on a coincident one
/// ([`crate::core::coincident`]), their triangles mapped onto the surface that covers them; and
/// how many were dropped.
fn drop_covered(
    scene: Scene,
    sources: Vec<SurfaceSource>,
    mut triangle_surface: TriangleSurfaces,
) -> (Scene, Vec<SurfaceSource>, TriangleSurfaces, usize) {
    let covering = covering_surfaces(&scene, sealing_gap(&scene));
    let dropped = covering.iter().filter(|c| c.is_some()).count();
    if dropped == 0 {
        return (scene, sources, triangle_surface, 0);
    }
    // Kept surfaces keep their order; a covered one takes its cover's new index (covers are
    // never covered themselves).
    let mut kept_index = vec![0u32; covering.len()];
    let mut next = 0u32;
    for (s, cover) in covering.iter().enumerate() {
        if cover.is_none() {
            kept_index[s] = next;
            next += 1;
        }
    }
    for (s, cover) in covering.iter().enumerate() {
        if let Some(c) = cover {
            kept_index[s] = kept_index[*c as usize];
        }
    }
    let (surfaces, sources) = scene
        .surfaces
        .into_iter()
        .zip(sources)
        .zip(&covering)
        .filter(|(_, cover)| cover.is_none())
        .map(|(pair, _)| pair)
        .unzip();
    for surface in triangle_surface.iter_mut().flatten().flatten().flatten() {
        *surface = kept_index[*surface as usize];
    }
    (Scene::new(surfaces), sources, triangle_surface, dropped)
}

impl Surfaces {
    /// The surface whose light a point of surface `surface` takes: `surface`, or the coincident
    /// face over it there ([`crate::core::coincident`]).
    pub(crate) fn lit_as(&self, surface: u32, point: DVec3) -> u32 {
        self.cuts
            .covering(surface as usize, point)
            .unwrap_or(surface)
    }

    /// The surfaces of `built` and their initial, uniform element mesh; counts go to `report`.
    pub(crate) fn cut(
        built: Built,
        settings: &BakeSettings,
        report: &mut BakeReport,
    ) -> Result<(Self, Discretization), BakeError> {
        built.contact_cuts(&settings.subdivision);
        let Built {
            scene: radiosity_scene,
            sources,
            triangle_surface,
            cuts,
        } = built;
        let cuts = cuts.into_inner().unwrap_or_default();
        let initial = Discretization::uniform_with(&radiosity_scene, &settings.subdivision, &cuts)?;
        report.cut_surfaces = cuts.cut_surfaces();
        report.patches = initial.patches.len();
        report.subdivision = settings.refinement.mode;
        report.initial_elements = initial.elements.len();
        let geometry = ReceiverSet::from_elements(&initial.elements);
        let gap = sealing_gap(&radiosity_scene);
        let normals = radiosity_scene
            .surfaces
            .iter()
            .map(Surface::normal)
            .collect();
        let surfaces = Self {
            scene: radiosity_scene,
            sources,
            triangle_surface,
            normals,
            geometry,
            gap,
            cuts,
        };
        Ok((surfaces, initial))
    }
}

/// The element mesh the solve phase takes.
pub enum ElementMesh<'a> {
    /// Solved once, as cut.
    Uniform(Discretization),
    /// Solved, marked and split until nothing is marked ([`crate::core::refine`]).
    Adaptive(AdaptiveMesh<'a>),
}

impl<'a> ElementMesh<'a> {
    /// The mesh `settings.refinement.mode` asks for, from the initial one; an adaptive mesh has
    /// its sealed regions' outlines split down to the minimum size before any solve, with at
    /// most half of the budget (each contact pass goes to `report`).
    pub(crate) fn new(
        scene: &ImportedScene,
        settings: &BakeSettings,
        surfaces: &'a Surfaces,
        initial: Discretization,
        report: &mut BakeReport,
    ) -> Self {
        if settings.refinement.mode != SubdivisionMode::Adaptive {
            return ElementMesh::Uniform(initial);
        }
        let occluder_only: Vec<bool> = surfaces
            .sources
            .iter()
            .map(|s| scene.instances[s.instance as usize].occluder_only)
            .collect();
        // Never finer than a texel: an element smaller holds less than one texel's worth.
        let refinement = RefinementSettings {
            min_element_size: settings
                .refinement
                .min_element_size
                .max(1.0 / settings.texel_density().max(1e-6) as f64),
            ..settings.refinement
        };
        let mut mesh = AdaptiveMesh::new(
            &surfaces.scene,
            initial,
            &occluder_only,
            &scene.lights,
            &surfaces.geometry,
            refinement,
        );
        let budget = settings
            .refinement
            .max_elements
            .saturating_sub(mesh.element_count())
            / 2;
        let limit = mesh.element_count() + budget;
        loop {
            let elements = mesh.element_count();
            let marks = mesh.mark_contacts();
            let split = mesh.split(&marks, limit.saturating_sub(elements));
            report.refinement.push(RefinementPass {
                elements,
                shots: 0,
                contact: marks.count(Reason::Contact),
                split,
                ..Default::default()
            });
            if split == 0 {
                break;
            }
        }
        ElementMesh::Adaptive(mesh)
    }

    /// The current mesh (its patches never change).
    pub fn discretization(&self) -> &Discretization {
        match self {
            ElementMesh::Uniform(d) => d,
            ElementMesh::Adaptive(mesh) => &mesh.discretization,
        }
    }
}
