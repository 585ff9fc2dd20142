//! Point distributions over the texture domain (thesis §4.5): Poisson disk (optionally with a
//! density map), uniform random, regular and sine-warped grids, rings, and a periodic domain.

use crate::error::{Error, Result};
use crate::maps::ScalarMap;
use crate::simd::trunc_small;
#[cfg(target_arch = "x86_64")]
use crate::simd::{self, sin_cos_series};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

/// Points of a flat texture. The first `n_canonical` are the real points; the rest are ghosts
/// (periodic copies, `canonical[i]` names the original) that make the mesh tile.
#[derive(Clone, Debug, Default)]
pub struct PointSet {
    /// Positions: canonical points first, then ghosts.
    pub points: Vec<Vec2>,
    /// A small tag per point: grid row for grids, ring number for ring points, else 0.
    pub tags: Vec<u32>,
    /// Ghost → original map (identity on canonical points).
    pub canonical: Vec<u32>,
    /// Number of canonical points.
    pub n_canonical: usize,
    /// Whether the set tiles the unit square.
    pub periodic: bool,
}

/// The area points are generated over: `[−margin, 1 + margin]²`, or the torus `[0,1)²` with
/// ghosts out to `margin` when periodic.
#[derive(Copy, Clone, Debug)]
pub struct Domain {
    /// Tile the unit square.
    pub periodic: bool,
    /// How far beyond the unit square points (or ghosts) extend, so the hull never shows.
    pub margin: f32,
}

impl Domain {
    fn bounds(&self) -> (Vec2, Vec2) {
        if self.periodic {
            (Vec2::ZERO, Vec2::ONE)
        } else {
            (Vec2::splat(-self.margin), Vec2::splat(1.0 + self.margin))
        }
    }
}

/// Largest point count a distribution may produce: beyond it the request is an error, not a
/// machine brought to its knees.
pub const MAX_POINTS: usize = 4_000_000;

fn check_count(n: f64) -> Result<()> {
    if n > MAX_POINTS as f64 {
        return Err(Error::param(
            "spacing",
            format!("would need about {n:.0} points, more than the limit of {MAX_POINTS}"),
        ));
    }
    Ok(())
}

/// Poisson-disk points (Bridson). With a density map `F ∈ [0,1]`, the local spacing is
/// `spacing · lerp(sparse, 1, F)`: dense where `F = 1`.
///
/// The domain is cut into horizontal stripes of grid rows, each at least one conflict radius
/// high. Even stripes are sampled first, in parallel: no two of them can conflict, since an
/// odd stripe lies between. Then the odd stripes, in parallel, each grown from the points its
/// neighbours left near its borders. Every stripe draws from its own generator seeded from
/// `rng`, so the points do not depend on the thread count.
pub fn poisson(
    domain: Domain,
    spacing: f32,
    density: Option<(&ScalarMap, f32)>,
    rng: &mut impl Rng,
) -> Result<Vec<Vec2>> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::param("spacing", "must be > 0"));
    }
    let sparse = density.map_or(1.0, |d| d.1);
    if !(sparse.is_finite() && (1.0..=20.0).contains(&sparse)) {
        return Err(Error::param("sparse", "must be between 1 and 20"));
    }
    let (lo, hi) = domain.bounds();
    let extent = hi - lo;
    // Wider, the sampler's grid is a single cell and its search reach, spacing / cell, sizes
    // a padded grid of reach² cells: terabytes for a spacing of a million.
    if spacing > extent.min_element() {
        return Err(Error::param(
            "spacing",
            format!(
                "must be at most the domain's side, {}, to leave more than one point",
                extent.min_element()
            ),
        ));
    }
    check_count((extent.x * extent.y) as f64 / (spacing as f64 * spacing as f64) * 0.8)?;
    let sampler = Bridson::new(domain, spacing, density);
    let stripes = sampler.stripes();
    let seeds: Vec<u64> = stripes.iter().map(|_| rng.random()).collect();
    let stripe = |k: usize, halo: &[Vec2]| {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seeds[k]);
        sampler.sample(stripes[k].clone(), halo, &mut rng)
    };
    let even: Vec<Vec<Vec2>> = (0..stripes.len())
        .into_par_iter()
        .step_by(2)
        .map(|k| stripe(k, &[]))
        .collect();
    let sampled_first: Vec<Vec2> = even.iter().flatten().copied().collect();
    let odd: Vec<Vec<Vec2>> = (1..stripes.len())
        .into_par_iter()
        .step_by(2)
        .map(|k| stripe(k, &sampled_first))
        .collect();
    let mut pts = Vec::with_capacity(sampled_first.len() + odd.iter().map(Vec::len).sum::<usize>());
    for k in 0..stripes.len() {
        pts.extend_from_slice(if k % 2 == 0 {
            &even[k / 2]
        } else {
            &odd[k / 2]
        });
    }
    Ok(pts)
}

