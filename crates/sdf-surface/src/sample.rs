//! Random points on a surface by area, and how many points a hexagonal packing puts on an
//! area: the one sampler and the one spacing–count relation of the crate.

use rand::Rng;

use crate::mesh::TriMesh;
use crate::surface::SurfacePoint;

/// Draws points uniformly by (weighted) area over a set of triangles: a triangle by its share
/// of the weight, then a uniform place within it.
pub(crate) struct AreaSampler {
    /// The triangles drawn from, or `None` for all of the mesh's, in index order.
    triangles: Option<Vec<u32>>,
    /// Cumulative weight over `triangles` (zero-weight ones add nothing and are never drawn).
    cdf: Vec<f64>,
    /// Where to look in `cdf` (see [`Guide`]).
    guide: Guide,
}

/// A guide table over a cumulative weight (the cutpoint method of Chen and Asau, 1974):
/// `starts[b]` is about where bucket `b` of `[0, total)` begins in the `cdf`, so that a draw
/// searches a bucket's few entries instead of bisecting the whole `cdf` (tens of thousands
/// of scattered reads). Each lookup checks that its bucket holds the answer and falls back to
/// bisection where rounding put it just outside: the same triangle as bisection, always.
struct Guide {
    /// Buckets per unit weight.
    scale: f64,
    /// One more entry than buckets, the last being the `cdf` length.
    starts: Vec<u32>,
}

impl Guide {
    fn new(cdf: &[f64]) -> Self {
        let total = cdf.last().copied().unwrap_or(0.0);
        let buckets = cdf.len().max(1);
        let scale = if total > 0.0 {
            buckets as f64 / total
        } else {
            0.0
        };
        let mut starts = Vec::with_capacity(buckets + 1);
        let mut k = 0;
        for b in 0..buckets {
            let lo = b as f64 / scale;
            while k < cdf.len() && cdf[k] <= lo {
                k += 1;
            }
            starts.push(k as u32);
        }
        starts.push(cdf.len() as u32);
        Self { scale, starts }
    }

    /// `cdf.partition_point(|&c| c <= x)`.
    #[inline]
    fn partition_point(&self, cdf: &[f64], x: f64) -> usize {
        let b = ((x * self.scale) as usize).min(self.starts.len() - 2);
        let (lo, hi) = (self.starts[b] as usize, self.starts[b + 1] as usize);
        if (lo == 0 || cdf[lo - 1] <= x) && (hi == cdf.len() || cdf[hi] > x) {
            lo + cdf[lo..hi].partition_point(|&c| c <= x)
        } else {
            cdf.partition_point(|&c| c <= x)
        }
    }
}

impl AreaSampler {
    /// By area over the triangles of the components `include` accepts.
    pub(crate) fn new(mesh: &TriMesh, include: impl Fn(u32) -> bool) -> Self {
        let components = mesh.components();
        let mut acc = 0.0f64;
        let cdf = mesh
            .areas()
            .iter()
            .enumerate()
            .map(|(t, &a)| {
                if include(components[t]) {
                    acc += a as f64;
                }
                acc
            })
            .collect();
        Self::from_cdf(None, cdf)
    }

    /// By `weight` (non-negative) over `triangles`.
    pub(crate) fn weighted(triangles: Vec<u32>, weight: impl Fn(u32) -> f64) -> Self {
        let mut acc = 0.0f64;
        let cdf = triangles
            .iter()
            .map(|&t| {
                acc += weight(t);
                acc
            })
            .collect();
        Self::from_cdf(Some(triangles), cdf)
    }

    fn from_cdf(triangles: Option<Vec<u32>>, cdf: Vec<f64>) -> Self {
        Self {
            triangles,
            guide: Guide::new(&cdf),
            cdf,
        }
    }

    /// One sampler per component of `mesh`, by `weight` (non-negative) over its triangles.
    pub(crate) fn per_component(mesh: &TriMesh, weight: impl Fn(u32) -> f64) -> Vec<Self> {
        let mut by_component: Vec<Vec<u32>> = vec![Vec::new(); mesh.component_areas().len()];
        for (t, &c) in mesh.components().iter().enumerate() {
            by_component[c as usize].push(t as u32);
        }
        by_component
            .into_iter()
            .map(|triangles| Self::weighted(triangles, &weight))
            .collect()
    }

