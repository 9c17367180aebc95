//! Files a bake writes: KTX2 lightmaps for the game ([`crate::io::ktx2`]), half-float EXR ones
//! where asked (`exr`), tonemapped PNG previews (`image`), and the atomic write every output
//! goes through.
//!
//! Atomicity: each file is written whole to a hidden temporary in the destination folder, flushed,
//! then renamed over the destination (a rename within one file system replaces the file in one
//! step), so a reader — or a bake that fails half-way — sees the old file or the new one, never a
//! torn one. The baker renders every file in memory before it renames any, so a failed bake
//! leaves every previous output as it was.

use glam::DVec3;
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use crate::bake::lightmap::Lightmap;
use crate::io::pages::PageLayout;

/// Writes `bytes` to `path` atomically (temporary file in the same folder, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let temporary = temporary_path(path);
    let result = (|| {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)?;
        // Bevy's file watcher reports a rename within its folder as a renamed asset, not a
        // changed one, so a loaded lightmap would not reload; a metadata change on the final
        // path (and closing it after opening it for writing) is reported as a modification.
        std::fs::OpenOptions::new()
            .write(true)
            .open(path)?
            .set_modified(std::time::SystemTime::now())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

/// `DIR/.NAME.tmp`: hidden, and with an extension no asset loader claims.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// The largest finite half float; lightmap values are clamped to [0, this].
const HALF_MAX: f64 = 65504.0;

/// A lightmap value as a half float: clamped to [0, the half range], NaN as 0 (the EXRs and the
/// in-app bake's `Rgba16Float` images).
pub fn half_clamped(v: f64) -> half::f16 {
    let v = if v.is_finite() {
        v.clamp(0.0, HALF_MAX)
    } else {
        0.0
    };
    half::f16::from_f64(v)
}

/// A lightmap as an RGB half-float EXR, in memory. NaN or negative values (which the baker never
/// produces) become 0; values above the half range are clamped to it.
pub fn exr_bytes(lightmap: &Lightmap) -> Result<Vec<u8>, String> {
    check_size(lightmap)?;
    exr_bytes_of(lightmap.width, lightmap.height, |i| lightmap.texels[i])
}

/// A lightmap whose texels are not its width × height is refused, not read past.
fn check_size(lightmap: &Lightmap) -> Result<(), String> {
    if lightmap.texels.len() != lightmap.width as usize * lightmap.height as usize {
        return Err(format!(
            "a {} × {} lightmap with {} texels cannot be written",
            lightmap.width,
            lightmap.height,
            lightmap.texels.len()
        ));
    }
    Ok(())
}

/// [`exr_bytes`] of a `width` × `height` lightmap given texel by texel (row by row).
pub fn exr_bytes_of(
    width: u32,
    height: u32,
    texel: impl Fn(usize) -> DVec3 + Sync,
) -> Result<Vec<u8>, String> {
    use exr::prelude::*;
    let (width, height) = (width as usize, height as usize);
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let t = texel(y * width + x);
        (half_clamped(t.x), half_clamped(t.y), half_clamped(t.z))
    });
    let image = Image::from_channels((width, height), channels);
    let mut bytes = Vec::new();
    image
        .write()
        .non_parallel()
        .to_buffered(Cursor::new(&mut bytes))
        .map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// Reads an RGB(A) EXR back (tests, and the shipping loader's checks).
pub fn read_exr(path: &Path) -> Result<Lightmap, String> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            (
                resolution.width(),
                vec![DVec3::ZERO; resolution.width() * resolution.height()],
            )
        },
        |(width, texels), position, (r, g, b, _a): (f32, f32, f32, f32)| {
            texels[position.y() * *width + position.x()] = DVec3::new(r as f64, g as f64, b as f64);
        },
    )
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let size = image.layer_data.size;
    let (_, texels) = image.layer_data.channel_data.pixels;
    Ok(Lightmap {
        width: size.width() as u32,
        height: size.height() as u32,
        covered: vec![true; texels.len()],
        texels,
    })
}

/// A PNG preview: `exposure` × value, Reinhard-tonemapped per channel (x / (1 + x)), sRGB-encoded.
pub fn preview_png_bytes(lightmap: &Lightmap, exposure: f64) -> Result<Vec<u8>, String> {
    check_size(lightmap)?;
    preview_png_bytes_of(
        lightmap.width,
        lightmap.height,
        |i| lightmap.texels[i],
        exposure,
    )
}

