//! Irradiance volumes: light for objects that move, read from the same solution as the
//! lightmaps. A box the user places holds a grid of voxels; each voxel stores an *ambient cube*
//! (Mitchell 2006, "Shading in Valve's Source Engine", slide 28): the irradiance a surface
//! facing each of the six axis directions ±X, ±Y, ±Z would receive at the voxel's centre. Bevy's
//! `IrradianceVolume` blends them by the normal's squared components,
//!   E(N) ≈ N.x² E(±X) + N.y² E(±Y) + N.z² E(±Z)   (the sign of each component picks the face),
//! and interpolates trilinearly between voxels.
//!
//! Data flow: a [`VolumeBox`] (Bevy's light-probe convention: the unit cube [−½, ½]³ under a
//! transform, with a voxel grid) → per voxel and face, the exact direct light at the centre
//! ([`super::direct`]: emitters, and punctual lights in full mode) plus the reflected light
//! gathered over the face's hemisphere ([`super::gather`], hits sampled as the final gather's) →
//! voxels whose rays mostly meet the backs of surfaces lie inside a solid and are filled from
//! their neighbours ([`fill_invalid`]) → a [`BakedVolume`] → [`BakedVolume::texture`]: the 3D
//! texture Bevy's shader reads, written as KTX2 by [`crate::io::ktx2`].
//!
//! Values are E / π, the lightmaps' convention: Bevy multiplies both a lightmap's sample and an
//! irradiance volume's by the diffuse colour, so a volume with intensity 1 lights a moving object
//! as the lightmaps light the static ones. In either mode the punctual lights' direct light is
//! left out: Bevy's realtime lights keep lighting every mesh without a lightmap, so a baked copy
//! would count it twice; their reflected light, and the emitters' direct light (which has no
//! realtime counterpart), are in.
//!
//! Layout (read from Bevy 0.19's `irradiance_volume.wgsl`, which is what the GPU runs; its
//! module's doc comment puts the halves the other way round): a volume of (Rx, Ry, Rz) voxels is
//! an (Rx, 2Ry, 3Rz) texture; voxel (x, y, z)'s face on axis a ∈ {X, Y, Z} is at
//!   s = x,   t = y + (Ry if the face is negative, else 0),   p = z + a·Rz,
//! the shader adding half the height for a normal component below zero.
//!
//! Limits: a voxel centre exactly on a surface reads that surface's light on one side and the
//! solid's dark on the other; the ambient cube keeps no more than six directions of light.

use glam::{DAffine3, DVec3, UVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::final_gather::{FinalGather, point_seed};
use super::gather::{GatherScene, HitVisibility};
use super::solve::OnProgress;
use super::solve::SolvedPass;
use super::{BakeContext, BakeError, BakeProgress, Phase};
use crate::core::field::ElementField;
use crate::core::formfactor::mix_seed;

/// The surface id of a point on no surface: no surface is skipped by its rays.
const NO_SURFACE: u32 = u32::MAX;

/// Rays a voxel's face gathers unless the box says otherwise: the face's noise, about
/// 1/√rays of its light where the hemisphere sees a mix of bright and dark, is then below 2%.
pub const DEFAULT_VOLUME_RAYS: usize = 1024;

/// Voxels at most when the resolution follows the scene: at the default rays, a volume then
/// costs at most about 25 M gather rays (4,096 voxels × 6 faces × 1,024), some ten seconds on
/// two cores.
pub const MAX_DERIVED_VOXELS: u32 = 4096;
/// Voxels a side at least (trilinear interpolation needs two).
const MIN_SIDE: u32 = 2;

/// The largest side of a 3D texture every wgpu backend holds.
pub const MAX_TEXTURE_SIDE: u32 = 2048;

/// Voxels at most in a volume of a given resolution: about 640 MB while it is baked (each
/// voxel's six faces and its inside test, 152 bytes), 100 MB of texture.
pub const MAX_VOXELS: u64 = 1 << 22;

/// A voxel is inside a solid when its rays' mean share over its six faces that met the backs of
/// surfaces exceeds this (from inside a closed block, all of them do; beside a wall, none).
pub const INSIDE_SOLID_SHARE: f64 = 0.25;

/// The six faces of an ambient cube, in this order.
pub const FACES: [DVec3; 6] = [
    DVec3::X,
    DVec3::NEG_X,
    DVec3::Y,
    DVec3::NEG_Y,
    DVec3::Z,
    DVec3::NEG_Z,
];

/// An irradiance volume to bake: Bevy's light-probe box, the unit cube [−½, ½]³ mapped into the
/// scene (glTF world coordinates) by `world_from_volume`, holding `resolution` voxels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VolumeBox {
    pub name: String,
    pub world_from_volume: DAffine3,
    /// Voxels along the box's x, y and z; `None`: about one an element size along each side, at
    /// most [`MAX_DERIVED_VOXELS`] in all ([`VolumeBox::resolution_for`]).
    pub resolution: Option<UVec3>,
    /// Rays per voxel face ([`DEFAULT_VOLUME_RAYS`] when `None`).
    pub rays: Option<usize>,
}

