//! Ray/scene intersection: an `obvhs` CWBVH over the triangles, and [`SurfaceInteraction`].
//!
//! obvhs is built on the workspace's glam, so its rays and triangles take our vectors as they
//! are. Triangles are reordered into BVH leaf order so the traversal callback indexes them
//! directly.

use std::time::{Duration, Instant};

use glam::{Vec2, Vec3, Vec3A, Vec4};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
use obvhs::ploc::PlocBuilder;
use obvhs::ray::{Ray as BvhRay, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle as BvhTriangle;
use rayon::slice::ParallelSliceMut;

use crate::load::{Bounds, Model, Triangle, UV_SLOTS};

/// A ray with `t` in `[0, tmax]`; origins are offset off surfaces by `offset_ray_origin`.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: Vec3,
    /// Its direction (not necessarily unit; `t` is in its units).
    pub dir: Vec3,
    /// The farthest hit distance that counts.
    pub tmax: f32,
}

impl Ray {
    /// A ray from `origin` along `dir` with no far limit.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray {
            origin,
            dir,
            tmax: f32::INFINITY,
        }
    }
    #[inline]
    fn to_bvh(self) -> BvhRay {
        // `-0.0 + 0.0 == +0.0`: obvhs picks the traversal octant from `d < 0` but inverts
        // `-0.0` to `-1/eps`; the mismatch misses flat, axis-aligned geometry seen head-on.
        let dir = self.dir + Vec3::ZERO;
        BvhRay::new(self.origin.into(), dir.into(), 0.0, self.tmax)
    }
}

/// Raw hit: triangle (in [`Scene`] order), distance, barycentrics of corners 0, 1, 2.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// The triangle hit, in [`Scene`] order.
    pub triangle: u32,
    /// Distance along the ray.
    pub t: f32,
    /// Barycentric coordinates of the hit on corners 0, 1, 2.
    pub bary: [f32; 3],
}

/// pbrt's name for everything known about a ray's hit point.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    /// World-space point (interpolated from the corners, not `o + t d`, for precision).
    pub p: Vec3,
    /// Geometric normal, flipped to face the incoming ray.
    pub ng: Vec3,
    /// Interpolated shading normal, on the same side as `ng`.
    pub n: Vec3,
    /// `1` where `n` is the file's normal, `−1` where it was turned to face the ray: normal
    /// maps perturb the file's side, then turn with it.
    pub side: f32,
    /// Interpolated tangent (`xyz`) and bitangent sign (`w`) for the normal map.
    pub tangent: Vec4,
    /// The UV slots (glTF orientation, [`crate::load::UV_SLOTS`]).
    pub uv: [Vec2; UV_SLOTS],
    /// Direction towards the ray origin (unit).
    pub wo: Vec3,
    /// Distance along the ray.
    pub t: f32,
    /// The triangle hit, in [`Scene`] order.
    pub triangle: u32,
    /// Barycentric coordinates of the hit on corners 0, 1, 2.
    pub bary: [f32; 3],
    /// Index into the model's materials.
    pub material: u32,
}

/// Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
/// Gems, ch. 6): move the origin a few ULPs along the normal, scale-independent, so no
/// scene-size epsilon is needed and thin features do not leak.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let f = |p: f32, n: f32| {
        let of = (INT_SCALE * n) as i32;
        let pi = f32::from_bits((p.to_bits() as i32 + if p < 0.0 { -of } else { of }) as u32);
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            pi
        }
    };
    Vec3::new(f(p.x, n.x), f(p.y, n.y), f(p.z, n.z))
}

/// The model plus its acceleration structure.
pub struct Scene {
    /// The triangles, materials and textures, in BVH order.
    pub model: Model,
    bvh: CwBvh,
    /// Intersection-friendly copies (precomputed edges and normal) in BVH order.
    bvh_tris: Vec<RtTriangle>,
    /// The same, compact, for the AVX2 traversal.
    packed_tris: Vec<crate::traverse::PackedTriangle>,
    /// The model's axis-aligned bounds, for framing the camera.
    pub bounds: Bounds,
    /// Use the AVX2 traversal of [`crate::traverse`] ([`crate::simd::level`]).
    avx2: bool,
    /// Core obvhs build time.
    pub build_time: Duration,
    /// Exact duplicate triangles (same corners in any rotation, same material) dropped
    /// before the build: they cannot be told apart in a render.
    pub duplicates_dropped: usize,
}

