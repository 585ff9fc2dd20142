//! Construction of the graph: refinement, Voronoi labelling, dual faces, repair and the
//! insertion of points left without a face (steps 1–4 of the module documentation).

use std::sync::Arc;

use glam::Vec3;
use rayon::prelude::*;

use super::flip::{Surface, flip_stray_chords};
use super::locate::{FacePlane, LANES, PlaneBlock};
use super::repair::{canonical, census, repair};
use super::voronoi::{KeptLabels, adopt_unreached, voronoi, voronoi_again};
use super::{
    ComponentEuler, GraphStats, MAX_REPAIR_RESTARTS, REFINE_BUDGET, REFINE_EDGE, SurfaceGraph,
    edge_key,
};
use crate::error::{Error, Result};
use crate::locate::TriangleLocator;
use crate::mesh::{NONE, TriMesh};
use crate::patch::Patches;
use crate::refine::{RefineCache, Refinement, clamp_bary, descend, refine};
use crate::relax::SurfacePoint;

/// Most (points without a face × faces) the insertion of left-out points may scan.
const MAX_INSERT_WORK: u64 = 2_000_000_000;
/// A point left without a face on an open patch is inserted into the nearest face of its
/// patch only when that face's corners are at most this many spacings away (the median
/// edge is about 1.1 spacings, and the targets allow 3 medians).
const INSERT_REACH: f32 = 3.0;
/// One repair attempt: the faces, and the faces removed and added in how many rounds.
type Attempt = (Vec<[u32; 3]>, usize, usize, usize);

/// Barycentrics of the projection of `p` onto the plane of triangle `[a, b, c]`, and the
/// signed distance to the plane (`None` for a degenerate triangle).
#[inline]
fn project(p: Vec3, [a, b, c]: [Vec3; 3]) -> Option<([f32; 3], f32)> {
    let (e1, e2, d) = (b - a, c - a, p - a);
    let n = e1.cross(e2);
    let nn = n.length_squared();
    if nn <= 0.0 || !nn.is_finite() {
        return None;
    }
    // Sub-triangle areas against the normal give the barycentrics of the projected point.
    let v = d.cross(e2).dot(n) / nn;
    let w = e1.cross(d).dot(n) / nn;
    let h = d.dot(n) / nn.sqrt();
    Some(([1.0 - v - w, v, w], h))
}

/// Most refined triangles for `points` points on `mesh` ([`REFINE_BUDGET`]).
fn refine_budget(mesh: &Patches, points: usize) -> usize {
    REFINE_BUDGET.saturating_mul(points + mesh.triangle_count())
}

/// Makes in `cache` the target-edge refinement that the first graph of `points` points
/// `spacing` apart on `mesh` starts from ([`refine_within_budget`]'s first try), ahead of
/// that build.
pub(crate) fn warm_refinement(
    mesh: &Patches,
    spacing: f32,
    points: usize,
    cache: &mut RefineCache,
) {
    cache.warm(mesh, REFINE_EDGE * spacing, refine_budget(mesh, points));
}

/// The refinement for points `spacing` apart, with a coarser target edge where the
/// budget ([`REFINE_BUDGET`]) needs it.
fn refine_within_budget(
    mesh: &Patches,
    spacing: f32,
    points: &[(u32, [f32; 3])],
    mut cache: Option<&mut RefineCache>,
) -> Result<Refinement> {
    let max_triangles = refine_budget(mesh, points.len());
    let longest = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
            [a.distance(b), b.distance(c), c.distance(a)]
        })
        .fold(0.0f32, f32::max);
    let mut edge = REFINE_EDGE * spacing;
    loop {
        if let Some(r) = refine(mesh, edge, points, max_triangles, cache.as_deref_mut()) {
            return Ok(r);
        }
        // Past the longest input edge a longer target changes nothing.
        if edge >= longest || !edge.is_finite() {
            return Err(Error::RefinementTooLarge {
                points: points.len(),
                triangles: mesh.triangle_count(),
                budget: max_triangles,
            });
        }
        edge *= 2.0;
    }
}

/// What the fitting rounds' graph builds on one mesh with one spacing keep for the next:
/// the refinement to the target edge, and the last build's Voronoi labels.
pub(crate) struct RoundCache {
    refine: RefineCache,
    labels: Option<KeptLabels>,
}

impl RoundCache {
    /// The cache of a first build, with the refinement `refine` holds.
    pub(crate) fn new(refine: RefineCache) -> RoundCache {
        RoundCache {
            refine,
            labels: None,
        }
    }
}

