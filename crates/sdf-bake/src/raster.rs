//! UV-space rasterisation with conservative coverage, band by band (so a 4096² bake never holds
//! a full-size sample buffer), and gutter dilation so bilinear and mipmapped lookups see no seam.

use glam::Vec2;
use rayon::prelude::*;

/// Which triangle a texel samples and where: the texel centre's barycentric coordinates,
/// clamped into the triangle for texels the triangle only touches.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TexelHit {
    /// Triangle index.
    pub triangle: u32,
    /// Barycentric coordinates in that triangle (inside it, sums to 1).
    pub bary: [f32; 3],
}

/// Rows per band of a `size`-wide atlas: 64 up to 2048², fewer beyond, so that a band's
/// working buffers (about 100 bytes a texel while it is baked) stay near 13 MB however wide
/// the atlas; always a multiple of the bake's 16-row batches, so the batches, and the
/// result, do not depend on it.
pub fn band_rows(size: usize) -> usize {
    ((64 * 2048) / size.max(1)).clamp(16, 64) / 16 * 16
}

/// Rasterises the rows `y0..y0 + rows` of a `size × size` atlas at the sample point `offset`
/// within each texel (`(0.5, 0.5)`: the centre). A texel whose sample point lies in a
/// triangle samples it; a texel a triangle only touches (point outside, within half a texel
/// diagonal) samples the nearest point of the nearest such triangle. `candidates` lists the
/// triangles overlapping the band (from [`bucket_triangles`]).
pub fn rasterize_band(
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    candidates: &[u32],
    size: usize,
    (y0, rows): (usize, usize),
    offset: Vec2,
) -> Vec<Option<TexelHit>> {
    let s = size as f32;
    let mut best: Vec<(f32, Option<TexelHit>)> = vec![(f32::MAX, None); size * rows];
    let reach = std::f32::consts::FRAC_1_SQRT_2; // half a texel diagonal, in texels
    for &t in candidates {
        let [a, b, c] = triangles[t as usize].map(|v| uvs[v as usize] * s);
        let (lo, hi) = (a.min(b).min(c) - reach, a.max(b).max(c) + reach);
        let ylo = (lo.y - offset.y).ceil().max(y0 as f32) as usize;
        let yhi = ((hi.y - offset.y).floor()).min((y0 + rows) as f32 - 1.0);
        let xlo = (lo.x - offset.x).ceil().max(0.0) as usize;
        let xhi = ((hi.x - offset.x).floor()).min(s - 1.0);
        if yhi < ylo as f32 || xhi < xlo as f32 {
            continue;
        }
        // A texel farther than `reach` beyond one edge's line is farther than that from the
        // triangle: most texels of the bounding box are rejected on that alone, without the
        // edge search of `closest_point`. The distance to the line is computed from the
        // edge's own endpoints (error ~1e-7 × atlas size, far below the margin), so exactly
        // the texels the full test keeps are kept. Degenerate triangles skip this test.
        let den = (b - a).perp_dot(c - a);
        let sign = if den > 0.0 {
            1.0
        } else if den < 0.0 {
            -1.0
        } else {
            0.0
        };
        let edges = [(a, b), (b, c), (c, a)]
            .map(|(u, v)| (u, (v - u) * (sign / (v - u).length().max(1e-20))));
        let far = reach + 1e-2;
        for y in ylo..=yhi as usize {
            for x in xlo..=xhi as usize {
                let p = Vec2::new(x as f32, y as f32) + offset;
                if edges.iter().any(|&(u, e)| e.perp_dot(p - u) < -far) {
                    continue;
                }
                let (q, bary) = closest_point(a, b, c, p);
                let d = (q - p).length();
                if d > reach {
                    continue;
                }
                let slot = &mut best[(y - y0) * size + x];
                // Inside beats touching; among touching, the nearest wins; ties keep the first.
                if d < slot.0 {
                    *slot = (d, Some(TexelHit { triangle: t, bary }));
                }
            }
        }
    }
    best.into_iter().map(|(_, h)| h).collect()
}

