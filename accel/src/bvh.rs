//! Binary BVH built with `obvhs` (PLOC, then parallel reinsertion and SAH leaf collapse),
//! in two rows:
//!
//! - [`Bvh`] (`bvh`): the obvhs tree converted into the shared flat layout and traversed
//!   here, front to back, with the shared `ray_box` / `test_triangle` tests. This is
//!   the layout the GPU traverses.
//! - [`BvhObvhs`] (`bvh-obvhs`): the same obvhs tree traversed by obvhs's own
//!   `Bvh2::ray_traverse_dynamic` (its node order, its slab test), with a leaf callback
//!   that applies our `test_triangle`. A CPU reference row; it has no flat layout.
//!
//! Conversion ([`flatten`]): INTERNAL nodes have two contiguous children, LEAF nodes
//! point into `prims`, which holds triangle ids (obvhs's `primitive_indices` mapped
//! back). Nodes are re-emitted depth first from the root, so every child index is
//! larger than its parent's. Boxes are recomputed from our own triangles (leaf: union
//! of its triangles' boxes, internal: union of its two children), so children lie
//! inside parents and leaves bound their triangles whatever obvhs's refits left.
//!
//! Degenerate input: PLOC merges mutual nearest neighbours only, so k primitives with
//! one box (coincident triangles, triangles at one point) merge about one pair per
//! pass: depth ~k and O(n*k) build time. Triangles with bit-identical boxes therefore
//! become one obvhs primitive ([`BoxGroups`]); they share a leaf, which may then hold
//! more than `max_prims_per_leaf` triangles (no tree could separate them anyway).
//! Nested boxes (scaled copies around one corner) still chain in PLOC; for those the
//! flat tree is limited to [`BvhParams::max_depth`] (at most [`STACK_SIZE`] = 64): an
//! obvhs subtree that would put a leaf deeper is replaced by a median split of its
//! triangles (halving the count per level: `ceil(log2(count / leaf_size))` levels).
//! The traversal stack then never needs more than 64 entries, on the CPU and the GPU.

use crate::geom::{Aabb, Triangles};
use crate::intersect::{
    ray_box, test_triangle, Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight, SLAB_GAMMA3,
};
use crate::layout::{FlatTree, Node, NodeKind, Promises};
use crate::stack::Stack;
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};
use crate::traverse::{traverse_ordered, BinaryNode, BinaryNodes};
use obvhs::bvh2::leaf_collapser::collapse;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::bvh2::Bvh2;
use obvhs::faststack::{HeapStack, StackStack};
use obvhs::ploc::PlocBuilder;
use obvhs::ray::RayHit;
use obvhs::BvhBuildParams;
use std::ops::ControlFlow;
use std::time::Instant;

/// Entries of the fixed traversal stack, and so the deepest flat tree [`Bvh`] builds.
/// The stack holds at most one entry per level of the current path: `depth` entries.
pub const STACK_SIZE: usize = 64;

/// What the BVH promises to [`FlatTree::validate`].
pub const PROMISES: Promises = Promises {
    children_inside_parent: true,
    leaf_box_bounds_triangles: true,
};

/// The two documented build presets (`BvhParams::fast()`, `BvhParams::quality()`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BvhPreset {
    /// A linear BVH over Morton codes ([`crate::bvh_morton`]) with obvhs's SAH leaf
    /// collapse (leaves of up to 4 triangles, traversal cost 3), all in parallel:
    /// builds at Embree's rate or above (NOTES.md v24), traces slower than `quality`.
    Fast,
    /// Today's tree: PLOC search distance 14, reinsertion before and after collapse.
    /// Slower to build, cheaper to trace.
    Quality,
}

impl BvhPreset {
    pub const ALL: [BvhPreset; 2] = [BvhPreset::Fast, BvhPreset::Quality];
    pub fn name(&self) -> &'static str {
        match self {
            BvhPreset::Fast => "fast",
            BvhPreset::Quality => "quality",
        }
    }
}

/// Build parameters shared by [`Bvh`] and [`BvhObvhs`].
#[derive(Clone, Copy, Debug)]
pub struct BvhParams {
    /// obvhs settings. `pre_split` is ignored: split references are clipped boxes,
    /// and an f32 hit point can fall a rounding error outside its clipped leaf, which
    /// would break exactness. Both presets lower `max_prims_per_leaf` from obvhs's 8 to
    /// 4: small leaves suit a one-thread-per-ray GPU traversal, and the SAH collapse
    /// (traversal cost 3) still merges leaves where that pays.
    pub build: BvhBuildParams,
    /// Deepest leaf of the flat tree (root at depth 0), clamped to `1..=STACK_SIZE`.
    /// Deeper obvhs subtrees are rebuilt by median splits (module docs). If a balanced
    /// tree over all triangles needs more levels than this (possible only for values
    /// under 32), it gets them. Default 64. Does not apply to [`BvhObvhs`].
    pub max_depth: u32,
    /// How the binary tree is built before the collapse. [`BvhObvhs`] always uses
    /// PLOC.
    pub hierarchy: Hierarchy,
}

/// The binary tree's builder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hierarchy {
    /// obvhs's PLOC (with its reinsertion and collapse as `build` says).
    Ploc,
    /// A linear BVH over 30-bit Morton codes ([`crate::bvh_morton`]); of `build` only
    /// `max_prims_per_leaf` and `collapse_traversal_cost` apply (the SAH collapse).
    Morton,
}

impl BvhParams {
    pub fn preset(p: BvhPreset) -> BvhParams {
        let (build, hierarchy) = match p {
            // Morton codes instead of PLOC, with obvhs's leaf collapse
            BvhPreset::Fast => (
                BvhBuildParams {
                    max_prims_per_leaf: 4,
                    collapse_traversal_cost: 3.0,
                    ..BvhBuildParams::fastest_build()
                },
                Hierarchy::Morton,
            ),
            // `medium_build` (obvhs: "around the same build time as Embree but
            // faster traversal"; search distance 14, reinsertion 5% then 10%).
            BvhPreset::Quality => (
                BvhBuildParams {
                    max_prims_per_leaf: 4,
                    ..BvhBuildParams::medium_build()
                },
                Hierarchy::Ploc,
            ),
        };
        BvhParams {
            build,
            max_depth: STACK_SIZE as u32,
            hierarchy,
        }
    }
    pub fn fast() -> BvhParams {
        BvhParams::preset(BvhPreset::Fast)
    }
    pub fn quality() -> BvhParams {
        BvhParams::preset(BvhPreset::Quality)
    }
}

/// The preset `bvh` and `bvh-obvhs` (and so `cpu-cast:bvh`, `gpu-cast:bvh`) build.
pub const DEFAULT_PRESET: BvhPreset = BvhPreset::Quality;

impl Default for BvhParams {
    fn default() -> Self {
        BvhParams::preset(DEFAULT_PRESET)
    }
}

