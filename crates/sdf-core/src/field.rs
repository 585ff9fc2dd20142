//! Field math (thesis ch. 3 and §4.1.5, corrected per THESIS-NOTES §2): the Biswas–Shapiro
//! segment field, smooth windows, R-equivalence, and the C1 region field `dN`.

use crate::geom::{Position, smoothstep};
use crate::simd;
#[cfg(target_arch = "x86_64")]
use crate::simd::Level;
use serde::{Deserialize, Serialize};

/// How a segment's field is trimmed to the segment's length (the `φ` of THESIS-NOTES §2).
#[derive(
    Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default, strum::VariantNames,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Trim {
    /// `φ = sqrt(t² + f⁴)` (Biswas–Shapiro, Sukumar): smooth everywhere off the segment.
    #[default]
    Smooth,
    /// `φ = |t|` (thesis eq. 3.23): only C1 across the circle with diameter `ab`.
    Thesis,
}

/// Parameters of the contour fields.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FieldParams {
    /// Order `m` of the R-equivalence `d = (Σ h⁻ᵐ)^(−1/m)`: higher is closer to the exact
    /// distance, lower is rounder.
    pub m: f32,
    /// Segment trimming variant.
    pub trim: Trim,
    /// Window radius of each segment (a disk around its midpoint), as a multiple of the
    /// longest mesh edge at its endpoints (edges only slivers border, as along a Delaunay
    /// hull, do not count). The window is 1 within `R/√2` and falls smoothly (C2) to 0 at `R`.
    pub window: f32,
}

impl Default for FieldParams {
    fn default() -> Self {
        // Measured (docs/PERF.md): the smallest window at which the fast evaluator matches
        // the naive one (same label ≥ 99.9 %, dN within 1 % of the spacing near the zero set).
        FieldParams {
            m: 8.0,
            trim: Trim::Smooth,
            window: 1.2,
        }
    }
}

/// Distance reported where no segment's window reaches: "far away", finite so that the region
/// field's arithmetic stays defined.
pub const FAR: f32 = 1.0e18;

/// Fraction of the window radius (squared) inside which the window is exactly 1.
const WINDOW_FLAT: f32 = 0.5;

/// One contour primitive: a segment `a→b`, or a point (zero length), with its window: a
/// disk around the segment's midpoint.
#[derive(Copy, Clone, Debug)]
pub struct Segment<P> {
    a: P,
    /// Unit direction `a→b` (zero for a point primitive).
    dir: P,
    inv_len: f32,
    /// The window's argument `(|p − c|²/R² − F)/(1 − F)` as `k₀|p − a|² + k₁(p − a)·dir + k₂`,
    /// from the two sums the segment field needs anyway.
    k: [f32; 3],
    centre: P,
    radius: f32,
}

impl<P: Position> Segment<P> {
    /// A segment from `a` to `b` whose window has radius `window` around its midpoint.
    pub fn new(a: P, b: P, window: f32) -> Segment<P> {
        let len = (b - a).length();
        let (dir, inv_len, len) = if len > 0.0 {
            ((b - a) * (1.0 / len), 1.0 / len, len)
        } else {
            (P::ZERO, 0.0, 0.0)
        };
        // |p − c|² = |p − a|² − L (p − a)·dir + L²/4.
        let k0 = 1.0 / ((1.0 - WINDOW_FLAT) * (window * window).max(f32::MIN_POSITIVE));
        Segment {
            a,
            dir,
            inv_len,
            k: [
                k0,
                -len * k0,
                0.25 * len * len * k0 - WINDOW_FLAT / (1.0 - WINDOW_FLAT),
            ],
            centre: (a + b) * 0.5,
            radius: window,
        }
    }

    /// A point primitive at `a` (THESIS-NOTES §1: points of `D` or `C` no contour edge touches).
    pub fn point(a: P, window: f32) -> Segment<P> {
        Segment::new(a, a, window)
    }

    /// Window centre (the segment midpoint).
    pub fn centre(&self) -> P {
        self.centre
    }

    /// Window radius.
    pub fn window_radius(&self) -> f32 {
        self.radius
    }

