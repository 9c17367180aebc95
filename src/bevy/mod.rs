//! The Bevy layer: a thin adapter over the bake.
//!
//! - [`runtime`] (feature `bevy`): `BakedLightmapsPlugin`, what a game ships — it reads a bake's
//!   manifest and applies its lightmaps, and compiles none of the baking code;
//! - `plugin` (feature `bake`): `RadiosityPlugin`, baking inside a running app — Bevy meshes,
//!   materials and lights become the bake's scene, the bake runs on its own thread, previews and
//!   the result are swapped into the materials;
//! - `remote` (feature `remote`): the Bevy Remote Protocol methods that start, watch and cancel a
//!   bake from an editor or a script;
//! - `demo` (feature `bake`): the Cornell box app the examples share.

#[cfg(feature = "bake")]
pub mod demo;
#[cfg(feature = "bake")]
pub mod plugin;
#[cfg(feature = "remote")]
pub mod remote;
pub mod runtime;
