//! `SurfaceTexture`: a preset's pattern living on a model's surface. Points are relaxed over the
//! mesh, joined into a surface graph, labelled by the same code as flat textures, and the same
//! `sdf_core::Texture` evaluates it in 3D (THESIS-NOTES §5).

use crate::error::{Error, Result};
use crate::graph::{LONG_EDGE, MAX_REPAIR_RESTARTS, RoundCache, Steps, SurfaceGraph};
use crate::locate::TriangleLocator;
use crate::mesh::TriMesh;
use crate::patch::Patches;
use crate::refine::RefineCache;
use crate::relax::{PointTarget, RelaxParams, Relaxation, SurfacePoint, relax_points};
use crate::state::TextureState;
use glam::Vec3;
use sdf_core::{Evaluator, LabelGraph, Mesh, Preset, PresetSpec, Sample, Texture};
use std::path::Path;
use std::time::{Duration, Instant};

/// Options that are not part of a preset.
#[derive(Copy, Clone, Debug, Default)]
pub struct SurfaceOptions {
    /// Random seed.
    pub seed: u64,
    /// Point count; `None`: from the spacing.
    pub points: Option<usize>,
    /// Point spacing in units of `sqrt(surface area)`; `None`: the preset's.
    pub spacing: Option<f32>,
}

/// A texture on a surface. Lengths are in units of `sqrt(surface area)`, so a preset looks the
/// same on a model of any size or unit; the texture's own mesh is the surface graph scaled
/// into those units.
///
/// This is also the API for renderers: load a texture-state file written by `sdf-bake` with
/// [`SurfaceTexture::load_state`], then call [`SurfaceTexture::evaluate_point`] at ray hits
/// from any number of threads (the type is `Send + Sync` and evaluation takes `&self`).
pub struct SurfaceTexture {
    mesh: TriMesh,
    locator: TriangleLocator,
    graph: SurfaceGraph,
    texture: Texture<Vec3>,
    unit: f32,
    seed: u64,
    relaxation: Relaxation,
    /// The point spacing the graph was built for (see `SurfaceGraph::on_patches`), which a
    /// texture state stores.
    spacing: f32,
    stages: Vec<(&'static str, Duration)>,
    /// For a texture rebuilt from a state baked with other pattern steps: what its readers
    /// should be told (see [`TextureState::revision_note`]).
    state_note: Option<String>,
}

impl SurfaceTexture {
    /// Builds `preset`'s pattern on `mesh`.
    pub fn build(
        mesh: &TriMesh,
        preset: &PresetSpec,
        options: &SurfaceOptions,
    ) -> Result<SurfaceTexture> {
        Self::build_alongside(mesh, preset, options, || ()).map(|(texture, ())| texture)
    }

    /// As [`SurfaceTexture::build`], running `side` meanwhile once the points are relaxed:
    /// the relaxation keeps every core busy (what the graph needs of the mesh alone is made
    /// in its serial stretches), the surface graph's search and repair leave one idle, so
    /// independent work (a UV atlas, say) is cheapest there. `side` is not run when the
    /// relaxation fails.
    pub fn build_alongside<R: Send>(
        mesh: &TriMesh,
        preset: &PresetSpec,
        options: &SurfaceOptions,
        side: impl FnOnce() -> R + Send,
    ) -> Result<(SurfaceTexture, R)> {
        check_surface_preset(preset)?;
        let unit = (mesh.total_area() as f32).sqrt();
        let target = match options.points {
            Some(n) => PointTarget::Count(n),
            None => {
                let spacing = options.spacing.unwrap_or(preset.spacing());
                // The preset's spacing is checked for the flat square only; on a surface its
                // unit is √area, and a tiny one would ask for billions of points.
                if spacing.is_nan() || spacing < MIN_SPACING {
                    return Err(Error::Texture(format!(
                        "points.spacing = {spacing} is below {MIN_SPACING} (in units of √area) on a surface: that needs over a million points"
                    )));
                }
                PointTarget::Spacing(spacing * unit)
            }
        };
        let mut params = RelaxParams::with_count(1);
        params.target = target;
        params.seed = options.seed;
        let start = Instant::now();
        // What the graph needs of the mesh alone is made meanwhile, in the relaxation's
        // serial stretches.
        let (relaxation, prep) = rayon::join(
            || relax_points(mesh, &params),
            || GraphPrep::new(mesh, Some(&target)),
        );
        let relaxation = relaxation?;
        let relaxed = start.elapsed();
        let (texture, beside) = rayon::join(
            || SurfaceTexture::with_points(mesh, preset, options.seed, relaxation, None, prep),
            side,
        );
        let mut texture = texture?;
        texture.stages.insert(0, ("relaxation", relaxed));
        Ok((texture, beside))
    }

