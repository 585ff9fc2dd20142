//! Cutting concave charts in two before packing: a chart shaped like an L or a C keeps
//! the space inside its bend empty whatever the packer does, while its two arms pack
//! tightly. A piece of a parameterised chart keeps its UVs, so a cut costs a seam but no
//! stretch and no solve.

use glam::DVec2;
use rayon::prelude::*;
use sdf_core::DisjointSets;

use crate::lscm::ChartUv;
use crate::pack::{convex_hull_area, edge_runs, edge_uses};

/// Charts with fewer triangles are left whole (a few triangles' notch is what the packer's
/// texel footprints blur anyway).
const MIN_TRIANGLES: usize = 50;
/// Charts covering at least this share of their convex hull are left whole.
const SOLID: f64 = 0.85;
/// A cut must raise the area over the summed hull areas by this much.
const GAIN: f64 = 0.05;
/// Cut directions tried (evenly over a half-turn) and area fractions at which to cut.
const DIRECTIONS: usize = 8;
const FRACTIONS: [f64; 7] = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
/// Models with this many charts or more are left as they are.
const MAX_CHARTS: usize = 1000;
/// Histogram bins for the cut positions.
const BINS: usize = 256;
/// Best cuts tried for two pieces.
const TRIES: usize = 6;
/// Levels of cuts: a chart, then its pieces once more (four pieces at most).
const DEPTH: usize = 2;

/// Every chart, with the concave ones cut into pieces (in order: a chart's pieces replace
/// it where it stood).
pub(crate) fn cut_concave(charts: Vec<ChartUv>) -> Vec<ChartUv> {
    // Among many charts the small ones fill the bends of the large (ogre's 1 225 and beast's
    // 1 079 pack 0.01 tighter whole); among few, the bends stay empty.
    if charts.len() >= MAX_CHARTS {
        return charts;
    }
    // In parallel, collected in order: the same charts for any thread count.
    charts
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            cut(c, DEPTH, &mut out);
            out
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect()
}

fn cut(chart: ChartUv, depth: usize, out: &mut Vec<ChartUv>) {
    let split = (depth > 0 && chart.corners.len() >= MIN_TRIANGLES)
        .then(|| {
            let uses = edge_uses(&chart.corners);
            let tri = triangle_areas(&chart);
            // The best cut that leaves exactly two pieces: a line through several arms of a
            // chart would add seams for little. Triangles go by their centroid's side.
            cuts(&chart, &tri, &uses).into_iter().find_map(|(d, t)| {
                let side: Vec<bool> = tri.iter().map(|&(_, m)| m.dot(d) >= t).collect();
                if side.iter().all(|&s| s == side[0]) {
                    return None;
                }
                let p = pieces(&chart, &uses, &side);
                (p.len() == 2).then_some(p)
            })
        })
        .flatten();
    match split {
        Some(parts) => {
            for piece in parts {
                cut(piece, depth - 1, out);
            }
        }
        None => out.push(chart),
    }
}

/// UV area of each triangle (absolute) and its centroid.
fn triangle_areas(c: &ChartUv) -> Vec<(f64, DVec2)> {
    c.corners
        .iter()
        .map(|k| {
            let [a, b, d] = k.map(|v| c.uv[v as usize]);
            let e = (b - a).perp_dot(d - a);
            (0.5 * e.abs(), (a + b + d) / 3.0)
        })
        .collect()
}

/// The chart's boundary edges (used by one triangle), as pairs of UV positions.
fn boundary(c: &ChartUv, uses: &[(u32, u32, u32)]) -> Vec<(DVec2, DVec2)> {
    edge_runs(uses)
        .filter_map(|run| match run {
            [(a, b, _)] => Some((c.uv[*a as usize], c.uv[*b as usize])),
            _ => None,
        })
        .collect()
}

/// Hull areas of the two sides of the line `x·d = t` through the region `edges` bound:
/// each side's hull is that of its boundary points and of where the boundary crosses the
/// line.
fn side_hulls(edges: &[(DVec2, DVec2)], d: DVec2, t: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for &(a, b) in edges {
        let (pa, pb) = (a.dot(d) - t, b.dot(d) - t);
        for (x, px) in [(a, pa), (b, pb)] {
            if px < 0.0 { lo.push(x) } else { hi.push(x) }
        }
        if (pa < 0.0) != (pb < 0.0) {
            let x = a + (b - a) * (pa / (pa - pb));
            lo.push(x);
            hi.push(x);
        }
    }
    (convex_hull_area(&lo), convex_hull_area(&hi))
}