/// Candidates drawn around each active point before it retires (Bridson's `k`).
const ATTEMPTS: usize = 30;

/// The sampling grid of [`poisson`] and the rules every stripe shares.
struct Bridson<'a> {
    domain: Domain,
    lo: Vec2,
    extent: Vec2,
    /// Cells no larger than spacing/√2, so that each holds at most one point.
    cell: Vec2,
    nx: usize,
    ny: usize,
    /// How many cells away a conflicting point may lie.
    reach: usize,
    spacing: f32,
    density: Option<(&'a ScalarMap, f32)>,
}

impl<'a> Bridson<'a> {
    fn new(domain: Domain, spacing: f32, density: Option<(&'a ScalarMap, f32)>) -> Self {
        let (lo, hi) = domain.bounds();
        let extent = hi - lo;
        let r_max = spacing * density.map_or(1.0, |d| d.1);
        let nx = ((extent.x * std::f32::consts::SQRT_2 / spacing).ceil() as usize).max(1);
        let ny = ((extent.y * std::f32::consts::SQRT_2 / spacing).ceil() as usize).max(1);
        let cell = Vec2::new(extent.x / nx as f32, extent.y / ny as f32);
        let reach = ((r_max / cell.x.min(cell.y)).ceil() as usize).max(1);
        Bridson {
            domain,
            lo,
            extent,
            cell,
            nx,
            ny,
            reach,
            spacing,
            density,
        }
    }

    /// Row ranges of the stripes: four (two per phase, and each border costs the retiring of
    /// the points beside it), fewer where the grid is small, each at least `reach` rows high
    /// (so that a stripe's conflicts lie within its neighbours), an even number when periodic
    /// (so that the last, odd, stripe borders the first, even one).
    fn stripes(&self) -> Vec<std::ops::Range<usize>> {
        let mut n = (self.ny / self.reach.max(4)).clamp(1, 4);
        if self.domain.periodic && n % 2 == 1 {
            n -= 1;
        }
        let n = n.max(1);
        (0..n)
            .map(|k| k * self.ny / n..(k + 1) * self.ny / n)
            .collect()
    }

    /// Local conflict radius at `p`.
    fn radius(&self, p: Vec2) -> f32 {
        match self.density {
            Some((map, sparse)) => self.spacing * (sparse + (1.0 - sparse) * map.sample(p)),
            None => self.spacing,
        }
    }

    /// The cell of `p`, unclamped (halo copies lie outside the grid).
    fn cell_of(&self, p: Vec2) -> (i64, i64) {
        let c = (p - self.lo) / self.cell;
        (floor_i64(c.x), floor_i64(c.y))
    }

    /// Bridson's sampling of the grid rows `rows`, with `others` (points of other stripes)
    /// as fixed neighbours and as the first active points. Returns the stripe's new points.
    fn sample(
        &self,
        rows: std::ops::Range<usize>,
        others: &[Vec2],
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> Vec<Vec2> {
        // Draw from a local copy, handed back at the end: through the reference, every draw
        // wrote the state back to memory (a panic could have observed it).
        let mut local = rng.clone();
        let r = &mut local;
        // One copy of the loop per case, so that the per-candidate tests of the spacing and
        // domain kinds fold away.
        let pts = match (self.density.is_none(), self.domain.periodic) {
            (true, false) => self.sample_with::<true, false>(rows, others, r),
            (true, true) => self.sample_with::<true, true>(rows, others, r),
            (false, false) => self.sample_with::<false, false>(rows, others, r),
            (false, true) => self.sample_with::<false, true>(rows, others, r),
        };
        *rng = local;
        pts
    }

    /// [`Bridson::sample`] for constant spacing (`CONSTANT`, no density map) or not, on a
    /// periodic domain or not.
    fn sample_with<const CONSTANT: bool, const PERIODIC: bool>(
        &self,
        rows: std::ops::Range<usize>,
        others: &[Vec2],
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> Vec<Vec2> {
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let (r0, r1) = (rows.start as i64, rows.end as i64);
        let whole = r0 == 0 && r1 == ny;
        let periodic = PERIODIC;
        // Cells of the stripe with `pad` cells all round, positions stored in place and
        // infinitely far where empty, so that the search needs no bounds tests. Neighbours
        // across a periodic border are stored as shifted copies, so it needs no wrapping.
        // x and y are kept apart (plus `LANES − 1` cells of tail) so that `Probe` can test
        // four neighbouring cells of a row at once.
        let pad = self.reach as i64;
        let stride = nx + 2 * pad;
        let cells = (stride * (r1 - r0 + 2 * pad)) as usize;
        let mut xs = vec![f32::INFINITY; cells + LANES - 1];
        let mut ys = vec![f32::INFINITY; cells + LANES - 1];
        let base = (pad - r0) * stride + pad;
        let slot = |cx: i64, cy: i64| (cy * stride + cx + base) as usize;
        let inside =
            |cx: i64, cy: i64| (-pad..nx + pad).contains(&cx) && (r0 - pad..r1 + pad).contains(&cy);
        let wraps = |n: i64| {
            let k = if periodic { pad / n + 1 } else { 0 };
            -k..=k
        };
        // Stores `p` (in cell `c`) and every periodic copy of it that falls in the padding.
        let store =
            |xs: &mut Vec<f32>, ys: &mut Vec<f32>, p: Vec2, (cx, cy): (i64, i64), wrap_y: bool| {
                for sy in if wrap_y { wraps(ny) } else { 0..=0 } {
                    for sx in wraps(nx) {
                        let (gx, gy) = (cx + sx * nx, cy + sy * ny);
                        if inside(gx, gy) {
                            let shift = Vec2::new(sx as f32, sy as f32) * self.extent;
                            let v = p + shift;
                            let i = slot(gx, gy);
                            xs[i] = v.x;
                            ys[i] = v.y;
                        }
                    }
                }
            };
        let mut active: Vec<Vec2> = Vec::new();
        // Other stripes' points near this one, with their periodic copies across the
        // vertical border (a single stripe borders itself there instead).
        for &p in others {
            let (cx, cy) = self.cell_of(p);
            let (cx, cy) = (cx.clamp(0, nx - 1), cy.clamp(0, ny - 1));
            for sy in wraps(ny) {
                let gy = cy + sy * ny;
                if (r0 - pad..r1 + pad).contains(&gy) && !(r0..r1).contains(&gy) {
                    let q = p + Vec2::new(0.0, sy as f32 * self.extent.y);
                    store(&mut xs, &mut ys, q, (cx, gy), false);
                    active.push(q);
                }
            }
        }
        let spacing2 = self.spacing * self.spacing;
        let s = stride as isize;
        let w = 2 * pad as usize + 1;
        // The `w × w` cells within reach are searched as runs of `LANES` cells along a row,
        // each given by its first cell's offset from the centre and the mask of its lanes
        // that count. First the nearest cells, the 3×3 (and a fourth column when it is
        // within reach): that is where a rejected candidate's conflict almost always lies,
        // so most searches end there.
        let near_mask = if w < LANES { 0b0111 } else { ALL_LANES };
        let near_row = |dy: isize| dy * s - 1;
        // Then the rest, each cell once: runs start every `LANES` cells, the last of a row
        // early enough not to read past the reach (it overlaps the one before).
        let mut covered = vec![false; w * w];
        for dy in 0..3 {
            for dx in 0..near_mask.count_ones() as usize {
                covered[(pad as usize - 1 + dy) * w + pad as usize - 1 + dx] = true;
            }
        }
        let mut block: Vec<(isize, u32)> = Vec::new();
        let mut starts: Vec<usize> = (0..=w.saturating_sub(LANES)).step_by(LANES).collect();
        if w > LANES && starts[starts.len() - 1] + LANES < w {
            starts.push(w - LANES);
        }
        for dy in 0..w {
            for &dx in &starts {
                let mut mask = 0;
                for j in 0..LANES.min(w) {
                    if !std::mem::replace(&mut covered[dy * w + dx + j], true) {
                        mask |= 1 << j;
                    }
                }
                if mask != 0 {
                    block.push((
                        (dy as isize - pad as isize) * s + dx as isize - pad as isize,
                        mask,
                    ));
                }
            }
        }
        // SAFETY (for `Probe::run` and `Probe::occupied` below): `centre` is a cell of the
        // stripe (cx in 0..nx, cy in r0..r1), with `pad` cells of padding all round, so
        // centre ± (pad·stride + pad) lie in the grid. Every run reads cells centre +
        // dy·stride + dx with |dy| ≤ pad and |dx| ≤ pad, but for a masked-off lane at
        // dx = 2 when pad = 1, which is at most one cell past the grid, in the tail. Hence
        // i + LANES ≤ cells + LANES − 1 = xs.len() = ys.len().
        let fits_constant = |xs: &[f32], ys: &[f32], q: Vec2, centre: usize| {
            let centre = centre as isize;
            let probe = Probe::new(q, spacing2);
            let run = |o: isize| unsafe { probe.run(xs, ys, (centre + o) as usize) };
            // The centre row on its own first: it holds most conflicts.
            if run(near_row(0)) & near_mask != 0 {
                return false;
            }
            let near = (run(near_row(-1)) | run(near_row(1))) & near_mask;
            near == 0 && !block.iter().any(|&(o, m)| run(o) & m != 0)
        };
        // Variable spacing: the map is sampled only at the occupied cells.
        let fits_variable = |xs: &[f32], ys: &[f32], q: Vec2, centre: usize| {
            let centre = centre as isize;
            let rq = self.radius(q);
            let run = |o: isize, m: u32| {
                let i = (centre + o) as usize;
                let mut bits = unsafe { Probe::occupied(xs, i) } & m;
                while bits != 0 {
                    let p = i + bits.trailing_zeros() as usize;
                    let p = Vec2::new(xs[p], ys[p]);
                    let r = 0.5 * (rq + self.radius(p));
                    if (q - p).length_squared() < r * r {
                        return true;
                    }
                    bits &= bits - 1;
                }
                false
            };
            let near = (-1..=1).any(|dy| run(near_row(dy), near_mask));
            !near && !block.iter().any(|&(o, m)| run(o, m))
        };
        let mut pts: Vec<Vec2> = Vec::new();
        let y0 = self.lo.y + r0 as f32 * self.cell.y;
        let h = (r1 - r0) as f32 * self.cell.y;
        if active.is_empty() {
            let first = Vec2::new(
                self.lo.x + rng.random::<f32>() * self.extent.x,
                y0 + rng.random::<f32>() * h,
            );
            let (cx, cy) = self.cell_of(first);
            let c = (cx.clamp(0, nx - 1), cy.clamp(r0, r1 - 1));
            store(&mut xs, &mut ys, first, c, whole);
            pts.push(first);
            active.push(first);
        }
        // The stripe's cells as floats, for testing a candidate's cell without `floor`.
        let (nx_f, r0_f, r1_f) = (nx as f32, r0 as f32, r1 as f32);
        while !active.is_empty() {
            let k = rng.random_range(0..active.len());
            let p = active[k];
            let rp = self.radius(p);
            let mut placed = false;
            for _ in 0..ATTEMPTS {
                let mut q =
                    p + unit_vector(rng.random::<f32>()) * (rp * (1.0 + rng.random::<f32>()));
                if periodic {
                    // rem_euclid may round up to the extent itself.
                    let wrap =
                        |v: f32, lo: f32, e: f32| (lo + wrap_period(v - lo, e)).min(lo + e - 1e-7);
                    q.x = wrap(q.x, self.lo.x, self.extent.x);
                    if whole {
                        q.y = wrap(q.y, self.lo.y, self.extent.y);
                    }
                } else if q.x < self.lo.x || q.x >= self.lo.x + self.extent.x {
                    continue;
                }
                // The cell of `q` if it lies in the stripe, as `cell_of` would find it: for
                // integers a ≤ b, a ≤ floor(v) < b exactly when a ≤ v < b, so the floats
                // decide (nx and the rows are far below 2²⁴, hence exact as f32). c.x ≥ 0
                // needs no test: q.x ≥ lo.x by now, or is NaN (then c.x < nx fails).
                let c = (q - self.lo) / self.cell;
                let (cx, cy) = if c.x < nx_f && c.y >= r0_f && c.y < r1_f {
                    debug_assert!(c.x >= 0.0);
                    // Non-negative, so truncation is floor; and far below 2³¹.
                    (
                        trunc_small(c.x) as u32 as i64,
                        trunc_small(c.y) as u32 as i64,
                    )
                } else if !(c.x.is_nan() || c.y.is_nan()) {
                    continue;
                } else {
                    // NaN (only from a density map giving NaN): `floor_i64` maps it to 0.
                    let (cx, cy) = (floor_i64(c.x), floor_i64(c.y));
                    if !(r0..r1).contains(&cy) || !(0..nx).contains(&cx) {
                        continue;
                    }
                    (cx, cy)
                };
                let fits = if CONSTANT {
                    fits_constant(&xs, &ys, q, slot(cx, cy))
                } else {
                    fits_variable(&xs, &ys, q, slot(cx, cy))
                };
                if fits {
                    store(&mut xs, &mut ys, q, (cx, cy), whole);
                    pts.push(q);
                    active.push(q);
                    placed = true;
                    break;
                }
            }
            if !placed {
                active.swap_remove(k);
            }
        }
        pts
    }
}

/// Cells [`Probe::run`] tests at once: one SSE2 register of f32.
const LANES: usize = 4;
const ALL_LANES: u32 = (1 << LANES) - 1;

/// A candidate `q` and the squared distance `r2` below which a stored point conflicts.
#[derive(Copy, Clone)]
struct Probe {
    q: Vec2,
    r2: f32,
}

impl Probe {
    fn new(q: Vec2, r2: f32) -> Self {
        Probe { q, r2 }
    }

    /// Bit `j` set when cell `i + j` (`j < LANES`) holds a point nearer than √r2, by the
    /// same arithmetic as `(q − p).length_squared() < r2`: `dx·dx + dy·dy`, in that order.
    ///
    /// # Safety
    /// `i + LANES ≤ xs.len()` and `i + LANES ≤ ys.len()`.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn run(&self, xs: &[f32], ys: &[f32], i: usize) -> u32 {
        debug_assert!(i + LANES <= xs.len() && i + LANES <= ys.len());
        // SAFETY: in bounds by the caller's promise.
        unsafe { simd::near4(self.q, self.r2, xs, ys, i) }
    }

    /// Bit `j` set when cell `i + j` (`j < LANES`) holds a point (a finite x).
    ///
    /// # Safety
    /// `i + LANES ≤ xs.len()`.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn occupied(xs: &[f32], i: usize) -> u32 {
        debug_assert!(i + LANES <= xs.len());
        // SAFETY: in bounds by the caller's promise.
        unsafe { simd::occupied4(xs, i) }
    }

    /// Portable `occupied`.
    ///
    /// # Safety
    /// None needed (bounds are checked); `unsafe` only to match the x86_64 version.
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    unsafe fn occupied(xs: &[f32], i: usize) -> u32 {
        (0..LANES).fold(0, |m, j| m | (xs[i + j].is_finite() as u32) << j)
    }

    /// Portable `run`.
    ///
    /// # Safety
    /// None needed (bounds are checked); `unsafe` only to match the x86_64 version.
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    unsafe fn run(&self, xs: &[f32], ys: &[f32], i: usize) -> u32 {
        (0..LANES).fold(0, |m, j| {
            let p = Vec2::new(xs[i + j], ys[i + j]);
            m | (((self.q - p).length_squared() < self.r2) as u32) << j
        })
    }
}

/// `x.floor() as i64` without a call to `floorf` (the baseline target has no rounding
/// instruction).
#[inline]
fn floor_i64(x: f32) -> i64 {
    let t = x as i64;
    t - (x < t as f32) as i64
}

/// The unit vector at `turns · 2π` (`turns` in [0, 1)), from short polynomials on an eighth
/// of the circle (error below 1e-6; `sin_cos` was a sixth of the sampler's time).
#[inline]
fn unit_vector(turns: f32) -> Vec2 {
    let t = turns * 4.0;
    let quadrant = trunc_small(t); // turns ≥ 0: truncation is floor.
    // Angle from the quadrant's middle, in [−π/4, π/4).
    let a = (t - quadrant as f32 - 0.5) * std::f32::consts::FRAC_PI_2;
    let (sin, cos) = sin_cos_series(a);
    // Rotate by the quadrant's middle: 45° then whole quarter turns.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    #[cfg(not(target_arch = "x86_64"))]
    {
        let v = Vec2::new(h * (cos - sin), h * (cos + sin));
        match quadrant & 3 {
            0 => v,
            1 => v.perp(),
            2 => -v,
            _ => -v.perp(),
        }
    }
    // The same without a branch (on a random quadrant, mispredicted three times in four):
    // swapping x and y, as perp does, is negating sin (cos − (−sin) = cos + sin exactly),
    // and negating is flipping the sign bit, so the quadrant only picks sign masks.
    #[cfg(target_arch = "x86_64")]
    {
        simd::rotate_by_quadrant(h, sin, cos, (quadrant & 3) as usize)
    }
}

/// The Taylor series of `(sin a, cos a)` to a⁷ and a⁸, by Horner's rule in a².
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn sin_cos_series(a: f32) -> (f32, f32) {
    let a2 = a * a;
    let sin = a * (1.0 + a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0))));
    let cos = 1.0 + a2 * (-0.5 + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40320.0))));
    (sin, cos)
}

