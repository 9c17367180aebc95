//! `radiosity`: the baker's command line — form factors of one pair, solves of JSON scenes,
//! lightmap bakes of glTF scenes, the speed-vs-error benchmark and dome statistics.
//!
//! Every command prints one JSON object on stdout; an error is one line on stderr and a
//! non-zero exit.

mod args;
mod bake;
#[cfg(feature = "scenes")]
mod bench;
mod progress;
mod solve;

use std::process::ExitCode;

use bevy_radiosity::core::dome::{DeltaRule, Dome};
use bevy_radiosity::core::pair::{Pair, PairSettings};
use clap::Parser;

use args::{Cli, Command, use_threads};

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
        Command::FormFactor {
            pair,
            method,
            dome_frequency,
            hemicube_resolution,
            samples,
            rays,
            delta_rule,
            seed,
            small_receiver_cells,
        } => {
            let text =
                std::fs::read_to_string(&pair).map_err(|e| format!("{}: {e}", pair.display()))?;
            let parsed: Pair =
                serde_json::from_str(&text).map_err(|e| format!("{}: {e}", pair.display()))?;
            let settings = PairSettings {
                method,
                dome_frequency: Some(dome_frequency),
                hemicube_resolution: Some(hemicube_resolution),
                samples,
                rays: Some(rays),
                delta_rule,
                seed,
                small_receiver_cells,
            };
            let result = parsed
                .evaluate(&settings)
                .map_err(|e| format!("{}: {e}", pair.display()))?;
            serde_json::to_string(&result).map_err(|e| e.to_string())
        }
        Command::Solve {
            scene,
            solver,
            report,
            quiet,
        } => {
            use_threads(solver.threads)?;
            let result = solve::solve(&scene, &solver, quiet)?;
            let json = serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?;
            if let Some(path) = report {
                write_atomically(&path, json.as_bytes())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(json)
        }
        Command::Bake(args) => bake::run(&args),
        Command::Rebake {
            dir,
            scene,
            out,
            report,
            exr,
            lightmap_pages,
            quiet,
        } => bake::rebake(&bake::Rebake {
            dir: &dir,
            scene: &scene,
            out: out.as_deref().unwrap_or(&dir),
            report: report.as_deref(),
            formats: bevy_radiosity::io::output::OutputFormats {
                exr,
                pages: lightmap_pages.unwrap_or_else(|| bake::pages_of(&dir)),
            },
            quiet,
        }),
        #[cfg(feature = "scenes")]
        Command::Bench { out, quick } => bench::run(&out, quick),
        #[cfg(feature = "scenes")]
        Command::BenchLevels {
            out,
            triangles,
            work,
            limit_seconds,
            bake_args,
        } => bench::levels::run(
            &out,
            &triangles,
            &work,
            std::time::Duration::from_secs(limit_seconds),
            &bake_args,
        ),
        Command::Dome { frequency } => {
            let dome = Dome::hemisphere(frequency, glam::DQuat::IDENTITY, DeltaRule::Exact);
            serde_json::to_string(&dome.stats).map_err(|e| e.to_string())
        }
    }
}

/// Writes to a temporary file beside `path`, then renames it over `path`: a reader sees the old
/// file or the new one, never half of one.
fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    bevy_radiosity::io::output::write_atomic(path, bytes)
}