/// What a graph build makes of its repaired faces besides the faces themselves.
#[derive(Clone, Copy)]
pub(crate) struct Steps<'a> {
    /// Step 5's flips, with the locator over the mesh; `None` for none.
    pub(crate) flips: Option<&'a TriangleLocator>,
    /// Restarts at most of the repair where it changed a closed patch's topology: up to
    /// [`MAX_REPAIR_RESTARTS`] for a graph that is the result, 0 for a fitting round's
    /// graph, which only shows where points are wanted.
    pub(crate) max_restarts: usize,
}

impl SurfaceGraph {
    /// Builds the graph of `points` on `mesh`. Errors if there are no points, a point's
    /// triangle is not in the mesh, or the graph cannot be built as a mesh.
    pub fn new(mesh: &TriMesh, points: &[SurfacePoint]) -> Result<SurfaceGraph> {
        let spacing = crate::hexagonal_spacing(mesh.total_area(), points.len());
        let locator = TriangleLocator::new(mesh);
        SurfaceGraph::for_spacing(mesh, &locator, &Patches::new(mesh), points, spacing)
    }

    /// [`SurfaceGraph::new`] for points `spacing` apart, with `locator` over `mesh` and its
    /// `patches`: the graph a texture state rebuilds.
    pub(crate) fn for_spacing(
        mesh: &TriMesh,
        locator: &TriangleLocator,
        patches: &Patches,
        points: &[SurfacePoint],
        spacing: f32,
    ) -> Result<SurfaceGraph> {
        let input = patches.euler();
        SurfaceGraph::on_patches(
            mesh,
            Steps {
                flips: Some(locator),
                max_restarts: MAX_REPAIR_RESTARTS,
            },
            points,
            patches,
            &input,
            spacing,
            None,
        )
    }

    /// [`SurfaceGraph::new`] with the mesh's patches and their Euler characteristics
    /// (`input`, from [`Patches::euler`]) already made, for points `spacing` apart (which
    /// sets the refinement and the insertion's reach; `new` takes the hexagonal spacing of
    /// the point count). The fitting rounds build several graphs on one mesh with one
    /// spacing, so `cache` keeps the refinement to the target edge between them, and
    /// without `flips` (the locator over `mesh` for step 5), which they make only at the end
    /// ([`SurfaceGraph::with_flipped_chords`]), and without the repair's restarts (see
    /// [`Steps`]).
    pub(crate) fn on_patches(
        mesh: &TriMesh,
        steps: Steps,
        points: &[SurfacePoint],
        patches: &Patches,
        input: &[i64],
        spacing: f32,
        mut cache: Option<&mut RoundCache>,
    ) -> Result<SurfaceGraph> {
        let Steps {
            flips,
            max_restarts,
        } = steps;
        if points.is_empty() {
            return Err(Error::TooFewPoints(0));
        }
        if points.len() >= NONE as usize {
            return Err(Error::TooLarge(points.len()));
        }
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(Error::InvalidParameter(
                "the surface graph's point spacing must be finite and positive",
            ));
        }
        let nt = mesh.triangle_count();
        for (i, p) in points.iter().enumerate() {
            if p.triangle as usize >= nt {
                return Err(Error::PointOutOfRange {
                    point: i,
                    triangle: p.triangle,
                    triangle_count: nt,
                });
            }
            if !p.bary.iter().all(|b| b.is_finite()) {
                return Err(Error::InvalidParameter(
                    "surface point barycentrics must be finite",
                ));
            }
        }
        let np = points.len();
        let on_input: Vec<(u32, [f32; 3])> = points.iter().map(|p| (p.triangle, p.bary)).collect();
        let r = refine_within_budget(
            patches,
            spacing,
            &on_input,
            cache.as_deref_mut().map(|c| &mut c.refine),
        )?;
        let pos: Vec<Vec3> = points
            .iter()
            .map(|p| {
                let [a, b, c] = mesh.corners(p.triangle);
                let w = clamp_bary(p.bary);
                a * w[0] + b * w[1] + c * w[2]
            })
            .collect();
        let seeds: Vec<(u32, Vec3)> = points
            .iter()
            .zip(&pos)
            .map(|(p, &x)| (descend(&r.tree, p.triangle, p.bary).0, x))
            .collect();
        // Dual faces come from the search's owners only; `owner` (what `locate` reads)
        // also covers what the search did not reach.
        // The rounds' builds start from the last one's labels (same labels, less search).
        let searched;
        let reached: &[u32] = match cache {
            Some(c) => {
                let keys = points
                    .iter()
                    .map(|p| (p.triangle, p.bary.map(f32::to_bits)))
                    .collect();
                let last = c.labels.take();
                c.labels
                    .insert(voronoi_again(&r, &seeds, keys, last))
                    .owners()
            }
            None => {
                searched = voronoi(&r, &seeds);
                &searched
            }
        };
        let mut owner = reached.to_vec();
        adopt_unreached(&mut owner, &r.positions, &pos, spacing);