    /// Total weight (the area of the accepted triangles for [`AreaSampler::new`]).
    pub(crate) fn area(&self) -> f64 {
        self.cdf.last().copied().unwrap_or(0.0)
    }

    /// Draws from the generator per [`AreaSampler::sample`] (one `f64`, two `f32`, each one
    /// step of a 64-bit generator), so that parallel runs can jump ahead to their start.
    pub(crate) const DRAWS: usize = 3;

    /// One point. The place in the triangle takes `√r₁` as the distance from the first
    /// corner (uniform over the area, with no rejection and a fixed number of draws).
    pub(crate) fn sample(&self, rng: &mut impl Rng) -> SurfacePoint {
        let triangle = self.triangle(rng);
        let (r1, r2) = (rng.random::<f32>(), rng.random::<f32>());
        let s = r1.sqrt();
        SurfacePoint {
            triangle,
            bary: [1.0 - s, s * (1.0 - r2), s * r2],
        }
    }

    /// One point as [`sample`](Self::sample) (the same triangle choice and draws), placed in
    /// the triangle by folding the unit square onto it instead: `(u, v)`, or `(1 − u, 1 − v)`
    /// when `u + v > 1`. Equally uniform. Only the relocation of crowded points uses it: the
    /// √r₁ form there changes the relaxed points of every model without a density, and on
    /// its fixed seed the giraffe test (`tests/relax.rs`) then misses the ρ target (0.55
    /// against 0.75), so the relocation keeps the places it has always drawn.
    pub(crate) fn sample_folded(&self, rng: &mut impl Rng) -> SurfacePoint {
        let triangle = self.triangle(rng);
        let (u, v): (f32, f32) = (rng.random(), rng.random());
        let (u, v) = if u + v > 1.0 {
            (1.0 - u, 1.0 - v)
        } else {
            (u, v)
        };
        SurfacePoint {
            triangle,
            bary: [1.0 - u - v, u, v],
        }
    }

    /// A triangle by its share of the weight (one draw).
    fn triangle(&self, rng: &mut impl Rng) -> u32 {
        let x = rng.random::<f64>() * self.area();
        // First triangle whose cumulative weight exceeds x (zero-weight ones never are).
        let k = self
            .guide
            .partition_point(&self.cdf, x)
            .min(self.cdf.len().saturating_sub(1));
        self.triangles.as_ref().map_or(k as u32, |t| t[k])
    }
}

/// Every vertex of the components `include` accepts, once: `(vertex, triangle, corner)` with
/// the first triangle that uses it and the vertex's corner index there.
pub(crate) fn vertex_corners(
    mesh: &TriMesh,
    include: impl Fn(u32) -> bool,
) -> Vec<(u32, u32, usize)> {
    let components = mesh.components();
    let mut seen = vec![false; mesh.positions().len()];
    let mut corners = Vec::new();
    for (t, tri) in mesh.triangles().iter().enumerate() {
        if !include(components[t]) {
            continue;
        }
        for (k, &v) in tri.iter().enumerate() {
            if !std::mem::replace(&mut seen[v as usize], true) {
                corners.push((v, t as u32, k));
            }
        }
    }
    corners
}

/// Area of one point's cell in a hexagonal packing of spacing 1: `√3/2 = √0.75`.
fn hexagonal_cell() -> f64 {
    0.75f64.sqrt()
}

/// How many points of spacing `spacing` cover `area` in hexagonal packing (each takes
/// √0.75 · spacing²): the count a spacing target asks for. The inverse of
/// [`hexagonal_spacing`].
pub fn hexagonal_count(area: f64, spacing: f64) -> usize {
    (area / (hexagonal_cell() * spacing.powi(2))).round() as usize
}

