//! Packing: every chart at one global texel density, rotated to its minimum-area bounding
//! rectangle, rasterised conservatively and placed bottom-left-first on a texel bitmap (so
//! small charts fill the holes big ones leave), longest first, in the best of four
//! quarter-turns, with `padding` empty texels between charts. The density is searched so
//! that the packing just fits the square, then a few slightly larger densities are tried.

use glam::DVec2;
use rayon::prelude::*;

use crate::Error;
use crate::lscm::ChartUv;

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Andrew's monotone chain; returns the hull counter-clockwise.
fn convex_hull(pts: &[DVec2]) -> Vec<DVec2> {
    let mut p: Vec<DVec2> = pts.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(
                    hull[hull.len() - 1] - hull[hull.len() - 2],
                    q - hull[hull.len() - 2],
                ) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Area of the convex hull of `pts`.
pub(crate) fn convex_hull_area(pts: &[DVec2]) -> f64 {
    let hull = convex_hull(pts);
    let n = hull.len();
    0.5 * (0..n)
        .map(|i| cross(hull[i], hull[(i + 1) % n]))
        .sum::<f64>()
}

/// Rotates the chart so its bounding rectangle has minimum area (one hull edge is always
/// flush with that rectangle) and moves its corner to the origin.
fn orient(uv: &[DVec2]) -> Vec<DVec2> {
    let hull = convex_hull(uv);
    let mut best = (f64::INFINITY, DVec2::X);
    for i in 0..hull.len() {
        let Some(d) = (hull[(i + 1) % hull.len()] - hull[i]).try_normalize() else {
            continue;
        };
        let (mut lo, mut hi) = (DVec2::MAX, DVec2::MIN);
        for &h in &hull {
            let q = DVec2::new(h.dot(d), cross(d, h));
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let a = (hi - lo).x * (hi - lo).y;
        if a < best.0 {
            best = (a, d);
        }
    }
    let d = best.1;
    let rot: Vec<DVec2> = uv
        .iter()
        .map(|p| DVec2::new(p.dot(d), cross(d, *p)))
        .collect();
    let lo = rot.iter().fold(DVec2::MAX, |lo, p| lo.min(*p));
    rot.into_iter().map(|p| p - lo).collect()
}

/// Every use of an edge by a triangle of `corners`, as (from, to, triangle), sorted so that
/// the uses of one edge lie side by side, in triangle order (see [`edge_runs`]).
pub(crate) fn edge_uses(corners: &[[u32; 3]]) -> Vec<(u32, u32, u32)> {
    let mut uses: Vec<(u32, u32, u32)> = Vec::with_capacity(3 * corners.len());
    for (k, c) in corners.iter().enumerate() {
        for e in 0..3 {
            uses.push((c[e], c[(e + 1) % 3], k as u32));
        }
    }
    uses.sort_unstable_by_key(|&(a, b, k)| (a.min(b), a.max(b), k));
    uses
}

/// The uses of each edge in [`edge_uses`]: one for a boundary edge, two for an inner one.
pub(crate) fn edge_runs(uses: &[(u32, u32, u32)]) -> impl Iterator<Item = &[(u32, u32, u32)]> {
    uses.chunk_by(|x, y| (x.0.min(x.1), x.0.max(x.1)) == (y.0.min(y.1), y.0.max(y.1)))
}

/// A chart's boundary: the triangles with a boundary edge and those edges, so that a large
/// chart's footprint costs its perimeter rather than its triangle count.
struct Outline {
    tris: Vec<u32>,
    edges: Vec<(u32, u32)>,
}

/// Charts with fewer triangles are rasterised whole.
const OUTLINE_ABOVE: usize = 64;

impl Outline {
    /// `None` for small charts, and where an edge is used more than twice or twice the
    /// same way (then the even-odd fill could be wrong, and every triangle is drawn).
    fn new(corners: &[[u32; 3]]) -> Option<Outline> {
        if corners.len() <= OUTLINE_ABOVE {
            return None;
        }
        let mut tris = Vec::new();
        let mut edges = Vec::new();
        for run in edge_runs(&edge_uses(corners)) {
            match run {
                [(a, b, k)] => {
                    tris.push(*k);
                    edges.push((*a, *b));
                }
                [x, y] if x.0 == y.1 => {}
                _ => return None,
            }
        }
        tris.sort_unstable();
        tris.dedup();
        Some(Outline { tris, edges })
    }
}

/// A chart's conservative texel footprint.
struct Mask {
    w: usize,
    h: usize,
    bits: Vec<bool>,
}

impl Mask {
    /// Marks every texel the triangle touches (closed squares against the closed triangle,
    /// with a hair of slack so that rounding can only add texels): per row of texels, the
    /// triangle's x-extent within that slab.
    fn raster(pts: &[DVec2], corners: &[[u32; 3]], outline: Option<&Outline>) -> Mask {
        let hi = pts.iter().fold(DVec2::ZERO, |hi, p| hi.max(*p));
        let w = hi.x.floor() as usize + 1;
        let h = hi.y.floor() as usize + 1;
        let mut mask = Mask {
            w,
            h,
            bits: vec![false; w * h],
        };
        match outline {
            None => {
                for c in corners {
                    mask.triangle(c.map(|v| pts[v as usize]));
                }
            }
            Some(outline) => {
                for &k in &outline.tris {
                    mask.triangle(corners[k as usize].map(|v| pts[v as usize]));
                }
                mask.fill_inside(pts, &outline.edges);
            }
        }
        mask
    }

    /// Marks the texels the triangle touches.
    fn triangle(&mut self, t: [DVec2; 3]) {
        const SLACK: f64 = 1e-6;
        let (w, h) = (self.w, self.h);
        let bits = &mut self.bits;
        let lo = t[0].min(t[1]).min(t[2]);
        let up = t[0].max(t[1]).max(t[2]);
        // A cast to usize is the floor here: it truncates, and saturates below zero.
        let y0 = (lo.y - SLACK) as usize;
        let y1 = ((up.y + SLACK) as usize).min(h - 1);
        for y in y0..=y1 {
            let (s0, s1) = (y as f64 - SLACK, y as f64 + 1.0 + SLACK);
            let (mut xa, mut xb) = (f64::INFINITY, f64::NEG_INFINITY);
            // Plain comparisons rather than `f64::min`: nothing here is NaN.
            let mut take = |x: f64| {
                if x < xa {
                    xa = x;
                }
                if x > xb {
                    xb = x;
                }
            };
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                if (s0..=s1).contains(&a.y) {
                    take(a.x);
                }
                for sy in [s0, s1] {
                    if (a.y < sy) != (b.y < sy) {
                        take(a.x + (b.x - a.x) * (sy - a.y) / (b.y - a.y));
                    }
                }
            }
            if xa > xb {
                continue;
            }
            let x0 = (xa - SLACK) as usize;
            let x1 = ((xb + SLACK) as usize).min(w - 1);
            if x0 <= x1 {
                bits[y * w + x0..=y * w + x1].fill(true);
            }
        }
    }

    /// Marks the texels whose centre is inside the chart (even-odd over its boundary
    /// edges). With the boundary triangles rasterised too, that is every texel the chart
    /// touches: one that no boundary edge crosses is wholly inside or wholly outside.
    fn fill_inside(&mut self, pts: &[DVec2], edges: &[(u32, u32)]) {
        let mut cross: Vec<(u32, f64)> = Vec::new();
        for &(a, b) in edges {
            let (pa, pb) = (pts[a as usize], pts[b as usize]);
            let (lo, hi) = if pa.y <= pb.y { (pa, pb) } else { (pb, pa) };
            // Rows whose centre line `y + 0.5` is in `[lo.y, hi.y)`.
            let y0 = (lo.y - 0.5).ceil().max(0.0) as usize;
            let y1 = ((hi.y - 0.5).ceil().max(0.0) as usize).min(self.h);
            for y in y0..y1 {
                let c = y as f64 + 0.5;
                cross.push((y as u32, lo.x + (hi.x - lo.x) * (c - lo.y) / (hi.y - lo.y)));
            }
        }
        cross.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        for row in cross.chunk_by(|a, b| a.0 == b.0) {
            let y = row[0].0 as usize;
            for pair in row.chunks_exact(2) {
                // Texels whose centre `x + 0.5` is in `[x0, x1)`.
                let x0 = (pair[0].1 - 0.5).ceil().max(0.0) as usize;
                let x1 = ((pair[1].1 - 0.5).ceil().max(0.0) as usize).min(self.w);
                if x0 < x1 {
                    self.bits[y * self.w + x0..y * self.w + x1].fill(true);
                }
            }
        }
    }

    /// Horizontal runs `(row, start, len)` of the mask turned by 0, 1, 2 and 3 quarter
    /// turns counter-clockwise (a quarter turn takes texel `(x, y)` to `(h - 1 - y, x)`),
    /// longest first (they find obstacles soonest). Turned rows are this mask's columns.
    fn runs(&self) -> [Vec<(u32, u32, u32)>; 4] {
        let (w, h) = (self.w as u32, self.h as u32);
        let mut out: [Vec<(u32, u32, u32)>; 4] = Default::default();
        for (y, row) in self.bits.chunks_exact(self.w).enumerate() {
            let y = y as u32;
            line_runs(row, |s, len| {
                out[0].push((y, s, len));
                out[2].push((h - 1 - y, w - s - len, len));
            });
        }
        // Column runs in one pass over the rows (in memory order): where each column's
        // current run started, or `NONE`.
        const NONE: u32 = u32::MAX;
        let mut start = vec![NONE; self.w];
        let mut column_run = |x: usize, s: u32, end: u32| {
            let (x, len) = (x as u32, end - s);
            out[1].push((x, h - s - len, len));
            out[3].push((w - 1 - x, s, len));
        };
        for (y, row) in self.bits.chunks_exact(self.w).enumerate() {
            for (x, (&b, s)) in row.iter().zip(&mut start).enumerate() {
                if b && *s == NONE {
                    *s = y as u32;
                } else if !b && *s != NONE {
                    column_run(x, *s, y as u32);
                    *s = NONE;
                }
            }
        }
        for (x, &s) in start.iter().enumerate().filter(|(_, s)| **s != NONE) {
            column_run(x, s, h);
        }
        // Rows in bit-reversed order (middle, quarters, eighths, ...): an obstacle that
        // covers k consecutive rows is met after about h / k tests.
        for (k, o) in out.iter_mut().enumerate() {
            let rows = if k % 2 == 0 { h } else { w };
            let bits = 32 - rows.leading_zeros();
            let order = |r: u32| r.reverse_bits() >> (32 - bits.max(1));
            o.sort_unstable_by_key(|r| (order(r.0), std::cmp::Reverse(r.2), r.1));
        }
        out
    }
}

/// Calls `emit(start, len)` for every run of set texels in the line, left to right.
fn line_runs(line: &[bool], mut emit: impl FnMut(u32, u32)) {
    let mut x = 0;
    while let Some(d) = line[x..].iter().position(|&b| b) {
        let s = x + d;
        let len = line[s..].iter().position(|&b| !b).unwrap_or(line.len() - s);
        emit(s as u32, len as u32);
        x = s + len;
    }
}

/// The chart in one quarter-turn.
struct Pose {
    w: usize,
    h: usize,
    /// Runs `(row, start, len)` in the order they are tested.
    runs: Vec<(u32, u32, u32)>,
    /// `(row, longest run in it)` for every row, most demanding first: a placement at
    /// `y` is only possible if each atlas row `y + row` has a free run at least that long.
    demand: Vec<(u32, i16)>,
}

impl Pose {
    fn new(w: usize, h: usize, runs: Vec<(u32, u32, u32)>) -> Pose {
        let mut longest = vec![0i16; h];
        for &(r, _, len) in &runs {
            longest[r as usize] = longest[r as usize].max(len as i16);
        }
        let mut demand: Vec<(u32, i16)> = (0..h as u32)
            .map(|r| (r, longest[r as usize]))
            .filter(|d| d.1 > 0)
            .collect();
        demand.sort_unstable_by_key(|&(r, len)| (std::cmp::Reverse(len), r));
        Pose { w, h, runs, demand }
    }

    /// The footprint grown by `pad` texels in every direction (Chebyshev), as merged spans
    /// `(row, x0, x1)`, where row `r` and column `x` are the pose's `r - pad` and `x - pad`.
    fn padded_spans(&self, pad: usize) -> Vec<(usize, usize, usize)> {
        // Runs in row order; those of pose row `r` are `runs[first[r]..first[r + 1]]`.
        let mut runs = self.runs.clone();
        runs.sort_unstable();
        let mut first = vec![0usize; self.h + 1];
        for &(r, _, _) in &runs {
            first[r as usize + 1] += 1;
        }
        for r in 0..self.h {
            first[r + 1] += first[r];
        }
        let mut out = Vec::new();
        let mut row: Vec<(usize, usize)> = Vec::new();
        for pr in 0..self.h + 2 * pad {
            // Pose rows within `pad` of padded row `pr`, i.e. pose rows `pr - 2 pad ..= pr`.
            let rows = first[pr.saturating_sub(2 * pad).min(self.h)]..first[(pr + 1).min(self.h)];
            row.clear();
            row.extend(
                runs[rows]
                    .iter()
                    .map(|&(_, s, len)| (s as usize, (s + len) as usize + 2 * pad)),
            );
            row.sort_unstable();
            let mut spans = row.iter().copied();
            let Some(mut cur) = spans.next() else {
                continue;
            };
            for (a, b) in spans {
                if a <= cur.1 {
                    cur.1 = cur.1.max(b);
                } else {
                    out.push((pr, cur.0, cur.1));
                    cur = (a, b);
                }
            }
            out.push((pr, cur.0, cur.1));
        }
        out
    }
}

/// Rows tested together against the atlas rows' longest free runs.
const BLOCK: usize = 16;

/// Occupancy of the atlas, one bit per texel (bit `i` of a row's word `j` is `x = 64 j + i`;
/// bits past the last column are set). A row is 256 bytes at 2048², so the whole bitmap
/// stays in the cache where a texel-sized map would not.
struct Grid {
    res: usize,
    /// Words per row.
    stride: usize,
    bits: Vec<u64>,
    /// Longest free run in each row, and `BLOCK` zeros after the last one, so that a block
    /// of rows can always be read whole.
    widest: Vec<i16>,
}

/// Position of the first set bit at or after `from` in the row, or something `>= to` if
/// there is none before `to`.
fn first_set(row: &[u64], from: usize, to: usize) -> usize {
    let mut i = from / 64;
    let mut w = row[i] & (!0u64 << (from % 64));
    while w == 0 {
        i += 1;
        if i * 64 >= to {
            return to;
        }
        w = row[i];
    }
    i * 64 + w.trailing_zeros() as usize
}

/// Position of the first clear bit at or after `from` in the row, or `end` if none.
fn first_clear(row: &[u64], from: usize, end: usize) -> usize {
    let mut i = from / 64;
    let mut w = !row[i] & (!0u64 << (from % 64));
    while w == 0 {
        i += 1;
        if i == row.len() {
            return end;
        }
        w = !row[i];
    }
    i * 64 + w.trailing_zeros() as usize
}

/// Longest run of clear bits in the row.
fn longest_clear(row: &[u64]) -> usize {
    let (mut best, mut run) = (0u32, 0u32);
    for &w in row {
        if w == 0 {
            run += 64;
            continue;
        }
        // The clear bits at the low end continue the run from the words before.
        best = best.max(run + w.trailing_zeros());
        if 64 - w.count_ones() > best {
            // Longest run inside the word: each step shortens every run of ones by one.
            let (mut z, mut len) = (!w, 0);
            while z != 0 {
                z &= z >> 1;
                len += 1;
            }
            best = best.max(len);
        }
        run = w.leading_zeros();
    }
    best.max(run) as usize
}

impl Grid {
    fn new(res: usize) -> Grid {
        let stride = res.div_ceil(64);
        let mut row = vec![0u64; stride];
        let tail = res % 64;
        if tail > 0 {
            row[stride - 1] = !0u64 << tail;
        }
        let mut widest = vec![res as i16; res];
        widest.resize(res + BLOCK, 0);
        Grid {
            res,
            stride,
            bits: row.repeat(res),
            widest,
        }
    }

    fn row(&self, y: usize) -> &[u64] {
        &self.bits[y * self.stride..(y + 1) * self.stride]
    }

    /// Lowest, then leftmost position with `y <= y_max` where the pose's texels are all
    /// free. Bands of rows are searched in parallel; the first band with a hit wins, so the
    /// answer is the same for any thread count.
    fn find(&self, pose: &Pose, y_max: usize) -> Option<(usize, usize)> {
        let res = self.res;
        if pose.w > res || pose.h > res {
            return None;
        }
        let last = y_max.min(res - pose.h);
        const BAND: usize = 4 * BLOCK;
        (0..last / BAND + 1).into_par_iter().find_map_first(|b| {
            (b * BAND..=(b * BAND + BAND - 1).min(last))
                .step_by(BLOCK)
                .find_map(|y0| self.find_in(pose, y0, (y0 + BLOCK - 1).min(last)))
        })
    }

    /// `find` among rows `y0..=y1`, at most `BLOCK` of them.
    fn find_in(&self, pose: &Pose, y0: usize, y1: usize) -> Option<(usize, usize)> {
        // By how much some pose row's longest run exceeds the longest free run beside it
        // (fits if <= 0), for all rows of the block at once: i16 lanes, so that the
        // compiler vectorises the loop. Rows past `y1` start out failed.
        let mut short = [1i16; BLOCK];
        short[..=y1 - y0].fill(0);
        for chunk in pose.demand.chunks(4) {
            for &(r, len) in chunk {
                let widest: &[i16; BLOCK] =
                    self.widest[y0 + r as usize..][..BLOCK].try_into().unwrap();
                for (s, &w) in short.iter_mut().zip(widest) {
                    *s = (*s).max(len - w);
                }
            }
            if short.iter().copied().min().unwrap() > 0 {
                return None;
            }
        }
        let res = self.res;
        // The run that failed last is tried first: it usually fails again.
        let mut hint = 0usize;
        let runs = &pose.runs;
        for y in (y0..=y1).filter(|&y| short[y - y0] <= 0) {
            let mut x = 0;
            'scan: while x + pose.w <= res {
                for i in std::iter::once(hint).chain(0..runs.len()) {
                    let (r, s, len) = runs[i];
                    let row = self.row(y + r as usize);
                    let at = x + s as usize;
                    let end = at + len as usize;
                    let hit = first_set(row, at, end);
                    if hit >= end {
                        continue;
                    }
                    hint = i;
                    // Skip the free part and the obstacle after it.
                    x += first_clear(row, hit, res) - at;
                    continue 'scan;
                }
                return Some((x, y));
            }
        }
        None
    }

    /// Marks the pose at `(x, y)` and `pad` texels around it as occupied.
    fn occupy(&mut self, pose: &Pose, x: usize, y: usize, pad: usize) {
        let res = self.res;
        let spans = pose.padded_spans(pad);
        for row_spans in spans.chunk_by(|a, b| a.0 == b.0) {
            let Some(yy) = (y + row_spans[0].0).checked_sub(pad).filter(|&yy| yy < res) else {
                continue;
            };
            let row = &mut self.bits[yy * self.stride..(yy + 1) * self.stride];
            let clamp = |v: usize| v.saturating_sub(pad).min(res);
            for &(_, a, b) in row_spans {
                let (x0, x1) = (clamp(x + a), clamp(x + b));
                for (i, word) in row
                    .iter_mut()
                    .enumerate()
                    .take(x1.div_ceil(64))
                    .skip(x0 / 64)
                {
                    // Bits x0..x1 that fall in word i.
                    let lo = x0.saturating_sub(64 * i).min(64);
                    let hi = (x1 - 64 * i).min(64);
                    if lo < hi {
                        *word |= (!0u64 >> (64 - (hi - lo))) << lo;
                    }
                }
            }
            self.widest[yy] = longest_clear(row) as i16;
        }
    }
}

