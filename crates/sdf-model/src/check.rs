//! Checks on a parsed document before the `gltf` crate reads its data. That crate trusts the
//! file: a float index accessor, a stride shorter than its element, an accessor past the end
//! of its view or a cycle in the node tree make it panic, misread or loop forever.

use crate::error::{Error, Result};
use glam::Mat4;

/// Largest coordinate (after node transforms) a model may have: beyond it the surface
/// sampler's and the BVH builder's arithmetic overflows.
pub const COORDINATE_LIMIT: f32 = 1e10;

/// An error for coordinates up to `largest` when they exceed [`COORDINATE_LIMIT`].
pub fn check_coordinate_extent(largest: f32) -> Result<()> {
    if largest > COORDINATE_LIMIT {
        return Err(Error::Malformed(format!(
            "coordinates up to {largest:e} are too large (limit {COORDINATE_LIMIT:e}); scale the model down"
        )));
    }
    Ok(())
}

/// Most node instances a scene may place. glTF asks for strict trees, but a file that lists
/// a node under several parents makes each parent place its own copy, so a few dozen nodes
/// can ask for 2³⁰ copies; real scenes have far fewer than a million nodes.
pub const MAX_NODE_INSTANCES: usize = 1_000_000;

/// Most vertices a scene may place (counting every copy): an accessor's `count` is read
/// before its data, and a sparse accessor without a view needs no data at all, so a few
/// bytes could otherwise ask for gigabytes.
pub const MAX_VERTICES: u64 = 3 * MAX_TRIANGLES;

/// Most triangles a scene may place (counting every copy of a shared mesh): the viewer's
/// BVH takes about 300 bytes a triangle, so 41 million took 11 GB before it was stopped.
/// Real models are far smaller (the Stanford bunny has 69 451).
pub const MAX_TRIANGLES: u64 = 10_000_000;

/// The nodes of `scene` that may carry meshes, depth first, each with its world transform;
/// an error if a node is its own ancestor (glTF requires the nodes to form strict trees, and
/// a cycle would make the walk endless) or the scene places more than
/// [`MAX_NODE_INSTANCES`] nodes, [`MAX_TRIANGLES`] triangles or [`MAX_VERTICES`] vertices.
pub fn scene_nodes<'a>(
    scene: &gltf::Scene<'a>,
    node_count: usize,
) -> Result<Vec<(gltf::Node<'a>, Mat4)>> {
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    let mut path: Vec<usize> = Vec::new();
    let mut on_path = vec![false; node_count];
    let mut out = Vec::new();
    let mut triangles = 0u64;
    let mut vertices = 0u64;
    while let Some((node, parent, depth)) = stack.pop() {
        for left in path.drain(depth..) {
            on_path[left] = false;
        }
        if on_path[node.index()] {
            return Err(Error::Malformed(format!(
                "malformed glTF: node {}{} is its own ancestor (a cycle in the node hierarchy)",
                node.index(),
                node.name().map(|n| format!(" (`{n}`)")).unwrap_or_default()
            )));
        }
        if out.len() == MAX_NODE_INSTANCES {
            return Err(Error::Malformed(format!(
                "malformed glTF: the scene places more than {MAX_NODE_INSTANCES} nodes (nodes listed under several parents are copied for each)"
            )));
        }
        on_path[node.index()] = true;
        path.push(node.index());
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        for child in node.children() {
            stack.push((child, world, depth + 1));
        }
        if let Some(mesh) = node.mesh() {
            for p in mesh.primitives() {
                let vertex_count = p.get(&gltf::Semantic::Positions).map_or(0, |a| a.count());
                let corners = p.indices().map_or(vertex_count, |a| a.count());
                // Strips and fans make nearly one triangle per corner.
                triangles += match p.mode() {
                    gltf::mesh::Mode::Triangles => corners as u64 / 3,
                    _ => corners as u64,
                };
                vertices += vertex_count as u64;
            }
            if triangles > MAX_TRIANGLES {
                return Err(Error::Malformed(format!(
                    "the scene places more than {MAX_TRIANGLES} triangles (counting every copy of a shared mesh)"
                )));
            }
            if vertices > MAX_VERTICES {
                return Err(Error::Malformed(format!(
                    "the scene places more than {MAX_VERTICES} vertices (counting every copy of a shared mesh)"
                )));
            }
        }
        out.push((node, world));
    }
    Ok(out)
}