    /// Squared unsigned segment field `h²` (zero exactly on the segment).
    #[inline]
    pub fn h2(&self, p: P, trim: Trim) -> f32 {
        let pa = p - self.a;
        let pa2 = pa.length_squared();
        if self.inv_len == 0.0 {
            return pa2;
        }
        let along = pa.dot(self.dir);
        // f² = squared distance to the infinite line; t = ((L/2)² − |p − c|²)/L, rewritten
        // without the midpoint as along − |pa|²/L.
        let f2 = (pa2 - along * along).max(0.0);
        let t = along - pa2 * self.inv_len;
        let phi_minus_t = match trim {
            Trim::Smooth => {
                let f4 = f2 * f2;
                let phi = (t * t + f4).sqrt();
                // φ − t cancels catastrophically for t > 0; use the conjugate form there.
                if t > 0.0 { f4 / (phi + t) } else { phi - t }
            }
            Trim::Thesis => {
                if t > 0.0 {
                    0.0
                } else {
                    -2.0 * t
                }
            }
        };
        f2 + 0.25 * phi_minus_t * phi_minus_t
    }

    /// Smooth compact window: 1 near the segment, falling C2 to 0 at the window radius.
    #[inline]
    pub fn window(&self, p: P) -> f32 {
        let pa = p - self.a;
        window_of(self.window_arg(pa.length_squared(), pa.dot(self.dir)))
    }

    /// The windowed term `w·h⁻ᵐ` at `p` (coordinates, `P::DIM` of them used) and its
    /// gradient, in f64 (no overflow close to the segment): the derivative of what
    /// `for_each_term` sums, for analytic gradients of the field. `None` on the primitive
    /// itself (`h = 0`), where the term is infinite.
    pub fn term_gradient(&self, p: [f64; 3], trim: Trim, m: f64) -> Option<(f64, [f64; 3])> {
        let dim = P::DIM;
        let mut pa = [0.0f64; 3];
        let mut dir = [0.0f64; 3];
        for k in 0..dim {
            pa[k] = p[k] - self.a.coord(k) as f64;
            dir[k] = self.dir.coord(k) as f64;
        }
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let pa2 = dot(&pa, &pa);
        let along = dot(&pa, &dir);
        // Window: w(v), v = k0|pa|² + k1·along + k2; ∇v = 2k0·pa + k1·dir.
        let [k0, k1, k2] = self.k.map(f64::from);
        let v = k0 * pa2 + k1 * along + k2;
        let x = v.clamp(0.0, 1.0);
        let w = 1.0 - x * x * x * (x * (x * 6.0 - 15.0) + 10.0);
        if w <= 0.0 {
            return Some((0.0, [0.0; 3]));
        }
        let dw_dv = if v > 0.0 && v < 1.0 {
            let y = x * (1.0 - x);
            -30.0 * y * y
        } else {
            0.0
        };
        // h² and its gradient.
        let (h2, gh2) = if self.inv_len == 0.0 {
            (pa2, pa.map(|c| 2.0 * c))
        } else {
            let inv_len = self.inv_len as f64;
            let f2 = (pa2 - along * along).max(0.0);
            let t = along - pa2 * inv_len;
            let mut gf2 = [0.0; 3];
            let mut gt = [0.0; 3];
            for k in 0..dim {
                gf2[k] = 2.0 * pa[k] - 2.0 * along * dir[k];
                gt[k] = dir[k] - 2.0 * pa[k] * inv_len;
            }
            match trim {
                Trim::Smooth => {
                    let phi = (t * t + f2 * f2).sqrt();
                    let pmt = if t > 0.0 {
                        f2 * f2 / (phi + t)
                    } else {
                        phi - t
                    };
                    let mut g = [0.0; 3];
                    for k in 0..dim {
                        let gphi = if phi > 0.0 {
                            (t * gt[k] + f2 * gf2[k]) / phi
                        } else {
                            0.0
                        };
                        g[k] = gf2[k] + 0.5 * pmt * (gphi - gt[k]);
                    }
                    (f2 + 0.25 * pmt * pmt, g)
                }
                Trim::Thesis => {
                    if t > 0.0 {
                        (f2, gf2)
                    } else {
                        // ((φ − t)/2)² = t², gradient 2t∇t.
                        let mut g = [0.0; 3];
                        for k in 0..dim {
                            g[k] = gf2[k] + 2.0 * t * gt[k];
                        }
                        (f2 + t * t, g)
                    }
                }
            }
        };
        if h2 <= 0.0 {
            return None;
        }
        // term = w · h2^(−m/2).
        let half = 0.5 * m;
        let hm = if half == half.round() && half.abs() <= 16.0 {
            // Even orders (the default 8): an integer power, far cheaper than `powf`.
            h2.powi(-(half as i32))
        } else {
            h2.powf(-half)
        };
        let dhm = -0.5 * m * hm / h2;
        let mut g = [0.0; 3];
        for k in 0..dim {
            let gv = 2.0 * k0 * pa[k] + k1 * dir[k];
            g[k] = dw_dv * gv * hm + w * dhm * gh2[k];
        }
        Some((w * hm, g))
    }

