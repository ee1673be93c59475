//! The compressed wide BVH's own layout (`cwbvh`): the 80-byte node `CwNode`, its
//! quantization and decoding, and the tree of nodes and triangle ids that the GPU
//! uploads. Every bit is documented in the module docs of [`crate::cwbvh`], which builds
//! and traverses it; this file imports nothing of the structures, so the `Accel` trait
//! can name the tree without an import cycle.

use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Children per node.
pub const WIDTH: usize = 8;
/// Triangles per leaf slot (3-bit unary count).
pub const MAX_LEAF_TRIS: usize = 3;
/// Triangles per node (the low 24 bits of a hit mask).
pub const MAX_NODE_TRIS: usize = 24;

/// One wide node; see the module docs for every bit.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct CwNode {
    pub p: [f32; 3],
    pub e: [u8; 3],
    pub imask: u8,
    pub child_base: u32,
    pub prim_base: u32,
    pub child_meta: [u8; 8],
    pub qlo_x: [u8; 8],
    pub qhi_x: [u8; 8],
    pub qlo_y: [u8; 8],
    pub qhi_y: [u8; 8],
    pub qlo_z: [u8; 8],
    pub qhi_z: [u8; 8],
}

/// `child_meta` of an internal child in slot `slot`.
pub fn internal_meta(slot: usize) -> u8 {
    0b0010_0000 | (24 + slot as u8)
}

/// `child_meta` of a leaf of `count` (1..=3) triangles at `offset` from `prim_base`.
pub fn leaf_meta(offset: usize, count: usize) -> u8 {
    assert!((1..=MAX_LEAF_TRIS).contains(&count) && offset + count <= MAX_NODE_TRIS);
    ((((1u32 << count) - 1) << 5) | offset as u32) as u8
}

/// The power of two of exponent byte `e` (`e` in 1..=254).
#[inline(always)]
pub fn scale_of(e: u8) -> f32 {
    f32::from_bits((e as u32) << 23)
}

/// The decoded plane `p + q * s` in f32 (the product is exact).
#[inline(always)]
pub fn decode(p: f32, q: u8, s: f32) -> f32 {
    p + q as f32 * s
}

impl CwNode {
    /// The decoded (conservative) box of slot `slot`, as the kernel computes it.
    #[inline(always)]
    pub fn child_box(&self, slot: usize) -> (Vec3, Vec3) {
        let s = [
            scale_of(self.e[0]),
            scale_of(self.e[1]),
            scale_of(self.e[2]),
        ];
        let p = self.p;
        (
            Vec3::new(
                decode(p[0], self.qlo_x[slot], s[0]),
                decode(p[1], self.qlo_y[slot], s[1]),
                decode(p[2], self.qlo_z[slot], s[2]),
            ),
            Vec3::new(
                decode(p[0], self.qhi_x[slot], s[0]),
                decode(p[1], self.qhi_y[slot], s[1]),
                decode(p[2], self.qhi_z[slot], s[2]),
            ),
        )
    }

    pub fn is_internal(&self, slot: usize) -> bool {
        self.imask & (1 << slot) != 0
    }

    /// Node index of the internal child in `slot`.
    pub fn child_index(&self, slot: usize) -> u32 {
        self.child_base + (self.imask as u32 & ((1u32 << slot) - 1)).count_ones()
    }

    /// `prims` range of the leaf child in `slot`.
    pub fn leaf_range(&self, slot: usize) -> std::ops::Range<usize> {
        let m = self.child_meta[slot];
        let first = self.prim_base as usize + (m & 31) as usize;
        first..first + (m >> 5).count_ones() as usize
    }
}

/// The smallest exponent byte whose scale spans `[lo, hi]` in 255 steps, in f32.
pub(crate) fn exponent_for(lo: f32, hi: f32) -> u8 {
    let fits = |e: u8| {
        let top = lo + 255.0 * scale_of(e);
        top.is_finite() && top >= hi
    };
    let ext = hi as f64 - lo as f64;
    let mut e: i32 = if ext > 0.0 {
        ((ext / 255.0).log2().ceil() as i32 + 127).clamp(1, 254)
    } else {
        1
    };
    while e > 1 && fits((e - 1) as u8) {
        e -= 1;
    }
    while !fits(e as u8) {
        e += 1;
        assert!(
            e <= 254,
            "cwbvh: box [{lo}, {hi}] cannot be quantized in f32"
        );
    }
    e as u8
}

/// Largest `q` with `decode(p, q, s) <= x` (`x >= p`).
pub(crate) fn quantize_lo(p: f32, s: f32, x: f32) -> u8 {
    let mut q = (((x as f64 - p as f64) / s as f64).floor()).clamp(0.0, 255.0) as u8;
    while q > 0 && decode(p, q, s) > x {
        q -= 1;
    }
    while q < 255 && decode(p, q + 1, s) <= x {
        q += 1;
    }
    q
}

/// Smallest `q` with `decode(p, q, s) >= x` (`decode(p, 255, s) >= x`).
pub(crate) fn quantize_hi(p: f32, s: f32, x: f32) -> u8 {
    let mut q = (((x as f64 - p as f64) / s as f64).ceil()).clamp(0.0, 255.0) as u8;
    while q < 255 && decode(p, q, s) < x {
        q += 1;
    }
    while q > 0 && decode(p, q - 1, s) >= x {
        q -= 1;
    }
    q
}

/// A child's box grown by 4 ulps of its largest coordinate magnitude on every side.
/// The watertight test works on `vertex - origin` in f32, so near a ray origin lying
/// within rounding of a triangle's plane it can report a (self-)hit a fraction of an
/// ulp of the coordinates outside the triangle's box (AO rays with `t_min = 0` leaving
/// a wall). A BVH2's boxes are usually larger than that by luck; a leaf slot of one
/// flat wall is not, so its box gets the margin explicitly.
pub(crate) fn padded(b: &Aabb) -> Aabb {
    let m = b.min.abs().max(b.max.abs()).max_element();
    let pad = 4.0 * (f32::from_bits(m.to_bits() + 1) - m).max(f32::MIN_POSITIVE);
    Aabb::new(b.min - Vec3::splat(pad), b.max + Vec3::splat(pad))
}

/// The compressed wide BVH in its own layout: nodes (root at 0) and triangle ids.
#[derive(Clone, Debug, Default)]
pub struct CwTree {
    pub nodes: Vec<CwNode>,
    pub prims: Vec<u32>,
}

impl CwTree {
    pub fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<CwNode>() + self.prims.len() * 4
    }
}
