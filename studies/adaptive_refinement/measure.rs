//! The shared measuring harness: probes, the error measures, the cached references, the
//! scenes as measured (`Measured`) and the runs' settings.

use bevy_radiosity::bake::{BakeSettings, Baked, DirectLighting, Probe, bake};
use bevy_radiosity::core::refine::SubdivisionMode;
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::ops::ControlFlow;
use std::time::Instant;

pub(crate) fn run(
    scene: &ImportedScene,
    settings: &BakeSettings,
    probes: &[Probe],
) -> (Baked, f64) {
    // These studies measure at the unit's patches, as docs/studies/adaptive.md was written:
    // the small-scene floor of elements would shrink the bundled box's.
    let settings = &BakeSettings {
        min_elements: 0,
        ..*settings
    };
    let start = Instant::now();
    let baked = bake(scene, settings, probes, |_| ControlFlow::Continue(())).expect("bakes");
    (baked, start.elapsed().as_secs_f64())
}

/// The scene's world-space triangles (counter-clockwise from the front) with their areas and
/// the index of the instance (glTF node) they belong to.
pub(crate) fn triangles(scene: &ImportedScene) -> Vec<([DVec3; 3], f64, usize)> {
    let mut triangles = Vec::new();
    for (k, instance) in scene.instances.iter().enumerate() {
        for primitive in &instance.primitives {
            for c in primitive.indices.chunks_exact(3) {
                let mut v =
                    [0, 1, 2].map(|k| instance.world_position(primitive.positions[c[k] as usize]));
                if instance.mirrors() {
                    v.swap(1, 2);
                }
                let area = 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length();
                if area > 0.0 {
                    triangles.push((v, area, k));
                }
            }
        }
    }
    triangles
}

