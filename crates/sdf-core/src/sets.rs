//! Disjoint sets over `0..n` (union–find), for connected components: of a mesh's
//! triangles, of its manifold patches, of MikkTSpace's merged vertices.

/// A disjoint-set forest whose roots are always the smallest member of their set, so the
/// roots (and anything numbered by them) depend only on which elements were joined, not
/// on the order of the joins.
#[derive(Debug, Clone)]
pub struct DisjointSets(Vec<u32>);

impl DisjointSets {
    /// `n` singletons.
    pub fn new(n: usize) -> DisjointSets {
        DisjointSets((0..n as u32).collect())
    }

    /// Makes the forest `n` singletons again, keeping its memory (for many small ones).
    pub fn reset(&mut self, n: usize) {
        self.0.clear();
        self.0.extend(0..n as u32);
    }

    /// The root (smallest member) of `x`'s set.
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.0[x as usize] != x {
            // Path halving keeps the trees flat without recursion.
            let up = self.0[self.0[x as usize] as usize];
            self.0[x as usize] = up;
            x = up;
        }
        x
    }

    /// Joins the sets of `a` and `b`.
    pub fn join(&mut self, a: u32, b: u32) {
        let (a, b) = (self.find(a), self.find(b));
        self.0[a.max(b) as usize] = a.min(b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_are_the_smallest_members_whatever_the_join_order() {
        let mut a = DisjointSets::new(6);
        let mut b = DisjointSets::new(6);
        for (x, y) in [(4, 5), (2, 5), (1, 3)] {
            a.join(x, y);
        }
        for (x, y) in [(3, 1), (5, 2), (2, 4)] {
            b.join(x, y);
        }
        let roots =
            |s: &mut DisjointSets| (0..s.0.len() as u32).map(|v| s.find(v)).collect::<Vec<_>>();
        assert_eq!(roots(&mut a), vec![0, 1, 2, 1, 2, 2]);
        assert_eq!(roots(&mut a), roots(&mut b));
        b.reset(3);
        assert_eq!(roots(&mut b), vec![0, 1, 2]);
    }
}