impl VolumeBox {
    /// The axis-aligned box from `min` to `max`.
    pub fn axis_aligned(name: impl Into<String>, min: DVec3, max: DVec3) -> Self {
        Self {
            name: name.into(),
            world_from_volume: DAffine3::from_scale_rotation_translation(
                max - min,
                glam::DQuat::IDENTITY,
                (min + max) / 2.0,
            ),
            resolution: None,
            rays: None,
        }
    }

    /// The voxel grid: as given, or the box's sides over `spacing` (the bake's element size:
    /// light varies over the air about as it does over the surfaces), rounded up, at least 2 a
    /// side, and all sides shrunk alike to hold at most [`MAX_DERIVED_VOXELS`].
    pub fn resolution_for(&self, spacing: f64) -> UVec3 {
        if let Some(r) = self.resolution {
            return r;
        }
        let m = self.world_from_volume.matrix3;
        let sides = DVec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
        let mut per_side = sides / spacing.max(1e-300);
        let voxels = |n: DVec3| {
            n.map(|x| x.ceil().clamp(MIN_SIDE as f64, 1e6))
                .element_product()
        };
        if voxels(per_side) > MAX_DERIVED_VOXELS as f64 {
            // The largest uniform shrink that fits, found by bisection: sides clamped at the
            // minimum make the count a step function of the factor.
            let (mut low, mut high) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = (low + high) / 2.0;
                if voxels(per_side * mid) <= MAX_DERIVED_VOXELS as f64 {
                    low = mid;
                } else {
                    high = mid;
                }
            }
            per_side *= low;
        }
        // Each side within what a 3D texture holds (the height is 2Ry, the depth 3Rz).
        let side = |n: f64, most: u32| {
            if n.is_finite() {
                (n.ceil().min(most as f64) as u32).max(MIN_SIDE)
            } else {
                MIN_SIDE
            }
        };
        UVec3::new(
            side(per_side.x, MAX_TEXTURE_SIDE),
            side(per_side.y, MAX_TEXTURE_SIDE / 2),
            side(per_side.z, MAX_TEXTURE_SIDE / 3),
        )
    }

    /// Why the box cannot be baked, if it cannot: a degenerate or non-finite transform, or a
    /// resolution with a zero side or more voxels than a 3D texture holds.
    pub fn validate(&self) -> Result<(), String> {
        let m = self.world_from_volume;
        if !m.matrix3.is_finite() || !m.translation.is_finite() || m.matrix3.determinant() == 0.0 {
            return Err(format!(
                "irradiance volume {:?}: its box is degenerate or not finite",
                self.name
            ));
        }
        // Bevy's Transform holds no shear: the manifest's box would not be the one baked.
        let axes = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
        for (a, b) in [(0, 1), (1, 2), (0, 2)] {
            let cosine = axes[a].dot(axes[b]) / (axes[a].length() * axes[b].length());
            if cosine.abs() > 1e-6 {
                return Err(format!(
                    "irradiance volume {:?}: its box is sheared (a Bevy Transform cannot place it)",
                    self.name
                ));
            }
        }
        if let Some(r) = self.resolution {
            let fits = r.min_element() >= 1
                && r.x <= MAX_TEXTURE_SIDE
                && r.y <= MAX_TEXTURE_SIDE / 2
                && r.z <= MAX_TEXTURE_SIDE / 3;
            let voxels = r.x as u64 * r.y as u64 * r.z as u64;
            if !fits || voxels > MAX_VOXELS {
                return Err(format!(
                    "irradiance volume {:?}: resolution {} × {} × {} (each side 1 to {} texels, \
                     the texture being Rx × 2Ry × 3Rz, and at most {MAX_VOXELS} voxels)",
                    self.name, r.x, r.y, r.z, MAX_TEXTURE_SIDE
                ));
            }
        }
        Ok(())
    }
}

