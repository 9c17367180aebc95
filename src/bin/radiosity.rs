//! `radiosity`: the command-line front of the radiosity core.
//!
//! - `radiosity form-factor PAIR.json [--method …]` prints one JSON object with the form factor.
//! - `radiosity dome [--frequency N]` prints the geodesic dome's statistics.
//!
//! Errors print one line on stderr and exit with status 1 (2 for bad arguments, from clap).

use std::path::PathBuf;
use std::process::ExitCode;

use bevy_radiosity::dome::{DeltaRule, Dome};
use bevy_radiosity::pair::{Pair, PairMethod, PairSettings};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "radiosity", version, about = "Radiosity by progressive refinement with geodesic-dome form factors")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Area-averaged form factor F(from → to) between two polygons, with occluders.
    FormFactor {
        /// JSON: {"from": [[x,y,z],…], "to": [[x,y,z],…], "occluders": [[[x,y,z],…],…]}
        pair: PathBuf,
        #[arg(long, value_enum, default_value_t = PairMethod::Dome)]
        method: PairMethod,
        /// Icosahedron subdivision frequency (about 10·N² cells above the horizon).
        #[arg(long, default_value_t = 32)]
        dome_frequency: u32,
        /// Hemicube top-face resolution N (side faces N × N/2).
        #[arg(long, default_value_t = 128)]
        hemicube_resolution: u32,
        /// Stratified shooting points over `from` [default: 64 dome/hemicube, 256 raycast,
        /// 4096 quadrature points analytic].
        #[arg(long)]
        samples: Option<usize>,
        /// Rays per shooting point (raycast).
        #[arg(long, default_value_t = 4096)]
        rays: u32,
        /// Delta form factors of dome cells / hemicube pixels.
        #[arg(long, value_enum, default_value_t = DeltaRule::Exact)]
        delta_rule: DeltaRule,
        /// Seed of the per-point dome rotations and ray directions.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Statistics of a geodesic dome: cells, clipped cells, raw delta sum, area ratio.
    Dome {
        #[arg(long, default_value_t = 32)]
        frequency: u32,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(json) => {
            println!("{json}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {}", message.replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<String, String> {
    match command {
        Command::FormFactor { pair, method, dome_frequency, hemicube_resolution, samples, rays, delta_rule, seed } => {
            let text = std::fs::read_to_string(&pair).map_err(|e| format!("{}: {e}", pair.display()))?;
            let parsed: Pair = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", pair.display()))?;
            let settings = PairSettings {
                method,
                dome_frequency: Some(dome_frequency),
                hemicube_resolution: Some(hemicube_resolution),
                samples,
                rays: Some(rays),
                delta_rule,
                seed,
            };
            let result = parsed.evaluate(&settings).map_err(|e| format!("{}: {e}", pair.display()))?;
            serde_json::to_string(&result).map_err(|e| e.to_string())
        }
        Command::Dome { frequency } => {
            let dome = Dome::hemisphere(frequency, glam::DQuat::IDENTITY, DeltaRule::Exact);
            serde_json::to_string(&dome.stats).map_err(|e| e.to_string())
        }
    }
}
