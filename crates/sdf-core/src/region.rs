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
    /// Label shared by the group's vertices.
    pub label: u32,
    /// Style of that label.
    pub style: u16,
    /// Range of the interior contour in [`Regions::segments`].
    pub interior: std::ops::Range<u32>,
    /// Range of the exterior contour in [`Regions::segments`].
    pub exterior: std::ops::Range<u32>,
}

/// A region's entry in one face: whether the face lies in `ΩI`/`ΩE` and which of the region's
/// primitives have windows reaching the face.
#[derive(Copy, Clone, Debug)]
pub struct FaceRegion {
    /// Region index.
    pub region: u32,
    /// Face in `ΩI` (all three vertices in the group).
    pub in_interior: bool,
    /// Face in `ΩE` (at least one vertex in the group).
    pub in_exterior: bool,
    seg_start: u32,
    n_interior: u32,
    n_exterior: u32,
}

/// All regions of a labelled mesh with their contour primitives and the per-face index.
#[derive(Clone, Debug)]
pub struct Regions<P> {
    group: Vec<u32>,
    members: Csr,
    regions: Vec<Region>,
    segments: Vec<Segment<P>>,
    face_offsets: Vec<u32>,
    face_regions: Vec<FaceRegion>,
    seg_ids: Vec<u32>,
    /// Time spent building contours and the face index.
    build_time: (std::time::Duration, std::time::Duration),
}

impl<P: Position> Regions<P> {
    /// Groups the labelled mesh, builds every contour and indexes the region supports.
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

        // D membership: a vertex is in D of its own group iff a neighbour has another group.
        let in_d: Vec<bool> = (0..n as u32)
            .map(|v| {
                mesh.neighbors(v)
                    .iter()
                    .any(|&u| group[u as usize] != group[v as usize])
            })
            .collect();

        // Contour edges (§4.1.4, taken literally). Interior of g: both ends in D of g.
        // Exterior of g: both ends in C_g, i.e. both outside g and both adjacent to g.
        let mut int_edges: Vec<(u32, u32, u32)> = Vec::new();
        let mut ext_edges: Vec<(u32, u32, u32)> = Vec::new();
        let mut around: Vec<u32> = Vec::new();
        for (a, b) in mesh.edges() {
            let (ga, gb) = (group[a as usize], group[b as usize]);
            if ga == gb && in_d[a as usize] && in_d[b as usize] {
                int_edges.push((ga, a, b));
            }
            around.clear();
            around.extend(
                mesh.neighbors(a)
                    .iter()
                    .map(|&u| group[u as usize])
                    .filter(|&g| g != ga && g != gb),
            );
            around.sort_unstable();
            around.dedup();
            for &g in &around {
                if mesh.neighbors(b).iter().any(|&u| group[u as usize] == g) {
                    ext_edges.push((g, a, b));
                }
            }
        }
        int_edges.sort_unstable();
        ext_edges.sort_unstable();

        // Point primitives: D (resp. C) vertices that no contour edge of the group touches.
        let mut touched_int = vec![false; n];
        for &(_, a, b) in &int_edges {
            touched_int[a as usize] = true;
            touched_int[b as usize] = true;
        }
        let mut int_points: Vec<(u32, u32)> = (0..n as u32)
            .filter(|&v| in_d[v as usize] && !touched_int[v as usize])
            .map(|v| (group[v as usize], v))
            .collect();
        int_points.sort_unstable();
        // Exterior point primitives of g: vertices of C_g no exterior edge of g touches.
        let mut ext_members: Vec<(u32, u32)> = Vec::new(); // (g, c) for c in C_g
        for v in 0..n as u32 {
            let gv = group[v as usize];
            for &u in mesh.neighbors(v) {
                let gu = group[u as usize];
                if gu != gv {
                    ext_members.push((gu, v));
                }
            }
        }
        ext_members.sort_unstable();
        ext_members.dedup();
        let mut ext_touch: Vec<(u32, u32)> = ext_edges
            .iter()
            .flat_map(|&(g, a, b)| [(g, a), (g, b)])
            .collect();
        ext_touch.sort_unstable();
        ext_touch.dedup();
        let ext_points: Vec<(u32, u32)> = ext_members
            .iter()
            .copied()
            .filter(|m| ext_touch.binary_search(m).is_err())
            .collect();

