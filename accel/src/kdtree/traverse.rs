//! The kd-tree's CPU traversal: front to back with a fixed stack of node indices,
//! every popped node's cell tested with `ray_box` against the best `t` so far.

use super::STACK_SIZE;
use crate::geom::Triangles;
use crate::intersect::{prune_t, ray_box, Hit, MollerTrumbore, Ray, TriangleTest};
use crate::layout::{FlatTree, NodeKind};

/// Front-to-back stack traversal of a kd-tree in the flat layout: pop a node, test its
/// cell with `ray_box` against the best `t` so far, test a leaf's triangles, or push the
/// far child then the near one. The tree's depth must be below [`STACK_SIZE`] (trees
/// from [`KdTree::build_with`](super::KdTree::build_with) are). Allocation-free.
pub fn intersect_tree(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    intersect_tree_with::<MollerTrumbore>(tree, tris, ray)
}

/// [`intersect_tree`] with the chosen triangle test.
pub fn intersect_tree_with<T: TriangleTest>(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    trace_tree::<T, false>(tree, tris, ray)
}

/// The traversal of [`intersect_tree`]; with `ANY`, it returns at the first hit in the
/// ray's range (occlusion).
pub fn trace_tree<T: TriangleTest, const ANY: bool>(
    tree: &FlatTree,
    tris: &Triangles,
    ray: &Ray,
) -> Hit {
    let test = T::for_ray(ray);
    let nodes = &tree.nodes;
    let mut best = Hit::start(ray);
    if nodes.is_empty() {
        return Hit::NONE;
    }
    let mut stack = [0u32; STACK_SIZE];
    let mut sp = 1usize;
    while sp > 0 {
        sp -= 1;
        let node = &nodes[stack[sp] as usize];
        if ray_box(ray, node.bmin(), node.bmax(), prune_t(best.t)).is_none() {
            continue;
        }
        let first = node.first;
        match node.kind() {
            NodeKind::Leaf => {
                let f = first as usize;
                for &id in &tree.prims[f..f + node.count() as usize] {
                    test.test(tris, id, ray, &mut best);
                    if ANY && best.is_hit() {
                        return best;
                    }
                }
            }
            NodeKind::Internal => {
                let (near, far) = if ray.dir[node.tag() as usize] < 0.0 {
                    (first + 1, first)
                } else {
                    (first, first + 1)
                };
                stack[sp] = far;
                stack[sp + 1] = near;
                sp += 2;
            }
            NodeKind::Triangle => {}
        }
    }
    best.or_none()
}
