//! Which binary-tree nodes become the children of a wide node: the forest of at most
//! `N` subtrees of least SAH cost, after the dynamic program of Ylitie, Karras and
//! Laine (2017, "Efficient incoherent ray traversal on GPUs through compressed wide
//! BVHs"). Used by the CPU wide BVHs (`wide_bvh::collapse`) and the compressed wide
//! BVH (`cwbvh`), each with its own cost model ([`Candidate`]).
//!
//! Every binary node `n` can fill one child slot of a wide node as a leaf (where its
//! [`Candidate::leaf_cost`] allows) or, if it has children, as a wide node of its own
//! (its [`Candidate::node_cost`] plus its children's best forest of `N` slots). For `j`
//! slots, `cost(n, j)` is the least cost of `n`'s subtree placed in at most `j` slots:
//! for `j = 1` the cheaper of the two, for `j >= 2` that or its two children's forests
//! of `k` and `j - k` slots. Bottom up over the binary tree, `N^2` steps a node.

/// How binary node `i` may fill a slot, and what it costs (per unit of root area: the
/// node's area times the cost of the test it stands for).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    /// Its two children, `None` for a leaf of the binary tree.
    pub kids: Option<(usize, usize)>,
    /// Cost of visiting it as a wide node (its child boxes' one test).
    pub node_cost: f32,
    /// Cost of its triangles as a leaf slot; `None` where it may not be a leaf (a
    /// binary leaf must have one).
    pub leaf_cost: Option<f32>,
}

/// The chosen children of every wide node.
pub(crate) struct WideChildren {
    /// Per binary node, the split `k` (slots of the first child) of its best forest of
    /// `j` slots, at index `j - 2`.
    split: Vec<[u8; 7]>,
    /// Per binary node, bit `j`: its best forest of at most `j` slots uses fewer.
    fewer: Vec<u16>,
    /// Per binary node, whether it fills its one slot as a leaf.
    leaf: Vec<bool>,
    kids: Vec<Option<(usize, usize)>>,
    n: usize,
}

impl WideChildren {
    /// The choice for `m` binary nodes and wide nodes of `n <= 8` slots; `bottom_up`
    /// lists every node after its children.
    pub(crate) fn new(
        m: usize,
        n: usize,
        bottom_up: impl Iterator<Item = usize>,
        node: impl Fn(usize) -> Candidate,
    ) -> WideChildren {
        assert!((2..=8).contains(&n), "wide nodes of 2 to 8 slots");
        let mut cost = vec![[0.0f32; 8]; m];
        let mut split = vec![[0u8; 7]; m];
        let mut fewer = vec![0u16; m];
        let mut leaf = vec![false; m];
        let mut kids = vec![None; m];
        // A NaN cost (from an infinite box) counts as infinite; every choice below
        // records its first candidate, so infinite costs still give a valid forest.
        let finite = |x: f32| if x.is_nan() { f32::INFINITY } else { x };
        for i in bottom_up {
            let mut c = node(i);
            c.node_cost = finite(c.node_cost);
            c.leaf_cost = c.leaf_cost.map(finite);
            kids[i] = c.kids;
            let Some((l, r)) = c.kids else {
                let lc = c.leaf_cost.expect("a binary leaf fills a slot as a leaf");
                cost[i] = [lc; 8];
                fewer[i] = !0;
                leaf[i] = true;
                continue;
            };
            let mut dist = [f32::INFINITY; 9];
            for j in 2..=n {
                for k in 1..j {
                    let d = cost[l][k - 1] + cost[r][j - k - 1];
                    if k == 1 || d < dist[j] {
                        dist[j] = d;
                        split[i][j - 2] = k as u8;
                    }
                }
            }
            let wide = c.node_cost + dist[n];
            let ci = &mut cost[i];
            ci[0] = match c.leaf_cost {
                Some(lc) if lc <= wide => {
                    leaf[i] = true;
                    lc
                }
                _ => wide,
            };
            for j in 2..=n {
                if ci[j - 2] <= dist[j] {
                    ci[j - 1] = ci[j - 2];
                    fewer[i] |= 1 << j;
                } else {
                    ci[j - 1] = dist[j];
                }
            }
        }
        WideChildren {
            split,
            fewer,
            leaf,
            kids,
            n,
        }
    }

    /// Whether node `i`, in a slot of its own, is a leaf (else a wide node).
    pub(crate) fn is_leaf(&self, i: usize) -> bool {
        self.leaf[i]
    }

    /// The children of the wide node made from binary node `src`, appended to `out`
    /// (`[src]` itself for a binary leaf: a tree of one leaf).
    pub(crate) fn children(&self, src: usize, out: &mut Vec<usize>) {
        if self.kids[src].is_some() {
            self.split_into(src, self.n, out);
        } else {
            out.push(src);
        }
    }