/// Top edge, bottom edge, left edge, pose.
type Key = (usize, usize, usize, usize);

struct Placement {
    rot: usize,
    x: usize,
    y: usize,
    /// Offset of the chart inside its item, and the item's box (before turning).
    offset: (usize, usize),
    item: (usize, usize),
}

/// At most this many charts are placed one by one; the smaller rest is grouped into tiles.
/// The bitmap search costs about as much per item as per chart, and a triangle soup would
/// otherwise mean many thousands of full searches. Tiles (shelves of bounding boxes) waste
/// space, so the bound is well above real models' chart counts: at 256, ogre (1,225
/// charts) packed at 0.61 and beast (1,079) at 0.60, placed one by one at 0.72 and 0.70
/// for 1.1 to 1.5 times the time.
const MAX_ITEMS: usize = 2048;

/// What the bitmap packer places: one chart, or a tile of small ones.
struct Item {
    /// (chart, x, y) inside the item's mask.
    members: Vec<(usize, usize, usize)>,
    mask: Mask,
    area: f64,
}

/// Groups the small charts, if there are too many, into tiles by simple shelf packing
/// (bounding boxes `pad` apart); a tile is then placed like one chart.
fn items(masks: Vec<Mask>, order: &[usize], areas: &[f64], pad: usize, res: usize) -> Vec<Item> {
    let side = |m: &Mask| m.w.max(m.h);
    let (small_side, tiled) = if masks.len() > MAX_ITEMS {
        let mut sides: Vec<usize> = masks.iter().map(side).collect();
        sides.sort_unstable_by(|a, b| b.cmp(a));
        (sides[MAX_ITEMS], true)
    } else {
        (0, false)
    };
    let small: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&c| tiled && side(&masks[c]) <= small_side)
        .collect();
    // Big enough for several of the largest small charts, and few enough tiles (~64).
    let small_area: usize = small
        .iter()
        .map(|&c| (masks[c].w + pad) * (masks[c].h + pad))
        .sum();
    let tile = (4 * small_side + 4 * pad)
        .max((small_area as f64 / 64.0).sqrt() as usize)
        .max(64)
        .min(res); // not `clamp(64, res)`: that panics on atlases under 64 texels
    let mut masks: Vec<Option<Mask>> = masks.into_iter().map(Some).collect();
    let mut out: Vec<Item> = Vec::new();
    for &c in order {
        if tiled && masks[c].as_ref().is_some_and(|m| side(m) <= small_side) {
            continue;
        }
        out.push(Item {
            members: vec![(c, 0, 0)],
            mask: masks[c].take().unwrap(),
            area: areas[c],
        });
    }
    if !tiled {
        return out;
    }
    // Tallest first, so shelves waste little.
    let mut small = small;
    small.sort_by_key(|&c| (std::cmp::Reverse(masks[c].as_ref().unwrap().h), c));
    let mut members: Vec<(usize, usize, usize)> = Vec::new();
    let (mut x, mut y, mut shelf) = (0usize, 0usize, 0usize);
    let flush =
        |members: &mut Vec<(usize, usize, usize)>, masks: &[Option<Mask>], out: &mut Vec<Item>| {
            if members.is_empty() {
                return;
            }
            let w = members
                .iter()
                .map(|&(c, x, _)| x + masks[c].as_ref().unwrap().w)
                .max()
                .unwrap();
            let h = members
                .iter()
                .map(|&(c, _, y)| y + masks[c].as_ref().unwrap().h)
                .max()
                .unwrap();
            let mut bits = vec![false; w * h];
            for &(c, ox, oy) in members.iter() {
                let m = masks[c].as_ref().unwrap();
                for yy in 0..m.h {
                    for xx in 0..m.w {
                        if m.bits[yy * m.w + xx] {
                            bits[(oy + yy) * w + ox + xx] = true;
                        }
                    }
                }
            }
            out.push(Item {
                members: std::mem::take(members),
                mask: Mask { w, h, bits },
                area: 0.0,
            });
        };
    for &c in &small {
        let m = masks[c].as_ref().unwrap();
        if x + m.w > tile {
            x = 0;
            y += shelf + pad;
            shelf = 0;
        }
        if y + m.h > tile {
            flush(&mut members, &masks, &mut out);
            (x, y, shelf) = (0, 0, 0);
        }
        members.push((c, x, y));
        x += m.w + pad;
        shelf = shelf.max(m.h);
    }
    flush(&mut members, &masks, &mut out);
    for item in &mut out {
        item.area = item.members.iter().map(|&(c, _, _)| areas[c]).sum();
    }
    // Tiles join the others by area (stable: ties keep chart order).
    out.sort_by(|a, b| b.area.total_cmp(&a.area));
    out
}

