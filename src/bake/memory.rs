//! Memory a bake will need, estimated from its counts before the big allocations are made, and
//! the limit it must stay under ([`BakeSettings::memory_limit`]).
//!
//! Data flow: after the unwrap, the atlases' texel count; after the surfaces are built and
//! before they are cut, the element count ([`crate::core::patches::element_count`], counted
//! without cutting anything) → [`Estimate`] → [`Estimate::check`]: over the limit, the bake stops within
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
//! Light layers ([`super::layers`]) add, per layer, the solver's books and the solution of each
//! element and, per texel, its direct light and the layer's lightmap: measured on the furnished
//! room with its three layers (`radiosity bake assets/furnished_room.glb --layers per-light`,
//! 55,008 elements, 1,270,707 texels), a peak of 521 MiB against 366 without: some 52 MiB a
//! layer, which [`BYTES_PER_LAYER_TEXEL`] and [`BYTES_PER_LAYER_ELEMENT`] round up (the
//! estimate: 667 MiB).
//!
//! Writing the files: each atlas page is encoded straight from the instances' lightmaps
//! ([`crate::io::pages::PageView`]: 4 bytes a page texel for which map owns it), never
//! assembled, so the files cost their encoded bytes, inside [`BYTES_PER_TEXEL`].
//!
//! Limits: an estimate, not an accounting: xatlas's own working memory, bounded by
//! `max_atlas_size` per instance, is not counted, nor is a final gather's per-thread state.

use super::{BakeError, BakeSettings};

/// Peak bytes the bake holds per element.
pub const BYTES_PER_ELEMENT: u64 = 1_536;
/// Peak bytes the bake holds per lightmap texel.
pub const BYTES_PER_TEXEL: u64 = 224;
/// Peak bytes each light layer adds per element (six arrays of books, the layer's solution and
/// field).
pub const BYTES_PER_LAYER_ELEMENT: u64 = 320;
/// Peak bytes each light layer adds per texel (its direct light, its lightmap, its file).
pub const BYTES_PER_LAYER_TEXEL: u64 = 64;
/// The process before any scene: code, the dome, the thread pool.
pub const BASE_BYTES: u64 = 32 << 20;
/// The share of the machine's memory a bake may use when no limit is given.
pub const DEFAULT_SHARE: f64 = 0.75;

/// What a bake's counts will cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimate {
    pub elements: u64,
    pub texels: u64,
    /// Light layers kept apart (0 without layers).
    pub layers: u64,
}

impl Estimate {
    /// Estimated peak bytes.
    pub fn bytes(&self) -> u64 {
        BASE_BYTES
            .saturating_add(self.elements.saturating_mul(BYTES_PER_ELEMENT))
            .saturating_add(self.texels.saturating_mul(BYTES_PER_TEXEL))
            .saturating_add(
                self.layers.saturating_mul(
                    (self.elements.saturating_mul(BYTES_PER_LAYER_ELEMENT))
                        .saturating_add(self.texels.saturating_mul(BYTES_PER_LAYER_TEXEL)),
                ),
            )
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
    fn an_estimate_over_the_limit_names_the_counts_and_the_flags() {
        let estimate = Estimate {
            elements: 20_000_000,
            texels: 50_000_000,
            layers: 0,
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
