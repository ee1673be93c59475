//! The kd-tree builder: the root's sorted events, then a depth-first work list of
//! nodes, each a leaf or split in two ([`super::split`]); big nodes split on their own
//! rayon task, with the same result bit for bit.

use super::events::{axis_events, ev_kind, ev_tri, Events, END};
use super::sah::find_split;
use super::split::{split_node, Scratch, Side, Split, Work};
use super::{KdTreeParams, BOX_MIN_ULPS, MAX_TRIANGLES};
use crate::geom::{Aabb, Triangles};
use crate::layout::{FlatTree, Node, NodeKind};
use glam::Vec3;

pub(super) fn build_tree(tris: &Triangles, prm: &KdTreeParams) -> (FlatTree, u32) {
    build_tree_at(tris, prm, PARALLEL_ABOVE)
}

/// [`build_tree`], nodes of more than `parallel_above` references split on their own
/// rayon task (`usize::MAX`: serial).
pub(super) fn build_tree_at(
    tris: &Triangles,
    prm: &KdTreeParams,
    parallel_above: usize,
) -> (FlatTree, u32) {
    let n = tris.len();
    assert!(
        n <= MAX_TRIANGLES,
        "kd-tree: {n} triangles exceed the supported {MAX_TRIANGLES}"
    );
    if n == 0 {
        let leaf = Node::new(&Aabb::new(Vec3::ZERO, Vec3::ZERO), NodeKind::Leaf, 0, 0, 0);
        return (
            FlatTree {
                nodes: vec![leaf],
                prims: Vec::new(),
            },
            0,
        );
    }

    // Triangles with a non-finite coordinate can never pass the triangle test (their
    // determinant is NaN or infinite); they get a point box at the root's minimum.
    let finite = |b: &Aabb| b.min.is_finite() && b.max.is_finite();
    let mut root = Aabb::EMPTY;
    for i in 0..n {
        let b = tris.bounds_of(i);
        if finite(&b) {
            root = root.union(&b);
        }
    }
    if root.is_empty() {
        root = Aabb::new(Vec3::ZERO, Vec3::ZERO);
    }

    // Per axis in parallel, then sorted in parallel: keys are distinct (each names its
    // triangle and kind), so the sorted lists do not depend on the push order.
    use rayon::prelude::*;
    let boxes: Vec<Aabb> = (0..n)
        .into_par_iter()
        .map(|i| {
            let b = tris.bounds_of(i);
            if finite(&b) {
                b
            } else {
                Aabb::new(root.min, root.min)
            }
        })
        .collect();
    let mut ev: Events = Default::default();
    ev.par_iter_mut().enumerate().for_each(|(k, list)| {
        *list = boxes
            .par_iter()
            .enumerate()
            .flat_map_iter(|(i, b)| axis_events(b, k, i as u32))
            .collect();
        list.par_sort_unstable();
    });
    drop(boxes);

    let depth_limit = prm.depth_limit(n);
    let root = Work {
        node: 0,
        cell: root,
        depth: 0,
        n,
        budget: (prm.dup_budget.max(0.0) as f64 * n as f64) as usize,
        ev,
    };
    let b = Builder {
        tris,
        prm,
        depth_limit,
        parallel_above,
    };
    let (nodes, prims, max_depth) = b.subtree_parallel(root);
    (FlatTree { nodes, prims }, max_depth)
}

/// Nodes with more references than this are split on their own rayon task.
pub(super) const PARALLEL_ABOVE: usize = 16_384;

pub(super) struct Builder<'a> {
    tris: &'a Triangles,
    prm: &'a KdTreeParams,
    depth_limit: u32,
    parallel_above: usize,
}

