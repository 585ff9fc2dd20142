//! The messy-mesh corpus measured against the issue #14 targets: shared by `tests/messy.rs`
//! and `benches/messy.rs`. Every figure comes from `sdf_corpus::metrics`, which knows nothing
//! of the graph code.
#![allow(dead_code)] // the test and the bench use different parts

use sdf_corpus::{Defect, Soup, metrics, soup};
use sdf_surface::{SurfaceOptions, SurfaceTexture, TriMesh};
use std::fmt;
use std::time::{Duration, Instant};

/// One input of the corpus.
pub struct Case {
    /// Name for the tables.
    pub name: String,
    /// The raw soup.
    pub soup: Soup,
    /// Point count.
    pub points: usize,
}

/// Figures of one case against its targets.
pub struct Figures {
    pub name: String,
    pub points: usize,
    pub isolated: usize,
    pub hits: usize,
    pub samples: usize,
    pub edges: metrics::EdgeFigures,
    /// Closed manifold components checked, and how many had the input's topology.
    pub closed: usize,
    pub closed_ok: usize,
    pub time: Duration,
    /// Build time of an icosphere of the same area with the same point count.
    pub clean_time: Duration,
    /// The surface-graph stage alone (fitting rounds included; no relaxation, no labels),
    /// for the case and for the icosphere, each the best of its two builds.
    pub graph_time: Duration,
    pub clean_graph_time: Duration,
}

impl Figures {
    pub fn hit_rate(&self) -> f64 {
        self.hits as f64 / self.samples.max(1) as f64
    }

    pub fn graph_ratio(&self) -> f64 {
        self.graph_time.as_secs_f64() / self.clean_graph_time.as_secs_f64().max(1e-9)
    }

    pub fn time_ratio(&self) -> f64 {
        self.time.as_secs_f64() / self.clean_time.as_secs_f64().max(1e-9)
    }

    /// The targets this case misses, each with its figure.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.isolated > 0 {
            out.push(format!("{} isolated points", self.isolated));
        }
        if self.hits < self.samples {
            out.push(format!("hit rate {:.4} %", 100.0 * self.hit_rate()));
        }
        if self.edges.over_3x > 0 {
            out.push(format!(
                "{} edges over 3× median (longest {:.2}×)",
                self.edges.over_3x, self.edges.max_ratio
            ));
        }
        if self.edges.chords_over_half > 0 {
            out.push(format!(
                "{} chords leave the surface by over 0.5 median (up to {:.2})",
                self.edges.chords_over_half, self.edges.max_chord
            ));
        }
        if self.closed_ok < self.closed {
            out.push(format!(
                "topology of {} of {} closed components differs",
                self.closed - self.closed_ok,
                self.closed
            ));
        }
        // Below 50 ms timing noise dominates; the ratio is reported all the same.
        if self.time_ratio() > 2.0 && self.time > Duration::from_millis(50) {
            out.push(format!("{:.2}× the clean time", self.time_ratio()));
        }
        out
    }
}

impl fmt::Display for Figures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "| {} | {} | {} | {:.3} | {:.2} | {} | {:.2} | {} | {}/{} | {:.0} ms | {:.2} | {:.0} ms | {:.2} |",
            self.name,
            self.points,
            self.isolated,
            100.0 * self.hit_rate(),
            self.edges.max_ratio,
            self.edges.over_3x,
            self.edges.max_chord,
            self.edges.chords_over_half,
            self.closed_ok,
            self.closed,
            self.time.as_secs_f64() * 1e3,
            self.time_ratio(),
            self.graph_time.as_secs_f64() * 1e3,
            self.graph_ratio()
        )
    }
}

/// Header of the table [`Figures`] rows print into.
pub const HEADER: &str = "| input | points | isolated | hit % | longest / median | > 3× | chord / median | > 0.5 | closed ok | build | × clean | graph | graph × clean |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|";

/// The preset every case is textured with (any surface preset would do: the figures are
/// about the graph).
pub fn preset() -> sdf_core::PresetSpec {
    sdf_core::Preset::builtin("random-binary")
        .unwrap()
        .spec()
        .unwrap()
}

/// The surface-graph stage of a build.
fn graph_stage(t: &sdf_surface::Result<SurfaceTexture>) -> Duration {
    t.as_ref()
        .ok()
        .and_then(|t| t.stage_times().iter().find(|s| s.0 == "surface graph"))
        .map_or(Duration::MAX, |s| s.1)
}

/// Builds the texture of `points` points on `mesh`, timed.
pub fn build(mesh: &TriMesh, points: usize) -> (sdf_surface::Result<SurfaceTexture>, Duration) {
    let options = SurfaceOptions {
        seed: 1,
        points: Some(points),
        spacing: None,
    };
    let start = Instant::now();
    let t = SurfaceTexture::build(mesh, &preset(), &options);
    (t, start.elapsed())
}