impl Scene {
    /// Build the CWBVH with obvhs' "medium" preset (PLOC + reinsertion): on the
    /// bunny it builds in about the time of the "fast" one and traces ~10% faster.
    pub fn new(model: Model) -> Scene {
        Self::with_params(model, BvhBuildParams::medium_build())
    }

    /// Build with explicit obvhs parameters (benchmarks compare presets).
    ///
    /// Exact duplicate triangles are dropped first (see [`Scene::duplicates_dropped`]). A
    /// model with no larger set of triangles sharing one bounding box than
    /// `SMALL_GROUP` goes to obvhs as it is; otherwise each such set becomes one PLOC
    /// primitive and is expanded into a balanced subtree afterwards (`build_grouped`),
    /// since PLOC merges only one pair of equal boxes per pass.
    pub fn with_params(mut model: Model, params: BvhBuildParams) -> Scene {
        let start = Instant::now();
        let mut tris = bvh_triangles(&model.triangles);
        let mut groups = Groups::of(&tris);
        let mut duplicates_dropped = 0;
        if groups.max_len > 1 {
            let keep = groups.distinct(&model.triangles);
            duplicates_dropped = keep.iter().filter(|&&k| !k).count();
            if duplicates_dropped > 0 {
                let mut k = keep.iter();
                model.triangles.retain(|_| *k.next().unwrap());
                tris = bvh_triangles(&model.triangles);
                groups = Groups::of(&tris);
            }
        }
        let bvh = if groups.max_len <= SMALL_GROUP {
            let mut core = Duration::ZERO;
            build_cwbvh_from_tris(&tris, params, &mut core)
        } else {
            build_grouped(&tris, &groups, params)
        };
        drop(groups);
        let bvh_tris: Vec<RtTriangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&tris[i as usize]))
            .collect();
        drop(tris);
        let packed_tris = bvh_tris.iter().map(Into::into).collect();
        model.triangles = bvh
            .primitive_indices
            .iter()
            .map(|&i| model.triangles[i as usize])
            .collect::<Vec<Triangle>>();
        let bounds = model.bounds();
        Scene {
            model,
            bvh,
            bvh_tris,
            packed_tris,
            bounds,
            avx2: crate::simd::level() == crate::simd::Level::Avx2,
            build_time: start.elapsed(),
            duplicates_dropped,
        }
    }

    /// Closest hit.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let bray = ray.to_bvh();
        #[cfg(target_arch = "x86_64")]
        let found = if self.avx2 {
            // SAFETY: `avx2` is set only when the CPU's level is `Avx2`.
            unsafe { crate::simd::closest_hit_avx2(&self.bvh, &self.packed_tris, &bray) }
        } else {
            self.closest_hit_portable(bray)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let found = self.closest_hit_portable(bray);
        let (triangle, t) = found?;
        let tri = &self.model.triangles[triangle as usize];
        Some(Hit {
            triangle,
            t,
            bary: barycentrics(tri, ray),
        })
    }

    /// obvhs' own traversal, for CPUs without AVX2.
    fn closest_hit_portable(&self, ray: BvhRay) -> Option<(u32, f32)> {
        let mut hit = RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut hit, |r, id| self.bvh_tris[id].intersect(r))
            .then_some((hit.primitive_id, hit.t))
    }

    /// Any hit closer than `ray.tmax`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let bray = ray.to_bvh();
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `intersect`.
            return unsafe { crate::simd::any_hit_avx2(&self.bvh, &self.packed_tris, &bray) };
        }
        !self
            .bvh
            .ray_traverse_miss(bray, |r, id| self.bvh_tris[id].intersect(r))
    }

    /// Which traversal [`Scene::intersect`] runs: `"AVX2"` or `"portable"` (obvhs' own).
    pub fn traversal(&self) -> &'static str {
        if self.avx2 { "AVX2" } else { "portable" }
    }

    /// Number of CWBVH nodes.
    pub fn bvh_nodes(&self) -> usize {
        self.bvh.nodes.len()
    }

    /// Bytes the traversal reads from: the CWBVH nodes and both triangle copies.
    pub fn bvh_bytes(&self) -> usize {
        std::mem::size_of_val(self.bvh.nodes.as_slice())
            + std::mem::size_of_val(self.bvh_tris.as_slice())
            + std::mem::size_of_val(self.packed_tris.as_slice())
    }

    /// Switch to obvhs' portable traversal (tests compare both paths).
    pub fn force_portable_traversal(&mut self) {
        self.avx2 = false;
    }

    /// Shading data at a hit.
    #[inline]
    pub fn interaction(&self, ray: &Ray, hit: &Hit) -> SurfaceInteraction {
        let tri = &self.model.triangles[hit.triangle as usize];
        let [b0, b1, b2] = hit.bary;
        let p = b0 * tri.p[0] + b1 * tri.p[1] + b2 * tri.p[2];
        let wo = -ray.dir;
        let mut ng = tri.geometric_normal();
        if ng == Vec3::ZERO {
            ng = wo;
        }
        if ng.dot(wo) < 0.0 {
            ng = -ng;
        }
        let mut n = (b0 * tri.n[0] + b1 * tri.n[1] + b2 * tri.n[2]).normalize_or_zero();
        let mut side = 1.0;
        if n == Vec3::ZERO {
            n = ng;
        } else if n.dot(ng) < 0.0 {
            // Two-sided shading: the shading normal follows the side the ray came from.
            n = -n;
            side = -1.0;
        }
        let uv = [0, 1, 2].map(|s| b0 * tri.uv[s][0] + b1 * tri.uv[s][1] + b2 * tri.uv[s][2]);
        let t = b0 * tri.t[0] + b1 * tri.t[1] + b2 * tri.t[2];
        SurfaceInteraction {
            p,
            ng,
            n,
            side,
            tangent: t.truncate().extend(tri.t[0].w),
            uv,
            wo,
            t: hit.t,
            triangle: hit.triangle,
            bary: hit.bary,
            material: tri.material,
        }
    }

    /// A ray leaving `si` in direction `dir` (origin offset to the side `dir` points to).
    #[inline]
    pub fn spawn_ray(si: &SurfaceInteraction, dir: Vec3) -> Ray {
        let n = if dir.dot(si.ng) >= 0.0 { si.ng } else { -si.ng };
        Ray::new(offset_ray_origin(si.p, n), dir)
    }
}

