//! Groups, interior/exterior contours and face sets (thesis §4.1.3–4.1.4, THESIS-NOTES §1–2),
//! plus the per-face index that makes evaluation local (THESIS-NOTES §3).

use crate::field::{FieldParams, Segment};
use crate::geom::{Position, triangle_bound};
use crate::mesh::{Csr, Mesh, NO_FACE};
use rayon::prelude::*;

/// Per-vertex labels: `label` decides grouping, `style` the look of the label's regions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Labels {
    /// Label id of each vertex; neighbours with equal ids join one group.
    pub label: Vec<u32>,
    /// Style index of each vertex (equal for equal labels).
    pub style: Vec<u16>,
}

impl Labels {
    /// Labels with `style = label`.
    pub fn from_labels(label: Vec<u32>) -> Labels {
        let style = label
            .iter()
            .map(|&l| l.min(u16::MAX as u32) as u16)
            .collect();
        Labels { label, style }
    }
    /// Number of labelled vertices.
    pub fn len(&self) -> usize {
        self.label.len()
    }
    /// Whether no vertex is labelled.
    pub fn is_empty(&self) -> bool {
        self.label.is_empty()
    }
}

/// One region: the vertices of one label (its groups) and its two contours.
#[derive(Clone, Debug)]
pub struct Region {
    /// Label shared by the region's vertices.
    pub label: u32,
    /// Style of that label.
    pub style: u16,
    /// Range of the interior contour's primitive ids in [`Regions::region_primitives`].
    pub interior: std::ops::Range<u32>,
    /// Range of the exterior contour's primitive ids in [`Regions::region_primitives`].
    pub exterior: std::ops::Range<u32>,
}

/// A region's entry in one face: whether the face lies in the region's `ΩI` and `ΩE`.
#[derive(Copy, Clone, Debug)]
pub struct FaceRegion {
    /// Region index.
    pub region: u32,
    /// Face in `ΩI` (all three vertices in the region).
    pub in_interior: bool,
    /// Face in `ΩE` (at least one vertex in the region).
    pub in_exterior: bool,
}

/// All regions of a labelled mesh with their contour primitives and the per-face index.
///
/// Primitives are unique per mesh edge or vertex: the edge between two labels is one
/// primitive, used by one region's interior contour and the other's exterior contour. Each
/// face lists the regions whose support covers it and the union of the primitives whose
/// windows reach it; each union element names the sums it feeds (entry × interior/exterior),
/// so evaluation computes every primitive once per point.
#[derive(Clone, Debug)]
pub struct Regions<P> {
    group: Vec<u32>,
    members: Csr,
    regions: Vec<Region>,
    primitives: Vec<Segment<P>>,
    region_prims: Vec<u32>,
    face_offsets: Vec<u32>,
    face_regions: Vec<FaceRegion>,
    union_offsets: Vec<u32>,
    union: Vec<FaceItem>,
    /// Time spent building contours and the face index.
    build_time: (std::time::Duration, std::time::Duration),
}

/// One primitive reaching a face and the (up to) two sums it feeds there: codes `2·e + k`
/// (entry `e`, interior `k = 0` or exterior `k = 1`); the spare code `2·entries` stands for
/// "none". A primitive feeding more sums appears again with the next two. No code exceeds
/// `2·entries`: the evaluator indexes its sums by them unchecked.
#[derive(Copy, Clone, Debug)]
struct FaceItem {
    prim: u32,
    codes: [u16; 2],
}

/// The primitives reaching one face with the sums each feeds (see [`Regions::face_primitives`]).
/// A concrete type, always inlined: the evaluation loop must not call out per primitive.
pub struct FacePrimitives<'a, P> {
    primitives: &'a [Segment<P>],
    items: std::slice::Iter<'a, FaceItem>,
}

impl<'a, P> Iterator for FacePrimitives<'a, P> {
    type Item = (&'a Segment<P>, [u16; 2]);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        let it = self.items.next()?;
        Some((&self.primitives[it.prim as usize], it.codes))
    }
}

/// Primitive key: an edge `(a, b)` with `a < b`, or a vertex as `(v, v)`.
type PrimKey = (u32, u32);

