//! # sdf-plugin
//!
//! The texture "plugin" for other renderers: a C ABI over
//! [`sdf_surface::SurfaceTexture`], declared in `include/sdf_plugin.h`. `sdf-bake` writes a
//! texture-state file beside every baked model; a renderer loads it once and evaluates the
//! pattern at its ray hits, from any number of threads (a loaded texture is immutable).
//!
//! Rust renderers need none of this: call [`SurfaceTexture::load_state`] and
//! [`SurfaceTexture::evaluate_point`] directly.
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
use sdf_surface::SurfaceTexture;
use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::path::Path;

/// The pattern at one point, as `SdfSample` in the header.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct SdfSample {
    /// Linear RGB.
    pub colour: [f32; 3],
    /// Signed field of the dominant region: finite, within `[−L, L]`
    /// ([`sdf_core::Sample::field`]).
    pub field: f32,
    /// Dominant region, `u32::MAX` if none.
    pub region: u32,
    /// Its label, `u32::MAX` if none.
    pub label: u32,
    /// Sum of blend weights.
    pub weight: f32,
}

impl From<sdf_surface::Sample> for SdfSample {
    fn from(s: sdf_surface::Sample) -> SdfSample {
        SdfSample {
            colour: s.colour,
            field: s.field,
            region: s.region,
            label: s.label,
            weight: s.weight,
        }
    }
}

thread_local! {
    static LAST_ERROR: RefCell<Option<CString>> = const { RefCell::new(None) };
}

fn set_error(message: String) {
    let c = CString::new(message.replace('\0', " ")).expect("no interior NUL");
    LAST_ERROR.with(|e| *e.borrow_mut() = Some(c));
}

/// Loads a texture-state file; NULL on failure (see [`sdf_last_error`]).
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_load(path: *const c_char) -> *mut SurfaceTexture {
    if path.is_null() {
        set_error("sdf_texture_load: path is NULL".into());
        return std::ptr::null_mut();
    }
    // SAFETY: the caller passes a NUL-terminated string.
    let path = unsafe { CStr::from_ptr(path) };
    let Ok(path) = path.to_str() else {
        set_error("sdf_texture_load: path is not UTF-8".into());
        return std::ptr::null_mut();
    };
    match std::panic::catch_unwind(|| SurfaceTexture::load_state(Path::new(path))) {
        Ok(Ok(texture)) => Box::into_raw(Box::new(texture)),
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

/// Frees a texture from [`sdf_texture_load`].
///
/// # Safety
/// `texture` must be NULL or a pointer from `sdf_texture_load` not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_free(texture: *mut SurfaceTexture) {
    if !texture.is_null() {
        // SAFETY: it came from Box::into_raw in sdf_texture_load.
        drop(unsafe { Box::from_raw(texture) });
    }
}

/// Evaluates the pattern at the surface point closest to `point`: 1 with `*out` filled, 0
/// where the surface has no pattern, -1 for bad arguments.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `point` must point at 3 floats and `out` at
/// one `SdfSample` (or be NULL).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_evaluate(
    texture: *const SurfaceTexture,
    point: *const f32,
    out: *mut SdfSample,
) -> i32 {
    if texture.is_null() || point.is_null() || out.is_null() {
        set_error("sdf_texture_evaluate: NULL argument".into());
        return -1;
    }
    // SAFETY: checked non-NULL; the caller guarantees sizes and lifetimes.
    let (texture, p) = unsafe { (&*texture, std::slice::from_raw_parts(point, 3)) };
    let p = Vec3::new(p[0], p[1], p[2]);
    if !p.is_finite() {
        set_error("sdf_texture_evaluate: the point is not finite".into());
        return -1;
    }
    match texture.evaluate_point(p) {
        Some(s) => {
            // SAFETY: checked non-NULL.
            unsafe { *out = s.into() };
            1
        }
        None => 0,
    }
}

/// Evaluates `count` points (xyz triples); returns how many hit, or -1 for bad arguments.
///
/// # Safety
/// `points` must hold `3 × count` floats, `out` `count` samples, `hits` NULL or `count` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_evaluate_many(
    texture: *const SurfaceTexture,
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
    let (texture, points, out) = unsafe {
        (
            &*texture,
            std::slice::from_raw_parts(points, 3 * count),
            std::slice::from_raw_parts_mut(out, count),
        )
    };
    let mut hit_count = 0i64;
    for (i, (p, o)) in points.chunks_exact(3).zip(out.iter_mut()).enumerate() {
        let hit = match texture.evaluate_point(Vec3::new(p[0], p[1], p[2])) {
            Some(s) => {
                *o = s.into();
                hit_count += 1;
                1
            }
            None => 0,
        };
        if !hits.is_null() {
            // SAFETY: the caller passes `count` bytes.
            unsafe { *hits.add(i) = hit };
        }
    }
    hit_count
}

/// Checks that `model` (an `.obj`, `.gltf` or `.glb` file, read by the tools' own model
/// reader, confined to its folder) is the model the texture was baked for: 1 if it is, 0 if
/// not (see [`sdf_last_error`] for how far off it lies), -1 if it cannot be read.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`; `model` must be NULL or a NUL-terminated
/// string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sdf_texture_check_model(
    texture: *const SurfaceTexture,
    model: *const c_char,
) -> i32 {
    if texture.is_null() || model.is_null() {
        set_error("sdf_texture_check_model: NULL argument".into());
        return -1;
    }
    // SAFETY: checked non-NULL; the caller guarantees a NUL-terminated string and a live
    // texture.
    let (texture, model) = unsafe { (&*texture, CStr::from_ptr(model)) };
    let Ok(model) = model.to_str() else {
        set_error("sdf_texture_check_model: the path is not UTF-8".into());
        return -1;
    };
    let read = match sdf_model::read(Path::new(model), sdf_io::Access::Confined) {
        Ok(m) => m,
        Err(e) => {
            set_error(format!("{model}: {e}"));
            return -1;
        }
    };
    match texture.fit(&read.triangle_corners()) {
        Some(fit) if fit.fits() => 1,
        Some(fit) => {
            set_error(format!(
                "{model}: not the model the texture was made for ({fit})"
            ));
            0
        }
        None => {
            set_error(format!("{model}: no triangles to compare"));
            0
        }
    }
}

/// The last error on this thread, or NULL.
#[unsafe(no_mangle)]
pub extern "C" fn sdf_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ref().map_or(std::ptr::null(), |c| c.as_ptr()))
}
