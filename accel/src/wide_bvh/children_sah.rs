//! Which BVH2 nodes become the children of a wide node: the forest of at most `N`
//! subtrees of least SAH cost, after the dynamic program of Ylitie, Karras and Laine
//! (2017, "Efficient incoherent ray traversal on GPUs through compressed wide BVHs"),
//! here with the BVH2 leaves kept as they are.
//!
//! Cost of a subtree, per unit of root area: `C_NODE` times the area of every wide node
//! (one SIMD test of all its child boxes) plus `C_PACKET` times the area of every leaf
//! times its packets. For BVH2 node `n` and `j` slots, `cost(n, j)` is the least cost of
//! `n`'s subtree placed in at most `j` child slots of a wide node: for `j = 1`, `n` as a
//! leaf or as a wide node of its own (`A(n) C_NODE` plus its children's best forest of
//! `N` slots); for `j >= 2`, that or its two children's forests of `k` and `j - k`
//! slots. Bottom up over the BVH2 (children come after parents), `N^2` steps a node.
//! It replaced a greedy collapse (open the largest child while it fits): on the dragon
//! 4% less SAH cost and 30% fewer nodes (NOTES.md v25).

use super::packet::PACKET;
use crate::layout::{FlatTree, NodeKind};
/// Cost of one wide node's box test and of one packet test, relative.
const C_NODE: f32 = 1.0;
const C_PACKET: f32 = 1.0;

/// Which BVH2 nodes become the children of each wide node: the choice of least SAH cost
/// (Ylitie, Karras and Laine 2017's dynamic program), bottom up over the BVH2.
pub(super) struct SahChoice {
    /// Per BVH2 node, the split `k` (slots of the left child) of its best forest of `j`
    /// slots, at index `j - 2`.
    split: Vec<[u8; 7]>,
    /// Per BVH2 node, bit `i`: its best forest of at most `i` slots uses fewer.
    fewer: Vec<u16>,
    /// Per BVH2 internal node, its first child.
    left: Vec<u32>,
}

impl SahChoice {
    pub(super) fn new(bvh2: &FlatTree, n: usize) -> SahChoice {
        let nodes = &bvh2.nodes;
        let m = nodes.len();
        let mut cost = vec![[0.0f32; 8]; m];
        let mut split = vec![[0u8; 7]; m];
        let mut fewer = vec![0u16; m];
        for i in (0..m).rev() {
            let nd = &nodes[i];
            let area = nd.bounds().area();
            match nd.kind() {
                NodeKind::Internal => {
                    assert_eq!(nd.count(), 2, "SAH collapse: binary nodes only");
                    let (l, r) = (nd.first as usize, nd.first as usize + 1);
                    let mut dist = [f32::INFINITY; 9];
                    for j in 2..=n {
                        for k in 1..j {
                            let c = cost[l][k - 1] + cost[r][j - k - 1];
                            if c < dist[j] {
                                dist[j] = c;
                                split[i][j - 2] = k as u8;
                            }
                        }
                    }
                    let c = &mut cost[i];
                    c[0] = area * C_NODE + dist[n];
                    for j in 2..=n {
                        if c[j - 2] <= dist[j] {
                            c[j - 1] = c[j - 2];
                            fewer[i] |= 1 << j;
                        } else {
                            c[j - 1] = dist[j];
                        }
                    }
                    for j in n + 1..=8 {
                        c[j - 1] = c[j - 2];
                    }
                }
                _ => {
                    let packets = (nd.count() as usize).div_ceil(PACKET) as f32;
                    cost[i] = [area * C_PACKET * packets; 8];
                    fewer[i] = !0;
                }
            }
        }
        let left = nodes.iter().map(|n| n.first).collect();
        SahChoice { split, fewer, left }
    }

    /// The children of the wide node made from BVH2 internal node `src` (`n` slots).
    pub(super) fn children(&self, src: usize, n: usize, out: &mut Vec<usize>) {
        self.split_into(src, n, out);
    }

