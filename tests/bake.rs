//! The lightmap bake end to end: glTF in (written with the crate's glb writer), unwrap, texels,
//! values against closed forms, probes against texels, files, determinism, bad input.

mod common;
#[path = "bake/helpers.rs"]
mod helpers;

#[path = "bake/adaptive.rs"]
mod adaptive;
#[path = "bake/atlas.rs"]
mod atlas;
#[path = "bake/cli.rs"]
mod cli;
#[path = "bake/closed_forms.rs"]
mod closed_forms;
#[path = "bake/gather_and_probes.rs"]
mod gather_and_probes;
#[path = "bake/hard_cases.rs"]
mod hard_cases;
#[path = "bake/irradiance_volumes.rs"]
mod irradiance_volumes;
#[path = "bake/layers.rs"]
mod layers;
#[path = "bake/limits.rs"]
mod limits;
#[path = "bake/meshes.rs"]
mod meshes;
#[path = "bake/progress.rs"]
mod progress;
#[path = "bake/rebake.rs"]
mod rebake;
#[path = "bake/robustness.rs"]
mod robustness;
