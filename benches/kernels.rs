//! Criterion benchmarks of the form-factor kernels: `cargo bench --no-default-features --features baker,scenes`.
//!
//! - `kdtree_query`: one 2D-tree rectangle query on the default dome's cells;
//! - `dome_projection_per_element`: one receiving element projected onto the dome (clip, region,
//!   tree query, exact test) — the dome's inner loop;
//! - `hemicube_rasterization_per_element`: the same element on the hemicube (five faces);
//! - `one_shot`: one shooting point against every element of the bundled Cornell box, per method.

use bevy_radiosity::core::dome::{DeltaRule, Dome, SphericalRegion};
use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeSettings, HemicubeProjector, HemicubeSettings, Projector, Receiver,
    ReceiverSet, Shooter,
};
use bevy_radiosity::core::geometry::SmallPolygon;
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::scenes::cornell::cornell_box;
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use std::hint::black_box;

/// A 0.1 m square element 1 m away, seen obliquely: about a dozen dome cells.
fn element() -> Vec<DVec3> {
    let c = DVec3::new(0.4, 0.3, 0.85);
    vec![
        c,
        c + DVec3::new(0.1, 0.0, 0.0),
        c + DVec3::new(0.1, 0.1, 0.02),
        c + DVec3::new(0.0, 0.1, 0.02),
    ]
}

fn kernels(c: &mut Criterion) {
    let dome = Dome::hemisphere(32, DQuat::IDENTITY, DeltaRule::Exact);
    let polygon = SmallPolygon::from_slice(&element());
    let region = SphericalRegion::new(&polygon).unwrap();
    c.bench_function("kdtree_query", |b| {
        b.iter(|| {
            let mut count = 0usize;
            dome.covered_cells(black_box(&region), |_| count += 1);
            count
        })
    });
    c.bench_function("dome_projection_per_element", |b| {
        b.iter(|| {
            let polygon =
                SmallPolygon::from_slice(black_box(&element())).clip_through_origin(DVec3::Z);
            let region = SphericalRegion::new(&polygon).unwrap();
            let mut covered = 0.0;
            dome.covered_cells(&region, |slot| covered += dome.deltas[slot]);
            covered
        })
    });
    let single = ReceiverSet::new(vec![Receiver::new(&element(), 0, 1)]);
    let shooter = Shooter {
        origin: DVec3::ZERO,
        normal: DVec3::Z,
        surface: None,
        seed: 1,
    };
    let hemicube = HemicubeProjector::new(HemicubeSettings::default());
    let dome_projector = DomeProjector::new(DomeSettings::default());
    c.bench_function("hemicube_rasterization_per_element", |b| {
        b.iter(|| {
            let mut f = [0.0];
            hemicube.shoot(black_box(&shooter), &single, &mut f);
            f[0]
        })
    });
    c.bench_function("dome_shot_per_element", |b| {
        b.iter(|| {
            let mut f = [0.0];
            dome_projector.shoot(black_box(&shooter), &single, &mut f);
            f[0]
        })
    });

    let scene = cornell_box();
    let discretization = Discretization::uniform(
        &scene,
        &SubdivisionSettings {
            patch_size: Some(0.1),
            elements_per_patch_edge: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let receivers = ReceiverSet::from_elements(&discretization.elements);
    let light = discretization
        .patches
        .iter()
        .find(|p| scene.surfaces[p.surface as usize].name == "light")
        .unwrap();
    let shooter = Shooter {
        origin: bevy_radiosity::core::geometry::centroid(&light.vertices),
        normal: light.normal,
        surface: Some(light.surface),
        seed: 7,
    };
    let mut group = c.benchmark_group("one_shot");
    let projectors: Vec<Box<dyn Projector>> = vec![Box::new(dome_projector), Box::new(hemicube)];
    for projector in &projectors {
        group.bench_function(projector.name(), |b| {
            b.iter(|| {
                let mut f = vec![0.0; receivers.id_count()];
                projector.shoot(black_box(&shooter), &receivers, &mut f);
                f
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = kernels
}
criterion_main!(benches);
