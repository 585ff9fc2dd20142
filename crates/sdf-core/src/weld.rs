//! The one weld: vertices at the same place become one. "The same place" is bit-equal
//! coordinates, with `-0.0` and `0.0` equal (a mirrored export writes both). Used by the
//! surface mesh, the atlas and the viewer's smooth normals.

use glam::Vec3;
// foldhash: several times faster than SipHash on these small keys, and seeded per process,
// so that a hostile file cannot choose colliding positions.
use foldhash::{HashMap, HashMapExt};

/// A position's weld key: its coordinates' bits, `-0.0` taken as `0.0`.
#[inline]
pub fn key(p: Vec3) -> [u32; 3] {
    // Adding +0.0 turns -0.0 into +0.0 and leaves every other value (NaN included) alone.
    p.to_array().map(|x| (x + 0.0).to_bits())
}

/// The result of [`weld`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Welded {
    /// For every input vertex, its welded vertex.
    pub map: Vec<u32>,
    /// For every welded vertex, the first input vertex at its place.
    pub first: Vec<u32>,
}

/// Welds `positions` by [`key`]. Welded vertices are numbered in the order of their first
/// input vertex, so the result does not depend on a hash map's iteration order.
pub fn weld(positions: &[Vec3]) -> Welded {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
    let mut first = Vec::new();
    let map = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            *ids.entry(key(p)).or_insert_with(|| {
                first.push(i as u32);
                (first.len() - 1) as u32
            })
        })
        .collect();
    Welded { map, first }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_zeros_weld_and_order_is_first_use() {
        let p = [
            Vec3::new(1.0, 0.0, 2.0),
            Vec3::new(3.0, 4.0, 5.0),
            Vec3::new(1.0, -0.0, 2.0),
            Vec3::new(3.0, 4.0, 5.0 + f32::EPSILON * 8.0),
        ];
        let w = weld(&p);
        assert_eq!(w.map, vec![0, 1, 0, 2]);
        assert_eq!(w.first, vec![0, 1, 3]);
        assert_eq!(key(Vec3::new(-0.0, 0.0, -0.0)), key(Vec3::ZERO));
    }
}