/// A baked irradiance volume: per voxel (x fastest, then y, then z) its ambient cube, E / π in
/// the order of [`FACES`].
#[derive(Clone, Debug, PartialEq)]
pub struct BakedVolume {
    pub name: String,
    pub world_from_volume: DAffine3,
    pub resolution: UVec3,
    pub voxels: Vec<[DVec3; 6]>,
    /// Voxels found inside a solid and filled from their neighbours.
    pub inside_solid: usize,
}

/// The world position of voxel `(x, y, z)`'s centre: the unit-cube point
/// ((x + ½)/Rx − ½, …), where Bevy's shader reads the voxel exactly.
pub fn voxel_centre(world_from_volume: &DAffine3, resolution: UVec3, voxel: UVec3) -> DVec3 {
    let unit = (voxel.as_dvec3() + 0.5) / resolution.as_dvec3() - 0.5;
    world_from_volume.transform_point3(unit)
}

impl BakedVolume {
    /// The 3D texture Bevy's shader samples (see the module docs' layout): width Rx, height
    /// 2Ry, depth 3Rz, texels row by row, slice by slice.
    pub fn texture(&self) -> (UVec3, Vec<DVec3>) {
        let r = self.resolution;
        let size = UVec3::new(r.x, 2 * r.y, 3 * r.z);
        let (w, h) = (size.x as usize, size.y as usize);
        let mut texels = vec![DVec3::ZERO; size.x as usize * size.y as usize * size.z as usize];
        for z in 0..r.z {
            for y in 0..r.y {
                for x in 0..r.x {
                    let voxel = &self.voxels[self.index(UVec3::new(x, y, z))];
                    for (face, value) in voxel.iter().enumerate() {
                        let (axis, negative) = (face as u32 / 2, face % 2 == 1);
                        let t = y + if negative { r.y } else { 0 };
                        let p = z + axis * r.z;
                        texels[(p as usize * h + t as usize) * w + x as usize] = *value;
                    }
                }
            }
        }
        (size, texels)
    }

    fn index(&self, voxel: UVec3) -> usize {
        let r = self.resolution;
        ((voxel.z * r.y + voxel.y) * r.x + voxel.x) as usize
    }
}

/// Voxels baked between two looks at the progress callback (a cancel waits for one batch:
/// about 1.8 s at the default rays on two cores, from the bundled box's 125 voxels in 0.44 s).
const VOXEL_BATCH: usize = 512;

/// Bakes every box from the solved scene; `on_progress` may cancel between batches of voxels.
pub(crate) fn bake_volumes(
    ctx: &BakeContext,
    solved: &SolvedPass,
    field: &ElementField,
    final_gather: &FinalGather,
    boxes: &[VolumeBox],
    element_size: f64,
    on_progress: &mut OnProgress,
) -> Result<Vec<BakedVolume>, BakeError> {
    if boxes.is_empty() {
        return Ok(Vec::new());
    }
    if on_progress(BakeProgress::Phase(Phase::Volumes)).is_break() {
        return Err(BakeError::Cancelled);
    }
    let indirect = super::probes::indirect_field(ctx, solved);
    let scene = GatherScene {
        field: indirect.as_ref().unwrap_or(field),
        hit_visibility: HitVisibility::Sampled,
        ..final_gather.scene
    };
    boxes
        .iter()
        .map(|volume| {
            let resolution = volume.resolution_for(element_size);
            bake_volume(ctx, &scene, volume, resolution, on_progress)
        })
        .collect()
}