impl<P: Position> Regions<P> {
    /// Builds regions, every contour and the per-face index.
    ///
    /// `extra_rings`: how many rings of faces beyond `ΩE` a region may still contribute to
    /// (needed when the offset plus the blend radius reach past the exterior contour).
    pub fn new(mesh: &Mesh<P>, labels: &Labels, params: &FieldParams, extra_rings: u32) -> Self {
        let t0 = std::time::Instant::now();
        let n = mesh.num_vertices();
        assert_eq!(labels.len(), n, "one label per vertex");
        // The field's unit is a label: the union of its groups (thesis §4.1.3). On a union the
        // contour and face-set definitions hold unchanged, and two neighbouring labels then see
        // one shared contour, so their fields are exact complements even across thin strips
        // where two groups of one label come within an edge of each other.
        let group = regions_by_label(&labels.label);
        let n_groups = group.iter().map(|&g| g + 1).max().unwrap_or(0) as usize;
        let members = Csr::from_pairs(
            n_groups,
            &group
                .iter()
                .enumerate()
                .map(|(v, &g)| (g, v as u32))
                .collect::<Vec<_>>(),
        );

        // Per vertex, the distinct regions of its neighbours, sorted: every contour rule below
        // is a question about these short lists.
        let mut near_offsets = Vec::with_capacity(n + 1);
        let mut near_items: Vec<u32> = Vec::with_capacity(3 * n);
        near_offsets.push(0u32);
        for v in 0..n as u32 {
            let start = near_items.len();
            near_items.extend(mesh.neighbors(v).iter().map(|&u| group[u as usize]));
            let list = &mut near_items[start..];
            list.sort_unstable();
            let mut kept = 0;
            for i in 0..list.len() {
                if i == 0 || list[i] != list[kept - 1] {
                    list[kept] = list[i];
                    kept += 1;
                }
            }
            near_items.truncate(start + kept);
            near_offsets.push(near_items.len() as u32);
        }
        let near = |v: u32| {
            &near_items[near_offsets[v as usize] as usize..near_offsets[v as usize + 1] as usize]
        };
        // D membership: a vertex is in D of its own region iff a neighbour is in another.
        let in_d: Vec<bool> = (0..n as u32)
            .map(|v| near(v).iter().any(|&g| g != group[v as usize]))
            .collect();

        // Contour edges (§4.1.4, taken literally). Interior of g: both ends in D of g.
        // Exterior of g: both ends in C_g, i.e. both outside g and both adjacent to g.
        let mut uses: Vec<(u32, u8, PrimKey)> = Vec::new(); // (region, 0 = interior / 1 = exterior, primitive)
        let mut touched: Vec<(u32, u8, u32)> = Vec::new(); // (region, kind, vertex) touched by an edge
        for (a, b) in mesh.edges() {
            let (ga, gb) = (group[a as usize], group[b as usize]);
            if ga == gb && in_d[a as usize] && in_d[b as usize] {
                uses.push((ga, 0, (a, b)));
                touched.extend([(ga, 0, a), (ga, 0, b)]);
            }
            // Regions beside both ends, in ascending order (a merge of two sorted lists).
            let (na, nb) = (near(a), near(b));
            let (mut i, mut j) = (0, 0);
            while i < na.len() && j < nb.len() {
                let (x, y) = (na[i], nb[j]);
                i += (x <= y) as usize;
                j += (y <= x) as usize;
                if x == y && x != ga && x != gb {
                    uses.push((x, 1, (a, b)));
                    touched.extend([(x, 1, a), (x, 1, b)]);
                }
            }
        }
        // Point primitives: D (resp. C) vertices that no contour edge of the region touches.
        // Per vertex, the (region, kind) codes of the edges touching it: a few each.
        let touched = Csr::from_pairs(
            n,
            &touched
                .iter()
                .map(|&(g, kind, v)| (v, g << 1 | kind as u32))
                .collect::<Vec<_>>(),
        );
        let untouched =
            |g: u32, kind: u8, v: u32| !touched.get(v as usize).contains(&(g << 1 | kind as u32));
        let mut points: Vec<(u32, u8, PrimKey)> = Vec::new();
        for v in 0..n as u32 {
            let gv = group[v as usize];
            if in_d[v as usize] && untouched(gv, 0, v) {
                points.push((gv, 0, (v, v)));
            }
            for &g in near(v) {
                if g != gv && untouched(g, 1, v) {
                    points.push((g, 1, (v, v)));
                }
            }
        }
        // Both loops emit in primitive-key order (edges come sorted), so the uses sorted by
        // (region, kind, key) are a stable bucketing by (region, kind) and, per bucket, a
        // merge of the two runs; the unique keys are a merge too. No global sorts.
        let n_codes = 2 * n_groups;
        let bucket = |list: &[(u32, u8, PrimKey)]| {
            Csr::from_pairs(
                n_codes,
                &list
                    .iter()
                    .enumerate()
                    .map(|(i, u)| (u.0 << 1 | u.1 as u32, i as u32))
                    .collect::<Vec<_>>(),
            )
        };
        let (edge_buckets, point_buckets) = (bucket(&uses), bucket(&points));
        let mut sorted = Vec::with_capacity(uses.len() + points.len());
        for c in 0..n_codes {
            merge_by_key(
                edge_buckets.get(c).iter().map(|&i| uses[i as usize]),
                point_buckets.get(c).iter().map(|&i| points[i as usize]),
                |u| u.2,
                &mut sorted,
            );
        }
        let mut keys: Vec<PrimKey> = Vec::with_capacity(uses.len() + points.len());
        merge_by_key(
            uses.iter().map(|u| u.2),
            points.iter().map(|u| u.2),
            |k| k,
            &mut keys,
        );
        keys.dedup();
        let uses = sorted;

        // Unique primitives, each with a window from the local edge length (the thesis's `a`).
        let longest = window_lengths(mesh);
        let local = |v: u32| longest[v as usize];
        let kappa = params.window;
        let primitives: Vec<Segment<P>> = keys
            .iter()
            .map(|&(a, b)| {
                let r = kappa * local(a).max(local(b));
                Segment::new(mesh.position(a), mesh.position(b), r)
            })
            .collect();
        // Keys are sorted by first vertex: each vertex's keys form a short run (its contour
        // edges to higher vertices and its point), searched linearly.
        let mut first_key = vec![0u32; n + 1];
        for &(a, _) in &keys {
            first_key[a as usize + 1] += 1;
        }
        for v in 0..n {
            first_key[v + 1] += first_key[v];
        }
        let id_of = |k: PrimKey| {
            let run = first_key[k.0 as usize]..first_key[k.0 as usize + 1];
            let at = keys[run.start as usize..run.end as usize]
                .iter()
                .position(|&key| key == k)
                .expect("every use names a primitive");
            run.start + at as u32
        };

        let mut region_prims = Vec::with_capacity(uses.len());
        let mut regions = Vec::with_capacity(n_groups);
        let mut k = 0;
        for g in 0..n_groups as u32 {
            let first = members.get(g as usize)[0];
            let start = region_prims.len() as u32;
            while k < uses.len() && uses[k].0 == g && uses[k].1 == 0 {
                region_prims.push(id_of(uses[k].2));
                k += 1;
            }
            let mid = region_prims.len() as u32;
            while k < uses.len() && uses[k].0 == g {
                region_prims.push(id_of(uses[k].2));
                k += 1;
            }
            regions.push(Region {
                label: labels.label[first as usize],
                style: labels.style[first as usize],
                interior: start..mid,
                exterior: mid..region_prims.len() as u32,
            });
        }
        // Who uses each primitive: codes region << 1 | kind.
        let users = Csr::from_pairs(
            primitives.len(),
            &uses
                .iter()
                .map(|&(g, kind, key)| (id_of(key), g << 1 | kind as u32))
                .collect::<Vec<_>>(),
        );

        let mut this = Regions {
            group,
            members,
            regions,
            primitives,
            region_prims,
            face_offsets: Vec::new(),
            face_regions: Vec::new(),
            union_offsets: Vec::new(),
            union: Vec::new(),
            build_time: Default::default(),
        };
        let t1 = std::time::Instant::now();
        let seeds: Vec<u32> = keys.iter().map(|k| k.0).collect();
        this.build_face_index(mesh, &seeds, &users, extra_rings);
        this.build_time = (t1 - t0, t1.elapsed());
        this
    }

