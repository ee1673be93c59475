//! The nodes the builders write: a leaf or a split, each storing its cell as the
//! module notes say (the minimum moved down by `BOX_MIN_ULPS` ulps).

use super::BOX_MIN_ULPS;
use crate::geom::Aabb;
use crate::layout::{Node, NodeKind};
use glam::Vec3;

/// The leaf of cell `cell` holding `count` references from `prims[first]`.
pub(super) fn leaf_node(cell: &Aabb, first: u32, count: u32) -> Node {
    Node::new(&stored_box(cell), NodeKind::Leaf, first, count, 0)
}

/// The internal node of cell `cell` split on `axis`, its children at `first`.
pub(super) fn split_node_record(cell: &Aabb, first: u32, axis: usize) -> Node {
    Node::new(&stored_box(cell), NodeKind::Internal, first, 2, axis as u32)
}

/// The box a node stores for its cell: the minimum `BOX_MIN_ULPS` ulps lower (module
/// notes).
fn stored_box(cell: &Aabb) -> Aabb {
    let down = |mut x: f32| {
        for _ in 0..BOX_MIN_ULPS {
            x = x.next_down();
        }
        x
    };
    let m = cell.min;
    Aabb::new(Vec3::new(down(m.x), down(m.y), down(m.z)), cell.max)
}