fn bake_volume(
    ctx: &BakeContext,
    scene: &GatherScene,
    volume: &VolumeBox,
    resolution: UVec3,
    on_progress: &mut OnProgress,
) -> Result<BakedVolume, BakeError> {
    let rays = volume.rays.unwrap_or(DEFAULT_VOLUME_RAYS).max(1);
    let seed = ctx.settings.solver.seed;
    let count = resolution.x as usize * resolution.y as usize * resolution.z as usize;
    let measure = |k: usize| {
        let (x, y, z) = (
            k as u32 % resolution.x,
            k as u32 / resolution.x % resolution.y,
            k as u32 / (resolution.x * resolution.y),
        );
        let point = voxel_centre(&volume.world_from_volume, resolution, UVec3::new(x, y, z));
        let mut back_faces = 0.0;
        let faces = std::array::from_fn(|face| {
            let normal = FACES[face];
            let d = ctx.direct.at(point, normal, NO_SURFACE);
            // Seeded by the point and face alone: a voxel reads the same whatever else is
            // baked, on whatever thread.
            let g = scene.gather(
                point,
                normal,
                NO_SURFACE,
                rays,
                mix_seed(point_seed(seed, point), face as u64),
            );
            back_faces += g.back_face_share / 6.0;
            // Punctual lights light what moves in realtime, whatever the mode (Bevy's
            // `affects_lightmapped_mesh_diffuse` only spares the lightmapped meshes): their
            // direct light stays out, their reflected light is in the gather.
            (d.emitters + g.irradiance) / std::f64::consts::PI
        });
        (faces, back_faces)
    };
    let mut measured: Vec<([DVec3; 6], f64)> = Vec::with_capacity(count);
    for start in (0..count).step_by(VOXEL_BATCH) {
        let end = (start + VOXEL_BATCH).min(count);
        measured.par_extend((start..end).into_par_iter().map(measure));
        if end < count && on_progress(BakeProgress::Phase(Phase::Volumes)).is_break() {
            return Err(BakeError::Cancelled);
        }
    }
    let valid: Vec<bool> = measured
        .iter()
        .map(|(_, back)| *back <= INSIDE_SOLID_SHARE)
        .collect();
    let mut voxels: Vec<[DVec3; 6]> = measured.into_iter().map(|(faces, _)| faces).collect();
    let inside_solid = fill_invalid(&mut voxels, valid, resolution);
    Ok(BakedVolume {
        name: volume.name.clone(),
        world_from_volume: volume.world_from_volume,
        resolution,
        voxels,
        inside_solid,
    })
}