/// Distance from `p` to the triangle `t` (its closest point: inside, on an edge or a corner).
fn distance_to_triangle(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let n = (b - a).cross(c - a).normalize();
    let on_plane = p - n * n.dot(p - a);
    let inside = [(a, b), (b, c), (c, a)]
        .iter()
        .all(|&(u, v)| (v - u).cross(on_plane - u).dot(n) >= 0.0);
    if inside {
        return n.dot(p - a).abs();
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|&(u, v)| {
            let t = ((p - u).dot(v - u) / (v - u).length_squared()).clamp(0.0, 1.0);
            (p - (u + (v - u) * t)).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Per probe: the distance to the nearest other surface — a triangle not in the probe's own
/// plane (a corner, a block's foot).
pub(crate) fn contact_distances(
    triangles: &[([DVec3; 3], f64, usize)],
    probes: &[Probe],
) -> Vec<f64> {
    probes
        .iter()
        .map(|probe| {
            triangles
                .iter()
                .filter(|&&(t, _, _)| {
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
                    !(n.dot(probe.n) > 0.999 && n.dot(probe.p - t[0]).abs() < 1e-6)
                })
                .map(|&(t, _, _)| distance_to_triangle(probe.p, t))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Per probe: whether another surface comes within `radius` of it.
pub(crate) fn near_contact(
    triangles: &[([DVec3; 3], f64, usize)],
    probes: &[Probe],
    radius: f64,
) -> Vec<bool> {
    contact_distances(triangles, probes)
        .into_iter()
        .map(|d| d < radius)
        .collect()
}

/// The share of Σ (E − E_ref)² that the `marked` probes hold.
pub(crate) fn error_share(
    a: &[Option<DVec3>],
    reference: &[Option<DVec3>],
    marked: &[bool],
) -> f64 {
    let (mut part, mut all) = (0.0, 0.0);
    for ((x, y), m) in a.iter().zip(reference).zip(marked) {
        if let (Some(x), Some(y)) = (x, y) {
            let e = (x.element_sum() - y.element_sum()).powi(2);
            all += e;
            if *m {
                part += e;
            }
        }
    }
    if all > 0.0 { part / all } else { 0.0 }
}

/// `count` points uniform by area over the scene's triangles, with their triangles' normals;
/// and per point, the instance (glTF node) of the triangle it was drawn on.
pub(crate) fn probes(scene: &ImportedScene, count: usize) -> (Vec<Probe>, Vec<usize>) {
    let triangles = triangles(scene);
    let total: f64 = triangles.iter().map(|t| t.1).sum();
    let mut cumulative = Vec::with_capacity(triangles.len());
    let mut sum = 0.0;
    for t in &triangles {
        sum += t.1;
        cumulative.push(sum / total);
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    (0..count)
        .map(|_| {
            let pick: f64 = rng.random();
            let index = cumulative
                .partition_point(|c| *c < pick)
                .min(triangles.len() - 1);
            let ([a, b, c], _, instance) = triangles[index];
            let (mut s, mut t): (f64, f64) = (rng.random(), rng.random());
            if s + t > 1.0 {
                (s, t) = (1.0 - s, 1.0 - t);
            }
            // A hair inside, as the texels are.
            let (s, t) = (0.002 + 0.996 * s, 0.002 + 0.996 * t);
            let p = a + (b - a) * s * (1.0 - 0.002) + (c - a) * t * (1.0 - 0.002);
            let probe = Probe {
                p,
                n: (b - a).cross(c - a).normalize(),
            };
            (probe, instance)
        })
        .unzip()
}

pub(crate) fn irradiance(baked: &Baked) -> Vec<Option<DVec3>> {
    baked.probes.iter().map(|p| p.irradiance).collect()
}

/// √(Σ (a − b)² / Σ b²) over probes both answered, channels summed.
pub(crate) fn relative_rms(a: &[Option<DVec3>], reference: &[Option<DVec3>]) -> f64 {
    relative_rms_where(a, reference, |_| true)
}

/// [`relative_rms`] over the probes `keep` accepts (by index).
pub(crate) fn relative_rms_where(
    a: &[Option<DVec3>],
    reference: &[Option<DVec3>],
    keep: impl Fn(usize) -> bool,
) -> f64 {
    let (mut error, mut norm) = (0.0, 0.0);
    for (i, (x, y)) in a.iter().zip(reference).enumerate() {
        if let (Some(x), Some(y), true) = (x, y, keep(i)) {
            error += (x.element_sum() - y.element_sum()).powi(2);
            norm += y.element_sum().powi(2);
        }
    }
    (error / norm).sqrt()
}

/// How far two runs land apart against the reference's norm, √(Σ (a − b)² / Σ ref²): the
/// spread of a run's form-factor noise when `a` and `b` differ only by the solver's seed.
pub(crate) fn rms_apart(
    a: &[Option<DVec3>],
    b: &[Option<DVec3>],
    reference: &[Option<DVec3>],
) -> f64 {
    relative_rms(a, b) * norm_ratio(b, reference)
}

/// √(Σ a² / Σ b²) over probes both answered: turns an RMS relative to `a` into one relative to `b`.
fn norm_ratio(a: &[Option<DVec3>], b: &[Option<DVec3>]) -> f64 {
    let (mut x, mut y) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        if let (Some(p), Some(q)) = (p, q) {
            x += p.element_sum().powi(2);
            y += q.element_sum().powi(2);
        }
    }
    (x / y).sqrt()
}

/// The scene's reference irradiance at `probes` (see the module docs), computed once and kept
/// in target/, keyed by what decides it: `reference` is (patch size, elements per patch edge),
/// `hq` the accurate solver at dome f = 64, `gather_rays` the probes' gather (0: the field).
pub(crate) fn reference_irradiance(
    name: &str,
    scene: &ImportedScene,
    file: &str,
    probes: &[Probe],
    reference: (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> Vec<Option<DVec3>> {
    let settings = reference_settings(reference, hq_reference, reference_gather_rays);
    let key = reference_key(file, probes, reference, hq_reference, reference_gather_rays);
    cached_reference(name, scene, probes, &settings, &key)
}

/// What a cached reference's file is named by: the scene and what decides its reference.
pub(crate) fn reference_key(
    file: &str,
    probes: &[Probe],
    (reference_patch_size, reference_per_edge): (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> String {
    format!(
        "{}-{reference_patch_size}-{reference_per_edge}-{}-{hq_reference}-gather{reference_gather_rays}",
        file.replace(['/', '.'], "_"),
        probes.len(),
    )
}

/// What a reference bake runs: the accurate solver at dome f = 64 where `hq_reference`, unshot
/// 1e-4, its probes gathering `reference_gather_rays` rays (0: read from the field).
pub(crate) fn reference_settings(
    (reference_patch_size, reference_per_edge): (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> BakeSettings {
    let mut reference = BakeSettings::default();
    reference.subdivision.patch_size = Some(reference_patch_size);
    reference.subdivision.elements_per_patch_edge = reference_per_edge;
    if hq_reference {
        reference = accurate(reference);
        reference.solver.dome.frequency = 64;
    }
    reference.solver.convergence = 1e-4;
    reference.probe_gather_rays = reference_gather_rays;
    // The references keep the weak-shot floor they were computed with: the room's fine solve
    // (4 elements per patch edge, the default solver) predates the floor following the
    // elements; the Cornell box's shoots everything at full resolution anyway.
    reference.weak_shots_follow_elements = false;
    reference
}

/// The probes' irradiance baked with `reference`, kept in target/ between runs (it is the slow
/// part) under `key`, which must name what decides it.
pub(crate) fn cached_reference(
    name: &str,
    scene: &ImportedScene,
    probes: &[Probe],
    reference: &BakeSettings,
    key: &str,
) -> Vec<Option<DVec3>> {
    let cache = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join(format!("adaptive-reference-{key}.json"));
    match std::fs::read(&cache)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
    {
        Some(values) => values,
        None => {
            let (truth, seconds) = run(scene, reference, probes);
            eprintln!(
                "{name}: reference {} elements, {seconds:.1} s",
                truth.report.elements
            );
            let values = irradiance(&truth);
            std::fs::write(&cache, serde_json::to_vec(&values).unwrap()).unwrap();
            values
        }
    }
}

/// A bundled scene and the reference its probes are measured against (the module docs).
#[derive(Clone, Copy)]
pub(crate) struct Measured {
    pub(crate) name: &'static str,
    pub(crate) file: &'static str,
    /// (patch size, elements per patch edge) of the reference's fine solve.
    pub(crate) reference: (f64, usize),
    /// The reference's solve runs the accurate solver at dome f = 64.
    pub(crate) hq: bool,
    /// Rays each reference probe gathers.
    pub(crate) rays: usize,
    /// The runs' weak-shot floor follows their elements (`BakeSettings::weak_shots_follow_elements`,
    /// the bake's default). The room's tables were measured before it did, and rerunning them
    /// all takes hours on this machine: its runs keep the floor fixed, and `-- room-weak-shots`
    /// measures what following it changes there.
    pub(crate) weak_shots_follow_elements: bool,
}

pub(crate) const CORNELL: Measured = Measured {
    name: "Cornell box",
    file: "assets/cornell_box.glb",
    reference: (0.0625, 2),
    hq: true,
    rays: 4096,
    weak_shots_follow_elements: true,
};

pub(crate) const ROOM: Measured = Measured {
    name: "Furnished room",
    file: "assets/furnished_room.glb",
    reference: (0.25, 4),
    hq: false,
    rays: 1024,
    weak_shots_follow_elements: false,
};

impl Measured {
    /// `settings` as this scene's runs are measured (`weak_shots_follow_elements`).
    pub(crate) fn runs(&self, settings: BakeSettings) -> BakeSettings {
        BakeSettings {
            weak_shots_follow_elements: self.weak_shots_follow_elements,
            ..settings
        }
    }

    /// The scene, its 4,000 probes with the glTF node each lies on, and their reference.
    pub(crate) fn load(&self) -> (ImportedScene, Vec<Probe>, Vec<usize>, Vec<Option<DVec3>>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(self.file);
        let scene = bevy_radiosity::io::gltf_import::load(&path).expect("a bundled scene");
        let (probes, instances) = probes(&scene, 4000);
        let truth = reference_irradiance(
            self.name,
            &scene,
            self.file,
            &probes,
            self.reference,
            self.hq,
            self.rays,
        );
        (scene, probes, instances, truth)
    }
}

/// A run's settings: uniform elements, `per_edge` per patch edge, or adaptive from them up to
/// `budget` elements; the accurate solver where `hq`.
pub(crate) fn run_settings(
    direct_light: DirectLighting,
    hq: bool,
    per_edge: usize,
    budget: Option<usize>,
) -> BakeSettings {
    let mut settings = BakeSettings {
        direct_light,
        ..Default::default()
    };
    if hq {
        settings = accurate(settings);
    }
    settings.subdivision.elements_per_patch_edge = per_edge;
    if let Some(budget) = budget {
        settings.refinement.mode = SubdivisionMode::Adaptive;
        settings.refinement.max_elements = budget;
    }
    settings
}

/// The accurate solver: 4 shooting points, 64 near-field points, every shot at full resolution.
pub(crate) fn accurate(mut s: BakeSettings) -> BakeSettings {
    s.solver.shooting_points = 4;
    s.solver.near_field_points = 64;
    s.solver.weak_shot_resolution = 1.0;
    s
}

/// The element count at which the uniform curve (decreasing error) reaches `error`.
pub(crate) fn elements_for_error(curve: &[(f64, f64)], error: f64) -> Option<f64> {
    curve
        .windows(2)
        .find_map(|w| {
            let ((n0, e0), (n1, e1)) = (w[0], w[1]);
            if e0 >= error && error >= e1 && e0 > e1 {
                let t = (e0.ln() - error.ln()) / (e0.ln() - e1.ln());
                Some((n0.ln() + t * (n1.ln() - n0.ln())).exp())
            } else {
                None
            }
        })
        .or_else(|| (curve.first()?.1 <= error).then(|| curve[0].0))
}