        // Segments, region by region: interior edges, interior points, exterior edges, points.
        let local = |v: u32| mesh.longest_edge_at(v);
        let kappa = params.window;
        let mut segments = Vec::with_capacity(int_edges.len() + ext_edges.len() + n / 4);
        // A mesh vertex on each primitive, from which its window is flooded over faces.
        let mut seg_vertex = Vec::with_capacity(segments.capacity());
        let mut regions = Vec::with_capacity(n_groups);
        let (mut ie, mut ip, mut ee, mut ep) = (0usize, 0usize, 0usize, 0usize);
        for g in 0..n_groups as u32 {
            let first = members.get(g as usize)[0];
            let start = segments.len() as u32;
            while ie < int_edges.len() && int_edges[ie].0 == g {
                let (_, a, b) = int_edges[ie];
                let r = kappa * local(a).max(local(b));
                segments.push(Segment::new(mesh.position(a), mesh.position(b), r));
                seg_vertex.push(a);
                ie += 1;
            }
            while ip < int_points.len() && int_points[ip].0 == g {
                let v = int_points[ip].1;
                segments.push(Segment::point(mesh.position(v), kappa * local(v)));
                seg_vertex.push(v);
                ip += 1;
            }
            let mid = segments.len() as u32;
            while ee < ext_edges.len() && ext_edges[ee].0 == g {
                let (_, a, b) = ext_edges[ee];
                let r = kappa * local(a).max(local(b));
                segments.push(Segment::new(mesh.position(a), mesh.position(b), r));
                seg_vertex.push(a);
                ee += 1;
            }
            while ep < ext_points.len() && ext_points[ep].0 == g {
                let v = ext_points[ep].1;
                segments.push(Segment::point(mesh.position(v), kappa * local(v)));
                seg_vertex.push(v);
                ep += 1;
            }
            regions.push(Region {
                label: labels.label[first as usize],
                style: labels.style[first as usize],
                interior: start..mid,
                exterior: mid..segments.len() as u32,
            });
        }

