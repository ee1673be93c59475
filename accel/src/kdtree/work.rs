//! What the builders pass around: a node as a work item ([`Work`]), a chosen plane
//! ([`Split`]), the side a reference goes to ([`Side`]), and the children's share of the
//! duplication budget.

use super::events::Events;
use crate::geom::Aabb;

/// A node to build: its slot, cell, depth, references (as events) and budget.
pub(super) struct Work {
    pub(super) node: u32,
    pub(super) cell: Aabb,
    pub(super) depth: u32,
    /// References in this node.
    pub(super) n: usize,
    /// Extra references (duplicates) this node's subtree may still create.
    pub(super) budget: usize,
    pub(super) ev: Events,
}

/// A split plane: `axis`, position `pos`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Split {
    pub(super) axis: usize,
    pub(super) pos: f32,
    /// Where references lying in the plane go (`Left` or `Right`).
    pub(super) planar: Side,
}

impl Split {
    /// The two child cells of `cell`: below the plane and above it.
    pub(super) fn cells(&self, cell: &Aabb) -> (Aabb, Aabb) {
        let (mut below, mut above) = (*cell, *cell);
        below.max[self.axis] = self.pos;
        above.min[self.axis] = self.pos;
        (below, above)
    }
}

/// Which child a reference goes to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub(super) enum Side {
    /// Both: it straddles the plane, and is clipped to each child cell.
    #[default]
    Both,
    /// The child below the plane.
    Left,
    /// The child above the plane.
    Right,
}

// SAFETY: `Side` is `repr(u8)` and its first variant, `Both`, is 0, so all-zero bytes
// are a valid `Side` (the scratch's side array starts as zeroed pages).
unsafe impl bytemuck::Zeroable for Side {}

/// The children's duplication budgets after a node of `n` references and budget
/// `budget` split into `nl` and `nr`: what is left of the budget after this split's
/// duplicates, shared by reference count (floors: they never add up to more).
pub(super) fn child_budgets(budget: usize, n: usize, nl: usize, nr: usize) -> (usize, usize) {
    let left_over = budget.saturating_sub((nl + nr).saturating_sub(n));
    let share = |k: usize| (left_over as u128 * k as u128 / (nl + nr).max(1) as u128) as usize;
    (share(nl), share(nr))
}
