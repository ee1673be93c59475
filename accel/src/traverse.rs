//! The ordered traversal of a binary tree, shared by every binary structure's CPU
//! caster (`bvh`, the robust traversal of `bvh-obvhs`, the f64 oracle `bvh-f64`).
//!
//! [`traverse_ordered`] is generic over
//! - the tree ([`BinaryNodes`]): nodes in one array, root first, an internal node's two
//!   children contiguous, a leaf a range of primitive slots;
//! - the stack ([`Stack`] of `(node, entry distance)`): a fixed array or a `Vec`;
//! - the best hit so far ([`Best`]): the bound a box test is given and the bound a
//!   popped entry must meet;
//! - the box test (`enter`: entry distance of a node that may hold a better hit, or
//!   `None`), e.g. the conservative `ray_box`, as in madmann91/bvh's
//!   `traverse_top_down`;
//! - the leaf test (`leaf`: tests a leaf's primitives, and may stop the traversal).
//!
//! Nearer child first: of two accepted children, the one with the smaller entry
//! distance is visited next (the first child on a tie) and the other pushed with its
//! entry distance; a popped entry is visited only when `entry <= best.pop_limit()`.
//! With `T = ()` (no distances) this is a depth-first walk, first child first.

use crate::intersect::{pop_limit, prune_t, Hit};
use crate::stack::Stack;
use std::ops::{ControlFlow, Range};

/// What the traversal needs to know of one node.
pub enum BinaryNode {
    /// An internal node: its children are `first` and `first + 1`.
    Internal { first: usize },
    /// A leaf: the primitive slots it holds.
    Leaf(Range<usize>),
}

/// A binary tree in one array (node 0 the root).
pub trait BinaryNodes {
    type Node;
    fn nodes(&self) -> &[Self::Node];
    fn node(n: &Self::Node) -> BinaryNode;
}

/// The best hit so far, as the traversal's pruning sees it.
pub trait Best {
    /// A distance along the ray (`()` for a walk without ordering or pruning).
    type T: Copy + PartialOrd;
    /// The bound passed to the box test.
    fn box_limit(&self) -> Self::T;
    /// A popped node is visited when its entry distance is at most this.
    fn pop_limit(&self) -> Self::T;
}

/// The f32 casters' pruning: boxes with `t_max = prune_t(best.t)`, popped entries
/// against `pop_limit(best.t)` (what `ray_box` with that `t_max` would still accept).
impl Best for Hit {
    type T = f32;
    #[inline(always)]
    fn box_limit(&self) -> f32 {
        prune_t(self.t)
    }
    #[inline(always)]
    fn pop_limit(&self) -> f32 {
        pop_limit(self.t)
    }
}

/// Visits the tree nearer child first (module docs). `enter(node, best.box_limit())`
/// is the box test (the root's included), `leaf(slots, best)` the leaf test; it stops
/// the traversal by returning `Break`. An empty tree, or a root the box test rejects,
/// leaves `best` as it was. `stack` starts empty whatever it holds (the count is a local
/// here, [`crate::stack`]); a fixed one needs a slot per level of the tree.
#[inline(always)]
pub fn traverse_ordered<V, B, S>(
    tree: &V,
    stack: &mut S,
    best: &mut B,
    enter: impl Fn(&V::Node, B::T) -> Option<B::T>,
    mut leaf: impl FnMut(Range<usize>, &mut B) -> ControlFlow<()>,
) where
    V: BinaryNodes + ?Sized,
    B: Best,
    S: Stack<(u32, B::T)>,
{
    let nodes = tree.nodes();
    let Some(root) = nodes.first() else {
        return;
    };
    if enter(root, best.box_limit()).is_none() {
        return;
    }
    let mut cur = 0usize;
    let mut sp = 0usize;
    loop {
        match V::node(&nodes[cur]) {
            BinaryNode::Internal { first } => {
                let limit = best.box_limit();
                let ta = enter(&nodes[first], limit);
                let tb = enter(&nodes[first + 1], limit);
                match (ta, tb) {
                    (Some(x), Some(y)) => {
                        let (near, far, t_far) = if x <= y {
                            (first, first + 1, y)
                        } else {
                            (first + 1, first, x)
                        };
                        stack.put(sp, (far as u32, t_far));
                        sp += 1;
                        cur = near;
                        continue;
                    }
                    (Some(_), None) => {
                        cur = first;
                        continue;
                    }
                    (None, Some(_)) => {
                        cur = first + 1;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            BinaryNode::Leaf(slots) => {
                if leaf(slots, best).is_break() {
                    return;
                }
            }
        }
        // Pop the next node the box test would still accept (`pop_limit`): for `Hit`
        // a bare `entry <= best.t` could drop a tie sitting on the box face.
        let limit = best.pop_limit();
        loop {
            if sp == 0 {
                return;
            }
            sp -= 1;
            let (node, entry) = stack.get(sp);
            if entry <= limit {
                cur = node as usize;
                break;
            }
        }
    }
}