        let mut owned = vec![false; np];
        let mut border_point = vec![false; np];
        for (v, &o) in reached.iter().enumerate() {
            if o != NONE {
                owned[o as usize] = true;
                border_point[o as usize] |= r.border[v];
            }
        }
        let empty_cells = owned.iter().filter(|&&o| !o).count();

        let mut faces: Vec<[u32; 3]> = r
            .triangles
            .par_iter()
            .filter_map(|t| {
                let o = t.map(|v| reached[v as usize]);
                (o[0] != o[1] && o[1] != o[2] && o[0] != o[2] && !o.contains(&NONE))
                    .then(|| canonical(o))
            })
            .collect();
        faces.par_sort_unstable();
        faces.dedup();
        let dual_faces = faces.len();
        // Every attempt below starts from these faces, so their census is taken once.
        let dual_census = census(&faces, Some(&border_point));
        let dual_defects = dual_census.overloaded + dual_census.flipped + dual_census.open
            - dual_census.allowed_open;

        // The repair can still change the topology where several broken spots lie close
        // together on a thin part; then it starts over from the dual faces, clearing a wider
        // neighbourhood of every broken face.
        let dual = faces;
        // Only closed patches count: on an open one, holes smaller than the spacing (a
        // slit, a missing face) cannot appear in the graph, so its Euler characteristic is
        // out of reach and widening the repair would only clear more.
        let mut closed = vec![true; patches.count];
        for (t, adj) in patches.adjacency.iter().enumerate() {
            if adj.contains(&NONE) {
                closed[patches.patch[t] as usize] = false;
            }
        }
        let mut widen = 0;
        // The attempt whose closed patches' Euler characteristics are closest to the
        // input's, first found first: an input whose own characteristic no graph can have (two sheets pinched at
        // one vertex, say) must not be repaired ever wider until little is left.
        let mut best: Option<(i64, Attempt)> = None;
        let (mismatch, (faces, removed, added, rounds)) = loop {
            let mut faces = dual.clone();
            let (mut removed, mut added, mut rounds) = repair(
                &mut faces,
                &pos,
                &border_point,
                widen,
                Some(&dual_census.bad_faces),
            );
            // Points left out: insert each into the nearest face (1→3 split), then tidy up.
            let mut in_face = vec![false; np];
            for t in &faces {
                for &v in t {
                    in_face[v as usize] = true;
                }
            }
            // Each insertion scans the faces: far too many points without one (a hostile
            // state piling points up) would take hours.
            let missing = in_face.iter().filter(|&&x| !x).count();
            if missing as u64 * faces.len() as u64 > MAX_INSERT_WORK {
                return Err(Error::GraphMesh(format!(
                    "{missing} of {np} points have no face (are many points piled up in one place?)"
                )));
            }
            let mut inserted = false;
            // The faces of every patch (that of their first corner's point): a point goes
            // into a face of its own patch, and most points left out lie on small ones.
            let patch_of = |v: u32| patches.patch[points[v as usize].triangle as usize];
            let mut on_patch: Vec<Vec<u32>> = Vec::new();
            if missing > 0 {
                on_patch = vec![Vec::new(); patches.count];
                for (f, t) in faces.iter().enumerate() {
                    on_patch[patch_of(t[0]) as usize].push(f as u32);
                }
            }
            for i in 0..np {
                if in_face[i] {
                    continue;
                }
                let comp = patches.patch[points[i].triangle as usize];
                // Nearest face by true distance to its clamped projection (a plane far away
                // may pass close to the point); lower face on ties.
                let distance = |f: &u32| {
                    let corners = faces[*f as usize].map(|v| pos[v as usize]);
                    let (b, _) = project(pos[i], corners)?;
                    let b = clamp_bary(b);
                    let q = corners[0] * b[0] + corners[1] * b[1] + corners[2] * b[2];
                    Some((*f as usize, q.distance(pos[i])))
                };
                let order =
                    |x: &(usize, f32), y: &(usize, f32)| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0));
                let candidates = &on_patch[comp as usize];
                let best = if candidates.len() > 4096 {
                    candidates.par_iter().filter_map(distance).min_by(order)
                } else {
                    candidates.iter().filter_map(distance).min_by(order)
                };
                // On an open patch, a face farther off (from a strip narrower than a cell,
                // whose chain of cells makes no face) would join the point to it by edges
                // across the air: the point stays without a face, for the fitting to drop.
                // Closed patches keep every point (their topology is the target, and thin
                // tubes get points from the fitting instead).
                let reach = INSERT_REACH * spacing;
                let near = |f: usize| {
                    closed[comp as usize]
                        || faces[f]
                            .iter()
                            .all(|&v| pos[v as usize].distance(pos[i]) <= reach)
                };
                if let Some((f, _)) = best.filter(|&(f, _)| near(f)) {
                    let [a, b, c] = faces[f];
                    let v = i as u32;
                    faces[f] = [a, b, v];
                    for t in [[b, c, v], [c, a, v]] {
                        on_patch[patch_of(t[0]) as usize].push(faces.len() as u32);
                        faces.push(t);
                    }
                    added += 2;
                    inserted = true;
                }
            }
            if inserted {
                let (r2, a2, n2) = repair(&mut faces, &pos, &border_point, widen, None);
                removed += r2;
                added += a2;
                rounds += n2;
            }
            let mismatch: i64 = {
                let mut in_face = vec![false; np];
                for t in &faces {
                    for &v in t {
                        in_face[v as usize] = true;
                    }
                }
                component_euler(&patches.patch, input, points, &faces, &in_face)
                    .iter()
                    .filter(|c| closed[c.component as usize])
                    .map(|c| (c.input - c.graph).abs())
                    .sum()
            };
            let done = mismatch == 0 || !(removed > 0 || inserted);
            if best.as_ref().is_none_or(|(m, _)| mismatch < *m) {
                best = Some((mismatch, (faces, removed, added, rounds)));
            }
            if done || widen >= max_restarts.min(MAX_REPAIR_RESTARTS) {
                break best.expect("set above");
            }
            widen += 1;
        };
        let mut faces = faces;
        let flipped_chords = flips.map_or(0, |locator| {
            flip_stray_chords(
                &mut faces,
                &pos,
                &flip_surface(mesh, locator, points, patches),
            )
        });
        let stats = GraphStats {
            points: np,
            refinement_levels: r.depth,
            refined_vertices: r.positions.len(),
            refined_triangles: r.triangles.len(),
            empty_cells,
            dual_faces,
            dual_defects,
            removed_faces: removed,
            added_faces: added,
            repair_rounds: rounds,
            repair_restarts: widen,
            closed_mismatch: mismatch,
            flipped_chords,
            ..GraphStats::default()
        };
        let roots = r.roots();
        let parts = Parts {
            points: points.to_vec(),
            pos,
            roots,
            tree: r.tree,
            refined: r.triangles,
            refined_pos: r.positions,
            owner,
        };
        finish(parts, faces, stats, patches, input)
    }

    /// The graph with step 5's flips made (with `locator` over `mesh`), built again from
    /// its faces where one flips: what [`SurfaceGraph::on_patches`] gives with the flips,
    /// since the flips do not depend on the faces' order.
    pub(crate) fn with_flipped_chords(
        self,
        mesh: &TriMesh,
        locator: &TriangleLocator,
        patches: &Patches,
        input: &[i64],
    ) -> Result<SurfaceGraph> {
        let mut faces = self.mesh.faces().to_vec();
        let surface = flip_surface(mesh, locator, &self.points, patches);
        let flipped_chords = flip_stray_chords(&mut faces, self.mesh.positions(), &surface);
        if flipped_chords == 0 {
            return Ok(self);
        }
        let stats = GraphStats {
            flipped_chords,
            ..self.stats
        };
        let parts = Parts {
            pos: self.mesh.positions().to_vec(),
            points: self.points,
            roots: self.roots,
            tree: self.tree,
            refined: self.refined,
            refined_pos: self.refined_pos,
            owner: self.owner,
        };
        finish(parts, faces, stats, patches, input)
    }
}

