//! SAH kd-tree with "perfect splits", built in O(n log n) after Wald & Havran (2006),
//! stored in the shared flat layout and traversed front to back with an explicit stack.
//!
//! # Build
//!
//! Every triangle reference in a node carries a box: the bounds of the part of the
//! triangle inside the node's cell. Per axis, each box gives a *start* and an *end*
//! event (or one *planar* event when the box is flat on that axis). The three event
//! lists are sorted once at the root, as `u64` keys `(position, kind, triangle)`, and
//! stay sorted through every split: the references that go to one side only keep their
//! events (a stable partition), and only the triangles that straddle the plane get new
//! events, from their triangle clipped to each child cell (Sutherland–Hodgman in f64,
//! bounds rounded outwards and padded). Those few events are sorted and merged in. One
//! sweep per axis and node evaluates the SAH at every event position, so a node costs
//! O(N) plus the sort of its straddlers, and the build O(n log n).
//!
//! Big nodes (more than [`KdTreeParams::binned_above`] references, 32,768 by default)
//! are split before any events exist, by binned SAH (`binned`): each keeps its
//! references as a list of triangles with their clipped boxes, its plane is the cheapest
//! of 257 evenly spaced candidates per axis over the references' bounds, with the exact
//! counts there (so the same budget, and the sweep's cost at those planes, except that
//! references flat in a candidate plane always go below it; nodes of
//! [`KdTreeParams::sampled_from`] references and more estimate the counts from every
//! 2nd, 4th or 8th and count the chosen plane exactly, falling back to all of them where
//! it would break the budget), and a split is one parallel pass
//! over the list, with the same clipping. So the root's 6n events are never sorted,
//! and every pass of the top levels runs in parallel chunks. Below the threshold (or
//! where no candidate beats a leaf) a node's events are made and sorted and the sweep
//! takes over. The tree differs from the swept one in those top planes, and so in the
//! subtrees under them (10^6 sphere SAH 91.355 → 91.370, dragon 80.586 → 80.543, CPU
//! rays within the noise; NOTES.md v37); `binned_above: usize::MAX` sweeps from the root.
//!
//! Small nodes (at most [`KdTreeParams::small_nodes`] references, 64 by default) build
//! their whole subtree on bit sets instead (after Zhou et al. 2008): their references'
//! clipped boxes are kept below them, not clipped again, so every candidate plane is one
//! of those boxes' bounds and the references left of, right of and in each plane are
//! 64-bit masks, made once per small node; below it, a node's SAH counts are popcounts
//! and its split two ANDs. The same cost, the same budget, so the bounds below hold. The
//! tree differs a little from the exact one (boxes that are not re-clipped are looser):
//! on the 2-core dev machine the build is 1.3-1.7x faster and CPU rays 0-3% slower
//! (NOTES.md v30); `small_nodes: 0` with `binned_above: usize::MAX` builds the exact
//! tree.
//!
//! Cost model (relative, per ray): `traversal_cost + intersect_cost * (P_L N_L + P_R N_R)`,
//! multiplied by `empty_bonus` when one side is empty (so empty space is cut off); a
//! leaf costs `intersect_cost * N`. Planar triangles in the split plane go to the side
//! with the lower cost (below the plane in the binned levels). A node becomes a leaf when splitting is not cheaper, when it has
//! `leaf_size` or fewer references, or at the depth limit.
//!
//! # Bounds
//!
//! Depth: at most `8 + 1.3 log2 n` (pbrt's limit; [`KdTreeParams::depth_limit`]).
//! References: at most `(1 + dup_budget) n` (default `4 n`). Every node carries a
//! budget of duplicates its subtree may still create; the root gets `dup_budget * n`.
//! A candidate plane whose straddling references (counted exactly, in the sweep as in
//! the binned levels)
//! exceed the node's budget is not considered, so the SAH terminates the node when no
//! affordable plane beats a leaf. A split that duplicates `d` references passes
//! `budget - d` on, shared by the children's reference counts (rounded down). So the
//! sum over the open nodes of `references + budget` never grows from its root value
//! `n + dup_budget * n`, and every leaf's references are at most its part of it.
//! With the depth bound, each level of the tree touches at most `4 n` references, so
//! the build is O(n log n) whatever the input (a fan of triangles sharing a vertex,
//! coincident copies, slivers).
//!
//! # Exactness
//!
//! The traversal tests every popped node's cell with [`ray_box`](crate::intersect::ray_box) against the current
//! best `t` (times [`T_MAX_SLACK`]), so it prunes only cells the ray cannot reach before
//! `best.t`; the hit order of [`Hit::better_than`](crate::intersect::Hit::better_than) does the rest. For that to equal brute
//! force, every point the triangle test accepts must lie in some leaf cell that
//! references the triangle, and the cell test must accept the ray there:
//!
//! * Clipped boxes are conservative: the triangle is clipped to the child cell grown by
//!   a pad of [`PAD_ULPS`] ulps of its largest coordinate, and the bounds (rounded
//!   outwards, padded again) are intersected with the triangle's own box and the cell.
//!   A box ending on the split plane goes below only, one starting on it above only:
//!   the closed cells share the plane, and `ray_box` accepts rays lying in a face plane.
//!   Below a small node a reference keeps its box from there, which still holds the
//!   triangle's part in every cell below, and goes to each side its box reaches by the
//!   same rule.
//! * The triangle test accepts some hits just outside the triangle's box: a ray with a
//!   zero y component running one ulp below a mesh edge that lies in a plane y = c is
//!   reported to hit the triangle above the edge, whose box starts at c. So every node
//!   stores its cell with the minimum moved [`BOX_MIN_ULPS`] ulps down. The maximum
//!   stays exact, so the split is still `nodes[first].max[axis]`. The build works on
//!   the true cells; the stored boxes are the only place these ulps appear.
//! * Children lie inside their parent (the below child keeps the parent's stored
//!   minimum, the above child's stored minimum is the split moved down, which is not
//!   below the parent's moved minimum), so a child's slab test never accepts a ray its
//!   parent rejects.
//! * Not covered (nor by any structure with exact boxes): the mirror case, a ray a few
//!   ulps *above* a triangle's box that the triangle test still accepts (none showed up
//!   in millions of test rays). Covering it would need the stored maximum moved up too,
//!   so the split would no longer be `nodes[first].max[axis]`.
//!
//! # Layout
//!
//! INTERNAL: `count = 2`, `tag` = split axis, children at `first` (below) and `first+1`
//! (above), the split at `nodes[first].max[axis]`. The above child's stored box starts
//! `BOX_MIN_ULPS` ulps below the split (see above), so the two children overlap by
//! those ulps. LEAF: `first`/`count` into `prims` (a triangle may be referenced by
//! several leaves; empty leaves have `count = 0`).
//! An empty scene is one empty leaf with a point box at the origin.
//!
//! # Modules
//!
//! `traverse` the stack traversal; `build` the builder (work list,
//! parallel subtrees, stored boxes); `chunked` the big nodes' passes cut into parallel
//! chunks; `events` the packed event key and its lists;
//! `binned` the top levels' binned SAH on reference lists;
//! `sah` the SAH sweep that picks a plane; `split` a node's split into its children
//! (which side each reference goes to); `clip` the clipped boxes of straddling
//! triangles; `small` the small nodes' subtrees on bit sets; `node_record` the nodes
//! both builders write; `work` the work item, plane and side they pass around.

