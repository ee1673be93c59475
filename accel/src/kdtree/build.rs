//! The kd-tree builder: the top levels on reference lists ([`super::binned`]) where the
//! scene is big enough, else the root's sorted events; then a depth-first work list of
//! nodes, each a leaf or split in two ([`super::split`]); big nodes split on their own
//! rayon task, with the same result bit for bit.

use super::binned::{self, BinNode, Ref};
use super::chunked::Parallelism;
use super::events::{ev_kind, ev_tri, root_events, Events, END};
use super::node_record::{leaf_node, split_node_record};
use super::sah::{find_split, split_bar};
use super::small::{self, MAX_SMALL};
use super::split::{split_node, Scratch};
use super::work::{Split, Work};
use super::{KdParallel, KdTreeParams, SerialPieces, MAX_TRIANGLES};
use crate::geom::{Aabb, Triangles};
use crate::layout::{FlatTree, Node, NodeKind};
use glam::Vec3;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// The tree for `tris`, run in parallel where `par` says (the same tree whatever it
/// says).
#[cfg(test)]
pub(super) fn build_tree(
    tris: &Triangles,
    prm: &KdTreeParams,
    par: &KdParallel,
) -> (FlatTree, u32) {
    let (tree, depth, _) = build_timed(tris, prm, par, &mut Vec::new());
    (tree, depth)
}

/// [`build_tree`], with the time of each stage pushed to `stages` (ms): the root's
/// references ("root refs", with binned top levels) or its sorted events ("root
/// events"), each with the triangle boxes; the splits; the assembly of the pieces.
/// Also returns the tree's depth and its serially built pieces' times.
pub(super) fn build_timed(
    tris: &Triangles,
    prm: &KdTreeParams,
    par: &KdParallel,
    stages: &mut Vec<(&'static str, f64)>,
) -> (FlatTree, u32, SerialPieces) {
    let t0 = std::time::Instant::now();
    let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3;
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
            SerialPieces::default(),
        );
    }

    let depth_limit = prm.depth_limit(n);
    let budget = (prm.dup_budget.max(0.0) as f64 * n as f64) as usize;
    let b = Builder {
        tris,
        prm,
        depth_limit,
        par: *par,
    };
    let piece = if n > prm.binned_above {
        // the top levels on reference lists ([`binned`]), no events at the root
        let mut refs: Vec<Ref> = (0..n)
            .into_par_iter()
            .map(|t| Ref::new(&tris.bounds_of(t), t as u32))
            .collect();
        let root = sanitize(&mut refs, Ref::aabb, |r, b| *r = Ref::new(&b, r.tri()));
        stages.push(("root refs", ms(t0)));
        let t1 = std::time::Instant::now();
        let node = BinNode {
            cell: root,
            bounds: root,
            refs,
            depth: 0,
            budget,
        };
        let piece = b.binned_parallel(node);
        stages.push(("splits", ms(t1)));
        piece
    } else {
        let mut boxes = tris.boxes();
        let root = sanitize(&mut boxes, |b| *b, |b, p| *b = p);
        // The three axes in parallel, each written and sorted in parallel.
        let mut ev: Events = Default::default();
        ev.par_iter_mut()
            .enumerate()
            .for_each(|(k, list)| *list = root_events(&boxes, k));
        drop(boxes);
        stages.push(("root events", ms(t0)));
        let root = Work {
            node: 0,
            cell: root,
            depth: 0,
            n,
            budget,
            ev,
        };
        let t1 = std::time::Instant::now();
        let piece = b.subtree_parallel(root);
        stages.push(("splits", ms(t1)));
        piece
    };
    let max_depth = piece.depth() as u32;
    let mut pieces = SerialPieces::default();
    piece.add_serial(&mut pieces);
    let t2 = std::time::Instant::now();
    let (nodes, prims) = piece.assemble();
    stages.push(("assemble", ms(t2)));
    (FlatTree { nodes, prims }, max_depth, pieces)
}

