//! From the glTF's triangles to the radiosity scene the core subdivides: one surface per
//! triangle, or per pair of coplanar triangles that form a convex quad (so a wall is one quad, not
//! two slivers), albedo = baseColor × (1 − metallic) capped at `max_albedo`, and per element the
//! base-colour texture averaged over its footprint; emission = emissive factor × strength, × the
//! emissive texture averaged over the surface.
//!
//! Data flow: [`ImportedScene`] → [`build_surfaces`] (surfaces, where each came from, which
//! surface each triangle became) → the subdivide phase; later [`element_albedo`] reads the
//! textures back through the same sources.
//!
//! Limits: degenerate triangles (no normal) are dropped and counted; only a triangle and the
//! next one of its primitive are merged; an emissive texture's detail within one surface (a
//! triangle, or a merged quad) is averaged away: the surface emits uniformly.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::BakeSettings;
use crate::core::geometry::{Placement, stratified_points};
use crate::core::patches::Discretization;
use crate::core::scene::{Scene, Surface};
use crate::io::gltf_import::{ImportedScene, barycentric};

/// Where each radiosity surface came from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SurfaceSource {
    pub instance: u32,
    primitive: u32,
    /// One or two triangles (a merged quad).
    triangles: [u32; 2],
    count: u8,
}

pub(crate) struct SurfaceStats {
    pub degenerate: usize,
    pub capped: usize,
}

pub(crate) type TriangleSurfaces = Vec<Vec<Vec<Option<u32>>>>;

/// Triangles → surfaces, merging each triangle with the next one of its primitive when the two
/// share an edge and form a planar convex quad.
pub(crate) fn build_surfaces(
    scene: &ImportedScene,
    settings: &BakeSettings,
) -> (Scene, Vec<SurfaceSource>, TriangleSurfaces, SurfaceStats) {
    let mut surfaces = Vec::new();
    let mut sources = Vec::new();
    let mut stats = SurfaceStats {
        degenerate: 0,
        capped: 0,
    };
    let mut map: TriangleSurfaces = Vec::new();
    for (i, instance) in scene.instances.iter().enumerate() {
        let mut per_primitive = Vec::new();
        for (p, primitive) in instance.primitives.iter().enumerate() {
            let material = scene.material(primitive.material);
            let albedo_raw =
                material.base_colour * (1.0 - material.metallic as f64).clamp(0.0, 1.0);
            let albedo = albedo_raw.clamp(DVec3::ZERO, DVec3::splat(settings.max_albedo));
            let triangle = |t: usize| -> [DVec3; 3] {
                let c = &primitive.indices[3 * t..3 * t + 3];
                let mut v =
                    [0, 1, 2].map(|k| instance.world_position(primitive.positions[c[k] as usize]));
                if instance.mirrors() {
                    v.swap(1, 2);
                }
                v
            };
            let count = primitive.indices.len() / 3;
            let mut assigned = vec![None; count];
            let mut t = 0;
            while t < count {
                let a = triangle(t);
                if !is_proper_triangle(&a) {
                    stats.degenerate += 1;
                    t += 1;
                    continue;
                }
                let merged = (t + 1 < count)
                    .then(|| merge_quad(&a, &triangle(t + 1)))
                    .flatten();
                let name = format!("{}/{}#{}", instance.node_name, p, t);
                let index = surfaces.len() as u32;
                if albedo != albedo_raw {
                    stats.capped += 1;
                }
                let (polygon, taken) = match merged {
                    Some(quad) => (quad.to_vec(), 2),
                    None => (a.to_vec(), 1),
                };
                let source = SurfaceSource {
                    instance: i as u32,
                    primitive: p as u32,
                    triangles: [t as u32, t as u32 + taken - 1],
                    count: taken as u8,
                };
                // An emissive texture emits its mean over the surface: the emitters' light is
                // uniform across each surface (the direct light samples surfaces so). The mean
                // takes four points a texel the surface covers (at least 16, at most 16,384),
                // so a detailed texture on a big quad emits its mean, not a few texels' value.
                let emission = match material.emissive_texture {
                    Some(texture) if material.emission != DVec3::ZERO => {
                        let points = (4.0 * texels_covered(scene, &source, texture))
                            .clamp(16.0, 16_384.0) as usize;
                        texture_mean(scene, &source, &polygon, texture, points)
                            .map_or(material.emission, |mean| material.emission * mean)
                    }
                    _ => material.emission,
                };
                surfaces.push(Surface::new(name, polygon, albedo, emission));
                sources.push(source);
                for k in 0..taken as usize {
                    assigned[t + k] = Some(index);
                }
                t += taken as usize;
            }
            per_primitive.push(assigned);
        }
        map.push(per_primitive);
    }
    (Scene::new(surfaces), sources, map, stats)
}