/// One packing attempt at `scale` texels per unit: placements and the height used, or the
/// fraction of the chart area that was placed before one did not fit.
fn attempt(
    charts: &[(Vec<DVec2>, &[[u32; 3]])],
    outlines: &[Option<Outline>],
    order: &[usize],
    areas: &[f64],
    scale: f64,
    res: usize,
    pad: usize,
) -> Result<(usize, Vec<Placement>), f64> {
    let masks: Vec<Mask> = charts
        .par_iter()
        .zip(outlines)
        .map(|((pts, corners), outline)| {
            let q: Vec<DVec2> = pts.iter().map(|p| *p * scale + 0.5).collect();
            Mask::raster(&q, corners, outline.as_ref())
        })
        .collect();
    let items = items(masks, order, areas, pad, res);
    let poses: Vec<[Pose; 4]> = items
        .par_iter()
        .map(|item| {
            let m = &item.mask;
            let [r0, r1, r2, r3] = m.runs();
            let (w, h) = (m.w, m.h);
            [(w, h, r0), (h, w, r1), (w, h, r2), (h, w, r3)]
                .map(|(w, h, runs)| Pose::new(w, h, runs))
        })
        .collect();
    let total: f64 = areas.iter().sum();
    let mut placed_area = 0.0;
    let mut grid = Grid::new(res);
    let mut placements: Vec<Option<Placement>> = (0..charts.len()).map(|_| None).collect();
    let mut height = 0usize;
    for (i, item) in items.iter().enumerate() {
        // Best pose: lowest top edge, then lowest, then leftmost.
        // A later pose only has to beat the best top edge so far (ties still compared).
        let mut best: Option<(Key, usize, usize)> = None;
        for (k, pose) in poses[i].iter().enumerate() {
            let y_max = match &best {
                Some(b) if b.0.0 < pose.h => continue,
                Some(b) => b.0.0 - pose.h,
                None => res,
            };
            if let Some((x, y)) = grid.find(pose, y_max) {
                let key = (y + pose.h, y, x, k);
                if best.as_ref().is_none_or(|b| key < b.0) {
                    best = Some((key, x, y));
                }
            }
        }
        let Some(((_, _, _, k), x, y)) = best else {
            return Err(placed_area / total);
        };
        let pose = &poses[i][k];
        grid.occupy(pose, x, y, pad);
        height = height.max(y + pose.h);
        placed_area += item.area;
        for &(c, ox, oy) in &item.members {
            placements[c] = Some(Placement {
                rot: k,
                x,
                y,
                offset: (ox, oy),
                item: (item.mask.w, item.mask.h),
            });
        }
    }
    Ok((height, placements.into_iter().map(|p| p.unwrap()).collect()))
}