/// The root cell of the triangles' boxes `items` (each read by `aabb`): the union of
/// the finite boxes (an order-preserving reduction: the serial fold's box, bit for bit),
/// a point at the origin where there are none. Triangles with a non-finite coordinate
/// can never pass the triangle test (their determinant is NaN or infinite); `set` gives
/// them a point box at the root's minimum.
pub(super) fn sanitize<T: Send + Sync>(
    items: &mut [T],
    aabb: impl Fn(&T) -> Aabb + Sync + Send,
    set: impl Fn(&mut T, Aabb) + Sync + Send,
) -> Aabb {
    let finite = |b: &Aabb| b.min.is_finite() && b.max.is_finite();
    // one pass for the union and whether any box is not finite (rare: the fix-up pass
    // below runs only then)
    let (root, any_bad) = items
        .par_iter()
        .map(|t| {
            let b = aabb(t);
            if finite(&b) {
                (b, false)
            } else {
                (Aabb::EMPTY, true)
            }
        })
        .reduce(
            || (Aabb::EMPTY, false),
            |(a, x), (b, y)| (a.union(&b), x | y),
        );
    let root = if root.is_empty() {
        Aabb::new(Vec3::ZERO, Vec3::ZERO)
    } else {
        root
    };
    if any_bad {
        items
            .par_iter_mut()
            .filter(|t| !finite(&aabb(t)))
            .for_each(|t| set(t, Aabb::new(root.min, root.min)));
    }
    root
}

pub(super) struct Builder<'a> {
    tris: &'a Triangles,
    prm: &'a KdTreeParams,
    depth_limit: u32,
    par: KdParallel,
}

