//! The one flat layout every structure is stored in, on the CPU and byte for byte on
//! the GPU (`render/src/gpu/shaders/common.wgsl` declares the same struct; a test
//! compares sizes and offsets).
//!
//! ```text
//! Node (32 bytes, #[repr(C)], Pod)
//!   offset  0  min:   [f32; 3]   box minimum
//!   offset 12  first: u32        INTERNAL: index of the first child in `nodes`
//!                                LEAF:     index of the first entry in `prims`
//!                                          (octree-seed: index of its first TRIANGLE cell)
//!                                TRIANGLE: the triangle id (octree-seed only)
//!   offset 16  max:   [f32; 3]   box maximum
//!   offset 28  meta:  u32        bits 0..2  kind: 0 INTERNAL, 1 LEAF, 2 TRIANGLE
//!                                bits 2..5  tag:  kd-tree INTERNAL: split axis (0,1,2);
//!                                                 octree child: its octant in the parent
//!                                                 (bit k = upper half on axis k);
//!                                                 otherwise 0
//!                                bits 5..32 count: INTERNAL: number of children, stored
//!                                                 contiguously at nodes[first..first+count];
//!                                                 LEAF: number of primitives;
//!                                                 TRIANGLE: 1
//! ```
//! Children always follow their parent in the array (index > parent index), so
//! `nodes[0]` is the root. kd-tree INTERNAL nodes have two children (below / above the
//! split) whose boxes are the exact half-cells, so the split position is
//! `nodes[first].max[axis]`.

use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Node {
    pub min: [f32; 3],
    pub first: u32,
    pub max: [f32; 3],
    pub meta: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeKind {
    Internal = 0,
    Leaf = 1,
    Triangle = 2,
}

pub const KIND_BITS: u32 = 2;
pub const TAG_SHIFT: u32 = 2;
pub const TAG_BITS: u32 = 3;
pub const COUNT_SHIFT: u32 = 5;
pub const MAX_COUNT: u32 = (1 << (32 - COUNT_SHIFT)) - 1;

impl Node {
    pub fn new(bounds: &Aabb, kind: NodeKind, first: u32, count: u32, tag: u32) -> Node {
        assert!(count <= MAX_COUNT, "node count {count} exceeds {MAX_COUNT}");
        assert!(tag < (1 << TAG_BITS));
        Node {
            min: bounds.min.to_array(),
            first,
            max: bounds.max.to_array(),
            meta: kind as u32 | (tag << TAG_SHIFT) | (count << COUNT_SHIFT),
        }
    }
    #[inline(always)]
    pub fn kind(&self) -> NodeKind {
        match self.meta & ((1 << KIND_BITS) - 1) {
            0 => NodeKind::Internal,
            1 => NodeKind::Leaf,
            _ => NodeKind::Triangle,
        }
    }
    #[inline(always)]
    pub fn tag(&self) -> u32 {
        (self.meta >> TAG_SHIFT) & ((1 << TAG_BITS) - 1)
    }
    #[inline(always)]
    pub fn count(&self) -> u32 {
        self.meta >> COUNT_SHIFT
    }
    pub fn set_tag(&mut self, tag: u32) {
        self.meta = (self.meta & !(((1 << TAG_BITS) - 1) << TAG_SHIFT)) | (tag << TAG_SHIFT);
    }
    #[inline(always)]
    pub fn bmin(&self) -> Vec3 {
        Vec3::from_array(self.min)
    }
    #[inline(always)]
    pub fn bmax(&self) -> Vec3 {
        Vec3::from_array(self.max)
    }
    pub fn bounds(&self) -> Aabb {
        Aabb::new(self.bmin(), self.bmax())
    }
}

/// What a structure promises about its boxes, checked by [`FlatTree::validate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Promises {
    /// Child boxes lie inside the parent box (octree, kd-tree, BVH: yes).
    pub children_inside_parent: bool,
    /// Every triangle referenced by a leaf overlaps the leaf box (kd-tree with clipped
    /// references: the reference is only where the triangle is; BVH/octree: yes).
    pub leaf_box_bounds_triangles: bool,
}

/// A built structure in the shared layout: nodes (root at 0) and primitive ids.
#[derive(Clone, Debug, Default)]
pub struct FlatTree {
    pub nodes: Vec<Node>,
    pub prims: Vec<u32>,
}

