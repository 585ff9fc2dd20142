//! Flat textures over the unit square: random access `evaluate(p)` and the parallel
//! fixed-resolution renderer (thesis §6.2.1–6.2.2), both through [`Texture::sample`].

use crate::field::{Batch, LANES};
use crate::mesh::{Csr, FaceLocator};
use crate::simd::{self, Rows, min_max8};
use crate::texture::{Evaluator, Sample, Texture};
use glam::Vec2;
use rayon::prelude::*;

/// A 2D texture on the domain `[0,1]²` (origin top-left, y down), possibly periodic.
#[derive(Clone, Debug)]
pub struct FlatTexture {
    texture: Texture<Vec2>,
    locator: FaceLocator,
    periodic: bool,
}

/// Rows rendered per parallel task: big enough to amortise, small enough to balance.
const BAND: usize = 16;

impl FlatTexture {
    /// Wraps a texture over a planar mesh. `periodic`: the mesh tiles the unit square (ghost
    /// vertices beyond it), so evaluation may wrap coordinates into `[0,1)`.
    pub fn new(texture: Texture<Vec2>, periodic: bool) -> FlatTexture {
        let locator = FaceLocator::new(texture.mesh());
        Self::with_locator(texture, locator, periodic)
    }

    /// As [`FlatTexture::new`], with the texture mesh's locator already built.
    pub(crate) fn with_locator(
        texture: Texture<Vec2>,
        locator: FaceLocator,
        periodic: bool,
    ) -> FlatTexture {
        FlatTexture {
            texture,
            locator,
            periodic,
        }
    }

    /// The underlying texture.
    pub fn texture(&self) -> &Texture<Vec2> {
        &self.texture
    }

    /// Whether the texture tiles the unit square.
    pub fn is_periodic(&self) -> bool {
        self.periodic
    }

    /// Random-access evaluation at `p` (domain coordinates). A periodic texture wraps `p`.
    ///
    /// ```
    /// # use sdf_core::{Preset, BuildOptions};
    /// let preset = Preset::builtin("random-binary")?;
    /// let tex = preset.build_flat(&BuildOptions::default())?;
    /// let s = tex.evaluate(glam::Vec2::new(0.5, 0.5), sdf_core::Evaluator::Fast);
    /// assert!(s.weight > 0.0);
    /// # Ok::<(), sdf_core::Error>(())
    /// ```
    pub fn evaluate(&self, p: Vec2, evaluator: Evaluator) -> Sample {
        let p = if self.periodic { p - p.floor() } else { p };
        self.evaluate_unwrapped(p, evaluator)
    }

    /// The face containing `p` (no wrapping), if any.
    pub fn locate(&self, p: Vec2) -> Option<u32> {
        self.locator.locate(self.texture.mesh(), p).map(|(f, _)| f)
    }

    /// Evaluation at `p` without wrapping: beyond the unit square a periodic texture is
    /// evaluated on its ghost copies, which is what makes it tile seamlessly.
    pub fn evaluate_unwrapped(&self, p: Vec2, evaluator: Evaluator) -> Sample {
        match self.locate(p) {
            Some(face) => self.texture.sample(p, face, evaluator),
            None => self.texture.background_sample(),
        }
    }