/// [`preview_png_bytes`] of a `width` × `height` lightmap given texel by texel (row by row).
pub fn preview_png_bytes_of(
    width: u32,
    height: u32,
    texel: impl Fn(usize) -> DVec3,
    exposure: f64,
) -> Result<Vec<u8>, String> {
    let encode = |v: f64| {
        let v = (v * exposure).max(0.0);
        let v = if v.is_finite() { v / (1.0 + v) } else { 0.0 };
        let s = if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round().clamp(0.0, 255.0) as u8
    };
    let count = width as usize * height as usize;
    let mut pixels = Vec::with_capacity(count * 3);
    for i in 0..count {
        let t = texel(i);
        pixels.extend([encode(t.x), encode(t.y), encode(t.z)]);
    }
    let image = image::RgbImage::from_raw(width, height, pixels).ok_or("preview size mismatch")?;
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// The exposure that maps the 99th percentile of covered texels' luminance to 1 (x/(1+x) = ½):
/// one value for every preview of a bake, so previews compare.
pub fn preview_exposure<'a>(lightmaps: impl IntoIterator<Item = &'a Lightmap>) -> f64 {
    let mut luminance: Vec<f64> = lightmaps
        .into_iter()
        .flat_map(|m| {
            m.texels
                .iter()
                .zip(&m.covered)
                .filter(|(_, c)| **c)
                .map(|(t, _)| t.dot(DVec3::new(0.2126, 0.7152, 0.0722)))
        })
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if luminance.is_empty() {
        return 1.0;
    }
    luminance.sort_by(f64::total_cmp);
    let p99 = luminance[(luminance.len() - 1) * 99 / 100];
    1.0 / p99
}

/// The files of one bake, rendered in memory: relative path → bytes, in writing order (the
/// manifest last, so a reader that finds a manifest finds the files it names).
pub struct BakeFiles {
    pub files: Vec<(PathBuf, Vec<u8>)>,
}

pub use crate::io::manifest::{Manifest, ManifestEntry, ManifestLayer, ManifestVolume};

/// File-name-safe: letters, digits, `-` and `_`; anything else becomes `_`.
pub fn safe_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(48)
        .collect();
    if s.is_empty() { "mesh".into() } else { s }
}

/// Which lightmap files a bake writes besides the game's KTX2 and the PNG previews, and how the
/// instances' lightmaps are laid out in them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OutputFormats {
    /// A half-float EXR per lightmap file (for Blender and inspection; the game loads the KTX2).
    pub exr: bool,
    pub pages: LightmapPages,
}

/// How the instances' lightmaps go into files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "baker", derive(clap::ValueEnum))]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub enum LightmapPages {
    /// Packed into shared atlas pages no side of which exceeds the bake's `max_atlas_size`,
    /// each instance through its `uv_rect` ([`crate::io::pages`]): a few textures for a level.
    #[default]
    Shared,
    /// One file per instance, its `uv_rect` the whole image.
    PerInstance,
}

/// The file stem of atlas page `p`: `page_000`, …
fn page_stem(p: usize) -> String {
    format!("{PAGE_STEM}{p:03}")
}

/// What every atlas page's file name starts with.
const PAGE_STEM: &str = "page_";

impl LightmapPages {
    /// How the bake that wrote `manifest` laid its lightmaps out: one file per instance where
    /// every entry is the whole of a file not named as a page, otherwise shared pages.
    pub fn of(manifest: &Manifest) -> Self {
        let per_instance = !manifest.lightmaps.is_empty()
            && manifest.lightmaps.iter().all(|e| {
                e.uv_rect == [0.0, 0.0, 1.0, 1.0]
                    && !e.file.starts_with(&format!("lightmaps/{PAGE_STEM}"))
            });
        if per_instance {
            Self::PerInstance
        } else {
            Self::Shared
        }
    }
}

