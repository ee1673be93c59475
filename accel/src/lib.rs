//! `accel`: triangle storage, the ray and its intersection tests, the one flat node
//! layout shared by every acceleration structure, the structures themselves (linear
//! octree as in the seed, improved octree, SAH kd-tree, BVH from obvhs) and their CPU
//! traversal, and the f64 oracle (brute force and a conservative BVH). Nothing here knows about wgpu, images or reports.

mod box_groups;
pub mod brute;
pub mod bvh;
pub mod bvh_f64;
mod bvh_flatten;
mod bvh_morton;
pub mod cwbvh;
pub mod cwbvh_layout;
pub mod geom;
pub mod intersect;
pub mod kdtree;
pub mod layout;
pub mod lbvh;
pub mod obvhs_tree;
pub mod octree;
pub mod octree_build;
pub mod octree_seed;
pub mod oracle;
pub mod registry;
mod simd_switch;
pub mod stack;
pub mod stats;
pub mod structure;
#[cfg(test)]
mod test_util;
pub mod traverse;
pub mod watertight_error;
pub mod wide_bvh;
mod wide_children;

pub use geom::{Aabb, Triangles};
pub use intersect::{Hit, Ray};
pub use layout::{FlatTree, Node, NodeKind};
pub use stats::BuildStats;
pub use structure::{Accel, StructureKind};