/// `v.rem_euclid(e)`, without `fmodf` when `v` lies within one period of `[0, e)` (as every
/// candidate of a periodic set does): there it is exactly `v + e`, `v` or `v − e` (the
/// subtraction is exact by Sterbenz's lemma).
#[inline(always)]
fn wrap_period(v: f32, e: f32) -> f32 {
    if (0.0..e).contains(&v) {
        v
    } else if (-e..0.0).contains(&v) {
        v + e
    } else if v >= e && v < 2.0 * e {
        v - e
    } else {
        rem_euclid_out_of_line(v, e)
    }
}

#[inline(never)]
fn rem_euclid_out_of_line(v: f32, e: f32) -> f32 {
    v.rem_euclid(e)
}

/// `count` independent uniform points (not Poisson: clumps and gaps, thesis fig. 4.19a).
pub fn uniform(domain: Domain, count: usize, rng: &mut impl Rng) -> Result<Vec<Vec2>> {
    check_count(count as f64)?;
    let (lo, hi) = domain.bounds();
    Ok((0..count)
        .map(|_| lo + Vec2::new(rng.random::<f32>(), rng.random::<f32>()) * (hi - lo))
        .collect())
}

/// Regular grid with spacing `spacing`, each point moved by up to `jitter · spacing`.
/// Tags hold the row index.
pub fn grid(
    domain: Domain,
    spacing: f32,
    jitter: f32,
    rng: &mut impl Rng,
) -> Result<(Vec<Vec2>, Vec<u32>)> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::param("spacing", "must be > 0"));
    }
    crate::error::finite("jitter", jitter)?;
    let (lo, hi) = domain.bounds();
    // Periodic grids need a whole number of cells across the unit square.
    let step = if domain.periodic {
        1.0 / (1.0 / spacing).round().max(1.0)
    } else {
        spacing
    };
    let n = ((hi - lo) / step).ceil();
    check_count((n.x * n.y) as f64)?;
    let (mut pts, mut tags) = (Vec::new(), Vec::new());
    for j in 0..n.y as u32 {
        for i in 0..n.x as u32 {
            let off =
                Vec2::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * (jitter * step);
            let p = lo + Vec2::new(i as f32, j as f32) * step + off;
            pts.push(p);
            tags.push(j);
        }
    }
    Ok((pts, tags))
}

