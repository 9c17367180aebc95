//! The bake's kept state: what an energy-delta re-bake starts from
//! ([`crate::core::solver::SolverState`] and its module's docs for the method). A finished bake
//! leaves its converged solve, the direct light its sources put on each element and the
//! settings it ran with; a re-bake of an edited scene (a light brighter, recoloured or moved,
//! an emitter or an albedo changed) rebuilds the element mesh, checks it is the one the state
//! was solved on, and shoots only the difference.
//!
//! Data flow: the solve phase → [`BakeState`] in [`super::Baked`] → `bake_state.bin` beside the
//! lightmaps ([`BakeState::to_bytes`], written atomically with them) → [`BakeState::from_bytes`]
//! → [`super::bake_from`], which resumes the solve where the element meshes agree and bakes
//! afresh, with the reason in the report, where they do not.
//!
//! File layout, version [`STATE_VERSION`]: the magic `RADSTATE`, the version (u32 LE), then one
//! zstd frame holding a JSON header's length (u32 LE), the header (settings, hashes, counts,
//! the solver's books) and the per-element and per-patch arrays as f64 LE, in the order of
//! [`ARRAYS`]. Limits: the element mesh must be uniform (an adaptive mesh follows the light it
//! was refined for); the texels' direct light and the final gather are computed again.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::BakeSettings;
use super::irradiance_volume::VolumeBox;
use crate::core::patches::Discretization;
use crate::core::solver::{EnergyBalance, SolverState};

/// The state file's version: a re-bake refuses any other, with an error naming both.
pub const STATE_VERSION: u32 = 1;

const MAGIC: &[u8; 8] = b"RADSTATE";

/// The most a state's body may unpack to (a crafted file cannot make a reader allocate more):
/// 4 GiB, some 20 M elements.
const MAX_BODY_BYTES: u64 = 1 << 32;

/// The arrays after the header, in file order: per element unless named per patch or surface.
pub const ARRAYS: [&str; 9] = [
    "element_albedo",
    "radiosity",
    "irradiance",
    "direct_irradiance",
    "element_unshot",
    "from_emitters",
    "from_lights",
    "patch_unshot",
    "surface_emission",
];

/// What a finished bake keeps for a re-bake.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeState {
    /// The settings the bake was asked for (a re-bake runs with them).
    pub settings: BakeSettings,
    /// The irradiance volumes it baked (a re-bake bakes them again).
    pub volumes: Vec<VolumeBox>,
    /// blake3 of the element mesh ([`mesh_hash`]).
    pub mesh_hash: String,
    /// How many resumed bakes in a row led to this state (0: a fresh bake's).
    pub resumes: u32,
    /// Per element, the direct irradiance from emitting surfaces and from punctual lights.
    pub from_emitters: Vec<DVec3>,
    pub from_lights: Vec<DVec3>,
    pub solver: SolverState,
}

#[derive(Serialize, Deserialize)]
struct Header {
    settings: BakeSettings,
    #[serde(default)]
    volumes: Vec<VolumeBox>,
    mesh_hash: String,
    #[serde(default)]
    resumes: u32,
    elements: usize,
    patches: usize,
    surfaces: usize,
    energy: EnergyBalance,
    shots: usize,
    first_shot_power: Option<f64>,
    shots_by_level: Vec<usize>,
}

/// blake3 over the element mesh: every patch's surface and element range, every element's
/// surface, patch and corners (f64 bits). Any change of geometry, units or subdivision changes it.
pub fn mesh_hash(discretization: &Discretization) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(&(discretization.patches.len() as u64).to_le_bytes());
    for p in &discretization.patches {
        for v in [p.surface, p.first_element, p.element_count] {
            hasher.update(&v.to_le_bytes());
        }
    }
    hasher.update(&(discretization.elements.len() as u64).to_le_bytes());
    for e in &discretization.elements {
        hasher.update(&e.surface.to_le_bytes());
        hasher.update(&e.patch.to_le_bytes());
        for v in e.vertices() {
            for c in v.to_array() {
                hasher.update(&c.to_bits().to_le_bytes());
            }
        }
    }
    hasher.finalize().to_hex().to_string()
}

