//! # sdf-plugin
//!
//! The texture "plugin" for other renderers: a C ABI over
//! [`sdf_surface::SurfaceTexture`], declared in `include/sdf_plugin.h` (generated from this
//! file by cbindgen; `tests/header.rs` checks the committed one). `sdf-bake` writes a
//! texture-state file beside every baked model; a renderer loads it once and evaluates the
//! pattern at its ray hits, from any number of threads (a loaded texture is immutable):
//! by position (`sdf_texture_evaluate`), or by triangle and barycentrics of the baked model
//! (`sdf_mesh_evaluate`, after `sdf_mesh_load` or `sdf_mesh_new`).
//!
//! Rust renderers need none of this: call [`SurfaceTexture::load_state`] and
//! [`SurfaceTexture::evaluate_point`] (or [`sdf_surface::ModelTriangles`]) directly.
//!
//! ```no_run
//! let texture = sdf_surface::SurfaceTexture::load_state("pebble_giraffe.sdfstate".as_ref())?;
//! if let Some(sample) = texture.evaluate_point(glam::Vec3::new(0.1, 0.8, 0.2)) {
//!     println!("linear colour {:?}, field {}", sample.colour, sample.field);
//! }
//! # Ok::<(), sdf_surface::Error>(())
//! ```
//!
//! `examples/evaluate.c` shows the C side; `tests/c_abi.rs` compiles and runs it with gcc.

use glam::Vec3;
use sdf_surface::{ModelTriangles, SurfaceTexture};
use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Arc;

mod abi;
pub use abi::SDF_ABI_VERSION;

/// A loaded texture (opaque). Immutable: evaluate from any number of threads at once.
pub struct SdfTexture {
    surface: Arc<SurfaceTexture>,
    /// The texture's state note (see sdf_texture_note), NUL-terminated.
    note: Option<CString>,
}

/// A renderer's triangles matched to a texture's surface (opaque), for evaluating by
/// triangle and barycentrics. Holds its own reference to the texture, so it may outlive
/// the SdfTexture it was made from. Immutable: evaluate from any number of threads at once.
pub struct SdfMesh {
    surface: Arc<SurfaceTexture>,
    triangles: ModelTriangles,
    primitives: Vec<SdfPrimitive>,
}

/// The pattern and its material at one surface point.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct SdfSample {
    /// Linear RGB.
    pub colour: [f32; 3],
    /// Signed field of the dominant region, in units of sqrt(surface area): < 0 inside it,
    /// 0 on its edge. Always finite and within [-L, L], L the widest contour window (a little
    /// over the longest edge of the surface graph): it equals dN - K while |dN - K| <= L/2
    /// and then saturates smoothly (C1) toward -L deep inside a region, where no contour
    /// window reaches and dN is no distance.
    pub field: f32,
    /// Dominant region, UINT32_MAX if none.
    pub region: u32,
    /// Its label, UINT32_MAX if none.
    pub label: u32,
    /// Sum of blend weights (about 1 where regions tile the surface).
    pub weight: f32,
    /// Height in [0, 1], as the baked height map: 0 lowest, 1 is sdf_texture_relief_depth()
    /// model units above it. C1 along the surface. 0 everywhere for presets without relief.
    pub height: f32,
    /// Perceptual roughness in [0, 1], as glTF's metallic-roughness material and the baked
    /// roughness map (GGX alpha = roughness squared). 0.8 for presets that give none.
    pub roughness: f32,
    /// Metallic in [0, 1], as the baked metallic map. 0 for presets that give none.
    pub metallic: f32,
}

impl From<sdf_surface::Sample> for SdfSample {
    fn from(s: sdf_surface::Sample) -> SdfSample {
        SdfSample {
            colour: s.colour,
            field: s.field,
            region: s.region,
            label: s.label,
            weight: s.weight,
            height: s.height,
            roughness: s.roughness,
            metallic: s.metallic,
        }
    }
}

