//! # bevy_radiosity
//!
//! Radiosity lightmap baking by progressive refinement, with form factors from a geodesic dome
//! and a 2D tree (the method of the paper in `docs/design.md`), the hemicube as the baseline, and
//! Monte Carlo ray casting as the reference.
//!
//! The crate is four wings, and data flows one way through them:
//! - [`io`]: glTF scenes in ([`io::gltf_import`]), lightmaps packed into atlas pages
//!   ([`io::pages`]) and the lightmapped glTF out ([`io::output`], [`io::gltf_export`]), and the
//!   [`io::manifest`] a game loads;
//! - [`core`]: the engine-independent radiosity method — validated polygons ([`core::scene`]),
//!   patches that shoot and elements that receive ([`core::patches`], split where light changes by
//!   [`core::refine`]), the dome and its 2D tree ([`core::dome`], [`core::kdtree`]), form factors
//!   ([`core::formfactor`]), the progressive-refinement [`core::solver`], and the element field
//!   ([`core::field`]) that makes the solution continuous;
//! - [`bake`]: the lightmap bake as named phases over the core (unwrap → subdivide → direct →
//!   solve → gather → texels → irradiance volumes), shared by the CLI and the Bevy plugin; a bake
//!   keeps its solve ([`bake::state`]), and a re-bake of edited lights resumes from it; with
//!   per-light layers ([`bake::layers`]) each light is baked apart on one solve, for a game to
//!   weigh at runtime and a re-bake of their brightness to reweigh;
//! - `bevy`: the Bevy layer, a thin adapter — the runtime plugin a game ships, the in-app bake,
//!   its remote methods and a demo.
//!
//! Features: `baker` (default) — `core`, `bake`, `io` and the `radiosity` CLI, plain Rust with
//! `glam` (the same 0.32 as Bevy 0.19), no Bevy; `bevy` (default) — the runtime plugin
//! (`bevy::runtime`, `bevy::light_layers`) a game ships, which with `baker` off compiles none of
//! the baking code (only [`io::manifest`] and [`io::rgb9e5`]); `bake` (default) — baking inside a Bevy app (`bevy::plugin`, `bevy::demo`);
//! `remote` (default) — Bevy Remote Protocol methods for it (`bevy::remote`); `scenes` — the
//! generated test scenes ([`scenes`]) that tests, benchmarks and studies measure, and the CLI's
//! `bench` command.

#[cfg(feature = "baker")]
pub mod bake;
#[cfg(feature = "bevy")]
pub mod bevy;
#[cfg(feature = "baker")]
pub mod core;
pub mod io;
#[cfg(any(feature = "scenes", all(test, feature = "baker")))]
pub mod scenes;