    /// The window's argument from `|p − a|²` and `(p − a)·dir`.
    #[inline(always)]
    fn window_arg(&self, pa2: f32, along: f32) -> f32 {
        pa2.mul_add(self.k[0], along.mul_add(self.k[1], self.k[2]))
    }
}

/// The window as a function of `v = (u − F)/(1 − F)`, `u = |p − c|²/R²`: 1 for `v ≤ 0`, a
/// quintic smoothstep down to 0 at `v = 1` (branch-free, so it vectorises).
#[inline(always)]
fn window_of(v: f32) -> f32 {
    let x = v.clamp(0.0, 1.0);
    let p = x.mul_add(6.0, -15.0).mul_add(x, 10.0);
    1.0 - x * x * x * p
}

/// Points evaluated together: one face's pixels or texels, coordinate-major so that the
/// segment loop runs across points in SIMD lanes.
pub const LANES: usize = 8;

/// Up to [`LANES`] query points, coordinate-major; unused lanes repeat the last point.
#[derive(Copy, Clone, Debug)]
pub struct Batch {
    coords: [[f32; LANES]; 3],
    len: usize,
    /// Centre of the points' bounding box, and a radius around it holding every point.
    centre: [f32; 3],
    radius: f32,
}

impl Batch {
    /// A batch of 1 to [`LANES`] points.
    #[inline(always)] // no call and no copy of the 120-byte result per batch
    pub fn new<P: Position>(points: &[P]) -> Batch {
        assert!(
            !points.is_empty() && points.len() <= LANES,
            "1..=LANES points per batch"
        );
        let mut coords = [[0.0; LANES]; 3];
        let last = points.len() - 1;
        for l in 0..LANES {
            let p = points[l.min(last)];
            for (k, c) in coords.iter_mut().enumerate().take(P::DIM) {
                c[l] = p.coord(k);
            }
        }
        let (mut lo, mut hi) = ([0.0f32; 3], [0.0f32; 3]);
        for k in 0..P::DIM {
            // Plain comparisons (one instruction each; `f32::min` adds NaN handling, and
            // coordinates are finite).
            lo[k] = coords[k]
                .iter()
                .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
            hi[k] = coords[k]
                .iter()
                .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
        }
        Batch::from_bounds(coords, points.len(), P::DIM, lo, hi)
    }

    /// A batch of `len` (1 to [`LANES`]) points already laid out coordinate-major in the first
    /// `dim` rows of `coords`, lanes from `len` on repeating the last point (as
    /// [`Batch::new`] lays them out), with `lo` and `hi` the least and greatest of each
    /// coordinate over the points: the bounds come out as [`Batch::new`]'s.
    #[inline(always)]
    pub(crate) fn from_bounds(
        coords: [[f32; LANES]; 3],
        len: usize,
        dim: usize,
        lo: [f32; 3],
        hi: [f32; 3],
    ) -> Batch {
        debug_assert!((1..=LANES).contains(&len) && (1..=3).contains(&dim));
        let mut centre = [0.0f32; 3];
        let mut r2 = 0.0f32;
        for k in 0..dim {
            centre[k] = 0.5 * (lo[k] + hi[k]);
            let h = 0.5 * (hi[k] - lo[k]);
            r2 += h * h;
        }
        Batch {
            coords,
            len,
            centre,
            // Rounded up: the culling test must never drop a window that reaches a point.
            radius: r2.sqrt() * (1.0 + 1e-5)
                + 1e-6 * (centre[0].abs() + centre[1].abs() + centre[2].abs()),
        }
    }