/// One primitive of a model read by sdf_mesh_load: its triangles are the mesh's triangles
/// first_triangle to first_triangle + triangle_count - 1.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct SdfPrimitive {
    /// Mesh triangle of the primitive's first triangle.
    pub first_triangle: u32,
    /// Number of triangles (strips and fans triangulated as glTF defines).
    pub triangle_count: u32,
    /// glTF node placing it (OBJ: 0).
    pub node: u32,
    /// glTF mesh (OBJ: the object, in file order).
    pub mesh: u32,
    /// Primitive within the glTF mesh (OBJ: 0).
    pub primitive: u32,
}

thread_local! {
    static LAST_ERROR: RefCell<Option<CString>> = const { RefCell::new(None) };
}

fn set_error(message: String) {
    let c = CString::new(message.replace('\0', " ")).expect("no interior NUL");
    LAST_ERROR.with(|e| *e.borrow_mut() = Some(c));
}

/// The crate version of the library, as "MAJOR.MINOR.PATCH" (a static string: do not free).
#[unsafe(no_mangle)]
pub extern "C" fn sdf_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The C ABI version of the library: a program built with this header should check that it
/// equals SDF_ABI_VERSION.
#[unsafe(no_mangle)]
pub extern "C" fn sdf_abi_version() -> u32 {
    SDF_ABI_VERSION
}

/// A NUL-terminated UTF-8 path argument, or the error to report.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
unsafe fn path_arg<'a>(function: &str, path: *const c_char) -> Result<&'a str, String> {
    if path.is_null() {
        return Err(format!("{function}: the path is NULL"));
    }
    // SAFETY: the caller passes a NUL-terminated string.
    unsafe { CStr::from_ptr(path) }
        .to_str()
        .map_err(|_| format!("{function}: the path is not UTF-8"))
}

/// Loads a texture-state file. Returns NULL on failure; sdf_last_error() says why.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_load(path: *const c_char) -> *mut SdfTexture {
    // SAFETY: as the caller guarantees.
    let path = match unsafe { path_arg("sdf_texture_load", path) } {
        Ok(p) => p,
        Err(e) => {
            set_error(e);
            return std::ptr::null_mut();
        }
    };
    match catch_unwind(|| SurfaceTexture::load_state(Path::new(path))) {
        Ok(Ok(texture)) => Box::into_raw(Box::new(SdfTexture {
            note: texture
                .state_note()
                .map(|n| CString::new(n.replace('\0', " ")).expect("no interior NUL")),
            surface: Arc::new(texture),
        })),
        Ok(Err(e)) => {
            set_error(e.to_string());
            std::ptr::null_mut()
        }
        Err(_) => {
            set_error(format!("{path}: internal error while loading"));
            std::ptr::null_mut()
        }
    }
}

/// A warning for the user when the texture state was baked with other pattern steps than
/// this library's (an older or newer sdf-bake): the pattern can then differ slightly from
/// the baked texture. NULL when there is none (or for a NULL texture). The string belongs
/// to the texture: valid until sdf_texture_free, not to be freed.
///
/// # Safety
/// `texture` must be NULL or come from `sdf_texture_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_note(texture: *const SdfTexture) -> *const c_char {
    if texture.is_null() {
        return std::ptr::null();
    }
    // SAFETY: checked non-NULL; the caller guarantees a live texture.
    unsafe { &(*texture).note }
        .as_ref()
        .map_or(std::ptr::null(), |n| n.as_ptr())
}

/// Frees a texture from sdf_texture_load (NULL is ignored). Meshes made from it stay valid.
///
/// # Safety
/// `texture` must be NULL or a pointer from `sdf_texture_load` not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_free(texture: *mut SdfTexture) {
    if !texture.is_null() {
        // SAFETY: it came from Box::into_raw in sdf_texture_load.
        drop(unsafe { Box::from_raw(texture) });
    }
}

/// Height in model units of a height of 1 (SdfSample.height): the relief the baked normal
/// and height maps stand for. Returns -1 for a NULL texture.
///
/// # Safety
/// `texture` must be NULL or come from `sdf_texture_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_relief_depth(texture: *const SdfTexture) -> f32 {
    if texture.is_null() {
        set_error("sdf_texture_relief_depth: the texture is NULL".into());
        return -1.0;
    }
    // SAFETY: checked non-NULL; the caller guarantees a live texture.
    let surface = unsafe { &(*texture).surface };
    // The depth is in texture lengths, units of sqrt(area).
    surface.texture().params().maps.depth * surface.unit()
}

