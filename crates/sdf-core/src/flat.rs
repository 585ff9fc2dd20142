//! Flat textures over the unit square: random access `evaluate(p)` and the parallel
//! fixed-resolution renderer (thesis §6.2.1–6.2.2), both through [`Texture::sample`].

use crate::field::{Batch, LANES};
use crate::mesh::{Csr, FaceLocator};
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
                    batches.gather(spans, y0, width, scale);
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
    /// rows from `y0` in increasing order, in an image `width` pixels wide whose pixel size
    /// is `scale`): strip by strip of 4 rows, column by column, alternate strips right to
    /// left (see [`FlatTexture::render`]).
    fn gather(&mut self, spans: &[(u32, u32, u32)], y0: usize, width: usize, scale: Vec2) {
        self.batches.clear();
        self.pixels.clear();
        // The batch being filled: coordinates, pixels, lane count, and the least and
        // greatest coordinates so far (for its bounds, without a pass over the lanes).
        let mut coords = [[0.0f32; LANES]; 2];
        let mut lanes = [0u32; LANES];
        let mut n = 0usize;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for (s, strip) in spans.chunk_by(|a, b| a.0 / 4 == b.0 / 4).enumerate() {
            let x0 = strip.iter().map(|s| s.1).min().unwrap_or(0);
            let x1 = strip.iter().map(|s| s.2).max().unwrap_or(0);
            // The strip's rows (at most 4): span, first pixel and centre y, once.
            let mut at = [(0u32, 0u32, 0usize, 0.0f32); 4];
            for (r, &(y, a, b)) in at.iter_mut().zip(strip) {
                *r = (a, b, (y as usize - y0) * width, (y as f32 + 0.5) * scale.y);
            }
            let at = &at[..strip.len().min(4)];
            let reverse = s % 2 == 1;
            for i in 0..=x1 - x0 {
                let x = if reverse { x1 - i } else { x0 + i };
                let px = (x as f32 + 0.5) * scale.x;
                for &(a, b, row, py) in at {
                    if a <= x && x <= b {
                        let l = n % LANES; // `n` itself (< LANES here); spares a bounds check
                        coords[0][l] = px;
                        coords[1][l] = py;
                        lanes[l] = (row + x as usize) as u32;
                        // Plain comparisons (pixel centres are finite and positive).
                        lo = [
                            if px < lo[0] { px } else { lo[0] },
                            if py < lo[1] { py } else { lo[1] },
                        ];
                        hi = [
                            if px > hi[0] { px } else { hi[0] },
                            if py > hi[1] { py } else { hi[1] },
                        ];
                        n = l + 1;
                        if n == LANES {
                            self.close(&coords, &lanes, n, lo, hi);
                            n = 0;
                            (lo, hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
                        }
                    }
                }
            }
        }
        if n > 0 {
            self.close(&coords, &lanes, n, lo, hi);
        }
    }

    /// Adds the batch of the first `n` (1 to [`LANES`]) lanes of `coords` and `pixels`, its
    /// unused lanes repeating the last pixel (as [`Batch::new`] fills them).
    #[inline]
    fn close(
        &mut self,
        coords: &[[f32; LANES]; 2],
        pixels: &[u32; LANES],
        n: usize,
        lo: [f32; 2],
        hi: [f32; 2],
    ) {
        let mut all = [[0.0f32; LANES]; 3];
        for (c, src) in all.iter_mut().zip(coords) {
            *c = *src;
            c[n..].fill(src[n - 1]);
        }
        let (lo, hi) = ([lo[0], lo[1], 0.0], [hi[0], hi[1], 0.0]);
        self.batches.push(Batch::from_bounds(all, n, 2, lo, hi));
        self.pixels.push(*pixels);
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
        edge_rows_sse2(&edges, [ylo as u32, yhi as u32], [xlo, xhi], spans)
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

/// [`edge_rows`] with the three edges side by side in SSE2 lanes (and a fourth that bounds
/// nothing): per row a few vector operations instead of a branch, a division and a rounding
/// per edge, giving exactly the same spans (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
fn edge_rows_sse2(
    edges: &[(f32, f32, f32); 3],
    [ylo, yhi]: [u32; 2],
    [xlo, xhi]: [f32; 2],
    spans: &mut Vec<(u32, u32, u32)>,
) {
    use std::arch::x86_64::*;
    let lanes =
        |f: fn(&(f32, f32, f32)) -> f32| _mm_setr_ps(f(&edges[0]), f(&edges[1]), f(&edges[2]), 0.0);
    let (a, c0, c1) = (lanes(|e| e.0), lanes(|e| e.1), lanes(|e| e.2));
    let (zero, one) = (_mm_setzero_ps(), _mm_set1_ps(1.0));
    let (left, right, flat) = (
        _mm_cmpgt_ps(a, zero),
        _mm_cmplt_ps(a, zero),
        _mm_cmpeq_ps(a, zero),
    );
    // Where A = 0 the quotient is not used; dividing by 1 keeps it finite.
    let div = _mm_or_ps(_mm_andnot_ps(flat, a), _mm_and_ps(flat, one));
    let (neg_inf, pos_inf) = (_mm_set1_ps(f32::NEG_INFINITY), _mm_set1_ps(f32::INFINITY));
    // Truncation turns values beyond i32 into i32::MIN where `as i32` saturates: clamped
    // first, they agree wherever it matters (beyond ±2³¹ the span is empty or unbounded on
    // that side either way, as in `ceil` and `floor`).
    let (vmin, vmax) = (_mm_set1_ps(-2_147_483_648.0), _mm_set1_ps(2_147_483_520.0));
    let (box_lo, box_hi) = (_mm_set_ss(xlo), _mm_set_ss(xhi));
    for y in ylo..=yhi {
        let py = _mm_set1_ps(y as f32 + 0.5);
        let b = _mm_add_ps(_mm_mul_ps(c1, py), c0);
        let v = _mm_sub_ps(
            _mm_div_ps(_mm_xor_ps(b, _mm_set1_ps(-0.0)), div),
            _mm_set1_ps(0.5),
        );
        let v = _mm_min_ps(_mm_max_ps(v, vmin), vmax);
        let t = _mm_cvtepi32_ps(_mm_cvttps_epi32(v));
        let up = _mm_add_ps(t, _mm_and_ps(_mm_cmplt_ps(t, v), one));
        let down = _mm_sub_ps(t, _mm_and_ps(_mm_cmpgt_ps(t, v), one));
        let lo = _mm_or_ps(_mm_and_ps(left, up), _mm_andnot_ps(left, neg_inf));
        let hi = _mm_or_ps(_mm_and_ps(right, down), _mm_andnot_ps(right, pos_inf));
        let cut = _mm_movemask_ps(_mm_and_ps(flat, _mm_cmplt_ps(b, zero)));
        // Maximum and minimum over the lanes and the box (no NaN or −0 occurs, so the order
        // is immaterial).
        let lo = _mm_max_ps(lo, _mm_movehl_ps(lo, lo));
        let lo = _mm_max_ss(_mm_max_ss(lo, _mm_shuffle_ps(lo, lo, 1)), box_lo);
        let hi = _mm_min_ps(hi, _mm_movehl_ps(hi, hi));
        let hi = _mm_min_ss(_mm_min_ss(hi, _mm_shuffle_ps(hi, hi, 1)), box_hi);
        let (x0, x1) = (_mm_cvtss_f32(lo), _mm_cvtss_f32(hi));
        if cut == 0 && x1 >= x0 {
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
            unsafe { edge_rows_sse2(&edges, [0, 63], [0.0, 63.0], &mut sse2) };
            assert_eq!(portable, sse2, "triangle {t:?}");
        }
    }
}