    /// Number of real points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the batch is empty (never, by construction).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Calls `sink(tag, terms)` for every primitive with its windowed terms `w·h⁻ᵐ` at each point
/// of `batch` (window 1 when `windowed` is false, the naive reference). On a primitive itself
/// the term is +∞. Sums of these terms are what [`FieldParams`]'s R-equivalence turns into
/// distances ([`distances_from_sums`]). Windowed, primitives whose window misses the batch
/// are skipped (their terms are all zero).
pub fn for_each_term<'a, P: Position, T: Copy>(
    batch: &Batch,
    primitives: impl IntoIterator<Item = (&'a Segment<P>, T)>,
    params: &FieldParams,
    windowed: bool,
    mut sink: impl FnMut(T, &[f32; LANES]),
) {
    for_each_term_many(
        std::slice::from_ref(batch),
        primitives,
        params,
        windowed,
        |tag, _, t| sink(tag, t),
    )
}

/// [`for_each_term`] for several batches at once, primitives outermost: each primitive is
/// loaded once and tested against every batch's bounds together, then evaluated on the
/// batches its window reaches. `sink(tag, batch index, terms)` sees, for each batch, the
/// primitives in the order given, so sums come out exactly as batch by batch.
pub fn for_each_term_many<'a, P: Position, T: Copy>(
    batches: &[Batch],
    primitives: impl IntoIterator<Item = (&'a Segment<P>, T)>,
    params: &FieldParams,
    windowed: bool,
    sink: impl FnMut(T, usize, &[f32; LANES]),
) {
    // The same code compiled for 8-wide AVX2 where the processor has it (see `simd`).
    #[cfg(target_arch = "x86_64")]
    match simd::level() {
        Level::Avx512 => {
            // SAFETY: the processor supports AVX2, FMA and AVX-512 F and VL (its level).
            return unsafe {
                simd::for_each_term_avx512(batches, primitives, params, windowed, sink)
            };
        }
        Level::Avx2 => {
            // SAFETY: the processor supports AVX2 and FMA (its level).
            return unsafe {
                simd::for_each_term_avx2(batches, primitives, params, windowed, sink)
            };
        }
        Level::Baseline => {}
    }
    for_each_term_portable::<P, T, false>(batches, primitives, params, windowed, sink)
}

/// Batches per culling group: one SIMD comparison tests a primitive against all of them.
const GROUP: usize = LANES;

/// Most batches [`for_each_term_many`] takes at once.
pub const MAX_BATCHES: usize = 4 * GROUP;

/// The batches' bounding circles, coordinate-major in groups of [`GROUP`]; lanes past the
/// end lie infinitely far away.
struct Bounds {
    centre: [[[f32; GROUP]; 3]; MAX_BATCHES / GROUP],
    radius: [[f32; GROUP]; MAX_BATCHES / GROUP],
    groups: usize,
}

impl Bounds {
    #[inline(always)]
    fn new<P: Position>(batches: &[Batch]) -> Bounds {
        let mut b = Bounds {
            centre: [[[f32::INFINITY; GROUP]; 3]; MAX_BATCHES / GROUP],
            radius: [[0.0f32; GROUP]; MAX_BATCHES / GROUP],
            groups: batches.len().div_ceil(GROUP),
        };
        for (i, batch) in batches.iter().enumerate() {
            for k in 0..P::DIM {
                b.centre[i / GROUP][k][i % GROUP] = batch.centre[k];
            }
            b.radius[i / GROUP][i % GROUP] = batch.radius;
        }
        b
    }

