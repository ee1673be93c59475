//! The improved octree (`octree`): the seed's subdivision rule with three changes.
//! - Boxes are tight: each node's box is its octant cell intersected with the union of
//!   its triangles' bounds (still inside the parent), and a node's children split that
//!   shrunk box at its centre. Rays skip the empty parts of cells.
//! - Leaves index [`FlatTree::prims`] directly (`first`, `count`): no TRIANGLE cells.
//! - Traversal is front to back with early exit: children are stored contiguously,
//!   sorted by octant with the octant in the tag bits, and visited in the order of
//!   octants `k ^ ray.octant()`, k = 0..8 (a valid near-to-far order for the octant
//!   cells of one box); a popped node whose entry distance is beyond the closest hit
//!   is skipped.
//!
//! Layout: nodes in breadth-first order; INTERNAL `first`/`count` = its children in
//! `nodes`, LEAF `first`/`count` = its ids in `prims` (leaves laid out in order).

use crate::geom::Triangles;
use crate::intersect::{
    pop_limit, prune_t, ray_box, Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight,
};
use crate::layout::{FlatTree, Node, NodeKind, Promises};
use crate::octree_build::{build_pointer_octree, Content, SubdivisionParams, OCTREE_DEPTH_LIMIT};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};

/// Stack entries the traversal needs for a tree whose deepest leaf is at `max_depth`:
/// popping an internal node at depth d leaves at most 7 waiting siblings on each of
/// the levels 1..=d and pushes up to 8 children, so at most `7 * max_depth + 1`.
pub const fn octree_stack_size(max_depth: u32) -> u32 {
    7 * max_depth + 1
}

/// The CPU traversal's fixed stack, enough for any tree the builder makes.
pub const STACK_SIZE: usize = octree_stack_size(OCTREE_DEPTH_LIMIT) as usize;

/// Build parameters of the improved octree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OctreeParams {
    /// Deepest leaf level (root = 0); clamped to [`OCTREE_DEPTH_LIMIT`].
    pub max_depth: u32,
    /// Nodes with this many triangles or fewer become leaves.
    pub max_leaf_tris: u32,
    /// Refuse a split whose children hold more than this many times the node's
    /// triangles (see [`SubdivisionParams::max_ref_growth`]).
    pub max_ref_growth: f32,
}

impl Default for OctreeParams {
    fn default() -> Self {
        OctreeParams {
            max_depth: 10,
            max_leaf_tris: 8,
            max_ref_growth: 2.0,
        }
    }
}

pub struct Octree {
    tree: FlatTree,
    stats: BuildStats,
    max_depth: u32,
}

impl Octree {
    /// What [`FlatTree::validate`] may check on this structure.
    pub const PROMISES: Promises = Promises {
        children_inside_parent: true,
        leaf_box_bounds_triangles: true,
    };

    pub fn build(tris: &Triangles) -> Octree {
        Self::build_with(tris, &OctreeParams::default())
    }

    pub fn build_with(tris: &Triangles, params: &OctreeParams) -> Octree {
        let t0 = std::time::Instant::now();
        let sub = SubdivisionParams {
            max_depth: params.max_depth,
            max_leaf_tris: params.max_leaf_tris,
            max_ref_growth: params.max_ref_growth,
            shrink: true,
        };
        let pt = build_pointer_octree(tris, &sub);
        let mut tree = FlatTree::default();
        if pt.arena.is_empty() {
            // Empty scene: one empty leaf, so the GPU always has a root to read.
            tree.nodes.push(Node::new(
                &crate::geom::Aabb::EMPTY,
                NodeKind::Leaf,
                0,
                0,
                0,
            ));
        } else {
            // The arena is already breadth-first with contiguous, octant-sorted
            // children, so nodes map one to one.
            tree.nodes.reserve(pt.arena.len());
            tree.prims.reserve(pt.references);
            for pn in &pt.arena {
                tree.nodes.push(match &pn.content {
                    Content::Leaf(ids) => {
                        let first = tree.prims.len() as u32;
                        tree.prims.extend_from_slice(ids);
                        Node::new(
                            &pn.bounds,
                            NodeKind::Leaf,
                            first,
                            ids.len() as u32,
                            pn.octant,
                        )
                    }
                    Content::Internal { first, count } => {
                        Node::new(&pn.bounds, NodeKind::Internal, *first, *count, pn.octant)
                    }
                });
            }
        }
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let stats = BuildStats::from_tree(&tree, build_ms);
        Octree {
            tree,
            stats,
            max_depth: pt.max_depth,
        }
    }

