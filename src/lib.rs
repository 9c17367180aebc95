//! # bevy_radiosity
//!
//! Radiosity lightmap baking by progressive refinement, with form factors from a geodesic dome
//! and a 2D tree (the method of the paper in `docs/design.md`), the hemicube as the baseline, and
//! Monte Carlo ray casting as the reference.
//!
//! Data flows one way:
//! [`scene`] (validated polygons) → [`patches`] (patches shoot, elements receive) →
//! [`formfactor`] (dome / hemicube / ray casting, per shooting point) → [`solver`] (progressive
//! refinement) → per-element radiosity.
//!
//! The core is plain Rust with `glam` (the same 0.32 as Bevy 0.19) and compiles without Bevy;
//! the `bevy` feature (on by default) adds [`bevy_adapter`], which turns Bevy meshes into scenes.

pub mod bake;
pub mod benchmark;
#[cfg(feature = "bevy")]
pub mod bevy_adapter;
pub mod cornell;
#[cfg(feature = "bake")]
pub mod demo;
pub mod dome;
pub mod formfactor;
pub mod geometry;
pub mod gltf_export;
pub mod gltf_import;
pub mod kdtree;
pub mod lightmap;
pub mod lights;
pub mod output;
pub mod pair;
pub mod patches;
#[cfg(feature = "bake")]
pub mod plugin;
pub mod reconstruct;
pub mod room;
#[cfg(feature = "bevy")]
pub mod runtime;
pub mod scene;
pub mod solver;
pub mod xatlas;
