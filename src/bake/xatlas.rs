//! Lightmap UVs from xatlas: correct bindings for Linux and macOS, and a safe, owning wrapper.
//!
//! Why own bindings: the xatlas-rs crate (0.1.3) names the functions by their MSVC-mangled
//! symbols (`?Create@xatlas@@...`), so nothing links on Itanium-ABI platforms, where the library
//! holds `_ZN6xatlas6CreateEv` and kin; its `meshes()` also hands out slices of unbounded lifetime,
//! it has no accessor for the atlas size, and its build script cannot be told to build xatlas
//! single-threaded. `build.rs` compiles the same C++ (vendor/xatlas) with `XA_MULTITHREADED=0`;
//! this module declares the functions under their Itanium names (`#[link_name]`), mirrors the
//! C++ structs with `#[repr(C)]`, and copies every result into owned Rust values before the atlas
//! is destroyed.
//!
//! Threads: built without its scheduler, xatlas runs on the calling thread and keeps no mutable
//! global state, so separate atlases may be built at the same time from different threads.
//!
//! Data flow: triangle meshes (positions, indices) → [`unwrap`] → one [`UnwrappedMesh`] per input,
//! whose vertices each name the input vertex they came from (`xref`) and carry UVs in texels of an
//! atlas `width` × `height`.
//!
//! Limits: Itanium C++ ABI targets only (Linux, macOS); one atlas page (`PackOptions::resolution`
//! = 0); the struct layouts are those of the vendored xatlas (the version xatlas-rs 0.1.3 ships).

use std::ffi::{c_int, c_void};

#[repr(C)]
struct RawChart {
    atlas_index: u32,
    index_array: *mut u32,
    index_count: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct RawVertex {
    atlas_index: i32,
    uv: [f32; 2],
    xref: u32,
}

#[repr(C)]
struct RawMesh {
    chart_array: *mut RawChart,
    chart_count: u32,
    index_array: *mut u32,
    index_count: u32,
    vertex_array: *mut RawVertex,
    vertex_count: u32,
}

#[repr(C)]
struct RawAtlas {
    width: u32,
    height: u32,
    atlas_count: u32,
    chart_count: u32,
    mesh_count: u32,
    meshes: *mut RawMesh,
    utilization: *mut f32,
    texels_per_unit: f32,
}

/// `IndexFormat::UInt32`.
const INDEX_FORMAT_U32: c_int = 1;

#[repr(C)]
struct RawMeshDecl {
    vertex_count: u32,
    vertex_position_data: *const c_void,
    vertex_position_stride: u32,
    vertex_normal_data: *const c_void,
    vertex_normal_stride: u32,
    vertex_uv_data: *const c_void,
    vertex_uv_stride: u32,
    index_count: u32,
    index_data: *const c_void,
    index_offset: i32,
    index_format: c_int,
    face_ignore_data: *const bool,
}

/// `xatlas::ChartOptions`, with its C++ defaults.
#[repr(C)]
#[derive(Clone, Copy)]
struct RawChartOptions {
    max_chart_area: f32,
    max_boundary_length: f32,
    proxy_fit_metric_weight: f32,
    roundness_metric_weight: f32,
    straightness_metric_weight: f32,
    normal_seam_metric_weight: f32,
    texture_seam_metric_weight: f32,
    max_threshold: f32,
    grow_face_count: u32,
    max_iterations: u32,
}

impl Default for RawChartOptions {
    fn default() -> Self {
        Self {
            max_chart_area: 0.0,
            max_boundary_length: 0.0,
            proxy_fit_metric_weight: 2.0,
            roundness_metric_weight: 0.01,
            straightness_metric_weight: 6.0,
            normal_seam_metric_weight: 4.0,
            texture_seam_metric_weight: 0.5,
            max_threshold: 2.0,
            grow_face_count: 32,
            max_iterations: 1,
        }
    }
}

/// `xatlas::PackOptions`.
#[repr(C)]
#[derive(Clone, Copy)]
struct RawPackOptions {
    attempts: c_int,
    texels_per_unit: f32,
    resolution: u32,
    max_chart_size: u32,
    block_align: bool,
    conservative: bool,
    padding: u32,
}

type ParameterizeFunc = extern "C" fn(*const f32, *mut f32, u32, *const u32, u32, bool);
type ProgressFunc = extern "C" fn(c_int, c_int, *mut c_void);

// From the static libxatlas.a that build.rs compiles (the `cc` crate tells cargo to link it).
unsafe extern "C" {
    #[link_name = "_ZN6xatlas6CreateEv"]
    fn xatlas_create() -> *mut RawAtlas;
    #[link_name = "_ZN6xatlas7DestroyEPNS_5AtlasE"]
    fn xatlas_destroy(atlas: *mut RawAtlas);
    #[link_name = "_ZN6xatlas7AddMeshEPNS_5AtlasERKNS_8MeshDeclE"]
    fn xatlas_add_mesh(atlas: *mut RawAtlas, declaration: *const RawMeshDecl) -> c_int;
    #[link_name = "_ZN6xatlas8GenerateEPNS_5AtlasENS_12ChartOptionsEPFvPKfPfjPKjjbENS_11PackOptionsEPFvNS_16ProgressCategory4EnumEiPvESD_"]
    fn xatlas_generate(
        atlas: *mut RawAtlas,
        chart_options: RawChartOptions,
        parameterize: Option<ParameterizeFunc>,
        pack_options: RawPackOptions,
        progress: Option<ProgressFunc>,
        user_data: *mut c_void,
    );
}

/// One input mesh: triangle list.
#[derive(Clone, Copy, Debug)]
pub struct MeshInput<'a> {
    pub positions: &'a [[f32; 3]],
    pub indices: &'a [u32],
}