/// The lightmaps of the manifest's `entries` read back from `files` (one per entry, relative to
/// `dir`: the entries' own files, or a layer's), each file read once however many entries
/// share it.
pub fn read_entry_lightmaps(
    dir: &Path,
    entries: &[ManifestEntry],
    files: &[String],
) -> Result<Vec<Lightmap>, String> {
    if files.len() != entries.len() {
        return Err(format!(
            "{} files for {} lightmaps",
            files.len(),
            entries.len()
        ));
    }
    let mut pages: Vec<(&str, Lightmap)> = Vec::new();
    entries
        .iter()
        .zip(files)
        .map(|(entry, file)| {
            let at = match pages.iter().position(|(f, _)| f == file) {
                Some(at) => at,
                None => {
                    pages.push((file, read_lightmap(&dir.join(file))?));
                    pages.len() - 1
                }
            };
            let page = &pages[at].1;
            if [page.width, page.height] == [entry.width, entry.height] {
                return Ok(page.clone());
            }
            crate::io::pages::cut_out(page, entry.offset, [entry.width, entry.height])
                .map_err(|e| format!("{file}: {e}"))
        })
        .collect()
}

/// A lightmap file read back by its extension: `.ktx2` ([`crate::io::ktx2::read_ktx2`]) or
/// `.exr` ([`read_exr`]).
pub fn read_lightmap(path: &Path) -> Result<Lightmap, String> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("ktx2") => {
            let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
            crate::io::ktx2::read_ktx2(&bytes).map_err(|e| format!("{}: {e}", path.display()))
        }
        _ => read_exr(path),
    }
}