/// Extra scales tried above the density search's best fit, and their relative step.
const EXTRA_SCALES: usize = 3;
const EXTRA_STEP: f64 = 0.005;

/// Packs the charts into a `res`x`res` texel square. Returns per chart the UV of each
/// chart-local vertex in `[0,1]^2` with v pointing up.
pub(crate) fn pack(charts: &[ChartUv], res: u32, padding: u32) -> Result<Vec<Vec<DVec2>>, Error> {
    if charts.is_empty() {
        return Ok(Vec::new());
    }
    let res_u = res as usize;
    let pad = padding as usize;
    let too_many = Error::DoesNotFit {
        charts: charts.len(),
        resolution: res,
        padding,
    };
    // Even a one-texel chart needs (1 + padding)^2 texels.
    if (charts.len() as f64) * ((1 + pad) as f64).powi(2) > (res as f64).powi(2) {
        return Err(too_many);
    }
    let oriented: Vec<(Vec<DVec2>, &[[u32; 3]])> = charts
        .par_iter()
        .map(|c| (orient(&c.uv), c.corners.as_slice()))
        .collect();
    let outlines: Vec<Option<Outline>> = charts
        .par_iter()
        .map(|c| Outline::new(&c.corners))
        .collect();
    let areas: Vec<f64> = oriented
        .iter()
        .map(|(p, cs)| {
            cs.iter()
                .map(|c| {
                    let [a, b, d] = c.map(|v| p[v as usize]);
                    0.5 * cross(b - a, d - a)
                })
                .sum()
        })
        .collect();
    let total: f64 = areas.iter().sum();
    // Largest first by the half-perimeter of the oriented box, not by area: long thin
    // charts then go down early, while the floor is still flat, and do not end up as
    // stragglers that fit nowhere (measured on the shared models, see docs/PERF.md).
    let extent: Vec<f64> = oriented
        .iter()
        .map(|(p, _)| {
            let hi = p.iter().fold(DVec2::ZERO, |h, q| h.max(*q));
            hi.x + hi.y
        })
        .collect();
    let mut order: Vec<usize> = (0..charts.len()).collect();
    order.sort_by(|&a, &b| extent[b].total_cmp(&extent[a]).then(a.cmp(&b)));

    // Texel density search. The used height grows roughly with the scale squared, and so
    // does the area that fits, which gives the next guess; bisection keeps it bracketed.
    let trace = std::env::var_os("SDF_ATLAS_TRACE").is_some();
    let mut scale = (0.66 * (res as f64).powi(2) / total).sqrt();
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut best: Option<(f64, Vec<Placement>)> = None;
    for _ in 0..8 {
        let result = attempt(&oriented, &outlines, &order, &areas, scale, res_u, pad);
        let next = match result {
            Ok((h, pl)) => {
                if trace {
                    eprintln!("  scale {scale:.4}: fits, height {h}");
                }
                lo = scale;
                best = Some((scale, pl));
                if h as f64 >= 0.96 * res as f64 {
                    break;
                }
                // Slightly under the square-root law: overshooting costs a failed attempt.
                scale * (res as f64 / h as f64).powf(0.45)
            }
            Err(frac) => {
                if trace {
                    eprintln!("  scale {scale:.4}: placed {frac:.3} of the area");
                }
                hi = scale;
                scale * frac.sqrt().clamp(0.5, 0.995)
            }
        };
        scale = if next > lo && next < hi {
            next
        } else if lo > 0.0 && hi.is_finite() {
            0.5 * (lo + hi)
        } else if hi.is_finite() {
            0.8 * hi
        } else {
            1.05 * lo
        };
        if lo > 0.0 && hi / lo < 1.02 {
            break;
        }
    }
    // Whether a packing fits is not monotonic in the scale: a slightly larger one often
    // fits where a smaller one failed. A few steps above the best fit, kept if they fit.
    if let Some((fit, _)) = &best {
        let fit = *fit;
        for k in 1..=EXTRA_SCALES {
            let s = fit * (1.0 + EXTRA_STEP * k as f64);
            let result = attempt(&oriented, &outlines, &order, &areas, s, res_u, pad);
            if trace {
                eprintln!("  extra scale {s:.4}: fits {}", result.is_ok());
            }
            if let Ok((_, pl)) = result {
                best = Some((s, pl));
            }
        }
    }
    // Shrink until it fits (only reached for awkward inputs).
    while best.is_none() {
        scale *= 0.8;
        if scale * total.sqrt() < 1e-3 {
            return Err(too_many);
        }
        if let Ok((_, pl)) = attempt(&oriented, &outlines, &order, &areas, scale, res_u, pad) {
            best = Some((scale, pl));
        }
    }
    let (scale, placements) = best.unwrap();
    let inv = 1.0 / res as f64;
    Ok(oriented
        .iter()
        .zip(&placements)
        .map(|((pts, _), pl)| {
            let o = DVec2::new(pl.offset.0 as f64, pl.offset.1 as f64);
            let q: Vec<DVec2> = pts.iter().map(|p| *p * scale + 0.5 + o).collect();
            let (w, h) = (pl.item.0 as f64, pl.item.1 as f64);
            rotate_pts(&q, w, h, pl.rot)
                .into_iter()
                .map(|p| (p + DVec2::new(pl.x as f64, pl.y as f64)) * inv)
                .collect()
        })
        .collect())
}