    /// Node `i`'s best forest split over exactly its children: `k` and `j - k` slots.
    fn split_into(&self, i: usize, j: usize, out: &mut Vec<usize>) {
        let k = self.split[i][j - 2] as usize;
        debug_assert!((1..j).contains(&k), "split {k} of {j} slots");
        let (l, r) = self.kids[i].expect("split nodes have children");
        self.forest(l, k, out);
        self.forest(r, j - k, out);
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
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random binary tree of `leaves` leaves, children before parents (root last),
    /// with random costs; internal nodes of at most `small` leaves may also be leaves.
    fn random_tree(seed: u64, leaves: usize, small: usize) -> Vec<(Candidate, usize)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut t: Vec<(Candidate, usize)> = Vec::new();
        fn grow(
            t: &mut Vec<(Candidate, usize)>,
            rng: &mut ChaCha8Rng,
            k: usize,
            small: usize,
        ) -> usize {
            let area = rng.gen_range(0.1f32..4.0) * k as f32;
            if k == 1 {
                t.push((
                    Candidate {
                        kids: None,
                        node_cost: area,
                        leaf_cost: Some(area * rng.gen_range(0.5f32..2.0)),
                    },
                    1,
                ));
                return t.len() - 1;
            }
            let a = rng.gen_range(1..k);
            let l = grow(t, rng, a, small);
            let r = grow(t, rng, k - a, small);
            let leaf_cost = (k <= small).then(|| area * k as f32 * rng.gen_range(0.2f32..0.6));
            t.push((
                Candidate {
                    kids: Some((l, r)),
                    node_cost: area,
                    leaf_cost,
                },
                k,
            ));
            t.len() - 1
        }
        grow(&mut t, &mut rng, leaves, small);
        t
    }

    /// Cost of the wide tree the choice builds from node `i` in one slot.
    fn built_cost(t: &[(Candidate, usize)], w: &WideChildren, i: usize) -> f64 {
        let c = &t[i].0;
        if w.is_leaf(i) {
            return c.leaf_cost.expect("a leaf slot may be a leaf") as f64;
        }
        let mut kids = Vec::new();
        w.children(i, &mut kids);
        assert!((2..=w.n).contains(&kids.len()), "{} children", kids.len());
        c.node_cost as f64 + kids.iter().map(|&k| built_cost(t, w, k)).sum::<f64>()
    }

    /// Every cut of the subtree of `i` into at most `n` subtrees (an enumeration of
    /// sets, not the program's recursion over slot counts).
    fn cuts(t: &[(Candidate, usize)], i: usize, n: usize) -> Vec<Vec<usize>> {
        let mut out = vec![vec![i]];
        if let (Some((l, r)), true) = (t[i].0.kids, n >= 2) {
            for a in cuts(t, l, n - 1) {
                for b in cuts(t, r, n - a.len()) {
                    out.push(a.iter().chain(&b).copied().collect());
                }
            }
        }
        out
    }

    /// The least cost of node `i` in one slot, over every choice (memoised per node).
    fn best_slot(t: &[(Candidate, usize)], i: usize, n: usize, memo: &mut [Option<f64>]) -> f64 {
        if let Some(c) = memo[i] {
            return c;
        }
        let c = &t[i].0;
        let mut best = c.leaf_cost.map_or(f64::INFINITY, |x| x as f64);
        if let Some((l, r)) = c.kids {
            for a in cuts(t, l, n - 1) {
                for b in cuts(t, r, n - a.len()) {
                    let s: f64 = a.iter().chain(&b).map(|&k| best_slot(t, k, n, memo)).sum();
                    best = best.min(c.node_cost as f64 + s);
                }
            }
        }
        memo[i] = Some(best);
        best
    }

    /// Every leaf of the binary tree under exactly one leaf slot, every wide node of 2 to
    /// `n` children.
    fn check_cover(t: &[(Candidate, usize)], w: &WideChildren, leaves: usize, what: &str) {
        let root = t.len() - 1;
        let mut under = 0;
        let mut stack = vec![root];
        while let Some(i) = stack.pop() {
            if w.is_leaf(i) {
                under += t[i].1;
            } else {
                let before = stack.len();
                w.children(i, &mut stack);
                let k = stack.len() - before;
                assert!(
                    (2..=w.n).contains(&k) || t[i].0.kids.is_none(),
                    "{what}: {k} children"
                );
            }
        }
        assert_eq!(under, leaves, "{what}");
    }

    #[test]
    fn infinite_and_nan_costs_give_a_valid_forest() {
        for seed in 0..12u64 {
            let leaves = 3 + seed as usize * 5;
            let mut t = random_tree(seed, leaves, 3);
            // an infinite box: infinite areas up the path from one leaf, NaN beside it
            let bad = [f32::INFINITY, f32::NAN][seed as usize % 2];
            for (k, (c, _)) in t.iter_mut().enumerate() {
                if k % 3 == 0 {
                    c.node_cost = bad;
                    c.leaf_cost = c.leaf_cost.map(|_| bad);
                }
            }
            for n in [2usize, 4, 8] {
                let w = WideChildren::new(t.len(), n, 0..t.len(), |i| t[i].0);
                check_cover(&t, &w, leaves, &format!("seed {seed}, {n} wide, {bad}"));
            }
        }
    }

    #[test]
    fn chosen_children_have_the_least_cost() {
        for seed in 0..40u64 {
            let leaves = 2 + (seed as usize * 7) % 40;
            let small = [0, 3, 6][seed as usize % 3];
            let t = random_tree(seed, leaves, small);
            let root = t.len() - 1;
            for n in [2usize, 4, 8] {
                let w = WideChildren::new(t.len(), n, 0..t.len(), |i| t[i].0);
                let got = built_cost(&t, &w, root);
                let want = best_slot(&t, root, n, &mut vec![None; t.len()]);
                assert!(
                    (got - want).abs() <= 1e-4 * want,
                    "seed {seed}, {leaves} leaves, {n} wide: {got} vs the least {want}"
                );
                check_cover(&t, &w, leaves, &format!("seed {seed}, {n} wide"));
            }
        }
    }
}