/// Everything a bake writes: per atlas page (or per instance, `formats.pages`) a KTX2 and a PNG
/// (and with `formats.exr` an EXR) under `lightmaps/`, per light layer its pages under
/// `layers/NNN_name/`, per irradiance volume a 3D KTX2 under `volumes/`, the unwrapped scene
/// `lightmapped.glb`, and `manifest.json`.
pub fn render_bake_files(
    scene: &crate::io::gltf_import::ImportedScene,
    baked: &crate::bake::Baked,
    settings: &crate::bake::BakeSettings,
    formats: OutputFormats,
) -> Result<BakeFiles, String> {
    let exposure = preview_exposure(baked.lightmaps.iter().map(|l| &l.lightmap));
    let sizes: Vec<[u32; 2]> = baked
        .lightmaps
        .iter()
        .map(|l| [l.lightmap.width, l.lightmap.height])
        .collect();
    let (layout, stems): (PageLayout, Vec<String>) = match formats.pages {
        LightmapPages::Shared => {
            let layout = PageLayout::pack(&sizes, settings.max_atlas_size);
            let stems = (0..layout.pages.len()).map(page_stem).collect();
            (layout, stems)
        }
        LightmapPages::PerInstance => {
            let stems = baked
                .lightmaps
                .iter()
                .enumerate()
                .map(|(k, lm)| {
                    format!(
                        "{k:03}_{}",
                        safe_name(&scene.instances[lm.instance].node_name)
                    )
                })
                .collect();
            (PageLayout::one_per_map(&sizes), stems)
        }
    };
    let mut files = Vec::new();
    let maps: Vec<&Lightmap> = baked.lightmaps.iter().map(|l| &l.lightmap).collect();
    for (p, stem) in stems.iter().enumerate() {
        let page = layout.view(p, &maps);
        let (width, height, texel) = (page.width, page.height, |i| page.texel(i));
        files.push((
            PathBuf::from(format!("lightmaps/{stem}.ktx2")),
            crate::io::ktx2::ktx2_bytes_of(width, height, texel)?,
        ));
        if formats.exr {
            files.push((
                PathBuf::from(format!("lightmaps/{stem}.exr")),
                exr_bytes_of(width, height, texel)?,
            ));
        }
        files.push((
            PathBuf::from(format!("lightmaps/{stem}.png")),
            preview_png_bytes_of(width, height, texel, exposure)?,
        ));
    }
    let mut entries = Vec::new();
    for (k, lm) in baked.lightmaps.iter().enumerate() {
        let instance = &scene.instances[lm.instance];
        let placement = layout.placements[k];
        let stem = &stems[placement.page];
        entries.push(ManifestEntry {
            node: instance.node_name.clone(),
            node_index: instance.node_index,
            mesh: instance.mesh_name.clone(),
            mesh_index: instance.mesh_index,
            file: format!("lightmaps/{stem}.ktx2"),
            exr: formats.exr.then(|| format!("lightmaps/{stem}.exr")),
            ktx2: None,
            preview: format!("lightmaps/{stem}.png"),
            uv_rect: layout.uv_rect(k),
            width: lm.lightmap.width,
            height: lm.lightmap.height,
            offset: placement.offset,
            geometry_hash: lm.geometry_hash.clone(),
        });
    }
    let mut layers = Vec::new();
    for (l, layer) in baked.layers.iter().enumerate() {
        let folder = format!("layers/{l:03}_{}", safe_name(&layer.name));
        let maps: Vec<&Lightmap> = layer.lightmaps.iter().collect();
        for (p, stem) in stems.iter().enumerate() {
            let page = layout.view(p, &maps);
            files.push((
                PathBuf::from(format!("{folder}/{stem}.ktx2")),
                crate::io::ktx2::ktx2_bytes_of(page.width, page.height, |i| page.texel(i))?,
            ));
        }
        layers.push(ManifestLayer {
            name: layer.name.clone(),
            lights: layer.lights.clone(),
            emissive_nodes: layer.emissive_nodes.clone(),
            files: layout
                .placements
                .iter()
                .map(|at| format!("{folder}/{}.ktx2", stems[at.page]))
                .collect(),
            scale: layer.scale.as_vec3().to_array(),
        });
    }
    let mut volumes = Vec::new();
    for (k, volume) in baked.volumes.iter().enumerate() {
        let file = format!("volumes/{k:03}_{}.ktx2", safe_name(&volume.name));
        let (size, texels) = volume.texture();
        files.push((
            PathBuf::from(&file),
            crate::io::ktx2::ktx2_bytes_3d(size.to_array(), &texels)?,
        ));
        volumes.push(manifest_volume(volume, file));
    }
    if let Some(state) = &baked.state {
        files.push((PathBuf::from(STATE_FILE), state.to_bytes()?));
    }
    if let Some(record) = &baked.layer_record {
        let mut json = serde_json::to_vec_pretty(record).map_err(|e| e.to_string())?;
        json.push(b'\n');
        files.push((PathBuf::from(LAYER_RECORD_FILE), json));
    }
    let glb = crate::io::gltf_export::glb_bytes(&export_scene(scene, baked)?);
    files.push((PathBuf::from("lightmapped.glb"), glb));
    let manifest = Manifest {
        generator: concat!("bevy_radiosity ", env!("CARGO_PKG_VERSION")).into(),
        convention: "irradiance / pi (Bevy's Lightmap: lightmap × diffuse colour × exposure)"
            .into(),
        mode: settings.mode,
        texels_per_unit: baked.report.texels_per_unit,
        unit_scale: baked.report.unit_scale,
        patch_size: baked.report.patch_size,
        scene: "lightmapped.glb".into(),
        lightmaps: entries,
        irradiance_volumes: volumes,
        layers,
    };
    let mut json = serde_json::to_vec_pretty(&manifest).map_err(|e| e.to_string())?;
    json.push(b'\n');
    files.push((PathBuf::from("manifest.json"), json));
    Ok(BakeFiles { files })
}

/// The kept state of a bake (`bake::state`), beside the manifest: what `radiosity rebake`
/// resumes from.
pub const STATE_FILE: &str = "bake_state.bin";

pub use crate::bake::layers::LAYER_RECORD_FILE;

/// A baked volume's manifest entry, its voxels in `file`.
pub fn manifest_volume(volume: &crate::bake::BakedVolume, file: String) -> ManifestVolume {
    let (scale, rotation, translation) = volume.world_from_volume.to_scale_rotation_translation();
    ManifestVolume {
        name: volume.name.clone(),
        file,
        translation: translation.as_vec3().to_array(),
        rotation: rotation.as_quat().to_array(),
        scale: scale.as_vec3().to_array(),
        resolution: volume.resolution.to_array(),
        intensity: 1.0,
    }
}