/// Rows of points for smooth stripes (thesis §5.4.2): columns `w` apart, row `n` at height
/// `h0 + step·n` above the previous, each row waving as `y + amplitude · sin(2π·freq·x)`.
/// Tags hold the row index, so "one label per row" is a labelling by tag.
pub fn sine_rows(
    domain: Domain,
    w: f32,
    h0: f32,
    step: f32,
    freq: f32,
    amplitude: f32,
) -> Result<(Vec<Vec2>, Vec<u32>)> {
    if !(w > 0.0 && h0 > 0.0 && h0 + step * 10.0 > 0.0) {
        return Err(Error::param(
            "rows",
            "column width and row heights must be > 0",
        ));
    }
    // Not finite, they make NaN points, which the triangulation rejects unclearly.
    crate::error::finite("frequency", freq)?;
    crate::error::finite("amplitude", amplitude)?;
    crate::error::finite("step", step)?;
    let (lo, hi) = domain.bounds();
    let cols = if domain.periodic {
        (1.0 / w).round().max(1.0) as usize
    } else {
        ((hi.x - lo.x) / w).ceil() as usize + 1
    };
    let wx = if domain.periodic {
        1.0 / cols as f32
    } else {
        w
    };
    let mut rows = Vec::new();
    let (mut y, mut n) = (lo.y, 0u32);
    while y < hi.y {
        rows.push(y);
        let h = (h0 + step * n as f32).max(0.2 * h0);
        y += h;
        n += 1;
        check_count((rows.len() * cols) as f64)?;
    }
    let (mut pts, mut tags) = (Vec::new(), Vec::new());
    for (j, &ry) in rows.iter().enumerate() {
        for i in 0..cols {
            // Alternate rows shift half a column so triangles are well shaped.
            let x = lo.x + (i as f32 + 0.5 * (j % 2) as f32) * wx;
            let yy = ry + amplitude * (std::f32::consts::TAU * freq * x).sin();
            let yy = if domain.periodic {
                yy.rem_euclid(1.0).min(1.0 - 1e-7)
            } else {
                yy
            };
            pts.push(Vec2::new(
                if domain.periodic {
                    x.rem_euclid(1.0)
                } else {
                    x
                },
                yy,
            ));
            tags.push(j as u32);
        }
    }
    Ok((pts, tags))
}

