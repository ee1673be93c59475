//! The list of structures and the one interface the renderers use.

use crate::geom::Triangles;
use crate::intersect::{Hit, Isect, Query, Ray};
use crate::layout::FlatTree;
use crate::stats::BuildStats;

/// Every structure, with its stable name (used in method names `cpu-cast:<name>`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StructureKind {
    Brute,
    OctreeSeed,
    Octree,
    KdTree,
    Bvh,
    BvhObvhs,
    /// The BVH2 collapsed to 4-wide nodes, SIMD box and triangle tests (`wide_bvh`).
    Bvh4,
    /// The same with 8-wide nodes.
    Bvh8,
    /// The `bvh8` tree traversed by packets of 64 rays (`wide_bvh::ray_packets`).
    Bvh8Packet,
    /// The compressed 8-wide BVH of Ylitie et al. 2017 (`cwbvh`), its own GPU layout.
    Cwbvh,
}

impl StructureKind {
    pub const ALL: [StructureKind; 10] = [
        StructureKind::Brute,
        StructureKind::OctreeSeed,
        StructureKind::Octree,
        StructureKind::KdTree,
        StructureKind::Bvh,
        StructureKind::BvhObvhs,
        StructureKind::Bvh4,
        StructureKind::Bvh8,
        StructureKind::Bvh8Packet,
        StructureKind::Cwbvh,
    ];
    pub fn name(&self) -> &'static str {
        match self {
            StructureKind::Brute => "brute",
            StructureKind::OctreeSeed => "octree-seed",
            StructureKind::Octree => "octree",
            StructureKind::KdTree => "kdtree",
            StructureKind::Bvh => "bvh",
            StructureKind::BvhObvhs => "bvh-obvhs",
            StructureKind::Bvh4 => "bvh4",
            StructureKind::Bvh8 => "bvh8",
            StructureKind::Bvh8Packet => "bvh8-packet",
            StructureKind::Cwbvh => "cwbvh",
        }
    }
    pub fn parse(s: &str) -> Option<StructureKind> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
    /// Structures stored in the shared flat layout (`cwbvh` has its own wide layout).
    pub fn has_flat_layout(&self) -> bool {
        !matches!(
            self,
            StructureKind::Brute
                | StructureKind::BvhObvhs
                | StructureKind::Bvh4
                | StructureKind::Bvh8
                | StructureKind::Bvh8Packet
                | StructureKind::Cwbvh
        )
    }
}

/// A built acceleration structure over a fixed set of triangles.
pub trait Accel: Send + Sync {
    fn kind(&self) -> StructureKind;
    /// Closest hit along `ray` in its range `(t_min, t_max]` by the hit order of [`Hit::better_than`].
    fn intersect(&self, tris: &Triangles, ray: &Ray) -> Hit {
        self.intersect_with(tris, ray, Isect::MollerTrumbore)
    }
    /// The same with the chosen ray/triangle test; the traversal (with its
    /// conservative `ray_box`) is the same for both.
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit;
    /// Any hit in the ray's range (occlusion): the traversal of [`Accel::intersect_with`]
    /// that stops at the first triangle it finds in `(t_min, t_max]`. Returns that hit
    /// (not necessarily the closest) or [`Hit::NONE`].
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit;
    /// [`Accel::intersect_with`] or [`Accel::any_hit_with`] by `query`.
    fn trace(&self, tris: &Triangles, ray: &Ray, isect: Isect, query: Query) -> Hit {
        match query {
            Query::Closest => self.intersect_with(tris, ray, isect),
            Query::Any => self.any_hit_with(tris, ray, isect),
        }
    }
    /// Rays the structure traces together in [`Accel::trace_many`] (1: one at a time);
    /// callers that can group coherent rays (an image tile) hand it that many at once.
    fn packet_rays(&self) -> usize {
        1
    }
    /// [`Accel::trace`] of every ray of `rays` into `out` (the same length): the same
    /// hits, ray by ray, whether traced one by one (the default) or in packets.
    fn trace_many(
        &self,
        tris: &Triangles,
        rays: &[Ray],
        isect: Isect,
        query: Query,
        out: &mut [Hit],
    ) {
        assert_eq!(rays.len(), out.len());
        for (r, o) in rays.iter().zip(out) {
            *o = self.trace(tris, r, isect, query);
        }
    }
    /// The shared flat layout, where the structure has one.
    fn flat(&self) -> Option<&FlatTree>;
    /// The compressed wide layout (`cwbvh` only, [`crate::cwbvh`]).
    fn wide(&self) -> Option<&crate::cwbvh_layout::CwTree> {
        None
    }
    fn stats(&self) -> &BuildStats;
}