mod bin_slots_avx2;
mod binned;
mod build;
mod chunked;
mod clip;
mod events;
mod node_record;
mod sah;
mod small;
mod split;
#[cfg(test)]
mod tests;
mod traverse;
mod work;

pub use traverse::{intersect_tree, intersect_tree_with, trace_tree};

use crate::geom::Triangles;
use crate::intersect::{Hit, Isect, MollerTrumbore, Ray, Watertight};
use crate::layout::{FlatTree, Promises, MAX_COUNT};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};
use std::time::Instant;

/// What the kd-tree promises to [`FlatTree::validate`].
pub const PROMISES: Promises = Promises {
    children_inside_parent: true,
    leaf_box_bounds_triangles: true,
};

/// Capacity of the fixed traversal stack. The stack never holds more than
/// `max_depth + 1` entries (each level leaves at most one far child behind, and a
/// popped internal node pushes two), and the build caps the depth at
/// [`MAX_DEPTH_LIMIT`], so this is always enough.
pub const STACK_SIZE: usize = 64;
/// Hard cap on the tree depth, whatever the parameters say.
pub const MAX_DEPTH_LIMIT: u32 = (STACK_SIZE - 2) as u32;
/// Pad of clipped reference boxes, in ulps of the triangle's largest coordinate
/// magnitude (covers the rounding of the clipping and of the triangle test near cell
/// boundaries; references only grow into cells within the pad).
pub const PAD_ULPS: f64 = 4.0;