/// Triangles overlapping each band of rows (conservatively, by UV bounding box).
pub fn bucket_triangles(uvs: &[Vec2], triangles: &[[u32; 3]], size: usize) -> Vec<Vec<u32>> {
    let s = size as f32;
    let band = band_rows(size);
    let bands = size.div_ceil(band);
    let mut out = vec![Vec::new(); bands];
    for (t, tri) in triangles.iter().enumerate() {
        let ys = tri.map(|v| uvs[v as usize].y * s);
        let lo = ys.iter().copied().fold(f32::MAX, f32::min) - 1.0;
        let hi = ys.iter().copied().fold(f32::MIN, f32::max) + 1.0;
        if hi < 0.0 || lo > s {
            continue;
        }
        let (b0, b1) = (
            (lo.max(0.0) as usize) / band,
            ((hi.min(s - 1.0)) as usize) / band,
        );
        for band in &mut out[b0..=b1.min(bands - 1)] {
            band.push(t as u32);
        }
    }
    out
}

/// The closest point of triangle `abc` to `p`, with its barycentric coordinates.
fn closest_point(a: Vec2, b: Vec2, c: Vec2, p: Vec2) -> (Vec2, [f32; 3]) {
    let bary = sdf_core::barycentric(a, b, c, p);
    if bary.iter().all(|&x| x >= 0.0) {
        return (p, bary);
    }
    // Outside: nearest point on the three edges.
    let mut best = (f32::MAX, p, [1.0, 0.0, 0.0]);
    for (i, j) in [(0usize, 1usize), (1, 2), (2, 0)] {
        let (u, v) = ([a, b, c][i], [a, b, c][j]);
        let e = v - u;
        let t = ((p - u).dot(e) / e.length_squared().max(1e-20)).clamp(0.0, 1.0);
        let q = u + e * t;
        let d = (q - p).length_squared();
        if d < best.0 {
            let mut w = [0.0; 3];
            w[i] = 1.0 - t;
            w[j] = t;
            best = (d, q, w);
        }
    }
    (best.1, best.2)
}

/// Copies each gutter texel's source into it (nothing for an empty map: one not kept).
/// Sources are covered texels, never gutters, so the order does not matter.
pub fn fill<T: Copy>(values: &mut [T], pairs: &[(u32, u32)]) {
    if values.is_empty() {
        return;
    }
    for &(i, s) in pairs {
        values[i as usize] = values[s as usize];
    }
}

/// Rows of gutter sources found at once: a few MB of pairs, however large the atlas.
const GUTTER_ROWS: usize = 64;

/// The gutter texels of a `size × size` atlas with coverage `covered` and the covered
/// texel each one copies, out to `radius`: its exact Euclidean nearest (ties go to the
/// lower column, and within a column to the lower row). Handed to `apply` as (gutter
/// texel, source texel) pairs, a band of rows at a time, in texel order.
///
/// A separable distance transform (Felzenszwalb and Huttenlocher): a column pass finds the
/// nearest covered row of every texel's column, and a row pass, in parallel, the lower
/// envelope of the parabolas those rows give. Linear in the texels however far the gutters
/// reach, and the same for any thread count. It holds 2 bytes per texel while it runs (an
/// 8192² atlas: 134 MB), so that a large bake's peak stays near its maps'.
pub fn gutters(covered: &[bool], size: usize, radius: usize, mut apply: impl FnMut(&[(u32, u32)])) {
    assert_eq!(covered.len(), size * size, "a square atlas");
    assert!(size < NO_ROW as usize, "atlas sizes stay below 65535");
    let rows = nearest_rows(covered, size);
    let reach = (radius as u64).saturating_mul(radius as u64);
    for y0 in (0..size).step_by(GUTTER_ROWS) {
        let pairs: Vec<(u32, u32)> = (y0..(y0 + GUTTER_ROWS).min(size))
            .into_par_iter()
            .flat_map_iter(|y| {
                let covered = &covered[y * size..(y + 1) * size];
                row_sources(y, &rows[y * size..(y + 1) * size], size)
                    .filter(move |&(x, _)| !covered[x])
                    .filter_map(move |(x, (q, qy))| {
                        let (dx, dy) = (x.abs_diff(q), y.abs_diff(qy));
                        ((dx * dx + dy * dy) as u64 <= reach)
                            .then_some(((y * size + x) as u32, (qy * size + q) as u32))
                    })
            })
            .collect();
        apply(&pairs);
    }
}