/// Adds one or two rings of points on a circle (boundary constraints, thesis §5.6.3) and
/// removes the other points too close to them. Ring points get tags 1 (outer) and 2 (inner).
pub fn add_rings(
    points: &mut Vec<Vec2>,
    tags: &mut Vec<u32>,
    centre: Vec2,
    radius: f32,
    rings: u32,
    spacing: f32,
) -> Result<()> {
    if !(radius.is_finite() && radius > 0.0 && spacing > 0.0 && (1..=2).contains(&rings)) {
        return Err(Error::param(
            "rings",
            "need a finite radius > 0, spacing > 0 and 1 or 2 rings",
        ));
    }
    crate::error::finite("rings", centre.x + centre.y)?;
    // The ring points count against the limit like any others (an infinite radius asked for
    // an endless loop of them).
    check_count(std::f64::consts::TAU * radius as f64 / spacing as f64 * rings as f64)?;
    let radii: Vec<f32> = (0..rings)
        .map(|k| radius - k as f32 * spacing * 0.87)
        .collect();
    let keep: Vec<bool> = points
        .iter()
        .map(|p| {
            radii
                .iter()
                .all(|&r| ((*p - centre).length() - r).abs() > 0.6 * spacing)
        })
        .collect();
    let mut i = 0;
    points.retain(|_| {
        i += 1;
        keep[i - 1]
    });
    let mut i = 0;
    tags.retain(|_| {
        i += 1;
        keep[i - 1]
    });
    for (k, &r) in radii.iter().enumerate() {
        let n = ((std::f32::consts::TAU * r / spacing).round() as usize).max(3);
        for j in 0..n {
            let a = (j as f32 + 0.5 * k as f32) / n as f32 * std::f32::consts::TAU;
            points.push(centre + Vec2::from_angle(a) * r);
            tags.push(k as u32 + 1);
        }
    }
    Ok(())
}

