//! Repeats one kind of shot on the Cornell box, for profilers:
//! `cargo run --release --example profile_shot -- dome|dome-project|dome-trace|hemicube [setting] [shots]
//! [patch_size]` (`dome` chooses its visibility by itself, see `DomeVisibility::Auto`).

use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeSettings, DomeVisibility, HemicubeProjector, HemicubeSettings, Projector,
    ReceiverSet, Shooter,
};
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let method = args.get(1).map_or("dome", String::as_str);
    let setting: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(32);
    let shots: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let patch_size: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.25);
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let d = Discretization::uniform(
        &scene,
        // Uncut at contacts: the element meshes docs/design.md times the methods on.
        &SubdivisionSettings {
            patch_size: Some(patch_size),
            cut_at_contacts: false,
            ..Default::default()
        },
    )
    .unwrap();
    let receivers = ReceiverSet::from_elements(&d.elements);
    let projector: Box<dyn Projector> = match method {
        "hemicube" => Box::new(HemicubeProjector::new(HemicubeSettings {
            resolution: setting,
            ..Default::default()
        })),
        _ => Box::new(DomeProjector::new(DomeSettings {
            frequency: setting,
            visibility: match method {
                "dome-project" => DomeVisibility::Project,
                "dome-trace" => DomeVisibility::Trace,
                _ => DomeVisibility::Auto,
            },
            ..Default::default()
        })),
    };
    let light = d
        .patches
        .iter()
        .find(|p| scene.surfaces[p.surface as usize].name == "light")
        .unwrap();
    let start = std::time::Instant::now();
    let mut f = vec![0.0; receivers.id_count()];
    for seed in 0..shots {
        let shooter = Shooter {
            origin: bevy_radiosity::core::geometry::centroid(&light.vertices),
            normal: light.normal,
            surface: Some(light.surface),
            seed,
        };
        projector.shoot(&shooter, &receivers, &mut f);
    }
    println!(
        "{method} {setting}: {:.3e} s/shot over {} elements",
        start.elapsed().as_secs_f64() / shots as f64,
        d.elements.len()
    );
}