    /// Node `i`'s best forest of exactly its split of `j` slots: its two children's
    /// forests of `k` and `j - k`.
    fn split_into(&self, i: usize, j: usize, out: &mut Vec<usize>) {
        let k = self.split[i][j - 2] as usize;
        let l = self.left[i] as usize;
        self.forest(l, k, out);
        self.forest(l + 1, j - k, out);
    }

    /// Node `i`'s best forest of at most `j` slots: `i` itself in one slot, or split.
    fn forest(&self, i: usize, mut j: usize, out: &mut Vec<usize>) {
        while j >= 2 && self.fewer[i] & (1 << j) != 0 {
            j -= 1;
        }
        if j == 1 {
            out.push(i);
        } else {
            self.split_into(i, j, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::Bvh;
    use crate::geom::Triangles;
    use crate::test_util::random_tris;

    /// Cost of one child slot holding BVH2 node `i` (a leaf, or a wide node whose
    /// children are `kids(i)`), per the module's cost model.
    fn slot_cost(t: &FlatTree, i: usize, kids: &dyn Fn(usize) -> Vec<usize>) -> f64 {
        let n = &t.nodes[i];
        let a = n.bounds().area() as f64;
        match n.kind() {
            NodeKind::Internal => {
                a * C_NODE as f64 + kids(i).iter().map(|&k| slot_cost(t, k, kids)).sum::<f64>()
            }
            _ => a * C_PACKET as f64 * (n.count() as usize).div_ceil(PACKET) as f64,
        }
    }

    /// Every cut of the subtree of `i` into at most `n` subtrees, listed (an independent
    /// enumeration, not the program's recursion over slot counts).
    fn cuts(t: &FlatTree, i: usize, n: usize) -> Vec<Vec<usize>> {
        let mut out = vec![vec![i]];
        let nd = &t.nodes[i];
        if nd.kind() == NodeKind::Internal && n >= 2 {
            let l = nd.first as usize;
            for a in cuts(t, l, n - 1) {
                for b in cuts(t, l + 1, n - a.len()) {
                    out.push(a.iter().chain(&b).copied().collect());
                }
            }
        }
        out
    }

    /// The least cost of a wide node made from `i`, over every choice of children
    /// (`memo`: the least cost of each node's slot, once known).
    fn best_wide(t: &FlatTree, i: usize, n: usize, memo: &mut Vec<Option<f64>>) -> f64 {
        let nd = &t.nodes[i];
        let l = nd.first as usize;
        let mut best = f64::INFINITY;
        for a in cuts(t, l, n - 1) {
            for b in cuts(t, l + 1, n - a.len()) {
                let c: f64 = a.iter().chain(&b).map(|&k| best_slot(t, k, n, memo)).sum();
                best = best.min(c);
            }
        }
        nd.bounds().area() as f64 * C_NODE as f64 + best
    }

    fn best_slot(t: &FlatTree, i: usize, n: usize, memo: &mut Vec<Option<f64>>) -> f64 {
        if let Some(c) = memo[i] {
            return c;
        }
        let c = match t.nodes[i].kind() {
            NodeKind::Internal => best_wide(t, i, n, memo),
            _ => slot_cost(t, i, &|_| Vec::new()),
        };
        memo[i] = Some(c);
        c
    }

    #[test]
    fn chosen_children_have_the_least_cost() {
        for (seed, count) in [(1u64, 12usize), (2, 40), (3, 90), (4, 150)] {
            let tris: Triangles = random_tris(count, 0.3, seed);
            let bvh = Bvh::build(&tris);
            let t = bvh.tree();
            if t.nodes[0].kind() != NodeKind::Internal {
                continue;
            }
            for n in [4usize, 8] {
                let choice = SahChoice::new(t, n);
                let kids = |i: usize| {
                    let mut v = Vec::new();
                    choice.children(i, n, &mut v);
                    assert!((2..=n).contains(&v.len()), "{} children", v.len());
                    v
                };
                let got = slot_cost(t, 0, &kids);
                let want = best_wide(t, 0, n, &mut vec![None; t.nodes.len()]);
                assert!(
                    (got - want).abs() <= 1e-4 * want,
                    "seed {seed}, {count} triangles, {n} wide: {got} vs the least {want}"
                );
            }
        }
    }
}