impl FlatTree {
    pub fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>() + self.prims.len() * 4
    }

    /// Checks the invariants of the layout and returns a description of the first
    /// violation. `tri_bounds(i)` gives the box of triangle i; `n_tris` the count.
    pub fn validate(
        &self,
        n_tris: usize,
        tri_bounds: impl Fn(usize) -> Aabb,
        promises: Promises,
    ) -> Result<(), String> {
        if n_tris == 0 {
            return if self.nodes.len() <= 1 {
                Ok(())
            } else {
                Err("empty scene with more than one node".into())
            };
        }
        if self.nodes.is_empty() {
            return Err("no root node".into());
        }
        let mut reached = vec![false; n_tris];
        let mut visited = vec![false; self.nodes.len()];
        let mut stack = vec![0usize];
        // Computed once: scanning per leaf made validate quadratic in the node count.
        let has_triangle_cells = self.nodes.iter().any(|m| m.kind() == NodeKind::Triangle);
        while let Some(i) = stack.pop() {
            if visited[i] {
                return Err(format!("node {i} reached twice (not a tree)"));
            }
            visited[i] = true;
            let n = &self.nodes[i];
            let first = n.first as usize;
            let count = n.count() as usize;
            match n.kind() {
                NodeKind::Internal => {
                    if count == 0 {
                        return Err(format!("internal node {i} has no children"));
                    }
                    if first <= i || first + count > self.nodes.len() {
                        return Err(format!(
                            "internal node {i}: children {first}..{} out of range (nodes {})",
                            first + count,
                            self.nodes.len()
                        ));
                    }
                    for c in first..first + count {
                        if promises.children_inside_parent
                            && !loose_contains(&n.bounds(), &self.nodes[c].bounds())
                        {
                            return Err(format!(
                                "child {c} box {:?} not inside parent {i} box {:?}",
                                self.nodes[c].bounds(),
                                n.bounds()
                            ));
                        }
                        stack.push(c);
                    }
                }
                NodeKind::Leaf => {
                    let ids: Vec<u32> = if has_triangle_cells {
                        // octree-seed: the leaf's children are TRIANGLE cells in `nodes`
                        if first + count > self.nodes.len() {
                            return Err(format!("leaf {i}: triangle cells out of range"));
                        }
                        (first..first + count)
                            .map(|c| {
                                visited[c] = true;
                                self.nodes[c].first
                            })
                            .collect()
                    } else {
                        if first + count > self.prims.len() {
                            return Err(format!(
                                "leaf {i}: prims {first}..{} out of range ({})",
                                first + count,
                                self.prims.len()
                            ));
                        }
                        self.prims[first..first + count].to_vec()
                    };
                    for id in ids {
                        let id = id as usize;
                        if id >= n_tris {
                            return Err(format!("leaf {i} references triangle {id} of {n_tris}"));
                        }
                        if promises.leaf_box_bounds_triangles {
                            let tb = tri_bounds(id);
                            let ov = tb.intersection(&n.bounds());
                            if ov.is_empty() && !loose_contains(&n.bounds(), &tb) {
                                return Err(format!(
                                    "leaf {i} references triangle {id} outside its box"
                                ));
                            }
                        }
                        reached[id] = true;
                    }
                }
                NodeKind::Triangle => {
                    return Err(format!("TRIANGLE cell {i} reached as a tree node"))
                }
            }
        }
        if let Some(missing) = reached.iter().position(|r| !r) {
            // Degenerate (zero-area) triangles may legitimately be dropped by a builder
            // only when they cannot be hit; we require every triangle to be present.
            return Err(format!("triangle {missing} is not reachable from the root"));
        }
        Ok(())
    }
}

/// Containment with a tolerance of a few ulps (builders compute child boxes in f32).
fn loose_contains(outer: &Aabb, inner: &Aabb) -> bool {
    if inner.is_empty() {
        return true;
    }
    let tol = (outer.extent().max_element().abs()
        + outer.min.abs().max(outer.max.abs()).max_element())
        * 4.0
        * f32::EPSILON;
    (inner.min + tol).cmpge(outer.min).all() && (inner.max - tol).cmple(outer.max).all()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn node_is_32_bytes_and_bits_roundtrip() {
        assert_eq!(std::mem::size_of::<Node>(), 32);
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let n = Node::new(&b, NodeKind::Internal, 7, 123456, 5);
        assert_eq!(n.kind(), NodeKind::Internal);
        assert_eq!(n.tag(), 5);
        assert_eq!(n.count(), 123456);
        assert_eq!(n.first, 7);
        let l = Node::new(&b, NodeKind::Leaf, 0, MAX_COUNT, 0);
        assert_eq!(l.kind(), NodeKind::Leaf);
        assert_eq!(l.count(), MAX_COUNT);
    }
}