    /// Builds `preset`'s pattern on `mesh` over points already relaxed. Without `spacing`,
    /// the points are first fitted to the surface (see [`graph_on_meshable_points`]); with
    /// (a texture state, whose points were fitted when it was baked, for that spacing)
    /// they are taken as given.
    fn with_points(
        mesh: &TriMesh,
        preset: &PresetSpec,
        seed: u64,
        relaxation: Relaxation,
        spacing: Option<f32>,
        prep: GraphPrep,
    ) -> Result<SurfaceTexture> {
        check_surface_preset(preset)?;
        let unit = (mesh.total_area() as f32).sqrt();
        let start = Instant::now();
        let mut relaxation = relaxation;
        let GraphPrep {
            locator,
            patches,
            warmed,
        } = prep;
        let (graph, spacing) = match spacing {
            None => {
                graph_on_meshable_points(mesh, &locator, &patches, warmed, &mut relaxation.points)?
            }
            Some(spacing) => (
                SurfaceGraph::for_spacing(mesh, &locator, &patches, &relaxation.points, spacing)?,
                spacing,
            ),
        };
        let graphed = start.elapsed();
        let start = Instant::now();
        let scaled: Vec<Vec3> = graph.mesh().positions().iter().map(|&p| p / unit).collect();
        let texture_mesh = Mesh::from_faces(scaled, graph.mesh().faces().to_vec())?;
        let label_graph = LabelGraph::from_mesh(&texture_mesh, texture_mesh.num_vertices());
        let maps = |_: &sdf_core::MapSpec| -> sdf_core::Result<Vec<f32>> {
            Err(sdf_core::Error::InvalidParameter {
                name: "map".into(),
                reason: "scalar maps are images of the flat domain and have no surface version yet"
                    .into(),
            })
        };
        let mut rng = PresetSpec::label_rng(seed);
        let labels = preset.label_graph(&label_graph, None, &maps, &|_| true, &mut rng)?;
        let (styles, background) = preset.styles()?;
        let texture = Texture::new(
            texture_mesh,
            labels,
            styles,
            background,
            preset.texture_params(),
            seed,
        )?;
        Ok(SurfaceTexture {
            mesh: mesh.clone(),
            locator,
            graph,
            texture,
            unit,
            seed,
            relaxation,
            spacing,
            stages: vec![
                ("surface graph", graphed),
                ("labels, regions", start.elapsed()),
            ],
            state_note: None,
        })
    }

    /// The state that rebuilds this texture: `preset` must be the preset it was built from.
    pub fn state(&self, preset: &Preset) -> TextureState {
        TextureState {
            preset_name: preset.name().to_string(),
            preset_toml: preset.to_toml(),
            seed: self.seed,
            positions: self.mesh.positions().iter().map(|p| p.to_array()).collect(),
            triangles: self.mesh.triangles().to_vec(),
            points: self
                .relaxation
                .points
                .iter()
                .map(|p| (p.triangle, p.bary))
                .collect(),
            spacing: Some(self.spacing),
            revision: Some(crate::state::PATTERN_REVISION),
        }
    }

    /// Rebuilds the texture a state describes, exactly as it was baked.
    pub fn from_state(state: &TextureState) -> Result<SurfaceTexture> {
        state.check()?;
        let preset = Preset::parse(&state.preset_name, &state.preset_toml, None)
            .and_then(|p| p.spec())
            .map_err(|e| Error::State(format!("texture state: {e}")))?;
        let positions: Vec<Vec3> = state.positions.iter().map(|&p| Vec3::from(p)).collect();
        let mesh = TriMesh::new(&positions, &state.triangles)?;
        // The state stores a welded mesh, which welds to itself; anything else means the
        // points' triangle indices would point at other triangles.
        if mesh.triangles() != state.triangles.as_slice() {
            return Err(Error::State(
                "texture state: the stored mesh is not a welded mesh".into(),
            ));
        }
        let points: Vec<SurfacePoint> = state
            .points
            .iter()
            .map(|&(triangle, bary)| SurfacePoint { triangle, bary })
            .collect();
        // Points outside the mesh are reported by `SurfaceGraph::new`.
        let relaxation = Relaxation {
            points,
            spacing: 0.0,
            iterations: 0,
            last_movement: 0.0,
            converged: true,
        };
        // States before format 2 built every graph for the spacing of its point count.
        let spacing = state.spacing.unwrap_or_else(|| {
            crate::hexagonal_spacing(mesh.total_area(), relaxation.points.len())
        });
        let mut texture = SurfaceTexture::with_points(
            &mesh,
            &preset,
            state.seed,
            relaxation,
            Some(spacing),
            GraphPrep::new(&mesh, None),
        )?;
        texture.state_note = state.revision_note();
        Ok(texture)
    }