    /// Bit `j` set: the window of `s` may reach batch `GROUP·g + j`.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lanes become SIMD
    fn hits<P: Position>(&self, g: usize, s: &Segment<P>) -> u32 {
        let c = &self.centre[g];
        let r = &self.radius[g];
        let mut d2 = [0.0f32; GROUP];
        for k in 0..P::DIM {
            let ck = s.centre.coord(k);
            for j in 0..GROUP {
                let d = c[k][j] - ck;
                d2[j] = d.mul_add(d, d2[j]);
            }
        }
        // Bit j: the sign of d² − reach², negative where the window may reach.
        let mut diff = [0.0f32; GROUP];
        for j in 0..GROUP {
            let reach = s.radius + r[j];
            diff[j] = d2[j] - reach * reach;
        }
        simd::sign_bits(&diff)
    }
}

/// The kernel; `AVX`: inlined into `simd::for_each_term_avx2` or `_avx512`, so AVX2 and FMA
/// may be used.
#[inline(always)]
pub(crate) fn for_each_term_portable<'a, P: Position, T: Copy, const AVX: bool>(
    batches: &[Batch],
    primitives: impl IntoIterator<Item = (&'a Segment<P>, T)>,
    params: &FieldParams,
    windowed: bool,
    mut sink: impl FnMut(T, usize, &[f32; LANES]),
) {
    let m = params.m;
    assert!(batches.len() <= MAX_BATCHES, "at most MAX_BATCHES batches");
    let bounds = Bounds::new::<P>(if windowed { batches } else { &[] });
    // The window-reach masks of every group side by side: bit `i` for batch `i`.
    const { assert!(MAX_BATCHES <= 32) };
    let reach = |s: &Segment<P>| {
        let mut hit = 0u32;
        // (`groups` never exceeds the arrays; the `min` lets the compiler see it.)
        for g in 0..bounds.groups.min(MAX_BATCHES / GROUP) {
            let mask = if AVX {
                // SAFETY: `AVX` is set only in `simd::for_each_term_avx2` and `_avx512`,
                // which run where the processor has AVX2 and FMA.
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    simd::window_hits_avx2::<P>(
                        &bounds.centre[g],
                        &bounds.radius[g],
                        s.centre,
                        s.radius,
                    )
                }
                #[cfg(not(target_arch = "x86_64"))]
                bounds.hits(g, s)
            } else {
                bounds.hits(g, s)
            };
            hit |= mask << (GROUP * g);
        }
        hit
    };
    // Dispatch once to a kernel specialised for the order, trim and window.
    macro_rules! each_batch {
        ($s:expr, $tag:expr, $hit:expr, $m:literal, $smooth:literal, $windowed:literal, $point:literal) => {{
            let pr = Prim::of($s);
            if !$windowed {
                for (i, b) in batches.iter().enumerate() {
                    sink($tag, i, &terms::<P, $m, $smooth, false, $point>(&pr, b, m));
                }
            } else {
                let mut hit: u32 = $hit;
                while hit != 0 {
                    let i = hit.trailing_zeros() as usize;
                    hit &= hit - 1;
                    let t = terms::<P, $m, $smooth, true, $point>(&pr, &batches[i], m);
                    sink($tag, i, &t);
                }
            }
        }};
    }
    macro_rules! kernel {
        ($m:literal, $smooth:literal, $windowed:literal) => {
            for (s, tag) in primitives {
                // Windowed, the reach is tested first: a primitive reaching none of the
                // batches costs no set-up.
                let hit = if $windowed { reach(s) } else { 0 };
                if $windowed && hit == 0 {
                    continue;
                }
                if s.inv_len == 0.0 {
                    each_batch!(s, tag, hit, $m, $smooth, $windowed, true)
                } else {
                    each_batch!(s, tag, hit, $m, $smooth, $windowed, false)
                }
            }
        };
    }
    macro_rules! run {
        ($m:literal) => {
            match (params.trim == Trim::Smooth, windowed) {
                (true, true) => kernel!($m, true, true),
                (true, false) => kernel!($m, true, false),
                (false, true) => kernel!($m, false, true),
                (false, false) => kernel!($m, false, false),
            }
        };
    }
    if m == 4.0 {
        run!(4)
    } else if m == 2.0 {
        run!(2)
    } else if m == 8.0 {
        run!(8)
    } else {
        run!(0)
    }
}

