//! The README's dozen lines, compiled: add the plugin, mark a mesh, press F9 or B to bake.
//! `cargo run --release --example add_plugin`

use bevy::prelude::*;
use bevy_radiosity::bevy::plugin::{
    BakeLightmap, BakeLightmaps, RadiosityPlugin, RadiositySettings,
};

fn main() {
    App::new()
        .add_plugins((DefaultPlugins, RadiosityPlugin))
        .insert_resource(RadiositySettings {
            texels_per_unit: Some(64.0),
            ..default()
        })
        .add_systems(
            Startup,
            |mut commands: Commands,
             mut meshes: ResMut<Assets<Mesh>>,
             mut materials: ResMut<Assets<StandardMaterial>>| {
                commands.spawn((
                    Mesh3d(meshes.add(Plane3d::default().mesh().size(4.0, 4.0))),
                    MeshMaterial3d(materials.add(Color::srgb(0.7, 0.7, 0.7))),
                    BakeLightmap::default(),
                ));
                commands.spawn((
                    PointLight {
                        intensity: 100_000.0,
                        ..default()
                    },
                    Transform::from_xyz(0.0, 2.0, 0.0),
                ));
                commands.spawn((
                    Camera3d::default(),
                    Transform::from_xyz(0.0, 3.0, 5.0).looking_at(Vec3::ZERO, Vec3::Y),
                ));
            },
        )
        // Press F9 to bake, or trigger it from any system once transforms have propagated:
        .add_systems(
            Update,
            |keys: Res<ButtonInput<KeyCode>>, mut commands: Commands| {
                if keys.just_pressed(KeyCode::KeyB) {
                    commands.trigger(BakeLightmaps);
                }
            },
        )
        .run();
}