fn bvh_triangles(triangles: &[Triangle]) -> Vec<BvhTriangle> {
    triangles
        .iter()
        .map(|t| BvhTriangle {
            v0: Vec3A::from(t.p[0]),
            v1: Vec3A::from(t.p[1]),
            v2: Vec3A::from(t.p[2]),
        })
        .collect()
}

/// The largest set of triangles with one bounding box that goes to PLOC unchanged (the two
/// halves of a quad share one; PLOC pays one pass per member of such a set).
pub const SMALL_GROUP: usize = 4;

#[inline]
fn box_bits(b: &Aabb) -> [u32; 6] {
    [
        b.min.x.to_bits(),
        b.min.y.to_bits(),
        b.min.z.to_bits(),
        b.max.x.to_bits(),
        b.max.y.to_bits(),
        b.max.z.to_bits(),
    ]
}

/// Triangles sorted into sets of bit-identical bounding boxes.
struct Groups {
    /// Triangle indices, each set contiguous.
    members: Vec<u32>,
    /// Set `g` is `members[starts[g]..starts[g + 1]]`.
    starts: Vec<u32>,
    max_len: usize,
}

impl Groups {
    fn of(tris: &[BvhTriangle]) -> Groups {
        // Sorted by a hash of the box bits (cheap to sort); runs of one hash are then split
        // by the exact bits, so a collision only costs a second sort of that run.
        let hash = |b: [u32; 6]| {
            b.iter().fold(0x9e37_79b9_7f4a_7c15u64, |h, &w| {
                let h = (h ^ w as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                h ^ (h >> 29)
            })
        };
        let mut keys: Vec<(u64, u32)> = tris
            .iter()
            .enumerate()
            .map(|(i, t)| (hash(box_bits(&t.aabb())), i as u32))
            .collect();
        keys.par_sort_unstable();
        let mut members: Vec<u32> = keys.iter().map(|k| k.1).collect();
        let mut starts = Vec::with_capacity(keys.len() + 1);
        let mut max_len = 0;
        let mut run = 0;
        while run < keys.len() {
            let end = run + keys[run..].partition_point(|k| k.0 == keys[run].0);
            let slice = &mut members[run..end];
            if slice.len() > 1 {
                slice.sort_unstable_by_key(|&i| (box_bits(&tris[i as usize].aabb()), i));
            }
            let mut s = 0;
            while s < slice.len() {
                let bits = box_bits(&tris[slice[s] as usize].aabb());
                let len =
                    slice[s..].partition_point(|&i| box_bits(&tris[i as usize].aabb()) == bits);
                starts.push((run + s) as u32);
                max_len = max_len.max(len);
                s += len;
            }
            run = end;
        }
        starts.push(members.len() as u32);
        Groups {
            members,
            starts,
            max_len,
        }
    }

    fn len(&self) -> usize {
        self.starts.len() - 1
    }

    fn range(&self, g: usize) -> std::ops::Range<usize> {
        self.starts[g] as usize..self.starts[g + 1] as usize
    }

    /// `keep[i]` is false for a triangle with the same three corners (in any rotation of
    /// its winding) and material as one of lower index. Duplicates share their box, so
    /// only sets of more than one are looked into.
    fn distinct(&self, triangles: &[Triangle]) -> Vec<bool> {
        let mut keep = vec![true; triangles.len()];
        let key = |i: u32| {
            let t = &triangles[i as usize];
            let c = t.p.map(|v| v.to_array().map(f32::to_bits));
            let first = (0..3).min_by_key(|&r| c[r]).unwrap_or(0);
            let rot = [c[first], c[(first + 1) % 3], c[(first + 2) % 3]];
            (rot, t.material)
        };
        let mut set = Vec::new();
        for g in 0..self.len() {
            let r = self.range(g);
            if r.len() < 2 {
                continue;
            }
            set.clear();
            set.extend(self.members[r].iter().map(|&i| (key(i), i)));
            set.sort_unstable();
            for w in set.windows(2) {
                if w[0].0 == w[1].0 {
                    keep[w[1].1 as usize] = false;
                }
            }
        }
        keep
    }
}

/// The obvhs pipeline of `build_cwbvh_from_tris` (PLOC, reinsertion, CWBVH conversion), with
/// each set of identical boxes as one PLOC primitive whose leaf then becomes a balanced
/// subtree over the set, built without recursion. `pre_split` is not applied.
fn build_grouped(tris: &[BvhTriangle], groups: &Groups, params: BvhBuildParams) -> CwBvh {
    let boxes: Vec<Aabb> = (0..groups.len())
        .map(|g| tris[groups.members[groups.starts[g] as usize] as usize].aabb())
        .collect();
    let mut bvh2 = PlocBuilder::with_capacity(boxes.len()).build(
        params.ploc_search_distance,
        &boxes,
        (0..boxes.len() as u32).collect(),
        params.sort_precision,
        params.search_depth_threshold,
    );
    let ploc_nodes = bvh2.nodes.len();
    bvh2.nodes.reserve(2 * (tris.len() - boxes.len()));
    let mut work = Vec::new();
    for n in 0..ploc_nodes {
        let node = bvh2.nodes[n];
        if !node.is_leaf() {
            continue;
        }
        let r = groups.range(node.first_index as usize);
        let aabb = *node.aabb();
        if r.len() == 1 {
            bvh2.nodes[n] = Bvh2Node::new(aabb, 1, r.start as u32);
            continue;
        }
        work.push((n, r));
        while let Some((parent, r)) = work.pop() {
            let first = bvh2.nodes.len();
            bvh2.nodes[parent] = Bvh2Node::new(aabb, 0, first as u32);
            let mid = r.start + r.len() / 2;
            for (k, half) in [(0, r.start..mid), (1, mid..r.end)] {
                bvh2.nodes.push(Bvh2Node::new(aabb, 1, half.start as u32));
                if half.len() > 1 {
                    work.push((first + k, half));
                }
            }
        }
    }
    // Leaves index `primitive_indices`, which now maps set positions to triangles.
    bvh2.primitive_indices = groups.members.clone();
    bvh2.max_depth += (usize::BITS - groups.max_len.leading_zeros()) as usize + 1;
    bvh2.parents.clear();
    bvh2.primitives_to_nodes.clear();
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    bvh2_to_cwbvh(&bvh2, params.max_prims_per_leaf.clamp(1, 3), true, false)
}

/// Möller–Trumbore barycentrics of the ray's hit on `tri`, clamped to the triangle.
#[inline]
fn barycentrics(tri: &Triangle, ray: &Ray) -> [f32; 3] {
    let e1 = tri.p[1] - tri.p[0];
    let e2 = tri.p[2] - tri.p[0];
    let pv = ray.dir.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < f32::MIN_POSITIVE {
        return [1.0 / 3.0; 3];
    }
    let inv = 1.0 / det;
    let tv = ray.origin - tri.p[0];
    let u = (tv.dot(pv) * inv).clamp(0.0, 1.0);
    let qv = tv.cross(e1);
    let v = (ray.dir.dot(qv) * inv).clamp(0.0, 1.0);
    let s = u + v;
    let (u, v) = if s > 1.0 { (u / s, v / s) } else { (u, v) };
    [1.0 - u - v, u, v]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::Triangle;

    fn quad() -> Model {
        let p = [
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ];
        let uv = [
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        let t = |a: usize, b: usize, c: usize| Triangle {
            p: [p[a], p[b], p[c]],
            n: [Vec3::Z; 3],
            uv: [[uv[a], uv[b], uv[c]]; UV_SLOTS],
            t: Default::default(),
            material: 0,
        };
        Model {
            triangles: vec![t(0, 1, 2), t(0, 2, 3)],
            ..Model::default()
        }
    }

    #[test]
    fn hit_point_uv_and_normals() {
        let scene = Scene::new(quad());
        let ray = Ray::new(Vec3::new(0.5, -0.25, 3.0), -Vec3::Z);
        let hit = scene.intersect(&ray).expect("hit");
        assert!((hit.t - 3.0).abs() < 1e-5);
        // Negative zeros in the direction (a head-on camera ray) must hit too.
        let nz = Ray::new(Vec3::new(0.5, -0.25, 3.0), Vec3::new(-0.0, -0.0, -1.0));
        assert!(scene.intersect(&nz).is_some());
        let si = scene.interaction(&ray, &hit);
        assert!((si.p - Vec3::new(0.5, -0.25, 0.0)).length() < 1e-5);
        assert!((si.uv[0] - Vec2::new(0.75, 0.625)).length() < 1e-5);
        assert_eq!(si.ng, Vec3::Z);
        // From behind: normals flip to face the ray.
        let back = Ray::new(Vec3::new(0.5, -0.25, -3.0), Vec3::Z);
        let si = scene.interaction(&back, &scene.intersect(&back).unwrap());
        assert_eq!(si.ng, -Vec3::Z);
        assert_eq!(si.n, -Vec3::Z);
        // Miss and occlusion.
        assert!(
            scene
                .intersect(&Ray::new(Vec3::new(2.0, 0.0, 3.0), -Vec3::Z))
                .is_none()
        );
        let mut shadow = Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z);
        assert!(scene.occluded(&shadow));
        shadow.tmax = 2.5;
        assert!(!scene.occluded(&shadow));
    }

    #[test]
    fn spawned_rays_do_not_self_intersect() {
        let scene = Scene::new(quad());
        let ray = Ray::new(Vec3::new(0.3, 0.2, 1000.0), Vec3::new(0.0, 0.0, -1.0));
        let si = scene.interaction(&ray, &scene.intersect(&ray).unwrap());
        let up = Scene::spawn_ray(&si, Vec3::new(0.3, 0.1, 1.0).normalize());
        assert!(scene.intersect(&up).is_none());
        let through = Scene::spawn_ray(&si, Vec3::new(0.3, 0.1, -1.0).normalize());
        assert!(scene.intersect(&through).is_none());
    }
}

#[cfg(test)]
mod brute {
    use super::*;
    use crate::sampler::Sampler;