        let mut this = Regions {
            group,
            members,
            regions,
            segments,
            face_offsets: Vec::new(),
            face_regions: Vec::new(),
            seg_ids: Vec::new(),
            build_time: Default::default(),
        };
        let t1 = std::time::Instant::now();
        this.build_face_index(mesh, &seg_vertex, extra_rings);
        this.build_time = (t1 - t0, t1.elapsed());
        this
    }

    /// For each region (in parallel): its support faces, and for each support face the
    /// primitives whose windows reach it. Then transpose into per-face lists.
    fn build_face_index(&mut self, mesh: &Mesh<P>, seg_vertex: &[u32], extra_rings: u32) {
        struct Local {
            faces: Vec<(u32, bool, bool)>,
            /// (support face index, kind 0 = interior / 1 = exterior, segment)
            hits: Vec<(u32, u8, u32)>,
        }
        let nf = mesh.num_faces();
        // Face bounds, once: centroid and bounding radius.
        let bounds: Vec<(P, f32)> = (0..nf as u32)
            .into_par_iter()
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                triangle_bound(a, b, c)
            })
            .collect();
        // Per-thread scratch: `seen[f] == stamp` marks faces visited by the current flood,
        // `slot[f]` the support index of face f for the current region (valid if `mark[f]`
        // equals the region's stamp).
        struct Scratch {
            seen: Vec<u32>,
            mark: Vec<u32>,
            slot: Vec<u32>,
            stamp: u32,
            stack: Vec<u32>,
        }
        let per_region: Vec<Local> = (0..self.regions.len() as u32)
            .into_par_iter()
            .map_init(
                || Scratch {
                    seen: vec![0; nf],
                    mark: vec![0; nf],
                    slot: vec![0; nf],
                    stamp: 0,
                    stack: Vec::new(),
                },
                |sc, r| {
                    let support = self.support_faces(mesh, r, extra_rings);
                    sc.stamp += 1;
                    let region_stamp = sc.stamp;
                    let faces: Vec<(u32, bool, bool)> = support
                        .iter()
                        .enumerate()
                        .map(|(i, &f)| {
                            sc.mark[f as usize] = region_stamp;
                            sc.slot[f as usize] = i as u32;
                            let inside = mesh.faces()[f as usize]
                                .iter()
                                .filter(|&&v| self.group[v as usize] == r)
                                .count();
                            (f, inside == 3, inside > 0)
                        })
                        .collect();
                    let region = &self.regions[r as usize];
                    let mut hits = Vec::new();
                    for (kind, range) in [
                        (0u8, region.interior.clone()),
                        (1u8, region.exterior.clone()),
                    ] {
                        for s in range {
                            let seg = &self.segments[s as usize];
                            let (c, radius) = (seg.centre(), seg.window_radius());
                            let Some(&seed) = mesh.vertex_faces(seg_vertex[s as usize]).first()
                            else {
                                continue;
                            };
                            // Flood faces from one beside the primitive while they touch its
                            // window; record those in the region's support.
                            sc.stamp += 1;
                            let flood = sc.stamp;
                            sc.stack.clear();
                            sc.stack.push(seed);
                            sc.seen[seed as usize] = flood;
                            while let Some(f) = sc.stack.pop() {
                                if sc.mark[f as usize] == region_stamp {
                                    hits.push((sc.slot[f as usize], kind, s));
                                }
                                for g in mesh.face_neighbors(f) {
                                    if g == NO_FACE || sc.seen[g as usize] == flood {
                                        continue;
                                    }
                                    sc.seen[g as usize] = flood;
                                    let (centroid, rad) = bounds[g as usize];
                                    let reach = radius + rad;
                                    if (centroid - c).length_squared() < reach * reach {
                                        sc.stack.push(g);
                                    }
                                }
                            }
                        }
                    }
                    // Stable counting sort by support slot: within a slot, interior
                    // primitives stay ahead of exterior ones.
                    let mut start = vec![0u32; support.len() + 1];
                    for &(slot, _, _) in &hits {
                        start[slot as usize + 1] += 1;
                    }
                    for i in 0..support.len() {
                        start[i + 1] += start[i];
                    }
                    let mut sorted = vec![(0u32, 0u8, 0u32); hits.len()];
                    for &h in &hits {
                        let at = &mut start[h.0 as usize];
                        sorted[*at as usize] = h;
                        *at += 1;
                    }
                    Local {
                        faces,
                        hits: sorted,
                    }
                },
            )
            .collect();

        let mut counts = vec![0u32; nf + 1];
        for local in &per_region {
            for &(f, _, _) in &local.faces {
                counts[f as usize + 1] += 1;
            }
        }
        for i in 0..nf {
            counts[i + 1] += counts[i];
        }
        let total = counts[nf] as usize;
        let mut fill = counts.clone();
        let mut face_regions = vec![
            FaceRegion {
                region: 0,
                in_interior: false,
                in_exterior: false,
                seg_start: 0,
                n_interior: 0,
                n_exterior: 0,
            };
            total
        ];
        let mut seg_ids = Vec::with_capacity(per_region.iter().map(|l| l.hits.len()).sum());
        for (r, local) in per_region.iter().enumerate() {
            let mut h = 0;
            for (i, &(f, in_i, in_e)) in local.faces.iter().enumerate() {
                let seg_start = seg_ids.len() as u32;
                let (mut ni, mut ne) = (0, 0);
                while h < local.hits.len() && local.hits[h].0 == i as u32 {
                    let (_, kind, s) = local.hits[h];
                    seg_ids.push(s);
                    if kind == 0 {
                        ni += 1
                    } else {
                        ne += 1
                    }
                    h += 1;
                }
                let slot = fill[f as usize] as usize;
                fill[f as usize] += 1;
                face_regions[slot] = FaceRegion {
                    region: r as u32,
                    in_interior: in_i,
                    in_exterior: in_e,
                    seg_start,
                    n_interior: ni,
                    n_exterior: ne,
                };
            }
        }
        self.face_offsets = counts;
        self.face_regions = face_regions;
        self.seg_ids = seg_ids;
    }

    /// Faces with a vertex in region `r`'s group (`ΩE`), grown by `extra_rings`; sorted.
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

    /// Region index of every vertex.
    pub fn group_of(&self, v: u32) -> u32 {
        self.group[v as usize]
    }
    /// All regions (one per group).
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }
    /// Vertices of region `r`'s group.
    pub fn members(&self, r: u32) -> &[u32] {
        self.members.get(r as usize)
    }
    /// All contour primitives.
    pub fn segments(&self) -> &[Segment<P>] {
        &self.segments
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
    /// The interior and exterior primitives of entry `fr` that reach its face.
    #[inline]
    pub fn entry_segments(&self, fr: &FaceRegion) -> (&[u32], &[u32]) {
        let s = fr.seg_start as usize;
        let m = s + fr.n_interior as usize;
        (
            &self.seg_ids[s..m],
            &self.seg_ids[m..m + fr.n_exterior as usize],
        )
    }
    /// Time spent building the contours, and the face index.
    pub fn build_time(&self) -> (std::time::Duration, std::time::Duration) {
        self.build_time
    }
    /// Number of per-face entries and of indexed primitive references (for statistics).
    pub fn index_size(&self) -> (usize, usize) {
        (self.face_regions.len(), self.seg_ids.len())
    }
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

/// Connected components of the mesh after cutting every edge whose ends differ in label
/// (thesis §4.1.3). Groups are numbered in order of their lowest vertex.
pub fn group_vertices<P: Position>(mesh: &Mesh<P>, label: &[u32]) -> Vec<u32> {
    let n = mesh.num_vertices();
    let mut group = vec![u32::MAX; n];
    let mut next = 0u32;
    let mut stack = Vec::new();
    for s in 0..n as u32 {
        if group[s as usize] != u32::MAX {
            continue;
        }
        group[s as usize] = next;
        stack.push(s);
        while let Some(v) = stack.pop() {
            for &u in mesh.neighbors(v) {
                if group[u as usize] == u32::MAX && label[u as usize] == label[v as usize] {
                    group[u as usize] = next;
                    stack.push(u);
                }
            }
        }
        next += 1;
    }
    group
}