impl Builder<'_> {
    fn split_of(&self, w: &Work, par: Parallelism) -> Option<Split> {
        let leaf = split_bar(&w.cell, w.n, w.depth, self.depth_limit, self.prm)?;
        find_split(w, self.prm, par, leaf)
    }

    /// The largest node built on bit sets ([`small`]; 0 for none).
    fn small_limit(&self) -> usize {
        self.prm.small_nodes.min(MAX_SMALL)
    }

    /// How the split work of a node of `n` references runs (chunks only for nodes that
    /// also get their own task, as `KdParallel` says; small nodes never, since
    /// [`Self::subtree`] builds them on bit sets, whatever `tasks_above` says).
    fn parallelism(&self, n: usize) -> Parallelism {
        if n <= self.par.tasks_above || n <= self.small_limit() {
            Parallelism::Serial
        } else if n > self.par.chunks_above {
            Parallelism::Chunks(self.par.chunk_len)
        } else {
            Parallelism::Tasks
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
            // zeroed pages, mapped in where a split first writes them: a filled array
            // was a serial pass over the triangle count for every fresh scratch (a
            // nested task's too)
            sc.side = bytemuck::zeroed_vec(self.tris.len());
            sc.slot = vec![0; self.tris.len()];
        }
        let r = f(&mut sc);
        sc.pool.clear();
        SCRATCH.set(sc);
        r
    }

    /// The subtree of `w` in pieces: big nodes split here, their two halves built by
    /// `rayon::join`; smaller ones built serially ([`Self::subtree`]). [`Piece::assemble`]
    /// then writes the pieces once, in the serial builder's order, so the result is the
    /// serial build's bit for bit (pieces, not arrays concatenated at every level: that
    /// copied every node once per parallel level).
    fn subtree_parallel(&self, mut w: Work) -> Piece {
        let par = self.parallelism(w.n);
        let split = if par == Parallelism::Serial {
            None
        } else {
            self.split_of(&w, par)
        };
        let Some(s) = split else {
            let t0 = std::time::Instant::now();
            let (nodes, prims, depth) = self.with_scratch(|sc| self.subtree(w, sc));
            return Piece::Serial {
                nodes,
                prims,
                depth,
                ms: t0.elapsed().as_secs_f64() * 1e3,
            };
        };
        let cell = w.cell;
        w.node = 0;
        // The scratch is released before the join: this thread may run the halves.
        let (left, right) = self.with_scratch(|sc| split_node(self.tris, w, &s, 1, sc, par));
        let halves = rayon::join(
            || self.subtree_parallel(left),
            || self.subtree_parallel(right),
        );
        Piece::split(&cell, s.axis, halves)
    }

    /// The subtree of a node of the binned levels: split by [`binned`] while it has more
    /// than `binned_above` references and a candidate beats a leaf, its halves built by
    /// `rayon::join`; then by the event builder ([`Self::subtree_parallel`]).
    fn binned_parallel(&self, node: BinNode) -> Piece {
        let n = node.refs.len();
        // (in parallel as a node of the sweep above `tasks_above` would be)
        let parallel = n > self.par.tasks_above;
        if n <= self.prm.binned_above {
            return self.subtree_parallel(binned::into_work(node, parallel));
        }
        let Some(leaf) = split_bar(&node.cell, n, node.depth, self.depth_limit, self.prm) else {
            // a leaf whatever its planes (the depth limit, a cell of zero area)
            return Piece::Serial {
                nodes: vec![leaf_node(&node.cell, 0, n as u32)],
                prims: node.refs.iter().map(Ref::tri).collect(),
                depth: node.depth,
                ms: 0.0,
            };
        };
        let Some(c) = binned::find_split(&node, self.prm, leaf, parallel) else {
            return self.subtree_parallel(binned::into_work(node, parallel));
        };
        let (cell, axis) = (node.cell, c.split.axis);
        let (left, right) = binned::split(self.tris, node, c, parallel);
        let halves = if parallel {
            rayon::join(
                || self.binned_parallel(left),
                || self.binned_parallel(right),
            )
        } else {
            (self.binned_parallel(left), self.binned_parallel(right))
        };
        Piece::split(&cell, axis, halves)
    }

    /// The subtree of `w` (whose `node` is ignored) built serially, root at index 0.
    fn subtree(&self, mut w: Work, scratch: &mut Scratch) -> (Vec<Node>, Vec<u32>, u32) {
        w.node = 0;
        let mut nodes = vec![Node::default()];
        let mut prims: Vec<u32> = Vec::new();
        let mut max_depth = 0u32;
        let mut stack = vec![w];
        let small = self.small_limit();
        while let Some(w) = stack.pop() {
            if w.n <= small {
                scratch.small.set_up(&w, &mut scratch.slot);
                let job = small::Job {
                    w: &w,
                    prm: self.prm,
                    depth_limit: self.depth_limit,
                    nodes: &mut nodes,
                    prims: &mut prims,
                };
                let d = small::subtree(&scratch.small, job);
                max_depth = max_depth.max(d);
                scratch.recycle(w.ev);
                continue;
            }
            match self.split_of(&w, Parallelism::Serial) {
                None => {
                    max_depth = max_depth.max(w.depth);
                    let first = prims.len() as u32;
                    prims.extend(
                        w.ev[0]
                            .iter()
                            .filter(|&&e| ev_kind(e) != END)
                            .map(|&e| ev_tri(e) as u32),
                    );
                    nodes[w.node as usize] = leaf_node(&w.cell, first, w.n as u32);
                    scratch.recycle(w.ev);
                }
                Some(s) => {
                    let first = nodes.len() as u32;
                    nodes.push(Node::default());
                    nodes.push(Node::default());
                    nodes[w.node as usize] = split_node_record(&w.cell, first, s.axis);
                    let (left, right) =
                        split_node(self.tris, w, &s, first, scratch, Parallelism::Serial);
                    stack.push(right);
                    stack.push(left);
                }
            }
        }
        (nodes, prims, max_depth)
    }
}

/// A subtree built by [`Builder::subtree_parallel`]: serially built arrays (root at
/// local index 0, an internal node's `first` a local index, a leaf's into `prims`), or
/// a split node and its two halves.
pub(super) enum Piece {
    Serial {
        nodes: Vec<Node>,
        prims: Vec<u32>,
        depth: u32,
        /// The wall time of its serial build (0 for a leaf made in place).
        ms: f64,
    },
    Split {
        /// The split node; its `first` is set when placed.
        root: Node,
        /// Nodes, references and depth of the whole piece.
        sizes: [usize; 3],
        halves: Box<[Piece; 2]>,
    },
}

impl Piece {
    /// A split node of cell `cell` on `axis` over its two built halves.
    fn split(cell: &Aabb, axis: usize, (left, right): (Piece, Piece)) -> Piece {
        Piece::Split {
            root: split_node_record(cell, 0, axis),
            sizes: [
                left.nodes() + right.nodes() + 1,
                left.prims() + right.prims(),
                left.depth().max(right.depth()),
            ],
            halves: Box::new([left, right]),
        }
    }

