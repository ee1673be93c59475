//! `cwbvh`: the compressed wide BVH of Ylitie, Karras and Laine (HPG 2017), 8 children
//! per node with 8-bit quantized child boxes, and its CPU traversal, which is the
//! oracle of the WGSL kernel (`render/src/gpu/shaders/cast_cwbvh.wgsl`, a transcription
//! operation for operation).
//!
//! **A second layout.** The shared flat layout ([`crate::layout`]) holds one box per
//! 32-byte node; a wide node holds eight boxes of 6 bytes each plus the per-node frame
//! that decodes them, 80 bytes, and its children are addressed by bit masks instead of a
//! count. Fitting it into `Node` would mean ten flat nodes per wide node and give up the
//! point of the compression (one 80-byte read per 8 child tests), so it is its own Pod
//! type, uploaded byte for byte, with its own WGSL mirror `CwNode`
//! (`tests/tests/gpu_layout.rs` compares sizes and offsets with naga).
//!
//! ```text
//! CwNode (80 bytes, #[repr(C)], Pod)               WGSL CwNode
//!   offset  0  p:          [f32; 3]  frame origin   p: vec3f
//!   offset 12  e:          [u8; 3]   scale exponents  } e_imask: u32: bytes 0..3 e[x,y,z],
//!   offset 15  imask:      u8        internal slots   }          byte 3 imask
//!   offset 16  child_base: u32       index in `nodes` of the first internal child
//!   offset 20  prim_base:  u32       index in `prims` of the first leaf triangle
//!   offset 24  child_meta: [u8; 8]   per slot, see below          child_meta: vec2u
//!   offset 32  qlo_x:      [u8; 8]   per slot quantized box      qlo_x: vec2u
//!   offset 40  qhi_x, 48 qlo_y, 56 qhi_y, 64 qlo_z, 72 qhi_z (each [u8; 8] / vec2u)
//! ```
//! Byte `s` of an `[u8; 8]` is slot `s` (little endian: byte `s & 3` of word `s >> 2`).
//!
//! - **Scale.** Axis `k` has the power of two `s_k = f32::from_bits(e[k] << 23)`
//!   (`e[k]` in `1..=254`). Slot `i`'s box on axis `k` is
//!   `[p_k + qlo_k[i] * s_k, p_k + qhi_k[i] * s_k]`, evaluated in f32. `q * s_k` is
//!   exact (an 8-bit integer times a power of two, checked finite at build), so the one
//!   rounding is the addition and a fused multiply-add gives the same bits: CPU and GPU
//!   decode the same box.
//! - **`child_meta[i]`**: `0` an empty slot; an internal child: `0b001_00000 | (24 + i)`
//!   (and bit `i` of `imask` set); a leaf child of `c` triangles (1..=3):
//!   `unary(c) << 5 | offset`, `unary = 0b001, 0b011, 0b111`, its triangles at
//!   `prims[prim_base + offset ..][..c]`, `offset + c <= 24`.
//! - Internal children are stored contiguously from `child_base` in slot order: the
//!   child in slot `i` is `nodes[child_base + popcount(imask & ((1 << i) - 1))]`. Every
//!   child index is larger than its parent's; `nodes[0]` is the root.
//! - **Slot order.** Slots are assigned by the paper's rule (greedy, as obvhs): for a
//!   ray of octant `o` (`Ray::octant`) the child expected nearest sits in slot `o`, and
//!   the traversal visits hit internal children by increasing `slot ^ o`.
//!
//! **Conservative quantization.** Per node, `p` is the exact minimum of its children's
//! boxes, `s_k` the smallest power of two with `p_k + 255 * s_k >= max_k` *in f32*; a
//! child's lower bound is the largest `q` whose decoded value is `<=` its exact minimum,
//! the upper bound the smallest `q` whose decoded value is `>=` its exact maximum, both
//! found by evaluating the decode itself. So every decoded box contains its child's
//! exact box, which contains its triangles' vertices: a box never excludes a point of
//! its triangles (tested on the built-in scenes and random triangles). The exact boxes
//! are first grown by 4 ulps of their largest coordinate (`padded`): the watertight
//! test can report a self-hit that far outside a triangle's box (an AO ray with
//! `t_min = 0` leaving a flat wall), which brute force keeps. The ray/box
//! test on the decoded box is the shared conservative [`ray_box`].
//!
//! **Build.** The project's BVH2 ([`crate::bvh::Bvh`], obvhs PLOC with our boxes and
//! depth cap), its binary leaves of more than 3 triangles first split into halves along
//! their largest centroid axis, is collapsed by the paper's SAH dynamic program
//! (`crate::wide_children`): each wide node's children are the forest of at most 8
//! binary subtrees of least cost, a subtree of at most 3 triangles either a leaf slot or
//! a node of its own, whichever costs less (`C_NODE`, `C_TRI`). Every wide node consumes
//! at least one binary level, so the wide tree is no deeper than the binary one (the
//! BVH2 with its big leaves split: a leaf of many coincident triangles adds levels). It
//! replaced a greedy collapse that opened the largest child of more than 3 triangles
//! (NOTES.md v25).
//!
//! **Traversal** ([`Cwbvh::intersect_counted`]): the paper's node-group stack. A group
//! is `(child_base, hits << 24 | imask)`: the hit internal children of one node, by
//! visit priority; a triangle group `(prim_base, 24-bit mask)` holds the hit leaves'
//! triangles and is tested right after its node. Each node tests its 8 slots with
//! `ray_box(.., prune_t(best.t))`; groups carry no distances, so nothing is culled when
//! a group is popped (correct, only more work). The stack holds at most one group per
//! level of the current path: the depth of the deepest node entries.

