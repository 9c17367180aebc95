//! Memory a bake will need, estimated from its counts before the big allocations are made, and
//! the limit it must stay under ([`BakeSettings::memory_limit`]).
//!
//! Data flow: after the unwrap, the atlases' texel count; after the surfaces are built and
//! before they are cut, the element count ([`element_count`], counted without cutting
//! anything) → [`Estimate`] → [`Estimate::check`]: over the limit, the bake stops within
//! seconds with an error naming the counts, the estimate and the flags that lower them, before
//! any of those allocations and before any file is written.
//!
//! The bytes per element and per texel are what the bake holds for each at its peak (elements:
//! the mesh, the solver's per-element state, two BVHs over the receivers and the field's nodes;
//! texels: the plan, the lightmap, its dilation and the encoded files). Measured on the furnished
//! room (`radiosity bake assets/furnished_room.glb --elements-per-patch N --fixed-weak-shots` at
//! N = 1, 2, 4: 18,953, 43,648 and 112,580 elements, 1,267,562 texels, peak 260, 287 and 367 MiB
//! in the report's `peak_memory_mib`): about 1,170 bytes per element and 188 per texel, which the
//! constants below round up by about a third and a fifth.
//!
//! Limits: an estimate, not an accounting: xatlas's own working memory, bounded by
//! `max_atlas_size` per instance, is not counted, nor is a final gather's per-thread state.

use crate::core::patches::{SubdivisionSettings, is_parallelogram};
use crate::core::scene::Scene;

use super::{BakeError, BakeSettings};

/// Peak bytes the bake holds per element.
pub const BYTES_PER_ELEMENT: u64 = 1_536;
/// Peak bytes the bake holds per lightmap texel.
pub const BYTES_PER_TEXEL: u64 = 224;
/// The process before any scene: code, the dome, the thread pool.
pub const BASE_BYTES: u64 = 32 << 20;
/// The share of the machine's memory a bake may use when no limit is given.
pub const DEFAULT_SHARE: f64 = 0.75;

/// What a bake's counts will cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimate {
    pub elements: u64,
    pub texels: u64,
}

impl Estimate {
    /// Estimated peak bytes.
    pub fn bytes(&self) -> u64 {
        BASE_BYTES
            .saturating_add(self.elements.saturating_mul(BYTES_PER_ELEMENT))
            .saturating_add(self.texels.saturating_mul(BYTES_PER_TEXEL))
    }

    /// An error if the estimate is over `limit` bytes, naming what to change.
    pub fn check(&self, limit: u64) -> Result<(), BakeError> {
        let bytes = self.bytes();
        if bytes <= limit {
            return Ok(());
        }
        Err(BakeError::Memory {
            elements: self.elements,
            texels: self.texels,
            estimate: size_text(bytes),
            limit: size_text(limit),
        })
    }
}

/// The limit of a bake with `settings`: `memory_limit`, or [`DEFAULT_SHARE`] of the machine's
/// memory (8 GiB where it cannot be read).
pub fn limit(settings: &BakeSettings) -> u64 {
    settings.memory_limit.unwrap_or_else(|| {
        machine_memory().map_or(8 << 30, |total| (total as f64 * DEFAULT_SHARE) as u64)
    })
}