/// Evaluates the pattern at the surface point closest to `point` (x, y, z, world space).
/// Returns 1 and fills *out; 0 where the surface has no pattern (*out is left untouched);
/// -1 for NULL arguments or a non-finite point.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `point` must point at 3 floats and `out` at
/// one `SdfSample` (or be NULL).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_evaluate(
    texture: *const SdfTexture,
    point: *const f32,
    out: *mut SdfSample,
) -> i32 {
    if texture.is_null() || point.is_null() || out.is_null() {
        set_error("sdf_texture_evaluate: NULL argument".into());
        return -1;
    }
    // SAFETY: checked non-NULL; the caller guarantees sizes and lifetimes.
    let (surface, p) = unsafe { (&(*texture).surface, std::slice::from_raw_parts(point, 3)) };
    let p = Vec3::new(p[0], p[1], p[2]);
    if !p.is_finite() {
        set_error("sdf_texture_evaluate: the point is not finite".into());
        return -1;
    }
    match surface.evaluate_point(p) {
        Some(s) => {
            // SAFETY: checked non-NULL.
            unsafe { *out = s.into() };
            1
        }
        None => 0,
    }
}

/// Evaluates `queries` (surface points) into `out`, and `hits` (when given) as 1 or 0;
/// returns the number of hits. Samples of misses are left untouched.
fn evaluate_surface_points(
    surface: &SurfaceTexture,
    queries: &[Option<(u32, [f32; 3])>],
    out: &mut [SdfSample],
    mut hits: Option<&mut [u8]>,
) -> i64 {
    // The batched evaluation groups points by graph face: what renderers' bulk calls gain.
    let (found, slots): (Vec<(u32, [f32; 3])>, Vec<usize>) = queries
        .iter()
        .enumerate()
        .filter_map(|(i, q)| Some(((*q)?, i)))
        .unzip();
    let mut samples = vec![None; found.len()];
    surface.evaluate_many(&found, &mut samples);
    if let Some(h) = hits.as_deref_mut() {
        h.fill(0);
    }
    let mut hit_count = 0;
    for (i, s) in slots.into_iter().zip(samples) {
        if let Some(s) = s {
            out[i] = s.into();
            hit_count += 1;
            if let Some(h) = hits.as_deref_mut() {
                h[i] = 1;
            }
        }
    }
    hit_count
}

/// Evaluates `count` points (xyz triples) into `out`; `hits` (may be NULL) gets 1 or 0 per
/// point as sdf_texture_evaluate returns (0 for non-finite points too). Returns the number
/// of points evaluated with a hit, or -1 for NULL arguments. The answers are those of
/// sdf_texture_evaluate, bit for bit, found faster.
///
/// # Safety
/// `points` must hold `3 * count` floats, `out` `count` samples, `hits` NULL or `count` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_evaluate_many(
    texture: *const SdfTexture,
    count: usize,
    points: *const f32,
    out: *mut SdfSample,
    hits: *mut u8,
) -> i64 {
    if texture.is_null() || (count > 0 && (points.is_null() || out.is_null())) {
        set_error("sdf_texture_evaluate_many: NULL argument".into());
        return -1;
    }
    if count == 0 {
        return 0;
    }
    // SAFETY: checked non-NULL; the caller guarantees the sizes.
    let (surface, points, out, hits) = unsafe {
        (
            &(*texture).surface,
            std::slice::from_raw_parts(points, 3 * count),
            std::slice::from_raw_parts_mut(out, count),
            (!hits.is_null()).then(|| std::slice::from_raw_parts_mut(hits, count)),
        )
    };
    let queries: Vec<Option<(u32, [f32; 3])>> = points
        .chunks_exact(3)
        .map(|p| surface.closest_surface_point(Vec3::new(p[0], p[1], p[2])))
        .collect();
    evaluate_surface_points(surface, &queries, out, hits)
}