/// The spacing of `count` points in hexagonal packing on `area`, `√(2A / (√3 N))`: the
/// nearest-neighbour distance of a perfect packing. The inverse of [`hexagonal_count`].
pub fn hexagonal_spacing(area: f64, count: usize) -> f32 {
    (area / (hexagonal_cell() * count as f64)).sqrt() as f32
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    use super::*;

    /// The polish draws its probes in runs from jumped-ahead generators: that is the one
    /// sequence only if a sample takes exactly [`AreaSampler::DRAWS`] steps.
    #[test]
    fn samples_take_a_fixed_number_of_draws() {
        let mesh = crate::test_shapes::torus(1.0, 0.35, 24, 12).weld().unwrap();
        let sampler = AreaSampler::new(&mesh, |_| true);
        let mut one_by_one = Pcg64Mcg::seed_from_u64(5);
        let all: Vec<SurfacePoint> = (0..100).map(|_| sampler.sample(&mut one_by_one)).collect();
        for k in [0, 1, 37, 99] {
            let mut jumped = Pcg64Mcg::seed_from_u64(5);
            jumped.advance((AreaSampler::DRAWS * k) as u128);
            let p = sampler.sample(&mut jumped);
            assert_eq!((p.triangle, p.bary), (all[k].triangle, all[k].bary));
        }
    }

    /// The guide table finds the same triangle as bisecting the whole cumulative weight,
    /// for draws anywhere, exactly on its steps, and over runs of zero weight.
    #[test]
    fn the_guide_table_agrees_with_bisection() {
        use rand::Rng;
        let mut rng = Pcg64Mcg::seed_from_u64(9);
        for len in [0usize, 1, 2, 7, 1000] {
            let mut acc = 0.0;
            let cdf: Vec<f64> = (0..len)
                .map(|k| {
                    // Zero weights, a few huge ones, tiny ones.
                    acc += match k % 7 {
                        0 | 3 => 0.0,
                        5 => 1e3 * rng.random::<f64>(),
                        _ => 1e-6 + rng.random::<f64>(),
                    };
                    acc
                })
                .collect();
            let guide = Guide::new(&cdf);
            let total = cdf.last().copied().unwrap_or(0.0);
            let mut xs: Vec<f64> = (0..5000).map(|_| rng.random::<f64>() * total).collect();
            xs.extend(cdf.iter().copied());
            xs.extend(cdf.iter().map(|&c| c * (1.0 - f64::EPSILON)));
            xs.push(0.0);
            for x in xs {
                let want = cdf.partition_point(|&c| c <= x);
                assert_eq!(guide.partition_point(&cdf, x), want, "len {len}, x {x}");
            }
        }
    }

    /// A subset given by its triangles draws the same places as a filter over the whole mesh.
    #[test]
    fn a_weighted_subset_samples_like_a_filter() {
        let mut raw = crate::test_shapes::icosphere(1.0, 2);
        raw.append(&crate::test_shapes::torus(1.0, 0.3, 16, 8));
        let mesh = raw.weld().unwrap();
        let second: Vec<u32> = (0..mesh.triangle_count() as u32)
            .filter(|&t| mesh.components()[t as usize] == 1)
            .collect();
        let filtered = AreaSampler::new(&mesh, |c| c == 1);
        let listed = AreaSampler::weighted(second, |t| mesh.areas()[t as usize] as f64);
        assert_eq!(filtered.area(), listed.area());
        let (mut a, mut b) = (Pcg64Mcg::seed_from_u64(9), Pcg64Mcg::seed_from_u64(9));
        for _ in 0..1000 {
            assert_eq!(filtered.sample(&mut a), listed.sample(&mut b));
        }
    }

    /// Count and spacing are inverses, and the spacing is `√(2A / (√3 N))` bit for bit (the
    /// form the relaxation used before the two shared one function).
    #[test]
    fn hexagonal_count_and_spacing_are_inverse() {
        for (area, n) in [
            (1.0, 1000usize),
            (12.566, 2000),
            (3.7e-3, 17),
            (5e4, 123_457),
        ] {
            let s = hexagonal_spacing(area, n);
            assert_eq!(s, (2.0 * area / (3f64.sqrt() * n as f64)).sqrt() as f32);
            assert_eq!(
                hexagonal_count(area, s as f64).abs_diff(n) * 1000,
                0,
                "{area} {n}"
            );
        }
    }
}