/// The machine's memory in bytes (Linux `MemTotal`).
pub fn machine_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// How many elements [`crate::core::patches::Discretization::uniform`] cuts `scene` into,
/// counted without cutting: the same patch grid per surface and the same element cuts per
/// patch, but only their counts (clusters of small facets keep each member's elements, so they
/// count as the members do).
pub fn element_count(scene: &Scene, subdivision: &SubdivisionSettings) -> u64 {
    let patch = subdivision.patch_size_for(scene);
    let patch = if patch.is_finite() && patch > 0.0 {
        patch
    } else {
        f64::INFINITY
    };
    let per_edge = subdivision.elements_per_patch_edge.max(1) as u64;
    let element = patch / per_edge as f64;
    // As the cut's `divisions`: ⌈length / size⌉, at least one, at most 2^16.
    let divisions = |length: f64, size: f64| ((length / size).ceil()).clamp(1.0, 65_536.0) as u64;
    // A piece with this longest edge and this many triangles (0: a parallelogram) is one
    // element, or cut into cuts × cuts elements per parallelogram or per triangle of its fan.
    let elements_of_piece = |longest: f64, triangles: u64| {
        let cuts = divisions(longest * (1.0 - 1e-9), element).min(per_edge);
        if cuts == 1 {
            1
        } else {
            triangles.max(1) * cuts * cuts
        }
    };
    scene
        .surfaces
        .iter()
        .map(|surface| {
            let v = &surface.vertices;
            let n = v.len();
            let edge = |k: usize| (v[(k + 1) % n] - v[k]).length();
            let longest = (0..n).map(edge).fold(0.0, f64::max);
            let parallelogram = n == 4 && is_parallelogram(v);
            let fan = if parallelogram { 0 } else { n as u64 - 2 };
            if n <= 4 && longest <= patch {
                return elements_of_piece(longest, fan);
            }
            if parallelogram {
                let (u, w) = ((v[1] - v[0]).length(), (v[3] - v[0]).length());
                let (nu, nw) = (divisions(u, patch), divisions(w, patch));
                let piece = (u / nu as f64).max(w / nw as f64);
                return (nu * nw).saturating_mul(elements_of_piece(piece, 0));
            }
            (1..n - 1)
                .map(|i| {
                    let t = [v[0], v[i], v[i + 1]];
                    let longest = (0..3)
                        .map(|k| (t[(k + 1) % 3] - t[k]).length())
                        .fold(0.0, f64::max);
                    let m = divisions(longest, patch);
                    (m * m).saturating_mul(elements_of_piece(longest / m as f64, 1))
                })
                .fold(0u64, u64::saturating_add)
        })
        .fold(0u64, u64::saturating_add)
}

