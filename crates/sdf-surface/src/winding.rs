//! Triangles wound against their neighbours. OBJ files often have some; both tools turn them
//! round (the bake in what it writes, the viewer in what it shades), so both show the same
//! triangles: otherwise their normals cancel their neighbours' in smooth normals (dark
//! seams), and engines that cull back faces drop them.

use crate::TriMesh;
use glam::Vec3;

/// For every triangle, whether the consistent orientation of [`TriMesh::new`] turns it round
/// (none where the mesh is unusable: the bake reports that itself).
pub fn against_neighbours(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<bool> {
    match TriMesh::new(positions, triangles) {
        Ok(mesh) => turned_by(&mesh, triangles.len()),
        Err(_) => vec![false; triangles.len()],
    }
}

/// [`against_neighbours`] from the mesh already built on the `triangles` input triangles.
pub fn turned_by(mesh: &TriMesh, triangles: usize) -> Vec<bool> {
    let mut turned = vec![false; triangles];
    for (w, &o) in mesh.triangle_to_original().iter().enumerate() {
        turned[o as usize] = mesh.is_flipped(w as u32);
    }
    turned
}