use crate::bvh::Bvh;
pub use crate::cwbvh_layout::*;
use crate::geom::{Aabb, Triangles};
use crate::intersect::{
    prune_t, ray_box, Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight,
};
use crate::layout::{FlatTree, NodeKind};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};
use crate::wide_children::{Candidate, WideChildren};
use glam::Vec3;
use std::time::Instant;

/// The collapse's costs, relative: one node's test of its 8 child boxes, and one
/// triangle test (about a third of a node's, as the GPU kernel runs them).
const C_NODE: f32 = 1.0;
const C_TRI: f32 = 0.3;

/// The binary tree the collapse works on: the BVH2 with its big leaves split.
struct BinNode {
    bounds: Aabb,
    count: usize,
    /// `Some((a, b))`: children; `None`: a leaf of `ids[first..first + count]`.
    kids: Option<(usize, usize)>,
    first: usize,
}

struct Binary {
    nodes: Vec<BinNode>,
    ids: Vec<u32>,
}

impl Binary {
    fn from_bvh2(tree: &FlatTree, tris: &Triangles) -> Binary {
        let mut b = Binary {
            nodes: Vec::new(),
            ids: Vec::new(),
        };
        if !tree.nodes.is_empty() {
            b.add(tree, tris, 0);
        }
        b
    }

    fn push(&mut self, n: BinNode) -> usize {
        self.nodes.push(n);
        self.nodes.len() - 1
    }

    fn add(&mut self, tree: &FlatTree, tris: &Triangles, i: usize) -> usize {
        let n = &tree.nodes[i];
        let first = n.first as usize;
        match n.kind() {
            NodeKind::Internal => {
                assert_eq!(n.count(), 2, "cwbvh: the BVH2 node {i} is not binary");
                let a = self.add(tree, tris, first);
                let c = self.add(tree, tris, first + 1);
                let bounds = self.nodes[a].bounds.union(&self.nodes[c].bounds);
                let count = self.nodes[a].count + self.nodes[c].count;
                self.push(BinNode {
                    bounds,
                    count,
                    kids: Some((a, c)),
                    first: 0,
                })
            }
            _ => {
                let start = self.ids.len();
                self.ids
                    .extend_from_slice(&tree.prims[first..first + n.count() as usize]);
                self.leaf(tris, start, n.count() as usize)
            }
        }
    }

    /// A leaf over `ids[start..start + count]`, split in halves while over 3.
    fn leaf(&mut self, tris: &Triangles, start: usize, count: usize) -> usize {
        let mut bounds = Aabb::EMPTY;
        let mut cb = Aabb::EMPTY;
        for &id in &self.ids[start..start + count] {
            bounds = bounds.union(&tris.bounds_of(id as usize));
            cb.grow(tris.centroid(id as usize));
        }
        if count <= MAX_LEAF_TRIS {
            return self.push(BinNode {
                bounds,
                count,
                kids: None,
                first: start,
            });
        }
        let axis = cb.largest_axis();
        self.ids[start..start + count].sort_by(|&x, &y| {
            let (cx, cy) = (
                tris.centroid(x as usize)[axis],
                tris.centroid(y as usize)[axis],
            );
            cx.total_cmp(&cy).then(x.cmp(&y))
        });
        let half = count / 2;
        let a = self.leaf(tris, start, half);
        let c = self.leaf(tris, start + half, count - half);
        self.push(BinNode {
            bounds,
            count,
            kids: Some((a, c)),
            first: 0,
        })
    }

