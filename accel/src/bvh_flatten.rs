//! Parallel conversion of an obvhs BVH2 into the shared flat layout, depth cap
//! included.
//!
//! The output is the same array, bit for bit, as the serial depth-first
//! [`crate::bvh::flatten`]: an internal node's two children sit at `first, first + 1`,
//! then the left child's descendants, then the right child's. So with the subtree
//! sizes known, every subtree owns a fixed slice of `nodes` (and of `prims`, by its
//! triangle count), and the two halves are written by `rayon::join` into disjoint
//! `split_at_mut` slices. Boxes are unions of our own triangle boxes, computed on
//! the way back up.
//!
//! A tree deeper than the cap ([`DepthCap`]) is first planned top down ([`plan`]), on
//! the few nodes that would put a leaf too deep, with the serial rule: a subtree that
//! fits is copied, a node whose children can both still fit is kept, anything else is
//! replaced by median splits of its triangles. The plan gives the capped subtrees'
//! sizes, so the copy stays parallel (a 10^7-triangle fast-preset tree is over 64
//! levels deep, and its serial conversion took 1.4 of its 3.7 s on 2 cores).

use crate::geom::{Aabb, Triangles};
use crate::layout::{FlatTree, Node, NodeKind};
use crate::obvhs_tree::ObvhsTree;
use std::collections::HashMap;

/// Subtrees with fewer triangles than this are converted on the calling thread.
const SERIAL_BELOW: u32 = 2048;

/// Per obvhs node: flat nodes in its subtree, triangles below it, height, and whether
/// it becomes one flat leaf (an obvhs leaf, or a subtree the leaf collapse merged).
/// Written by [`sizes`], or by the Morton builder as it builds (`crate::bvh_morton`).
#[derive(Debug, PartialEq, Eq)]
pub(crate) struct Sizes {
    pub nodes: Vec<u32>,
    pub tris: Vec<u32>,
    pub height: Vec<u32>,
    pub leaf: Vec<bool>,
}

impl Sizes {
    /// `n` nodes' entries, all zero (lazily zeroed pages: touched first by the parallel
    /// tasks that write them; a filled `vec![1; n]` was a serial pass over 80 MB at
    /// 10^7 triangles).
    pub(crate) fn zeroed(n: usize) -> Sizes {
        Sizes {
            nodes: vec![0; n],
            tris: vec![0; n],
            height: vec![0; n],
            leaf: vec![false; n],
        }
    }
}

/// obvhs's SAH leaf collapse (`obvhs::bvh2::leaf_collapser::collapse`), decided here in
/// the bottom-up sizes pass instead of rewriting the obvhs tree: two sibling leaves (or
/// merged subtrees) with at most `max_prims` primitives between them merge where
/// `area(parent) * (n - traversal_cost) <= area(a) * n_a + area(b) * n_b`, obvhs's rule.
/// The flat tree is obvhs's collapsed tree without its serial compaction pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Collapse {
    pub max_prims: u32,
    pub traversal_cost: f32,
}

/// Sizes of every obvhs node reachable from the root, with `collapse` applied: the top
/// [`PAR_LEVELS`] levels in parallel (`rayon::join`, for trees of at least
/// [`PAR_NODES`] nodes), each subtree below them iteratively (obvhs trees of degenerate
/// input can be thousands of levels deep).
pub(crate) fn sizes(t: &ObvhsTree, collapse: Option<Collapse>) -> Sizes {
    let nodes = &t.bvh.nodes;
    let mut s = Sizes::zeroed(nodes.len());
    if nodes.is_empty() {
        return s;
    }
    // obvhs's own early outs: trees this small are left as they are
    let collapse = collapse.filter(|c| {
        nodes.len() as u32 > c.max_prims * 2 + 1
            && t.bvh.primitive_indices.len() as u32 > c.max_prims
    });
    // obvhs primitives under a node that is (or became) a leaf, else 0
    let mut prims = vec![0u32; nodes.len()];
    let w = Writer {
        t,
        collapse,
        nodes: s.nodes.as_mut_ptr(),
        tris: s.tris.as_mut_ptr(),
        height: s.height.as_mut_ptr(),
        leaf: s.leaf.as_mut_ptr(),
        prims: prims.as_mut_ptr(),
    };
    let levels = if nodes.len() >= PAR_NODES {
        PAR_LEVELS
    } else {
        0
    };
    w.par(0, levels);
    s
}