impl Builder<'_> {
    fn split_of(&self, w: &Work) -> Option<Split> {
        if w.n > self.prm.leaf_size && w.depth < self.depth_limit {
            find_split(w, self.prm, w.n > self.parallel_above)
        } else {
            None
        }
    }

    /// Runs `f` with this thread's scratch buffers (one set per rayon worker, grown
    /// to the triangle count; `side` needs no clearing: a split writes the side of
    /// every triangle of its node before reading it). The buffers are taken out of the
    /// thread for the call: a parallel split inside `f` may run another task on this
    /// thread, which then finds none and makes its own.
    fn with_scratch<R>(&self, f: impl FnOnce(&mut Scratch) -> R) -> R {
        thread_local! {
            static SCRATCH: std::cell::Cell<Scratch> = Default::default();
        }
        let mut sc = SCRATCH.take();
        if sc.side.len() < self.tris.len() {
            sc.side.resize(self.tris.len(), Side::Both);
        }
        let r = f(&mut sc);
        SCRATCH.set(sc);
        r
    }

    /// The subtree of `w` with its root at index 0, in the serial builder's
    /// depth-first order (an internal node's two children at `first, first + 1`, then
    /// the left child's descendants, then the right's): big nodes split here, their
    /// two halves built by `rayon::join` and concatenated with their indices moved.
    /// The result is the serial build's, bit for bit.
    fn subtree_parallel(&self, mut w: Work) -> (Vec<Node>, Vec<u32>, u32) {
        let split = if w.n <= self.parallel_above {
            None
        } else {
            self.split_of(&w)
        };
        let Some(s) = split else {
            return self.with_scratch(|sc| self.subtree(w, sc));
        };
        let cell = w.cell;
        w.node = 0;
        // The scratch is released before the join: this thread may run the halves.
        let (left, right) = self.with_scratch(|sc| split_node(self.tris, w, &s, 1, sc, true));
        let ((ln, lp, ld), (rn, rp, rd)) = rayon::join(
            || self.subtree_parallel(left),
            || self.subtree_parallel(right),
        );
        // Local index k > 0 of the left subtree goes to 3 + (k - 1); of the right one
        // to 3 + (left nodes - 1) + (k - 1); their roots to 1 and 2.
        let mut nodes = Vec::with_capacity(1 + ln.len() + rn.len());
        nodes.push(Node::new(
            &stored_box(&cell),
            NodeKind::Internal,
            1,
            2,
            s.axis as u32,
        ));
        let moved = |n: &Node, node_shift: u32, prim_shift: u32| {
            let mut n = *n;
            match n.kind() {
                NodeKind::Internal => n.first += node_shift,
                _ => n.first += prim_shift,
            }
            n
        };
        let l_shift = 2u32; // local k -> k + 2 for k > 0
        let r_shift = ln.len() as u32 + 1; // local k -> k + left - 1 + 2
        let lp_len = lp.len() as u32;
        nodes.push(moved(&ln[0], l_shift, 0));
        nodes.push(moved(&rn[0], r_shift, lp_len));
        nodes.extend(ln[1..].iter().map(|n| moved(n, l_shift, 0)));
        nodes.extend(rn[1..].iter().map(|n| moved(n, r_shift, lp_len)));
        let mut prims = lp;
        prims.extend_from_slice(&rp);
        (nodes, prims, ld.max(rd))
    }

    /// The subtree of `w` (whose `node` is ignored) built serially, root at index 0.
    fn subtree(&self, mut w: Work, scratch: &mut Scratch) -> (Vec<Node>, Vec<u32>, u32) {
        w.node = 0;
        let mut nodes = vec![Node::default()];
        let mut prims: Vec<u32> = Vec::new();
        let mut max_depth = 0u32;
        let mut stack = vec![w];
        while let Some(w) = stack.pop() {
            match self.split_of(&w) {
                None => {
                    max_depth = max_depth.max(w.depth);
                    let first = prims.len() as u32;
                    prims.extend(
                        w.ev[0]
                            .iter()
                            .filter(|&&e| ev_kind(e) != END)
                            .map(|&e| ev_tri(e) as u32),
                    );
                    nodes[w.node as usize] =
                        Node::new(&stored_box(&w.cell), NodeKind::Leaf, first, w.n as u32, 0);
                }
                Some(s) => {
                    let first = nodes.len() as u32;
                    nodes.push(Node::default());
                    nodes.push(Node::default());
                    nodes[w.node as usize] = Node::new(
                        &stored_box(&w.cell),
                        NodeKind::Internal,
                        first,
                        2,
                        s.axis as u32,
                    );
                    let (left, right) = split_node(self.tris, w, &s, first, scratch, false);
                    stack.push(right);
                    stack.push(left);
                }
            }
        }
        (nodes, prims, max_depth)
    }
}

/// The box a node stores for its cell: the minimum `BOX_MIN_ULPS` ulps lower (module
/// notes).
pub(super) fn stored_box(cell: &Aabb) -> Aabb {
    let down = |mut x: f32| {
        for _ in 0..BOX_MIN_ULPS {
            x = x.next_down();
        }
        x
    };
    let m = cell.min;
    Aabb::new(Vec3::new(down(m.x), down(m.y), down(m.z)), cell.max)
}