/// Turns texel coordinates inside a `w`x`h` box by `k` quarter turns counter-clockwise.
fn rotate_pts(pts: &[DVec2], mut w: f64, mut h: f64, k: usize) -> Vec<DVec2> {
    let mut out = pts.to_vec();
    for _ in 0..k {
        for p in &mut out {
            *p = DVec2::new(h - p.y, p.x);
        }
        std::mem::swap(&mut w, &mut h);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a 150-texel grid (three words, the last one part padding) with spans set.
    fn rows() -> Vec<Vec<bool>> {
        let mut out = Vec::new();
        let mut seed = 7u32;
        for k in 0..200 {
            let mut row = vec![false; 150];
            for _ in 0..k % 6 {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let a = (seed >> 8) as usize % 150;
                let len = (seed >> 20) as usize % 70;
                row[a..(a + len).min(150)].fill(true);
            }
            out.push(row);
        }
        out
    }

    #[test]
    fn outline_fill_marks_the_same_texels_as_every_triangle() {
        // A jittered, rotated 30² grid with two holes, at several scales.
        let n = 30;
        let mut seed = 3u32;
        let mut jitter = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f64 / (1u32 << 24) as f64 - 0.5
        };
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let mut pts = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let p = DVec2::new(i as f64 + 0.4 * jitter(), j as f64 + 0.4 * jitter());
                pts.push(DVec2::new(c * p.x - s * p.y, s * p.x + c * p.y));
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut corners = Vec::new();
        for j in 0..n {
            for i in 0..n {
                if (5..9).contains(&i) && (5..12).contains(&j) || (i, j) == (20, 20) {
                    continue;
                }
                corners.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                corners.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let pts = orient(&pts);
        let outline = Outline::new(&corners).expect("a clean chart");
        for scale in [0.37, 1.0, 2.9, 7.3] {
            let q: Vec<DVec2> = pts.iter().map(|p| *p * scale + 0.5).collect();
            let all = Mask::raster(&q, &corners, None);
            let fast = Mask::raster(&q, &corners, Some(&outline));
            assert_eq!((all.w, all.h), (fast.w, fast.h));
            assert!(all.bits == fast.bits, "scale {scale}");
        }
    }

    #[test]
    fn bit_searches_match_a_texel_walk() {
        let res = 150;
        for texels in rows() {
            let mut grid = Grid::new(res);
            for (x, _) in texels.iter().enumerate().filter(|t| *t.1) {
                let pose = Pose::new(1, 1, vec![(0, 0, 1)]);
                grid.occupy(&pose, x, 0, 0);
            }
            let row = grid.row(0);
            for from in 0..res {
                for to in from + 1..=res {
                    let set = (from..to).find(|&x| texels[x]).unwrap_or(to);
                    assert_eq!(first_set(row, from, to).min(to), set);
                }
                let clear = (from..res).find(|&x| !texels[x]).unwrap_or(res);
                assert_eq!(first_clear(row, from, res), clear);
            }
            let longest = texels.split(|&b| b).map(|run| run.len()).max().unwrap();
            assert_eq!(grid.widest[0] as usize, longest);
        }
    }
}