/// Levels of the sizes pass run as parallel tasks (up to 2^10 subtrees).
const PAR_LEVELS: u32 = 10;
/// Smallest tree whose sizes pass runs in parallel.
const PAR_NODES: usize = 1 << 17;

/// The sizes pass's output arrays, written through raw pointers by parallel tasks.
/// Sound because the tasks own disjoint subtrees (every obvhs node has one parent, so
/// its entries are written by the one task that owns it), and a node is computed after
/// its children, which the same task or a `rayon::join` it waited on wrote.
struct Writer<'a> {
    t: &'a ObvhsTree,
    collapse: Option<Collapse>,
    nodes: *mut u32,
    tris: *mut u32,
    height: *mut u32,
    leaf: *mut bool,
    prims: *mut u32,
}

// SAFETY: see the type's docs: tasks write disjoint indices.
unsafe impl Sync for Writer<'_> {}

impl Writer<'_> {
    fn par(&self, i: usize, levels: u32) {
        let n = &self.t.bvh.nodes[i];
        if n.is_leaf() || levels == 0 {
            self.serial(i);
            return;
        }
        let (a, b) = (n.first_index as usize, n.first_index as usize + 1);
        rayon::join(|| self.par(a, levels - 1), || self.par(b, levels - 1));
        // SAFETY: `i` belongs to this task; its children are done (the join).
        unsafe { self.step(i) }
    }

    /// The subtree of `root`: a pre-order list (parents before children), then every
    /// node in reverse.
    fn serial(&self, root: usize) {
        let nodes = &self.t.bvh.nodes;
        let mut order = Vec::new();
        let mut stack = vec![root as u32];
        while let Some(i) = stack.pop() {
            order.push(i);
            let n = &nodes[i as usize];
            if !n.is_leaf() {
                stack.push(n.first_index);
                stack.push(n.first_index + 1);
            }
        }
        for &i in order.iter().rev() {
            // SAFETY: the subtree belongs to this task; children come before parents.
            unsafe { self.step(i as usize) }
        }
    }

    /// Node `i` from its children's entries (or from its triangles for a leaf).
    ///
    /// # Safety
    /// `i` is a node of the tree owned by the calling task, whose children are done.
    unsafe fn step(&self, i: usize) {
        let t = self.t;
        let nodes = &t.bvh.nodes;
        let n = &nodes[i];
        let (sn, st, sh, sl, sp) = (self.nodes, self.tris, self.height, self.leaf, self.prims);
        if n.is_leaf() {
            let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
            *st.add(i) = t.bvh.primitive_indices[slots]
                .iter()
                .map(|&p| t.triangle_count(p))
                .sum();
            *sl.add(i) = true;
            *sp.add(i) = n.prim_count;
            *sn.add(i) = 1;
            return;
        }
        let (a, b) = (n.first_index as usize, n.first_index as usize + 1);
        if let Some(c) = self.collapse {
            let (pa, pb) = (*sp.add(a), *sp.add(b));
            let total = pa + pb;
            if pa > 0 && pb > 0 && total <= c.max_prims {
                let (na, nb) = (&nodes[a], &nodes[b]);
                let merged = n.aabb().half_area() * (total as f32 - c.traversal_cost);
                let apart = na.aabb().half_area() * pa as f32 + nb.aabb().half_area() * pb as f32;
                if merged <= apart {
                    *sl.add(i) = true;
                    *sp.add(i) = total;
                    *st.add(i) = *st.add(a) + *st.add(b);
                    *sn.add(i) = 1;
                    return;
                }
            }
        }
        *sh.add(i) = 1 + (*sh.add(a)).max(*sh.add(b));
        *st.add(i) = *st.add(a) + *st.add(b);
        *sn.add(i) = 1 + *sn.add(a) + *sn.add(b);
    }
}

/// Levels a median-split tree over `k` triangles needs with leaves of at most `leaf`.
pub(crate) fn balanced_levels(mut k: u32, leaf: u32) -> u32 {
    let mut levels = 0;
    while k > leaf {
        k = k.div_ceil(2);
        levels += 1;
    }
    levels
}