/// Gives every voxel not `valid` (inside a solid: its light is the solid's dark inside, which
/// trilinear interpolation would smear over an object beside the solid) the mean of its valid
/// face neighbours, pass by pass outward from the valid ones — each pass reads only the last
/// one's values, so the result does not depend on the order. Voxels no valid voxel reaches
/// keep what they read. Returns how many voxels were not valid.
pub fn fill_invalid(voxels: &mut [[DVec3; 6]], mut valid: Vec<bool>, resolution: UVec3) -> usize {
    let invalid = valid.iter().filter(|v| !**v).count();
    let r = resolution.as_ivec3();
    let index = |p: glam::IVec3| ((p.z * r.y + p.y) * r.x + p.x) as usize;
    let steps = [
        glam::IVec3::X,
        glam::IVec3::NEG_X,
        glam::IVec3::Y,
        glam::IVec3::NEG_Y,
        glam::IVec3::Z,
        glam::IVec3::NEG_Z,
    ];
    loop {
        let mut filled = Vec::new();
        for z in 0..r.z {
            for y in 0..r.y {
                for x in 0..r.x {
                    let p = glam::IVec3::new(x, y, z);
                    if valid[index(p)] {
                        continue;
                    }
                    let (mut sum, mut n) = ([DVec3::ZERO; 6], 0);
                    for step in steps {
                        let q = p + step;
                        if q.cmplt(glam::IVec3::ZERO).any() || q.cmpge(r).any() {
                            continue;
                        }
                        if valid[index(q)] {
                            for (s, v) in sum.iter_mut().zip(&voxels[index(q)]) {
                                *s += *v;
                            }
                            n += 1;
                        }
                    }
                    if n > 0 {
                        filled.push((index(p), sum.map(|s| s / n as f64)));
                    }
                }
            }
        }
        if filled.is_empty() {
            return invalid;
        }
        for (k, faces) in filled {
            voxels[k] = faces;
            valid[k] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What Bevy's shader reads for voxel `voxel` and a normal with the given signs: the texel
    /// at the shader's (s, t, p) for each axis (irradiance_volume.wgsl, at the voxel's centre,
    /// where trilinear filtering returns the texel itself).
    fn shader_read(size: UVec3, texels: &[DVec3], voxel: UVec3, negative: [bool; 3]) -> [DVec3; 3] {
        let resolution = size / UVec3::new(1, 2, 3);
        std::array::from_fn(|axis| {
            // uvw = stp / atlas_resolution, plus 0.5 in v for a negative component and axis/3
            // in w: back in texels, t + Ry and p + axis·Rz.
            let t = voxel.y + if negative[axis] { resolution.y } else { 0 };
            let p = voxel.z + axis as u32 * resolution.z;
            texels[((p * size.y + t) * size.x + voxel.x) as usize]
        })
    }

    #[test]
    fn each_face_lands_where_bevys_shader_reads_it() {
        let resolution = UVec3::new(3, 2, 4);
        let count = (resolution.x * resolution.y * resolution.z) as usize;
        // A distinct value per voxel and face.
        let voxels: Vec<[DVec3; 6]> = (0..count)
            .map(|k| std::array::from_fn(|f| DVec3::new(k as f64, f as f64, 1.0)))
            .collect();
        let volume = BakedVolume {
            name: "v".into(),
            world_from_volume: DAffine3::IDENTITY,
            resolution,
            voxels,
            inside_solid: 0,
        };
        let (size, texels) = volume.texture();
        assert_eq!(size, UVec3::new(3, 4, 12));
        assert_eq!(texels.len(), 3 * 4 * 12);
        for k in 0..count as u32 {
            let voxel = UVec3::new(k % 3, k / 3 % 2, k / 6);
            for signs in 0..8 {
                let negative = [signs & 1 != 0, signs & 2 != 0, signs & 4 != 0];
                let read = shader_read(size, &texels, voxel, negative);
                for axis in 0..3 {
                    let face = 2 * axis + usize::from(negative[axis]);
                    assert_eq!(read[axis], DVec3::new(k as f64, face as f64, 1.0));
                }
            }
        }
    }

    #[test]
    fn voxel_centres_are_where_the_shader_samples_texel_centres() {
        // The shader: stp = (unit + ½) · R; a texel centre is at stp = i + ½.
        let m = DAffine3::from_scale_rotation_translation(
            DVec3::new(2.0, 4.0, 8.0),
            glam::DQuat::from_rotation_y(0.3),
            DVec3::new(1.0, -2.0, 3.0),
        );
        let r = UVec3::new(4, 2, 8);
        for voxel in [UVec3::ZERO, UVec3::new(3, 1, 7), UVec3::new(1, 0, 5)] {
            let unit = m.inverse().transform_point3(voxel_centre(&m, r, voxel));
            let stp = (unit + 0.5) * r.as_dvec3();
            assert!((stp - (voxel.as_dvec3() + 0.5)).abs().max_element() < 1e-12);
        }
    }

    #[test]
    fn the_resolution_follows_the_box_and_the_spacing_within_bounds() {
        let b = VolumeBox::axis_aligned("b", DVec3::ZERO, DVec3::new(1.0, 0.1, 4.0));
        assert_eq!(b.resolution_for(0.25), UVec3::new(4, 2, 16));
        // Too many voxels: every side shrinks alike (here by about 100 / 4096^(1/3) ≈ 6.25),
        // the thin one staying at 2.
        let big = VolumeBox::axis_aligned("big", DVec3::ZERO, DVec3::new(100.0, 0.1, 100.0));
        let r = big.resolution_for(0.25);
        assert!(r.element_product() <= MAX_DERIVED_VOXELS, "{r}");
        assert!(r.x == r.z && r.x >= 40 && r.y == 2, "{r}");
        let given = VolumeBox {
            resolution: Some(UVec3::new(5, 6, 7)),
            ..b.clone()
        };
        assert_eq!(given.resolution_for(0.25), UVec3::new(5, 6, 7));
        assert!(b.validate().is_ok());
        let flat = VolumeBox::axis_aligned("flat", DVec3::ZERO, DVec3::new(1.0, 0.0, 1.0));
        assert!(flat.validate().is_err());
        let huge = VolumeBox {
            resolution: Some(UVec3::new(4, 4, 700)),
            ..b.clone()
        };
        assert!(huge.validate().is_err());
        let empty = VolumeBox {
            resolution: Some(UVec3::new(4, 0, 4)),
            ..b
        };
        assert!(empty.validate().is_err());
    }

    #[test]
    fn voxels_inside_a_solid_take_their_valid_neighbours_mean_outward() {
        // A row of five voxels: 0 and 4 valid, 1–3 inside a solid.
        let r = UVec3::new(5, 1, 1);
        let mut voxels: Vec<[DVec3; 6]> = (0..5).map(|k| [DVec3::splat(k as f64); 6]).collect();
        voxels[4] = [DVec3::splat(8.0); 6];
        let valid = vec![true, false, false, false, true];
        assert_eq!(fill_invalid(&mut voxels, valid, r), 3);
        // Pass 1: voxel 1 from voxel 0, voxel 3 from voxel 4; pass 2: voxel 2 from both.
        assert_eq!(voxels[1][0], DVec3::ZERO);
        assert_eq!(voxels[3][0], DVec3::splat(8.0));
        assert_eq!(voxels[2][0], DVec3::splat(4.0));
        // None valid: all keep what they read.
        let mut lone = vec![[DVec3::ONE; 6]; 2];
        assert_eq!(
            fill_invalid(&mut lone, vec![false, false], UVec3::new(2, 1, 1)),
            2
        );
        assert_eq!(lone[0][3], DVec3::ONE);
    }
}