/// Checks that `model` (.obj, .gltf or .glb, read by the tools' own model reader; files it
/// names must lie in its folder) is the model the texture was baked for. Returns 1 if it is,
/// 0 if not (sdf_last_error() says how far off it lies), -1 if it cannot be read.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `model` must be NULL or a NUL-terminated
/// string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_check_model(
    texture: *const SdfTexture,
    model: *const c_char,
) -> i32 {
    if texture.is_null() || model.is_null() {
        set_error("sdf_texture_check_model: NULL argument".into());
        return -1;
    }
    // SAFETY: checked non-NULL; the caller guarantees a NUL-terminated string and a live
    // texture.
    let (surface, model) = unsafe {
        (
            &(*texture).surface,
            path_arg("sdf_texture_check_model", model),
        )
    };
    let model = match model {
        Ok(m) => m,
        Err(e) => {
            set_error(e);
            return -1;
        }
    };
    let read = match sdf_model::read(Path::new(model), sdf_io::Access::Confined) {
        Ok(m) => m,
        Err(e) => {
            set_error(format!("{model}: {e}"));
            return -1;
        }
    };
    match fits(surface, &read.triangle_corners(), model) {
        Ok(()) => 1,
        Err(e) => {
            set_error(e);
            0
        }
    }
}

/// Whether triangles with these corners are the model `surface` was made for; the error
/// names `what`.
fn fits(surface: &SurfaceTexture, corners: &[[Vec3; 3]], what: &str) -> Result<(), String> {
    match surface.fit(corners) {
        Some(fit) if fit.fits() => Ok(()),
        Some(fit) => Err(format!(
            "{what}: not the model the texture was made for ({fit})"
        )),
        None => Err(format!("{what}: no triangles to compare")),
    }
}

/// Matches triangles to a texture into a new mesh, or the error to report.
fn new_mesh(
    texture: &SdfTexture,
    corners: Vec<[Vec3; 3]>,
    primitives: Vec<SdfPrimitive>,
    what: &str,
) -> Result<*mut SdfMesh, String> {
    if corners.len() > u32::MAX as usize {
        return Err(format!("{what}: more than 2^32 - 1 triangles"));
    }
    fits(&texture.surface, &corners, what)?;
    let triangles = catch_unwind(AssertUnwindSafe(|| {
        ModelTriangles::new(&texture.surface, corners)
    }))
    .map_err(|_| format!("{what}: internal error while matching the triangles"))?;
    Ok(Box::into_raw(Box::new(SdfMesh {
        surface: Arc::clone(&texture.surface),
        triangles,
        primitives,
    })))
}

/// Matches a renderer's own triangles to the texture's surface, for sdf_mesh_evaluate:
/// `positions` holds `vertex_count` world-space xyz triples, `indices` `triangle_count`
/// triples of vertex indices. Triangle ids and corner order are the renderer's own: point
/// (triangle, b1, b2) is (1 - b1 - b2) v0 + b1 v1 + b2 v2, as Embree and OptiX report hits.
/// Returns NULL (sdf_last_error() says why) for NULL arguments, an index out of range, a
/// non-finite position, or triangles that are not the model the texture was baked for
/// (in world space, as the baked file places them).
///
/// Triangles whose corners are bit for bit the baked model's (positions as read from the
/// baked file) map straight onto the texture's surface; others, and degenerate ones, are
/// evaluated at the surface point closest to the interpolated position
/// (sdf_mesh_exact_count() says how many map straight).
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `positions` must hold `3 * vertex_count`
/// floats and `indices` `3 * triangle_count` integers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_new(
    texture: *const SdfTexture,
    positions: *const f32,
    vertex_count: usize,
    indices: *const u32,
    triangle_count: usize,
) -> *mut SdfMesh {
    let nulls =
        (vertex_count > 0 && positions.is_null()) || (triangle_count > 0 && indices.is_null());
    if texture.is_null() || nulls {
        set_error("sdf_mesh_new: NULL argument".into());
        return std::ptr::null_mut();
    }
    // SAFETY: checked non-NULL (or empty); the caller guarantees the sizes.
    let (texture, positions, indices) = unsafe {
        (
            &*texture,
            slice_or_empty(positions, 3 * vertex_count),
            slice_or_empty(indices, 3 * triangle_count),
        )
    };
    let made = (|| {
        let mut corners = Vec::with_capacity(triangle_count);
        for (t, tri) in indices.chunks_exact(3).enumerate() {
            let mut c = [Vec3::ZERO; 3];
            for (k, &v) in tri.iter().enumerate() {
                let p = positions
                    .get(3 * v as usize..3 * v as usize + 3)
                    .ok_or_else(|| {
                        format!(
                            "sdf_mesh_new: triangle {t} names vertex {v}, but there are {vertex_count}"
                        )
                    })?;
                c[k] = Vec3::new(p[0], p[1], p[2]);
                if !c[k].is_finite() {
                    return Err(format!(
                        "sdf_mesh_new: vertex {v} has a non-finite position"
                    ));
                }
            }
            corners.push(c);
        }
        new_mesh(texture, corners, Vec::new(), "sdf_mesh_new")
    })();
    made.unwrap_or_else(|e| {
        set_error(e);
        std::ptr::null_mut()
    })
}