    /// Depth of the deepest leaf (root = 0).
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }

    /// Traversal stack entries needed for this tree (for the GPU's fixed stack).
    pub fn stack_size(&self) -> u32 {
        octree_stack_size(self.max_depth)
    }

    pub fn tree(&self) -> &FlatTree {
        &self.tree
    }
}

/// Front-to-back traversal over the flat nodes (see the module comment). `tree` must
/// come from [`Octree`] (depth at most [`OCTREE_DEPTH_LIMIT`], which sizes the stack).
pub fn intersect_octree(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    intersect_octree_with::<MollerTrumbore>(tree, tris, ray)
}

/// [`intersect_octree`] with the chosen triangle test.
pub fn intersect_octree_with<T: TriangleTest>(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    trace_octree::<T, false>(tree, tris, ray)
}

/// The traversal of [`intersect_octree`]; with `ANY`, it returns at the first hit in
/// the ray's range (occlusion).
pub fn trace_octree<T: TriangleTest, const ANY: bool>(
    tree: &FlatTree,
    tris: &Triangles,
    ray: &Ray,
) -> Hit {
    let test = T::for_ray(ray);
    let mut best = Hit::start(ray);
    let nodes = &tree.nodes;
    let Some(root) = nodes.first() else {
        return Hit::NONE;
    };
    let Some(t_root) = ray_box(ray, root.bmin(), root.bmax(), prune_t(best.t)) else {
        return Hit::NONE;
    };
    let oct = ray.octant();
    // (node, entry distance of its box when it was pushed)
    let mut stack = [(0u32, 0f32); STACK_SIZE];
    stack[0] = (0, t_root);
    let mut top = 1usize;
    while top > 0 {
        top -= 1;
        let (index, entry) = stack[top];
        // What ray_box(.., prune_t(best.t)) would still accept (a hit at equal t with
        // a lower id can still win, and sit on the box face).
        if entry > pop_limit(best.t) {
            continue;
        }
        let node = &nodes[index as usize];
        let (first, count) = (node.first as usize, node.count() as usize);
        if node.kind() == NodeKind::Leaf {
            for &id in &tree.prims[first..first + count] {
                test.test(tris, id, ray, &mut best);
                if ANY && best.is_hit() {
                    return best;
                }
            }
            continue;
        }
        // Slot k holds the child of octant k ^ oct, so slot 0 is the nearest cell.
        let mut slots = [(u32::MAX, 0f32); 8];
        for (c, child) in (first..).zip(&nodes[first..first + count]) {
            if let Some(t) = ray_box(ray, child.bmin(), child.bmax(), prune_t(best.t)) {
                slots[(child.tag() ^ oct) as usize] = (c as u32, t);
            }
        }
        // Push far to near so the nearest is popped first.
        for &s in slots.iter().rev() {
            if s.0 != u32::MAX {
                stack[top] = s;
                top += 1;
            }
        }
    }
    best.or_none()
}

