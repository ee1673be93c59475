//! The fast preset's BVH2: a linear BVH (Karras 2012) over 30-bit Morton codes of the
//! triangle boxes' centres, built in parallel on the CPU straight into obvhs's `Bvh2`
//! form (so the SAH leaf collapse and the flattening of [`crate::bvh_flatten`] apply
//! as to a PLOC tree).
//!
//! 1. Boxes, and the bounds of the doubled centres `c2 = min + max` (the codes of
//!    [`crate::lbvh`], the GPU builder's twin: the same function).
//! 2. Keys `code << 32 | id`, radix-sorted (`rdst`, obvhs's own sort): by code, ties
//!    by triangle id.
//! 3. The hierarchy top down: a range of sorted keys splits after the last key that
//!    shares more leading bits with its first key than its last key does (the keys
//!    made distinct by their position: `code << 32 | position`), found by binary
//!    search. That is the same tree as Karras's bottom-up construction, and every
//!    subtree's size follows from its range (`2 k - 1` nodes for `k` keys), so each
//!    subtree owns a fixed slice of the node array and the two halves are written in
//!    parallel, depth first (a node's children pair, the left subtree, the right one),
//!    boxes on the way back up.
//!
//! Depth: a split lengthens the shared prefix of the 62-bit keys by at least one bit,
//! so no leaf is deeper than 63; the flattening's depth cap applies as always.
//! Leaves hold one triangle; there is nothing to group (equal codes split by position,
//! so coincident triangles give a balanced subtree, not a chain as in PLOC).

use crate::bvh_flatten::maybe_join;
use crate::geom::Aabb;
use crate::lbvh::morton;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use rayon::prelude::*;
use rdst::RadixSort;

/// Ranges of at least this many keys build their two halves as parallel tasks.
const PARALLEL_FROM: usize = 4096;

/// The Morton-code BVH2 over the triangle boxes `boxes` (one per triangle, in triangle
/// order): primitive `p` is triangle `p`.
pub(crate) fn build(boxes: &[Aabb]) -> Bvh2 {
    let n = boxes.len();
    let mut bvh = Bvh2::default();
    if n == 0 {
        return bvh;
    }
    // node indices up to 2n - 1 must fit in u32
    assert!(n <= 1 << 31, "{n} triangles: node indices must fit in u32");
    // f32::min/max skip NaN; a zero's sign does not change a code (lbvh.rs)
    let c2 = |b: &Aabb| (b.min + b.max).to_array();
    let lo = [f32::INFINITY; 3];
    let hi = [f32::NEG_INFINITY; 3];
    let (lo, hi) = boxes.par_iter().map(|b| (c2(b), c2(b))).reduce(
        || (lo, hi),
        |(l0, h0), (l1, h1)| {
            (
                std::array::from_fn(|a| l0[a].min(l1[a])),
                std::array::from_fn(|a| h0[a].max(h1[a])),
            )
        },
    );
    let bounds = [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]];
    let mut keys: Vec<u64> = boxes
        .par_iter()
        .enumerate()
        .map(|(i, b)| (morton(b, &bounds) as u64) << 32 | i as u64)
        .collect();
    keys.radix_sort_unstable();
    bvh.primitive_indices = keys.par_iter().map(|&k| k as u32).collect();
    // distinct by position from here on
    keys.par_iter_mut()
        .enumerate()
        .for_each(|(j, k)| *k = (*k & !0xffff_ffff) | j as u64);
    let emit = Emit {
        keys: &keys,
        ids: &bvh.primitive_indices,
        boxes,
    };
    // zeroed memory: mapped in as the parallel writers first touch it
    let mut nodes: Vec<Bvh2Node> = bytemuck::zeroed_vec(2 * n - 1);
    let (root, rest) = nodes.split_at_mut(1);
    root[0] = emit.node(0, n - 1, rest, 1).0;
    bvh.nodes = nodes;
    bvh.children_are_ordered_after_parents = true;
    bvh
}

struct Emit<'a> {
    keys: &'a [u64],
    ids: &'a [u32],
    boxes: &'a [Aabb],
}