    /// Face entries from the region supports; then, per primitive (in parallel), the faces its
    /// window reaches and which of their entries it feeds; then per-face unions.
    fn build_face_index(&mut self, mesh: &Mesh<P>, seeds: &[u32], users: &Csr, extra_rings: u32) {
        let nf = mesh.num_faces();
        // Entries: every region whose support covers the face, in region order. Without
        // extra rings the support is `ΩE`, so a face's entries are its corners' regions.
        let mut face_regions = Vec::with_capacity(2 * nf);
        let mut face_offsets = Vec::with_capacity(nf + 1);
        face_offsets.push(0u32);
        let push_entry = |face_regions: &mut Vec<FaceRegion>, f: usize, r: u32| {
            let inside = mesh.faces()[f]
                .iter()
                .filter(|&&v| self.group[v as usize] == r)
                .count();
            face_regions.push(FaceRegion {
                region: r,
                in_interior: inside == 3,
                in_exterior: inside > 0,
            });
        };
        if extra_rings == 0 {
            for (f, corners) in mesh.faces().iter().enumerate() {
                let mut rs = corners.map(|v| self.group[v as usize]);
                rs.sort_unstable();
                for (i, &r) in rs.iter().enumerate() {
                    if i == 0 || rs[i - 1] != r {
                        push_entry(&mut face_regions, f, r);
                    }
                }
                face_offsets.push(face_regions.len() as u32);
            }
        } else {
            let supports: Vec<Vec<u32>> = (0..self.regions.len() as u32)
                .into_par_iter()
                .map(|r| self.support_faces(mesh, r, extra_rings))
                .collect();
            let mut pairs = Vec::with_capacity(supports.iter().map(Vec::len).sum());
            for (r, faces) in supports.iter().enumerate() {
                pairs.extend(faces.iter().map(|&f| (f, r as u32)));
            }
            let entries = Csr::from_pairs(nf, &pairs);
            for f in 0..nf {
                for &r in entries.get(f) {
                    push_entry(&mut face_regions, f, r);
                }
                face_offsets.push(face_regions.len() as u32);
            }
        }
        self.face_offsets = face_offsets;
        self.face_regions = face_regions;

        // Face bounds, once: centroid and bounding radius.
        let bounds: Vec<(P, f32)> = (0..nf as u32)
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                triangle_bound(a, b, c)
            })
            .collect();
        // Slot `nf` stands for NO_FACE: a NaN radius fails every reach test.
        let mut bounds = bounds;
        if let Some(&(centroid, _)) = bounds.first() {
            bounds.push((centroid, f32::NAN));
        }
        // Per run of primitives (in parallel, runs in order): for every face a primitive's
        // window reaches, the face and the item(s) naming the sums it feeds there.
        const RUN: usize = 64;
        let np = self.primitives.len();
        let this = &*self;
        let hits: Vec<Vec<(u32, FaceItem)>> = (0..np.div_ceil(RUN))
            .into_par_iter()
            // One `seen` per worker, not per run: marks are primitive ids, unique across runs.
            .map_init(
                || (vec![u32::MAX; nf + 1], vec![0u32; nf + 3]),
                |(seen, stack), run| {
                    let mut out = Vec::with_capacity(RUN * 48);
                    let first = run * RUN;
                    let prims = this.primitives.iter().zip(seeds).enumerate();
                    for (p, (seg, &seed_vertex)) in prims.skip(first).take(RUN) {
                        let (c, radius) = (seg.centre(), seg.window_radius());
                        let Some(&seed) = mesh.vertex_faces(seed_vertex).first() else {
                            continue;
                        };
                        let codes = users.get(p);
                        // Flood faces from one beside the primitive while they touch its window.
                        stack[0] = seed;
                        let mut top = 1;
                        seen[seed as usize] = p as u32;
                        while top > 0 {
                            top -= 1;
                            let f = stack[top];
                            let entries = this.face_regions(f);
                            let spare = 2 * entries.len() as u16;
                            let mut pending = None;
                            for &code in codes {
                                let (r, kind) = (code >> 1, code & 1);
                                let Some(e) = entries.iter().position(|fr| fr.region == r) else {
                                    continue;
                                };
                                let code = (e as u32 * 2 + kind) as u16;
                                match pending.take() {
                                    None => pending = Some(code),
                                    Some(first) => out.push((
                                        f,
                                        FaceItem {
                                            prim: p as u32,
                                            codes: [first, code],
                                        },
                                    )),
                                }
                            }
                            if let Some(first) = pending {
                                out.push((
                                    f,
                                    FaceItem {
                                        prim: p as u32,
                                        codes: [first, spare],
                                    },
                                ));
                            }
                            // Without branches: whether a neighbour is new and near is a coin
                            // toss the predictor loses. Each face is stacked at most once, so
                            // the stack (nf + 3 slots) never overflows.
                            for g in mesh.face_neighbors(f) {
                                let slot = (g as usize).min(nf);
                                let fresh = seen[slot] != p as u32;
                                seen[slot] = p as u32;
                                let (centroid, rad) = bounds[slot];
                                let reach = radius + rad;
                                let near = (centroid - c).length_squared() < reach * reach;
                                stack[top] = g;
                                top += (fresh & near) as usize;
                            }
                        }
                    }
                    out
                },
            )
            .collect();

        // Transpose to faces: counting sort by face, stable, so each face's items are in
        // primitive order. Each worker owns a range of faces and scans every list for them:
        // reading twice is cheaper than writing the scattered items on one thread.
        let parts = rayon::current_num_threads().clamp(1, 8);
        let ranges: Vec<std::ops::Range<usize>> = (0..parts)
            .map(|k| k * nf / parts..(k + 1) * nf / parts)
            .collect();
        let mut offsets = vec![0u32; nf + 1];
        {
            let mut slices = Vec::with_capacity(parts);
            let mut rest = &mut offsets[1..];
            for r in &ranges {
                let (head, tail) = rest.split_at_mut(r.len());
                slices.push((r.start, head));
                rest = tail;
            }
            slices.into_par_iter().for_each(|(start, counts)| {
                for list in &hits {
                    for &(f, _) in list {
                        if let Some(c) = counts.get_mut((f as usize).wrapping_sub(start)) {
                            *c += 1;
                        }
                    }
                }
            });
        }
        for i in 0..nf {
            offsets[i + 1] += offsets[i];
        }
        let mut union = vec![
            FaceItem {
                prim: 0,
                codes: [0, 0]
            };
            offsets[nf] as usize
        ];
        {
            let mut slices = Vec::with_capacity(parts);
            let mut rest = &mut union[..];
            for r in &ranges {
                let len = (offsets[r.end] - offsets[r.start]) as usize;
                let (head, tail) = rest.split_at_mut(len);
                slices.push((r.clone(), head));
                rest = tail;
            }
            let offsets = &offsets;
            slices.into_par_iter().for_each(|(range, items)| {
                let base = offsets[range.start];
                let mut fill: Vec<u32> = offsets[range.clone()].iter().map(|&o| o - base).collect();
                for list in &hits {
                    for &(f, item) in list {
                        if let Some(at) = fill.get_mut((f as usize).wrapping_sub(range.start)) {
                            items[*at as usize] = item;
                            *at += 1;
                        }
                    }
                }
            });
        }
        self.union_offsets = offsets;
        self.union = union;
    }

    /// Faces with a vertex in region `r` (`ΩE`), grown by `extra_rings`; sorted.
    fn support_faces(&self, mesh: &Mesh<P>, r: u32, extra_rings: u32) -> Vec<u32> {
        let mut faces: Vec<u32> = self
            .members
            .get(r as usize)
            .iter()
            .flat_map(|&v| mesh.vertex_faces(v).iter().copied())
            .collect();
        faces.sort_unstable();
        faces.dedup();
        for _ in 0..extra_rings {
            let mut grown: Vec<u32> = faces
                .iter()
                .flat_map(|&f| mesh.faces()[f as usize])
                .flat_map(|v| mesh.vertex_faces(v).iter().copied())
                .collect();
            grown.sort_unstable();
            grown.dedup();
            faces = grown;
        }
        faces
    }

    /// Region index of vertex `v`.
    pub fn group_of(&self, v: u32) -> u32 {
        self.group[v as usize]
    }
    /// All regions (one per label).
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }
    /// Vertices of region `r`.
    pub fn members(&self, r: u32) -> &[u32] {
        self.members.get(r as usize)
    }
    /// All unique contour primitives.
    pub fn primitives(&self) -> &[Segment<P>] {
        &self.primitives
    }
    /// Primitive ids referenced by [`Region::interior`] and [`Region::exterior`].
    pub fn region_primitives(&self) -> &[u32] {
        &self.region_prims
    }
    /// The interior and exterior primitives of region `r`.
    pub fn contours(
        &self,
        r: u32,
    ) -> (
        impl Iterator<Item = &Segment<P>>,
        impl Iterator<Item = &Segment<P>>,
    ) {
        let region = &self.regions[r as usize];
        let ids = |range: std::ops::Range<u32>| {
            self.region_prims[range.start as usize..range.end as usize]
                .iter()
                .map(|&i| &self.primitives[i as usize])
        };
        (ids(region.interior.clone()), ids(region.exterior.clone()))
    }
    /// Regions that may contribute inside face `f`.
    #[inline]
    pub fn face_regions(&self, f: u32) -> &[FaceRegion] {
        let (a, b) = (
            self.face_offsets[f as usize] as usize,
            self.face_offsets[f as usize + 1] as usize,
        );
        &self.face_regions[a..b]
    }
    /// The primitives whose windows reach face `f`, each with the two sums it feeds: code
    /// `2·e + k` is entry `e` of [`Regions::face_regions`], interior (`k = 0`) or exterior;
    /// code `2·entries` feeds nothing (a spare slot).
    #[inline]
    pub fn face_primitives(&self, f: u32) -> FacePrimitives<'_, P> {
        let (a, b) = (
            self.union_offsets[f as usize] as usize,
            self.union_offsets[f as usize + 1] as usize,
        );
        FacePrimitives {
            primitives: &self.primitives,
            items: self.union[a..b].iter(),
        }
    }
    /// Time spent building the contours, and the face index.
    pub fn build_time(&self) -> (std::time::Duration, std::time::Duration) {
        self.build_time
    }
    /// Number of per-face entries, and of primitive evaluations per point summed over faces
    /// (for statistics).
    pub fn index_size(&self) -> (usize, usize) {
        (self.face_regions.len(), self.union.len())
    }
}