/// Leaves of the median-split tree over `k` triangles (halves `k / 2`, `k - k / 2`,
/// down to at most `leaf`): the values of one level differ by at most one, so a
/// level is a few (value, multiplicity) pairs.
fn median_leaves(k: u32, leaf: u32) -> u32 {
    let mut level = vec![(k, 1u32)];
    let mut leaves = 0;
    while !level.is_empty() {
        let mut next: Vec<(u32, u32)> = Vec::new();
        for (v, m) in level {
            if v <= leaf {
                leaves += m;
                continue;
            }
            for h in [v / 2, v - v / 2] {
                match next.iter_mut().find(|e| e.0 == h) {
                    Some(e) => e.1 += m,
                    None => next.push((h, m)),
                }
            }
        }
        level = next;
    }
    leaves
}

/// The depth cap of the flat tree: no leaf deeper than `depth`, subtrees that would
/// break it median-split into leaves of at most `split_leaf` triangles.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DepthCap {
    pub depth: u32,
    pub split_leaf: u32,
}

/// A node the cap changes: kept (its children planned in turn) or median-split;
/// `nodes`: the flat nodes of its capped subtree.
#[derive(Clone, Copy, Debug)]
struct Capped {
    nodes: u32,
    median: bool,
}

/// The capped nodes (only those that would put a leaf too deep; every other node is
/// copied as it is) and the deepest leaf of the capped tree.
struct Plan {
    capped: HashMap<u32, Capped>,
    split_leaf: u32,
    depth: u32,
}

/// The plan of `cap` over the tree, or `None` when the tree fits as it is. The cap is
/// raised to what a balanced tree over all triangles needs (it always fits).
fn plan(t: &ObvhsTree, s: &Sizes, cap: DepthCap) -> Option<Plan> {
    let split_leaf = cap.split_leaf.max(1);
    let cap = cap.depth.max(balanced_levels(s.tris[0], split_leaf));
    if s.height[0] <= cap {
        return None;
    }
    let mut p = Plan {
        capped: HashMap::new(),
        split_leaf,
        depth: 0,
    };
    // (flat nodes, deepest leaf) of node `i`'s capped subtree at `depth`; recursion
    // only where a node is kept, which needs `depth < cap`: at most 64 frames
    fn visit(t: &ObvhsTree, s: &Sizes, cap: u32, p: &mut Plan, i: usize, depth: u32) -> (u32, u32) {
        if s.leaf[i] || depth + s.height[i] <= cap {
            return (s.nodes[i], depth + s.height[i]);
        }
        let first = t.bvh.nodes[i].first_index as usize;
        let feasible = |c: usize| depth + 1 + balanced_levels(s.tris[c], p.split_leaf) <= cap;
        if feasible(first) && feasible(first + 1) {
            let (na, da) = visit(t, s, cap, p, first, depth + 1);
            let (nb, db) = visit(t, s, cap, p, first + 1, depth + 1);
            let nodes = 1 + na + nb;
            p.capped.insert(
                i as u32,
                Capped {
                    nodes,
                    median: false,
                },
            );
            (nodes, da.max(db))
        } else {
            let k = s.tris[i];
            let nodes = 2 * median_leaves(k, p.split_leaf) - 1;
            p.capped.insert(
                i as u32,
                Capped {
                    nodes,
                    median: true,
                },
            );
            (nodes, depth + balanced_levels(k, p.split_leaf))
        }
    }
    let (_, depth) = visit(t, s, cap, &mut p, 0, 0);
    p.depth = depth;
    Some(p)
}

struct Ctx<'a> {
    t: &'a ObvhsTree,
    tris: &'a Triangles,
    boxes: &'a [Aabb],
    s: &'a Sizes,
    plan: Option<&'a Plan>,
}

