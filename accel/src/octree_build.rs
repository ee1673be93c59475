//! The pointer octree both octrees are flattened from (`octree_seed`, `octree`).
//!
//! A node's box is split at its centre into up to eight octant cells; a triangle goes
//! into every cell its bounding box overlaps (closed intervals, so a triangle touching
//! a split plane is referenced on both sides: references are duplicated, as in the
//! seed). Subdivision stops at `max_depth`, at `max_leaf_tris` or fewer triangles, or
//! when splitting would not separate the triangles (see [`SubdivisionParams`]).
//!
//! The tree lives in one arena (`Vec<PNode>`), children by index, built level by level
//! from a FIFO queue: no recursion, and the arena is in breadth-first order with the
//! children of a node contiguous and sorted by octant.
//!
//! Cost: each level touches every reference once (8-way partition), so the build is
//! O(references * depth).

use crate::geom::{Aabb, Triangles};
use glam::Vec3;
use std::collections::VecDeque;

/// Hard cap on the depth of either octree, whatever the parameters say. Traversal stacks
/// are fixed arrays sized from it (see each octree's `stack_size`). At 32 levels the
/// cells are below f32 resolution of any box anyway (splitting stops there by itself).
pub const OCTREE_DEPTH_LIMIT: u32 = 32;

/// Total references (triangle ids in leaves) allowed per input triangle, plus a fixed
/// allowance. Once a split would exceed this the node stays a leaf: it bounds the
/// memory of pathological scenes (many large overlapping triangles), where duplication
/// compounds over the levels; ordinary meshes stay far below it (about 2 to 4).
pub const REFERENCE_BUDGET_PER_TRIANGLE: usize = 16;
const REFERENCE_BUDGET_FIXED: usize = 1 << 16;

/// When to stop subdividing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubdivisionParams {
    /// Deepest level of a leaf (root = 0), clamped to [`OCTREE_DEPTH_LIMIT`].
    pub max_depth: u32,
    /// A node with this many triangles or fewer becomes a leaf.
    pub max_leaf_tris: u32,
    /// A split is refused (the node becomes a leaf) when the children together would
    /// hold more than `max_ref_growth` times the node's triangles. Also refused, always,
    /// when two or more children would each hold every triangle of the node (coincident
    /// or overlapping triangles: splitting only copies them).
    pub max_ref_growth: f32,
    /// Shrink each node's box to its cell intersected with the union of its
    /// triangles' bounds (improved octree); the children split the shrunk box. When
    /// false the boxes are the plain octant cells of the root box (seed).
    pub shrink: bool,
}