/// Factor on the best `t` passed to `ray_box` as its `t_max`; found on the kd-tree, now
/// shared by every traversal (see [`crate::intersect::T_MAX_SLACK`]).
pub use crate::intersect::T_MAX_SLACK;

/// How many ulps below its cell minimum a node's stored box starts (module notes).
pub const BOX_MIN_ULPS: u32 = 4;

/// Largest triangle count: ids share a `u64` event key with a 32-bit position and a
/// 2-bit kind, and a leaf count must fit the layout.
pub const MAX_TRIANGLES: usize = if (MAX_COUNT as usize) < (1 << events::TRI_BITS) {
    MAX_COUNT as usize
} else {
    1 << events::TRI_BITS
};

/// Build parameters. Costs are relative to one visit of an internal node.
#[derive(Clone, Debug, PartialEq)]
pub struct KdTreeParams {
    /// Cost of visiting an internal node (default 1.0).
    pub traversal_cost: f32,
    /// Cost of one ray/triangle test (default 0.5). Measured, not guessed (NOTES.md
    /// v26): on the CPU a test costs about 0.75 of a node visit, and against 1.5 (the
    /// old default) 0.5 builds 20-25% faster, traces CPU rays as fast or up to 10% faster,
    /// and reads about the same bytes per ray on the GPU (fewer nodes, more triangles).
    pub intersect_cost: f32,
    /// Factor applied to the cost of a split with an empty side (default 0.9; it was
    /// 0.8). Measured (NOTES.md v43, `kd_build_time --empty-bonus 0.8,0.85,0.9,0.95
    /// --trace`): at 0.9 the dragon, the elephant and the 10^6 sphere have 20% fewer
    /// nodes and build 10% faster, and their CPU rays (primary, diffuse, shadow) run 0-7%
    /// faster than at 0.8; at 1.0 (no bonus) rays are up to 9% slower.
    pub empty_bonus: f32,
    /// Depth limit; `None` picks `8 + 1.3 * log2(n)`, at most `max_depth_cap`.
    pub max_depth: Option<u32>,
    /// Upper bound of the automatic depth limit (default 40).
    pub max_depth_cap: u32,
    /// Nodes with this many references or fewer become leaves (default 1).
    pub leaf_size: usize,
    /// Duplication budget: references beyond one per triangle that the whole tree may
    /// hold, as a multiple of the triangle count (default 3.0, so at most `4 n`
    /// references). See *Bounds* in the module docs.
    pub dup_budget: f32,
    /// Nodes with at most this many references (capped at 64) build their subtree on
    /// bit sets, their clipped boxes kept as they are below them (*Build* in the module
    /// docs; default 64; 0: never, and with `binned_above: usize::MAX`, the exact tree).
    /// On the 2-core dev machine, 64 builds
    /// the dragon 1.6x and the 10^6 sphere 1.35x faster, for CPU rays 0-3% slower
    /// (NOTES.md v30) and GPU rays (`gpu-cast:kdtree`, H200) 3-11% slower (v35).
    pub small_nodes: usize,
    /// Nodes with more references than this are split by binned SAH on reference lists
    /// (*Build* in the module docs; default 32,768; `usize::MAX`: never, every node by
    /// the event sweep). It changes the tree's top planes, not its bounds.
    pub binned_above: usize,
    /// Binned nodes with at least this many references estimate their planes' counts
    /// from a sample (every 2nd, 4th or 8th reference, at least 32,768 of them), then
    /// count the chosen plane exactly (*Build* in the module docs; default 2^16;
    /// `usize::MAX`: never). Below 2^16 nothing is sampled whatever it says.
    pub sampled_from: usize,
}

impl Default for KdTreeParams {
    fn default() -> Self {
        KdTreeParams {
            traversal_cost: 1.0,
            intersect_cost: 0.5,
            empty_bonus: 0.9,
            max_depth: None,
            max_depth_cap: 40,
            leaf_size: 1,
            dup_budget: 3.0,
            small_nodes: 64,
            binned_above: 1 << 15,
            sampled_from: 1 << 16,
        }
    }
}

impl KdTreeParams {
    /// The depth limit used for `n` triangles (never above [`MAX_DEPTH_LIMIT`]).
    pub fn depth_limit(&self, n: usize) -> u32 {
        let d = match self.max_depth {
            Some(d) => d,
            None => ((8.0 + 1.3 * (n.max(1) as f64).log2()) as u32).min(self.max_depth_cap),
        };
        d.min(MAX_DEPTH_LIMIT)
    }
}