/// `bytes` as people read sizes: "512 MiB", "23.4 GiB".
pub fn size_text(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 || value >= 100.0 {
        format!("{value:.0} {}", UNITS[unit])
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// Parses a size: a number of bytes, or one with a unit `KiB`, `MiB`, `GiB`, `TiB` (powers of
/// 1024) or `KB`, `MB`, `GB`, `TB` (powers of 1000), e.g. `64MiB`, `2GiB`, `1.5 GB`.
pub fn parse_size(text: &str) -> Result<u64, String> {
    let text = text.trim();
    let split = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    let number: f64 = number
        .parse()
        .map_err(|_| format!("{text:?} is not a size like 512MiB or 2GiB"))?;
    let scale: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "kib" | "k" => 1024.0,
        "mib" | "m" => 1024.0 * 1024.0,
        "gib" | "g" => 1024.0 * 1024.0 * 1024.0,
        "tib" | "t" => 1024f64.powi(4),
        "kb" => 1e3,
        "mb" => 1e6,
        "gb" => 1e9,
        "tb" => 1e12,
        _ => {
            return Err(format!(
                "{text:?}: unknown unit (use KiB, MiB, GiB, TiB, KB, MB, GB or TB)"
            ));
        }
    };
    let bytes = number * scale;
    if !bytes.is_finite() || bytes < 1.0 || bytes > u64::MAX as f64 {
        return Err(format!("{text:?} is not a size of at least one byte"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::patches::Discretization;
    use crate::core::scene::Surface;
    use glam::DVec3;

    #[test]
    fn sizes_parse_in_both_kinds_of_unit_and_print_back() {
        assert_eq!(parse_size("64MiB"), Ok(64 << 20));
        assert_eq!(parse_size("2 GiB"), Ok(2 << 30));
        assert_eq!(parse_size("1.5GB"), Ok(1_500_000_000));
        assert_eq!(parse_size("4096"), Ok(4096));
        for bad in ["", "MiB", "-1GiB", "0", "2 parsecs", "nan"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
        assert_eq!(size_text(512 << 20), "512 MiB");
        assert_eq!(size_text((234 << 30) / 10), "23.4 GiB");
    }

    #[test]
    fn the_element_count_is_the_cuts_own_without_cutting() {
        let grey = DVec3::splat(0.5);
        let surface = |name: &str, v: Vec<DVec3>| Surface::new(name, v, grey, DVec3::ZERO);
        let scene = Scene::new(vec![
            // A 1 × 0.5 m wall, a thin 1 × 0.1 m strip (pieces longer than they are wide), a
            // triangle with a 0.76 m edge, a trapezoid (two triangles) and a small facet.
            surface(
                "wall",
                vec![
                    DVec3::ZERO,
                    DVec3::X,
                    DVec3::new(1.0, 0.5, 0.0),
                    DVec3::new(0.0, 0.5, 0.0),
                ],
            ),
            surface(
                "strip",
                vec![
                    DVec3::new(0.0, 0.0, 2.0),
                    DVec3::new(1.0, 0.0, 2.0),
                    DVec3::new(1.0, 0.1, 2.0),
                    DVec3::new(0.0, 0.1, 2.0),
                ],
            ),
            surface(
                "triangle",
                vec![
                    DVec3::new(0.0, 0.0, 1.0),
                    DVec3::new(0.7, 0.0, 1.0),
                    DVec3::new(0.0, 0.3, 1.0),
                ],
            ),
            surface(
                "trapezoid",
                vec![
                    DVec3::new(0.0, 0.0, 3.0),
                    DVec3::new(0.9, 0.0, 3.0),
                    DVec3::new(0.6, 0.4, 3.0),
                    DVec3::new(0.2, 0.4, 3.0),
                ],
            ),
            surface(
                "facet",
                vec![
                    DVec3::new(0.0, 0.0, 4.0),
                    DVec3::new(0.1, 0.0, 4.0),
                    DVec3::new(0.0, 0.1, 4.0),
                ],
            ),
        ]);
        for per_edge in [1, 2, 3, 4] {
            for patch_size in [0.25, 0.13, 10.0] {
                let settings = SubdivisionSettings {
                    patch_size: Some(patch_size),
                    elements_per_patch_edge: per_edge,
                    ..SubdivisionSettings::default()
                };
                let cut = Discretization::uniform(&scene, &settings)
                    .unwrap()
                    .elements
                    .len();
                assert_eq!(
                    element_count(&scene, &settings),
                    cut as u64,
                    "{per_edge}, {patch_size}"
                );
            }
        }
    }

    #[test]
    fn the_element_count_is_exact_on_the_bundled_scenes() {
        let room = crate::scenes::room::furnished_room(60, Some(crate::scenes::room::ROUND_DETAIL));
        for scene in [crate::scenes::cornell::cornell_box(), room] {
            for per_edge in [1, 2, 4] {
                let settings = SubdivisionSettings {
                    elements_per_patch_edge: per_edge,
                    ..SubdivisionSettings::default()
                };
                let cut = Discretization::uniform(&scene, &settings)
                    .unwrap()
                    .elements
                    .len();
                assert_eq!(element_count(&scene, &settings), cut as u64, "{per_edge}");
            }
        }
    }

    #[test]
    fn an_estimate_over_the_limit_names_the_counts_and_the_flags() {
        let estimate = Estimate {
            elements: 20_000_000,
            texels: 50_000_000,
        };
        assert!(estimate.bytes() > 32 << 30);
        let error = estimate.check(8 << 30).unwrap_err().to_string();
        for part in [
            "20000000 elements",
            "50000000 texels",
            "GiB",
            "--memory-limit",
            "--patch-size",
        ] {
            assert!(error.contains(part), "{part}: {error}");
        }
        assert!(estimate.check(u64::MAX).is_ok());
    }
}
