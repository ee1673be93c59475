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
//! 4. On the same way back up, the flattening's sizes pass ([`crate::bvh_flatten::Sizes`],
//!    with its SAH leaf collapse): every node's entries follow from its children's, so
//!    the tree is not walked a second time for them (that pass was a third of the fast
//!    preset's build at 10^7 triangles on the device machine, NOTES.md v36).
//!
//! Depth: a split lengthens the shared prefix of the 62-bit keys by at least one bit,
//! so no leaf is deeper than 63; the flattening's depth cap applies as always.
//! Leaves hold one triangle; there is nothing to group (equal codes split by position,
//! so coincident triangles give a balanced subtree, not a chain as in PLOC).

use crate::bvh_flatten::{maybe_join, Collapse, Sizes};
use crate::geom::Aabb;
use crate::lbvh::morton;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use rayon::prelude::*;
use rdst::RadixSort;

/// Ranges of at least this many keys build their two halves as parallel tasks.
const PARALLEL_FROM: usize = 4096;

/// The Morton-code BVH2 over the triangle boxes `boxes` (one per triangle, in triangle
/// order): primitive `p` is triangle `p`. (The builds take [`build_sized`]; this is
/// the tests' tree.)
#[cfg(test)]
pub(crate) fn build(boxes: &[Aabb]) -> Bvh2 {
    build_sized(boxes, None).0
}

/// [`build`], with the sizes pass of the flattening over the tree it builds, `collapse`
/// applied: what [`crate::bvh_flatten::sizes`] gives for it, entry for entry.
pub(crate) fn build_sized(boxes: &[Aabb], collapse: Option<Collapse>) -> (Bvh2, Sizes) {
    let n = boxes.len();
    let mut bvh = Bvh2::default();
    if n == 0 {
        return (bvh, Sizes::zeroed(0));
    }
    // node indices up to 2n - 1 must fit in u32
    assert!(n <= 1 << 31, "{n} triangles: node indices must fit in u32");
    let mut sizes = Sizes::zeroed(2 * n - 1);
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
        // the sizes pass's own early outs: trees this small are left as they are
        collapse: collapse
            .filter(|c| (2 * n - 1) as u32 > c.max_prims * 2 + 1 && n as u32 > c.max_prims),
    };
    // zeroed memory: mapped in as the parallel writers first touch it
    let mut nodes: Vec<Bvh2Node> = bytemuck::zeroed_vec(2 * n - 1);
    let (root, rest) = nodes.split_at_mut(1);
    let (mut sroot, srest) = SizeRows::of(&mut sizes).split_at(1);
    let (node, _, sized) = emit.node(0, n - 1, rest, 1, srest);
    root[0] = node;
    sroot.put(0, &sized);
    bvh.nodes = nodes;
    bvh.children_are_ordered_after_parents = true;
    (bvh, sizes)
}

struct Emit<'a> {
    keys: &'a [u64],
    ids: &'a [u32],
    boxes: &'a [Aabb],
    collapse: Option<Collapse>,
}

/// One node's entries of [`Sizes`], and the obvhs primitives under it where it is (or
/// became) a leaf, else 0 (what the collapse of its parent asks).
#[derive(Clone, Copy)]
struct NodeSizes {
    nodes: u32,
    tris: u32,
    height: u32,
    leaf: bool,
    prims: u32,
}

impl NodeSizes {
    const LEAF: NodeSizes = NodeSizes {
        nodes: 1,
        tris: 1,
        height: 0,
        leaf: true,
        prims: 1,
    };
}

/// A run of consecutive nodes' entries of [`Sizes`], split as the node array is.
struct SizeRows<'s> {
    nodes: &'s mut [u32],
    tris: &'s mut [u32],
    height: &'s mut [u32],
    leaf: &'s mut [bool],
}

