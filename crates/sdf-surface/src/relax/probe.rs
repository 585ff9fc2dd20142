//! Probes: places on the surface where the polish looks for holes, drawn over the whole
//! surface or around the points that moved.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::mesh::TriMesh;
use crate::sample::{AreaSampler, vertex_corners};
use crate::surface::{SurfacePoint, position, smooth_normal, walk};

/// A place on the surface where holes are looked for: position, component, smooth normal,
/// and the place itself.
pub(super) type Probe = (Vec3, u32, Vec3, SurfacePoint);

/// The whole-surface probes of the polish's first rounds: random surface samples plus the
/// mesh vertices (tips and rims are where holes hide). The sampler and the vertex probes
/// depend only on the mesh, so they are made once per polish (on a million triangles they
/// cost more than the draws).
pub(super) struct SurfaceProbes {
    sampler: AreaSampler,
    /// Random samples per unit area.
    per_area: f64,
    vertices: Vec<Probe>,
}

impl SurfaceProbes {
    pub(super) fn new(mesh: &TriMesh, per_area: f64) -> Self {
        let vertices = vertex_corners(mesh, |_| true)
            .into_iter()
            .map(|(v, t, k)| {
                let mut bary = [0.0; 3];
                bary[k] = 1.0;
                (
                    mesh.positions()[v as usize],
                    mesh.components()[t as usize],
                    mesh.vertex_normals()[v as usize],
                    SurfacePoint { triangle: t, bary },
                )
            })
            .collect();
        Self {
            sampler: AreaSampler::new(mesh, |_| true),
            per_area,
            vertices,
        }
    }

    /// Fresh random surface samples, then the vertex probes.
    pub(super) fn draw(&self, mesh: &TriMesh, seed: u64) -> Probes<'_> {
        let sampler = &self.sampler;
        let count = (sampler.area() * self.per_area).ceil() as usize;
        let rng = Pcg64Mcg::seed_from_u64(seed ^ 0x686f_6c65_7072_6f62);
        // Drawn in parallel runs, each generator jumped ahead to where its run starts in the
        // one sequence (a sample takes exactly three draws): the same places as drawn one by
        // one.
        const RUN: usize = 8192;
        let drawn: Vec<SurfacePoint> = (0..count.div_ceil(RUN))
            .into_par_iter()
            .flat_map_iter(|run| {
                let mut rng = rng.clone();
                rng.advance((AreaSampler::DRAWS * run * RUN) as u128);
                let n = RUN.min(count - run * RUN);
                (0..n).map(move |_| sampler.sample(&mut rng))
            })
            .collect();
        // By triangle (a stable counting sort): the corners, and then the points near each
        // probe, are read nearly in memory order instead of at random.
        let mut start = vec![0usize; mesh.triangle_count() + 1];
        for p in &drawn {
            start[p.triangle as usize + 1] += 1;
        }
        for t in 0..mesh.triangle_count() {
            start[t + 1] += start[t];
        }
        let mut places = drawn.clone();
        for p in drawn {
            places[start[p.triangle as usize]] = p;
            start[p.triangle as usize] += 1;
        }
        Probes {
            places,
            vertices: &self.vertices,
        }
    }
}

/// A round's probes: places on the surface, whose probes are made as they are examined (a
/// whole-surface round has two dozen per point, most of them covered at once, so keeping
/// them all would cost more memory traffic than making them), then the vertex probes.
pub(super) struct Probes<'a> {
    places: Vec<SurfacePoint>,
    vertices: &'a [Probe],
}

impl Probes<'_> {
    pub(super) fn len(&self) -> usize {
        self.places.len() + self.vertices.len()
    }

    /// Probe `k`.
    #[inline]
    pub(super) fn get(&self, mesh: &TriMesh, k: usize) -> Probe {
        match self.places.get(k) {
            Some(p) => probe(mesh, p.triangle, p.bary),
            None => self.vertices[k - self.places.len()],
        }
    }
}

/// Probes around each of `centres`: `per_centre` random spots within `radius`, reached by
/// walking along the surface (so that needle triangles cost no more than others).
pub(super) fn probes_around(
    mesh: &TriMesh,
    centres: &[SurfacePoint],
    per_centre: usize,
    radius: f32,
    seed: u64,
) -> Probes<'static> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x6172_6f75_6e64);
    let offsets: Vec<[f32; 2]> = (0..centres.len() * per_centre)
        .map(|_| [rng.random::<f32>(), rng.random::<f32>()])
        .collect();
    let places = offsets
        .par_chunks(per_centre)
        .zip(centres)
        .flat_map_iter(|(offsets, c)| {
            let [a, b, _] = mesh.corners(c.triangle);
            let n = mesh.normals()[c.triangle as usize];
            let u = (b - a).normalize_or_zero();
            let v = n.cross(u);
            offsets.iter().map(move |&[r, phi]| {
                let (sin, cos) = (std::f32::consts::TAU * phi).sin_cos();
                let disp = (u * cos + v * sin) * (radius * r.sqrt());
                let (triangle, bary) = walk(mesh, c.triangle, c.bary, disp);
                SurfacePoint { triangle, bary }
            })
        })
        .collect();
    Probes {
        places,
        vertices: &[],
    }
}

/// The probe at a surface point.
fn probe(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Probe {
    (
        position(mesh, t, bary),
        mesh.components()[t as usize],
        smooth_normal(mesh, t, bary),
        SurfacePoint { triangle: t, bary },
    )
}
