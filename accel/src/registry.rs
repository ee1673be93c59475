//! The registry of structures: builds the one a `StructureKind` names. Its own file so
//! that the contract (`structure.rs`: the `Accel` trait, `StructureKind`) imports none
//! of the structures that implement it.

use crate::geom::Triangles;
use crate::structure::{Accel, StructureKind};

/// Builds `kind` over `tris` with its default parameters.
pub fn build(kind: StructureKind, tris: &Triangles) -> Box<dyn Accel> {
    match kind {
        StructureKind::Brute => Box::new(crate::brute::Brute::build(tris)),
        StructureKind::Bvh => Box::new(crate::bvh::Bvh::build(tris)),
        StructureKind::BvhObvhs => Box::new(crate::bvh::BvhObvhs::build(tris)),
        StructureKind::OctreeSeed => Box::new(crate::octree_seed::OctreeSeed::build(tris)),
        StructureKind::Octree => Box::new(crate::octree::Octree::build(tris)),
        StructureKind::KdTree => Box::new(crate::kdtree::KdTree::build(tris)),
        StructureKind::Bvh4 => Box::new(crate::wide_bvh::Bvh4::build(tris)),
        StructureKind::Bvh8 => Box::new(crate::wide_bvh::Bvh8::build(tris)),
        StructureKind::Bvh8Packet => Box::new(crate::wide_bvh::Bvh8Packet::build(tris)),
        StructureKind::Cwbvh => Box::new(crate::cwbvh::Cwbvh::build(tris)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{uv_sphere, Quads};
    use glam::Vec3;

    #[test]
    fn every_kind_builds_itself() {
        let tris = uv_sphere(Vec3::ZERO, 1.0, 8, 16, Quads::Acb);
        for kind in StructureKind::ALL {
            let a = build(kind, &tris);
            assert_eq!(a.kind(), kind);
            assert_eq!(
                a.flat().is_some(),
                kind.has_flat_layout(),
                "{}",
                kind.name()
            );
        }
    }
}
