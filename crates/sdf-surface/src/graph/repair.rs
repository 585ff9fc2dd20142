//! Repair of the dual faces (step 4): edge census, non-manifold fans, hole loops and their
//! minimum-area filling.

use std::cmp::Reverse;

use glam::Vec3;
use rayon::prelude::*;

use super::edge_key;
use crate::rows::Rows;

/// Rounds of remove-and-refill repair before giving up.
const REPAIR_ROUNDS: usize = 6;
/// Largest hole the minimum-area triangulation fills (its cost is cubic in the size).
const MAX_HOLE: usize = 96;

/// Rotation of an oriented triangle that puts its smallest vertex first.
#[inline]
pub(super) fn canonical(f: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| f[k]).unwrap_or(0);
    [f[k], f[(k + 1) % 3], f[(k + 2) % 3]]
}

/// Per-edge face counts of a face list: `(open, overloaded, flipped, edges)`, where open
/// counts only edges that are not allowed to be open (not between two border points) when
/// `border` is given, otherwise all.
pub(super) struct EdgeCensus {
    pub(super) edges: usize,
    pub(super) open: usize,
    /// Open edges between two border points (the input's own boundary).
    pub(super) allowed_open: usize,
    pub(super) overloaded: usize,
    pub(super) flipped: usize,
    /// Faces touching an edge that must be fixed.
    pub(super) bad_faces: Vec<bool>,
}

pub(super) fn census(faces: &[[u32; 3]], border: Option<&[bool]>) -> EdgeCensus {
    // (undirected key, forward?, face)
    let mut he: Vec<(u64, bool, u32)> = faces
        .par_iter()
        .enumerate()
        .flat_map_iter(|(f, t)| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                (edge_key(a, b), a < b, f as u32)
            })
        })
        .collect();
    he.par_sort_unstable();
    let mut c = EdgeCensus {
        edges: 0,
        open: 0,
        allowed_open: 0,
        overloaded: 0,
        flipped: 0,
        bad_faces: vec![false; faces.len()],
    };
    for g in he.chunk_by(|x, y| x.0 == y.0) {
        c.edges += 1;
        let bad = match g.len() {
            1 => {
                let (a, b) = ((g[0].0 >> 32) as usize, (g[0].0 as u32) as usize);
                let allowed = border.is_some_and(|bd| bd[a] && bd[b]);
                c.open += 1;
                c.allowed_open += allowed as usize;
                !allowed
            }
            2 => {
                let flipped = g[0].1 == g[1].1;
                c.flipped += flipped as usize;
                flipped
            }
            _ => {
                c.overloaded += 1;
                true
            }
        };
        if bad {
            for &(_, _, f) in g {
                c.bad_faces[f as usize] = true;
            }
        }
    }
    c
}

/// Marks the faces of all fans but the largest at every vertex whose faces do not form a
/// single fan (a cycle or one open chain of faces sharing edges).
fn mark_nonmanifold_vertices(nv: usize, faces: &[[u32; 3]], bad: &mut [bool]) {
    let incident = Rows::vertex_triangles(nv, faces);
    let marks: Vec<Vec<u32>> = (0..nv)
        .into_par_iter()
        .map(|v| {
            let star = incident.row(v);
            if star.len() < 2 {
                return Vec::new();
            }
            // Link edge of each face: the two other vertices in rotation order.
            let link = |f: u32| {
                let t = faces[f as usize];
                let k = t.iter().position(|&x| x == v as u32).unwrap_or(0);
                (t[(k + 1) % 3], t[(k + 2) % 3])
            };
            // Fans = connected components of faces sharing a link vertex.
            let m = star.len();
            let mut fan = vec![usize::MAX; m];
            let mut sizes = Vec::new();
            for s in 0..m {
                if fan[s] != usize::MAX {
                    continue;
                }
                let id = sizes.len();
                sizes.push(0usize);
                let mut stack = vec![s];
                fan[s] = id;
                while let Some(i) = stack.pop() {
                    sizes[id] += 1;
                    let (a, b) = link(star[i]);
                    for j in 0..m {
                        if fan[j] == usize::MAX {
                            let (c, d) = link(star[j]);
                            if c == a || c == b || d == a || d == b {
                                fan[j] = id;
                                stack.push(j);
                            }
                        }
                    }
                }
            }
            // A fan is also broken if a link vertex starts or ends more than one link edge.
            let links: Vec<(u32, u32)> = star.iter().map(|&f| link(f)).collect();
            let broken = sizes.len() > 1
                || links
                    .iter()
                    .enumerate()
                    .any(|(i, &(a, b))| links[i + 1..].iter().any(|&(c, d)| a == c || b == d));
            if !broken {
                return Vec::new();
            }
            if sizes.len() == 1 {
                // One fan that pinches or folds: remove the whole star.
                return star.to_vec();
            }
            let keep = (0..sizes.len())
                .max_by_key(|&k| (sizes[k], Reverse(k)))
                .unwrap_or(0);
            (0..m)
                .filter(|&i| fan[i] != keep)
                .map(|i| star[i])
                .collect()
        })
        .collect();
    for f in marks.into_iter().flatten() {
        bad[f as usize] = true;
    }
}

