//! Irradiance cache for the final gather: gather sparsely, interpolate where the gathers agree,
//! gather densely where light changes (after Ward, Rubinstein & Clear 1988, "A Ray Tracing
//! Solution for Diffuse Interreflection", §2–3).
//!
//! Data flow: records — gathers at a lattice of texels, every [`CACHE_SPACING`]-th texel of each
//! atlas in both directions — each with its point x_i, normal n_i, reflected irradiance E_i, the
//! harmonic mean distance R_i = N / Σ_k 1/t_k of its rays' hits (escaped rays count as
//! infinitely far) and its standard error σ_i; per record, a gradient ∇E_i, the least-squares
//! plane through its lattice neighbours on its plane; then every other point x (normal n) reads
//! the records valid there,
//!   ε_i(x) = |x − x_i| / R_i + √(1 − n·n_i),   E(x) = Σ (E_i + ∇E_i·(x − x_i)) / ε_i  /  Σ 1/ε_i,
//! a record being valid where ε_i(x) < a ([`CACHE_TOLERANCE`]) and x lies in its tangent plane
//! (within a tenth of a R_i, so that a record does not light a surface above or below it). R_i is
//! Ward's estimate of how far a point's gathered light can be trusted to stay the same: small
//! beside another surface (a corner, a block's foot), large in the open. A record whose
//! neighbours depart from its plane by more than [`CACHE_AGREEMENT`] × their difference's
//! standard error √(σ_i² + σ_k²) — light changing faster than linearly between them, a contact
//! shadow, the reflected light of a penumbra — is read at its own point only. Where no record
//! is valid the point gathers for itself, so the gather is dense where light changes and sparse
//! where it does not. The points' own gathers are not records for others: the record set is
//! fixed before any point reads it, which keeps the result independent of the order points are
//! read in, and so of the thread count.
//!
//! Limits: the gradients come from the neighbours' differences, not from each record's own rays
//! (Ward & Heckbert 1992), so they carry the neighbours' noise, shrunk where it cannot be told
//! from flat; a record's validity radius is capped at [`CACHE_MAX_RADIUS_TEXELS`] texels of its
//! own atlas (and its neighbours are sought within 1.5 of its atlas's lattice steps), so atlases
//! of different densities — one shrunk to fit `max_atlas_size`, or kept from TEXCOORD_1 — each
//! keep their own spacing; the standard error is the rays' scatter over √N, an upper estimate
//! for stratified rays; a record's Monte Carlo noise spreads over its radius (low-frequency
//! blotches rather than per-texel grain at low ray counts). On a scene as small as the Cornell
//! box, where light changes within a few centimetres almost everywhere, half the texels still
//! gather and the error rises (0.65% → 0.80% at 1,024 rays); on the furnished room 15% gather
//! (docs/studies/adaptive.md).

use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

use crate::core::field::{GradientFit, least_squares_gradient};

/// Records every this many texels of an atlas, in both directions (one texel in 16 gathers).
pub const CACHE_SPACING: u32 = 4;

/// Ward's a: how far, in units of a record's harmonic mean distance, it may be read from.
/// Measured on the Cornell box in docs/studies/adaptive.md (`-- cornell-cache`).
pub const CACHE_TOLERANCE: f64 = 0.2;

/// A record is read beyond its own point only where each lattice neighbour lies within this
/// many standard errors (of the two gathers' difference) of the record's fitted plane. Measured
/// on the Cornell box in docs/studies/adaptive.md (`-- cornell-cache`).
pub const CACHE_AGREEMENT: f64 = 2.0;

/// A record is read at most this many texels from its point (Ward's maximum record spacing), so
/// that a point in the open still reads only the records around it.
pub const CACHE_MAX_RADIUS_TEXELS: f64 = 2.0 * CACHE_SPACING as f64;

/// One gather at a lattice texel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CacheRecord {
    pub point: DVec3,
    pub normal: DVec3,
    /// The reflected irradiance gathered there.
    pub irradiance: DVec3,
    /// R_i, the harmonic mean distance of its rays' hits (infinite where every ray escaped).
    pub harmonic_distance: f64,
    /// The standard error of its irradiance's channel sum ([`crate::bake::gather::Gathered`]).
    pub standard_error: f64,
    /// The world size of a texel of the atlas whose lattice it lies on: its lattice neighbours
    /// lie [`CACHE_SPACING`] of them away, and it is read at most [`CACHE_MAX_RADIUS_TEXELS`]
    /// of them from its point.
    pub texel: f64,
}