/// Writes the rendered files under `dir`, each atomically. A kept state or layer record of an
/// earlier bake that this one does not replace (an adaptive bake keeps no state, a bake
/// without layers no record) is removed last, so a re-bake never starts from a bake older
/// than the files beside it; so is every file the earlier bake's manifest listed that this one
/// does not write (an instance, a layer or a volume fewer, an EXR no longer asked for), which
/// would otherwise ship with it.
pub fn write_bake_files(dir: &Path, files: &BakeFiles) -> std::io::Result<Vec<PathBuf>> {
    // Read before the new manifest replaces it.
    let listed_before = listed_files(dir);
    let mut written = Vec::new();
    for (relative, bytes) in &files.files {
        let path = dir.join(relative);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        write_atomic(&path, bytes)?;
        written.push(path);
    }
    for kept in [STATE_FILE, LAYER_RECORD_FILE] {
        if !files.files.iter().any(|(p, _)| p == Path::new(kept)) {
            match std::fs::remove_file(dir.join(kept)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
        }
    }
    // Compared without case: on a case-insensitive file system a name that changed only in
    // case is the file just written.
    let now: Vec<String> = files
        .files
        .iter()
        .map(|(p, _)| p.to_string_lossy().to_lowercase())
        .collect();
    for old in listed_before {
        if now.contains(&old.to_string_lossy().to_lowercase()) {
            continue;
        }
        let path = dir.join(&old);
        // Regular files only, never through a link.
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
            std::fs::remove_file(&path)?;
        }
        // The folders it leaves empty (a layer's, then `layers/`), never `dir` itself.
        let mut folder = path.parent();
        while let Some(f) = folder.filter(|f| *f != dir && f.starts_with(dir)) {
            if !std::fs::read_dir(f).is_ok_and(|mut d| d.next().is_none()) {
                break;
            }
            let _ = std::fs::remove_dir(f);
            folder = f.parent();
        }
    }
    Ok(written)
}

/// The files the manifest in `dir` lists (none where there is none, or it does not parse),
/// relative to `dir`: only paths that stay inside it.
fn listed_files(dir: &Path) -> Vec<PathBuf> {
    let Ok(manifest) = Manifest::read(&dir.join("manifest.json")) else {
        return Vec::new();
    };
    let entries = manifest.lightmaps.iter().flat_map(|e| {
        [
            Some(&e.file),
            e.exr.as_ref(),
            e.ktx2.as_ref(),
            Some(&e.preview),
        ]
        .into_iter()
        .flatten()
    });
    let volumes = manifest.irradiance_volumes.iter().map(|v| &v.file);
    let layers = manifest.layers.iter().flat_map(|l| &l.files);
    entries
        .chain(volumes)
        .chain(layers)
        .map(PathBuf::from)
        .filter(|p| {
            p.components()
                .all(|c| matches!(c, std::path::Component::Normal(_)))
        })
        .collect()
}