/// Closed loops around the holes the `removed` faces leave in `faces` (the faces kept),
/// oriented so that filling triangles `(l_i, l_j, l_k)` with `i < j < k` continue the
/// surrounding orientation. Loops that pass a vertex twice are split there into simple loops.
///
/// A loop is the boundary of the removed region, not of the hole in what is kept: where
/// the region reached the input's boundary (an open edge between border points), the loop
/// follows the removed faces' own edges there, and the rest of that boundary stays out of
/// it. Otherwise a region removed next to a boundary opens its hole into the boundary loop
/// and the loop runs on round the whole boundary (the end of a tube, an input hole, a
/// crack), which its filling would cap with faces across the air.
fn hole_loops(faces: &[[u32; 3]], removed: &[[u32; 3]], border: &[bool]) -> Vec<Vec<u32>> {
    let half_edges = |f: &[[u32; 3]]| {
        let mut he: Vec<(u32, u32)> = f
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
            .collect();
        he.sort_unstable();
        he
    };
    let he = half_edges(faces);
    let has = |a: u32, b: u32| he.binary_search(&(a, b)).is_ok();
    // The input's boundary as it was before the removal: edges between border points with
    // one face (only edges between border points are counted, a small share of all).
    let mut before: Vec<u64> = he
        .iter()
        .chain(&half_edges(removed))
        .filter(|&&(a, b)| border[a as usize] && border[b as usize])
        .map(|&(a, b)| edge_key(a, b))
        .collect();
    before.sort_unstable();
    let boundary: Vec<u64> = before
        .chunk_by(|x, y| x == y)
        .filter(|g| g.len() == 1)
        .map(|g| g[0])
        .collect();
    let on_boundary = |a: u32, b: u32| boundary.binary_search(&edge_key(a, b)).is_ok();
    // Hole half-edges run opposite to the kept half-edges without a twin (the input's
    // boundary left out), and along the removed faces' half-edges on that boundary.
    let mut open: Vec<(u32, u32)> = he
        .iter()
        .filter(|&&(a, b)| !has(b, a) && !on_boundary(a, b))
        .map(|&(a, b)| (b, a))
        .chain(
            removed
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
                .filter(|&(a, b)| on_boundary(a, b)),
        )
        .collect();
    open.sort_unstable();
    let mut used = vec![false; open.len()];
    let mut loops = Vec::new();
    for s in 0..open.len() {
        if used[s] {
            continue;
        }
        let mut path = vec![open[s].0];
        used[s] = true;
        let mut cur = open[s].1;
        let mut closed = false;
        for _ in 0..open.len() {
            if let Some(k) = path.iter().position(|&x| x == cur) {
                // Closed a (sub-)loop: cut it off and continue with the rest.
                let sub: Vec<u32> = path.split_off(k);
                loops.push(sub);
                if path.is_empty() {
                    closed = true;
                    break;
                }
            }
            path.push(cur);
            let lo = open.partition_point(|e| e.0 < cur);
            let Some(next) = (lo..open.len())
                .take_while(|&i| open[i].0 == cur)
                .find(|&i| !used[i])
            else {
                break;
            };
            used[next] = true;
            cur = open[next].1;
        }
        let _ = closed;
    }
    // The input's own boundaries stay open: drop loops running only between border points.
    loops.retain(|l| {
        l.len() >= 3
            && (0..l.len())
                .any(|i| !(border[l[i] as usize] && border[l[(i + 1) % l.len()] as usize]))
    });
    loops
}