    #[test]
    fn bvh_agrees_with_brute_force() {
        let mut model = Model::default();
        // A flat floor (zero-thickness bounds) of many triangles plus a tilted one.
        for i in 0..20 {
            for j in 0..20 {
                let (x, z) = (i as f32 * 0.3 - 3.0, j as f32 * 0.3 - 3.0);
                let p = [
                    Vec3::new(x, 0.0, z),
                    Vec3::new(x + 0.3, 0.0, z),
                    Vec3::new(x, 0.0, z + 0.3),
                ];
                model.triangles.push(Triangle {
                    p,
                    n: [Vec3::Y; 3],
                    uv: [[Vec2::ZERO; 3]; UV_SLOTS],
                    t: Default::default(),
                    material: 0,
                });
            }
        }
        for k in 0..30 {
            let x = k as f32 * 0.2 - 3.0;
            let p = [
                Vec3::new(x, 0.5, -3.0),
                Vec3::new(x + 0.2, 2.5, -3.0),
                Vec3::new(x, 1.5, 3.0),
            ];
            model.triangles.push(Triangle {
                p,
                n: [Vec3::Y; 3],
                uv: [[Vec2::ZERO; 3]; UV_SLOTS],
                t: Default::default(),
                material: 0,
            });
        }
        let fast = Scene::new(model.clone());
        let mut portable = Scene::new(model.clone());
        portable.force_portable_traversal();
        for scene in [&fast, &portable] {
            agrees_with_brute_force(&model, scene);
        }
    }