impl<'s> SizeRows<'s> {
    fn of(s: &'s mut Sizes) -> Self {
        SizeRows {
            nodes: &mut s.nodes,
            tris: &mut s.tris,
            height: &mut s.height,
            leaf: &mut s.leaf,
        }
    }
    fn split_at(self, k: usize) -> (Self, Self) {
        let (n0, n1) = self.nodes.split_at_mut(k);
        let (t0, t1) = self.tris.split_at_mut(k);
        let (h0, h1) = self.height.split_at_mut(k);
        let (l0, l1) = self.leaf.split_at_mut(k);
        (
            SizeRows {
                nodes: n0,
                tris: t0,
                height: h0,
                leaf: l0,
            },
            SizeRows {
                nodes: n1,
                tris: t1,
                height: h1,
                leaf: l1,
            },
        )
    }
    fn put(&mut self, i: usize, s: &NodeSizes) {
        self.nodes[i] = s.nodes;
        self.tris[i] = s.tris;
        self.height[i] = s.height;
        self.leaf[i] = s.leaf;
    }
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
    /// (exactly `2 (b - a)` nodes) starting at node index `base`, and their entries of
    /// [`Sizes`] into `srest` (the same nodes); with its box and its own entries.
    fn node(
        &self,
        a: usize,
        b: usize,
        rest: &mut [Bvh2Node],
        base: u32,
        srest: SizeRows,
    ) -> (Bvh2Node, Aabb, NodeSizes) {
        if a == b {
            let bx = self.boxes[self.ids[a] as usize];
            return (
                Bvh2Node::new(obvhs_box(&bx), 1, a as u32),
                bx,
                NodeSizes::LEAF,
            );
        }
        let s = self.split(a, b);
        let (pair, r) = rest.split_at_mut(2);
        let (ra, rb) = r.split_at_mut(2 * (s - a));
        let (mut spair, sr) = srest.split_at(2);
        let (sa, sb) = sr.split_at(ra.len());
        let base_a = base + 2;
        let base_b = base_a + ra.len() as u32;
        let ((na, ba, za), (nb, bb, zb)) = maybe_join(
            b - a + 1 >= PARALLEL_FROM,
            || self.node(a, s, ra, base_a, sa),
            || self.node(s + 1, b, rb, base_b, sb),
        );
        pair[0] = na;
        pair[1] = nb;
        spair.put(0, &za);
        spair.put(1, &zb);
        let bx = ba.union(&bb);
        let node = Bvh2Node::new(obvhs_box(&bx), 0, base);
        (node, bx, self.sized(&node, (&na, &za), (&nb, &zb)))
    }

    /// The entries of internal node `n` from its children's: the sizes pass's step
    /// (`bvh_flatten`), the same rule on the same boxes, so the same bits.
    fn sized(
        &self,
        n: &Bvh2Node,
        (na, za): (&Bvh2Node, &NodeSizes),
        (nb, zb): (&Bvh2Node, &NodeSizes),
    ) -> NodeSizes {
        let tris = za.tris + zb.tris;
        if let Some(c) = self.collapse {
            let (pa, pb) = (za.prims, zb.prims);
            let total = pa + pb;
            if pa > 0 && pb > 0 && total <= c.max_prims {
                let merged = n.aabb().half_area() * (total as f32 - c.traversal_cost);
                let apart = na.aabb().half_area() * pa as f32 + nb.aabb().half_area() * pb as f32;
                if merged <= apart {
                    return NodeSizes {
                        nodes: 1,
                        tris,
                        height: 0,
                        leaf: true,
                        prims: total,
                    };
                }
            }
        }
        NodeSizes {
            nodes: 1 + za.nodes + zb.nodes,
            tris,
            height: 1 + za.height.max(zb.height),
            leaf: false,
            prims: 0,
        }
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

    /// The sizes written while building are the sizes pass's over the built tree, with
    /// and without the collapse (and its early outs on tiny trees).
    #[test]
    fn sizes_while_building_are_the_sizes_pass() {
        use crate::bvh_flatten::{sizes, Collapse};
        use crate::obvhs_tree::ObvhsTree;
        let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let coincident = Triangles::from_indexed(&pos, &vec![[0u32, 1, 2]; 3000]);
        let meshes = [
            uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 40, 60, Quads::Abd),
            uv_sphere(Vec3::ZERO, 1.0, 2, 3, Quads::Abd),
            coincident,
            Triangles::from_indexed(&pos, &[[0, 1, 2]]),
            Triangles::from_indexed(&pos, &[[0, 1, 2]; 2]),
            Triangles::from_indexed(&pos, &[[0, 1, 2]; 9]),
        ];
        let collapses = [
            None,
            Some(Collapse {
                max_prims: 4,
                traversal_cost: 1.0,
            }),
            Some(Collapse {
                max_prims: 8,
                traversal_cost: 3.0,
            }),
        ];
        let mut merged = 0;
        for tris in &meshes {
            for c in collapses {
                let (bvh, got) = build_sized(&tris.boxes(), c);
                let t = ObvhsTree { bvh, groups: None };
                let want = sizes(&t, c);
                assert!(got == want, "{} triangles, {c:?}", tris.len());
                merged += got
                    .leaf
                    .iter()
                    .zip(&t.bvh.nodes)
                    .filter(|(&l, n)| l && !n.is_leaf())
                    .count();
            }
        }
        // the collapse did merge somewhere, so the comparison covers it
        assert!(merged > 100, "{merged}");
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