impl Emit<'_> {
    /// The last position of the left half of the keys `a..=b` (`a < b`).
    fn split(&self, a: usize, b: usize) -> usize {
        let k = self.keys;
        let common = (k[a] ^ k[b]).leading_zeros();
        let (mut s, mut step) = (a, b - a);
        loop {
            step = step.div_ceil(2);
            let t = s + step;
            if t < b && (k[a] ^ k[t]).leading_zeros() > common {
                s = t;
            }
            if step <= 1 {
                return s;
            }
        }
    }

    /// The node over the sorted keys `a..=b`, its descendants written into `rest`
    /// (exactly `2 (b - a)` nodes) starting at node index `base`; with its box.
    fn node(&self, a: usize, b: usize, rest: &mut [Bvh2Node], base: u32) -> (Bvh2Node, Aabb) {
        if a == b {
            let bx = self.boxes[self.ids[a] as usize];
            return (Bvh2Node::new(obvhs_box(&bx), 1, a as u32), bx);
        }
        let s = self.split(a, b);
        let (pair, r) = rest.split_at_mut(2);
        let (ra, rb) = r.split_at_mut(2 * (s - a));
        let base_a = base + 2;
        let base_b = base_a + ra.len() as u32;
        let ((na, ba), (nb, bb)) = maybe_join(
            b - a + 1 >= PARALLEL_FROM,
            || self.node(a, s, ra, base_a),
            || self.node(s + 1, b, rb, base_b),
        );
        pair[0] = na;
        pair[1] = nb;
        let bx = ba.union(&bb);
        (Bvh2Node::new(obvhs_box(&bx), 0, base), bx)
    }
}

fn obvhs_box(b: &Aabb) -> obvhs::aabb::Aabb {
    obvhs::aabb::Aabb::new(b.min.into(), b.max.into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Triangles;
    use crate::lbvh;
    use crate::test_util::{uv_sphere, Quads};
    use glam::Vec3;

    /// Every node's children follow it as a pair, every triangle is in one leaf, boxes
    /// contain their children; and the hierarchy is the GPU builder twin's (Karras's
    /// bottom up), compared as the set of key ranges of its internal nodes.
    fn check(tris: &Triangles) {
        let boxes = tris.boxes();
        let bvh = build(&boxes);
        let n = tris.len();
        assert_eq!(bvh.nodes.len(), 2 * n - 1);
        let mut seen = vec![false; n];
        let mut ranges = Vec::new();
        // (node, first key, last key)
        fn walk(
            bvh: &Bvh2,
            i: usize,
            seen: &mut [bool],
            ranges: &mut Vec<(u32, u32)>,
        ) -> (u32, u32) {
            let nd = &bvh.nodes[i];
            if nd.prim_count > 0 {
                assert_eq!(nd.prim_count, 1);
                let p = bvh.primitive_indices[nd.first_index as usize] as usize;
                assert!(!seen[p]);
                seen[p] = true;
                return (nd.first_index, nd.first_index);
            }
            let f = nd.first_index as usize;
            assert!(f > i);
            for c in [f, f + 1] {
                let cb = bvh.nodes[c].aabb;
                assert!(nd.aabb.min.cmple(cb.min).all() && nd.aabb.max.cmpge(cb.max).all());
            }
            let (a, _) = walk(bvh, f, seen, ranges);
            let (_, b) = walk(bvh, f + 1, seen, ranges);
            ranges.push((a, b));
            (a, b)
        }
        walk(&bvh, 0, &mut seen, &mut ranges);
        assert!(seen.iter().all(|&s| s));
        for nd in &bvh.nodes {
            if nd.prim_count == 1 {
                let p = bvh.primitive_indices[nd.first_index as usize] as usize;
                assert_eq!(nd.aabb.min, boxes[p].min.into());
            }
        }
        let twin = lbvh::build(tris);
        assert_eq!(twin.ids, bvh.primitive_indices, "sorted order");
        let mut want: Vec<(u32, u32)> = (0..n.saturating_sub(1))
            .map(|i| lbvh::range(&twin.codes, i))
            .collect();
        want.sort_unstable();
        ranges.sort_unstable();
        assert_eq!(ranges, want);
    }

    #[test]
    fn hierarchy_is_karras_and_a_valid_tree() {
        check(&uv_sphere(
            Vec3::new(0.3, -0.2, 0.1),
            1.0,
            40,
            60,
            Quads::Abd,
        ));
        // coincident triangles: one code, split by position
        let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let idx = vec![[0u32, 1, 2]; 5000];
        check(&Triangles::from_indexed(&pos, &idx));
        // one triangle, and two
        check(&Triangles::from_indexed(&pos, &idx[..1]));
        check(&Triangles::from_indexed(&pos, &idx[..2]));
        assert!(build(&[]).nodes.is_empty());
    }
}