/// A slice of `len` elements at `p`, which may be NULL when `len` is 0.
///
/// # Safety
/// `p` must point at `len` elements (or `len` be 0).
unsafe fn slice_or_empty<'a, T>(p: *const T, len: usize) -> &'a [T] {
    if len == 0 {
        &[]
    } else {
        // SAFETY: as the caller guarantees.
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// Reads `model` (.obj, .gltf or .glb: normally the baked file; files it names must lie in
/// its folder) with the tools' own model reader and matches its triangles to the texture's
/// surface, for sdf_mesh_evaluate. The mesh's triangles are the file's, numbered through its
/// primitives in order (sdf_mesh_primitive() tells where each starts): glTF primitives of
/// the default scene, depth-first over its nodes, once per node that places one; OBJ objects
/// and materials in file order. Corners are in the file's index order (also under a
/// mirroring node). Returns NULL (sdf_last_error() says why) if the file cannot be read or
/// is not the model the texture was baked for.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `model` must be NULL or a NUL-terminated
/// string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_load(
    texture: *const SdfTexture,
    model: *const c_char,
) -> *mut SdfMesh {
    if texture.is_null() {
        set_error("sdf_mesh_load: the texture is NULL".into());
        return std::ptr::null_mut();
    }
    // SAFETY: checked non-NULL; the caller guarantees a live texture and a NUL-terminated
    // string or NULL.
    let (texture, model) = unsafe { (&*texture, path_arg("sdf_mesh_load", model)) };
    let made = model.and_then(|model| {
        let read = catch_unwind(|| sdf_model::read(Path::new(model), sdf_io::Access::Confined))
            .map_err(|_| format!("{model}: internal error while reading"))?
            .map_err(|e| format!("{model}: {e}"))?;
        let mut corners = Vec::with_capacity(read.triangle_count());
        let mut primitives = Vec::with_capacity(read.primitives.len());
        for p in &read.primitives {
            let too_many = || format!("{model}: more than 2^32 - 1 triangles");
            primitives.push(SdfPrimitive {
                first_triangle: u32::try_from(corners.len()).map_err(|_| too_many())?,
                triangle_count: u32::try_from(p.triangles.len()).map_err(|_| too_many())?,
                node: p.origin.node as u32,
                mesh: p.origin.mesh as u32,
                primitive: p.origin.primitive as u32,
            });
            corners.extend(p.triangles.iter().map(|t| {
                let mut c = t.map(|i| p.positions[i as usize]);
                // The reader turned a mirrored node's triangles round to face outward; a
                // renderer's hits name the corners in the file's order.
                if p.flipped {
                    c.swap(1, 2);
                }
                c
            }));
        }
        new_mesh(texture, corners, primitives, model)
    });
    made.unwrap_or_else(|e| {
        set_error(e);
        std::ptr::null_mut()
    })
}

/// Frees a mesh from sdf_mesh_new or sdf_mesh_load (NULL is ignored).
///
/// # Safety
/// `mesh` must be NULL or a pointer from `sdf_mesh_new` / `sdf_mesh_load` not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_free(mesh: *mut SdfMesh) {
    if !mesh.is_null() {
        // SAFETY: it came from Box::into_raw in new_mesh.
        drop(unsafe { Box::from_raw(mesh) });
    }
}

