//! Flat textures over the unit square: random access `evaluate(p)` and the parallel
//! fixed-resolution renderer (thesis §6.2.1–6.2.2), both through [`Texture::sample`].

use crate::mesh::{Csr, FaceLocator, NO_FACE, barycentric};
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
        let (faces, buckets) = self.face_raster(width, height);
        let mut out = vec![T::default(); width * height];
        let scale = Vec2::new(1.0 / width as f32, 1.0 / height as f32);
        let nf = self.texture.mesh().num_faces();
        out.par_chunks_mut(width * BAND)
            .zip(faces.par_chunks(width * BAND))
            .enumerate()
            .for_each_init(
                || vec![0u32; nf],
                |slot, (band, (rows, face_rows))| {
                    let (y0, nrows) = (band * BAND, rows.len() / width);
                    // Group the band's pixels by face with a counting sort, visiting them in
                    // 4×2 tiles so that each face's batches of 8 are compact (primitives
                    // whose windows miss a batch are skipped; the values do not depend on
                    // the grouping). Slot `n` collects pixels outside the mesh.
                    let band_faces = buckets.get(band);
                    let n = band_faces.len();
                    for (k, &f) in band_faces.iter().enumerate() {
                        slot[f as usize] = k as u32;
                    }
                    let slot_of = |f: u32| {
                        if f == NO_FACE {
                            n
                        } else {
                            slot[f as usize] as usize
                        }
                    };
                    let mut start = vec![0u32; n + 2];
                    for &f in face_rows {
                        start[slot_of(f) + 2] += 1;
                    }
                    for k in 2..n + 2 {
                        start[k] += start[k - 1];
                    }
                    let mut order = vec![0u32; rows.len()];
                    for ty in (0..nrows).step_by(2) {
                        for tx in (0..width).step_by(4) {
                            for y in ty..(ty + 2).min(nrows) {
                                for i in y * width + tx..y * width + (tx + 4).min(width) {
                                    let at = &mut start[slot_of(face_rows[i]) + 1];
                                    order[*at as usize] = i as u32;
                                    *at += 1;
                                }
                            }
                        }
                    }
                    let (mut points, mut samples) = (Vec::new(), Vec::new());
                    for k in 0..=n {
                        let idx = &order[start[k] as usize..start[k + 1] as usize];
                        if idx.is_empty() {
                            continue;
                        }
                        points.clear();
                        points.extend(idx.iter().map(|&i| {
                            let i = i as usize;
                            (Vec2::new((i % width) as f32, (y0 + i / width) as f32) + 0.5) * scale
                        }));
                        samples.clear();
                        samples.resize(idx.len(), Sample::default());
                        if k == n {
                            for (s, &p) in samples.iter_mut().zip(points.iter()) {
                                *s = self.evaluate(p, evaluator);
                            }
                        } else {
                            self.texture.sample_many(
                                &points,
                                band_faces[k],
                                evaluator,
                                &mut samples,
                            );
                        }
                        for (&i, s) in idx.iter().zip(samples.iter()) {
                            rows[i as usize] = map(s);
                        }
                    }
                    if let Some(f) = progress {
                        f(nrows);
                    }
                },
            );
        out
    }

    /// The face under every pixel centre (`NO_FACE` outside the mesh), by rasterising faces
    /// band by band in parallel.
    fn face_raster(&self, width: usize, height: usize) -> (Vec<u32>, Csr) {
        let mesh = self.texture.mesh();
        let (w, h) = (width as f32, height as f32);
        let bands = height.div_ceil(BAND);
        // Bucket faces by the bands their pixel rows overlap.
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for f in 0..mesh.num_faces() as u32 {
            let [a, b, c] = mesh.triangle(f);
            let (lo, hi) = (
                a.y.min(b.y).min(c.y) * h - 0.5,
                a.y.max(b.y).max(c.y) * h - 0.5,
            );
            if hi < 0.0 || lo > h - 1.0 {
                continue;
            }
            let (r0, r1) = (
                lo.ceil().max(0.0) as usize,
                (hi.floor().min(h - 1.0)) as usize,
            );
            if r0 > r1 {
                continue;
            }
            for band in r0 / BAND..=r1 / BAND {
                pairs.push((band as u32, f));
            }
        }
        let buckets = Csr::from_pairs(bands, &pairs);
        let mut out = vec![NO_FACE; width * height];
        out.par_chunks_mut(width * BAND)
            .enumerate()
            .for_each(|(band, rows)| {
                let y0 = band * BAND;
                let nrows = rows.len() / width;
                for &f in buckets.get(band) {
                    let [a, b, c] = mesh.triangle(f);
                    let Some((xlo, xhi, ylo, yhi)) = pixel_box([a, b, c], w, h, y0, nrows) else {
                        continue;
                    };
                    for y in ylo..=yhi {
                        for x in xlo..=xhi {
                            let p = Vec2::new((x as f32 + 0.5) / w, (y as f32 + 0.5) / h);
                            let bary = barycentric(a, b, c, p);
                            if bary.iter().all(|&t| t >= -1e-6) {
                                rows[(y - y0) * width + x] = f;
                            }
                        }
                    }
                }
            });
        (out, buckets)
    }
}

/// The pixels (inclusive ranges `x`, `y`) whose centres may lie in triangle `t`, within the
/// `nrows` rows from `y0` of a `w × h` image; `None` if there are none.
fn pixel_box(
    t: [Vec2; 3],
    w: f32,
    h: f32,
    y0: usize,
    nrows: usize,
) -> Option<(usize, usize, usize, usize)> {
    let [a, b, c] = t;
    let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
    let ylo = (lo.y * h - 0.5).ceil().max(y0 as f32);
    let yhi = (hi.y * h - 0.5).floor().min((y0 + nrows - 1) as f32);
    let xlo = (lo.x * w - 0.5).ceil().max(0.0);
    let xhi = (hi.x * w - 0.5).floor().min(w - 1.0);
    (yhi >= ylo && xhi >= xlo).then_some((xlo as usize, xhi as usize, ylo as usize, yhi as usize))
}