/// The clean reference for a case: an icosphere of the same area; build and graph times.
pub fn clean_time(area: f64, points: usize) -> (Duration, Duration) {
    let r = (area / (4.0 * std::f64::consts::PI)).sqrt() as f32;
    let s = soup::icosphere(r, 5);
    let mesh = TriMesh::new(&s.positions, &s.triangles).unwrap();
    // The best of two, as for the case itself.
    let runs: Vec<_> = (0..2)
        .map(|_| {
            let (t, d) = build(&mesh, points);
            (d, graph_stage(&t))
        })
        .collect();
    (
        runs.iter().map(|r| r.0).min().unwrap_or_default(),
        runs.iter().map(|r| r.1).min().unwrap_or_default(),
    )
}

/// Measures one case. `samples` area-uniform points test the hit rate. `Err` with the
/// message when the build fails.
pub fn measure(case: &Case, samples: usize) -> Result<Figures, String> {
    let mesh = TriMesh::new(&case.soup.positions, &case.soup.triangles).expect("welds");
    let (texture, t1) = build(&mesh, case.points);
    let first_graph = graph_stage(&texture);
    let texture = texture.map_err(|e| format!("{}: the build fails: {e}", case.name))?;
    let second = build(&mesh, case.points);
    let time = t1.min(second.1);
    let graph_time = first_graph.min(graph_stage(&second.0));
    let welded = Soup {
        positions: mesh.positions().to_vec(),
        triangles: mesh.triangles().to_vec(),
    };
    let graph = texture.graph();
    let faces = graph.mesh().faces();
    let points = graph.points();
    if std::env::var("SDF_MESSY_HASH").is_ok_and(|v| v == "1") {
        eprintln!("HASH {}: {:016x}", case.name, graph_hash(graph));
    }
    let isolated = metrics::isolated_points(points.len(), faces);
    let queries = metrics::area_uniform_samples(&welded, samples, 7);
    let mut out = vec![None; queries.len()];
    texture.evaluate_many(&queries, &mut out);
    let hits = out
        .iter()
        .filter(|s| s.is_some_and(|s| s.colour.iter().all(|c| c.is_finite())))
        .count();
    let spacing = (2.0 * mesh.total_area() / (3f64.sqrt() * points.len() as f64)).sqrt() as f32;
    let distance = metrics::SurfaceDistance::new(&welded, spacing);
    let edges = metrics::edge_figures(graph.mesh().positions(), faces, &distance, 7);
    let (clean_time, clean_graph_time) = clean_time(mesh.total_area(), case.points);
    let point_triangle: Vec<u32> = points.iter().map(|p| p.triangle).collect();
    // Components with fewer than 20 points are too small for a graph to have their genus
    // reliably; their coverage is what the hit rate checks.
    let topo = metrics::closed_topology(&welded, &point_triangle, faces, 20);
    let closed_ok = topo.iter().filter(|c| c.matches()).count();
    Ok(Figures {
        name: case.name.clone(),
        points: points.len(),
        isolated,
        hits,
        samples,
        edges,
        closed: topo.len(),
        closed_ok,
        time,
        clean_time,
        graph_time,
        clean_graph_time,
    })
}

/// FNV-1a over the graph's faces, its points (triangle and barycentric bits) and the
/// refined vertices' owners: equal hashes mean the same graph and the same pattern map
/// (`SDF_MESSY_HASH=1` prints it, to compare branches).
pub fn graph_hash(graph: &sdf_surface::SurfaceGraph) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for f in graph.mesh().faces() {
        f.iter().for_each(|&v| eat(v));
    }
    for p in graph.points() {
        eat(p.triangle);
        p.bary.iter().for_each(|b| eat(b.to_bits()));
    }
    graph.owners().iter().for_each(|&o| eat(o));
    h
}

/// The generated corpus: every defect on an icosphere and on a torus, and everything at
/// once, at `points` points.
pub fn generated(points: usize) -> Vec<Case> {
    let bases = [
        ("icosphere", soup::icosphere(1.0, 4)),
        ("torus", soup::torus(1.0, 0.4, 96, 36)),
    ];
    let mut cases = Vec::new();
    for (base, clean) in &bases {
        let spacing = (2.0 * clean.area() / (3f64.sqrt() * points as f64)).sqrt() as f32;
        cases.push(Case {
            name: format!("{base}, clean"),
            soup: clean.clone(),
            points,
        });
        for d in Defect::ALL {
            cases.push(Case {
                name: format!("{base}, {}", d.name()),
                soup: sdf_corpus::messy(clean, d, 11, spacing),
                points,
            });
        }
        cases.push(Case {
            name: format!("{base}, everything"),
            soup: sdf_corpus::defects::everything(clean, 11, spacing),
            points,
        });
    }
    cases
}

/// The shared models present, with point counts.
pub fn shared(scale: f32) -> Vec<Case> {
    let counts = [
        ("giraffe", 5000),
        ("fandisk", 4000),
        ("rocker-arm", 4000),
        ("ogre", 8000),
        ("beast", 8000),
        ("bunny", 5000),
        ("spot", 4000),
        ("suzanne", 2000),
    ];
    counts
        .iter()
        .filter_map(|&(name, n)| {
            sdf_corpus::models::load(name).map(|soup| Case {
                name: name.to_string(),
                soup,
                points: ((n as f32 * scale) as usize).max(200),
            })
        })
        .collect()
}