/// Number of triangles of the mesh (0 for NULL).
///
/// # Safety
/// `mesh` must be NULL or come from `sdf_mesh_new` / `sdf_mesh_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_triangle_count(mesh: *const SdfMesh) -> usize {
    // SAFETY: NULL or a live mesh, as the caller guarantees.
    unsafe { mesh.as_ref() }.map_or(0, |m| m.triangles.len())
}

/// Number of the mesh's triangles that map straight onto the texture's surface (the rest
/// are found by position); all but the degenerate ones for the baked file (0 for NULL).
///
/// # Safety
/// `mesh` must be NULL or come from `sdf_mesh_new` / `sdf_mesh_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_exact_count(mesh: *const SdfMesh) -> usize {
    // SAFETY: NULL or a live mesh, as the caller guarantees.
    unsafe { mesh.as_ref() }.map_or(0, |m| m.triangles.matched())
}

/// Number of primitives of a mesh from sdf_mesh_load (0 for one from sdf_mesh_new, or NULL).
///
/// # Safety
/// `mesh` must be NULL or come from `sdf_mesh_new` / `sdf_mesh_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_primitive_count(mesh: *const SdfMesh) -> usize {
    // SAFETY: NULL or a live mesh, as the caller guarantees.
    unsafe { mesh.as_ref() }.map_or(0, |m| m.primitives.len())
}

/// Fills *out with primitive `index` of a mesh from sdf_mesh_load. Returns 1, or -1 for NULL
/// arguments or an index out of range.
///
/// # Safety
/// `mesh` must be NULL or come from `sdf_mesh_new` / `sdf_mesh_load`; `out` must be NULL or
/// point at one `SdfPrimitive`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_primitive(
    mesh: *const SdfMesh,
    index: usize,
    out: *mut SdfPrimitive,
) -> i32 {
    // SAFETY: NULL or a live mesh, as the caller guarantees.
    let Some(mesh) = (unsafe { mesh.as_ref() }) else {
        set_error("sdf_mesh_primitive: NULL argument".into());
        return -1;
    };
    match mesh.primitives.get(index) {
        Some(p) if !out.is_null() => {
            // SAFETY: checked non-NULL; the caller guarantees one SdfPrimitive.
            unsafe { *out = *p };
            1
        }
        Some(_) => {
            set_error("sdf_mesh_primitive: NULL argument".into());
            -1
        }
        None => {
            set_error(format!(
                "sdf_mesh_primitive: no primitive {index} (the mesh has {})",
                mesh.primitives.len()
            ));
            -1
        }
    }
}

/// Barycentrics `[1 - b1 - b2, b1, b2]` of the point (b1, b2) moved onto the triangle, or
/// `None` if they are not finite.
fn onto_triangle(b1: f32, b2: f32) -> Option<[f32; 3]> {
    if !(b1.is_finite() && b2.is_finite()) {
        return None;
    }
    // A renderer's hit may lie a rounding error outside its triangle.
    let (b1, b2) = (b1.max(0.0), b2.max(0.0));
    let s = b1 + b2;
    let (b1, b2) = if s > 1.0 { (b1 / s, b2 / s) } else { (b1, b2) };
    Some([(1.0 - b1 - b2).max(0.0), b1, b2])
}