    /// Renders `width × height` pixels, sampling pixel centres, in parallel; `map` turns each
    /// sample into the stored pixel; `progress` is told how many rows finished.
    pub fn render<T: Send + Copy + Default>(
        &self,
        width: usize,
        height: usize,
        evaluator: Evaluator,
        progress: Option<&(dyn Fn(usize) + Sync)>,
        map: impl Fn(&Sample) -> T + Sync,
    ) -> Vec<T> {
        if width == 0 || height == 0 {
            return Vec::new();
        }
        let buckets = self.band_faces(width, height);
        let mut out = vec![T::default(); width * height];
        let scale = Vec2::new(1.0 / width as f32, 1.0 / height as f32);
        let centres = Centres::new(width, height, scale);
        let mesh = self.texture.mesh();
        out.par_chunks_mut(width * BAND).enumerate().for_each_init(
            BandScratch::default,
            |scratch, (band, rows)| {
                let BandScratch {
                    claimed,
                    spans,
                    batches,
                } = scratch;
                let (y0, nrows) = (band * BAND, rows.len() / width);
                claimed.clear();
                claimed.resize(rows.len(), 0);
                // Face by face, in face order (where rounding lets two faces claim a pixel,
                // the later one's value stays). Each face's pixels go column by column through
                // strips of 4 rows, alternate strips right to left, so that its batches of 8
                // are compact (about 2×4 pixels, also where a batch runs on into the next
                // strip or the face's edge cuts a strip short): primitives whose windows miss
                // a batch are skipped. The values do not depend on the grouping. The batches
                // are filled straight from the spans (no list of points to transpose).
                for &f in buckets.get(band) {
                    triangle_spans(mesh.triangle(f), width, height, y0, nrows, spans);
                    if spans.is_empty() {
                        continue;
                    }
                    batches.gather(spans, y0, width, &centres);
                    if batches.batches.is_empty() {
                        continue;
                    }
                    // Each sample goes straight to its pixel: only what `map` reads is kept.
                    // Slices, so that their lengths stay in registers.
                    let (pixels, claimed) = (&batches.pixels[..], &mut claimed[..]);
                    self.texture
                        .sample_batches_with(&batches.batches, f, evaluator, |b, l, s| {
                            let i = pixels[b][l] as usize;
                            rows[i] = map(s);
                            claimed[i] = 1;
                        });
                }
                // Pixels no face claimed (outside the mesh, or missed by rounding on an
                // edge): the locator decides, with its tolerance.
                // Eight at a time: nearly every pixel is claimed.
                for (c, eight) in claimed.chunks(8).enumerate() {
                    if <[u8; 8]>::try_from(eight).is_ok_and(|e| e == [1; 8]) {
                        continue;
                    }
                    for (j, _) in eight.iter().enumerate().filter(|(_, c)| **c == 0) {
                        let i = 8 * c + j;
                        let p =
                            (Vec2::new((i % width) as f32, (y0 + i / width) as f32) + 0.5) * scale;
                        rows[i] = map(&self.evaluate(p, evaluator));
                    }
                }
                if let Some(f) = progress {
                    f(nrows);
                }
            },
        );
        out
    }

    /// The faces each band of rows may show, in face order: those whose vertical extent
    /// covers a pixel centre row of the band.
    fn band_faces(&self, width: usize, height: usize) -> Csr {
        let mesh = self.texture.mesh();
        let (w, h) = (width as f32, height as f32);
        let bands = height.div_ceil(BAND);
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for f in 0..mesh.num_faces() as u32 {
            let [a, b, c] = mesh.triangle(f);
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            let (ylo, yhi) = (lo.y * h - 0.5, hi.y * h - 0.5);
            if yhi < 0.0 || ylo > h - 1.0 || hi.x * w - 0.5 < 0.0 || lo.x * w - 0.5 > w - 1.0 {
                continue;
            }
            let (r0, r1) = (
                ylo.ceil().max(0.0) as usize,
                (yhi.floor().min(h - 1.0)) as usize,
            );
            if r0 > r1 {
                continue;
            }
            for band in r0 / BAND..=r1 / BAND {
                pairs.push((band as u32, f));
            }
        }
        Csr::from_pairs(bands, &pairs)
    }
}

/// Per-task buffers of the renderer.
#[derive(Default)]
struct BandScratch {
    /// 1 where a face wrote the pixel (bytes, so that they are tested eight at a time).
    claimed: Vec<u8>,
    spans: Vec<(u32, u32, u32)>,
    batches: PixelBatches,
}

/// One face's pixels gathered into evaluation batches, with the pixel each lane stands for.
#[derive(Default)]
struct PixelBatches {
    batches: Vec<Batch>,
    pixels: Vec<[u32; LANES]>,
}