/// The imported scene with each instance's unwrapped vertices and TEXCOORD_1, as a glb model.
pub fn export_scene(
    scene: &crate::io::gltf_import::ImportedScene,
    baked: &crate::bake::Baked,
) -> Result<crate::io::gltf_export::ExportScene, String> {
    use crate::io::gltf_export::*;
    let images = scene
        .textures
        .iter()
        .map(|t| {
            let map = Lightmap {
                width: t.width,
                height: t.height,
                texels: t.texels.clone(),
                covered: vec![true; t.texels.len()],
            };
            srgb_png_bytes(&map).map(|png| ExportImage { png, wrap: t.wrap })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let materials = scene
        .materials
        .iter()
        .map(|m| ExportMaterial {
            name: m.name.clone(),
            base_colour_factor: m.base_colour_factor,
            base_colour_texture: m.base_colour_texture,
            emissive_texture: m.emissive_texture,
            emissive_factor: m.emissive_factor,
            emissive_strength: m.emissive_strength,
            metallic: m.metallic,
            roughness: m.roughness,
        })
        .collect();
    let meshes = scene
        .instances
        .iter()
        .enumerate()
        .map(|(index, instance)| {
            // An occluder-only instance has no lightmap: its primitives go out as they came.
            let Some(lm) = baked.lightmaps.iter().find(|lm| lm.instance == index) else {
                return ExportMesh {
                    node_name: instance.node_name.clone(),
                    mesh_name: instance.mesh_name.clone(),
                    world_from_local: instance.world_from_local,
                    primitives: instance.primitives.clone(),
                    occluder_only: true,
                    light_layer: None,
                };
            };
            let primitives = instance
                .primitives
                .iter()
                .zip(&lm.primitives)
                .map(|(source, unwrapped)| {
                    let pick2 =
                        |v: &Vec<[f32; 2]>| unwrapped.xref.iter().map(|&i| v[i as usize]).collect();
                    let pick3 =
                        |v: &Vec<[f32; 3]>| unwrapped.xref.iter().map(|&i| v[i as usize]).collect();
                    ExportPrimitive {
                        positions: pick3(&source.positions),
                        normals: source.normals.as_ref().map(pick3),
                        // Bevy 0.19's PBR shader needs UV_0 wherever UV_1 is (see
                        // plugin::mesh_with_uv1): without one, TEXCOORD_0 repeats TEXCOORD_1.
                        uv0: Some(
                            source
                                .uv0
                                .as_ref()
                                .map_or_else(|| unwrapped.uv1.clone(), pick2),
                        ),
                        uv1: Some(unwrapped.uv1.clone()),
                        indices: unwrapped.indices.clone(),
                        material: source.material,
                    }
                })
                .collect();
            ExportMesh {
                node_name: instance.node_name.clone(),
                mesh_name: instance.mesh_name.clone(),
                world_from_local: instance.world_from_local,
                primitives,
                occluder_only: instance.occluder_only,
                light_layer: instance.light_layer.clone(),
            }
        })
        .collect();
    let lights = scene.lights.iter().map(export_light).collect();
    Ok(ExportScene {
        meshes,
        materials,
        images,
        lights,
    })
}

/// A light back in glTF terms: colour (sRGB) × intensity, the colour's largest channel 1.
pub fn export_light(
    light: &crate::core::lights::PunctualLight,
) -> crate::io::gltf_export::ExportLight {
    use crate::core::lights::LightKind;
    let peak = light.intensity.max_element();
    let linear = if peak > 0.0 {
        light.intensity / peak
    } else {
        DVec3::ONE
    };
    let colour = linear.to_array().map(|c| linear_to_srgb(c) as f32);
    let (kind, range, cone, position, direction) = match light.kind {
        LightKind::Point { position, range } => {
            ("point", Some(range as f32), None, position, DVec3::NEG_Z)
        }
        LightKind::Spot {
            position,
            direction,
            range,
            inner_angle,
            outer_angle,
        } => (
            "spot",
            Some(range as f32),
            Some((inner_angle as f32, outer_angle as f32)),
            position,
            direction,
        ),
        LightKind::Directional { direction } => ("directional", None, None, DVec3::ZERO, direction),
    };
    crate::io::gltf_export::ExportLight {
        name: light.name.clone(),
        kind,
        colour,
        intensity: peak as f32,
        range,
        cone,
        position,
        direction,
        layer: light.layer.clone(),
    }
}

/// sRGB transfer function, encoded (IEC 61966-2-1).
pub fn linear_to_srgb(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// A linear image as an 8-bit sRGB PNG (values clamped to [0, 1]), for base colour textures.
pub fn srgb_png_bytes(map: &Lightmap) -> Result<Vec<u8>, String> {
    let mut pixels = Vec::with_capacity(map.texels.len() * 3);
    for t in &map.texels {
        for c in t.to_array() {
            pixels.push((linear_to_srgb(c.clamp(0.0, 1.0)) * 255.0).round() as u8);
        }
    }
    let image =
        image::RgbImage::from_raw(map.width, map.height, pixels).ok_or("image size mismatch")?;
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trips_at_half_precision_and_clamps_what_half_cannot_hold() {
        let dir = std::env::temp_dir().join(format!("radiosity-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let map = Lightmap {
            width: 3,
            height: 2,
            texels: vec![
                DVec3::new(0.5, 1.0, 2.0),
                DVec3::new(1e6, 0.0, 0.25),
                DVec3::new(f64::NAN, -1.0, 3.0),
                DVec3::splat(0.1),
                DVec3::ZERO,
                DVec3::ONE,
            ],
            covered: vec![true; 6],
        };
        let path = dir.join("map.exr");
        write_atomic(&path, &exr_bytes(&map).unwrap()).unwrap();
        assert!(!temporary_path(&path).exists());
        let back = read_exr(&path).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(back.texels[0], DVec3::new(0.5, 1.0, 2.0));
        assert_eq!(back.texels[1].x, HALF_MAX);
        assert_eq!(back.texels[2], DVec3::new(0.0, 0.0, 3.0));
        assert!((back.texels[3].x - 0.1).abs() < 1e-4);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