/// Packing settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnwrapSettings {
    /// Texels per world unit; charts are scaled to it.
    pub texels_per_unit: f32,
    /// Texels of padding around every chart.
    pub padding: u32,
    /// Charts larger than this many texels are scaled down.
    pub max_chart_size: u32,
}

impl Default for UnwrapSettings {
    fn default() -> Self {
        Self {
            texels_per_unit: 16.0,
            padding: 2,
            max_chart_size: 1024,
        }
    }
}

/// An output vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnwrappedVertex {
    /// Index of the input vertex it came from (vertices on chart seams are split).
    pub xref: u32,
    /// In texels, within [0, width] × [0, height].
    pub uv: [f32; 2],
}

/// One unwrapped mesh, owned.
#[derive(Clone, Debug, PartialEq)]
pub struct UnwrappedMesh {
    pub vertices: Vec<UnwrappedVertex>,
    /// Triangle list into `vertices`, in the input's triangle order.
    pub indices: Vec<u32>,
    pub chart_count: usize,
}

/// The atlas: its size and the meshes, in input order.
#[derive(Clone, Debug, PartialEq)]
pub struct UnwrappedAtlas {
    pub width: u32,
    pub height: u32,
    pub texels_per_unit: f32,
    pub meshes: Vec<UnwrappedMesh>,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UnwrapError {
    #[error("mesh {mesh}: an index is out of range")]
    IndexOutOfRange { mesh: usize },
    #[error("mesh {mesh}: the index count is not a multiple of 3")]
    InvalidIndexCount { mesh: usize },
    #[error("mesh {mesh}: more than u32::MAX vertices or indices")]
    TooLarge { mesh: usize },
    #[error("xatlas could not allocate an atlas")]
    Allocation,
}

/// Destroys the atlas however `unwrap` leaves.
struct AtlasGuard(*mut RawAtlas);

impl Drop for AtlasGuard {
    fn drop(&mut self) {
        // SAFETY: the pointer came from xatlas_create, is non-null and is destroyed only here.
        unsafe { xatlas_destroy(self.0) }
    }
}

/// Charts, parameterizes and packs the meshes into one atlas.
pub fn unwrap(
    meshes: &[MeshInput],
    settings: &UnwrapSettings,
) -> Result<UnwrappedAtlas, UnwrapError> {
    // SAFETY: xatlas_create has no preconditions.
    let atlas = unsafe { xatlas_create() };
    if atlas.is_null() {
        return Err(UnwrapError::Allocation);
    }
    let guard = AtlasGuard(atlas);
    for (k, mesh) in meshes.iter().enumerate() {
        let (vertex_count, index_count) = (
            u32::try_from(mesh.positions.len()).map_err(|_| UnwrapError::TooLarge { mesh: k })?,
            u32::try_from(mesh.indices.len()).map_err(|_| UnwrapError::TooLarge { mesh: k })?,
        );
        // Checked here too, so xatlas never reads out of bounds.
        if !index_count.is_multiple_of(3) {
            return Err(UnwrapError::InvalidIndexCount { mesh: k });
        }
        if mesh.indices.iter().any(|&i| i >= vertex_count) {
            return Err(UnwrapError::IndexOutOfRange { mesh: k });
        }
        let declaration = RawMeshDecl {
            vertex_count,
            vertex_position_data: mesh.positions.as_ptr().cast(),
            vertex_position_stride: std::mem::size_of::<[f32; 3]>() as u32,
            vertex_normal_data: std::ptr::null(),
            vertex_normal_stride: 0,
            vertex_uv_data: std::ptr::null(),
            vertex_uv_stride: 0,
            index_count,
            index_data: mesh.indices.as_ptr().cast(),
            index_offset: 0,
            index_format: INDEX_FORMAT_U32,
            face_ignore_data: std::ptr::null(),
        };
        // SAFETY: the declaration points at live slices of the declared lengths and strides;
        // xatlas copies the data before returning.
        match unsafe { xatlas_add_mesh(guard.0, &declaration) } {
            0 => {}
            1 => return Err(UnwrapError::IndexOutOfRange { mesh: k }),
            _ => return Err(UnwrapError::InvalidIndexCount { mesh: k }),
        }
    }
    let pack = RawPackOptions {
        attempts: 4096,
        texels_per_unit: settings.texels_per_unit,
        resolution: 0,
        max_chart_size: settings.max_chart_size,
        block_align: false,
        conservative: settings.padding > 0,
        padding: settings.padding,
    };
    // SAFETY: the atlas is live; null callbacks select xatlas's defaults.
    unsafe {
        xatlas_generate(
            guard.0,
            RawChartOptions::default(),
            None,
            pack,
            None,
            std::ptr::null_mut(),
        )
    };
    // SAFETY: after Generate the atlas holds mesh_count meshes whose arrays have the stated
    // lengths; everything is copied out before the guard destroys the atlas.
    let raw = unsafe { &*guard.0 };
    let raw_meshes: &[RawMesh] = if raw.mesh_count == 0 {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(raw.meshes, raw.mesh_count as usize) }
    };
    let copy = |pointer: *const u32, count: u32| -> Vec<u32> {
        if count == 0 {
            Vec::new()
        } else {
            unsafe { std::slice::from_raw_parts(pointer, count as usize) }.to_vec()
        }
    };
    let meshes = raw_meshes
        .iter()
        .map(|m| {
            let vertices: Vec<UnwrappedVertex> = if m.vertex_count == 0 {
                Vec::new()
            } else {
                unsafe { std::slice::from_raw_parts(m.vertex_array, m.vertex_count as usize) }
                    .iter()
                    .map(|v| UnwrappedVertex {
                        xref: v.xref,
                        uv: v.uv,
                    })
                    .collect()
            };
            UnwrappedMesh {
                vertices,
                indices: copy(m.index_array, m.index_count),
                chart_count: m.chart_count as usize,
            }
        })
        .collect();
    Ok(UnwrappedAtlas {
        width: raw.width,
        height: raw.height,
        texels_per_unit: raw.texels_per_unit,
        meshes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube with 24 vertices (4 per face) and 12 triangles.
    fn cube() -> (Vec<[f32; 3]>, Vec<u32>) {
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
            ([0., 0., 0.], [0., 1., 0.], [1., 0., 0.]),
            ([0., 0., 1.], [1., 0., 0.], [0., 1., 0.]),
            ([0., 0., 0.], [0., 0., 1.], [0., 1., 0.]),
            ([1., 0., 0.], [0., 1., 0.], [0., 0., 1.]),
            ([0., 0., 0.], [1., 0., 0.], [0., 0., 1.]),
            ([0., 1., 0.], [0., 0., 1.], [1., 0., 0.]),
        ];
        for (origin, u, v) in faces {
            let base = positions.len() as u32;
            for (a, b) in [(0., 0.), (1., 0.), (1., 1.), (0., 1.)] {
                positions.push([0, 1, 2].map(|k| origin[k] + a * u[k] + b * v[k]));
            }
            indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        (positions, indices)
    }

    fn uv_area(a: [f32; 2], b: [f32; 2], c: [f32; 2]) -> f64 {
        0.5 * (((b[0] - a[0]) as f64) * ((c[1] - a[1]) as f64)
            - ((c[0] - a[0]) as f64) * ((b[1] - a[1]) as f64))
    }

    #[test]
    fn a_cube_unwraps_inside_the_atlas_without_overlap() {
        let (positions, indices) = cube();
        let settings = UnwrapSettings {
            texels_per_unit: 32.0,
            padding: 2,
            ..Default::default()
        };
        let atlas = unwrap(
            &[MeshInput {
                positions: &positions,
                indices: &indices,
            }],
            &settings,
        )
        .unwrap();
        assert!(atlas.width > 0 && atlas.height > 0);
        assert_eq!(atlas.meshes.len(), 1);
        let mesh = &atlas.meshes[0];
        assert_eq!(mesh.indices.len(), indices.len());
        assert!(mesh.chart_count >= 1);
        for v in &mesh.vertices {
            assert!((v.xref as usize) < positions.len());
            assert!(
                v.uv[0] >= 0.0
                    && v.uv[0] <= atlas.width as f32
                    && v.uv[1] >= 0.0
                    && v.uv[1] <= atlas.height as f32
            );
        }
        // Every triangle keeps its input vertices, gets about 32² / 2 texels, and no two overlap:
        // no texel centre lies strictly inside two triangles.
        let triangles: Vec<[[f32; 2]; 3]> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| [0, 1, 2].map(|k| mesh.vertices[t[k] as usize].uv))
            .collect();
        for (t, tri) in mesh.indices.chunks_exact(3).enumerate() {
            let xrefs: Vec<u32> = tri
                .iter()
                .map(|&i| mesh.vertices[i as usize].xref)
                .collect();
            assert_eq!(xrefs, indices[3 * t..3 * t + 3].to_vec());
            let area = uv_area(triangles[t][0], triangles[t][1], triangles[t][2]).abs();
            assert!(
                (area - 512.0).abs() < 0.2 * 512.0,
                "triangle {t}: {area} texels²"
            );
        }
        let inside = |tri: &[[f32; 2]; 3], p: [f32; 2]| {
            let s = uv_area(tri[0], tri[1], tri[2]).signum();
            (0..3).all(|k| s * uv_area(tri[k], tri[(k + 1) % 3], p) > 1e-6)
        };
        for y in 0..atlas.height {
            for x in 0..atlas.width {
                let p = [x as f32 + 0.5, y as f32 + 0.5];
                let covering = triangles.iter().filter(|tri| inside(tri, p)).count();
                assert!(
                    covering <= 1,
                    "texel ({x}, {y}) is covered {covering} times"
                );
            }
        }
    }

    #[test]
    fn bad_indices_are_errors_not_reads_out_of_bounds() {
        let (positions, mut indices) = cube();
        indices[4] = 99;
        let error = unwrap(
            &[MeshInput {
                positions: &positions,
                indices: &indices,
            }],
            &UnwrapSettings::default(),
        );
        assert_eq!(error, Err(UnwrapError::IndexOutOfRange { mesh: 0 }));
        let error = unwrap(
            &[MeshInput {
                positions: &positions,
                indices: &indices[..4],
            }],
            &UnwrapSettings::default(),
        );
        assert_eq!(error, Err(UnwrapError::InvalidIndexCount { mesh: 0 }));
    }
}
