//! The lightmap unwrap: charts without overlap, every touched texel covered.

use crate::helpers::*;
use bevy_radiosity::bake::lightmap::texel_touches_triangle;
use bevy_radiosity::core::scene::{Scene, Surface};
use glam::{DVec2, DVec3};

/// Unwraps the scene and checks the atlas: UVs inside, every texel a triangle touches is covered
/// (has a value), and no texel is touched by two triangles that share no UV vertex (triangles of
/// different charts never meet within a texel).
fn check_atlas(name: &str, scene: &Scene) {
    let imported = import(name, scene, &[]);
    let baked = run(&imported, &quick_settings(), &[]);
    assert_eq!(baked.lightmaps.len(), imported.instances.len());
    for lm in &baked.lightmaps {
        let map = &lm.lightmap;
        let (w, h) = (map.width as usize, map.height as usize);
        let mut triangles = Vec::new();
        for (p, prim) in lm.primitives.iter().enumerate() {
            for uv in &prim.uv1 {
                assert!(
                    uv.iter().all(|c| (0.0..=1.0).contains(c)),
                    "{name}: uv {uv:?}"
                );
            }
            for corners in prim.indices.chunks_exact(3) {
                let tri: Vec<(usize, u32, DVec2)> = corners
                    .iter()
                    .map(|&c| {
                        let [u, v] = prim.uv1[c as usize];
                        (p, c, DVec2::new(u as f64 * w as f64, v as f64 * h as f64))
                    })
                    .collect();
                triangles.push(tri);
            }
        }
        let mut touching: Vec<Vec<usize>> = vec![Vec::new(); w * h];
        for (k, t) in triangles.iter().enumerate() {
            let uv = [t[0].2, t[1].2, t[2].2];
            for y in 0..h {
                for x in 0..w {
                    if texel_touches_triangle(x as f64, y as f64, &uv) {
                        touching[y * w + x].push(k);
                    }
                }
            }
        }
        for (texel, list) in touching.iter().enumerate() {
            assert_eq!(
                !list.is_empty(),
                map.covered[texel],
                "{name}: texel {texel} coverage"
            );
            if !list.is_empty() {
                let v = map.texels[texel];
                assert!(v.is_finite() && v.min_element() >= 0.0);
            }
            for (i, &a) in list.iter().enumerate() {
                for &b in &list[i + 1..] {
                    // Adjacent in a chart: a corner in common (xatlas may keep duplicate
                    // vertices of one position apart, so compare UVs, not indices).
                    let shares = triangles[a]
                        .iter()
                        .any(|(_, _, ua)| triangles[b].iter().any(|(_, _, ub)| ua == ub));
                    assert!(
                        shares,
                        "{name}: triangles {a} and {b} overlap at texel {texel}"
                    );
                }
            }
        }
    }
}

#[test]
fn cube_plane_and_cornell_box_unwrap_without_overlap_and_cover_every_touched_texel() {
    let light = Surface::new(
        "lamp",
        rect_y(-0.2, 0.2, -0.2, 0.2, 2.0, false),
        DVec3::ZERO,
        DVec3::ONE,
    );
    let plane = Scene::new(vec![
        Surface::new(
            "plane",
            rect_y(-1.0, 1.0, -1.0, 1.0, 0.0, true),
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
        light.clone(),
    ]);
    check_atlas("plane", &plane);
    let mut cube = bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(0.5), DVec3::ZERO);
    for s in &mut cube.surfaces {
        s.name = format!("cube_{}", s.name);
        s.vertices.reverse(); // outward-facing
    }
    cube.surfaces.push(light);
    check_atlas("cube", &cube);
    check_atlas("cornell", &bevy_radiosity::scenes::cornell::cornell_box());
}
