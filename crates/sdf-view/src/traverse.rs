//! Closest-hit and any-hit traversal of obvhs' CWBVH with an AVX2 node test, chosen at run
//! time ([`crate::simd::level`]), so one binary stays correct on any x86-64 machine. The
//! walk is here; the node test and the `#[target_feature]` entry points are in
//! [`crate::simd`].
//!
//! Why not `CwBvh::ray_traverse`: obvhs' SSE2 node test converts the 48 quantised child planes
//! to `f32` one scalar at a time and builds the hit mask with a branch per child; on incoherent
//! rays that is most of the traversal time. Here each of the six plane sets is converted eight
//! children at once and the hit mask is assembled branch-free. The walk itself is the one of
//! obvhs' `traverse!` macro (Ylitie et al. 2017), with the same child ordering.

use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use obvhs::rt_triangle::RtTriangle;

/// [`RtTriangle`] without its padding and precomputed normal: 36 bytes instead of 64. Most
/// of a diffuse ray's cache misses are triangle loads (the bunny's 69k triangles are 4.4 MB
/// as `RtTriangle`s, its CWBVH nodes 0.6 MB), and recomputing the normal costs one cross
/// product per test.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub struct PackedTriangle {
    v0: [f32; 3],
    /// `v0 - v1`, as `RtTriangle::e1`.
    e1: [f32; 3],
    /// `v2 - v0`, as `RtTriangle::e2`.
    e2: [f32; 3],
}

impl From<&RtTriangle> for PackedTriangle {
    fn from(t: &RtTriangle) -> Self {
        PackedTriangle {
            v0: t.v0.to_array(),
            e1: t.e1.to_array(),
            e2: t.e2.to_array(),
        }
    }
}

impl PackedTriangle {
    /// `RtTriangle::intersect` (Möller–Trumbore): `t`, or infinity for a miss or `t` outside
    /// `[ray.tmin, tmax]`.
    #[inline(always)]
    fn intersect(&self, ray: &Ray, tmax: f32) -> f32 {
        use glam::Vec3A;
        let v0 = Vec3A::from_array(self.v0);
        let e1 = Vec3A::from_array(self.e1);
        let e2 = Vec3A::from_array(self.e2);
        let ng = e1.cross(e2);
        let c = v0 - ray.origin;
        let r = ray.direction.cross(c);
        let inv_det = 1.0 / ng.dot(ray.direction);
        let u = r.dot(e2) * inv_det;
        let v = r.dot(e1) * inv_det;
        let w = 1.0 - u - v;
        // All three non-negative (a negative zero counts as outside, as in obvhs).
        if inv_det != 0.0 && (u.to_bits() | v.to_bits() | w.to_bits()) & 0x8000_0000 == 0 {
            let t = ng.dot(c) * inv_det;
            if t >= ray.tmin && t <= tmax {
                return t;
            }
        }
        f32::INFINITY
    }
}

// `simd::node_hits` reads the plane arrays by byte offset.
const _: () = {
    use obvhs::cwbvh::node::CwBvhNode;
    assert!(std::mem::offset_of!(CwBvhNode, child_meta) == 24);
    assert!(std::mem::offset_of!(CwBvhNode, child_min_x) == 32);
    assert!(std::mem::offset_of!(CwBvhNode, child_max_x) == 40);
    assert!(std::mem::offset_of!(CwBvhNode, child_min_y) == 48);
    assert!(std::mem::offset_of!(CwBvhNode, child_max_z) == 72);
};

/// Deeper than any CWBVH obvhs builds (its `validate` asserts depth < 32); one entry per level.
const STACK: usize = 64;

/// Closest hit `(primitive in BVH order, t)` with `t <= ray.tmax`, or `None`.
///
/// # Safety
/// Only for [`crate::simd::closest_hit_avx2`], which compiles it with the features
/// [`crate::simd::node_hits`] needs; `tris` is in BVH primitive order.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn closest_hit(bvh: &CwBvh, tris: &[PackedTriangle], ray: &Ray) -> Option<(u32, f32)> {
    let mut tmax = ray.tmax;
    let mut best = u32::MAX;
    // SAFETY: the caller's features (this function's contract).
    unsafe {
        walk(bvh, tris, ray, &mut tmax, |id, r, tmax| {
            let t = tris[id as usize].intersect(r, *tmax);
            if t < *tmax {
                *tmax = t;
                best = id;
            }
            false
        })
    };
    (best != u32::MAX).then_some((best, tmax))
}