/// Not too thin to have a normal: area above 1e-12 of its longest edge squared.
fn is_proper_triangle(t: &[DVec3; 3]) -> bool {
    let longest = (0..3)
        .map(|k| (t[(k + 1) % 3] - t[k]).length_squared())
        .fold(0.0, f64::max);
    let doubled_area = (t[1] - t[0]).cross(t[2] - t[0]).length();
    t.iter().all(|v| v.is_finite()) && doubled_area > 1e-12 * longest && longest > 0.0
}

/// The convex quad of two triangles sharing an edge (traversed in opposite directions), if the
/// four points are coplanar and the quad is strictly convex.
fn merge_quad(a: &[DVec3; 3], b: &[DVec3; 3]) -> Option<[DVec3; 4]> {
    if !is_proper_triangle(b) {
        return None;
    }
    for i in 0..3 {
        let (x, y) = (a[i], a[(i + 1) % 3]);
        for j in 0..3 {
            if b[j] == y && b[(j + 1) % 3] == x {
                let normal = (a[1] - a[0]).cross(a[2] - a[0]).normalize();
                let other = (b[1] - b[0]).cross(b[2] - b[0]).normalize();
                if normal.dot(other) < 1.0 - 1e-9 {
                    return None;
                }
                // glTF stores f32 positions, so an exactly planar quad comes back up to a few f32
                // ulps of its coordinates off its plane — more than `Scene::validate`'s 1e-6 of
                // the polygon's size when the quad is small and far from the origin. Within that
                // rounding, snap the fourth vertex onto the first triangle's plane.
                let q = b[(j + 2) % 3];
                let off_plane = (q - x).dot(normal);
                let size = a
                    .iter()
                    .chain(b)
                    .map(|v| (*v - x).length())
                    .fold(0.0, f64::max);
                let magnitude = a
                    .iter()
                    .chain(b)
                    .map(|v| v.abs().max_element())
                    .fold(0.0, f64::max);
                if off_plane.abs() > (1e-7 * size).max(4.0 * f32::EPSILON as f64 * magnitude) {
                    return None;
                }
                let q = q - normal * off_plane;
                let quad = [x, q, y, a[(i + 2) % 3]];
                let convex = (0..4).all(|k| {
                    let (p0, p1, p2) = (quad[k], quad[(k + 1) % 4], quad[(k + 2) % 4]);
                    (p1 - p0).cross(p2 - p1).dot(normal)
                        > 1e-9 * (p1 - p0).length() * (p2 - p1).length()
                });
                return convex.then_some(quad);
            }
        }
    }
    None
}

