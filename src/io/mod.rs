//! The bake's edges: scenes in, files out.
//!
//! Data flows one way: a glTF file → [`gltf_import`] (instances, materials, textures, lights) →
//! the bake → [`output`] (the instances' lightmaps packed into shared atlas pages ([`pages`]) as
//! KTX2 ([`ktx2`], what a game ships), a PNG preview and, where asked, an EXR, written
//! atomically, with the lightmapped glTF from [`gltf_export`]) and the [`manifest`] that the
//! runtime plugin reads.
//! Only the manifest is compiled without the `baker` feature: a game that ships lightmaps needs
//! nothing else from here.

#[cfg(feature = "baker")]
pub mod gltf_export;
#[cfg(feature = "baker")]
pub mod gltf_import;
#[cfg(feature = "baker")]
pub mod ktx2;
pub mod manifest;
#[cfg(feature = "baker")]
pub mod output;
#[cfg(feature = "baker")]
pub mod pages;
pub mod rgb9e5;