/// What a graph keeps of its construction besides the faces.
struct Parts {
    points: Vec<SurfacePoint>,
    pos: Vec<Vec3>,
    roots: usize,
    tree: Arc<Vec<u32>>,
    refined: Arc<Vec<[u32; 3]>>,
    refined_pos: Arc<Vec<Vec3>>,
    owner: Vec<u32>,
}

/// The flips' view of the input: the mesh, its locator and every point's patch.
fn flip_surface<'a>(
    mesh: &'a TriMesh,
    locator: &'a TriangleLocator,
    points: &[SurfacePoint],
    patches: &Patches,
) -> Surface<'a> {
    Surface {
        mesh,
        locator,
        point_patch: points
            .iter()
            .map(|p| patches.patch[p.triangle as usize])
            .collect(),
    }
}

/// The graph over `faces`: faces in a stable order, the graph mesh, the face planes and
/// fans for `locate`, and the figures `stats` does not hold yet (from the faces).
fn finish(
    parts: Parts,
    mut faces: Vec<[u32; 3]>,
    stats: GraphStats,
    patches: &Patches,
    input: &[i64],
) -> Result<SurfaceGraph> {
    let Parts {
        points,
        pos,
        roots,
        tree,
        refined,
        refined_pos,
        owner,
    } = parts;
    let np = points.len();
    // A stable order makes the face numbering independent of how the repair went.
    for f in &mut faces {
        *f = canonical(*f);
    }
    faces.sort_unstable();
    if faces.is_empty() {
        // Seen on a fold whose two sides are wound oppositely: no texture could be
        // evaluated anywhere, so say so here rather than bake nothing.
        return Err(Error::GraphMesh(
            "no triangle of the graph survived its repair (is the model wound consistently?)"
                .into(),
        ));
    }

    // Valences and per-component Euler characteristics; the mesh is built meanwhile.
    let mut in_face = vec![false; np];
    for t in &faces {
        for &v in t {
            in_face[v as usize] = true;
        }
    }
    let ((c, components), graph) = rayon::join(
        || {
            let c = census(&faces, None);
            (
                c,
                component_euler(&patches.patch, input, &points, &faces, &in_face),
            )
        },
        || sdf_core::Mesh::from_faces(pos.clone(), faces.clone()),
    );
    let graph = graph.map_err(Error::GraphFaces)?;
    let isolated_points = in_face.iter().filter(|&&x| !x).count();
    let mut valence_histogram = vec![0usize; 16];
    for v in 0..np as u32 {
        let k = graph.neighbors(v).len().min(15);
        valence_histogram[k] += 1;
    }

    let stats = GraphStats {
        isolated_points,
        faces: faces.len(),
        edges: c.edges,
        open_edges: c.open,
        overloaded_edges: c.overloaded,
        flipped_edges: c.flipped,
        components,
        valence_histogram,
        ..stats
    };
    let planes: Vec<FacePlane> = faces
        .par_iter()
        .map(|t| FacePlane::new(t.map(|v| pos[v as usize])).unwrap_or(FacePlane::DEGENERATE))
        .collect();
    let mut fan_start = Vec::with_capacity(np + 1);
    let mut fan_blocks = Vec::with_capacity(np + np / 8);
    fan_start.push(0);
    for v in 0..np as u32 {
        for chunk in graph.vertex_faces(v).chunks(LANES) {
            fan_blocks.push(PlaneBlock::new(chunk, &planes));
        }
        fan_start.push(fan_blocks.len() as u32);
    }
    Ok(SurfaceGraph {
        planes,
        fan_start,
        fan_blocks,
        mesh: graph,
        points,
        roots,
        tree,
        refined,
        refined_pos,
        owner,
        stats,
    })
}