    /// Triangle ids of binary node `i`'s subtree, appended to `out`.
    fn gather(&self, i: usize, out: &mut Vec<u32>) {
        let n = &self.nodes[i];
        match n.kids {
            Some((a, b)) => {
                self.gather(a, out);
                self.gather(b, out);
            }
            None => out.extend_from_slice(&self.ids[n.first..n.first + n.count]),
        }
    }
}

/// Slot of each child (the paper's assignment, greedy): slot `s` wants the child whose
/// centroid lies furthest against the direction of octant `s`.
fn assign_slots(centroids: &[Vec3], centre: Vec3) -> [usize; WIDTH] {
    let dir = |s: usize| {
        Vec3::new(
            if s & 1 != 0 { -1.0 } else { 1.0 },
            if s & 2 != 0 { -1.0 } else { 1.0 },
            if s & 4 != 0 { -1.0 } else { 1.0 },
        )
    };
    let mut slot_of = [usize::MAX; WIDTH];
    let mut filled = [false; WIDTH];
    for _ in 0..centroids.len() {
        let mut best = (f32::INFINITY, usize::MAX, usize::MAX);
        for (c, &cc) in centroids.iter().enumerate() {
            if slot_of[c] != usize::MAX {
                continue;
            }
            for (s, &f) in filled.iter().enumerate() {
                let cost = dir(s).dot(cc - centre);
                if !f && (cost < best.0 || best.1 == usize::MAX) {
                    best = (cost, c, s);
                }
            }
        }
        slot_of[best.1] = best.2;
        filled[best.2] = true;
    }
    slot_of
}

/// Node visits and triangle tests of one traversal (the kernel's debug counters).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Visits {
    pub nodes: u32,
    pub tris: u32,
}

/// The compressed wide BVH with its CPU traversal.
pub struct Cwbvh {
    tree: CwTree,
    /// Deepest node (root 0): the traversal stack needs that many groups.
    depth: u32,
    stats: BuildStats,
}

struct Emit<'a> {
    bin: &'a Binary,
    choice: WideChildren,
    tree: CwTree,
    depth: u32,
    stats: BuildStats,
    root_area: f64,
}

impl Emit<'_> {
    /// Fills `tree.nodes[at]` from binary node `b` and recurses into its internal slots.
    fn node(&mut self, at: usize, b: usize, depth: u32) {
        self.depth = self.depth.max(depth);
        let mut kids = Vec::with_capacity(WIDTH);
        self.choice.children(b, &mut kids);
        let boxes: Vec<Aabb> = kids
            .iter()
            .map(|&k| padded(&self.bin.nodes[k].bounds))
            .collect();
        let bounds = boxes.iter().fold(Aabb::EMPTY, |acc, b| acc.union(b));
        let centroids: Vec<Vec3> = kids
            .iter()
            .map(|&k| self.bin.nodes[k].bounds.center())
            .collect();
        let slot_of = assign_slots(&centroids, bounds.center());
        let mut by_slot = [usize::MAX; WIDTH];
        let mut box_of = [Aabb::EMPTY; WIDTH];
        for (c, &s) in slot_of[..kids.len()].iter().enumerate() {
            by_slot[s] = kids[c];
            box_of[s] = boxes[c];
        }
        let p = bounds.min;
        let e = [
            exponent_for(p.x, bounds.max.x),
            exponent_for(p.y, bounds.max.y),
            exponent_for(p.z, bounds.max.z),
        ];
        let s = [scale_of(e[0]), scale_of(e[1]), scale_of(e[2])];
        let mut n = CwNode {
            p: p.to_array(),
            e,
            prim_base: self.tree.prims.len() as u32,
            child_base: self.tree.nodes.len() as u32,
            ..Default::default()
        };
        self.stats.nodes += 1;
        self.stats.sah_cost += bounds.area() as f64 / self.root_area;
        let mut inner = Vec::new();
        let mut offset = 0;
        for (slot, &k) in by_slot.iter().enumerate() {
            if k == usize::MAX {
                continue;
            }
            let bx = &box_of[slot];
            n.qlo_x[slot] = quantize_lo(p.x, s[0], bx.min.x);
            n.qlo_y[slot] = quantize_lo(p.y, s[1], bx.min.y);
            n.qlo_z[slot] = quantize_lo(p.z, s[2], bx.min.z);
            n.qhi_x[slot] = quantize_hi(p.x, s[0], bx.max.x);
            n.qhi_y[slot] = quantize_hi(p.y, s[1], bx.max.y);
            n.qhi_z[slot] = quantize_hi(p.z, s[2], bx.max.z);
            if !self.choice.is_leaf(k) {
                n.imask |= 1 << slot;
                n.child_meta[slot] = internal_meta(slot);
                inner.push(k);
            } else {
                let mut ids = Vec::new();
                self.bin.gather(k, &mut ids);
                n.child_meta[slot] = leaf_meta(offset, ids.len());
                offset += ids.len();
                self.tree.prims.extend_from_slice(&ids);
                self.stats.leaves += 1;
                self.stats.references += ids.len();
                self.stats.mean_leaf_depth += (depth + 1) as f64;
                let (lo, hi) = n.child_box(slot);
                self.stats.sah_cost +=
                    Aabb::new(lo, hi).area() as f64 / self.root_area * ids.len() as f64;
            }
        }
        let base = self.tree.nodes.len();
        self.tree
            .nodes
            .resize(base + inner.len(), CwNode::default());
        self.tree.nodes[at] = n;
        for (j, &k) in inner.iter().enumerate() {
            self.node(base + j, k, depth + 1);
        }
    }
}

