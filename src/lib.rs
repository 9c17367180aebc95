//! # bevy_radiosity
//!
//! Radiosity lightmap baking by progressive refinement, with form factors from a geodesic dome
//! and a 2D tree (the method of the paper in `docs/design.md`), the hemicube as the baseline, and
//! Monte Carlo ray casting as the reference.
//!
//! Data flows one way:
//! [`scene`] (validated polygons) → [`patches`] (patches shoot, elements receive; [`refine`]
//! splits elements where light changes) →
//! [`formfactor`] (dome / hemicube / ray casting, per shooting point) → [`solver`] (progressive
//! refinement) → per-element radiosity → texels ([`reconstruct`]: exact direct light plus the
//! elements' interpolated field, or with a final gather [`gather`]ed per texel).
//!
//! Features (all on by default): `baker` — the engine-independent core and the `radiosity` CLI,
//! plain Rust with `glam` (the same 0.32 as Bevy 0.19), no Bevy; `bevy` — the runtime plugin
//! (`runtime`) a game ships, which with `baker` off compiles none of the baking code (only
//! [`manifest`]); `bake` — baking inside a Bevy app (`plugin`, `bevy_adapter`, `demo`); `remote` —
//! Bevy Remote Protocol methods for it (`remote`).

#[cfg(feature = "baker")]
pub mod bake;
#[cfg(feature = "baker")]
pub mod benchmark;
#[cfg(feature = "bake")]
pub mod bevy_adapter;
#[cfg(feature = "baker")]
pub mod contact;
#[cfg(feature = "baker")]
pub mod cornell;
#[cfg(feature = "bake")]
pub mod demo;
#[cfg(feature = "baker")]
pub mod dome;
#[cfg(feature = "baker")]
pub mod formfactor;
#[cfg(feature = "baker")]
pub mod gather;
#[cfg(feature = "baker")]
pub mod geometry;
#[cfg(feature = "baker")]
pub mod gltf_export;
#[cfg(feature = "baker")]
pub mod gltf_import;
#[cfg(feature = "baker")]
pub mod irradiance_cache;
#[cfg(feature = "baker")]
pub mod kdtree;
#[cfg(feature = "baker")]
pub mod lightmap;
#[cfg(feature = "baker")]
pub mod lights;
pub mod manifest;
#[cfg(feature = "baker")]
pub mod output;
#[cfg(feature = "baker")]
pub mod pair;
#[cfg(feature = "baker")]
pub mod patches;
#[cfg(feature = "bake")]
pub mod plugin;
#[cfg(feature = "baker")]
pub mod reconstruct;
#[cfg(feature = "baker")]
pub mod refine;
#[cfg(feature = "remote")]
pub mod remote;
#[cfg(feature = "baker")]
pub mod room;
#[cfg(feature = "bevy")]
pub mod runtime;
#[cfg(feature = "baker")]
pub mod scene;
#[cfg(feature = "baker")]
pub mod sealing;
#[cfg(feature = "baker")]
pub mod solver;
#[cfg(feature = "baker")]
pub mod xatlas;
