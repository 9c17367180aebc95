//! Adaptive against uniform elements at equal element counts: probe RMS error against a
//! converged fine reference, on the bundled Cornell box and furnished room, all in one run.
//!
//! Probes are points spread uniformly by area over every triangle (seeded, so every run uses
//! the same ones); each reads the irradiance the lightmap stores there (exact direct light plus
//! the element field's indirect light, [`bevy_radiosity::core::field`]). The error is
//! √(Σ (E − E_ref)² / Σ E_ref²), channels summed. Both modes run the bake's default solver
//! settings (and, on the Cornell box, once more with the reference's solver, so that the element
//! mesh is all that differs), with direct light per texel (the default) and again with direct
//! light carried by the elements (`DirectLighting::Elements`, where refinement has the lights'
//! shadows to find). Adaptive runs start from 1 and from 2 (the bake's default) elements per
//! patch edge and get the uniform runs' element counts as budgets. On the Cornell box the
//! uniform runs also run with patches shooting uniformly, with the mean nodal rule and with the
//! conserving one (those whose elements carry direct light: with the gradient rule), to show
//! what those choices buy; the runs with the accurate solver are split by where their
//! error lies (near contacts, and per surface).
//!
//! The reference gathers each probe's reflected light over its hemisphere
//! ([`bevy_radiosity::bake::gather`]: exact direct light at every ray's hit, the fine solve's field for
//! the light reflected more than once) instead of interpolating it from an element mesh, so its
//! error does not follow any mesh's pattern, and the solve under it averages out its elements'
//! form-factor noise. On the Cornell box: patches of 1/16 m with 2 elements per edge, a dome of
//! frequency 64, 4 shooting points and 64 near-field points, unshot 1e-4, 4,096 rays a probe; on
//! the furnished room: the default patches with 4 elements per edge, the default solver, unshot
//! 1e-4, 1,024 rays a probe. References are kept in target/ between runs.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example adaptive_refinement -- cornell`
//! (or `room`, or both when no argument; `cornell-elements` / `room-elements` for the runs
//! whose elements carry direct light alone, `cornell-patches` for uniform runs at smaller
//! patches, `cornell-shooters` for both modes with smaller patches and with shooters that split
//! with their elements, `room-patches` for both modes on the room with patches of 0.5 m,
//! `cornell-floor` for finer uniform meshes, deeper refinement, the finest mesh's
//! form-factor noise and a second reference, the same method's own finest mesh,
//! `cornell-texels` for refinement allowed down to a quarter of the bake's texel (also at a
//! finer dome) and the contact criterion's weight, `cornell-small-receivers` for both modes
//! with the small receivers' form factors exact (`DomeSettings::small_receiver_cells`,
//! `SolverSettings::reciprocal_near_field`) at the bake's texel and below it, and
//! `cornell-small-receivers-cost` for each of those options alone,
//! `cornell-gather` and `room-gather` for the final gather, `BakeSettings::final_gather_rays`,
//! `cornell-cache` for its irradiance cache beside the gather everywhere, the room's only
//! gathered run, `headroom` for the equidistribution bound, what any element mesh could gain
//! on each scene, `reference-noise` for the references' own noise, each computed again with
//! another seed, and `room-weak-shots` for the room's runs with the weak-shot floor fixed, as
//! its other tables keep it, following the elements, as the bake does, and at full resolution;
//! the Cornell box's default-solver study runs its uniform meshes with the floor fixed and at
//! full resolution too, and sets the adaptive runs against the latter as well) prints the Markdown
//! tables in docs/studies/adaptive.md.

mod headroom;
mod measure;
mod study;
mod tables;

use bevy_radiosity::bake::DirectLighting;
use bevy_radiosity::core::field::NodalRule;
use headroom::headroom_table;
use measure::{CORNELL, Measured};
use study::{Study, small_receivers_exact, study};
use tables::{
    final_gather_table, reference_noise_table, small_receivers_cost_table, weak_shots_table,
};