    /// For a texture rebuilt from a texture state baked with other pattern steps than this
    /// build's (an older or newer `sdf-bake`): a note for the user that the pattern can
    /// differ slightly from the baked texture (see [`TextureState::revision_note`]). Renderers
    /// and viewers show it as a warning.
    pub fn state_note(&self) -> Option<&str> {
        self.state_note.as_deref()
    }

    /// Reads a texture-state file and rebuilds its texture.
    pub fn load_state(path: &Path) -> Result<SurfaceTexture> {
        let state = TextureState::read(path)?;
        SurfaceTexture::from_state(&state)
            .map_err(|e| Error::State(format!("{}: {e}", path.display())))
    }

    /// Evaluates the pattern at a point in space on (or near) the surface: the closest
    /// surface point stands for it. `None` for non-finite points and parts of the surface
    /// the graph does not cover.
    pub fn evaluate_point(&self, p: Vec3) -> Option<Sample> {
        let (triangle, bary) = self.closest_surface_point(p)?;
        self.evaluate(triangle, bary)
    }

    /// The closest point of the surface to `p`, as (triangle, barycentrics): where
    /// [`SurfaceTexture::evaluate_point`] evaluates. `None` for a non-finite point.
    pub fn closest_surface_point(&self, p: Vec3) -> Option<(u32, [f32; 3])> {
        self.locator.closest(&self.mesh, p)
    }

    /// [`SurfaceTexture::evaluate_point`] with the height gradient there, as
    /// [`SurfaceTexture::height_gradients`] gives it: what a renderer needs to shade the
    /// relief analytically (sdf-view's reference mode).
    pub fn evaluate_point_with_gradient(&self, p: Vec3) -> Option<(Sample, Vec3)> {
        let (triangle, bary) = self.locator.closest(&self.mesh, p)?;
        let loc = self.graph.locate(triangle, bary)?;
        let q = loc.position / self.unit;
        let sample = self.texture.sample(q, loc.face, Evaluator::Fast);
        if !sample.relief {
            // Flat here: the gradient is zero, as the bake's normal map takes it.
            return Some((sample, Vec3::ZERO));
        }
        let (_, g) = self.texture.height_gradient(q, loc.face);
        Some((sample, Vec3::from_array(g)))
    }

    /// Distance from `p` to the closest point of the surface the texture was made on (`None`
    /// for a non-finite point): what tells a texture state made for another model.
    pub fn distance_to_surface(&self, p: Vec3) -> Option<f32> {
        let (triangle, [u, v, w]) = self.locator.closest(&self.mesh, p)?;
        let [a, b, c] = self.mesh.corners(triangle);
        Some((a * u + b * v + c * w - p).length())
    }

    /// Evaluates the pattern at a point of the input surface, given as (triangle, barycentric).
    /// Returns `None` only for points the graph does not cover (components too small to hold a
    /// point).
    pub fn evaluate(&self, triangle: u32, bary: [f32; 3]) -> Option<Sample> {
        let loc = self.graph.locate(triangle, bary)?;
        Some(
            self.texture
                .sample(loc.position / self.unit, loc.face, Evaluator::Fast),
        )
    }