impl Ctx<'_> {
    /// Writes the triangle ids of flat leaf `src` (an obvhs leaf, or the obvhs leaves of
    /// a merged subtree, left to right) into `prims` (exactly its count) and returns
    /// their box.
    fn leaf(&self, src: usize, prims: &mut [u32]) -> Aabb {
        let mut k = 0;
        let mut b = Aabb::EMPTY;
        // a merged subtree holds at most `max_prims` leaves: a small stack, and none
        // for a plain obvhs leaf
        let mut stack = Vec::new();
        let mut next = Some(src);
        while let Some(i) = next.take().or_else(|| stack.pop()) {
            let n = &self.t.bvh.nodes[i];
            if !n.is_leaf() {
                stack.push(n.first_index as usize + 1);
                next = Some(n.first_index as usize);
                continue;
            }
            let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
            for &p in &self.t.bvh.primitive_indices[slots] {
                // one union per primitive: its triangles share its box bit for bit,
                // and a union with the same box again changes nothing
                b = b.union(&self.boxes[p as usize]);
                self.t.for_each_triangle(p, |id| {
                    prims[k] = id;
                    k += 1;
                });
            }
        }
        b
    }

    /// The plan's entry for node `c`, where `c`'s parent was kept by the plan.
    fn capped(&self, c: usize, on_plan: bool) -> Option<Capped> {
        if !on_plan {
            return None;
        }
        self.plan.and_then(|p| p.capped.get(&(c as u32)).copied())
    }

    /// Flat nodes of `c`'s (capped) subtree.
    fn nodes_of(&self, c: usize, on_plan: bool) -> u32 {
        self.capped(c, on_plan).map_or(self.s.nodes[c], |p| p.nodes)
    }

    /// Emits the two children of internal obvhs node `src` at `nodes[0..2]` and their
    /// descendants after them; `nodes` starts at flat index `base`, `prims` at
    /// `prim_base`; `on_plan`: `src` was kept by the plan. Returns the union of the
    /// children's boxes.
    fn children(
        &self,
        src: usize,
        nodes: &mut [Node],
        base: u32,
        prims: &mut [u32],
        prim_base: u32,
        on_plan: bool,
    ) -> Aabb {
        let n = &self.t.bvh.nodes[src];
        let (a, b) = (n.first_index as usize, n.first_index as usize + 1);
        let (pair, rest) = nodes.split_at_mut(2);
        let (rest_a, rest_b) = rest.split_at_mut(self.nodes_of(a, on_plan) as usize - 1);
        let (prims_a, prims_b) = prims.split_at_mut(self.s.tris[a] as usize);
        let base_a = base + 2;
        let base_b = base_a + rest_a.len() as u32;
        let pb = prim_base + prims_a.len() as u32;
        let (na, nb) = maybe_join(
            self.s.tris[src] >= SERIAL_BELOW,
            || self.child(a, rest_a, base_a, prims_a, prim_base, on_plan),
            || self.child(b, rest_b, base_b, prims_b, pb, on_plan),
        );
        pair[0] = na;
        pair[1] = nb;
        na.bounds().union(&nb.bounds())
    }

    /// The flat node of obvhs node `c`, its descendants written into `rest`.
    fn child(
        &self,
        c: usize,
        rest: &mut [Node],
        base: u32,
        prims: &mut [u32],
        pb: u32,
        on_plan: bool,
    ) -> Node {
        match self.capped(c, on_plan) {
            Some(Capped { median: true, .. }) => return self.median(c, rest, base, prims, pb),
            Some(Capped { median: false, .. }) => {
                let b = self.children(c, rest, base, prims, pb, true);
                return Node::new(&b, NodeKind::Internal, base, 2, 0);
            }
            None => {}
        }
        if self.s.leaf[c] {
            let b = self.leaf(c, prims);
            Node::new(&b, NodeKind::Leaf, pb, prims.len() as u32, 0)
        } else {
            let b = self.children(c, rest, base, prims, pb, false);
            Node::new(&b, NodeKind::Internal, base, 2, 0)
        }
    }

    /// Obvhs node `c`'s triangles median-split, as the serial path does: gathered
    /// right subtree first (its stack's order), then split in place in `prims`.
    fn median(&self, c: usize, rest: &mut [Node], base: u32, prims: &mut [u32], pb: u32) -> Node {
        let mut k = 0;
        let mut stack = vec![c];
        while let Some(i) = stack.pop() {
            if self.s.leaf[i] {
                let count = self.s.tris[i] as usize;
                self.leaf(i, &mut prims[k..k + count]);
                k += count;
            } else {
                let first = self.t.bvh.nodes[i].first_index as usize;
                stack.push(first);
                stack.push(first + 1);
            }
        }
        self.split(prims, rest, base, pb)
    }

    /// The median split of `ids` (in place: they become the leaves' triangle lists)
    /// into a node and its descendants in `rest`.
    fn split(&self, ids: &mut [u32], rest: &mut [Node], base: u32, pb: u32) -> Node {
        let leaf = self.plan.map_or(1, |p| p.split_leaf);
        let tris = self.tris;
        if ids.len() as u32 <= leaf {
            let mut b = Aabb::EMPTY;
            for &id in ids.iter() {
                b = b.union(&tris.bounds_of(id as usize));
            }
            return Node::new(&b, NodeKind::Leaf, pb, ids.len() as u32, 0);
        }
        let half = median_partition(tris, ids);
        let (pair, r) = rest.split_at_mut(2);
        let left_nodes = 2 * median_leaves(half as u32, leaf) - 1;
        let (ra, rb) = r.split_at_mut(left_nodes as usize - 1);
        let len = ids.len();
        let (ia, ib) = ids.split_at_mut(half);
        let base_a = base + 2;
        let base_b = base_a + ra.len() as u32;
        let pb_b = pb + half as u32;
        let (na, nb) = maybe_join(
            len as u32 >= SERIAL_BELOW,
            || self.split(ia, ra, base_a, pb),
            || self.split(ib, rb, base_b, pb_b),
        );
        pair[0] = na;
        pair[1] = nb;
        Node::new(
            &na.bounds().union(&nb.bounds()),
            NodeKind::Internal,
            base,
            2,
            0,
        )
    }
}