/// Minimum-area triangulation of a hole loop that adds no edge already in `existing`
/// (sorted undirected keys). `None` if the loop is too large or no such triangulation exists.
fn fill_hole(lp: &[u32], pos: &[Vec3], existing: &[u64]) -> Option<Vec<[u32; 3]>> {
    let n = lp.len();
    if !(3..=MAX_HOLE).contains(&n) {
        return None;
    }
    let p = |i: usize| pos[lp[i] as usize];
    let allowed = |i: usize, j: usize| {
        // Loop edges exist already; chords must be new and join distinct vertices.
        j == i + 1
            || (i == 0 && j == n - 1)
            || (lp[i] != lp[j] && existing.binary_search(&edge_key(lp[i], lp[j])).is_err())
    };
    let inf = f32::INFINITY;
    let mut cost = vec![inf; n * n];
    let mut split = vec![0usize; n * n];
    for i in 0..n - 1 {
        cost[i * n + i + 1] = 0.0;
    }
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            if !allowed(i, j) {
                continue;
            }
            for k in i + 1..j {
                let (a, b) = (cost[i * n + k], cost[k * n + j]);
                if a == inf || b == inf || lp[i] == lp[k] || lp[k] == lp[j] {
                    continue;
                }
                let area = (p(k) - p(i)).cross(p(j) - p(i)).length();
                let c = a + b + area;
                if c < cost[i * n + j] {
                    cost[i * n + j] = c;
                    split[i * n + j] = k;
                }
            }
        }
    }
    if cost[n - 1] == inf {
        return None;
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let k = split[i * n + j];
        out.push([lp[i], lp[k], lp[j]]);
        stack.push((i, k));
        stack.push((k, j));
    }
    Some(out)
}