/// Records in a uniform 3D grid of cells as large as the largest validity radius.
pub struct IrradianceCache {
    records: Vec<CacheRecord>,
    /// Per record, R_i capped so that a R_i is at most the maximum radius; 0 where its
    /// neighbours disagree with its plane (read at its own point only).
    reach: Vec<f64>,
    /// Per record and channel, the gradient of its irradiance along its plane.
    gradient: Vec<[DVec3; 3]>,
    cell: f64,
    grid: HashMap<[i64; 3], Vec<u32>>,
}

impl IrradianceCache {
    /// The cache of `records`, each gathered on a lattice of its atlas's texels and read within
    /// a · R_i of its point, at most [`CACHE_MAX_RADIUS_TEXELS`] of those texels.
    pub fn new(records: Vec<CacheRecord>) -> Self {
        let reach: Vec<f64> = records
            .iter()
            .map(|r| {
                let max_radius = CACHE_MAX_RADIUS_TEXELS * r.texel;
                r.harmonic_distance.min(max_radius / CACHE_TOLERANCE)
            })
            .collect();
        // A record is read within a · reach of its point: one cell of that size around it.
        let cell = reach
            .iter()
            .fold(0.0f64, |m, r| m.max(CACHE_TOLERANCE * r))
            .max(1e-9);
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (i, r) in records.iter().enumerate() {
            grid.entry(Self::key(r.point, cell))
                .or_default()
                .push(i as u32);
        }
        // Gradients: a least-squares plane through each record's lattice neighbours on its own
        // plane (within 1.5 lattice steps: the eight around it), shrunk where their noise
        // cannot tell it from flat ([`least_squares_gradient`]). Ward & Heckbert (1992) take it
        // from the record's own rays instead; the neighbours' differences need no extra rays.
        let near = |r: &CacheRecord| 1.5 * CACHE_SPACING as f64 * r.texel;
        let neighbour_cell = records.iter().map(near).fold(1e-9, f64::max);
        let mut neighbour_grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (i, r) in records.iter().enumerate() {
            neighbour_grid
                .entry(Self::key(r.point, neighbour_cell))
                .or_default()
                .push(i as u32);
        }
        let gradient = records
            .par_iter()
            .enumerate()
            .map(|(i, r)| {
                let [x, y, z] = Self::key(r.point, neighbour_cell);
                let mut offsets = Vec::new();
                for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            for &k in neighbour_grid
                                .get(&[x + dx, y + dy, z + dz])
                                .into_iter()
                                .flatten()
                            {
                                let other = &records[k as usize];
                                let d = other.point - r.point;
                                if k as usize == i
                                    || d.length() > near(r)
                                    || other.normal.dot(r.normal) < 0.999
                                    || d.dot(r.normal).abs() > 0.1 * r.texel
                                {
                                    continue;
                                }
                                offsets.push((k, d, other.irradiance - r.irradiance));
                            }
                        }
                    }
                }
                // In index order, whatever the cells were visited in.
                offsets.sort_by_key(|o| o.0);
                let g = least_squares_gradient(
                    r.normal,
                    &offsets.iter().map(|o| (o.1, o.2)).collect::<Vec<_>>(),
                    GradientFit::Smoothed,
                );
                // Where a neighbour departs from the fitted plane by more than the two gathers'
                // noise can explain, light changes between them: the record is read at its own
                // point only, and the points around it gather for themselves.
                let agrees = offsets.iter().all(|&(k, d, delta)| {
                    let departure = (delta - DVec3::new(g[0].dot(d), g[1].dot(d), g[2].dot(d)))
                        .element_sum()
                        .abs();
                    let noise = r.standard_error.hypot(records[k as usize].standard_error);
                    departure <= CACHE_AGREEMENT * noise
                });
                (g, agrees)
            })
            .collect::<Vec<_>>();
        let (gradient, agrees): (Vec<_>, Vec<bool>) = gradient.into_iter().unzip();
        let reach = reach
            .into_iter()
            .zip(agrees)
            .map(|(r, a)| if a { r } else { 0.0 })
            .collect();
        Self {
            records,
            reach,
            gradient,
            cell,
            grid,
        }
    }

    fn key(p: DVec3, cell: f64) -> [i64; 3] {
        let q = (p / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    }

    pub fn len(&self) -> usize {
        self.records.len()
    }

    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// E(x) from the records valid at `point` (unit `normal`), or `None` where none is: the
    /// point must gather for itself. At a record's own point (and normal), its own value.
    pub fn interpolate(&self, point: DVec3, normal: DVec3) -> Option<DVec3> {
        let [x, y, z] = Self::key(point, self.cell);
        let (mut sum, mut weights) = (DVec3::ZERO, 0.0);
        // Cells in a fixed order and records in index order within each: a fixed summation
        // order, whatever the caller's thread.
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(members) = self.grid.get(&[x + dx, y + dy, z + dz]) else {
                        continue;
                    };
                    for &i in members {
                        let (record, reach) = (&self.records[i as usize], self.reach[i as usize]);
                        let offset = point - record.point;
                        let distance = offset.length();
                        // At its own point, a record is the point's gather.
                        if distance <= 1e-12 * record.point.length().max(1.0)
                            && normal.dot(record.normal) >= 1.0 - 1e-12
                        {
                            return Some(record.irradiance);
                        }
                        if reach <= 0.0 {
                            continue;
                        }
                        // In the record's tangent plane: not a surface above or below it.
                        let height = offset.dot((normal + record.normal) * 0.5).abs();
                        if height > 0.1 * CACHE_TOLERANCE * reach {
                            continue;
                        }
                        // ε_i = |x − x_i| / R_i + √(1 − n·n_i), valid below a.
                        let error =
                            distance / reach + (1.0 - normal.dot(record.normal)).max(0.0).sqrt();
                        if error >= CACHE_TOLERANCE {
                            continue;
                        }
                        let error = error.max(1e-12);
                        // E_i + ∇E_i · (x − x_i): first order, so a ramp is not read in steps.
                        let g = &self.gradient[i as usize];
                        let value = record.irradiance
                            + DVec3::new(g[0].dot(offset), g[1].dot(offset), g[2].dot(offset));
                        sum += value / error;
                        weights += 1.0 / error;
                    }
                }
            }
        }
        (weights > 0.0).then(|| (sum / weights).max(DVec3::ZERO))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record on an atlas whose texels are `texel` apart.
    fn record(point: DVec3, irradiance: f64, harmonic_distance: f64, texel: f64) -> CacheRecord {
        CacheRecord {
            point,
            normal: DVec3::Y,
            irradiance: DVec3::splat(irradiance),
            harmonic_distance,
            standard_error: 0.0,
            texel,
        }
    }

    #[test]
    fn a_record_reads_its_own_value_at_its_point() {
        let cache = IrradianceCache::new(vec![
            record(DVec3::ZERO, 2.0, 1.0, 1.0),
            record(DVec3::X * 0.1, 4.0, 1.0, 1.0),
        ]);
        assert_eq!(
            cache.interpolate(DVec3::ZERO, DVec3::Y),
            Some(DVec3::splat(2.0))
        );
    }

    #[test]
    fn between_two_records_the_weights_are_ward_s() {
        // Texels 1 cm apart: the records, 10 cm apart, are no lattice neighbours (those lie
        // within 6 cm), so neither has a gradient; R = 1 capped to 8 texels / a = 0.4. x at 3 cm
        // from record 0 and 7 cm from record 1: ε = 0.075 and 0.175 (both below a = 0.2),
        // E = (2 / 0.075 + 4 / 0.175) / (1 / 0.075 + 1 / 0.175) = 2.6.
        let cache = IrradianceCache::new(vec![
            record(DVec3::ZERO, 2.0, 1.0, 0.01),
            record(DVec3::X * 0.1, 4.0, 1.0, 0.01),
        ]);
        let e = cache.interpolate(DVec3::X * 0.03, DVec3::Y).unwrap();
        assert!((e.x - 2.6).abs() < 1e-12, "{e}");
    }

    /// E = 1 + 10 x + 5 z.
    fn ramp(p: DVec3) -> f64 {
        1.0 + 10.0 * p.x + 5.0 * p.z
    }

    /// The ramp's records on a 3 × 3 lattice `spacing` apart in x and z, each with a standard
    /// error of 1e-3.
    fn ramp_lattice(spacing: f64, harmonic_distance: f64, texel: f64) -> Vec<CacheRecord> {
        let mut records = Vec::new();
        for i in 0..3 {
            for k in 0..3 {
                let p = DVec3::new(spacing * i as f64, 0.0, spacing * k as f64);
                records.push(CacheRecord {
                    standard_error: 1e-3,
                    ..record(p, ramp(p), harmonic_distance, texel)
                });
            }
        }
        records
    }

    #[test]
    fn a_ramp_is_read_exactly_between_its_records() {
        // E = 1 + 10 x + 5 z on a 3 × 3 lattice 4 cm apart (texels 1 cm): each record's gradient
        // is the ramp's, so the weighted mean of their extrapolations is the ramp itself.
        let cache = IrradianceCache::new(ramp_lattice(0.04, 1.0, 0.01));
        let x = DVec3::new(0.055, 0.0, 0.021);
        let e = cache.interpolate(x, DVec3::Y).unwrap();
        // Up to the fit's ridge (1e-6 of its normal matrix).
        assert!((e.x - ramp(x)).abs() < 1e-6 * ramp(x), "{e} vs {}", ramp(x));
    }

    #[test]
    fn a_record_near_another_surface_is_read_only_close_to_it() {
        // R = 0.1 (a corner nearby): valid within a R = 0.02.
        let cache = IrradianceCache::new(vec![record(DVec3::ZERO, 1.0, 0.1, 1.0)]);
        assert!(cache.interpolate(DVec3::X * 0.019, DVec3::Y).is_some());
        assert!(cache.interpolate(DVec3::X * 0.021, DVec3::Y).is_none());
    }

    #[test]
    fn records_are_not_read_across_a_bend_nor_off_their_plane() {
        let cache = IrradianceCache::new(vec![record(DVec3::ZERO, 1.0, 1.0, 1.0)]);
        // √(1 − n·n_i) ≥ a: a normal 17° off (1 − cos 17° = 0.044 > 0.04).
        let tilted = DVec3::new(17f64.to_radians().sin(), 17f64.to_radians().cos(), 0.0);
        assert!(cache.interpolate(DVec3::X * 0.01, tilted).is_none());
        // 1 cm away, 5 mm and 3 cm off its plane: within and beyond a tenth of a R = 0.2.
        assert!(
            cache
                .interpolate(DVec3::new(0.01, 0.005, 0.0), DVec3::Y)
                .is_some()
        );
        assert!(
            cache
                .interpolate(DVec3::new(0.01, 0.03, 0.0), DVec3::Y)
                .is_none()
        );
    }

    #[test]
    fn records_whose_neighbours_depart_beyond_their_noise_are_read_only_at_their_points() {
        // A kink (1, 1, 2 along x): no plane fits the three. With gathers this exact it is light
        // changing, and nothing is interpolated; with noise of 2 it could be noise (the flat
        // fit's departure, 3 summed over the channels, within CACHE_AGREEMENT · √2 · 2).
        let kinked = |standard_error: f64| {
            let records = [0.0, 0.1, 0.2]
                .into_iter()
                .zip([1.0, 1.0, 2.0])
                .map(|(x, e)| CacheRecord {
                    standard_error,
                    ..record(DVec3::X * x, e, 1.0, 1.0)
                })
                .collect();
            IrradianceCache::new(records)
        };
        let exact = kinked(1e-3);
        assert_eq!(exact.interpolate(DVec3::X * 0.05, DVec3::Y), None);
        assert_eq!(
            exact.interpolate(DVec3::X * 0.1, DVec3::Y),
            Some(DVec3::ONE)
        );
        assert!(kinked(2.0).interpolate(DVec3::X * 0.05, DVec3::Y).is_some());
    }

    #[test]
    fn the_radius_is_capped() {
        // R infinite (every ray escaped): read within the cap only.
        // Texels 1/160 apart: at most 8 texels, 0.05.
        let cache = IrradianceCache::new(vec![record(DVec3::ZERO, 1.0, f64::INFINITY, 0.00625)]);
        assert!(cache.interpolate(DVec3::X * 0.049, DVec3::Y).is_some());
        assert!(cache.interpolate(DVec3::X * 0.051, DVec3::Y).is_none());
        assert!(!cache.is_empty() && cache.len() == 1);
    }

    #[test]
    fn each_atlas_keeps_its_own_lattice_and_cap() {
        // Two atlases in one cache: a ramp on a coarse one (texels 4 cm, records 16 cm apart,
        // as an atlas shrunk four times to fit `max_atlas_size` has), and one record of a fine
        // atlas (texels 1 cm) far away. The coarse records find their lattice neighbours
        // (within 1.5 × 16 cm) and so the ramp's gradient, and are read up to 8 coarse texels,
        // 32 cm: a point 10 cm from the nearest reads the ramp exactly. Measured in the fine
        // texels, its neighbours (within 6 cm) and cap (8 cm) would leave it to gather for
        // itself. The fine record is still read within 8 of its own texels only.
        let mut records = ramp_lattice(0.16, f64::INFINITY, 0.04);
        let far = DVec3::new(10.0, 0.0, 0.0);
        records.push(record(far, 1.0, f64::INFINITY, 0.01));
        let cache = IrradianceCache::new(records);
        let x = DVec3::new(0.22, 0.0, 0.084);
        let e = cache.interpolate(x, DVec3::Y).unwrap();
        assert!((e.x - ramp(x)).abs() < 1e-6 * ramp(x), "{e} vs {}", ramp(x));
        assert!(
            cache
                .interpolate(far + DVec3::X * 0.079, DVec3::Y)
                .is_some()
        );
        assert!(
            cache
                .interpolate(far + DVec3::X * 0.081, DVec3::Y)
                .is_none()
        );
    }
}