    /// Evaluates many input-surface points, as [`SurfaceTexture::evaluate`] does each of them
    /// (bit for bit), but faster: points that fall in the same graph face share the field
    /// work (the evaluator runs across 8 points at once).
    pub fn evaluate_many(&self, queries: &[(u32, [f32; 3])], out: &mut [Option<Sample>]) {
        assert_eq!(queries.len(), out.len(), "one output per query");
        // (face << 32 | query index): sorting these plain keys groups the queries by face.
        let mut keys: Vec<u64> = Vec::with_capacity(queries.len());
        let mut positions = vec![Vec3::ZERO; queries.len()];
        let mut located = vec![None; queries.len()];
        self.graph.locate_many(queries, &mut located);
        for (i, loc) in located.into_iter().enumerate() {
            match loc {
                Some(loc) => {
                    keys.push((loc.face as u64) << 32 | i as u64);
                    positions[i] = loc.position / self.unit;
                }
                None => out[i] = None,
            }
        }
        /// Sorts `(face << 32 | index)` keys, pushed in increasing index, by face: a stable
        /// least-significant-digit radix sort on the face bytes actually used, so the order is the
        /// one `sort_unstable` gives (face, then index), in a few linear passes instead of
        /// `n log n` comparisons.
        fn radix_sort_by_face(keys: &mut Vec<u64>) {
            let top = keys.iter().map(|&k| k >> 32).max().unwrap_or(0);
            let mut buf = vec![0u64; keys.len()];
            let mut shift = 32;
            while shift < 64 && (shift == 32 || top >> (shift - 32) != 0) {
                let mut count = [0usize; 257];
                for &k in keys.iter() {
                    count[((k >> shift) & 0xff) as usize + 1] += 1;
                }
                for d in 0..256 {
                    count[d + 1] += count[d];
                }
                for &k in keys.iter() {
                    let d = ((k >> shift) & 0xff) as usize;
                    buf[count[d]] = k;
                    count[d] += 1;
                }
                std::mem::swap(keys, &mut buf);
                shift += 8;
            }
        }
        radix_sort_by_face(&mut keys);
        let mut points = Vec::new();
        let mut samples = Vec::new();
        for run in keys.chunk_by(|a, b| a >> 32 == b >> 32) {
            points.clear();
            points.extend(run.iter().map(|&k| positions[k as u32 as usize]));
            samples.clear();
            samples.resize(run.len(), Sample::default());
            let face = (run[0] >> 32) as u32;
            self.texture
                .sample_many(&points, face, Evaluator::Fast, &mut samples);
            for (&k, s) in run.iter().zip(&samples) {
                out[k as u32 as usize] = Some(*s);
            }
        }
    }

    /// The height ([`Sample::height`]) and its analytic gradient at input-surface points
    /// (as [`SurfaceTexture::evaluate_many`] takes them), per unit of `sqrt(area)` and in the
    /// model's axes (the graph is the model scaled), lying in the plane of the graph face the
    /// point projects to ([`sdf_core::Texture::height_gradient`]). `None` where the graph
    /// does not cover the point.
    pub fn height_gradients(&self, queries: &[(u32, [f32; 3])], out: &mut [Option<(f32, Vec3)>]) {
        assert_eq!(queries.len(), out.len(), "one output per query");
        let mut located = vec![None; queries.len()];
        self.graph.locate_many(queries, &mut located);
        for (o, loc) in out.iter_mut().zip(located) {
            *o = loc.map(|loc| {
                let (h, g) = self
                    .texture
                    .height_gradient(loc.position / self.unit, loc.face);
                (h, Vec3::from_array(g))
            });
        }
    }

    /// The signed fields `[dI, dE, dN]` of region `r` at an input-surface point (in units of
    /// `sqrt(area)`), or `None` where the region does not reach.
    pub fn region_fields(&self, triangle: u32, bary: [f32; 3], r: u32) -> Option<[f32; 3]> {
        let loc = self.graph.locate(triangle, bary)?;
        self.texture
            .region_fields(loc.position / self.unit, loc.face, r)
    }

    /// The surface graph.
    pub fn graph(&self) -> &SurfaceGraph {
        &self.graph
    }

    /// The texture on the (scaled) graph mesh.
    pub fn texture(&self) -> &Texture<Vec3> {
        &self.texture
    }

    /// The welded surface the texture lives on.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// The length unit: `sqrt(surface area)` in model units.
    pub fn unit(&self) -> f32 {
        self.unit
    }