impl PixelBatches {
    /// The batches of one face's pixels in one band, from its spans (`(row, first, last)`,
    /// rows from `y0` in increasing order, in an image `width` pixels wide; `centres` holds
    /// each column's and each row's pixel-centre coordinate): strip by strip of 4 rows,
    /// column by column, alternate strips right to left (see [`FlatTexture::render`]).
    fn gather(&mut self, spans: &[(u32, u32, u32)], y0: usize, width: usize, centres: &Centres) {
        self.batches.clear();
        self.pixels.clear();
        // The batch being filled, `n` lanes so far, with room for a column of 4 to run past
        // its end into the next batch.
        let mut fill = Filling {
            coords: [[0.0; LANES + 4]; 2],
            pixels: [0; LANES + 4],
            n: 0,
        };
        for (s, strip) in spans.chunk_by(|a, b| a.0 / 4 == b.0 / 4).enumerate() {
            // The strip's rows (at most 4): span, first pixel and centre y, once; rows the
            // strip lacks cover nothing (first > last). Padded, so that rows `r..r + 4` can
            // be read for any `r < 4`.
            let (mut first, mut last) = ([i32::MAX; 4], [-1i32; 4]);
            let (mut row, mut py) = ([0u32; 8], [0.0f32; 8]);
            let (mut x0, mut x1) = (u32::MAX, 0u32);
            for (r, &(y, a, b)) in strip.iter().enumerate().take(4) {
                (first[r], last[r]) = (a as i32, b as i32);
                row[r] = ((y as usize - y0) * width) as u32;
                py[r] = centres.y[y as usize];
                (x0, x1) = (x0.min(a), x1.max(b));
            }
            let covers = Rows::new(first, last);
            let reverse = s % 2 == 1;
            for i in 0..=x1 - x0 {
                let x = if reverse { x1 - i } else { x0 + i };
                // The rows covering this column, as bits (one vector test, not one per row).
                let mask = covers.at(x as i32);
                let px = centres.x[x as usize];
                let (r0, k) = RUNS[mask as usize];
                if k > 0 {
                    // Rows r0..r0 + k (nearly always one run: the face is a triangle): four
                    // lanes written at once, of which the first k count.
                    let r0 = r0 as usize & 3;
                    let rows: [u32; 4] = std::array::from_fn(|j| row[r0 + j] + x);
                    let pys: [f32; 4] = std::array::from_fn(|j| py[r0 + j]);
                    fill.put4([px; 4], pys, rows, k as usize);
                } else {
                    let mut mask = mask;
                    while mask != 0 {
                        let r = mask.trailing_zeros() as usize & 3;
                        mask &= mask - 1;
                        fill.put4([px; 4], [py[r]; 4], [row[r] + x; 4], 1);
                    }
                }
                if fill.n >= LANES {
                    self.close(&fill, LANES);
                    fill.carry();
                }
            }
        }
        if fill.n > 0 {
            self.close(&fill, fill.n);
        }
    }

    /// Adds the batch of the first `n` (1 to [`LANES`]) lanes being filled, its unused lanes
    /// repeating the last pixel (as [`Batch::new`] fills them).
    #[inline(always)]
    fn close(&mut self, fill: &Filling, n: usize) {
        let mut all = [[0.0f32; LANES]; 3];
        let (mut lo, mut hi) = ([0.0f32; 3], [0.0f32; 3]);
        for k in 0..2 {
            let c = &mut all[k];
            c.copy_from_slice(&fill.coords[k][..LANES]);
            let last = c[n - 1];
            c[n..].fill(last);
            // Least and greatest over the lanes (the repeats change neither).
            (lo[k], hi[k]) = min_max8(c);
        }
        self.batches.push(Batch::from_bounds(all, n, 2, lo, hi));
        let mut pixels = [0u32; LANES];
        pixels.copy_from_slice(&fill.pixels[..LANES]);
        self.pixels.push(pixels);
    }
}