/// Removes broken faces and refills the holes until the face list is a clean manifold (or
/// the rounds run out). A region that cannot be refilled and would strand points is put
/// back with its defects and left alone from then on. `known_bad`: the faces' [`census`]
/// with `border` where the caller has it already. Returns (removed, added, rounds).
pub(super) fn repair(
    faces: &mut Vec<[u32; 3]>,
    pos: &[Vec3],
    border: &[bool],
    widen: usize,
    known_bad: Option<&[bool]>,
) -> (usize, usize, usize) {
    let nv = pos.len();
    let (mut removed, mut added, mut rounds) = (0, 0, 0);
    // Vertices of regions put back (below): later rounds leave their faces alone.
    let mut frozen = vec![false; nv];
    for round in 0..REPAIR_ROUNDS {
        let mut bad = match known_bad.filter(|_| round == 0) {
            Some(bad) => bad.to_vec(),
            None => census(faces, Some(border)).bad_faces,
        };
        let spare = |bad: &mut [bool], faces: &[[u32; 3]]| {
            for (b, t) in bad.iter_mut().zip(faces) {
                *b &= !t.iter().any(|&v| frozen[v as usize]);
            }
        };
        spare(&mut bad, faces);
        // Broken edges first: removing only their faces keeps the holes small disks, whose
        // filling cannot change the topology. Vertex fans are checked once the edges are fine.
        if !bad.iter().any(|&b| b) {
            mark_nonmanifold_vertices(nv, faces, &mut bad);
            spare(&mut bad, faces);
            if !bad.iter().any(|&b| b) {
                break;
            }
        }
        rounds += 1;
        // Later rounds clear a wider area: the faces sharing a vertex with a broken face.
        for _ in 0..round + widen {
            let mut hot = vec![false; nv];
            for (f, t) in faces.iter().enumerate() {
                if bad[f] {
                    for &v in t {
                        hot[v as usize] = true;
                    }
                }
            }
            for (f, t) in faces.iter().enumerate() {
                if t.iter().any(|&v| hot[v as usize]) {
                    bad[f] = true;
                }
            }
            spare(&mut bad, faces);
        }
        // Removed regions: faces joined by shared vertices. A region whose boundary has
        // several loops (an annulus around a thin part that only a few cells span, say)
        // must stay connected: filling each loop as its own disk would cut the part off and
        // change the Euler characteristic. So the loops of a region are bridged into one
        // (keyhole) loop first, nearest vertices first, and filled as one disk.
        let mut region = sdf_core::DisjointSets::new(nv);
        for (f, t) in faces.iter().enumerate() {
            if bad[f] {
                region.join(t[0], t[1]);
                region.join(t[0], t[2]);
            }
        }
        let mut gone = Vec::new();
        let mut k = 0;
        faces.retain(|&t| {
            k += 1;
            if bad[k - 1] {
                gone.push(t);
            }
            !bad[k - 1]
        });
        removed += gone.len();
        let mut loops = hole_loops(faces, &gone, border);
        let roots: Vec<u32> = loops.iter().map(|l| region.find(l[0])).collect();
        let mut bridges: Vec<u64> = Vec::new();
        let mut merged: Vec<(u32, Vec<u32>)> = Vec::new();
        let mut taken = vec![false; loops.len()];
        for a in 0..loops.len() {
            if taken[a] {
                continue;
            }
            taken[a] = true;
            let mut lp = std::mem::take(&mut loops[a]);
            // Join the other loops of the region one by one, nearest first.
            loop {
                let mut best: Option<(f32, usize, usize, usize)> = None;
                for b in (a + 1..loops.len()).filter(|&b| !taken[b] && roots[b] == roots[a]) {
                    for (i, &x) in lp.iter().enumerate() {
                        for (j, &y) in loops[b].iter().enumerate() {
                            let d = pos[x as usize].distance(pos[y as usize]);
                            if x != y && best.is_none_or(|bd| d < bd.0) {
                                best = Some((d, b, i, j));
                            }
                        }
                    }
                }
                let Some((_, b, bi, bj)) = best else {
                    break;
                };
                taken[b] = true;
                let l2 = std::mem::take(&mut loops[b]);
                bridges.push(edge_key(lp[bi], l2[bj]));
                let mut joined: Vec<u32> =
                    (0..=lp.len()).map(|k| lp[(bi + k) % lp.len()]).collect();
                joined.extend((0..=l2.len()).map(|k| l2[(bj + k) % l2.len()]));
                lp = joined;
            }
            merged.push((roots[a], lp));
        }
        let loops = merged;
        let mut existing: Vec<u64> = faces
            .iter()
            .flat_map(|t| (0..3).map(move |k| edge_key(t[k], t[(k + 1) % 3])))
            .collect();
        existing.extend(&bridges);
        existing.sort_unstable();
        existing.dedup();
        let mut refilled = Vec::new();
        for (root, lp) in loops {
            if let Some(new) = fill_hole(&lp, pos, &existing) {
                refilled.push(root);
                for t in &new {
                    for k in 0..3 {
                        let key = edge_key(t[k], t[(k + 1) % 3]);
                        if let Err(at) = existing.binary_search(&key) {
                            existing.insert(at, key);
                        }
                    }
                }
                added += new.len();
                faces.extend(new);
            }
        }
        // A region on an open part (it has border points) that got no filling and would
        // leave points without any face (a whole piece cleared: its loops ran only through
        // border points, the rows along cracks and holes, or were too large to fill) is put
        // back as it was; cleared wider in the next rounds, such pieces took every face of
        // a patch riddled with holes. A region whose points all keep faces stays open (a
        // slit's faces, spanning it); on a closed part the points left out are inserted
        // into the nearest faces afterwards, which keeps its topology.
        refilled.sort_unstable();
        let mut has_face = vec![false; nv];
        for t in faces.iter() {
            for &v in t {
                has_face[v as usize] = true;
            }
        }
        let gone_root: Vec<u32> = gone.iter().map(|t| region.find(t[0])).collect();
        let roots_where = |keep: &dyn Fn(&[u32; 3]) -> bool| {
            let mut r: Vec<u32> = gone
                .iter()
                .zip(&gone_root)
                .filter(|&(t, r)| keep(t) && refilled.binary_search(r).is_err())
                .map(|(_, &r)| r)
                .collect();
            r.sort_unstable();
            r.dedup();
            r
        };
        let open = roots_where(&|t| t.iter().any(|&v| border[v as usize]));
        let mut stranding = roots_where(&|t| t.iter().any(|&v| !has_face[v as usize]));
        stranding.retain(|r| open.binary_search(r).is_ok());
        let before = faces.len();
        for (t, _) in gone
            .iter()
            .zip(&gone_root)
            .filter(|&(_, r)| stranding.binary_search(r).is_ok())
        {
            for &v in t {
                frozen[v as usize] = true;
            }
            faces.push(*t);
        }
        removed -= faces.len() - before;
    }
    (removed, added, rounds)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small open piece (every point on the input's boundary) whose faces are all broken:
    /// a third face on its diagonal. Clearing them leaves loops through border points
    /// only, which stay open as the input's boundary, so nothing would refill the piece and
    /// its points would lose every face; the repair puts the piece back instead.
    #[test]
    fn a_piece_that_cannot_be_refilled_keeps_its_faces() {
        let pos = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.5, 0.5, 1.0),
        ];
        let border = vec![true; pos.len()];
        let mut faces = vec![[0, 1, 2], [0, 2, 3], [0, 2, 4]];
        assert_eq!(census(&faces, Some(&border)).overloaded, 1);
        repair(&mut faces, &pos, &border, 0, None);
        for v in 0..pos.len() as u32 {
            assert!(
                faces.iter().any(|t| t.contains(&v)),
                "point {v} lost every face: {faces:?}"
            );
        }
    }
}
