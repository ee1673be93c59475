//! obvhs's BVH2 as the project builds it, with the map from obvhs primitives to
//! triangles: what `bvh` builds (`crate::bvh`) and the flat conversion
//! (`crate::bvh_flatten`) reads, in a file of its own so neither imports the other.

use obvhs::bvh2::Bvh2;

/// obvhs's tree and how its primitives map to triangles.
pub struct ObvhsTree {
    pub bvh: Bvh2,
    /// `None`: obvhs primitive `p` (a value of `bvh.primitive_indices`) is triangle `p`.
    /// `Some`: triangles with bit-identical boxes were merged into one primitive.
    pub groups: Option<BoxGroups>,
}

/// Triangles grouped by bit-identical bounding box: group `g` holds
/// `ids[start[g]..start[g + 1]]`, ascending. PLOC pairs only mutual nearest
/// neighbours, and among identical boxes every candidate ties, so k copies of a box
/// merge about one pair per pass: depth ~k and O(n*k) build time (10,000 coincident
/// triangles took 16 s). One primitive per distinct box avoids that.
#[derive(Clone, Debug, Default)]
pub struct BoxGroups {
    pub start: Vec<u32>,
    pub ids: Vec<u32>,
}

impl ObvhsTree {
    /// Calls `f` with every triangle id of obvhs primitive `prim`.
    #[inline(always)]
    pub fn for_each_triangle(&self, prim: u32, mut f: impl FnMut(u32)) {
        match &self.groups {
            None => f(prim),
            Some(g) => {
                let range = g.start[prim as usize] as usize..g.start[prim as usize + 1] as usize;
                for &id in &g.ids[range] {
                    f(id);
                }
            }
        }
    }

    pub(crate) fn triangle_count(&self, prim: u32) -> u32 {
        match &self.groups {
            None => 1,
            Some(g) => g.start[prim as usize + 1] - g.start[prim as usize],
        }
    }
}