/// Appends the merge of two runs sorted by `key` (ties: `a` first) to `out`.
fn merge_by_key<T: Copy, K: Ord>(
    a: impl Iterator<Item = T>,
    b: impl Iterator<Item = T>,
    key: impl Fn(T) -> K,
    out: &mut Vec<T>,
) {
    let (mut a, mut b) = (a.peekable(), b.peekable());
    loop {
        let next = match (a.peek(), b.peek()) {
            (Some(&x), Some(&y)) => {
                if key(y) < key(x) {
                    b.next()
                } else {
                    a.next()
                }
            }
            (Some(_), None) => a.next(),
            (None, Some(_)) => b.next(),
            (None, None) => return,
        };
        out.extend(next);
    }
}

/// Faces whose shape quality `4√3·area / Σ edge²` (1 for an equilateral triangle) is below
/// this are slivers: they do not set window sizes.
const SLIVER_QUALITY: f32 = 0.1;

/// The local edge length each vertex's windows scale with: the longest edge at the vertex
/// among edges with at least one well-shaped face (all its edges if it has none).
///
/// Slivers are what a Delaunay mesh puts along its convex hull, beyond the margin: their
/// edges can be many times the spacing, and windows sized by them reached across much of
/// the texture (about half of all primitive evaluations, for nothing: at such distances the
/// terms are ~10⁻⁶ of the near ones). Inside the domain a well-shaped face borders every
/// edge, so windows there are exactly as before.
fn window_lengths<P: Position>(mesh: &Mesh<P>) -> Vec<f32> {
    let n = mesh.num_vertices();
    let nf = mesh.num_faces();
    let sliver: Vec<bool> = (0..nf as u32)
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            let (u, v) = (a - c, b - c);
            let (uu, vv, uv) = (u.length_squared(), v.length_squared(), u.dot(v));
            // (2·area)² by Lagrange's identity: works in any dimension.
            let area2x2 = (uu * vv - uv * uv).max(0.0);
            let sum = uu + vv + (a - b).length_squared();
            2.0 * 3f32.sqrt() * area2x2.sqrt() < SLIVER_QUALITY * sum
        })
        .collect();
    let mut good = vec![0.0f32; n];
    let mut any = vec![0.0f32; n];
    for f in 0..nf as u32 {
        let vs = mesh.faces()[f as usize];
        let across = mesh.face_neighbors(f);
        for k in 0..3 {
            let (a, b) = (vs[k], vs[(k + 1) % 3]);
            let l = (mesh.position(a) - mesh.position(b)).length();
            let (a, b) = (a as usize, b as usize);
            any[a] = any[a].max(l);
            any[b] = any[b].max(l);
            let other_sliver = across[k] == NO_FACE || sliver[across[k] as usize];
            if !(sliver[f as usize] && other_sliver) {
                good[a] = good[a].max(l);
                good[b] = good[b].max(l);
            }
        }
    }
    // Isolated vertices keep 0, as `longest_edge_at` gives.
    (0..n)
        .map(|v| if good[v] > 0.0 { good[v] } else { any[v] })
        .collect()
}

/// Region index of every vertex: labels numbered densely in order of first appearance.
pub fn regions_by_label(label: &[u32]) -> Vec<u32> {
    let mut index = std::collections::HashMap::new();
    label
        .iter()
        .map(|&l| {
            let next = index.len() as u32;
            *index.entry(l).or_insert(next)
        })
        .collect()
}