    #[test]
    fn sets_of_one_bounding_box_agree_with_brute_force() {
        // 300 distinct triangles spanning one box (the grouped build), duplicates of some
        // (dropped), and a floor beside them (PLOC as usual).
        let mut model = Model::default();
        let tri = |p: [Vec3; 3]| Triangle {
            p,
            n: [Vec3::Y; 3],
            uv: [[Vec2::ZERO; 3]; UV_SLOTS],
            t: Default::default(),
            material: 0,
        };
        for i in 0..300 {
            let t = i as f32 / 300.0;
            let (a, b) = (Vec3::new(-2.0, 0.2, -2.0), Vec3::new(2.0, 1.8, 2.0));
            model
                .triangles
                .push(tri([a, b, Vec3::new(-2.0 + 4.0 * t, 0.2, 2.0)]));
        }
        for i in 0..100 {
            let t = model.triangles[i * 3];
            // The same corners, rotated.
            model.triangles.push(tri([t.p[1], t.p[2], t.p[0]]));
        }
        for i in 0..10 {
            let x = i as f32 * 0.5 - 3.0;
            model.triangles.push(tri([
                Vec3::new(x, 0.0, -3.0),
                Vec3::new(x + 0.5, 0.0, -3.0),
                Vec3::new(x, 0.0, 3.0),
            ]));
        }
        let scene = Scene::new(model.clone());
        assert_eq!(scene.duplicates_dropped, 100);
        assert_eq!(scene.model.triangles.len(), 310);
        let mut kept = model.clone();
        kept.triangles.truncate(300);
        kept.triangles.extend_from_slice(&model.triangles[400..]);
        let mut portable = Scene::new(model.clone());
        portable.force_portable_traversal();
        for scene in [&scene, &portable] {
            agrees_with_brute_force(&kept, scene);
        }
        // Every triangle is in the BVH once.
        let mut ids: Vec<u32> = scene.bvh.primitive_indices.clone();
        ids.sort_unstable();
        assert_eq!(ids, (0..310).collect::<Vec<u32>>());
    }