fn main() {
    let which = std::env::args().nth(1);
    if which.as_deref().is_none_or(|w| w == "cornell") {
        study(&Study {
            name: "Cornell box, the bake's default solver",
            hq_runs: false,
            shooting_ablation: true,
            rule_ablation: Some(NodalRule::Conserving),
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, the accurate solver (4 shooting points, 64 near-field points, every shot at full resolution)",
            shooting_ablation: true,
            error_breakdown: true,
            rule_ablation: Some(NodalRule::Conserving),
            ..Study::CORNELL_ACCURATE
        });
    }
    if which
        .as_deref()
        .is_none_or(|w| w == "cornell" || w == "cornell-elements")
    {
        study(&Study {
            name: "Cornell box, direct light from the elements (the accurate solver)",
            direct_light: DirectLighting::Elements,
            error_breakdown: true,
            rule_ablation: Some(NodalRule::Gradient),
            ..Study::CORNELL_ACCURATE
        });
    }
    if which.as_deref() == Some("cornell-floor") {
        // Where the Cornell box's error stops falling: uniform meshes twice as fine as the
        // other tables', adaptive runs allowed to refine deeper (4 passes, every mark above 1%
        // of the mean), the finest mesh's form-factor noise; then the same runs against the
        // same method's own finest mesh instead of the gathered reference.
        let finer = Study {
            per_edge: &[2, 3, 4, 6, 8, 12],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, finer meshes and deeper refinement (the accurate solver)",
            noise_table: true,
            ..finer
        });
        study(&Study {
            name: "Cornell box, the same runs against the same method's finest mesh (16 elements per patch edge, dome f = 64)",
            scene: Measured {
                reference: (0.25, 16),
                rays: 0,
                ..CORNELL
            },
            ..finer
        });
    }
    if which.as_deref() == Some("cornell-shooters") {
        // Finer shooters for both modes (patches of 0.125 m instead of 0.25 m; adaptive runs
        // also refined deeper), and shooters that refine with their elements.
        let shooters = Study {
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            ..Study::CORNELL_ACCURATE
        };
        let small_patches = Study {
            shooters: Some((0.125, 0)),
            ..shooters
        };
        study(&Study {
            name: "Cornell box, patches of 0.125 m (the accurate solver)",
            ..small_patches
        });
        study(&Study {
            name: "Cornell box, patches of 0.125 m, deeper refinement (4 passes, marks above 1% of the mean; the accurate solver)",
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            ..small_patches
        });
        study(&Study {
            name: "Cornell box, single-element patches split with their elements (`--patch-splits 2`, the accurate solver)",
            adaptive_starts: &[1],
            shooters: Some((0.25, 2)),
            ..shooters
        });
    }
    if which.as_deref() == Some("cornell-texels") {
        // Elements allowed down to a quarter of the bake's texel, and refinement allowed to take
        // them there: at the dome as built, at f = 64 (less form-factor noise on small
        // elements), and the contact criterion's weight at the bake's texel and refinement.
        let deep = Study {
            per_edge: &[2, 3, 4, 6, 8, 12, 16],
            adaptive_runs: 7,
            adaptive_starts: &[2],
            refine: Some((5, 0.01)),
            adjust: |s| s.texels_per_unit = Some(256.0),
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, 256 texels per metre, deeper refinement (5 passes, marks above 1% of the mean; the accurate solver)",
            error_breakdown: true,
            ..deep
        });
        study(&Study {
            name: "Cornell box, 256 texels per metre, deeper refinement, dome f = 64 (the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8],
            adaptive_runs: 5,
            adjust: |s| {
                s.texels_per_unit = Some(256.0);
                s.solver.dome.frequency = 64;
            },
            ..deep
        });
        let contacts = Study {
            per_edge: &[2, 3, 4, 6],
            adaptive_runs: 4,
            adaptive_starts: &[2],
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, no contact criterion (weight 0 instead of 0.5; the accurate solver)",
            adjust: |s| s.refinement.contact_weight = 0.0,
            ..contacts
        });
        study(&Study {
            name: "Cornell box, contacts weighed 2 instead of 0.5 (the accurate solver)",
            adjust: |s| s.refinement.contact_weight = 2.0,
            ..contacts
        });
    }
    if which.as_deref() == Some("cornell-small-receivers") {
        // Receivers smaller than what the solver samples them with, given their exact values
        // (`small_receivers_exact`), in both modes: the accurate solver's table, the finer
        // meshes and deeper refinement of `-- cornell-floor`, and the elements below the bake's
        // texel of `-- cornell-texels`.
        study(&Study {
            name: "Cornell box, small receivers exact (the accurate solver)",
            error_breakdown: true,
            adjust: small_receivers_exact,
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, small receivers exact, finer meshes and deeper refinement (the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8, 12],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            adjust: small_receivers_exact,
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, small receivers exact, 256 texels per metre, deeper refinement (5 passes; the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8, 12, 16, 24],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((5, 0.01)),
            error_breakdown: true,
            adjust: |s| {
                small_receivers_exact(s);
                s.texels_per_unit = Some(256.0);
            },
            ..Study::CORNELL_ACCURATE
        });
    }
    if which.as_deref() == Some("cornell-small-receivers-cost") {
        small_receivers_cost_table();
    }
    if which.as_deref() == Some("room-patches") {
        // Coarser shooters and receivers on the room: patches of 0.5 m instead of 0.25 m, so
        // that adaptive runs start below the coarsest uniform mesh of the room's main table.
        study(&Study {
            name: "Furnished room, patches of 0.5 m (the bake's default solver)",
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            adaptive_starts: &[1],
            shooters: Some((0.5, 0)),
            ..Study::ROOM_DEFAULT
        });
    }
    if which.as_deref() == Some("room-weak-shots") {
        weak_shots_table();
    }
    if which.as_deref() == Some("headroom") {
        headroom_table();
    }
    if which.as_deref() == Some("reference-noise") {
        reference_noise_table();
    }
    if which.as_deref() == Some("cornell-gather") {
        final_gather_table(false, false);
    }
    if which.as_deref() == Some("cornell-cache") {
        final_gather_table(false, true);
    }
    if which.as_deref() == Some("room-gather") {
        final_gather_table(true, true);
    }
    if which.as_deref() == Some("cornell-patches") {
        study(&Study {
            name: "Cornell box, smaller patches (the accurate solver, uniform elements)",
            per_edge: &[],
            adaptive_runs: 0,
            adaptive_starts: &[],
            patch_sizes: &[(0.25, 3), (0.25, 6), (0.125, 2), (0.125, 3)],
            ..Study::CORNELL_ACCURATE
        });
    }
    // Uniform goes two steps further than adaptive on the room, to see how many elements it
    // needs for adaptive's error. (`room-uniform-5-6`: those two rows alone.)
    let (room_edges, room_adaptive): (&[usize], usize) = match which.as_deref() {
        Some("room-uniform-5-6") => (&[5, 6], 0),
        _ => (&[1, 2, 3, 4, 5, 6], 4),
    };
    if which
        .as_deref()
        .is_none_or(|w| w == "room" || w == "room-uniform-5-6")
    {
        study(&Study {
            name: "Furnished room",
            per_edge: room_edges,
            adaptive_runs: room_adaptive,
            ..Study::ROOM_DEFAULT
        });
    }
    if which
        .as_deref()
        .is_none_or(|w| w == "room" || w == "room-elements")
    {
        study(&Study {
            name: "Furnished room, direct light from the elements",
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            adaptive_starts: &[1],
            direct_light: DirectLighting::Elements,
            ..Study::ROOM_DEFAULT
        });
    }
}