impl Cwbvh {
    pub fn build(tris: &Triangles) -> Cwbvh {
        let t0 = Instant::now();
        let bvh2 = Bvh::build(tris);
        Cwbvh::from_bvh2(bvh2.tree(), tris, t0)
    }

    /// Collapses a binary tree in the flat layout (every internal node with two
    /// children) over `tris`. `t0`: when the build began (for the build time).
    pub fn from_bvh2(bvh2: &FlatTree, tris: &Triangles, t0: Instant) -> Cwbvh {
        let bin = Binary::from_bvh2(bvh2, tris);
        let choice = WideChildren::new(bin.nodes.len(), WIDTH, 0..bin.nodes.len(), |i| {
            let n = &bin.nodes[i];
            let area = n.bounds.area();
            Candidate {
                kids: n.kids,
                node_cost: area * C_NODE,
                leaf_cost: (n.count <= MAX_LEAF_TRIS).then_some(area * C_TRI * n.count as f32),
            }
        });
        let mut em = Emit {
            bin: &bin,
            choice,
            tree: CwTree::default(),
            depth: 0,
            stats: BuildStats::default(),
            root_area: 1.0,
        };
        if let Some(root) = bin.nodes.last() {
            em.root_area = (root.bounds.area() as f64).max(f32::MIN_POSITIVE as f64);
            em.tree.nodes.push(CwNode::default());
            em.node(0, bin.nodes.len() - 1, 0);
        }
        let mut stats = em.stats;
        stats.build_ms = t0.elapsed().as_secs_f64() * 1e3;
        stats.bytes = em.tree.bytes();
        // a leaf slot of a node at depth d is at depth d + 1
        stats.max_leaf_depth = if stats.leaves > 0 { em.depth + 1 } else { 0 };
        if stats.leaves > 0 {
            stats.mean_leaf_depth /= stats.leaves as f64;
            stats.mean_prims_per_leaf = stats.references as f64 / stats.leaves as f64;
        }
        Cwbvh {
            tree: em.tree,
            depth: em.depth,
            stats,
        }
    }

    pub fn tree(&self) -> &CwTree {
        &self.tree
    }

    /// Deepest node (root 0); the stack needs `depth.max(1)` groups.
    pub fn max_depth(&self) -> u32 {
        self.depth
    }

    /// The closest hit in the ray's range, and the nodes and triangles the traversal
    /// visited: the algorithm of `cast_cwbvh.wgsl`, step for step (module docs).
    pub fn intersect_counted<T: TriangleTest>(&self, tris: &Triangles, ray: &Ray) -> (Hit, Visits) {
        self.trace_counted::<T, false>(tris, ray)
    }

