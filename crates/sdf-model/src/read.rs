//! The one model reader: a file's extension picks the format, then the checks every tool
//! needs run once on the result.

use crate::error::{Error, Result};
use crate::model::Model;
use sdf_io::Access;
use std::path::Path;

/// Smallest model (bounding-box diagonal) accepted: below about 1e-11 the surface code's
/// area and length tolerances swallow every triangle. Real models are far larger.
pub const MIN_EXTENT: f32 = 1e-9;

/// Reads an `.obj`, `.gltf` or `.glb` file into world-space primitives. Files it names
/// (buffers, images, material libraries) must lie in its folder unless `access` is
/// [`Access::Anywhere`].
///
/// Whatever the format, the result has at least one triangle, every vertex a triangle uses
/// is finite and within [`crate::COORDINATE_LIMIT`], the model spans at least
/// [`MIN_EXTENT`], and a texture coordinate set with a non-finite value is dropped with a
/// warning.
pub fn read(path: &Path, access: Access) -> Result<Model> {
    if !path.exists() {
        return Err(sdf_io::Error::Missing {
            what: "model".into(),
            path: path.to_path_buf(),
        }
        .into());
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mut model = match ext.as_str() {
        "obj" => crate::obj_read::read(path, access)?,
        "gltf" | "glb" => crate::gltf_read::read(path, access)?,
        _ => {
            return Err(Error::Malformed(
                "unsupported model format (expected .obj, .gltf or .glb)".into(),
            ));
        }
    };
    if model.triangle_count() == 0 {
        return Err(Error::Malformed("the model has no triangles".into()));
    }
    check_coordinates(&model)?;
    drop_non_finite_uvs(&mut model);
    Ok(model)
}

/// Rejects models whose used vertices are not finite, lie too far out or span too little,
/// after node transforms: later stages would fail with puzzling messages or not at all.
fn check_coordinates(model: &Model) -> Result<()> {
    let (mut lo, mut hi) = (glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY);
    for (k, prim) in model.primitives.iter().enumerate() {
        for &i in prim.triangles.iter().flatten() {
            let p = prim.positions[i as usize];
            if !p.is_finite() {
                return Err(Error::Malformed(format!(
                    "primitive {k} (mesh {}): vertex {i} has a non-finite position {p} (not finite after node transforms)",
                    prim.origin.mesh
                )));
            }
            (lo, hi) = (lo.min(p), hi.max(p));
        }
    }
    crate::check_coordinate_extent(lo.abs().max(hi.abs()).max_element())?;
    let extent = (hi - lo).length();
    if extent < MIN_EXTENT {
        return Err(Error::Malformed(format!(
            "the model is only {extent:e} across (at least {MIN_EXTENT:e} is needed); scale it up"
        )));
    }
    Ok(())
}

/// NaN texture coordinates would pass for a repeating layout; they are unusable, so the
/// set is dropped (a bake then generates a layout of its own).
fn drop_non_finite_uvs(model: &mut Model) {
    for (k, prim) in model.primitives.iter_mut().enumerate() {
        for (set, uvs) in prim.uvs.iter_mut().enumerate() {
            let bad = uvs
                .as_ref()
                .map_or(0, |t| t.iter().filter(|t| !t.is_finite()).count());
            if bad > 0 {
                *uvs = None;
                model.warnings.push(format!(
                    "primitive {k}: {bad} TEXCOORD_{set} values are not finite (NaN or infinite); the set is ignored"
                ));
            }
        }
    }
}