/// Adds ghosts for a periodic set (copies shifted by whole units, out to the margin) or just
/// wraps up a plain one.
pub fn finish(points: Vec<Vec2>, tags: Vec<u32>, domain: Domain) -> PointSet {
    let n = points.len();
    let mut set = PointSet {
        canonical: (0..n as u32).collect(),
        n_canonical: n,
        periodic: domain.periodic,
        points,
        tags,
    };
    if domain.periodic {
        let m = domain.margin;
        for i in 0..n {
            let p = set.points[i];
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let q = p + Vec2::new(dx as f32, dy as f32);
                    if q.x >= -m && q.y >= -m && q.x <= 1.0 + m && q.y <= 1.0 + m {
                        set.points.push(q);
                        set.tags.push(set.tags[i]);
                        set.canonical.push(i as u32);
                    }
                }
            }
        }
    }
    set
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rng() -> rand_pcg::Pcg64Mcg {
        rand_pcg::Pcg64Mcg::seed_from_u64(7)
    }

    fn min_dist(pts: &[Vec2], periodic: bool) -> f32 {
        let mut best = f32::MAX;
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let mut d = pts[i] - pts[j];
                if periodic {
                    d -= d.round();
                }
                best = best.min(d.length());
            }
        }
        best
    }

    #[test]
    fn poisson_respects_spacing_and_covers() {
        for periodic in [false, true] {
            let dom = Domain {
                periodic,
                margin: 0.1,
            };
            let pts = poisson(dom, 0.05, None, &mut rng()).unwrap();
            assert!(
                min_dist(&pts, periodic) >= 0.05 * 0.999,
                "periodic={periodic}"
            );
            // Maximal: density close to the known ~0.7/d² of Bridson sampling.
            let area = if periodic { 1.0 } else { 1.44 };
            let density = pts.len() as f32 * 0.05 * 0.05 / area;
            assert!(density > 0.55 && density < 0.85, "{density}");
        }
    }

    #[test]
    fn stripe_borders_leave_no_trace() {
        // Points per band one spacing high, at −4…4 spacings from every stripe border
        // (periodic: no domain edge is a border), against the mean density.
        let dom = Domain {
            periodic: true,
            margin: 0.0,
        };
        let d = 0.004;
        let sampler = Bridson::new(dom, d, None);
        let borders: Vec<f32> = sampler
            .stripes()
            .iter()
            .map(|r| r.start as f32 / sampler.ny as f32)
            .collect();
        assert!(borders.len() >= 4);
        let mut bands = [0usize; 8];
        let mut n = 0;
        for seed in 0..2 {
            let pts = poisson(dom, d, None, &mut rand_pcg::Pcg64Mcg::seed_from_u64(seed)).unwrap();
            n += pts.len();
            for p in &pts {
                for &b in &borders {
                    let off = ((p.y - b + 0.5).rem_euclid(1.0) - 0.5) / d;
                    if (-4.0..4.0).contains(&off) {
                        bands[(off + 4.0) as usize] += 1;
                    }
                }
            }
        }
        let expected = n as f32 * d * borders.len() as f32;
        for (i, &c) in bands.iter().enumerate() {
            let ratio = c as f32 / expected;
            assert!(
                (0.9..1.1).contains(&ratio),
                "band {i}: {ratio} of the mean density"
            );
        }
    }

    #[test]
    fn unit_vectors_match_sin_cos() {
        for i in 0..10_000 {
            let t = i as f32 / 10_000.0;
            let v = unit_vector(t);
            let (s, c) = (t * std::f32::consts::TAU).sin_cos();
            assert!((v - Vec2::new(c, s)).length() < 2e-6, "{t}: {v} vs {c} {s}");
        }
    }

    /// `unit_vector` as first written: the series one at a time, the quadrant by a `match`.
    fn unit_vector_reference(turns: f32) -> Vec2 {
        let t = turns * 4.0;
        let quadrant = t as i32;
        let a = (t - quadrant as f32 - 0.5) * std::f32::consts::FRAC_PI_2;
        let a2 = a * a;
        let sin = a * (1.0 + a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0))));
        let cos =
            1.0 + a2 * (-0.5 + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40320.0))));
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let v = Vec2::new(h * (cos - sin), h * (cos + sin));
        match quadrant & 3 {
            0 => v,
            1 => v.perp(),
            2 => -v,
            _ => -v.perp(),
        }
    }

    #[test]
    fn unit_vectors_are_bit_identical_to_the_reference() {
        // Every value `rng.random::<f32>()` can give: k / 2²⁴.
        for k in 0..1u32 << 24 {
            let t = k as f32 / (1u32 << 24) as f32;
            let (v, r) = (unit_vector(t), unit_vector_reference(t));
            assert_eq!(
                (v.x.to_bits(), v.y.to_bits()),
                (r.x.to_bits(), r.y.to_bits()),
                "{t}"
            );
        }
    }

    #[test]
    fn trunc_small_is_as_i32() {
        for i in -3000..3000 {
            let x = i as f32 * 0.37;
            assert_eq!(trunc_small(x), x as i32, "{x}");
        }
    }

    #[test]
    fn floor_matches_std() {
        for i in -3000..3000 {
            let x = i as f32 * 0.37;
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn wrap_period_is_rem_euclid() {
        let e = 1.2f32;
        for i in -3000..6000 {
            let v = i as f32 * 1.37e-3 - 0.2;
            assert_eq!(
                wrap_period(v, e).to_bits(),
                v.rem_euclid(e).to_bits(),
                "{v}"
            );
        }
    }

    #[test]
    fn density_map_varies_spacing() {
        let map = ScalarMap::Gradient {
            from: Vec2::new(0.0, 0.0),
            to: Vec2::new(1.0, 0.0),
        };
        let dom = Domain {
            periodic: false,
            margin: 0.0,
        };
        let pts = poisson(dom, 0.02, Some((&map, 3.0)), &mut rng()).unwrap();
        let left = pts.iter().filter(|p| p.x < 0.25).count();
        let right = pts.iter().filter(|p| p.x > 0.75).count();
        assert!(right > 3 * left, "{left} {right}");
    }

    #[test]
    fn ghosts_copy_their_originals() {
        let dom = Domain {
            periodic: true,
            margin: 0.2,
        };
        let pts = poisson(dom, 0.1, None, &mut rng()).unwrap();
        let tags = vec![0; pts.len()];
        let set = finish(pts, tags, dom);
        assert!(set.points.len() > set.n_canonical * 7 / 4);
        for i in set.n_canonical..set.points.len() {
            let d = set.points[i] - set.points[set.canonical[i] as usize];
            assert!((d - d.round()).length() < 1e-6 && d.length() > 0.5);
        }
    }

    #[test]
    fn absurd_counts_are_errors() {
        let dom = Domain {
            periodic: false,
            margin: 0.0,
        };
        assert!(poisson(dom, 1e-5, None, &mut rng()).is_err());
        assert!(poisson(dom, 1e6, None, &mut rng()).is_err());
        assert!(uniform(dom, usize::MAX / 2, &mut rng()).is_err());
    }
}