impl BakeState {
    /// The state file's bytes (see the module docs).
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let s = &self.solver;
        let header = Header {
            settings: self.settings,
            volumes: self.volumes.clone(),
            mesh_hash: self.mesh_hash.clone(),
            resumes: self.resumes,
            elements: s.radiosity.len(),
            patches: s.patch_unshot.len(),
            surfaces: s.surface_emission.len(),
            energy: s.energy,
            shots: s.shots,
            first_shot_power: s.first_shot_power,
            shots_by_level: s.shots_by_level.clone(),
        };
        let json = serde_json::to_vec(&header).map_err(|e| e.to_string())?;
        let mut body = Vec::new();
        body.extend_from_slice(&(json.len() as u32).to_le_bytes());
        body.extend_from_slice(&json);
        for array in self.arrays() {
            for v in array {
                for c in v.to_array() {
                    body.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&ruzstd::encoding::compress_to_vec(
            body.as_slice(),
            ruzstd::encoding::CompressionLevel::Fastest,
        ));
        Ok(out)
    }

    /// Reads a state file; errors name what is wrong (not a state file, another version, a
    /// truncated or inconsistent body).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        use std::io::Read;
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err("not a bake state file".into());
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != STATE_VERSION {
            return Err(format!(
                "a bake state of version {version}; this build reads version {STATE_VERSION}"
            ));
        }
        let mut body = Vec::new();
        ruzstd::decoding::StreamingDecoder::new(&bytes[12..])
            .map_err(|e| format!("zstd: {e}"))?
            .take(MAX_BODY_BYTES + 1)
            .read_to_end(&mut body)
            .map_err(|e| format!("zstd: {e}"))?;
        if body.len() as u64 > MAX_BODY_BYTES {
            return Err("a bake state that unpacks to more than 4 GiB".into());
        }
        let truncated = || "a truncated bake state".to_string();
        let length = u32::from_le_bytes(body.get(..4).ok_or_else(truncated)?.try_into().unwrap());
        let end = (length as usize).checked_add(4).ok_or_else(truncated)?;
        let json = body.get(4..end).ok_or_else(truncated)?;
        let header: Header = serde_json::from_slice(json)
            .map_err(|e| format!("its header: {e} (written by another build?)"))?;
        let mut rest = &body[end..];
        let mut read = |count: usize| -> Result<Vec<DVec3>, String> {
            let bytes = count.checked_mul(24).ok_or_else(truncated)?;
            if rest.len() < bytes {
                return Err(truncated());
            }
            let (mine, tail) = rest.split_at(bytes);
            rest = tail;
            Ok(mine
                .chunks_exact(24)
                .map(|c| {
                    let f = |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap());
                    DVec3::new(f(0), f(1), f(2))
                })
                .collect())
        };
        let n = header.elements;
        let element_albedo = read(n)?;
        let radiosity = read(n)?;
        let irradiance = read(n)?;
        let direct_irradiance = read(n)?;
        let element_unshot = read(n)?;
        let from_emitters = read(n)?;
        let from_lights = read(n)?;
        let patch_unshot = read(header.patches)?;
        let surface_emission = read(header.surfaces)?;
        if !rest.is_empty() {
            return Err("a bake state with bytes after its arrays".into());
        }
        let finite = |a: &[DVec3]| a.iter().all(|v| v.is_finite());
        if ![
            &element_albedo,
            &radiosity,
            &irradiance,
            &direct_irradiance,
            &element_unshot,
            &from_emitters,
            &from_lights,
            &patch_unshot,
            &surface_emission,
        ]
        .iter()
        .all(|a| finite(a))
        {
            return Err("a bake state with values that are not finite".into());
        }
        Ok(BakeState {
            settings: header.settings,
            volumes: header.volumes,
            mesh_hash: header.mesh_hash,
            resumes: header.resumes,
            from_emitters,
            from_lights,
            solver: SolverState {
                element_albedo,
                radiosity,
                irradiance,
                direct_irradiance,
                element_unshot,
                patch_unshot,
                surface_emission,
                energy: header.energy,
                shots: header.shots,
                first_shot_power: header.first_shot_power,
                shots_by_level: header.shots_by_level,
            },
        })
    }

    /// Whether the arrays have the sizes of `discretization` and a scene of `surfaces`.
    pub fn fits(&self, discretization: &Discretization, surfaces: usize) -> bool {
        let n = discretization.elements.len();
        self.solver.fits(discretization, surfaces)
            && self.from_emitters.len() == n
            && self.from_lights.len() == n
    }

    fn arrays(&self) -> [&[DVec3]; 9] {
        let s = &self.solver;
        [
            &s.element_albedo,
            &s.radiosity,
            &s.irradiance,
            &s.direct_irradiance,
            &s.element_unshot,
            &self.from_emitters,
            &self.from_lights,
            &s.patch_unshot,
            &s.surface_emission,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> BakeState {
        let v = |k: usize| (0..k).map(|i| DVec3::new(i as f64, 0.5, -1e-300)).collect();
        BakeState {
            settings: BakeSettings::default(),
            volumes: vec![VolumeBox::axis_aligned("v", DVec3::ZERO, DVec3::ONE)],
            mesh_hash: "abc".into(),
            resumes: 2,
            from_emitters: v(3),
            from_lights: v(3),
            solver: SolverState {
                element_albedo: v(3),
                radiosity: v(3),
                irradiance: v(3),
                direct_irradiance: v(3),
                element_unshot: v(3),
                patch_unshot: v(2),
                surface_emission: v(4),
                energy: EnergyBalance::default(),
                shots: 7,
                first_shot_power: Some(2.5),
                shots_by_level: vec![5, 2],
            },
        }
    }

    #[test]
    fn a_state_round_trips_through_its_bytes() {
        let s = state();
        let bytes = s.to_bytes().unwrap();
        assert_eq!(BakeState::from_bytes(&bytes).unwrap(), s);
    }

    #[test]
    fn other_files_versions_and_truncations_are_refused_with_a_reason() {
        let bytes = state().to_bytes().unwrap();
        assert!(
            BakeState::from_bytes(b"not a state at all")
                .unwrap_err()
                .contains("not a bake state")
        );
        let mut other = bytes.clone();
        other[8] = 99;
        assert!(
            BakeState::from_bytes(&other)
                .unwrap_err()
                .contains("version 99")
        );
        assert!(BakeState::from_bytes(&bytes[..bytes.len() / 2]).is_err());
    }
}
