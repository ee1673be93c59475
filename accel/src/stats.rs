//! Build statistics, computed the same way for every structure from its flat layout.

use crate::layout::{FlatTree, NodeKind};

/// SAH constants used for the reported cost (relative to one ray/triangle test).
pub const SAH_TRAVERSAL_COST: f32 = 1.0;
pub const SAH_INTERSECT_COST: f32 = 1.0;

#[derive(Clone, Debug, Default)]
pub struct BuildStats {
    pub build_ms: f64,
    pub nodes: usize,
    pub leaves: usize,
    pub max_leaf_depth: u32,
    pub mean_leaf_depth: f64,
    pub mean_prims_per_leaf: f64,
    /// Primitive references in leaves (> triangles when a structure duplicates).
    pub references: usize,
    pub bytes: usize,
    /// SAH cost relative to the root box: sum over nodes of area(node)/area(root) times
    /// `SAH_TRAVERSAL_COST` (internal) or `count * SAH_INTERSECT_COST` (leaf).
    pub sah_cost: f64,
    /// Wall time of each build stage, in order, where the builder reports them
    /// (`(stage, ms)`; empty otherwise).
    pub stages: Vec<(&'static str, f64)>,
}

impl BuildStats {
    /// Walks the tree from the root. `build_ms` is filled in by the caller.
    pub fn from_tree(tree: &FlatTree, build_ms: f64) -> BuildStats {
        let mut s = BuildStats {
            build_ms,
            bytes: tree.bytes(),
            ..Default::default()
        };
        if tree.nodes.is_empty() {
            return s;
        }
        let root_area = tree.nodes[0].bounds().area().max(f32::MIN_POSITIVE) as f64;
        let mut depth_sum = 0u64;
        let mut stack = vec![(0usize, 0u32)];
        while let Some((i, d)) = stack.pop() {
            let n = &tree.nodes[i];
            s.nodes += 1;
            let rel = n.bounds().area() as f64 / root_area;
            match n.kind() {
                NodeKind::Internal => {
                    s.sah_cost += rel * SAH_TRAVERSAL_COST as f64;
                    for c in n.first..n.first + n.count() {
                        stack.push((c as usize, d + 1));
                    }
                }
                NodeKind::Leaf => {
                    s.leaves += 1;
                    s.references += n.count() as usize;
                    s.max_leaf_depth = s.max_leaf_depth.max(d);
                    depth_sum += d as u64;
                    s.sah_cost += rel * n.count() as f64 * SAH_INTERSECT_COST as f64;
                }
                NodeKind::Triangle => {}
            }
        }
        if s.leaves > 0 {
            s.mean_leaf_depth = depth_sum as f64 / s.leaves as f64;
            s.mean_prims_per_leaf = s.references as f64 / s.leaves as f64;
        }
        s
    }
}