/// Per element: the surface's albedo, or with a base colour texture, factor × the texture's mean
/// over 16 stratified points of the element, × (1 − metallic), capped.
pub(crate) fn element_albedo(
    scene: &ImportedScene,
    radiosity_scene: &Scene,
    sources: &[SurfaceSource],
    discretization: &Discretization,
    settings: &BakeSettings,
) -> Vec<DVec3> {
    discretization
        .elements
        .par_iter()
        .map(|element| {
            let surface = &radiosity_scene.surfaces[element.surface as usize];
            let source = sources[element.surface as usize];
            let instance = &scene.instances[source.instance as usize];
            let primitive = &instance.primitives[source.primitive as usize];
            let material = scene.material(primitive.material);
            let Some(mean) = material
                .base_colour_texture
                .and_then(|texture| texture_mean(scene, &source, element.vertices(), texture, 16))
            else {
                return surface.albedo;
            };
            let base = material.base_colour * (1.0 - material.metallic as f64).clamp(0.0, 1.0);
            (base * mean).clamp(DVec3::ZERO, DVec3::splat(settings.max_albedo))
        })
        .collect()
}

/// The primitive surface `source` came from.
fn primitive_of<'a>(
    scene: &'a ImportedScene,
    source: &SurfaceSource,
) -> &'a crate::io::gltf_import::Primitive {
    &scene.instances[source.instance as usize].primitives[source.primitive as usize]
}

/// The UV set `set` of the primitive surface `source` came from.
fn uv_set<'a>(
    scene: &'a ImportedScene,
    source: &SurfaceSource,
    set: u32,
) -> Option<&'a Vec<[f32; 2]>> {
    let primitive = primitive_of(scene, source);
    match set {
        0 => primitive.uv0.as_ref(),
        1 => primitive.uv1.as_ref(),
        _ => None,
    }
}

/// The texels of texture `texture` (its index and UV set) the surface `source` made covers:
/// its triangles' UV area times the texture's size (0 without that UV set or texture).
fn texels_covered(
    scene: &ImportedScene,
    source: &SurfaceSource,
    (texture, set): (usize, u32),
) -> f64 {
    let (Some(uvs), Some(texture)) = (uv_set(scene, source, set), scene.textures.get(texture))
    else {
        return 0.0;
    };
    let primitive = primitive_of(scene, source);
    let uv_area: f64 = source.triangles[..source.count as usize]
        .iter()
        .map(|&t| {
            let [a, b, c] = [0, 1, 2].map(|k| {
                DVec2::from(uvs[primitive.indices[3 * t as usize + k] as usize].map(f64::from))
            });
            (b - a).perp_dot(c - a).abs() / 2.0
        })
        .sum();
    uv_area * texture.width as f64 * texture.height as f64
}

/// The mean of texture `texture` (its index and the UV set it reads) over about `points`
/// stratified points of `polygon`, a part of the surface `source` made; `None` where the
/// primitive lacks that UV set or the scene that texture.
fn texture_mean(
    scene: &ImportedScene,
    source: &SurfaceSource,
    polygon: &[DVec3],
    (texture, set): (usize, u32),
    points: usize,
) -> Option<DVec3> {
    let instance = &scene.instances[source.instance as usize];
    let primitive = &instance.primitives[source.primitive as usize];
    let uvs = uv_set(scene, source, set)?;
    let texture = scene.textures.get(texture)?;
    let corners = |t: u32| {
        let c: [u32; 3] = primitive.indices[3 * t as usize..3 * t as usize + 3]
            .try_into()
            .expect("three corners");
        let world = c.map(|k| instance.world_position(primitive.positions[k as usize]));
        let uv = c.map(|k| DVec2::from(uvs[k as usize].map(f64::from)));
        (world, uv)
    };
    let points = stratified_points(polygon, points, Placement::Centroid);
    let mut sum = DVec3::ZERO;
    for w in &points {
        // The source triangle holding the point (of a merged quad's two).
        let mut best: Option<(f64, DVec2)> = None;
        for &t in &source.triangles[..source.count as usize] {
            let (world, uv) = corners(t);
            let b = barycentric(w.position, world[0], world[1], world[2]);
            let outside = (-b.min_element()).max(0.0);
            if best.is_none_or(|(o, _)| outside < o) {
                best = Some((outside, uv[0] * b.x + uv[1] * b.y + uv[2] * b.z));
            }
        }
        let uv = best.expect("one triangle at least").1;
        sum += texture.sample(uv) * w.weight;
    }
    Some(sum)
}