    /// How long each build stage took, in order (relaxation, surface graph, labels and
    /// regions; no relaxation when rebuilt from a state).
    pub fn stage_times(&self) -> &[(&'static str, Duration)] {
        &self.stages
    }

    /// How the point relaxation went.
    pub fn relaxation(&self) -> &Relaxation {
        &self.relaxation
    }
}

/// Fewest points a manifold patch must hold to keep them: below that no graph face can
/// be made there (a closed surface needs four vertices, a disk three).
const MIN_PATCH_POINTS: usize = 4;

/// Rounds of point insertion on graph edges that are too long or leave the surface.
const INSERT_ROUNDS: usize = 6;
/// An edge whose chord passes farther than this many median edges from the surface gets a
/// point on the surface nearest its middle.
const CHORD_OFF: f32 = 0.5;

/// The surface graph over points fitted to the surface, in two steps.
///
/// 1. **Fewer points where a part cannot hold a graph.** Points on a manifold patch holding
///    fewer than [`MIN_PATCH_POINTS`] (a crumb, a fin smaller than the spacing) are
///    dropped; any point the graph still leaves without a face is dropped and the graph
///    built again. Parts without points take the pattern of the nearest point in space
///    (see `SurfaceGraph::new`).
/// 2. **More points where a part is thinner than the spacing.** Where the points are too
///    sparse for the part they lie on (a tail thinner than the spacing, whose cells are
///    rings without Voronoi vertices), the graph has edges far longer than the rest or
///    chords through the air. Each such edge gets a new point, on the surface nearest its
///    middle (unless a point is already within a sixth of a median edge), and the graph is
///    built again, a few rounds at most: Delaunay refinement, with the geodesic Voronoi
///    dual as the triangulation.
///
/// Both steps share the rebuilds: each round drops the points without a face and adds the
/// points for the bad edges of the same graph, then builds once.
///
/// Every build is for the spacing of the relaxed points, so the rounds share the
/// refinement to its target edge (`RefineCache`); `points` is left holding the points used
/// and the spacing is returned, so that a texture state rebuilds this graph.
fn graph_on_meshable_points(
    mesh: &TriMesh,
    locator: &TriangleLocator,
    patches: &Patches,
    warmed: Option<(f32, RefineCache)>,
    points: &mut Vec<SurfacePoint>,
) -> Result<(SurfaceGraph, f32)> {
    let input = patches.euler();
    let patch = &patches.patch;
    // The spacing of the points as relaxed: the points dropped below (crumbs, fins) and
    // added on thin parts do not change how far apart the rest lie, and the refinement
    // warmed for that count during the relaxation then serves the first build.
    let spacing = crate::hexagonal_spacing(mesh.total_area(), points.len());
    without_small_patches(patch, points);
    // A cache warmed for another spacing (a guess that missed) would only hold memory.
    let mut cache = RoundCache::new(
        warmed
            .filter(|(s, _)| s.to_bits() == spacing.to_bits())
            .map_or_else(RefineCache::default, |(_, c)| c),
    );
    // The rounds build without step 5's flips, which would hide the chords that want
    // points, and without the repair's restarts (a round's graph only shows where points
    // are wanted; restarting took ogre's second round from 30 to 270 ms): the graph that
    // wants no more points is built again with them where its topology is off.
    let mut build = |points: &[SurfacePoint], restarts: usize| {
        let steps = Steps {
            flips: None,
            max_restarts: restarts,
        };
        SurfaceGraph::on_patches(
            mesh,
            steps,
            points,
            patches,
            &input,
            spacing,
            Some(&mut cache),
        )
    };
    let mut restarts = 0;
    let mut graph = build(points, restarts)?;
    // Every point inserted so far: one that the graph then dropped (it got no face) is not
    // tried again at the same place.
    let mut tried: Vec<(u32, Vec3)> = Vec::new();
    for round in 0..=INSERT_ROUNDS {
        let extra = if round < INSERT_ROUNDS {
            points_for_bad_edges(mesh, locator, patch, &graph, &tried)
        } else {
            Vec::new()
        };
        let isolated = graph.stats().isolated_points > 0;
        if extra.is_empty() && !isolated {
            if restarts == 0 && graph.stats().closed_mismatch > 0 {
                restarts = MAX_REPAIR_RESTARTS;
                graph = build(points, restarts)?;
                continue;
            }
            break;
        }
        if isolated {
            let mut in_face = vec![false; points.len()];
            for f in graph.mesh().faces() {
                for &v in f {
                    in_face[v as usize] = true;
                }
            }
            let mut i = 0;
            points.retain(|_| {
                i += 1;
                in_face[i - 1]
            });
        }
        tried.extend(
            extra
                .iter()
                .filter_map(|p| Some((patch[p.triangle as usize], p.position(mesh)?))),
        );
        points.extend(extra);
        without_small_patches(patch, points);
        graph = build(points, restarts)?;
    }
    if restarts == 0 && graph.stats().closed_mismatch > 0 {
        graph = build(points, MAX_REPAIR_RESTARTS)?;
    }
    // Then the flips: the graph a texture state rebuilds (with them) from these points.
    Ok((
        graph.with_flipped_chords(mesh, locator, patches, &input)?,
        spacing,
    ))
}

/// What the surface graph needs of the mesh alone, made before (or while) the points are
/// relaxed.
struct GraphPrep {
    locator: TriangleLocator,
    patches: Patches,
    /// The spacing the graph of the expected points will have, and the refinement to its
    /// target edge.
    warmed: Option<(f32, RefineCache)>,
}

impl GraphPrep {
    /// The locator and the patches; for the relaxation's `target`, also the first graph
    /// build's refinement, for the point count the relaxation will make (which the graph's
    /// spacing is taken from, whatever the fitting then drops or adds).
    fn new(mesh: &TriMesh, target: Option<&PointTarget>) -> GraphPrep {
        let (locator, patches) = rayon::join(|| TriangleLocator::new(mesh), || Patches::new(mesh));
        // The relaxation's own count: for a spacing, from the area summed as it sums it.
        let count = target.and_then(|t| t.count(mesh.areas().iter().map(|&a| a as f64).sum()));
        let warmed = count.filter(|&n| n > 0).map(|n| {
            let spacing = crate::hexagonal_spacing(mesh.total_area(), n);
            let mut cache = RefineCache::default();
            crate::graph::warm_refinement(&patches, spacing, n, &mut cache);
            (spacing, cache)
        });
        GraphPrep {
            locator,
            patches,
            warmed,
        }
    }
}

/// A new point for a graph edge: triangle, barycentrics and position.
type NewPoint = (u32, [f32; 3], Vec3);

/// New points for the graph edges longer than [`LONG_EDGE`] medians or whose chord leaves
/// the surface by more than [`CHORD_OFF`] medians (only edges longer than the median can:
/// a chord is never farther from the surface than half its length). None comes within a
/// sixth of a median of a graph point or of a point `tried` before on the same manifold
/// patch (`patch` of every triangle).
///
/// Everything is per patch: an edge's new point is the point nearest its middle on the
/// edge's own patch, and only points there crowd it. A duplicated shell, or a sheet
/// passing through, would otherwise take the new point (or crowd it out) while the edge
/// stays as it is.
fn points_for_bad_edges(
    mesh: &TriMesh,
    locator: &TriangleLocator,
    patch: &[u32],
    graph: &SurfaceGraph,
    tried: &[(u32, Vec3)],
) -> Vec<SurfacePoint> {
    use rayon::prelude::*;
    let pos = graph.mesh().positions();
    let Some((edges, median)) = crate::graph::edges_and_median(graph.mesh().faces(), pos) else {
        return Vec::new();
    };
    let length = |&(a, b): &(u32, u32)| pos[a as usize].distance(pos[b as usize]);
    let points = graph.points();
    let patch_of = |v: u32| patch[points[v as usize].triangle as usize];
    let surface_point = |p: Vec3, k: u32| {
        let (t, b) = locator.closest_among(mesh, p, |t| patch[t as usize] == k)?;
        let [x, y, z] = mesh.corners(t);
        Some((t, b, x * b[0] + y * b[1] + z * b[2]))
    };
    // (edge's surface point, found at an eighth only), in edge order.
    let wanted: Vec<(NewPoint, bool)> = edges
        .par_iter()
        .filter_map(|e| {
            let l = length(e);
            if l <= median {
                return None;
            }
            let (p, q) = (pos[e.0 as usize], pos[e.1 as usize]);
            let k = patch_of(e.0);
            let limit = CHORD_OFF * median;
            // Most edges hug the surface: where the surface comes so near the middle that
            // even the quarter points cannot pass the limit (see below), the edge is fine
            // without its closest point. The margin keeps the decision that of the exact
            // distances below despite rounding.
            let mid = p.lerp(q, 0.5);
            let margin = 1e-3 * median + 8.0 * f32::EPSILON * mid.abs().max_element();
            let sure = limit - 0.2501 * l - margin;
            if l <= LONG_EDGE * median
                && sure > 0.0
                && locator.within(mesh, mid, sure, |t| patch[t as usize] == k)
            {
                return None;
            }
            // Nor needs an edge whose sampled points (below) all pass threshold tests, far
            // cheaper than their closest points; the margin keeps it the same decision.
            let within = |s: f32| {
                locator.within(mesh, p.lerp(q, s), limit * (1.0 - 1e-4), |t| {
                    patch[t as usize] == k
                })
            };
            if l <= LONG_EDGE * median && [0.5, 0.25, 0.75, 0.375, 0.625].into_iter().all(within) {
                return None;
            }
            let middle = surface_point(p.lerp(q, 0.5), k);
            if l > LONG_EDGE * median {
                return middle.map(|x| (x, false));
            }
            let off = |s: f32| surface_point(p.lerp(q, s), k).map(|x| x.2.distance(p.lerp(q, s)));
            let off_middle = middle.map(|x| x.2.distance(p.lerp(q, 0.5)));
            // The distance to the surface changes no faster than the point moves, so the
            // quarter points can only be farther off than the middle by a quarter edge: where
            // even that stays below the limit, they need no query (most edges).
            let quarters_bound = off_middle.map_or(0.0, |d| d) + 0.2501 * l;
            let m = off_middle.unwrap_or(0.0);
            let (q1, q3) = if quarters_bound <= limit {
                (None, None)
            } else {
                (off(0.25), off(0.75))
            };
            let off = [q1, off_middle, q3]
                .into_iter()
                .flatten()
                .fold(0.0f32, f32::max);
            if off > limit {
                return middle.map(|x| (x, false));
            }
            // Between the samples a chord can bulge out by another eighth of its length
            // (the ends lie on the surface, so only the 3/8 and 5/8 points, beside the middle,
            // can pass the limit on an edge under 3 medians). Such an edge gets the surface
            // point nearest its farthest eighth: a point at the middle would leave a bulge
            // near one end as it is, and more such edges around it (checking eighths but
            // inserting at the middle ran away on beast). These are used only in a round
            // with nothing else to insert: once the middles and quarters are settled.
            let eighth = |near: Option<f32>, s: f32| {
                let bound = near.map_or(m, |d| d.min(m)) + 0.1251 * l;
                if bound <= limit {
                    return None;
                }
                let x = surface_point(p.lerp(q, s), k)?;
                let d = x.2.distance(p.lerp(q, s));
                (d > limit).then_some((d, x))
            };
            let far = match (eighth(q1, 0.375), eighth(q3, 0.625)) {
                (Some(a), Some(b)) => Some(if b.0 > a.0 { b.1 } else { a.1 }),
                (a, b) => a.or(b).map(|x| x.1),
            };
            far.map(|x| (x, true))
        })
        .collect();
    // Not within a sixth of a median of a point, old or new (a hashed grid of them).
    let near = median / 6.0;
    let cell = |p: Vec3| (p / near).floor().as_ivec3();
    let mut grid: std::collections::HashMap<(u32, glam::IVec3), Vec<Vec3>> =
        std::collections::HashMap::new();
    let graph_points = pos
        .iter()
        .enumerate()
        .map(|(v, &p)| (patch_of(v as u32), p));
    for (k, p) in graph_points.chain(tried.iter().copied()) {
        grid.entry((k, cell(p))).or_default().push(p);
    }
    let mut out = Vec::new();
    // The eighths' points only when no other point is left to insert.
    for eighths in [false, true] {
        if !out.is_empty() {
            break;
        }
        for &((triangle, bary, p), _) in wanted.iter().filter(|w| w.1 == eighths) {
            let (k, c) = (patch[triangle as usize], cell(p));
            let crowded = (-1..=1).any(|x| {
                (-1..=1).any(|y| {
                    (-1..=1).any(|z| {
                        grid.get(&(k, c + glam::IVec3::new(x, y, z)))
                            .is_some_and(|l| l.iter().any(|q| q.distance(p) < near))
                    })
                })
            });
            if !crowded {
                grid.entry((k, c)).or_default().push(p);
                out.push(SurfacePoint { triangle, bary });
            }
        }
    }
    out
}

/// Drops the points on manifold patches (`patch` of every triangle) holding fewer than
/// [`MIN_PATCH_POINTS`], unless that would leave none (step 1 of
/// [`graph_on_meshable_points`]).
fn without_small_patches(patch: &[u32], points: &mut Vec<SurfacePoint>) {
    let mut held = vec![0usize; patch.iter().map(|&p| p as usize + 1).max().unwrap_or(0)];
    for p in points.iter() {
        if let Some(&k) = patch.get(p.triangle as usize) {
            held[k as usize] += 1;
        }
    }
    let keep = |p: &SurfacePoint| {
        patch
            .get(p.triangle as usize)
            .is_none_or(|&k| held[k as usize] >= MIN_PATCH_POINTS)
    };
    if points.iter().any(|p| !keep(p)) && points.iter().any(keep) {
        points.retain(keep);
    }
}

/// Flat-only presets (their own mesh of Voronoi cells or point rows) have no surface version.
/// Smallest point spacing on a surface, in units of `√area`: about a million points.
pub const MIN_SPACING: f32 = 0.001;

fn check_surface_preset(preset: &PresetSpec) -> Result<()> {
    if preset.is_flat_only() {
        return Err(Error::InvalidParameter(
            "this preset builds its own flat mesh (voronoi cells or point rows) and has no surface version",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes;

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn a_state_rebuilds_the_same_texture() {
        assert_send_sync::<SurfaceTexture>();
        let mesh = test_shapes::icosphere(3.0, 3).weld().unwrap();
        let preset = Preset::builtin("giraffe").unwrap();
        let options = SurfaceOptions {
            seed: 5,
            points: Some(300),
            spacing: None,
        };
        let built = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
        let bytes = built.state(&preset).to_bytes();
        let loaded =
            SurfaceTexture::from_state(&TextureState::from_bytes(&bytes).unwrap()).unwrap();
        for t in (0..mesh.triangle_count() as u32).step_by(5) {
            let bary = [0.6, 0.3, 0.1];
            let a = built.evaluate(t, bary).unwrap();
            let b = loaded.evaluate(t, bary).unwrap();
            assert_eq!(a.colour, b.colour);
            assert_eq!(a.field.to_bits(), b.field.to_bits());
            // A point in space finds the same surface point.
            let [p, q, r] = mesh.corners(t);
            let c = loaded.evaluate_point(p * 0.6 + q * 0.3 + r * 0.1).unwrap();
            assert!(
                (c.field - a.field).abs() < 1e-4,
                "{} vs {}",
                c.field,
                a.field
            );
        }
    }

    /// Where the fitting changes the point count (points dropped on crumbs, added on
    /// thin parts) and step 5 flips chords, the state's spacing, not its point count's,
    /// rebuilds the baked graph; a format-1 state (no spacing) still loads.
    #[test]
    fn a_fitted_state_rebuilds_the_same_graph() {
        let preset = Preset::builtin("giraffe").unwrap();
        // Every defect of the messy corpus at once, as `tests/messy.rs` builds it; at these
        // counts step 5 flips a chord or two on the torus.
        let cases = [
            (sdf_corpus::soup::icosphere(1.0, 4), 1500, 11),
            (sdf_corpus::soup::torus(2.0, 0.7, 96, 48), 1300, 3),
        ];
        let mut flipped = 0;
        for (clean, points, seed) in cases {
            let spacing = (2.0 * clean.area() / (3f64.sqrt() * points as f64)).sqrt() as f32;
            let soup = sdf_corpus::defects::everything(&clean, seed, spacing);
            let mesh = TriMesh::new(&soup.positions, &soup.triangles).unwrap();
            let options = SurfaceOptions {
                seed: 1,
                points: Some(points),
                spacing: None,
            };
            let built = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
            flipped += built.graph().stats().flipped_chords;
            let state = built.state(&preset);
            let spacing = state.spacing.unwrap();
            let of_count = crate::hexagonal_spacing(mesh.total_area(), state.points.len());
            assert_ne!(spacing, of_count);
            let loaded =
                SurfaceTexture::from_state(&TextureState::from_bytes(&state.to_bytes()).unwrap())
                    .unwrap();
            assert_eq!(built.graph().mesh().faces(), loaded.graph().mesh().faces());
            assert_eq!(built.graph().owners(), loaded.graph().owners());
            assert_eq!(built.graph().stats(), loaded.graph().stats());
            assert_eq!(loaded.state_note(), None, "baked with this build's steps");
            let old = TextureState {
                spacing: None,
                revision: None,
                ..state
            };
            let from_old = SurfaceTexture::from_state(&old).unwrap();
            assert!(from_old.state_note().is_some(), "an older state is noted");
        }
        assert!(flipped > 0, "the cases test rebuilding flipped chords");
    }

    #[test]
    fn batched_evaluation_gives_each_point_its_own_answer() {
        let mesh = test_shapes::torus(2.0, 0.7, 48, 24).weld().unwrap();
        let preset = Preset::builtin("zebra").unwrap();
        let options = SurfaceOptions {
            seed: 2,
            points: Some(600),
            spacing: None,
        };
        let tex = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
        let queries: Vec<(u32, [f32; 3])> = (0..mesh.triangle_count() as u32)
            .flat_map(|t| [(t, [0.2, 0.3, 0.5]), (t, [0.9, 0.05, 0.05])])
            .collect();
        let mut out = vec![None; queries.len()];
        tex.evaluate_many(&queries, &mut out);
        for (&(t, b), got) in queries.iter().zip(&out) {
            let want = tex.evaluate(t, b);
            assert_eq!(got.map(|s| s.colour), want.map(|s| s.colour));
            assert_eq!(
                got.map(|s| s.field.to_bits()),
                want.map(|s| s.field.to_bits())
            );
        }
    }

    #[test]
    fn inconsistent_states_are_errors() {
        let mesh = test_shapes::icosphere(1.0, 2).weld().unwrap();
        let preset = Preset::builtin("leopard").unwrap();
        let options = SurfaceOptions {
            seed: 1,
            points: Some(100),
            spacing: None,
        };
        let built = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
        let mut state = built.state(&preset);
        state.points[3].0 = 1_000_000;
        assert!(matches!(
            SurfaceTexture::from_state(&state),
            Err(Error::PointOutOfRange { point: 3, .. })
        ));
        let mut state = built.state(&preset);
        state.preset_toml = "labels = 3".into();
        assert!(matches!(
            SurfaceTexture::from_state(&state),
            Err(Error::State(_))
        ));
    }
}