/// Euler characteristic of every patch (`comp`: patch of every triangle) holding points,
/// for the input (`input`, from [`Patches::euler`]) and for the graph over its points.
fn component_euler(
    comp: &[u32],
    input: &[i64],
    points: &[SurfacePoint],
    faces: &[[u32; 3]],
    in_face: &[bool],
) -> Vec<ComponentEuler> {
    let nc = input.len();
    // Graph.
    let pc = |v: u32| comp[points[v as usize].triangle as usize];
    let mut graph = vec![0i64; nc];
    let mut has = vec![false; nc];
    for (v, p) in points.iter().enumerate() {
        has[comp[p.triangle as usize] as usize] = true;
        if in_face[v] {
            graph[comp[p.triangle as usize] as usize] += 1;
        }
    }
    for t in faces {
        graph[pc(t[0]) as usize] += 1;
    }
    let mut gedges: Vec<u64> = faces
        .iter()
        .flat_map(|t| (0..3).map(move |k| edge_key(t[k], t[(k + 1) % 3])))
        .collect();
    gedges.sort_unstable();
    gedges.dedup();
    for e in gedges {
        graph[pc((e >> 32) as u32) as usize] -= 1;
    }
    (0..nc)
        .filter(|&c| has[c])
        .map(|c| ComponentEuler {
            component: c as u32,
            input: input[c],
            graph: graph[c],
        })
        .collect()
}