/// The batch [`PixelBatches::gather`] is filling: `n` lanes so far (below [`LANES`] between
/// columns), and up to 4 beyond [`LANES`] that a column ran on with.
struct Filling {
    coords: [[f32; LANES + 4]; 2],
    pixels: [u32; LANES + 4],
    n: usize,
}

impl Filling {
    /// Writes four lanes from lane `n` on, and keeps the first `k` of them.
    #[inline(always)]
    fn put4(&mut self, x: [f32; 4], y: [f32; 4], pixels: [u32; 4], k: usize) {
        let n = self.n % LANES; // `n` itself (< LANES here); spares the bounds checks
        self.coords[0][n..n + 4].copy_from_slice(&x);
        self.coords[1][n..n + 4].copy_from_slice(&y);
        self.pixels[n..n + 4].copy_from_slice(&pixels);
        self.n = n + k;
    }

    /// After a full batch is closed: the lanes that ran past it start the next.
    #[inline(always)]
    fn carry(&mut self) {
        for c in &mut self.coords {
            c.copy_within(LANES..LANES + 4, 0);
        }
        self.pixels.copy_within(LANES..LANES + 4, 0);
        self.n -= LANES;
    }
}

/// For each set of 4 rows (bits): the first row and the number of rows if they are one run
/// of consecutive rows, else `(0, 0)` (also for none).
const RUNS: [(u8, u8); 16] = {
    let mut t = [(0u8, 0u8); 16];
    let mut m = 1;
    while m < 16 {
        let r0 = (m as u32).trailing_zeros();
        let run = m >> r0;
        if run & (run + 1) == 0 {
            t[m] = (r0 as u8, (run as u32).count_ones() as u8);
        }
        m += 1;
    }
    t
};

/// Pixel-centre coordinates of every column and row of an image, computed once per render
/// (the same expression per pixel as before, so the same bits).
struct Centres {
    x: Vec<f32>,
    y: Vec<f32>,
}

impl Centres {
    fn new(width: usize, height: usize, scale: Vec2) -> Centres {
        let at = |n: usize, s: f32| (0..n).map(|i| (i as f32 + 0.5) * s).collect();
        Centres {
            x: at(width, scale.x),
            y: at(height, scale.y),
        }
    }
}

/// The pixels of a `width × height` image whose centres lie in triangle `t` (barycentrics
/// `≥ −10⁻⁶`, as the locator's test), within the `nrows` rows from `y0`: one span
/// `(row, first, last)` per row that has any, into `spans`. Each row's span comes from the
/// three edge lines, so there is no test per pixel.
fn triangle_spans(
    t: [Vec2; 3],
    width: usize,
    height: usize,
    y0: usize,
    nrows: usize,
    spans: &mut Vec<(u32, u32, u32)>,
) {
    spans.clear();
    let (w, h) = (width as f32, height as f32);
    // Pixel units: pixel x's centre is at x + 0.5.
    let p = t.map(|v| Vec2::new(v.x * w, v.y * h));
    let area2 = (p[1] - p[0]).perp_dot(p[2] - p[0]);
    if area2 == 0.0 || !area2.is_finite() {
        return;
    }
    let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
    let ylo = ceil(lo.y - 0.5).max(y0 as f32);
    let yhi = floor(hi.y - 0.5).min((y0 + nrows - 1) as f32);
    let xlo = ceil(lo.x - 0.5).max(0.0);
    let xhi = floor(hi.x - 0.5).min(w - 1.0);
    if !(yhi >= ylo && xhi >= xlo) {
        return;
    }
    // Edge k (from p[k] to p[k+1]) keeps X with s·(e × (X − p[k])) ≥ −tol, s the orientation:
    // A·X.x + B(X.y) ≥ 0, linear in the row.
    let s = area2.signum();
    let tol = 1e-6 * area2.abs();
    let edges: [(f32, f32, f32); 3] = std::array::from_fn(|k| {
        let (a, b) = (p[k], p[(k + 1) % 3]);
        let e = b - a;
        // s·(e.x·(Y − a.y) − e.y·(X − a.x)) + tol = A·X + c0 + c1·Y
        (-s * e.y, s * (e.y * a.x - e.x * a.y) + tol, s * e.x)
    });
    // SAFETY: SSE2 is part of x86_64.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        simd::edge_rows_sse2(&edges, [ylo as u32, yhi as u32], [xlo, xhi], spans)
    };
    #[cfg(not(target_arch = "x86_64"))]
    edge_rows(&edges, [ylo as u32, yhi as u32], [xlo, xhi], spans);
}