/// `d = S^(−1/m)` from each lane's sum of terms, [`FAR`] where nothing contributed;
/// dispatched on `m` once so the lane loop vectorises.
#[inline(always)]
pub fn distances_from_sums(sums: &[f32; LANES], params: &FieldParams) -> [f32; LANES] {
    let m = params.m;
    if m == 8.0 {
        distances_m::<8>(sums, m)
    } else if m == 4.0 {
        distances_m::<4>(sums, m)
    } else if m == 2.0 {
        distances_m::<2>(sums, m)
    } else {
        distances_m::<0>(sums, m)
    }
}

/// [`distances_from_sums`] for a compile-time order `M` (`M = 0`: any order `m`, at run time;
/// otherwise `m = M`), for callers that dispatch on `m` once for many sums.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane loops become SIMD
pub(crate) fn distances_m<const M: u32>(sums: &[f32; LANES], m: f32) -> [f32; LANES] {
    let mut out = [0.0f32; LANES];
    // Every lane computed, then the empty ones replaced: a select the lanes share (with the
    // test first, LLVM built part of it from scalar comparisons).
    for l in 0..LANES {
        let s = sums[l];
        out[l] = match M {
            8 => s.sqrt().sqrt().sqrt().recip(),
            4 => s.sqrt().sqrt().recip(),
            2 => s.sqrt().recip(),
            _ => s.powf(-1.0 / m),
        };
    }
    for l in 0..LANES {
        out[l] = if sums[l] <= 1.0e-36 { FAR } else { out[l] };
    }
    out
}

/// Smooth distances from each point of `batch` to one contour given as primitives:
/// `(Σ w_i h_i⁻ᵐ)^(−1/m)`, [`FAR`] where nothing contributes.
pub fn contour_distances<'a, P: Position>(
    batch: &Batch,
    segments: impl IntoIterator<Item = &'a Segment<P>>,
    params: &FieldParams,
    windowed: bool,
) -> [f32; LANES] {
    let mut sum = [0.0f32; LANES];
    for_each_term(
        batch,
        segments.into_iter().map(|s| (s, ())),
        params,
        windowed,
        |_, t| {
            for (acc, x) in sum.iter_mut().zip(t) {
                *acc += x;
            }
        },
    );
    distances_from_sums(&sum, params)
}

/// `h⁻ᵐ` from `1/h²`, for a compile-time order (`M = 0`: any order `m`, at run time).
#[inline(always)]
fn term<const M: u32>(inv_h2: f32, m: f32) -> f32 {
    match M {
        2 => inv_h2,
        4 => inv_h2 * inv_h2,
        8 => {
            let x = inv_h2 * inv_h2;
            x * x
        }
        _ => inv_h2.powf(0.5 * m),
    }
}

/// A primitive's numbers, copied out of its [`Segment`] into locals so that they stay in
/// registers while the primitive runs over many batches.
#[derive(Copy, Clone)]
struct Prim {
    a: [f32; 3],
    dir: [f32; 3],
    inv_len: f32,
    k: [f32; 3],
}

impl Prim {
    #[inline(always)]
    fn of<P: Position>(s: &Segment<P>) -> Prim {
        let c = |v: P| std::array::from_fn(|k| if k < P::DIM { v.coord(k) } else { 0.0 });
        Prim {
            a: c(s.a),
            dir: c(s.dir),
            inv_len: s.inv_len,
            k: s.k,
        }
    }
}