impl Accel for Octree {
    fn kind(&self) -> StructureKind {
        StructureKind::Octree
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => intersect_octree_with::<MollerTrumbore>(&self.tree, tris, ray),
            Isect::Watertight => intersect_octree_with::<Watertight>(&self.tree, tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => trace_octree::<MollerTrumbore, true>(&self.tree, tris, ray),
            Isect::Watertight => trace_octree::<Watertight, true>(&self.tree, tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::*;
    use glam::Vec3;

    fn build_checked(tris: &Triangles, p: &OctreeParams) -> Octree {
        let o = Octree::build_with(tris, p);
        o.tree
            .validate(tris.len(), |i| tris.bounds_of(i), Octree::PROMISES)
            .unwrap();
        check_layout(&o);
        o
    }

    /// Layout facts beyond validate(): no TRIANGLE cells, children sorted by distinct
    /// octants, every leaf box tight around (cell-clipped) triangle bounds, the depth
    /// as recorded, and leaves' prims ranges partition `prims`.
    fn check_layout(o: &Octree) {
        let nodes = &o.tree.nodes;
        assert!(nodes.iter().all(|n| n.kind() != NodeKind::Triangle));
        let mut stack = vec![(0usize, 0u32)];
        let mut deepest = 0;
        let mut prims_seen = 0;
        while let Some((i, d)) = stack.pop() {
            let n = &nodes[i];
            let r = n.first as usize..(n.first + n.count()) as usize;
            match n.kind() {
                NodeKind::Internal => {
                    assert!(n.count() <= 8);
                    for w in nodes[r.clone()].windows(2) {
                        assert!(w[0].tag() < w[1].tag());
                    }
                    stack.extend(r.map(|c| (c, d + 1)));
                }
                NodeKind::Leaf => {
                    deepest = deepest.max(d);
                    prims_seen += n.count() as usize;
                }
                NodeKind::Triangle => unreachable!(),
            }
        }
        assert_eq!(prims_seen, o.tree.prims.len());
        if nodes.len() > 1 {
            assert_eq!(deepest, o.max_depth());
        }
        assert!(o.stack_size() as usize <= STACK_SIZE);
    }

    #[test]
    fn sphere_and_clutter_match_brute_force() {
        let tris = concat(
            &uv_sphere(Vec3::new(0.5, 0.4, 0.5), 0.35, 24, 48, Quads::Acb),
            &random_tris(600, 0.03, 1),
        );
        let o = build_checked(&tris, &OctreeParams::default());
        assert!(o.max_depth() >= 3, "depth {}", o.max_depth());
        let rays = test_rays(&tris, 4000, 2);
        let hits = assert_matches_brute(&tris, &rays, |r| o.intersect(&tris, r));
        assert!(hits > 1000, "only {hits} hits");
        for p in [
            OctreeParams {
                max_depth: 3,
                max_leaf_tris: 4,
                ..Default::default()
            },
            OctreeParams {
                max_depth: 20,
                max_leaf_tris: 1,
                max_ref_growth: 8.0,
            },
        ] {
            let o = build_checked(&tris, &p);
            assert_matches_brute(&tris, &rays[..1000], |r| o.intersect(&tris, r));
        }
    }

    /// Many triangles at exactly equal distance along axis-aligned rays: ties must
    /// resolve to the lowest id whatever the visiting order.
    #[test]
    fn ties_resolve_by_id() {
        let tris = concat(&tie_grid(), &random_tris(200, 0.05, 20));
        let o = build_checked(
            &tris,
            &OctreeParams {
                max_leaf_tris: 2,
                ..Default::default()
            },
        );
        let rays = test_rays(&tris, 2000, 21);
        assert_matches_brute(&tris, &rays, |r| o.intersect(&tris, r));
    }

    #[test]
    fn degenerate_scenes() {
        let empty = Triangles::default();
        let o = build_checked(&empty, &OctreeParams::default());
        assert_eq!(o.tree.nodes.len(), 1);
        assert_eq!(
            o.intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::X)),
            Hit::NONE
        );
        let one = crate::test_util::one_triangle();
        let o = build_checked(&one, &OctreeParams::default());
        assert_matches_brute(&one, &test_rays(&one, 400, 3), |r| o.intersect(&one, r));
        let copies = Triangles {
            v: one.v.iter().cycle().take(3000).copied().collect(),
        };
        let o = build_checked(&copies, &OctreeParams::default());
        assert!(o.tree.nodes.len() < 2000, "{} nodes", o.tree.nodes.len());
        assert_matches_brute(&copies, &test_rays(&copies, 200, 4), |r| {
            o.intersect(&copies, r)
        });
        let mixed = concat(&copies, &random_tris(300, 0.05, 5));
        let o = build_checked(&mixed, &OctreeParams::default());
        assert!(o.stats().references < 20 * mixed.len());
        assert_matches_brute(&mixed, &test_rays(&mixed, 400, 6), |r| {
            o.intersect(&mixed, r)
        });
        let point = Triangles {
            v: vec![[0.25, 0.5, 0.75, 0.0]; 300],
        };
        let o = build_checked(&point, &OctreeParams::default());
        assert_matches_brute(&point, &test_rays(&point, 200, 7), |r| {
            o.intersect(&point, r)
        });
        let mut flat = random_tris(500, 0.05, 8);
        for p in flat.v.iter_mut() {
            p[1] = 0.5;
        }
        let o = build_checked(&flat, &OctreeParams::default());
        assert!(o.stats().references < 4 * flat.len());
        assert_matches_brute(&flat, &test_rays(&flat, 400, 9), |r| o.intersect(&flat, r));
    }

    #[test]
    fn far_from_origin() {
        let tris = uv_sphere(Vec3::splat(1.0e6), 3.0, 16, 32, Quads::Acb);
        let o = build_checked(
            &tris,
            &OctreeParams {
                max_depth: 16,
                ..Default::default()
            },
        );
        let hits = assert_matches_brute(&tris, &test_rays(&tris, 2000, 10), |r| {
            o.intersect(&tris, r)
        });
        assert!(hits > 300);
    }

    #[test]
    fn million_triangles() {
        let tris = random_tris(1_000_000, 0.002, 11);
        let o = build_checked(&tris, &OctreeParams::default());
        println!("{} 1e6 random triangles: {:?}", o.kind().name(), o.stats());
        assert_matches_brute(&tris, &test_rays(&tris, 12, 12), |r| o.intersect(&tris, r));
    }

    #[test]
    fn wired_into_structure_build() {
        let tris = uv_sphere(Vec3::ZERO, 1.0, 8, 16, Quads::Acb);
        let a = crate::registry::build(StructureKind::Octree, &tris);
        assert_eq!(a.kind(), StructureKind::Octree);
        a.flat()
            .unwrap()
            .validate(tris.len(), |i| tris.bounds_of(i), Octree::PROMISES)
            .unwrap();
        assert_matches_brute(&tris, &test_rays(&tris, 400, 13), |r| a.intersect(&tris, r));
    }

    /// Build statistics on a ~100k-triangle mesh (run with --nocapture to see them).
    #[test]
    fn stats_on_100k_mesh() {
        let tris = concat(
            &uv_sphere(Vec3::splat(0.5), 0.4, 200, 200, Quads::Acb),
            &random_tris(20_000, 0.004, 14),
        );
        let o = build_checked(&tris, &OctreeParams::default());
        let s = o.stats();
        println!(
            "octree {} tris: {} nodes, {} leaves, {} references, max depth {}, mean leaf depth {:.2}, {:.1} tris/leaf, {} bytes, sah {:.1}, build {:.1} ms",
            tris.len(),
            s.nodes,
            s.leaves,
            s.references,
            o.max_depth(),
            s.mean_leaf_depth,
            s.mean_prims_per_leaf,
            s.bytes,
            s.sah_cost,
            s.build_ms
        );
        assert_eq!(s.max_leaf_depth, o.max_depth());
        assert_matches_brute(&tris, &test_rays(&tris, 200, 15), |r| o.intersect(&tris, r));
    }
}