    /// The traversal of [`Cwbvh::intersect_counted`]; with `ANY`, it returns at the
    /// first hit in the ray's range (occlusion). Starts at [`Hit::start`], so hits count
    /// for `t` in `(max(0, t_min), t_max]` and boxes beyond `t_max` are pruned.
    pub fn trace_counted<T: TriangleTest, const ANY: bool>(
        &self,
        tris: &Triangles,
        ray: &Ray,
    ) -> (Hit, Visits) {
        let test = T::for_ray(ray);
        let nodes = &self.tree.nodes;
        let mut best = Hit::start(ray);
        let mut visits = Visits::default();
        if nodes.is_empty() {
            return (Hit::NONE, visits);
        }
        let oct_inv = ray.octant() ^ 7;
        let mut stack: Vec<(u32, u32)> = Vec::with_capacity(self.depth.max(1) as usize);
        // the root: the one internal child of a virtual group (hit bit 31, no imask bits
        // below any slot, so its index is child_base + 0 = 0)
        let mut group = (0u32, 0x8000_0000u32);
        loop {
            if group.1 & 0xff00_0000 != 0 {
                let bit = 31 - (group.1 & 0xff00_0000).leading_zeros();
                let hits_imask = group.1;
                group.1 &= !(1u32 << bit);
                if group.1 & 0xff00_0000 != 0 {
                    stack.push(group);
                }
                let slot = (bit - 24) ^ oct_inv;
                let idx = group.0 + (hits_imask & ((1u32 << slot) - 1)).count_ones();
                let n = &nodes[idx as usize];
                visits.nodes += 1;
                let mut hits = 0u32;
                let mut tri_hits = 0u32;
                for slot in 0..WIDTH {
                    let m = n.child_meta[slot] as u32;
                    if m == 0 {
                        continue;
                    }
                    let (lo, hi) = n.child_box(slot);
                    if ray_box(ray, lo, hi, prune_t(best.t)).is_none() {
                        continue;
                    }
                    if n.is_internal(slot) {
                        hits |= 1u32 << (24 + (slot as u32 ^ oct_inv));
                    } else {
                        tri_hits |= (m >> 5) << (m & 31);
                    }
                }
                group = (n.child_base, hits | n.imask as u32);
                while tri_hits != 0 {
                    let b = 31 - tri_hits.leading_zeros();
                    tri_hits &= !(1u32 << b);
                    let id = self.tree.prims[(n.prim_base + b) as usize];
                    visits.tris += 1;
                    test.test(tris, id, ray, &mut best);
                    if ANY && best.is_hit() {
                        return (best, visits);
                    }
                }
                continue;
            }
            match stack.pop() {
                Some(g) => group = g,
                None => return (best.or_none(), visits),
            }
        }
    }
}

impl Accel for Cwbvh {
    fn kind(&self) -> StructureKind {
        StructureKind::Cwbvh
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.intersect_counted::<MollerTrumbore>(tris, ray).0,
            Isect::Watertight => self.intersect_counted::<Watertight>(tris, ray).0,
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.trace_counted::<MollerTrumbore, true>(tris, ray).0,
            Isect::Watertight => self.trace_counted::<Watertight, true>(tris, ray).0,
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        None
    }
    fn wide(&self) -> Option<&CwTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn huge_coordinates_build() {
        // box areas that overflow f32: the SAH collapse still gives a tree of every triangle
        let mut tris = crate::test_util::random_tris(300, 0.2, 3);
        tris.v[5][0] = 1.5e19;
        tris.v[5][1] = -1.5e19;
        let c = Cwbvh::build(&tris);
        assert_eq!(c.stats().references, 300);
        assert!(c.tree().nodes.len() > 1);
    }

    #[test]
    fn node_is_80_bytes() {
        assert_eq!(std::mem::size_of::<CwNode>(), 80);
        assert_eq!(std::mem::offset_of!(CwNode, child_base), 16);
        assert_eq!(std::mem::offset_of!(CwNode, child_meta), 24);
        assert_eq!(std::mem::offset_of!(CwNode, qhi_z), 72);
        assert_eq!(leaf_meta(2, 3), 0b1110_0010);
        assert_eq!(internal_meta(5), 0b0011_1101);
    }

    #[test]
    fn quantization_bounds_are_tight_and_conservative() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let scale = 10f32.powi(rng.gen_range(-6..8));
            let off = if rng.gen_bool(0.5) {
                0.0
            } else {
                10f32.powi(rng.gen_range(0..8))
            };
            let mut v: Vec<f32> = (0..4)
                .map(|_| off + rng.gen_range(-1.0..1.0) * scale)
                .collect();
            v.sort_by(f32::total_cmp);
            let (lo, a, b, hi) = (v[0], v[1], v[2], v[3]);
            let e = exponent_for(lo, hi);
            let s = scale_of(e);
            assert!(decode(lo, 255, s) >= hi);
            assert!(e == 1 || decode(lo, 255, scale_of(e - 1)) < hi);
            let (ql, qh) = (quantize_lo(lo, s, a), quantize_hi(lo, s, b));
            assert!(
                decode(lo, ql, s) <= a && decode(lo, qh, s) >= b,
                "{lo} {a} {b} {hi}"
            );
            assert!(ql == 255 || decode(lo, ql + 1, s) > a);
            assert!(qh == 0 || decode(lo, qh - 1, s) < b);
        }
    }
}
