//! The smooth-Voronoi mesh (thesis §5.5.3): sites plus Voronoi vertices, joined by Voronoi
//! edges and site–vertex spokes; optionally each site replaced by a shrunk copy of its cell
//! (an offset polygon), which rounds the spot less and follows the cell more.

use crate::error::{Error, Result};
use crate::mesh::{Mesh, delaunay};
use crate::points::PointSet;
use crate::region::Labels;
use glam::Vec2;

/// Builds the cell mesh over `sites` and its labels: Voronoi vertices are background
/// (label 0, style 0); each complete cell's site and inner polygon take label `1 + canonical
/// site` with style 1. `shrink ∈ [0, 1)` sizes the inner polygon (0 = the site alone).
pub fn voronoi_cells(sites: &PointSet, shrink: f32) -> Result<(Mesh<Vec2>, Labels)> {
    if !(0.0..0.95).contains(&shrink) {
        return Err(Error::param("shrink", "must be in [0, 0.95)"));
    }
    let del = delaunay(&sites.points, Some(sites.canonical.clone()))?;
    let centres: Vec<Vec2> = (0..del.num_faces() as u32)
        .map(|f| {
            let [a, b, c] = del.triangle(f);
            circumcentre(a, b, c)
        })
        .collect();
    let mut vertex_of_face = vec![u32::MAX; del.num_faces()];
    let mut positions: Vec<Vec2> = Vec::new();
    let mut label: Vec<u32> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut ring: Vec<(f32, u32)> = Vec::new();
    for s in 0..del.num_vertices() as u32 {
        let around = del.vertex_faces(s);
        // Interior vertices have as many faces as neighbours; hull vertices have fewer.
        if around.len() < 3 || around.len() != del.neighbors(s).len() {
            continue;
        }
        let site = del.position(s);
        ring.clear();
        for &f in around {
            let d = centres[f as usize] - site;
            ring.push((d.y.atan2(d.x), f));
        }
        ring.sort_by(|a, b| a.0.total_cmp(&b.0));
        let poly: Vec<u32> = ring
            .iter()
            .map(|&(_, f)| {
                if vertex_of_face[f as usize] == u32::MAX {
                    vertex_of_face[f as usize] = positions.len() as u32;
                    positions.push(centres[f as usize]);
                    label.push(0);
                }
                vertex_of_face[f as usize]
            })
            .collect();
        let cell_label = 1 + del.canonical(s);
        let centre = positions.len() as u32;
        positions.push(site);
        label.push(cell_label);
        let k = poly.len();
        if shrink == 0.0 {
            for i in 0..k {
                faces.push([centre, poly[i], poly[(i + 1) % k]]);
            }
        } else {
            let inner: Vec<u32> = poly
                .iter()
                .map(|&v| {
                    positions.push(site + (positions[v as usize] - site) * shrink);
                    label.push(cell_label);
                    positions.len() as u32 - 1
                })
                .collect();
            for i in 0..k {
                let j = (i + 1) % k;
                faces.push([centre, inner[i], inner[j]]);
                faces.push([inner[i], poly[i], poly[j]]);
                faces.push([inner[i], poly[j], inner[j]]);
            }
        }
    }
    faces.retain(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2]);
    if faces.is_empty() {
        return Err(Error::Degenerate("no complete Voronoi cell".into()));
    }
    let style = label.iter().map(|&l| (l != 0) as u16).collect();
    let mesh = Mesh::from_faces(positions, faces)?;
    Ok((mesh, Labels { label, style }))
}

fn circumcentre(a: Vec2, b: Vec2, c: Vec2) -> Vec2 {
    let (b, c) = (b - a, c - a);
    let d = 2.0 * b.perp_dot(c);
    let (b2, c2) = (b.length_squared(), c.length_squared());
    a + Vec2::new(c.y * b2 - b.y * c2, b.x * c2 - c.x * b2) / d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circumcentre_is_equidistant() {
        let (a, b, c) = (
            Vec2::new(0.1, 0.2),
            Vec2::new(0.9, 0.3),
            Vec2::new(0.4, 0.8),
        );
        let o = circumcentre(a, b, c);
        let (da, db, dc) = ((o - a).length(), (o - b).length(), (o - c).length());
        assert!((da - db).abs() < 1e-5 && (da - dc).abs() < 1e-5);
    }
}