/// What a pointer node holds.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// Triangle ids, each overlapping the node box.
    Leaf(Vec<u32>),
    /// Children at `arena[first..first + count]`, sorted by octant, none empty.
    Internal { first: u32, count: u32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct PNode {
    pub bounds: Aabb,
    /// Octant of this node in its parent's box: bit k set = upper half on axis k.
    /// An axis that was not split (zero or sub-ulp extent) counts as lower.
    pub octant: u32,
    pub depth: u32,
    pub content: Content,
}

/// A built pointer octree. `arena[0]` is the root; empty for an empty scene.
#[derive(Clone, Debug, Default)]
pub struct PointerOctree {
    pub arena: Vec<PNode>,
    /// Deepest leaf (root = 0).
    pub max_depth: u32,
    /// Triangle references in leaves.
    pub references: usize,
}

/// Builds the pointer octree of `tris` over their bounding box.
pub fn build_pointer_octree(tris: &Triangles, p: &SubdivisionParams) -> PointerOctree {
    let n = tris.len();
    if n == 0 {
        return PointerOctree::default();
    }
    let max_depth = p.max_depth.min(OCTREE_DEPTH_LIMIT);
    let max_leaf = p.max_leaf_tris.max(1) as usize;
    let budget = n
        .saturating_mul(REFERENCE_BUDGET_PER_TRIANGLE)
        .saturating_add(REFERENCE_BUDGET_FIXED);

    // References carry their triangle's bounds, so each level streams through memory
    // instead of gathering bounds by id (a cache miss per reference on big scenes).
    let refs0: Vec<Ref> = (0..n)
        .map(|i| Ref {
            bounds: tris.bounds_of(i),
            id: i as u32,
        })
        .collect();
    let root_box = refs0
        .iter()
        .fold(Aabb::EMPTY, |acc, r| acc.union(&r.bounds));

    let mut out = PointerOctree {
        arena: Vec::new(),
        max_depth: 0,
        references: n,
    };
    out.arena.push(PNode {
        bounds: root_box,
        octant: 0,
        depth: 0,
        content: Content::Leaf(Vec::new()),
    });
    let mut queue: VecDeque<(u32, Vec<Ref>)> = VecDeque::new();
    queue.push_back((0, refs0));

    let mut masks: Vec<u8> = Vec::new();
    while let Some((idx, refs)) = queue.pop_front() {
        let node = &out.arena[idx as usize];
        let (bx, depth) = (node.bounds, node.depth);
        let split = split_axes(&bx);
        let try_split = refs.len() > max_leaf && depth < max_depth && split != [false; 3];
        // Counting pass first, so a refused split costs no list building.
        let mut counts = [0usize; 8];
        if try_split {
            octant_masks(&refs, &bx, split, &mut masks);
            for &m in &masks {
                for (k, c) in counts.iter_mut().enumerate() {
                    *c += (m >> k & 1) as usize;
                }
            }
        }
        let total: usize = counts.iter().sum();
        let full = counts.iter().filter(|&&c| c == refs.len()).count();
        let growth_ok = total as f64 <= p.max_ref_growth.max(1.0) as f64 * refs.len() as f64;
        let budget_ok = out.references - refs.len() + total <= budget;
        // total == 0 only with NaN coordinates (no child would get a triangle)
        if !try_split || total == 0 || full >= 2 || !growth_ok || !budget_ok {
            out.max_depth = out.max_depth.max(depth);
            out.arena[idx as usize].content = Content::Leaf(refs.iter().map(|r| r.id).collect());
            continue;
        }
        out.references = out.references - refs.len() + total;
        let mut lists: [Vec<Ref>; 8] = std::array::from_fn(|k| Vec::with_capacity(counts[k]));
        for (r, &m) in refs.iter().zip(&masks) {
            for (k, list) in lists.iter_mut().enumerate() {
                if m >> k & 1 == 1 {
                    list.push(*r);
                }
            }
        }
        drop(refs);
        let first = out.arena.len() as u32;
        let mid = bx.center();
        for (oct, list) in lists.into_iter().enumerate() {
            if list.is_empty() {
                continue;
            }
            let cell = octant_cell(&bx, mid, oct as u32);
            let bounds = if p.shrink {
                let u = list.iter().fold(Aabb::EMPTY, |acc, r| acc.union(&r.bounds));
                cell.intersection(&u)
            } else {
                cell
            };
            let child = out.arena.len() as u32;
            out.arena.push(PNode {
                bounds,
                octant: oct as u32,
                depth: depth + 1,
                content: Content::Leaf(Vec::new()),
            });
            queue.push_back((child, list));
        }
        let count = out.arena.len() as u32 - first;
        out.arena[idx as usize].content = Content::Internal { first, count };
    }
    out
}

/// A triangle reference during the build.
#[derive(Clone, Copy)]
struct Ref {
    bounds: Aabb,
    id: u32,
}

/// Axes along which the box can be halved: a positive extent whose centre lies
/// strictly inside it in f32 (fails for zero extent and for boxes a few ulps wide far
/// from the origin, which would otherwise produce identical children forever).
fn split_axes(b: &Aabb) -> [bool; 3] {
    let mid = b.center();
    let mut s = [false; 3];
    for (a, s) in s.iter_mut().enumerate() {
        *s = b.min[a] < mid[a] && mid[a] < b.max[a];
    }
    s
}

/// The cell of octant `oct` of `b` split at `mid` (an unsplit axis keeps its range).
fn octant_cell(b: &Aabb, mid: Vec3, oct: u32) -> Aabb {
    let mut c = *b;
    for a in 0..3 {
        if oct >> a & 1 == 1 {
            c.min[a] = mid[a];
        } else if b.min[a] < mid[a] && mid[a] < b.max[a] {
            c.max[a] = mid[a];
        }
    }
    c
}

/// For each reference, the set of octants of `b` (bit k = octant k) whose closed
/// cells its bounds meet. The bounds already meet `b`, so per axis only the
/// comparison with the split plane matters; an unsplit axis is all "lower".
fn octant_masks(refs: &[Ref], b: &Aabb, split: [bool; 3], masks: &mut Vec<u8>) {
    // octants in the lower half of each axis (the upper half is the complement)
    const LOWER: [u8; 3] = [0b0101_0101, 0b0011_0011, 0b0000_1111];
    let mid = b.center();
    masks.clear();
    masks.extend(refs.iter().map(|r| {
        let mut m = 0xffu8;
        for a in 0..3 {
            if split[a] {
                let lo = if r.bounds.min[a] <= mid[a] {
                    LOWER[a]
                } else {
                    0
                };
                let hi = if r.bounds.max[a] >= mid[a] {
                    !LOWER[a]
                } else {
                    0
                };
                m &= lo | hi;
            } else {
                m &= LOWER[a];
            }
        }
        m
    }));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::*;

    fn check(pt: &PointerOctree, n: usize, p: &SubdivisionParams) {
        let mut refs = 0;
        let mut deepest = 0;
        for (i, node) in pt.arena.iter().enumerate() {
            match &node.content {
                Content::Leaf(ids) => {
                    refs += ids.len();
                    deepest = deepest.max(node.depth);
                    assert!(!ids.is_empty() || n == 0);
                }
                Content::Internal { first, count } => {
                    assert!(*first as usize > i && (1..=8).contains(count));
                    let kids = &pt.arena[*first as usize..(*first + *count) as usize];
                    for w in kids.windows(2) {
                        assert!(w[0].octant < w[1].octant);
                    }
                    for k in kids {
                        assert_eq!(k.depth, node.depth + 1);
                        assert!(node.bounds.contains_box(&k.bounds));
                    }
                }
            }
        }
        assert_eq!(refs, pt.references);
        assert_eq!(deepest, pt.max_depth);
        assert!(pt.max_depth <= p.max_depth.min(OCTREE_DEPTH_LIMIT));
        assert!(pt.references <= n * REFERENCE_BUDGET_PER_TRIANGLE + REFERENCE_BUDGET_FIXED);
    }

    /// Large overlapping triangles with a permissive growth limit: the reference budget
    /// is what stops the duplication, and the depth cap holds whatever is asked.
    #[test]
    fn budget_and_depth_cap_hold() {
        let tris = random_tris(4000, 0.4, 30);
        for shrink in [false, true] {
            let p = SubdivisionParams {
                max_depth: 1000,
                max_leaf_tris: 1,
                max_ref_growth: 8.0,
                shrink,
            };
            let pt = build_pointer_octree(&tris, &p);
            check(&pt, tris.len(), &p);
            assert!(
                pt.references > tris.len() * REFERENCE_BUDGET_PER_TRIANGLE / 2,
                "budget not reached: {}",
                pt.references
            );
        }
        // tiny triangles, deep: the depth cap or f32 resolution stops it
        let tris = random_tris(3000, 1e-9, 31);
        for shrink in [false, true] {
            let p = SubdivisionParams {
                max_depth: 1000,
                max_leaf_tris: 1,
                max_ref_growth: 2.0,
                shrink,
            };
            let pt = build_pointer_octree(&tris, &p);
            check(&pt, tris.len(), &p);
        }
    }

    #[test]
    fn empty_and_tiny() {
        let p = SubdivisionParams {
            max_depth: 8,
            max_leaf_tris: 16,
            max_ref_growth: 2.0,
            shrink: true,
        };
        assert!(build_pointer_octree(&Triangles::default(), &p)
            .arena
            .is_empty());
        let tris = random_tris(5, 0.1, 32);
        let pt = build_pointer_octree(&tris, &p);
        assert_eq!(pt.arena.len(), 1);
        check(&pt, 5, &p);
    }
}