/// One primitive's windowed terms at every lane. Straight-line code over fixed-size arrays, so
/// the lane loop becomes SIMD. Multiply-adds are fused explicitly (`mul_add` is exactly
/// rounded, so every instruction set gives the same bits).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane indices are the point: they become SIMD lanes
fn terms<P: Position, const M: u32, const SMOOTH: bool, const WINDOWED: bool, const POINT: bool>(
    s: &Prim,
    b: &Batch,
    m: f32,
) -> [f32; LANES] {
    let inv_len = s.inv_len;
    // Coordinate sums first, coordinate by coordinate, lanes innermost: every loop below
    // runs across lanes and becomes straight SIMD.
    let mut pa2 = [0.0f32; LANES];
    let mut along = [0.0f32; LANES];
    for k in 0..P::DIM {
        let q = &b.coords[k];
        let (ak, dk) = (s.a[k], s.dir[k]);
        for l in 0..LANES {
            let d = q[l] - ak;
            pa2[l] = d.mul_add(d, pa2[l]);
            if !POINT {
                along[l] = d.mul_add(dk, along[l]);
            }
        }
    }
    let window = |pa2: f32, along: f32| {
        if WINDOWED {
            window_of(pa2.mul_add(s.k[0], along.mul_add(s.k[1], s.k[2])))
        } else {
            1.0
        }
    };
    let mut out = [0.0f32; LANES];
    if POINT {
        // Point primitive: h = |p − a|.
        for l in 0..LANES {
            out[l] = window(pa2[l], 0.0) * term::<M>(1.0 / pa2[l], m);
        }
        return out;
    }
    for l in 0..LANES {
        // f² = squared distance to the infinite line; t = ((L/2)² − |p − c|²)/L,
        // rewritten without the midpoint as along − |pa|²/L.
        let f2 = (-along[l]).mul_add(along[l], pa2[l]).max(0.0);
        let t = (-pa2[l]).mul_add(inv_len, along[l]);
        // h² = f² + ((φ − t)/2)², and we need 1/h². With φ − t = num/q (for t > 0 the
        // conjugate form f⁴/(φ + t), which avoids cancellation; else q = 1), 1/h² =
        // q² / (f²q² + num²/4): one division per lane instead of two.
        let inv_h2 = if SMOOTH {
            let f4 = f2 * f2;
            let phi = t.mul_add(t, f4).sqrt();
            let pos = t > 0.0;
            let g = phi + t.abs();
            let num = if pos { f4 } else { g };
            let q2 = if pos { g * g } else { 1.0 };
            let half = 0.5 * num;
            q2 / half.mul_add(half, f2 * q2)
        } else {
            let pmt = if t > 0.0 { 0.0 } else { -t };
            1.0 / pmt.mul_add(pmt, f2)
        };
        // Where the window is 0 the term is finite (the point is far from the segment), so
        // the product is exactly 0.
        out[l] = window(pa2[l], along[l]) * term::<M>(inv_h2, m);
    }
    out
}

/// Smooth distance from one point to a contour (see [`contour_distances`]).
pub fn contour_distance<'a, P: Position>(
    p: P,
    segments: impl IntoIterator<Item = &'a Segment<P>>,
    params: &FieldParams,
    windowed: bool,
) -> f32 {
    contour_distances(&Batch::new(&[p]), segments, params, windowed)[0]
}

/// The C1 region field `dN` (eqs. 4.3–4.5) from the unsigned interior and exterior contour
/// distances and the query's face membership: negative inside, zero on the midway curve.
///
/// `in_interior`: the query's face has all three vertices in the group (`ΩI`);
/// `in_exterior`: the face has at least one vertex in the group (`ΩE`).
#[inline]
pub fn region_field(d_int: f32, d_ext: f32, in_interior: bool, in_exterior: bool) -> f32 {
    let di = if in_interior { -d_int } else { d_int };
    let de = if in_exterior { d_ext } else { -d_ext };
    let (ai, ae) = (di.abs(), de.abs());
    let x = if ai + ae > 0.0 { ai / (ai + ae) } else { 0.5 };
    // Near each contour only the opposite contour's field is used: that is what removes the
    // kinks dI and dE have at contour vertices.
    smoothstep(1.0 - x) * (-0.5 * de) + smoothstep(x) * (0.5 * di)
}