    fn agrees_with_brute_force(model: &Model, scene: &Scene) {
        let mut s = Sampler::new(1);
        let mut disagree = 0;
        let mut hits = 0;
        let mut occlusion_disagree = 0;
        for i in 0..2000 {
            s.start_pixel_sample(i, 0);
            let o = Vec3::new(
                s.get_1d() * 8.0 - 4.0,
                2.0 + s.get_1d(),
                s.get_1d() * 8.0 - 4.0,
            );
            let d = Vec3::new(s.get_1d() - 0.5, -s.get_1d(), s.get_1d() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let br = ray.to_bvh();
            let brute = model
                .triangles
                .iter()
                .map(|t| {
                    BvhTriangle {
                        v0: Vec3A::from(t.p[0]),
                        v1: Vec3A::from(t.p[1]),
                        v2: Vec3A::from(t.p[2]),
                    }
                    .intersect(&br)
                })
                .fold(f32::INFINITY, f32::min);
            let got = scene.intersect(&ray).map_or(f32::INFINITY, |h| h.t);
            if brute.is_finite() {
                hits += 1;
            }
            if (brute.is_finite() != got.is_finite())
                || (brute.is_finite() && (brute - got).abs() > 1e-4)
            {
                disagree += 1;
            }
            // Shadow rays to a point before or after the closest hit.
            let tmax = if i % 2 == 0 { brute * 0.9 } else { brute * 1.1 };
            let shadow = Ray { tmax, ..ray };
            if tmax.is_finite() && scene.occluded(&shadow) != (i % 2 == 1) {
                occlusion_disagree += 1;
            }
        }
        assert!(hits > 100);
        assert_eq!(disagree, 0, "of {hits} hits");
        assert_eq!(occlusion_disagree, 0, "of {hits} hits");
    }
}