    fn nodes(&self) -> usize {
        match self {
            Piece::Serial { nodes, .. } => nodes.len(),
            Piece::Split { sizes, .. } => sizes[0],
        }
    }
    fn prims(&self) -> usize {
        match self {
            Piece::Serial { prims, .. } => prims.len(),
            Piece::Split { sizes, .. } => sizes[1],
        }
    }
    fn depth(&self) -> usize {
        match self {
            Piece::Serial { depth, .. } => *depth as usize,
            Piece::Split { sizes, .. } => sizes[2],
        }
    }

    /// Adds this piece's serially built pieces to `p`.
    fn add_serial(&self, p: &mut SerialPieces) {
        match self {
            Piece::Serial { ms, .. } => {
                p.count += 1;
                p.sum_ms += ms;
                p.largest_ms = p.largest_ms.max(*ms);
            }
            Piece::Split { halves, .. } => halves.iter().for_each(|h| h.add_serial(p)),
        }
    }

    /// The whole tree's arrays in the serial builder's depth-first order. They are
    /// written once, in parallel, into uninitialised arrays: a zeroed one was a serial
    /// fill of the whole tree (410 MB of nodes at 10^7 triangles) before the copy.
    fn assemble(self) -> (Vec<Node>, Vec<u32>) {
        let (n_nodes, n_prims) = (self.nodes(), self.prims());
        let mut nodes = Vec::<Node>::with_capacity(n_nodes);
        let mut prims = Vec::<u32>::with_capacity(n_prims);
        let (root, desc) = nodes.spare_capacity_mut()[..n_nodes]
            .split_first_mut()
            .expect("a tree has a root");
        self.place(root, desc, 1, &mut prims.spare_capacity_mut()[..n_prims], 0);
        // SAFETY: `place` writes every node and reference slot it is given (it asserts
        // that each serial piece fills its slice exactly), and the root's two slices
        // above are the whole of the first `n_nodes` and `n_prims`.
        unsafe {
            nodes.set_len(n_nodes);
            prims.set_len(n_prims);
        }
        (nodes, prims)
    }

    /// Writes this piece with its root in `root` and its other nodes in `desc`, which
    /// starts at global index `desc_at` (in the serial order, a subtree's root is
    /// placed by its parent, next to its sibling, and its descendants follow as one
    /// block: a split's two children first, then the left half's descendants, then the
    /// right's); its references go to `prims`, starting at global index `prims_at`.
    fn place(
        self,
        root: &mut MaybeUninit<Node>,
        desc: &mut [MaybeUninit<Node>],
        desc_at: u32,
        prims: &mut [MaybeUninit<u32>],
        prims_at: u32,
    ) {
        match self {
            Piece::Serial {
                nodes, prims: p, ..
            } => {
                // local k >= 1 sits at desc_at + k - 1
                let moved = |n: &Node| {
                    let mut n = *n;
                    match n.kind() {
                        NodeKind::Internal => n.first += desc_at - 1,
                        _ => n.first += prims_at,
                    }
                    n
                };
                assert!(
                    desc.len() + 1 == nodes.len() && prims.len() == p.len(),
                    "a serial piece fills its slots exactly"
                );
                root.write(moved(&nodes[0]));
                for (d, n) in desc.iter_mut().zip(&nodes[1..]) {
                    d.write(moved(n));
                }
                prims.write_copy_of_slice(&p);
            }
            Piece::Split {
                root: mut node,
                halves,
                ..
            } => {
                node.first = desc_at;
                root.write(node);
                let [left, right] = *halves;
                let (heads, rest) = desc.split_at_mut(2);
                let (lroot, rroot) = heads.split_at_mut(1);
                let (ldesc, rdesc) = rest.split_at_mut(left.nodes() - 1);
                let (lprims, rprims) = prims.split_at_mut(left.prims());
                let l_at = desc_at + 2;
                let r_at = l_at + ldesc.len() as u32;
                let rp_at = prims_at + lprims.len() as u32;
                rayon::join(
                    || left.place(&mut lroot[0], ldesc, l_at, lprims, prims_at),
                    || right.place(&mut rroot[0], rdesc, r_at, rprims, rp_at),
                );
            }
        }
    }
}
