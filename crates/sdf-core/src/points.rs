//! Point distributions over the texture domain (thesis §4.5): Poisson disk (optionally with a
//! density map), uniform random, regular and sine-warped grids, rings, and a periodic domain.

use crate::error::{Error, Result};
use crate::maps::ScalarMap;
use glam::Vec2;
use rand::Rng;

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
            format!("would need about {n:.0} points, more than {MAX_POINTS}"),
        ));
    }
    Ok(())
}

/// Poisson-disk points (Bridson). With a density map `F ∈ [0,1]`, the local spacing is
/// `spacing · lerp(sparse, 1, F)`: dense where `F = 1`.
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
    check_count((extent.x * extent.y) as f64 / (spacing as f64 * spacing as f64) * 0.8)?;
    let radius = |p: Vec2| match density {
        Some((map, sparse)) => spacing * (sparse + (1.0 - sparse) * map.sample(p)),
        None => spacing,
    };
    let r_max = spacing * sparse;
    // Grid with cells no larger than spacing/√2 holds at most one point each.
    let nx = ((extent.x * std::f32::consts::SQRT_2 / spacing).ceil() as usize).max(1);
    let ny = ((extent.y * std::f32::consts::SQRT_2 / spacing).ceil() as usize).max(1);
    let cell = Vec2::new(extent.x / nx as f32, extent.y / ny as f32);
    let reach = (r_max / cell.x.min(cell.y)).ceil() as i64;
    let mut grid = vec![u32::MAX; nx * ny];
    // The same cells holding positions, infinitely far where empty, with `reach` empty cells
    // of padding all round so that the search needs no bounds tests.
    let pad = reach.max(1) as usize;
    let stride = nx + 2 * pad;
    let mut at = vec![Vec2::INFINITY; stride * (ny + 2 * pad)];
    let padded = |cx: i64, cy: i64| (cy as usize + pad) * stride + cx as usize + pad;
    // Offsets of the cells beyond the nearest 3×3 within `reach`.
    let ring: Vec<isize> = (-reach..=reach)
        .flat_map(|dy| (-reach..=reach).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| dx.abs() > 1 || dy.abs() > 1)
        .map(|(dx, dy)| dy as isize * stride as isize + dx as isize)
        .collect();
    let mut pts: Vec<Vec2> = Vec::new();
    let mut active: Vec<u32> = Vec::new();

    let wrap = |d: f32, e: f32| {
        if domain.periodic {
            d - e * (d / e).round()
        } else {
            d
        }
    };
    let cell_of = |p: Vec2| {
        let c = (p - lo) / cell;
        (
            (c.x as i64).clamp(0, nx as i64 - 1),
            (c.y as i64).clamp(0, ny as i64 - 1),
        )
    };
    let constant = density.is_none();
    let spacing2 = spacing * spacing;
    let fits = |q: Vec2, rq: f32, pts: &[Vec2], grid: &[u32], at: &[Vec2]| {
        let (cx, cy) = cell_of(q);
        if constant && !domain.periodic {
            // The common case, tight: no wrapping, one radius, positions stored in the padded
            // grid (∞ where empty). The nearest 3×3 cells first: that is where a rejected
            // candidate's conflict almost always lies, so the search ends early.
            let centre = padded(cx, cy);
            let near =
                |o: isize| (q - at[(centre as isize + o) as usize]).length_squared() < spacing2;
            let s = stride as isize;
            return ![-s - 1, -s, -s + 1, -1, 0, 1, s - 1, s, s + 1]
                .into_iter()
                .any(near)
                && !ring.iter().any(|&o| near(o));
        }
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (mut gx, mut gy) = (cx + dx, cy + dy);
                if domain.periodic {
                    gx = gx.rem_euclid(nx as i64);
                    gy = gy.rem_euclid(ny as i64);
                } else if gx < 0 || gy < 0 || gx >= nx as i64 || gy >= ny as i64 {
                    continue;
                }
                let id = grid[gy as usize * nx + gx as usize];
                if id != u32::MAX {
                    let p = pts[id as usize];
                    let d = Vec2::new(wrap(q.x - p.x, extent.x), wrap(q.y - p.y, extent.y));
                    let r2 = if constant {
                        spacing2
                    } else {
                        let r = 0.5 * (rq + radius(p));
                        r * r
                    };
                    if d.length_squared() < r2 {
                        return false;
                    }
                }
            }
        }
        true
    };
    let insert = |q: Vec2,
                  pts: &mut Vec<Vec2>,
                  grid: &mut Vec<u32>,
                  at: &mut Vec<Vec2>,
                  active: &mut Vec<u32>| {
        let (cx, cy) = cell_of(q);
        grid[cy as usize * nx + cx as usize] = pts.len() as u32;
        at[padded(cx, cy)] = q;
        active.push(pts.len() as u32);
        pts.push(q);
    };
    let first = lo + Vec2::new(rng.random::<f32>(), rng.random::<f32>()) * extent;
    insert(first, &mut pts, &mut grid, &mut at, &mut active);
    while !active.is_empty() {
        let k = rng.random_range(0..active.len());
        let p = pts[active[k] as usize];
        let rp = radius(p);
        let mut placed = false;
        for _ in 0..30 {
            let angle = rng.random::<f32>() * std::f32::consts::TAU;
            let dist = rp * (1.0 + rng.random::<f32>());
            let mut q = p + Vec2::from_angle(angle) * dist;
            if domain.periodic {
                q = lo
                    + Vec2::new(
                        wrap_period(q.x - lo.x, extent.x),
                        wrap_period(q.y - lo.y, extent.y),
                    );
                // rem_euclid may round up to the extent itself.
                q = q.min(hi - Vec2::splat(1e-7));
            } else if q.x < lo.x || q.y < lo.y || q.x >= hi.x || q.y >= hi.y {
                continue;
            }
            let rq = radius(q);
            if fits(q, rq, &pts, &grid, &at) {
                insert(q, &mut pts, &mut grid, &mut at, &mut active);
                placed = true;
                break;
            }
        }
        if !placed {
            active.swap_remove(k);
        }
    }
    Ok(pts)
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
    if !(radius > 0.0 && spacing > 0.0 && (1..=2).contains(&rings)) {
        return Err(Error::param(
            "rings",
            "need radius > 0, spacing > 0 and 1 or 2 rings",
        ));
    }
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
        assert!(uniform(dom, usize::MAX / 2, &mut rng()).is_err());
    }
}