/// The two closures, as parallel tasks when `parallel` (big subtrees), else in turn.
pub(crate) fn maybe_join<A: Send, B: Send>(
    parallel: bool,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if parallel {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

/// The median split of `ids` on the largest axis of their centroids' box: partitions
/// them in place around `ids.len() / 2` by (centroid on that axis, id) and returns that
/// count, the left half's. Shared by the serial and the parallel depth cap.
pub(crate) fn median_partition(tris: &Triangles, ids: &mut [u32]) -> usize {
    let mut cb = Aabb::EMPTY;
    for &id in ids.iter() {
        cb.grow(tris.centroid(id as usize));
    }
    let axis = cb.largest_axis();
    let half = ids.len() / 2;
    ids.select_nth_unstable_by(half, |&x, &y| {
        let (cx, cy) = (
            tris.centroid(x as usize)[axis],
            tris.centroid(y as usize)[axis],
        );
        cx.total_cmp(&cy).then(x.cmp(&y))
    });
    half
}

/// The whole tree in the flat layout, in parallel, with `boxes` the box of each obvhs
/// primitive (the triangles' own boxes) and, with `cap`, no leaf deeper than the cap.
/// Returns the tree and its deepest leaf depth. The copy recurses once per level: with
/// `cap` that is at most the cap; `None` is for trees of known small height (tests).
pub(crate) fn flatten_parallel(
    t: &ObvhsTree,
    tris: &Triangles,
    boxes: &[Aabb],
    s: &Sizes,
    cap: Option<DepthCap>,
) -> (FlatTree, u32) {
    let mut tree = FlatTree::default();
    if t.bvh.nodes.is_empty() || boxes.is_empty() {
        return (tree, 0);
    }
    let plan = cap.and_then(|c| plan(t, s, c));
    let ctx = Ctx {
        t,
        tris,
        boxes,
        s,
        plan: plan.as_ref(),
    };
    let on_plan = plan.is_some();
    let (nodes, depth) = match &plan {
        Some(p) => (ctx.nodes_of(0, true), p.depth),
        None => (s.nodes[0], s.height[0]),
    };
    // Every slot is written by the copy below (each subtree fills its own slice), so the
    // array starts zeroed: its pages are then first touched by the parallel tasks, not
    // filled by one thread (212 MB at 10^7 triangles).
    tree.nodes = bytemuck::zeroed_vec(nodes as usize);
    tree.prims = vec![0; s.tris[0] as usize];
    let (root, rest) = tree.nodes.split_at_mut(1);
    root[0] = ctx.child(0, rest, 1, &mut tree.prims, 0, on_plan);
    (tree, depth)
}