/// Checks the accessors a primitive's triangles are read from: their types (indices
/// scalar u8/u16/u32; POSITION, NORMAL, TEXCOORD_n, JOINTS_0 and WEIGHTS_0 as glTF and
/// `KHR_mesh_quantization` allow) and that each lies within its buffer view.
pub fn check_primitive(mesh: &gltf::Mesh, prim: &gltf::Primitive) -> Result<()> {
    use gltf::accessor::{DataType as D, Dimensions};
    let mesh_name = || match mesh.name() {
        Some(n) => format!("mesh {} (`{n}`)", mesh.index()),
        None => format!("mesh {}", mesh.index()),
    };
    let check = |semantic: &str, a: gltf::Accessor, types: &[D], dims: Dimensions| {
        let name = format!("{}: {semantic} accessor {}", mesh_name(), a.index());
        if !types.contains(&a.data_type()) || a.dimensions() != dims {
            return Err(Error::Malformed(format!(
                "malformed glTF: {name} is {:?} {:?}, expected {dims:?} of {types:?}",
                a.dimensions(),
                a.data_type()
            )));
        }
        check_accessor(&a).map_err(|e| Error::Malformed(format!("malformed glTF: {name}: {e}")))
    };
    let vertex_count = prim.get(&gltf::Semantic::Positions).map(|a| a.count());
    for (semantic, a) in prim.attributes() {
        // glTF requires it, and readers index every attribute by the position's index.
        if vertex_count.is_some_and(|n| n != a.count()) {
            return Err(Error::Malformed(format!(
                "malformed glTF: {}: the {semantic:?} accessor has {} elements, POSITION {}",
                mesh_name(),
                a.count(),
                vertex_count.unwrap_or(0)
            )));
        }
        // KHR_mesh_quantization allows 8- and 16-bit integers, normalised or not (normals
        // normalised only); the reader dequantises them.
        match semantic {
            gltf::Semantic::Positions => check(
                "POSITION",
                a,
                &[D::F32, D::I8, D::U8, D::I16, D::U16],
                Dimensions::Vec3,
            )?,
            gltf::Semantic::Normals => {
                let types: &[D] = if a.normalized() {
                    &[D::F32, D::I8, D::I16]
                } else {
                    &[D::F32]
                };
                check("NORMAL", a, types, Dimensions::Vec3)?
            }
            gltf::Semantic::Tangents => {
                let types: &[D] = if a.normalized() {
                    &[D::F32, D::I8, D::I16]
                } else {
                    &[D::F32]
                };
                check("TANGENT", a, types, Dimensions::Vec4)?
            }
            gltf::Semantic::TexCoords(set) => check(
                &format!("TEXCOORD_{set}"),
                a,
                &[D::F32, D::I8, D::U8, D::I16, D::U16],
                Dimensions::Vec2,
            )?,
            gltf::Semantic::Joints(0) => check("JOINTS_0", a, &[D::U8, D::U16], Dimensions::Vec4)?,
            gltf::Semantic::Weights(0) => {
                check("WEIGHTS_0", a, &[D::F32, D::U8, D::U16], Dimensions::Vec4)?
            }
            _ => {}
        }
    }
    if let Some(a) = prim.indices() {
        check("index", a, &[D::U8, D::U16, D::U32], Dimensions::Scalar)?;
    }
    Ok(())
}

/// Checks a skin's inverse bind matrices: `MAT4` of `f32`, at least one per joint, inside
/// their buffer view.
pub(crate) fn check_matrices(a: &gltf::Accessor, joints: usize) -> Result<()> {
    use gltf::accessor::{DataType as D, Dimensions};
    let name = format!("malformed glTF: inverse bind matrix accessor {}", a.index());
    if a.data_type() != D::F32 || a.dimensions() != Dimensions::Mat4 || a.count() < joints {
        return Err(Error::Malformed(format!(
            "{name} must hold {joints} MAT4 of f32 (it holds {} {:?} of {:?})",
            a.count(),
            a.dimensions(),
            a.data_type()
        )));
    }
    check_accessor(a).map_err(|e| Error::Malformed(format!("{name}: {e}")))
}

/// Every buffer view must lie inside its buffer (the importer slices images out of them
/// without checking).
pub fn check_views(doc: &gltf::Document) -> Result<()> {
    for view in doc.views() {
        let end = view.offset().checked_add(view.length());
        if end.is_none_or(|e| e > view.buffer().length()) {
            return Err(Error::Malformed(format!(
                "malformed glTF: buffer view {} (offset {}, length {}) reaches past the end of buffer {} ({} bytes)",
                view.index(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                view.buffer().length()
            )));
        }
    }
    Ok(())
}

/// Whether an accessor's elements (dense and sparse) lie inside their buffer views, with a
/// stride the reader can use.
fn check_accessor(a: &gltf::Accessor) -> Result<(), String> {
    if a.count() as u64 > MAX_VERTICES {
        return Err(format!(
            "count {} is more than the {MAX_VERTICES} elements a scene may hold",
            a.count()
        ));
    }
    let size = a.size();
    if let Some(view) = a.view() {
        fits(&view, a.offset(), a.count(), size)?;
    }
    if let Some(sparse) = a.sparse() {
        let n = sparse.count();
        let indices = sparse.indices();
        fits(
            &indices.view(),
            indices.offset(),
            n,
            indices.index_type().size(),
        )
        .map_err(|e| format!("sparse indices: {e}"))?;
        let values = sparse.values();
        fits(&values.view(), values.offset(), n, size)
            .map_err(|e| format!("sparse values: {e}"))?;
    }
    Ok(())
}

/// Whether `count` elements of `size` bytes from `offset` fit in `view`, with a valid stride
/// (glTF: a multiple of 4, at least the element size, at most 252).
fn fits(view: &gltf::buffer::View, offset: usize, count: usize, size: usize) -> Result<(), String> {
    let stride = match view.stride() {
        Some(s) if s < size || s > 252 || s % 4 != 0 => {
            return Err(format!(
                "buffer view {} has byteStride {s} (must be a multiple of 4 from the element size {size} to 252)",
                view.index()
            ));
        }
        Some(s) => s,
        None => size,
    };
    if count == 0 {
        return Ok(());
    }
    let end = stride
        .checked_mul(count - 1)
        .and_then(|b| b.checked_add(offset))
        .and_then(|b| b.checked_add(size));
    if end.is_none_or(|e| e > view.length()) {
        return Err(format!(
            "{count} elements of {size} bytes from offset {offset} do not fit in buffer view {} ({} bytes)",
            view.index(),
            view.length()
        ));
    }
    Ok(())
}