/// Whether anything is hit at `t <= ray.tmax` (stops at the first hit found).
///
/// # Safety
/// As [`closest_hit`], for [`crate::simd::any_hit_avx2`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn any_hit(bvh: &CwBvh, tris: &[PackedTriangle], ray: &Ray) -> bool {
    let mut tmax = ray.tmax;
    let mut hit = false;
    // SAFETY: as in `closest_hit`.
    unsafe {
        walk(bvh, tris, ray, &mut tmax, |id, r, tmax| {
            hit = tris[id as usize].intersect(r, *tmax) < *tmax;
            hit
        })
    };
    hit
}

/// The traversal loop. `prim(id, ray, tmax)` tests one primitive, may shrink `tmax`, and
/// returns true to stop.
///
/// # Safety
/// The CPU must have the features of [`crate::simd::node_hits`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn walk(
    bvh: &CwBvh,
    tris: &[PackedTriangle],
    ray: &Ray,
    tmax: &mut f32,
    mut prim: impl FnMut(u32, &Ray, &mut f32) -> bool,
) {
    if bvh.nodes.is_empty() {
        return;
    }
    let d = ray.direction;
    // obvhs' child order key: slots are sorted per octant at build time.
    let oct_inv4 = (if d.x < 0.0 { 0 } else { 0x0404_0404 })
        | (if d.y < 0.0 { 0 } else { 0x0202_0202 })
        | (if d.z < 0.0 { 0 } else { 0x0101_0101 });
    // Byte offsets of the (near, far) plane arrays of each axis inside `CwBvhNode`
    // (`child_min_x` at 32, then max_x, min_y, max_y, min_z, max_z, 8 bytes each).
    let near = |neg: bool, axis: usize| {
        let min = 32 + 16 * axis;
        if neg { (min + 8, min) } else { (min, min + 8) }
    };
    let planes = [near(d.x < 0.0, 0), near(d.y < 0.0, 1), near(d.z < 0.0, 2)];
    let mut stack = [(0u32, 0u32); STACK];
    let mut sp = 0usize;
    // (child base, hit bits in the high byte | imask) and (primitive base, hit bits).
    let mut group = (0u32, 0x8000_0000u32);
    let mut prims = (0u32, 0u32);
    loop {
        while prims.1 != 0 {
            let local = 31 - prims.1.leading_zeros();
            prims.1 &= !(1 << local);
            if prim(prims.0 + local, ray, tmax) {
                return;
            }
        }
        if group.1 & 0xff00_0000 != 0 {
            let hits = group.1;
            let child_offset = 31 - hits.leading_zeros();
            group.1 &= !(1 << child_offset);
            if group.1 & 0xff00_0000 != 0 {
                stack[sp] = group;
                sp += 1;
            }
            let slot = (child_offset - 24) ^ (oct_inv4 & 0xff);
            let relative = (hits & !(u32::MAX << slot)).count_ones();
            let node = &bvh.nodes[(group.0 + relative) as usize];
            let extent = node.compute_extent();
            let p = glam::Vec3A::from(node.p);
            let scale = extent * ray.inv_direction;
            let offset = (p - ray.origin) * ray.inv_direction;
            // SAFETY: the caller guarantees the CPU features (this is only inlined into
            // `simd`'s `#[target_feature]` functions).
            let hitmask = unsafe {
                crate::simd::node_hits(
                    node,
                    scale.to_array(),
                    offset.to_array(),
                    *tmax,
                    oct_inv4,
                    &planes,
                )
            };
            group = (
                node.child_base_idx,
                (hitmask & 0xff00_0000) | node.imask as u32,
            );
            prims = (node.primitive_base_idx, hitmask & 0x00ff_ffff);
            // Start every triangle load of this node now: they mostly miss the caches, and
            // the tests run one after another behind hard-to-predict branches.
            let mut bits = prims.1;
            while bits != 0 {
                let i = (prims.0 + bits.trailing_zeros()) as usize;
                if let Some(t) = tris.get(i) {
                    crate::simd::prefetch(t);
                }
                bits &= bits - 1;
            }
        } else {
            group = (0, 0);
        }
        if prims.1 == 0 && group.1 & 0xff00_0000 == 0 {
            if sp == 0 {
                return;
            }
            sp -= 1;
            group = stack[sp];
        }
    }
}