/// No covered texel in the column (sizes stay below it: `MAX_SIZE` is 16384).
const NO_ROW: u16 = u16::MAX;

/// Column pass: for every texel the nearest covered row in its own column, first from
/// above, then from below where that is strictly closer; `NO_ROW` for an empty column.
fn nearest_rows(covered: &[bool], size: usize) -> Vec<u16> {
    let mut rows = vec![NO_ROW; size * size];
    let mut last = vec![NO_ROW; size];
    for y in 0..size {
        let line = y * size..(y + 1) * size;
        for ((l, &c), r) in last
            .iter_mut()
            .zip(&covered[line.clone()])
            .zip(&mut rows[line])
        {
            if c {
                *l = y as u16;
            }
            *r = *l;
        }
    }
    last.fill(NO_ROW);
    for y in (0..size).rev() {
        let (line, y) = (y * size..(y + 1) * size, y as u16);
        for ((l, &c), r) in last
            .iter_mut()
            .zip(&covered[line.clone()])
            .zip(&mut rows[line])
        {
            if c {
                *l = y;
            }
            let (below, above) = (*l, *r);
            if below != NO_ROW && (above == NO_ROW || below - y < y - above) {
                *r = below;
            }
        }
    }
    rows
}

/// Row pass for row `y`: texel `x` takes the column `q` minimising `(x − q)² + (y − row_q)²`,
/// from the lower envelope of those parabolas. Yields `(x, (q, row_q))` for every texel, or
/// nothing where no column holds a covered texel.
fn row_sources(y: usize, r: &[u16], size: usize) -> impl Iterator<Item = (usize, (usize, usize))> {
    let height = |q: usize| {
        let d = (y as i64 - r[q] as i64) as f64;
        d * d
    };
    // Parabola apexes of the envelope and where each one starts.
    let mut apex: Vec<usize> = Vec::new();
    let mut from: Vec<f64> = Vec::new();
    for q in (0..size).filter(|&q| r[q] != NO_ROW) {
        let fq = height(q) + (q * q) as f64;
        loop {
            let Some(&p) = apex.last() else {
                apex.push(q);
                from.push(f64::NEG_INFINITY);
                break;
            };
            let fp = height(p) + (p * p) as f64;
            let meet = (fq - fp) / (2.0 * (q - p) as f64);
            if meet <= *from.last().expect("one start per apex") {
                apex.pop();
                from.pop();
            } else {
                apex.push(q);
                from.push(meet);
                break;
            }
        }
    }
    let mut k = 0;
    let n = if apex.is_empty() { 0 } else { size };
    (0..n).map(move |x| {
        while k + 1 < apex.len() && from[k + 1] < x as f64 {
            k += 1;
        }
        let q = apex[k];
        (x, (q, r[q] as usize))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`gutters`] and [`fill`] on one map, as the bake runs them: uncovered texels take
    /// their nearest covered one's value out to `radius` texels (everywhere for
    /// `usize::MAX`) and become covered.
    fn dilate<T: Copy>(colours: &mut [T], covered: &mut [bool], size: usize, radius: usize) {
        let mut filled = Vec::new();
        gutters(covered, size, radius, |pairs| {
            fill(colours, pairs);
            filled.extend(pairs.iter().map(|&(i, _)| i));
        });
        for i in filled {
            covered[i as usize] = true;
        }
    }

    #[test]
    fn full_square_is_covered_once() {
        let uvs = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let size = 32;
        let buckets = bucket_triangles(&uvs, &tris, size);
        let mut hits = Vec::new();
        for (b, cands) in buckets.iter().enumerate() {
            let band = band_rows(size);
            let rows = band.min(size - b * band);
            hits.extend(rasterize_band(
                &uvs,
                &tris,
                cands,
                size,
                (b * band, rows),
                Vec2::splat(0.5),
            ));
        }
        assert!(hits.iter().all(|h| h.is_some()));
        for h in hits.iter().flatten() {
            assert!(
                h.bary.iter().all(|&x| x >= -1e-6)
                    && (h.bary.iter().sum::<f32>() - 1.0).abs() < 1e-5
            );
        }
    }

    #[test]
    fn thin_triangle_still_gets_texels() {
        // A sliver thinner than a texel covers no texel centre but must still be sampled.
        let uvs = [
            Vec2::new(0.1, 0.5),
            Vec2::new(0.9, 0.501),
            Vec2::new(0.9, 0.502),
        ];
        let tris = [[0, 1, 2]];
        let size = 64;
        let buckets = bucket_triangles(&uvs, &tris, size);
        let n: usize = buckets
            .iter()
            .enumerate()
            .map(|(b, c)| {
                let band = band_rows(size);
                let rows = band.min(size - b * band);
                rasterize_band(&uvs, &tris, c, size, (b * band, rows), Vec2::splat(0.5))
                    .iter()
                    .flatten()
                    .count()
            })
            .sum();
        assert!(
            n >= 40,
            "conservative coverage gives the sliver a row of texels, got {n}"
        );
    }

    #[test]
    fn dilation_fills_the_gutter() {
        let size = 16;
        let mut colours = vec![[0u8; 3]; size * size];
        let mut covered = vec![false; size * size];
        colours[5 * size + 5] = [200, 10, 10];
        covered[5 * size + 5] = true;
        dilate(&mut colours, &mut covered, size, 3);
        assert_eq!(colours[7 * size + 7], [200, 10, 10]);
        assert_eq!(colours[5 * size + 8], [200, 10, 10]);
        assert!(!covered[8 * size + 8], "4.2 texels away: beyond the radius");
        assert!(!covered[5 * size + 9]);
    }

    /// The transform against brute force: every filled texel takes a covered texel at the
    /// least Euclidean distance.
    #[test]
    fn dilation_takes_the_nearest_covered_texel() {
        let size = 37;
        let mut state = 0x9e37_79b9_u32;
        let mut covered: Vec<bool> = (0..size * size)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                state.is_multiple_of(23)
            })
            .collect();
        let original = covered.clone();
        let sites: Vec<usize> = (0..size * size).filter(|&i| original[i]).collect();
        assert!(sites.len() > 20);
        let mut colours: Vec<usize> = (0..size * size).collect();
        dilate(&mut colours, &mut covered, size, usize::MAX);
        let dist2 = |i: usize, j: usize| {
            let (dx, dy) = ((i % size).abs_diff(j % size), (i / size).abs_diff(j / size));
            dx * dx + dy * dy
        };
        for i in 0..size * size {
            assert!(covered[i]);
            let s = colours[i];
            assert!(original[s], "texel {i} took the uncovered {s}");
            let best = sites.iter().map(|&j| dist2(i, j)).min().unwrap();
            assert_eq!(dist2(i, s), best, "texel {i}");
        }
    }
}