/// The rows `ylo..=yhi` of [`triangle_spans`] within the box's columns `xlo..=xhi`, edge by
/// edge: edge k bounds the span on the left where `A > 0`, on the right where `A < 0`, and
/// where `A = 0` (parallel to the rows) keeps the whole row or none of it.
#[cfg(any(test, not(target_arch = "x86_64")))]
fn edge_rows(
    edges: &[(f32, f32, f32); 3],
    [ylo, yhi]: [u32; 2],
    [xlo, xhi]: [f32; 2],
    spans: &mut Vec<(u32, u32, u32)>,
) {
    for y in ylo..=yhi {
        let py = y as f32 + 0.5;
        let (mut x0, mut x1) = (xlo, xhi);
        for &(a, c0, c1) in edges {
            let b = c1 * py + c0;
            if a > 0.0 {
                x0 = x0.max(ceil(-b / a - 0.5));
            } else if a < 0.0 {
                x1 = x1.min(floor(-b / a - 0.5));
            } else if b < 0.0 {
                x1 = -1.0;
            }
        }
        if x1 >= x0 {
            spans.push((y, x0 as u32, x1 as u32));
        }
    }
}

/// `x.floor()` for pixel coordinates, inline (without SSE4.1 `f32::floor` is a libm call);
/// values beyond ±2³¹ saturate, which the callers' clamping to the image absorbs.
#[inline(always)]
fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// `x.ceil()` for pixel coordinates, as [`floor`].
#[inline(always)]
fn ceil(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t < x { t + 1.0 } else { t }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// The SSE2 rows against the edge-by-edge loop, on random triangles (some with an edge
    /// parallel to the rows, some nearly so, some reaching far beyond the image).
    #[test]
    fn sse2_rows_match_the_portable_loop() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut portable, mut sse2) = (Vec::new(), Vec::new());
        for i in 0..20_000 {
            let scale = [1.0, 1.0, 30.0, 1e-3][i % 4];
            let mut t: [Vec2; 3] =
                std::array::from_fn(|_| Vec2::new(next() - 0.25, next() - 0.25) * scale + 0.5);
            match i % 5 {
                0 => t[1].y = t[0].y,
                1 => t[2].y = t[1].y + 1e-7,
                _ => {}
            }
            let p = t.map(|v| v * 64.0);
            let area2 = (p[1] - p[0]).perp_dot(p[2] - p[0]);
            if area2 == 0.0 {
                continue;
            }
            let (s, tol) = (area2.signum(), 1e-6 * area2.abs());
            let edges: [(f32, f32, f32); 3] = std::array::from_fn(|k| {
                let (a, b) = (p[k], p[(k + 1) % 3]);
                let e = b - a;
                (-s * e.y, s * (e.y * a.x - e.x * a.y) + tol, s * e.x)
            });
            portable.clear();
            sse2.clear();
            edge_rows(&edges, [0, 63], [0.0, 63.0], &mut portable);
            // SAFETY: SSE2 is part of x86_64.
            unsafe { simd::edge_rows_sse2(&edges, [0, 63], [0.0, 63.0], &mut sse2) };
            assert_eq!(portable, sse2, "triangle {t:?}");
        }
    }
}