use crate::box_groups::distinct_boxes;
use crate::bvh_flatten::{balanced_levels, median_partition, DepthCap};
pub use crate::obvhs_tree::{BoxGroups, ObvhsTree};

/// obvhs reads our triangle boxes as they are (no converted copy).
impl obvhs::Boundable for Aabb {
    #[inline(always)]
    fn aabb(&self) -> obvhs::aabb::Aabb {
        obvhs::aabb::Aabb::new(self.min.into(), self.max.into())
    }
}

/// Wall time of each build stage, appended to a list as `(stage, ms)`.
struct StageClock<'a> {
    out: &'a mut Vec<(&'static str, f64)>,
    t: Instant,
}

impl StageClock<'_> {
    fn lap(&mut self, stage: &'static str) {
        let now = Instant::now();
        self.out
            .push((stage, now.duration_since(self.t).as_secs_f64() * 1e3));
        self.t = now;
    }
}

/// Builds obvhs's BVH2 over the distinct triangle boxes: PLOC, reinsertion, leaf
/// collapse, reinsertion again (what `obvhs::bvh2::builder::build_bvh2_from_tris`
/// does without pre-splits, minus its debug-build validation pass). obvhs runs with
/// its `parallel` feature (rayon in PLOC and its radix sort).
pub fn build_obvhs(tris: &Triangles, params: &BvhBuildParams) -> ObvhsTree {
    build_obvhs_timed(tris, params, &mut Vec::new()).0
}

/// Below this many triangles obvhs runs on a one-thread rayon pool: its parallel
/// stages each wake the other workers, which on a loaded machine costs milliseconds
/// per stage (12-27 ms for the 32-triangle Cornell box on the shared 2-core machine)
/// for microseconds of work.
const SERIAL_OBVHS_BELOW: usize = 16_384;

/// [`build_obvhs`], appending each stage's wall time to `stages`; also returns the box
/// of each obvhs primitive (the flattening's leaf boxes are their unions).
pub fn build_obvhs_timed(
    tris: &Triangles,
    params: &BvhBuildParams,
    stages: &mut Vec<(&'static str, f64)>,
) -> (ObvhsTree, Vec<Aabb>) {
    // One pool for the process: its thread is spawned once, and each build costs one
    // hand-over instead of a wake-up per parallel stage.
    static ONE_THREAD: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    if tris.len() < SERIAL_OBVHS_BELOW {
        let pool = ONE_THREAD.get_or_init(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .thread_name(|_| "obvhs-small".into())
                .build()
                .ok()
        });
        if let Some(pool) = pool {
            return pool.install(|| build_obvhs_stages(tris, params, stages));
        }
    }
    build_obvhs_stages(tris, params, stages)
}