/// Evaluates the pattern at point (b1, b2) of mesh triangle `triangle`: the point
/// (1 - b1 - b2) v0 + b1 v1 + b2 v2 of its corners v0, v1, v2 (barycentrics a little outside
/// the triangle are moved onto it). Returns 1 and fills *out; 0 where the surface has no
/// pattern (*out is left untouched); -1 for NULL arguments, a triangle out of range or
/// non-finite barycentrics. Gives what sdf_texture_evaluate gives at the point, without
/// searching for it: also right where surfaces lie closer together than rounding.
///
/// # Safety
/// `mesh` must come from `sdf_mesh_new` / `sdf_mesh_load`; `out` must be NULL or point at
/// one `SdfSample`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_evaluate(
    mesh: *const SdfMesh,
    triangle: u32,
    b1: f32,
    b2: f32,
    out: *mut SdfSample,
) -> i32 {
    if mesh.is_null() || out.is_null() {
        set_error("sdf_mesh_evaluate: NULL argument".into());
        return -1;
    }
    // SAFETY: checked non-NULL; the caller guarantees a live mesh.
    let mesh = unsafe { &*mesh };
    if triangle as usize >= mesh.triangles.len() {
        set_error(format!(
            "sdf_mesh_evaluate: no triangle {triangle} (the mesh has {})",
            mesh.triangles.len()
        ));
        return -1;
    }
    let Some(bary) = onto_triangle(b1, b2) else {
        set_error("sdf_mesh_evaluate: the barycentrics are not finite".into());
        return -1;
    };
    let found = mesh
        .triangles
        .surface_point(&mesh.surface, triangle, bary)
        .and_then(|(t, b)| mesh.surface.evaluate(t, b));
    match found {
        Some(s) => {
            // SAFETY: checked non-NULL.
            unsafe { *out = s.into() };
            1
        }
        None => 0,
    }
}

/// Evaluates `count` points given as triangles (`count` mesh triangle ids) and barycentrics
/// (`count` (b1, b2) pairs) into `out`, as sdf_mesh_evaluate would each; `hits` (may be
/// NULL) gets 1 or 0 per point (0 for a triangle out of range or non-finite barycentrics).
/// Returns the number of hits, or -1 for NULL arguments. Faster than one call per point.
///
/// # Safety
/// `mesh` must come from `sdf_mesh_new` / `sdf_mesh_load`; `triangles` must hold `count`
/// integers, `barycentrics` `2 * count` floats, `out` `count` samples, `hits` NULL or
/// `count` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_mesh_evaluate_many(
    mesh: *const SdfMesh,
    count: usize,
    triangles: *const u32,
    barycentrics: *const f32,
    out: *mut SdfSample,
    hits: *mut u8,
) -> i64 {
    let nulls = count > 0 && (triangles.is_null() || barycentrics.is_null() || out.is_null());
    if mesh.is_null() || nulls {
        set_error("sdf_mesh_evaluate_many: NULL argument".into());
        return -1;
    }
    if count == 0 {
        return 0;
    }
    // SAFETY: checked non-NULL; the caller guarantees the sizes.
    let (mesh, triangles, barycentrics, out, hits) = unsafe {
        (
            &*mesh,
            std::slice::from_raw_parts(triangles, count),
            std::slice::from_raw_parts(barycentrics, 2 * count),
            std::slice::from_raw_parts_mut(out, count),
            (!hits.is_null()).then(|| std::slice::from_raw_parts_mut(hits, count)),
        )
    };
    let queries: Vec<Option<(u32, [f32; 3])>> = triangles
        .iter()
        .zip(barycentrics.chunks_exact(2))
        .map(|(&t, b)| {
            let bary = onto_triangle(b[0], b[1])?;
            mesh.triangles.surface_point(&mesh.surface, t, bary)
        })
        .collect();
    evaluate_surface_points(&mesh.surface, &queries, out, hits)
}

/// The last error on this thread, or NULL. Valid until the next call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn sdf_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ref().map_or(std::ptr::null(), |c| c.as_ptr()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentrics_are_moved_onto_the_triangle() {
        assert_eq!(onto_triangle(0.25, 0.5), Some([0.25, 0.25, 0.5]));
        assert_eq!(onto_triangle(-1e-7, 0.5), Some([0.5, 0.0, 0.5]));
        let [a, b, c] = onto_triangle(0.75, 0.75).unwrap();
        assert_eq!((a, b, c), (0.0, 0.5, 0.5));
        assert_eq!(onto_triangle(f32::NAN, 0.1), None);
        assert_eq!(onto_triangle(0.1, f32::INFINITY), None);
    }

    #[test]
    fn the_version_is_the_crate_version() {
        // SAFETY: a static NUL-terminated string.
        let v = unsafe { CStr::from_ptr(sdf_version()) };
        assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
        assert_eq!(sdf_abi_version(), SDF_ABI_VERSION);
    }
}