/// What is wrong with a UV layout for holding one unique surface texture.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UvReport {
    /// Fraction of covered texels (at a coarse test resolution) claimed by more than one
    /// triangle's interior: overlapping or stacked charts.
    pub overlap: f32,
    /// Fraction of the UV area whose winding is opposite to the majority: mirrored charts.
    pub mirrored: f32,
}

/// Fraction of the surface area whose triangles get less than 1/16 of the layout's mean
/// texel density (UV area per surface area): such parts, often collapsed to lines in UV
/// space, come out smeared.
pub fn starved_area(positions: &[glam::Vec3], uvs: &[Vec2], triangles: &[[u32; 3]]) -> f32 {
    let areas: Vec<(f64, f64)> = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| positions[v as usize].as_dvec3());
            let [p, q, r] = t.map(|v| uvs[v as usize].as_dvec2());
            (
                0.5 * (b - a).cross(c - a).length(),
                0.5 * (q - p).perp_dot(r - p).abs(),
            )
        })
        .collect();
    let (total3, total_uv) = areas
        .iter()
        .fold((0.0, 0.0), |(s, u), &(a, b)| (s + a, u + b));
    if total3 <= 0.0 || total_uv <= 0.0 {
        return 1.0;
    }
    let mean = total_uv / total3;
    let starved: f64 = areas
        .iter()
        .filter(|&&(a3, auv)| a3 > 0.0 && auv < a3 * mean / 16.0)
        .map(|&(a3, _)| a3)
        .sum();
    (starved / total3) as f32
}