/// Blend weight of a region (eq. 4.10, corrected): 1 for `dN ≤ −r`, ½ at 0, 0 for `dN ≥ r`;
/// `r = 0` is the hard test `dN < 0`. `dn` already has the offset `K` subtracted.
#[inline]
pub fn blend_weight(dn: f32, radius: f32) -> f32 {
    if radius <= 0.0 {
        if dn < 0.0 { 1.0 } else { 0.0 }
    } else {
        smoothstep(0.5 * (1.0 - dn / radius))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn segment_field_is_zero_on_segment_and_positive_off_it() {
        let s = Segment::new(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 10.0);
        for trim in [Trim::Smooth, Trim::Thesis] {
            for i in 0..=10 {
                let p = Vec2::new(i as f32 / 10.0, 0.0);
                assert!(s.h2(p, trim) < 1e-10, "{trim:?} {p}");
            }
            assert!(s.h2(Vec2::new(0.5, 0.1), trim) > 0.0);
            assert!(s.h2(Vec2::new(1.2, 0.0), trim) > 0.0);
        }
    }

    #[test]
    fn segment_field_matches_formula() {
        // h = sqrt(f² + ((φ − t)/2)²) with the textbook φ, at a generic point.
        let (a, b) = (Vec2::new(0.2, 0.1), Vec2::new(0.9, 0.4));
        let s = Segment::new(a, b, 10.0);
        let p = Vec2::new(0.3, 0.7);
        let l = (b - a).length();
        let c = (a + b) * 0.5;
        let f = (b - a).perp_dot(p - a) / l;
        let t = ((l / 2.0).powi(2) - (p - c).length_squared()) / l;
        let phi = (t * t + f.powi(4)).sqrt();
        let h2 = f * f + ((phi - t) / 2.0).powi(2);
        assert!((s.h2(p, Trim::Smooth) - h2).abs() < 1e-6);
        // Near the segment, h approximates the Euclidean distance.
        let q = Vec2::new(0.55, 0.25) + (b - a).perp().normalize() * 0.01;
        assert!((s.h2(q, Trim::Smooth).sqrt() - 0.01).abs() < 2e-4);
    }

    #[test]
    fn point_primitive_is_euclidean() {
        let s = Segment::point(Vec2::new(0.5, 0.5), 1.0);
        assert!((s.h2(Vec2::new(0.8, 0.9), Trim::Smooth) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn window_is_one_near_and_zero_far() {
        let s = Segment::new(Vec2::ZERO, Vec2::X, 2.0);
        assert_eq!(s.window(Vec2::new(0.5, 0.0)), 1.0);
        assert_eq!(s.window(Vec2::new(0.5, 2.01)), 0.0);
        let mid = s.window(Vec2::new(0.5, 1.5));
        assert!(mid > 0.0 && mid < 1.0);
    }

    #[test]
    fn r_equivalence_approaches_min_for_high_order() {
        let segs = [
            Segment::point(Vec2::new(0.0, 0.0), 100.0),
            Segment::point(Vec2::new(3.0, 0.0), 100.0),
        ];
        let p = Vec2::new(1.0, 0.0);
        let d = |m| {
            contour_distance(
                p,
                &segs,
                &FieldParams {
                    m,
                    ..Default::default()
                },
                false,
            )
        };
        assert!(d(2.0) < d(4.0) && d(4.0) < d(8.0) && d(8.0) < 1.0);
        assert!((d(32.0) - 1.0).abs() < 0.01);
    }

    #[test]
    fn region_field_sign_and_complement() {
        // Inside ΩI near the interior contour: negative.
        assert!(region_field(0.01, 0.5, true, true) < 0.0);
        // Between the contours, halfway: zero.
        assert!(region_field(0.3, 0.3, false, true).abs() < 1e-6);
        // Outside ΩE: positive.
        assert!(region_field(0.5, 0.2, false, false) > 0.0);
        // A neighbour whose contours are swapped has exactly the opposite field.
        for (a, b) in [(0.1, 0.4), (0.3, 0.2), (0.05, 0.9)] {
            let mine = region_field(a, b, false, true);
            let theirs = region_field(b, a, false, true);
            assert!((mine + theirs).abs() < 1e-6, "{mine} {theirs}");
        }
    }

    #[test]
    fn blend_weight_corrected_direction() {
        assert_eq!(blend_weight(-1.0, 0.1), 1.0);
        assert_eq!(blend_weight(1.0, 0.1), 0.0);
        assert!((blend_weight(0.0, 0.1) - 0.5).abs() < 1e-6);
        assert_eq!(blend_weight(-1e-6, 0.0), 1.0);
        assert_eq!(blend_weight(1e-6, 0.0), 0.0);
    }
}