fn build_obvhs_stages(
    tris: &Triangles,
    params: &BvhBuildParams,
    stages: &mut Vec<(&'static str, f64)>,
) -> (ObvhsTree, Vec<Aabb>) {
    if tris.is_empty() {
        let tree = ObvhsTree {
            bvh: Bvh2::default(),
            groups: None,
        };
        return (tree, Vec::new());
    }
    let mut clock = StageClock {
        out: stages,
        t: Instant::now(),
    };
    use rayon::prelude::*;
    let (boxes, groups) = distinct_boxes(tris);
    // With a NaN coordinate the union's result depends on the order (glam's `min`
    // keeps its right operand when a compare fails): then serially, else in parallel
    // (`min`/`max` of numbers are exact, so any order gives the same box but for the
    // sign of a zero, which `is_finite` and `area` below do not see).
    let nan = |b: &Aabb| b.min.is_nan() || b.max.is_nan();
    let scene = if boxes.par_iter().any(nan) {
        boxes.iter().fold(Aabb::EMPTY, |s, b| s.union(b))
    } else {
        boxes
            .par_iter()
            .copied()
            .reduce(|| Aabb::EMPTY, |s, b| s.union(&b))
    };
    let indices: Vec<u32> = (0..boxes.len() as u32).into_par_iter().collect();
    clock.lap("boxes");
    let mut bvh = PlocBuilder::with_capacity(boxes.len()).build(
        params.ploc_search_distance,
        &boxes,
        indices,
        params.sort_precision,
        params.search_depth_threshold,
    );
    clock.lap("ploc");
    // Reinsertion sorts by area differences with `partial_cmp().unwrap()`: with areas
    // that overflow f32 (or non-finite input) that would panic, so skip it there.
    let areas_finite =
        scene.min.is_finite() && scene.max.is_finite() && scene.area() < f32::MAX / 64.0;
    let ratio = if areas_finite {
        params.reinsertion_batch_ratio
    } else {
        0.0
    };
    let mut reinsertion = ReinsertionOptimizer::default();
    if ratio > 0.0 {
        reinsertion.run(&mut bvh, ratio, None);
        clock.lap("reinsertion");
    }
    // PLOC's leaves hold one primitive: with `max_prims_per_leaf` 1 there is
    // nothing to collapse.
    if params.max_prims_per_leaf > 1 {
        collapse(
            &mut bvh,
            params.max_prims_per_leaf.min(255),
            params.collapse_traversal_cost,
        );
        clock.lap("collapse");
    }
    let ratio2 = ratio * params.post_collapse_reinsertion_batch_ratio_multiplier;
    if ratio2 > 0.0 {
        reinsertion.run(&mut bvh, ratio2, None);
        clock.lap("reinsertion 2");
    }
    (ObvhsTree { bvh, groups }, boxes)
}

enum Task {
    /// Copy obvhs node `src` into flat slot `dst`.
    Src { src: u32, dst: u32, depth: u32 },
    /// Median-split the ids `scratch[lo..hi]` into flat slot `dst`.
    Split {
        lo: u32,
        hi: u32,
        dst: u32,
        depth: u32,
    },
}

/// Converts an obvhs tree into the shared flat layout. With `depth_cap`, subtrees that
/// would put a leaf deeper are rebuilt by median splits into leaves of at most
/// `split_leaf` triangles (`None`: the tree is copied as it is). Returns the tree and
/// its deepest leaf depth.
pub fn flatten(
    t: &ObvhsTree,
    tris: &Triangles,
    depth_cap: Option<u32>,
    split_leaf: u32,
) -> (FlatTree, u32) {
    let mut tree = FlatTree::default();
    let bvh = &t.bvh;
    if bvh.nodes.is_empty() || tris.is_empty() {
        return (tree, 0);
    }
    let split_leaf = split_leaf.max(1);
    let sizes = crate::bvh_flatten::sizes(t, None);
    let (height, count) = (&sizes.height, &sizes.tris);
    // Feasible at the root by construction: a balanced tree always fits.
    let cap = depth_cap
        .map(|c| c.max(balanced_levels(count[0], split_leaf)))
        .unwrap_or(u32::MAX);

    // Slot reserved for a node, overwritten when the node is emitted.
    let reserved_slot = Node::new(&Aabb::EMPTY, NodeKind::Leaf, 0, 0, 0);
    tree.nodes.push(reserved_slot);
    tree.prims.reserve(tris.len());
    let mut scratch: Vec<u32> = Vec::new();
    let mut max_depth = 0u32;
    let mut stack = vec![Task::Src {
        src: 0,
        dst: 0,
        depth: 0,
    }];

    // Appends the triangles of obvhs leaf `n` to `out`.
    let leaf_triangles = |n: &Bvh2Node, out: &mut Vec<u32>| {
        let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
        for &p in &bvh.primitive_indices[slots] {
            t.for_each_triangle(p, |id| out.push(id));
        }
    };
    // Leaf over `tree.prims[first..]`, boxed by its own triangles.
    let finish_leaf = |tree: &mut FlatTree, dst: u32, first: usize| {
        let mut b = Aabb::EMPTY;
        for &id in &tree.prims[first..] {
            b = b.union(&tris.bounds_of(id as usize));
        }
        let count = (tree.prims.len() - first) as u32;
        tree.nodes[dst as usize] = Node::new(&b, NodeKind::Leaf, first as u32, count, 0);
    };
    // Box left empty here, filled by the bottom-up pass below.
    let emit_internal = |tree: &mut FlatTree, dst: u32| -> u32 {
        let first = tree.nodes.len() as u32;
        tree.nodes[dst as usize] = Node::new(&Aabb::EMPTY, NodeKind::Internal, first, 2, 0);
        tree.nodes.push(reserved_slot);
        tree.nodes.push(reserved_slot);
        first
    };

    while let Some(task) = stack.pop() {
        match task {
            Task::Src { src, dst, depth } => {
                let n = &bvh.nodes[src as usize];
                if n.is_leaf() {
                    max_depth = max_depth.max(depth);
                    let first = tree.prims.len();
                    leaf_triangles(n, &mut tree.prims);
                    finish_leaf(&mut tree, dst, first);
                    continue;
                }
                let (a, b) = (n.first_index, n.first_index + 1);
                let fits = depth + height[src as usize] <= cap;
                let feasible =
                    |c: u32| depth + 1 + balanced_levels(count[c as usize], split_leaf) <= cap;
                if fits || (feasible(a) && feasible(b)) {
                    let first = emit_internal(&mut tree, dst);
                    // Right pushed first so the left subtree is emitted right after.
                    stack.push(Task::Src {
                        src: b,
                        dst: first + 1,
                        depth: depth + 1,
                    });
                    stack.push(Task::Src {
                        src: a,
                        dst: first,
                        depth: depth + 1,
                    });
                } else {
                    // Gather the subtree's triangles and split them by median instead.
                    let lo = scratch.len() as u32;
                    let mut sub = vec![src];
                    while let Some(i) = sub.pop() {
                        let m = &bvh.nodes[i as usize];
                        if m.is_leaf() {
                            leaf_triangles(m, &mut scratch);
                        } else {
                            sub.push(m.first_index);
                            sub.push(m.first_index + 1);
                        }
                    }
                    stack.push(Task::Split {
                        lo,
                        hi: scratch.len() as u32,
                        dst,
                        depth,
                    });
                }
            }
            Task::Split { lo, hi, dst, depth } => {
                let ids = &mut scratch[lo as usize..hi as usize];
                if ids.len() as u32 <= split_leaf {
                    max_depth = max_depth.max(depth);
                    let first = tree.prims.len();
                    tree.prims.extend_from_slice(ids);
                    finish_leaf(&mut tree, dst, first);
                    continue;
                }
                let half = median_partition(tris, ids);
                let first = emit_internal(&mut tree, dst);
                let mid = lo + half as u32;
                stack.push(Task::Split {
                    lo: mid,
                    hi,
                    dst: first + 1,
                    depth: depth + 1,
                });
                stack.push(Task::Split {
                    lo,
                    hi: mid,
                    dst: first,
                    depth: depth + 1,
                });
            }
        }
    }

    // Children come after parents, so one reverse sweep makes every internal box the
    // union of its children's.
    for i in (0..tree.nodes.len()).rev() {
        let n = tree.nodes[i];
        if n.kind() == NodeKind::Internal {
            let f = n.first as usize;
            let b = tree.nodes[f].bounds().union(&tree.nodes[f + 1].bounds());
            tree.nodes[i].min = b.min.to_array();
            tree.nodes[i].max = b.max.to_array();
        }
    }
    (tree, max_depth)
}

/// The obvhs BVH2 in the shared flat layout, with its own front-to-back traversal.
pub struct Bvh {
    tree: FlatTree,
    depth: u32,
    stats: BuildStats,
}

impl Bvh {
    pub fn build(tris: &Triangles) -> Bvh {
        Bvh::build_with(tris, &BvhParams::default())
    }

    pub fn build_with(tris: &Triangles, params: &BvhParams) -> Bvh {
        let t0 = Instant::now();
        let mut stages = Vec::new();
        // With no reinsertion after the leaf collapse (the fast preset), the collapse is
        // decided in the flattening's sizes pass (`bvh_flatten::Collapse`; for the Morton
        // hierarchy, by the builder as it builds), which gives obvhs's collapsed tree
        // without obvhs's serial compaction of its arrays.
        let b = &params.build;
        let late_collapse = b.max_prims_per_leaf > 1
            && (params.hierarchy == Hierarchy::Morton
                || b.reinsertion_batch_ratio * b.post_collapse_reinsertion_batch_ratio_multiplier
                    == 0.0);
        let mut obvhs_params = params.build;
        if late_collapse {
            obvhs_params.max_prims_per_leaf = 1;
        }
        let merge = late_collapse.then(|| crate::bvh_flatten::Collapse {
            max_prims: b.max_prims_per_leaf.min(255),
            traversal_cost: b.collapse_traversal_cost,
        });
        let (obvhs, boxes, sizes) = match params.hierarchy {
            Hierarchy::Ploc => {
                let (obvhs, boxes) = build_obvhs_timed(tris, &obvhs_params, &mut stages);
                let t1 = Instant::now();
                let sizes = crate::bvh_flatten::sizes(&obvhs, merge);
                stages.push((
                    if merge.is_some() {
                        "sizes+collapse"
                    } else {
                        "sizes"
                    },
                    t1.elapsed().as_secs_f64() * 1e3,
                ));
                (obvhs, boxes, sizes)
            }
            Hierarchy::Morton => {
                let t = Instant::now();
                let boxes = tris.boxes();
                let t1 = Instant::now();
                stages.push(("boxes", (t1 - t).as_secs_f64() * 1e3));
                // the sizes pass (and the collapse) on the builder's way back up
                let (bvh, sizes) = crate::bvh_morton::build_sized(&boxes, merge);
                stages.push(("morton+sizes", t1.elapsed().as_secs_f64() * 1e3));
                (ObvhsTree { bvh, groups: None }, boxes, sizes)
            }
        };
        let cap = params.max_depth.clamp(1, STACK_SIZE as u32);
        let split_leaf = params.build.max_prims_per_leaf.clamp(1, 255);
        let t2 = Instant::now();
        let cap = DepthCap {
            depth: cap,
            split_leaf,
        };
        let (tree, depth) =
            crate::bvh_flatten::flatten_parallel(&obvhs, tris, &boxes, &sizes, Some(cap));
        stages.push(("flatten", t2.elapsed().as_secs_f64() * 1e3));
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        // Holds by construction: median-split levels are at most 32 for u32 counts.
        debug_assert!(
            depth as usize <= STACK_SIZE,
            "flat BVH depth {depth} exceeds the traversal stack"
        );
        let mut stats = BuildStats::from_tree(&tree, build_ms);
        stats.stages = stages;
        Bvh { tree, depth, stats }
    }

    /// Deepest leaf (root at depth 0); at most [`STACK_SIZE`].
    pub fn max_depth(&self) -> u32 {
        self.depth
    }

    pub fn tree(&self) -> &FlatTree {
        &self.tree
    }

    /// Stack traversal, nearer child first. A node is skipped only when `ray_box`
    /// with `t_max = prune_t(best.t)` rejects it, so the result equals brute force.
    pub fn intersect_flat(&self, tris: &Triangles, ray: &Ray) -> Hit {
        self.intersect_flat_with::<MollerTrumbore>(tris, ray)
    }

    /// [`Bvh::intersect_flat`] with the chosen triangle test.
    pub fn intersect_flat_with<T: TriangleTest>(&self, tris: &Triangles, ray: &Ray) -> Hit {
        self.trace_flat::<T, false>(tris, ray)
    }

    /// The traversal of [`Bvh::intersect_flat`]; with `ANY`, it returns at the first
    /// hit in the ray's range (occlusion).
    pub fn trace_flat<T: TriangleTest, const ANY: bool>(&self, tris: &Triangles, ray: &Ray) -> Hit {
        let test = T::for_ray(ray);
        let mut best = Hit::start(ray);
        let mut stack = [(0u32, 0.0f32); STACK_SIZE];
        traverse_ordered(
            &self.tree,
            &mut stack,
            &mut best,
            |n: &Node, t_max| ray_box(ray, n.bmin(), n.bmax(), t_max),
            |slots, best| {
                for &id in &self.tree.prims[slots] {
                    test.test(tris, id, ray, best);
                    if ANY && best.is_hit() {
                        return ControlFlow::Break(());
                    }
                }
                ControlFlow::Continue(())
            },
        );
        best.or_none()
    }
}

/// A flat BVH (INTERNAL and LEAF nodes: `bvh`'s tree, the LBVH's) as
/// [`traverse_ordered`] sees it: INTERNAL nodes have two children.
impl BinaryNodes for FlatTree {
    type Node = Node;
    #[inline(always)]
    fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    #[inline(always)]
    fn node(n: &Node) -> BinaryNode {
        let first = n.first as usize;
        if n.kind() == NodeKind::Internal {
            BinaryNode::Internal { first }
        } else {
            BinaryNode::Leaf(first..first + n.count() as usize)
        }
    }
}

impl Accel for Bvh {
    fn kind(&self) -> StructureKind {
        StructureKind::Bvh
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.intersect_flat_with::<MollerTrumbore>(tris, ray),
            Isect::Watertight => self.intersect_flat_with::<Watertight>(tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.trace_flat::<MollerTrumbore, true>(tris, ray),
            Isect::Watertight => self.trace_flat::<Watertight, true>(tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

/// The obvhs BVH2 traversed by obvhs itself (CPU reference row).
pub struct BvhObvhs {
    tree: ObvhsTree,
    depth: u32,
    stats: BuildStats,
}

impl BvhObvhs {
    pub fn build(tris: &Triangles) -> BvhObvhs {
        BvhObvhs::build_with(tris, &BvhParams::default())
    }

    /// Uses `params.build`; `max_depth` does not apply (obvhs's tree is kept as is).
    /// Stats are those of the tree copied into the flat layout (not timed).
    pub fn build_with(tris: &Triangles, params: &BvhParams) -> BvhObvhs {
        let t0 = Instant::now();
        let mut stages = Vec::new();
        let (tree, boxes) = build_obvhs_timed(tris, &params.build, &mut stages);
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        // the serial conversion's tree (`parallel_flatten_is_the_serial_one`), in parallel:
        // serially it took about 1 s of untimed wall time at 10^7 triangles
        let sizes = crate::bvh_flatten::sizes(&tree, None);
        let (flat, depth) = crate::bvh_flatten::flatten_parallel(&tree, tris, &boxes, &sizes, None);
        let mut stats = BuildStats::from_tree(&flat, build_ms);
        stats.stages = stages;
        BvhObvhs { tree, depth, stats }
    }

    /// True deepest leaf of obvhs's tree (`Bvh2::max_depth` is only a stack-size hint).
    pub fn max_depth(&self) -> u32 {
        self.depth
    }

    pub fn obvhs(&self) -> &ObvhsTree {
        &self.tree
    }

    /// obvhs's traversal with our triangle test in the leaf callback. The callback
    /// sets obvhs's `tmax` just above `best.t * (1 + 2*gamma3)`, so obvhs (which keeps
    /// a node when `entry < tmax`) keeps what `ray_box(.., best.t)` keeps, ties
    /// included. What differs from the `bvh` row is obvhs's own slab test: it has no
    /// rounding padding on the exit distance, so a ray grazing a box face within an
    /// ulp or so could in principle lose a hit there; none showed in the tests.
    pub fn intersect_obvhs(&self, tris: &Triangles, ray: &Ray) -> Hit {
        self.trace_obvhs::<false>(tris, ray)
    }

    /// obvhs's traversal of [`BvhObvhs::intersect_obvhs`]; with `ANY`, the leaf
    /// callback stops it at the first hit in the ray's range (occlusion).
    pub fn trace_obvhs<const ANY: bool>(&self, tris: &Triangles, ray: &Ray) -> Hit {
        let mut best = Hit::start(ray);
        let bvh = &self.tree.bvh;
        if bvh.nodes.is_empty() {
            return Hit::NONE;
        }
        // Built field by field: `obvhs::ray::Ray::new` clamps 1/dir to 1/EPSILON for
        // small components, which would not be the ray our box test sees.
        let oray = obvhs::ray::Ray {
            origin: ray.origin.into(),
            direction: ray.dir.into(),
            inv_direction: ray.inv_dir.into(),
            tmin: 0.0,
            // what the leaf callback sets after a hit; +inf for a camera ray
            tmax: (best.t * (1.0 + 2.0 * SLAB_GAMMA3)).next_up(),
        };
        let mut leaf = |node: &Bvh2Node, r: &mut obvhs::ray::Ray, _: &mut RayHit| {
            for p in node.first_index..node.first_index + node.prim_count {
                let prim = bvh.primitive_indices[p as usize];
                self.tree
                    .for_each_triangle(prim, |id| test_triangle(tris, id, ray, &mut best));
            }
            r.tmax = (best.t * (1.0 + 2.0 * SLAB_GAMMA3)).next_up();
            !(ANY && best.is_hit())
        };
        let mut hit = RayHit::none();
        // obvhs's traversal pushes at most one entry per level, `depth` in all. Its
        // StackStack<_, N> keeps N - 1 entries and then overwrites the top one, so it
        // is only used when the tree fits; deeper (degenerate) trees get a heap stack
        // per call.
        if (self.depth as usize) < STACK_SIZE {
            let mut stack = StackStack::<u32, STACK_SIZE>::default();
            bvh.ray_traverse_dynamic(&mut stack, oray, &mut hit, &mut leaf);
        } else {
            let mut stack = HeapStack::<u32>::new_with_capacity(self.depth as usize + 1);
            bvh.ray_traverse_dynamic(&mut stack, oray, &mut hit, &mut leaf);
        }
        best.or_none()
    }
}

impl BvhObvhs {
    /// Our stack traversal over obvhs's own nodes (nearer child first), with the
    /// conservative `ray_box` (Ize 2013: padded exit distance, zero direction
    /// components handled) instead of obvhs's slab test, and the chosen triangle test.
    pub fn intersect_robust<T: TriangleTest>(&self, tris: &Triangles, ray: &Ray) -> Hit {
        self.trace_robust::<T, false>(tris, ray)
    }

    /// [`BvhObvhs::intersect_robust`]; with `ANY`, it returns at the first hit in the
    /// ray's range (occlusion).
    pub fn trace_robust<T: TriangleTest, const ANY: bool>(
        &self,
        tris: &Triangles,
        ray: &Ray,
    ) -> Hit {
        // A fixed stack where the tree fits it (one entry per level), else the heap.
        if (self.depth as usize) < STACK_SIZE {
            let mut stack = [(0u32, 0.0f32); STACK_SIZE];
            self.robust_with_stack::<T, _, ANY>(tris, ray, &mut stack)
        } else {
            let mut stack: Vec<(u32, f32)> = Vec::with_capacity(self.depth as usize + 1);
            self.robust_with_stack::<T, _, ANY>(tris, ray, &mut stack)
        }
    }

    fn robust_with_stack<T: TriangleTest, S: Stack<(u32, f32)>, const ANY: bool>(
        &self,
        tris: &Triangles,
        ray: &Ray,
        stack: &mut S,
    ) -> Hit {
        let test = T::for_ray(ray);
        let mut best = Hit::start(ray);
        let tree = &self.tree;
        traverse_ordered(
            tree,
            stack,
            &mut best,
            |n: &Bvh2Node, t_max| {
                let b = n.aabb();
                ray_box(ray, glam::Vec3::from(b.min), glam::Vec3::from(b.max), t_max)
            },
            |slots, best| {
                for &prim in &tree.bvh.primitive_indices[slots] {
                    tree.for_each_triangle(prim, |id| test.test(tris, id, ray, best));
                    if ANY && best.is_hit() {
                        return ControlFlow::Break(());
                    }
                }
                ControlFlow::Continue(())
            },
        );
        best.or_none()
    }
}

/// obvhs's BVH2 as [`traverse_ordered`] sees it: an inner node's children are
/// `first_index` and the next, a leaf's slots index `primitive_indices`.
impl BinaryNodes for ObvhsTree {
    type Node = Bvh2Node;
    #[inline(always)]
    fn nodes(&self) -> &[Bvh2Node] {
        &self.bvh.nodes
    }
    #[inline(always)]
    fn node(n: &Bvh2Node) -> BinaryNode {
        let first = n.first_index as usize;
        if n.is_leaf() {
            BinaryNode::Leaf(first..first + n.prim_count as usize)
        } else {
            BinaryNode::Internal { first }
        }
    }
}

impl Accel for BvhObvhs {
    fn kind(&self) -> StructureKind {
        StructureKind::BvhObvhs
    }
    /// Möller–Trumbore: obvhs's own traversal ([`BvhObvhs::intersect_obvhs`]).
    /// Watertight: the robust traversal ([`BvhObvhs::intersect_robust`]) over the same
    /// obvhs tree, since obvhs's slab test is not conservative.
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.intersect_obvhs(tris, ray),
            Isect::Watertight => self.intersect_robust::<Watertight>(tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.trace_obvhs::<true>(tris, ray),
            Isect::Watertight => self.trace_robust::<Watertight, true>(tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        None
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brute::intersect_all;
    use crate::test_util::{uv_sphere, Quads};
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn soup(rng: &mut ChaCha8Rng, n: usize, extent: f32, size: f32) -> Triangles {
        let mut v = Vec::with_capacity(3 * n);
        for _ in 0..n {
            let c = Vec3::new(
                rng.gen_range(-extent..extent),
                rng.gen_range(-extent..extent),
                rng.gen_range(-extent..extent),
            );
            for _ in 0..3 {
                let p = c + Vec3::new(
                    rng.gen_range(-size..size),
                    rng.gen_range(-size..size),
                    rng.gen_range(-size..size),
                );
                v.push([p.x, p.y, p.z, 0.0]);
            }
        }
        Triangles { v }
    }

    /// Rays from outside (aimed into the box) and inside the bounds, about a quarter
    /// of them with one or two direction components exactly zero (some `-0.0`).
    /// On a zeroed axis the origin coordinate is kept off every vertex coordinate of
    /// `tris`: an origin on a box plane with a zero component is the known `ray_box`
    /// NaN case (see `zero_dir_origin_on_min_plane`), not a traversal property.
    fn rays(rng: &mut ChaCha8Rng, tris: &Triangles, b: &Aabb, n: usize) -> Vec<Ray> {
        let planes: [std::collections::HashSet<u32>; 3] =
            std::array::from_fn(|k| tris.v.iter().map(|p| p[k].to_bits()).collect());
        let c = b.center();
        let e = b.extent().max(Vec3::splat(1e-3));
        let radius = e.length();
        let mut out = Vec::with_capacity(n);
        let rnd = |rng: &mut ChaCha8Rng| {
            Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            )
        };
        while out.len() < n {
            let inside = rng.gen_bool(0.5);
            let origin = if inside {
                c + 0.5 * e * rnd(rng)
            } else {
                c + 1.5 * radius * rnd(rng).normalize_or(Vec3::X)
            };
            let target = c + 0.5 * e * rnd(rng);
            let mut dir = if inside { rnd(rng) } else { target - origin };
            if rng.gen_bool(0.25) {
                let k = rng.gen_range(0..3);
                dir[k] = if rng.gen_bool(0.5) { 0.0 } else { -0.0 };
                if rng.gen_bool(0.3) {
                    dir[(k + 1) % 3] = 0.0;
                }
            }
            let on_plane =
                (0..3).any(|k| dir[k] == 0.0 && planes[k].contains(&origin[k].to_bits()));
            if dir == Vec3::ZERO || on_plane {
                continue;
            }
            out.push(Ray::new(origin, dir));
        }
        out
    }

    /// obvhs's own boxes (used as they are by the `bvh-obvhs` row): every child box
    /// inside its parent's, every leaf box containing its triangles' boxes.
    fn obvhs_boxes_nest(t: &ObvhsTree, tris: &Triangles) {
        let nodes = &t.bvh.nodes;
        let to_ours = |b: &obvhs::aabb::Aabb| Aabb::new(b.min.into(), b.max.into());
        let mut stack = if nodes.is_empty() {
            vec![]
        } else {
            vec![0usize]
        };
        while let Some(i) = stack.pop() {
            let n = &nodes[i];
            let nb = to_ours(n.aabb());
            if n.is_leaf() {
                let slots = n.first_index as usize..(n.first_index + n.prim_count) as usize;
                for &p in &t.bvh.primitive_indices[slots] {
                    t.for_each_triangle(p, |id| {
                        assert!(
                            nb.contains_box(&tris.bounds_of(id as usize)),
                            "obvhs leaf {i}"
                        )
                    });
                }
            } else {
                for c in [n.first_index as usize, n.first_index as usize + 1] {
                    assert!(
                        nb.contains_box(&to_ours(nodes[c].aabb())),
                        "obvhs node {c} in {i}"
                    );
                    stack.push(c);
                }
            }
        }
    }

    /// Builds both rows, validates, and compares against brute force. Returns the
    /// number of rays that hit something.
    fn check(tris: &Triangles, params: &BvhParams, n_rays: usize, seed: u64) -> usize {
        let bvh = Bvh::build_with(tris, params);
        bvh.tree()
            .validate(tris.len(), |i| tris.bounds_of(i), PROMISES)
            .unwrap();
        assert!(
            bvh.max_depth()
                <= params
                    .max_depth
                    .clamp(1, STACK_SIZE as u32)
                    .max(balanced_levels(tris.len() as u32, 1))
        );
        let ob = BvhObvhs::build_with(tris, params);
        let (ob_flat, ob_depth) = flatten(ob.obvhs(), tris, None, 1);
        ob_flat
            .validate(tris.len(), |i| tris.bounds_of(i), PROMISES)
            .unwrap();
        assert_eq!(ob_depth, ob.max_depth());
        obvhs_boxes_nest(ob.obvhs(), tris);

        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut b = tris.bounds();
        if b.is_empty() {
            b = Aabb::new(Vec3::splat(-1.0), Vec3::ONE);
        }
        let mut hits = 0;
        for (k, ray) in rays(&mut rng, tris, &b, n_rays).iter().enumerate() {
            let want = intersect_all(tris, ray);
            let got = bvh.intersect(tris, ray);
            assert!(
                Hit::same_bits(&got, &want),
                "bvh ray {k} {ray:?}: {got:?} != brute {want:?}"
            );
            let got = ob.intersect(tris, ray);
            assert!(
                Hit::same_bits(&got, &want),
                "bvh-obvhs ray {k} {ray:?}: {got:?} != brute {want:?}"
            );
            hits += want.is_hit() as usize;
        }
        hits
    }

    /// The binary tree `Bvh::build_with` starts from, with obvhs's own leaf collapse
    /// applied (the reference for the collapse decided while flattening), and the
    /// boxes of its primitives.
    fn collapsed_reference(tris: &Triangles, params: &BvhParams) -> (ObvhsTree, Vec<Aabb>) {
        match params.hierarchy {
            Hierarchy::Ploc => build_obvhs_timed(tris, &params.build, &mut Vec::new()),
            Hierarchy::Morton => {
                let boxes = tris.boxes();
                let mut bvh = crate::bvh_morton::build(&boxes);
                let b = &params.build;
                if b.max_prims_per_leaf > 1 {
                    collapse(
                        &mut bvh,
                        b.max_prims_per_leaf.min(255),
                        b.collapse_traversal_cost,
                    );
                }
                (ObvhsTree { bvh, groups: None }, boxes)
            }
        }
    }

    /// The collapse in the sizes pass (the fast preset's, and PLOC's without
    /// reinsertion) gives obvhs's collapsed tree: the
    /// same flat nodes (boxes, kinds, children) and the same triangles in every leaf.
    #[test]
    fn collapse_while_flattening_is_obvhs_collapse() {
        let small = uv_sphere(Vec3::ZERO, 1.0, 2, 3, Quads::Abd);
        let ploc = BvhParams {
            hierarchy: Hierarchy::Ploc,
            ..BvhParams::fast()
        };
        for (tris, params) in flatten_meshes(5)
            .into_iter()
            .chain([small])
            .flat_map(|t| [(t.clone(), BvhParams::fast()), (t, ploc)])
        {
            let (want, boxes) = collapsed_reference(&tris, &params);
            let sizes = crate::bvh_flatten::sizes(&want, None);
            let (want, _) =
                crate::bvh_flatten::flatten_parallel(&want, &tris, &boxes, &sizes, None);
            let got = Bvh::build_with(&tris, &params);
            let what = format!("{} triangles", tris.len());
            assert!(same_tree_up_to_leaf_order(got.tree(), &want, &what) > 0);
        }
    }

    /// The flattening tests' meshes: a sphere, a 20,000-triangle soup (`seed`), a sphere
    /// twice over (every box repeated), and one over 2^17 obvhs nodes (the parallel
    /// sizes pass) and over 4,096 triangles a median split (its parallel halves).
    fn flatten_meshes(seed: u64) -> Vec<Triangles> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sphere = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 120, 150, Quads::Abd);
        let mut dup = uv_sphere(Vec3::ZERO, 1.0, 30, 40, Quads::Abd);
        let copy = dup.v.clone();
        dup.v.extend_from_slice(&copy);
        let big = uv_sphere(Vec3::ZERO, 1.0, 250, 260, Quads::Abd);
        vec![sphere, soup(&mut rng, 20_000, 1.0, 0.05), dup, big]
    }

    /// `got` has `want`'s nodes (boxes, kinds, children) and the same triangles in
    /// every leaf, perhaps in another order. Returns the leaves.
    fn same_tree_up_to_leaf_order(got: &FlatTree, want: &FlatTree, what: &str) -> usize {
        assert_eq!(got.nodes.len(), want.nodes.len(), "{what}");
        let ids = |t: &FlatTree, n: &Node| {
            let slots = n.first as usize..(n.first + n.count()) as usize;
            let mut v = t.prims[slots].to_vec();
            v.sort_unstable();
            v
        };
        let mut leaves = 0;
        for (g, w) in got.nodes.iter().zip(&want.nodes) {
            assert_eq!(
                (g.bmin(), g.bmax(), g.kind()),
                (w.bmin(), w.bmax(), w.kind()),
                "{what}"
            );
            if g.kind() == NodeKind::Leaf {
                assert_eq!(ids(got, g), ids(want, w), "{what}");
                leaves += 1;
            } else {
                assert_eq!(g.first, w.first, "{what}");
            }
        }
        leaves
    }

    /// The parallel conversion under a depth cap gives the serial one's tree: caps of 6
    /// to 24 levels make it keep, copy and median-split subtrees. Bit for bit for the
    /// quality preset; for the fast one (collapse decided while flattening) leaves hold
    /// the same triangles, perhaps in another order, as in
    /// `collapse_while_flattening_is_obvhs_collapse`.
    #[test]
    fn capped_parallel_flatten_is_the_serial_one() {
        for tris in flatten_meshes(33) {
            for preset in BvhPreset::ALL {
                for cap in [6, 10, 16, 24] {
                    let mut params = BvhParams::preset(preset);
                    params.max_depth = cap;
                    let got = Bvh::build_with(&tris, &params);
                    let (t, _) = collapsed_reference(&tris, &params);
                    let leaf = params.build.max_prims_per_leaf;
                    let (want, depth) = flatten(&t, &tris, Some(cap), leaf);
                    let what = format!("{} triangles, {}, cap {cap}", tris.len(), preset.name());
                    assert!(
                        depth > 0 && depth <= cap.max(balanced_levels(tris.len() as u32, leaf))
                    );
                    assert_eq!(got.max_depth(), depth, "{what}");
                    let got = got.tree();
                    if preset == BvhPreset::Quality {
                        assert_eq!(got.nodes.len(), want.nodes.len(), "{what}");
                        assert_eq!(got.prims, want.prims, "{what}");
                        assert!(
                            bytemuck::cast_slice::<_, u8>(&got.nodes)
                                == bytemuck::cast_slice::<_, u8>(&want.nodes),
                            "{what}"
                        );
                        continue;
                    }
                    same_tree_up_to_leaf_order(got, &want, &what);
                }
            }
        }
    }

    #[test]
    fn parallel_flatten_is_the_serial_one() {
        for tris in flatten_meshes(21) {
            for preset in BvhPreset::ALL {
                let params = BvhParams::preset(preset).build;
                let (t, boxes) = build_obvhs_timed(&tris, &params, &mut Vec::new());
                let (serial, d0) = flatten(&t, &tris, None, 1);
                let sizes = crate::bvh_flatten::sizes(&t, None);
                let (par, d1) =
                    crate::bvh_flatten::flatten_parallel(&t, &tris, &boxes, &sizes, None);
                assert_eq!(d0, d1);
                assert_eq!(serial.prims, par.prims);
                assert!(
                    bytemuck::cast_slice::<_, u8>(&serial.nodes)
                        == bytemuck::cast_slice::<_, u8>(&par.nodes)
                );
            }
        }
    }

    #[test]
    fn fast_preset_matches_brute() {
        let tris = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 40, 60, Quads::Abd);
        assert!(check(&tris, &BvhParams::fast(), 4000, 31) > 1000);
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        let small = soup(&mut rng, 3000, 1.0, 0.05);
        assert!(check(&small, &BvhParams::fast(), 3000, 33) > 500);
        let one = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let many = Triangles::from_indexed(&one, &vec![[0, 1, 2]; 2000]);
        assert!(check(&many, &BvhParams::fast(), 300, 34) > 10);
    }

    /// Reported stages add up to no more than the build time.
    #[test]
    fn stages_are_timed() {
        let tris = uv_sphere(Vec3::ZERO, 1.0, 60, 80, Quads::Abd);
        for preset in BvhPreset::ALL {
            let bvh = Bvh::build_with(&tris, &BvhParams::preset(preset));
            let s = bvh.stats();
            let names: Vec<_> = s.stages.iter().map(|x| x.0).collect();
            assert_eq!(names.first(), Some(&"boxes"));
            assert_eq!(names.last(), Some(&"flatten"));
            assert_eq!(names.contains(&"reinsertion"), preset == BvhPreset::Quality);
            assert_eq!(names.contains(&"morton+sizes"), preset == BvhPreset::Fast);
            let sum: f64 = s.stages.iter().map(|x| x.1).sum();
            assert!(sum <= s.build_ms * 1.001 + 1e-3, "{sum} > {}", s.build_ms);
        }
    }

    #[test]
    fn sphere_matches_brute() {
        let tris = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 40, 60, Quads::Abd);
        let hits = check(&tris, &BvhParams::default(), 5000, 1);
        // The registry builds the same structures.
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for kind in [StructureKind::Bvh, StructureKind::BvhObvhs] {
            let a = crate::registry::build(kind, &tris);
            assert_eq!(a.kind(), kind);
            assert_eq!(a.flat().is_some(), kind.has_flat_layout());
            for ray in rays(&mut rng, &tris, &tris.bounds(), 200) {
                assert!(Hit::same_bits(
                    &a.intersect(&tris, &ray),
                    &intersect_all(&tris, &ray)
                ));
            }
        }
        assert!(hits > 1000, "too few hits ({hits}) to be a meaningful test");
    }

    #[test]
    fn soups_match_brute() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let small = soup(&mut rng, 3000, 1.0, 0.05);
        assert!(check(&small, &BvhParams::default(), 4000, 2) > 500);
        let big = soup(&mut rng, 300, 1.0, 0.8);
        assert!(check(&big, &BvhParams::default(), 3000, 3) > 500);
    }

    #[test]
    fn other_presets_match_brute() {
        let tris = uv_sphere(Vec3::ZERO, 2.0, 20, 30, Quads::Abd);
        for build in [
            BvhBuildParams::fastest_build(),
            BvhBuildParams::fast_build(),
            BvhBuildParams::slow_build(),
        ] {
            check(
                &tris,
                &BvhParams {
                    build,
                    ..Default::default()
                },
                1000,
                4,
            );
        }
    }

    #[test]
    fn depth_cap_rebuilds_subtrees() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let tris = soup(&mut rng, 4000, 1.0, 0.05);
        let free = BvhObvhs::build(&tris).max_depth();
        for cap in [1, 6, 12, free.saturating_sub(3)] {
            let params = BvhParams {
                max_depth: cap,
                ..Default::default()
            };
            let bvh = Bvh::build_with(&tris, &params);
            assert!(
                bvh.max_depth() <= cap.max(balanced_levels(4000, 1)),
                "cap {cap}: depth {}",
                bvh.max_depth()
            );
            check(&tris, &params, 1500, 5);
        }
    }

    #[test]
    fn coincident_triangles() {
        let one = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let tris = Triangles::from_indexed(&one, &vec![[0, 1, 2]; 1000]);
        // Every hit is a 1000-way tie in t: the lowest id must win.
        assert!(check(&tris, &BvhParams::default(), 2000, 6) > 100);
        let bvh = Bvh::build(&tris);
        assert!(bvh.max_depth() as usize <= STACK_SIZE);
        let hit = bvh.intersect(&tris, &Ray::new(Vec3::new(0.2, 0.2, -5.0), Vec3::Z));
        assert_eq!(hit.prim, 0);
        // Identical boxes are one obvhs primitive, so many copies stay cheap (PLOC
        // alone is O(n * copies) on them).
        let many = Triangles::from_indexed(&one, &vec![[0, 1, 2]; 100_000]);
        let t0 = Instant::now();
        assert!(check(&many, &BvhParams::default(), 100, 7) > 10);
        assert!(t0.elapsed().as_secs_f64() < 5.0);
    }

    #[test]
    fn duplicated_mesh() {
        // Every triangle twice (ids i and i + n): ties in t, the lower id wins.
        let mut tris = uv_sphere(Vec3::new(0.1, 0.2, 0.3), 1.0, 20, 30, Quads::Abd);
        let copy = tris.v.clone();
        tris.v.extend_from_slice(&copy);
        assert!(BvhObvhs::build(&tris).obvhs().groups.is_some());
        assert!(check(&tris, &BvhParams::default(), 3000, 15) > 500);
    }

    #[test]
    fn nested_boxes_deep_obvhs_tree() {
        // Scaled copies sharing a corner: nested boxes that PLOC chains one by one,
        // so obvhs's own tree is ~n deep (its row takes the heap-stack path) and the
        // flat tree has to rebuild the chain under the depth cap.
        let one = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let mut v = Vec::new();
        for k in 0..300 {
            let s = 1.0 + k as f32 * 0.01;
            v.extend(one.iter().map(|p| [p[0] * s, p[1] * s, p[2] * s, 0.0]));
        }
        let tris = Triangles { v };
        assert!(BvhObvhs::build(&tris).max_depth() as usize >= STACK_SIZE);
        assert!(Bvh::build(&tris).max_depth() as usize <= STACK_SIZE);
        assert!(check(&tris, &BvhParams::default(), 2000, 16) > 100);
    }

    #[test]
    fn all_triangles_at_one_point() {
        let p = [[0.5f32, -0.25, 2.0]];
        let tris = Triangles::from_indexed(&p, &vec![[0, 0, 0]; 1000]);
        assert_eq!(check(&tris, &BvhParams::default(), 500, 8), 0);
        // Mixed with a real mesh, the point cluster must not disturb the rest.
        let mut mixed = uv_sphere(Vec3::new(0.5, -0.25, 2.0), 1.0, 10, 12, Quads::Abd);
        mixed.v.extend_from_slice(&tris.v);
        assert!(check(&mixed, &BvhParams::default(), 1000, 9) > 100);
    }

    #[test]
    fn large_offset() {
        let tris = uv_sphere(Vec3::new(1.0e6, -1.0e6, 1.0e6), 3.0, 20, 30, Quads::Abd);
        assert!(check(&tris, &BvhParams::default(), 3000, 10) > 500);
    }

    #[test]
    fn single_and_empty() {
        let tris = Triangles::from_indexed(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        );
        assert!(check(&tris, &BvhParams::default(), 1000, 12) > 10);
        let empty = Triangles::default();
        check(&empty, &BvhParams::default(), 200, 13);
        let bvh = Bvh::build(&empty);
        assert!(bvh.tree().nodes.len() <= 1);
        assert_eq!(
            bvh.intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::ONE)),
            Hit::NONE
        );
        assert_eq!(
            BvhObvhs::build(&empty).intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::ONE)),
            Hit::NONE
        );
    }

    /// With a zero direction component and the origin exactly on the box's min plane on
    /// that axis, `(min - o) * inf` is NaN; `ray_box` treats that axis as unconstrained
    /// (intersect.rs), so the flat BVH finds the edge hit. obvhs's own slab test does
    /// not: its glam `min`/`max` turn the NaN into a rejected box, so `bvh-obvhs` (a
    /// reference row, not exact by construction) misses this hit; asserted here so a
    /// change in obvhs shows up.
    #[test]
    fn zero_dir_origin_on_min_plane() {
        let tris = Triangles::from_indexed(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        );
        let ray = Ray::new(Vec3::new(0.0, 0.25, -1.0), Vec3::Z);
        let want = intersect_all(&tris, &ray);
        assert!(want.is_hit());
        assert!(Hit::same_bits(
            &Bvh::build(&tris).intersect(&tris, &ray),
            &want
        ));
        assert!(
            !BvhObvhs::build(&tris).intersect(&tris, &ray).is_hit(),
            "obvhs now handles this case: update the doc above"
        );
    }

    #[test]
    fn million_triangles() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let tris = soup(&mut rng, 1_000_000, 10.0, 0.02);
        let bvh = Bvh::build(&tris);
        // No validate() at this size: it rescans every node for TRIANGLE cells at each
        // leaf (O(leaves * nodes), minutes here). The smaller tests validate this code.
        assert!(bvh.max_depth() as usize <= STACK_SIZE);
        // Plain random rays (the zero-component filter of `rays` would hash 3M
        // coordinates); this test is about the build at scale.
        let b = tris.bounds();
        for _ in 0..10 {
            let o = b.min + b.extent() * Vec3::new(rng.gen(), rng.gen(), rng.gen());
            let d = Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
            let ray = Ray::new(o, d);
            let want = intersect_all(&tris, &ray);
            assert!(
                Hit::same_bits(&bvh.intersect(&tris, &ray), &want),
                "{ray:?}"
            );
        }
        let s = bvh.stats();
        println!(
            "1M soup: build {:.1} ms, nodes {}, leaves {}, depth {}",
            s.build_ms,
            s.nodes,
            s.leaves,
            bvh.max_depth()
        );
    }

    /// Build figures on a 100k-triangle sphere (printed; run with --nocapture).
    #[test]
    fn stats_100k() {
        let tris = uv_sphere(Vec3::ZERO, 1.0, 200, 250, Quads::Abd);
        assert_eq!(tris.len(), 100_000);
        let bvh = Bvh::build(&tris);
        bvh.tree()
            .validate(tris.len(), |i| tris.bounds_of(i), PROMISES)
            .unwrap();
        let ob = BvhObvhs::build(&tris);
        let (s, o) = (bvh.stats(), ob.stats());
        assert_eq!(s.references, tris.len());
        println!(
            "100k sphere bvh: build {:.1} ms, nodes {}, leaves {}, depth {} (mean leaf depth {:.1}), prims/leaf {:.2}, sah {:.1}",
            s.build_ms,
            s.nodes,
            s.leaves,
            bvh.max_depth(),
            s.mean_leaf_depth,
            s.mean_prims_per_leaf,
            s.sah_cost
        );
        println!(
            "100k sphere bvh-obvhs: build {:.1} ms, depth {} (obvhs hint {})",
            o.build_ms,
            ob.max_depth(),
            ob.obvhs().bvh.max_depth
        );
    }
}