/// The straight cuts `x·d = t` that raise the chart's area over its pieces' summed hull
/// areas enough, best first (a few at most); none for a chart that is nearly convex. `tri`:
/// the chart's [`triangle_areas`].
fn cuts(c: &ChartUv, tri: &[(f64, DVec2)], uses: &[(u32, u32, u32)]) -> Vec<(DVec2, f64)> {
    let area: f64 = tri.iter().map(|t| t.0).sum();
    // A chart's hull is its boundary's.
    let edges = boundary(c, uses);
    let ends: Vec<DVec2> = edges.iter().flat_map(|&(a, b)| [a, b]).collect();
    let hull = convex_hull_area(&ends);
    if !(area > 0.0 && hull > 0.0) || area >= SOLID * hull {
        return Vec::new();
    }
    let mut found: Vec<(f64, DVec2, f64)> = Vec::new();
    for k in 0..DIRECTIONS {
        let (s, co) = (std::f64::consts::PI * k as f64 / DIRECTIONS as f64).sin_cos();
        let d = DVec2::new(co, s);
        // The cut positions at area fractions along `d`, from a histogram of the
        // triangles' centroids (a sort per direction cost more than the rest together).
        let along: Vec<f64> = tri.iter().map(|&(_, m)| m.dot(d)).collect();
        let (lo, hi) = along
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        let width = (hi - lo) / BINS as f64;
        if width.is_nan() || width <= 0.0 {
            continue;
        }
        let mut bins = [0.0f64; BINS];
        for (x, &(a, _)) in along.iter().zip(tri) {
            bins[(((x - lo) / width) as usize).min(BINS - 1)] += a;
        }
        let (mut acc, mut b) = (0.0, 0);
        for f in FRACTIONS {
            while b + 1 < BINS && acc + bins[b] < f * area {
                acc += bins[b];
                b += 1;
            }
            let t = lo
                + width
                    * (b as f64
                        + ((f * area - acc) / bins[b].max(f64::MIN_POSITIVE)).clamp(0.0, 1.0));
            let (h0, h1) = side_hulls(&edges, d, t);
            let score = area / (h0 + h1);
            if score >= area / hull + GAIN {
                found.push((score, d, t));
            }
        }
    }
    // Best first; ties by the order tried.
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    found
        .into_iter()
        .take(TRIES)
        .map(|(_, d, t)| (d, t))
        .collect()
}

/// The edge-connected pieces of each side of the cut, as charts of their own (`uses`: the
/// chart's [`edge_uses`]).
fn pieces(c: &ChartUv, uses: &[(u32, u32, u32)], side: &[bool]) -> Vec<ChartUv> {
    let n = c.corners.len();
    let mut sets = DisjointSets::new(n);
    for run in edge_runs(uses) {
        if let [(_, _, u), (_, _, t)] = run
            && side[*u as usize] == side[*t as usize]
        {
            sets.join(*u, *t);
        }
    }
    // Pieces in order of their first triangle, each with its vertices in first-use order.
    let mut piece_of = std::collections::HashMap::new();
    // (piece, the piece's vertex of each chart vertex)
    let mut out: Vec<(ChartUv, Vec<u32>)> = Vec::new();
    for t in 0..n {
        let root = sets.find(t as u32);
        let p = *piece_of.entry(root).or_insert_with(|| {
            let piece = ChartUv {
                tris: Vec::new(),
                corners: Vec::new(),
                uv: Vec::new(),
            };
            out.push((piece, vec![u32::MAX; c.uv.len()]));
            out.len() - 1
        });
        let (piece, local) = &mut out[p];
        piece.tris.push(c.tris[t]);
        let corners = c.corners[t].map(|v| {
            if local[v as usize] == u32::MAX {
                local[v as usize] = piece.uv.len() as u32;
                piece.uv.push(c.uv[v as usize]);
            }
            local[v as usize]
        });
        piece.corners.push(corners);
    }
    out.into_iter().map(|(piece, _)| piece).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chart of unit squares (two triangles each) over the cells `keep` accepts in an
    /// `n`×`n` grid.
    fn grid_chart(n: u32, keep: impl Fn(u32, u32) -> bool) -> ChartUv {
        let v = |x: u32, y: u32| y * (n + 1) + x;
        let uv = (0..=n)
            .flat_map(|y| (0..=n).map(move |x| DVec2::new(x as f64, y as f64)))
            .collect();
        let corners: Vec<[u32; 3]> = (0..n)
            .flat_map(|y| (0..n).map(move |x| (x, y)))
            .filter(|&(x, y)| keep(x, y))
            .flat_map(|(x, y)| {
                [
                    [v(x, y), v(x + 1, y), v(x + 1, y + 1)],
                    [v(x, y), v(x + 1, y + 1), v(x, y + 1)],
                ]
            })
            .collect();
        ChartUv {
            tris: (0..corners.len() as u32).collect(),
            corners,
            uv,
        }
    }

    /// The UV triangle of each global triangle.
    fn uv_triangles(charts: &[ChartUv]) -> Vec<(u32, [DVec2; 3])> {
        let mut out: Vec<(u32, [DVec2; 3])> = charts
            .iter()
            .flat_map(|c| {
                c.tris
                    .iter()
                    .zip(&c.corners)
                    .map(|(&t, k)| (t, k.map(|v| c.uv[v as usize])))
            })
            .collect();
        out.sort_by_key(|x| x.0);
        out
    }

    #[test]
    fn an_l_is_cut_in_two_and_keeps_its_uvs() {
        let l = grid_chart(20, |x, y| x < 8 || y < 8);
        let before = uv_triangles(std::slice::from_ref(&l));
        let cut = cut_concave(vec![l]);
        assert!(cut.len() >= 2, "{} pieces", cut.len());
        // Every triangle exactly once, with the same UVs; each piece's ids sorted.
        assert_eq!(uv_triangles(&cut), before);
        for c in &cut {
            assert!(c.tris.windows(2).all(|w| w[0] < w[1]));
        }
        // The pieces are nearer convex than the L.
        let area: f64 = before.len() as f64 / 2.0;
        let hulls: f64 = cut.iter().map(|c| convex_hull_area(&c.uv)).sum();
        assert!(area / hulls > 0.9, "solidity {}", area / hulls);
    }

    #[test]
    fn convex_and_small_charts_stay_whole() {
        let square = grid_chart(20, |_, _| true);
        assert_eq!(cut_concave(vec![square]).len(), 1);
        let small_l = grid_chart(6, |x, y| x < 2 || y < 2);
        assert!(small_l.corners.len() < MIN_TRIANGLES);
        assert_eq!(cut_concave(vec![small_l]).len(), 1);
    }
}