/// Checks a layout at 512² for overlapping and mirrored charts.
pub fn check_layout(uvs: &[Vec2], triangles: &[[u32; 3]]) -> UvReport {
    const N: usize = 512;
    let s = N as f32;
    let mut count = vec![0u8; N * N];
    let (mut pos, mut neg) = (0.0f64, 0.0f64);
    for tri in triangles {
        let [a, b, c] = tri.map(|v| uvs[v as usize] * s);
        let area = 0.5 * (b - a).perp_dot(c - a) as f64;
        if area > 0.0 {
            pos += area;
        } else {
            neg -= area;
        }
        let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
        let (x0, x1) = (
            (lo.x - 0.5).ceil().max(0.0) as usize,
            ((hi.x - 0.5).floor()).min(s - 1.0),
        );
        let (y0, y1) = (
            (lo.y - 0.5).ceil().max(0.0) as usize,
            ((hi.y - 0.5).floor()).min(s - 1.0),
        );
        if x1 < x0 as f32 || y1 < y0 as f32 {
            continue;
        }
        for y in y0..=y1 as usize {
            for x in x0..=x1 as usize {
                let w = sdf_core::barycentric(a, b, c, Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                // Strictly inside, so texels on a shared edge do not count twice.
                if w.iter().all(|&t| t > 1e-4) {
                    let k = &mut count[y * N + x];
                    *k = k.saturating_add(1);
                }
            }
        }
    }
    let covered = count.iter().filter(|&&k| k > 0).count().max(1);
    let overlapped = count.iter().filter(|&&k| k > 1).count();
    UvReport {
        overlap: overlapped as f32 / covered as f32,
        mirrored: (pos.min(neg) / (pos + neg).max(1e-12)) as f32,
    }
}

#[cfg(test)]
mod layout_tests {
    use super::*;

    #[test]
    fn overlap_and_mirroring_are_found() {
        let uvs = [
            Vec2::new(0.1, 0.1),
            Vec2::new(0.9, 0.1),
            Vec2::new(0.9, 0.9),
            Vec2::new(0.1, 0.9),
        ];
        let clean = check_layout(&uvs, &[[0, 1, 2], [0, 2, 3]]);
        assert!(clean.overlap < 0.01 && clean.mirrored < 0.01, "{clean:?}");
        let stacked = check_layout(&uvs, &[[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
        assert!(stacked.overlap > 0.3, "{stacked:?}");
        let mirrored = check_layout(&uvs, &[[0, 1, 2], [0, 3, 2]]);
        assert!(mirrored.mirrored > 0.3, "{mirrored:?}");
    }
}
