//! Parallel conversion of an obvhs BVH2 into the shared flat layout, for trees that
//! need no depth cap (the common case; [`crate::bvh::flatten`] handles the rest).
//!
//! The output is the same array, bit for bit, as the serial depth-first
//! [`crate::bvh::flatten`]: an internal node's two children sit at `first, first + 1`,
//! then the left child's descendants, then the right child's. So with the subtree
//! sizes known, every subtree owns a fixed slice of `nodes` (and of `prims`, by its
//! triangle count), and the two halves are written by `rayon::join` into disjoint
//! `split_at_mut` slices. Boxes are unions of our own triangle boxes, computed on
//! the way back up.

use crate::geom::{Aabb, Triangles};
use crate::layout::{FlatTree, Node, NodeKind};
use crate::obvhs_tree::ObvhsTree;

/// Subtrees with fewer triangles than this are converted on the calling thread.
const SERIAL_BELOW: u32 = 2048;

/// Per obvhs node: flat nodes in its subtree, triangles below it, height.
pub(crate) struct Sizes {
    pub nodes: Vec<u32>,
    pub tris: Vec<u32>,
    pub height: Vec<u32>,
}

/// Sizes of every obvhs node reachable from the root, iterative (obvhs trees of
/// degenerate input can be thousands of levels deep).
pub(crate) fn sizes(t: &ObvhsTree) -> Sizes {
    let nodes = &t.bvh.nodes;
    let mut s = Sizes {
        nodes: vec![1; nodes.len()],
        tris: vec![0; nodes.len()],
        height: vec![0; nodes.len()],
    };
    if nodes.is_empty() {
        return s;
    }
    // Pre-order list (parents before children), then fill in reverse.
    let mut order = Vec::with_capacity(nodes.len());
    let mut stack = vec![0u32];
    while let Some(i) = stack.pop() {
        order.push(i);
        let n = &nodes[i as usize];
        if !n.is_leaf() {
            stack.push(n.first_index);
            stack.push(n.first_index + 1);
        }
    }
    for &i in order.iter().rev() {
        let n = &nodes[i as usize];
        let i = i as usize;
        if n.is_leaf() {
            let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
            s.tris[i] = t.bvh.primitive_indices[slots]
                .iter()
                .map(|&p| t.triangle_count(p))
                .sum();
        } else {
            let (a, b) = (n.first_index as usize, n.first_index as usize + 1);
            s.height[i] = 1 + s.height[a].max(s.height[b]);
            s.tris[i] = s.tris[a] + s.tris[b];
            s.nodes[i] = 1 + s.nodes[a] + s.nodes[b];
        }
    }
    s
}

struct Ctx<'a> {
    t: &'a ObvhsTree,
    tris: &'a Triangles,
    s: &'a Sizes,
}

impl Ctx<'_> {
    /// Writes obvhs leaf `src`'s triangle ids into `prims` (exactly its count) and
    /// returns their box.
    fn leaf(&self, src: usize, prims: &mut [u32]) -> Aabb {
        let n = &self.t.bvh.nodes[src];
        let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
        let mut k = 0;
        let mut b = Aabb::EMPTY;
        for &p in &self.t.bvh.primitive_indices[slots] {
            self.t.for_each_triangle(p, |id| {
                prims[k] = id;
                k += 1;
                b = b.union(&self.tris.bounds_of(id as usize));
            });
        }
        b
    }

    /// Emits the two children of internal obvhs node `src` at `nodes[0..2]` and their
    /// descendants after them; `nodes` starts at flat index `base`, `prims` at
    /// `prim_base`. Returns the union of the children's boxes.
    fn children(
        &self,
        src: usize,
        nodes: &mut [Node],
        base: u32,
        prims: &mut [u32],
        prim_base: u32,
    ) -> Aabb {
        let n = &self.t.bvh.nodes[src];
        let (a, b) = (n.first_index as usize, n.first_index as usize + 1);
        let (pair, rest) = nodes.split_at_mut(2);
        let (rest_a, rest_b) = rest.split_at_mut(self.s.nodes[a] as usize - 1);
        let (prims_a, prims_b) = prims.split_at_mut(self.s.tris[a] as usize);
        let base_a = base + 2;
        let base_b = base_a + rest_a.len() as u32;
        let pb = prim_base + prims_a.len() as u32;
        let (na, nb) = if self.s.tris[src] >= SERIAL_BELOW {
            rayon::join(
                || self.child(a, rest_a, base_a, prims_a, prim_base),
                || self.child(b, rest_b, base_b, prims_b, pb),
            )
        } else {
            (
                self.child(a, rest_a, base_a, prims_a, prim_base),
                self.child(b, rest_b, base_b, prims_b, pb),
            )
        };
        pair[0] = na;
        pair[1] = nb;
        na.bounds().union(&nb.bounds())
    }

    /// The flat node of obvhs node `c`, its descendants written into `rest`.
    fn child(&self, c: usize, rest: &mut [Node], base: u32, prims: &mut [u32], pb: u32) -> Node {
        if self.t.bvh.nodes[c].is_leaf() {
            let b = self.leaf(c, prims);
            Node::new(&b, NodeKind::Leaf, pb, prims.len() as u32, 0)
        } else {
            let b = self.children(c, rest, base, prims, pb);
            Node::new(&b, NodeKind::Internal, base, 2, 0)
        }
    }
}

/// The whole tree in the flat layout, in parallel. Returns the tree and its deepest
/// leaf depth (the obvhs root's height).
pub(crate) fn flatten_parallel(t: &ObvhsTree, tris: &Triangles, s: &Sizes) -> (FlatTree, u32) {
    let mut tree = FlatTree::default();
    if t.bvh.nodes.is_empty() || tris.is_empty() {
        return (tree, 0);
    }
    let ctx = Ctx { t, tris, s };
    let empty = Node::new(&Aabb::EMPTY, NodeKind::Leaf, 0, 0, 0);
    tree.nodes = vec![empty; s.nodes[0] as usize];
    tree.prims = vec![0; s.tris[0] as usize];
    let (root, rest) = tree.nodes.split_at_mut(1);
    root[0] = ctx.child(0, rest, 1, &mut tree.prims, 0);
    (tree, s.height[0])
}
