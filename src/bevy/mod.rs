//! The Bevy layer: a thin adapter over the bake.
//!
//! - [`runtime`] (feature `bevy`): `BakedLightmapsPlugin`, what a game ships — it reads a bake's
//!   manifest and applies its lightmaps, and compiles none of the baking code; [`light_layers`]
//!   recombines a layered bake's lightmaps when a light's layer weight changes;
//! - `plugin` (feature `bake`): `RadiosityPlugin`, baking inside a running app — Bevy meshes,
//!   materials and lights become the bake's scene, the bake runs on its own thread, previews and
//!   the result are swapped into the materials;
//! - `remote` (feature `remote`): the Bevy Remote Protocol methods that start, watch and cancel a
//!   bake from an editor or a script;
//! - `demo` (feature `bake`): the Cornell box app the examples share.

#[cfg(feature = "bake")]
pub mod demo;
pub mod light_layers;
#[cfg(feature = "bake")]
pub mod plugin;
#[cfg(feature = "remote")]
pub mod remote;
pub mod runtime;