/// Where the build runs in parallel. None of it changes the tree: every setting builds
/// the serial build's tree, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KdParallel {
    /// Nodes with more references are split on their own rayon task, their three axes
    /// and their straddlers' clipping as parallel tasks, and a binned node's passes run
    /// in parallel chunks (default 4,096; `usize::MAX`: serial). Smaller subtrees are
    /// built serially, many at once. At 16,384 (the old default) the dragon was 9 such
    /// subtrees, the largest 23 of its 170 ms on one thread, so 16 threads could not all
    /// be busy; at 4,096 it is 47, the largest 5 ms, and the 10^6 sphere's largest 5 ms
    /// in place of 22, at no cost on 2 threads (`kd_build_time` prints them; NOTES.md v43).
    pub tasks_above: usize,
    /// Nodes with more references (and more than `tasks_above`) also cut each axis'
    /// sweep, their classification and each axis' distribution into parallel chunks
    /// (`usize::MAX`: never). These are the top levels, whose serial passes would be the
    /// critical path at many threads. Default: never. On 2 cores the chunks make no
    /// difference beyond the noise (NOTES.md v29), and on the device machine's 16
    /// threads they lose (`kd_build_time --chunks-above max,131072`, three alternating
    /// builds: 10^6 366-486 ms against 429-461, 10^7 4,633-4,995 against 4,180-4,257;
    /// NOTES.md v35).
    pub chunks_above: usize,
    /// Events per chunk (default 32,768).
    pub chunk_len: usize,
}

impl Default for KdParallel {
    fn default() -> Self {
        KdParallel {
            tasks_above: 4_096,
            chunks_above: usize::MAX,
            chunk_len: 32_768,
        }
    }
}

/// The subtrees a build made serially, one rayon task each (below
/// [`KdParallel::tasks_above`]): how many, the sum of their wall times and the largest.
/// At many threads the largest is the build's tail, and the sum against the build's
/// CPU time says how much of the work ran outside them (the passes over big nodes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SerialPieces {
    pub count: usize,
    pub sum_ms: f64,
    pub largest_ms: f64,
}

/// A built kd-tree.
pub struct KdTree {
    tree: FlatTree,
    stats: BuildStats,
    max_depth: u32,
    pieces: SerialPieces,
}

impl KdTree {
    /// Builds with [`KdTreeParams::default`].
    pub fn build(tris: &Triangles) -> KdTree {
        Self::build_with(tris, &KdTreeParams::default())
    }

    /// Builds with the given parameters. Panics only for more than [`MAX_TRIANGLES`]
    /// triangles.
    pub fn build_with(tris: &Triangles, params: &KdTreeParams) -> KdTree {
        Self::build_parallel(tris, params, &KdParallel::default())
    }

    /// Builds with the given parameters and parallel settings (which do not change the
    /// tree: for timing them).
    pub fn build_parallel(tris: &Triangles, params: &KdTreeParams, par: &KdParallel) -> KdTree {
        let t0 = Instant::now();
        let mut stages = Vec::new();
        let (tree, max_depth, pieces) = build::build_timed(tris, params, par, &mut stages);
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut stats = BuildStats::from_tree(&tree, build_ms);
        stats.stages = stages;
        KdTree {
            tree,
            stats,
            max_depth,
            pieces,
        }
    }

    pub fn tree(&self) -> &FlatTree {
        &self.tree
    }
    /// The subtrees the build made serially ([`SerialPieces`]).
    pub fn serial_pieces(&self) -> &SerialPieces {
        &self.pieces
    }
    /// Depth of the deepest leaf (root = 0).
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }
    /// Traversal stack entries needed by [`intersect_tree`] on this tree
    /// (`max_depth + 1`); the GPU traversal sizes its stack from this.
    pub fn stack_size(&self) -> usize {
        self.max_depth as usize + 1
    }
}

impl Accel for KdTree {
    fn kind(&self) -> StructureKind {
        StructureKind::KdTree
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => intersect_tree_with::<MollerTrumbore>(&self.tree, tris, ray),
            Isect::Watertight => intersect_tree_with::<Watertight>(&self.tree, tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => trace_tree::<MollerTrumbore, true>(&self.tree, tris, ray),
            Isect::Watertight => trace_tree::<Watertight, true>(&self.tree, tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}
