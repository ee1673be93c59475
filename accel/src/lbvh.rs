//! The CPU twin of the GPU LBVH builder (`render/src/gpu/build/`): the same Morton
//! codes, the same sort result, the same Karras (2012) hierarchy and the same output
//! in the flat layout, written serially and simply so that the GPU build can be
//! checked against it bit for bit.
//!
//! The build, step by step (each step is one or more GPU kernels):
//!
//! 1. **Centroids and bounds.** Per triangle its box (min / max of the three vertices,
//!    exact) and `c2 = box.min + box.max` (twice the box centre: one rounded add, no
//!    multiply, so no fused multiply-add can change it); the scene bounds of `c2` (a
//!    min / max reduction, exact).
//! 2. **Morton codes, 30 bits.** Per axis the extent `E = cmax - cmin` sets a
//!    power-of-two scale `s = 2^k` with `E * s` in `[512, 1024)` ([`axis_scale`]: from
//!    the exponent bits, no division), and the cell is `min(floor((c2 - cmin) * s),
//!    1023)`: a rounded subtract and an exact multiply, so CPU and GPU agree bit for
//!    bit. (A power of two wastes at most one bit per axis against a division by the
//!    extent, and makes the code independent of the GPU's division accuracy.) An axis
//!    of zero or denormal extent (exponent field 0) gets scale 0: cell 0.
//! 3. **Sort.** (code, triangle id) pairs, stably by code from id order: ties in code
//!    are in increasing id, so the order is a total order on (code, id).
//! 4. **Hierarchy** ([`karras_node`]): Karras's construction over the sorted keys, with
//!    `delta(i, j)` the common prefix length of the augmented keys `code << 32 | j`
//!    (`clz(code_i ^ code_j)`, or `32 + clz(i ^ j)` when the codes are equal): every
//!    key distinct, so the tree is unique. Internal node `i` in `0..n-1` (root 0),
//!    leaf `k` the k-th sorted triangle.
//! 5. **Boxes.** Leaf: its triangle's box; internal: `min(left, right)`,
//!    `max(left, right)` per component (exact). On the GPU one thread per leaf climbs,
//!    the second arrival at a node computes it.
//! 6. **Output order** ([`Order`]). The flat layout needs the two children of a node
//!    contiguous and after it. Internal nodes are first sorted by their prefix length
//!    `delta` (ties by index: a stable counting sort, two more radix passes on the
//!    GPU). A child's prefix is strictly longer than its parent's (the parent's range
//!    splits at its first differing bit, which the child's keys then share), so this is
//!    a topological order, root first (the only node of the smallest prefix).
//!    - [`Order::DepthFirst`] (the default, `bvh`'s own order): the root's children at
//!      1 and 2; the pair of a left child right after its parent's pair (`pair + 2`),
//!      the pair of a right child after the left subtree (`pair + 2 leaves(left)`). On
//!      the GPU this is computed top down, one dispatch per prefix length (at most 64),
//!      each over the nodes of that length, whose parents an earlier dispatch placed.
//!    - [`Order::Prefix`]: the children of internal node `i` at `1 + 2 rank(i)` (rank
//!      in the prefix order). A child `j` lands at `1 + 2 rank(parent) + side` and its
//!      own children at `1 + 2 rank(j)`, beyond that.
//!
//!    Either way children follow parents, and the root is node 0; the `bvh` kernel
//!    reads either (it follows `first` and assumes no order).
//! 7. **Leaves** hold one triangle: LEAF, `first = k`, count 1, and `prims[k]` = the
//!    k-th sorted triangle id (the triangle buffer itself stays in scene order).
//!
//! Depth: the prefix length strictly increases down the tree and is at most 63 at an
//! internal node (`32 + clz(i ^ j)` with `i != j`), so at most 64 internal nodes lie on
//! any path: the deepest leaf is at depth <= 64, and the `bvh` kernel's stack of
//! `depth` entries never exceeds 64.
//!
//! Signed zeros: `min` / `max` of `+0.0` and `-0.0` may return either on a GPU, so
//! boxes may differ from this twin in the sign of a zero; [`same_bits`] compares with
//! `-0.0 == +0.0` and is otherwise bit for bit.

use crate::geom::{Aabb, Triangles};
use crate::intersect::{ray_box, Hit, MollerTrumbore, Ray, TriangleTest};
use crate::layout::{FlatTree, Node, NodeKind};
use crate::traverse::traverse_ordered;
use std::ops::ControlFlow;

/// Bit 31 of a child reference in [`Lbvh::children`]: the child is a leaf.
pub const LEAF_BIT: u32 = 1 << 31;
/// No parent (the root).
pub const NONE: u32 = u32::MAX;
/// The deepest leaf any LBVH can have (module docs).
pub const MAX_DEPTH: u32 = 64;

/// Every intermediate result of the build, for tests against the GPU's.
#[derive(Clone, Debug, Default)]
pub struct Lbvh {
    /// Bounds of `c2 = box.min + box.max` over the triangles: min xyz, max xyz.
    pub c2_bounds: [f32; 6],
    /// Morton codes in sorted order, and the triangle id of each.
    pub codes: Vec<u32>,
    pub ids: Vec<u32>,
    /// Per internal node: left and right child (leaf index | [`LEAF_BIT`], or an
    /// internal index).
    pub children: Vec<[u32; 2]>,
    /// Per internal node: the common prefix length of its range (the rank key).
    pub delta: Vec<u32>,
    /// Per internal node: its position in the prefix order (root 0).
    pub rank: Vec<u32>,
    /// Per internal node: leaves under its left child.
    pub left_leaves: Vec<u32>,
    /// Per internal node: where its pair of children is in `tree.nodes` ([`Order`]).
    pub pair: Vec<u32>,
    /// Per internal node: its box.
    pub boxes: Vec<Aabb>,
    /// The output, in the flat layout (`nodes.len() == 2n - 1`, `prims == ids`).
    pub tree: FlatTree,
    /// Depth of the deepest leaf (root 0).
    pub depth: u32,
}

/// The power-of-two scale of an axis of extent `e` (module docs, step 2).
pub fn axis_scale(e: f32) -> f32 {
    let ex = (e.to_bits() >> 23) & 0xff;
    if !(9..=254).contains(&ex) {
        return 0.0;
    }
    // e = m 2^(ex - 127), m in [1, 2): s = 2^(136 - ex) puts e*s in [512, 1024).
    f32::from_bits((263 - ex) << 23)
}

/// Spreads the low 10 bits of `x` to every third bit.
pub fn expand_bits(x: u32) -> u32 {
    let mut x = x & 1023;
    x = x.wrapping_mul(0x0001_0001) & 0xFF00_00FF;
    x = x.wrapping_mul(0x0000_0101) & 0x0F00_F00F;
    x = x.wrapping_mul(0x0000_0011) & 0xC30C_30C3;
    x = x.wrapping_mul(0x0000_0005) & 0x4924_9249;
    x
}

/// The cell of `c2` on an axis: `min(floor((c2 - cmin) * s), 1023)`.
pub fn cell(c2: f32, cmin: f32, s: f32) -> u32 {
    let q = ((c2 - cmin) * s).clamp(0.0, 1023.0);
    q as u32
}

/// The 30-bit Morton code of a triangle box (x in the highest bit of each triple).
pub fn morton(b: &Aabb, c2_bounds: &[f32; 6]) -> u32 {
    let c2 = b.min + b.max;
    let mut m = 0;
    for (a, c) in c2.to_array().into_iter().enumerate() {
        let s = axis_scale(c2_bounds[3 + a] - c2_bounds[a]);
        m |= expand_bits(cell(c, c2_bounds[a], s)) << (2 - a);
    }
    m
}

/// `delta(i, j)` over the sorted codes (module docs, step 4); -1 outside `0..n`.
pub fn delta(codes: &[u32], i: i64, j: i64) -> i32 {
    if j < 0 || j >= codes.len() as i64 {
        return -1;
    }
    let (a, b) = (codes[i as usize], codes[j as usize]);
    if a == b {
        32 + ((i ^ j) as u32).leading_zeros() as i32
    } else {
        (a ^ b).leading_zeros() as i32
    }
}

/// Karras's internal node `i`: its children (leaf | [`LEAF_BIT`] or internal) and
/// its prefix length.
pub fn karras_node(codes: &[u32], i: usize) -> ([u32; 2], u32) {
    let i = i as i64;
    let d: i64 = if delta(codes, i, i + 1) - delta(codes, i, i - 1) >= 0 {
        1
    } else {
        -1
    };
    let dmin = delta(codes, i, i - d);
    let mut lmax: i64 = 2;
    while delta(codes, i, i + lmax * d) > dmin {
        lmax *= 2;
    }
    let mut l: i64 = 0;
    let mut t = lmax / 2;
    while t >= 1 {
        if delta(codes, i, i + (l + t) * d) > dmin {
            l += t;
        }
        t /= 2;
    }
    let j = i + l * d;
    let dnode = delta(codes, i, j);
    let mut s: i64 = 0;
    let mut t = l;
    loop {
        t = (t + 1) >> 1;
        if delta(codes, i, i + (s + t) * d) > dnode {
            s += t;
        }
        if t <= 1 {
            break;
        }
    }
    let gamma = i + s * d + d.min(0);
    let left = if i.min(j) == gamma {
        gamma as u32 | LEAF_BIT
    } else {
        gamma as u32
    };
    let right = if i.max(j) == gamma + 1 {
        (gamma + 1) as u32 | LEAF_BIT
    } else {
        (gamma + 1) as u32
    };
    ([left, right], dnode as u32)
}

/// Leaves under the left child `left` of internal node `i`: its range is
/// `[min(i, j), gamma]`, and `gamma` is `left` (leaf or internal index alike).
fn left_leaves(codes: &[u32], i: usize, left: u32) -> u32 {
    let gamma = left & !LEAF_BIT;
    let (lo, _) = range(codes, i);
    gamma - lo + 1
}

/// The range `[lo, hi]` of sorted leaves under internal node `i` (Karras's `i` and `j`).
pub fn range(codes: &[u32], i: usize) -> (u32, u32) {
    let ii = i as i64;
    let d: i64 = if delta(codes, ii, ii + 1) - delta(codes, ii, ii - 1) >= 0 {
        1
    } else {
        -1
    };
    let dmin = delta(codes, ii, ii - d);
    let mut lmax: i64 = 2;
    while delta(codes, ii, ii + lmax * d) > dmin {
        lmax *= 2;
    }
    let mut l: i64 = 0;
    let mut t = lmax / 2;
    while t >= 1 {
        if delta(codes, ii, ii + (l + t) * d) > dmin {
            l += t;
        }
        t /= 2;
    }
    let j = ii + l * d;
    (ii.min(j) as u32, ii.max(j) as u32)
}

fn union(a: &Aabb, b: &Aabb) -> Aabb {
    Aabb {
        min: a.min.min(b.min),
        max: a.max.max(b.max),
    }
}

/// Where the output puts each internal node's pair of children (module docs, step 6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Order {
    /// Depth first, left subtree first: the pair of the root's children at 1; the left
    /// child's pair right after its parent's (`pair + 2`), the right child's after the
    /// left subtree (`pair + 2 * leaves(left)`). The order of `bvh`'s flat tree.
    #[default]
    DepthFirst,
    /// By prefix length (a topological order), ties by node index: `1 + 2 rank`.
    Prefix,
}

impl Order {
    pub const ALL: [Order; 2] = [Order::DepthFirst, Order::Prefix];
    pub fn name(&self) -> &'static str {
        match self {
            Order::DepthFirst => "dfs",
            Order::Prefix => "prefix",
        }
    }
}

/// The whole build (module docs), in the default [`Order`].
pub fn build(tris: &Triangles) -> Lbvh {
    build_with(tris, Order::default())
}

/// The whole build, with the children pairs in `order`.
pub fn build_with(tris: &Triangles, order_kind: Order) -> Lbvh {
    let n = tris.len();
    let mut out = Lbvh::default();
    if n == 0 {
        return out;
    }
    let boxes: Vec<Aabb> = (0..n).map(|i| tris.bounds_of(i)).collect();
    let mut cb = [
        f32::INFINITY,
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    for b in &boxes {
        let c2 = (b.min + b.max).to_array();
        for a in 0..3 {
            cb[a] = cb[a].min(c2[a]);
            cb[3 + a] = cb[3 + a].max(c2[a]);
        }
    }
    out.c2_bounds = cb;
    let mut keyed: Vec<(u32, u32)> = boxes
        .iter()
        .enumerate()
        .map(|(i, b)| (morton(b, &cb), i as u32))
        .collect();
    keyed.sort_unstable(); // (code, id): the stable sort's order
    out.codes = keyed.iter().map(|k| k.0).collect();
    out.ids = keyed.iter().map(|k| k.1).collect();
    let leaf_box = |k: u32| boxes[out.ids[k as usize] as usize];
    if n == 1 {
        out.tree = FlatTree {
            nodes: vec![Node::new(&leaf_box(0), NodeKind::Leaf, 0, 1, 0)],
            prims: out.ids.clone(),
        };
        return out;
    }
    let m = n - 1;
    for i in 0..m {
        let (c, d) = karras_node(&out.codes, i);
        out.children.push(c);
        out.delta.push(d);
        out.left_leaves.push(left_leaves(&out.codes, i, c[0]));
    }
    // Prefix order: stable by delta, then index.
    let mut order: Vec<u32> = (0..m as u32).collect();
    order.sort_by_key(|&i| out.delta[i as usize]);
    out.rank = vec![0; m];
    for (r, &i) in order.iter().enumerate() {
        out.rank[i as usize] = r as u32;
    }
    // Boxes and heights, children before parents (reverse prefix order).
    out.boxes = vec![Aabb::new(glam::Vec3::ZERO, glam::Vec3::ZERO); m];
    let mut height = vec![0u32; m];
    for &i in order.iter().rev() {
        let i = i as usize;
        let get = |c: u32, boxes_so_far: &[Aabb], h: &[u32]| {
            if c & LEAF_BIT != 0 {
                (leaf_box(c & !LEAF_BIT), 0)
            } else {
                (boxes_so_far[c as usize], h[c as usize])
            }
        };
        let (bl, hl) = get(out.children[i][0], &out.boxes, &height);
        let (br, hr) = get(out.children[i][1], &out.boxes, &height);
        out.boxes[i] = union(&bl, &br);
        height[i] = 1 + hl.max(hr);
    }
    out.depth = height[0];
    out.pair = match order_kind {
        Order::Prefix => out.rank.iter().map(|r| 1 + 2 * r).collect(),
        Order::DepthFirst => {
            // top down in prefix order (parents first)
            let mut pair = vec![0u32; m];
            pair[0] = 1;
            for &i in &order {
                let i = i as usize;
                let [l, r] = out.children[i];
                if l & LEAF_BIT == 0 {
                    pair[l as usize] = pair[i] + 2;
                }
                if r & LEAF_BIT == 0 {
                    pair[r as usize] = pair[i] + 2 * out.left_leaves[i];
                }
            }
            pair
        }
    };
    let mut nodes = vec![Node::default(); 2 * n - 1];
    nodes[0] = Node::new(&out.boxes[0], NodeKind::Internal, out.pair[0], 2, 0);
    for i in 0..m {
        let base = out.pair[i] as usize;
        for side in 0..2 {
            let c = out.children[i][side];
            nodes[base + side] = if c & LEAF_BIT != 0 {
                Node::new(
                    &leaf_box(c & !LEAF_BIT),
                    NodeKind::Leaf,
                    c & !LEAF_BIT,
                    1,
                    0,
                )
            } else {
                let j = c as usize;
                Node::new(&out.boxes[j], NodeKind::Internal, out.pair[j], 2, 0)
            };
        }
    }
    out.tree = FlatTree {
        nodes,
        prims: out.ids.clone(),
    };
    out
}

/// Closest hit over a flat BVH of two-child nodes (the LBVH's, or any `bvh` tree):
/// [`traverse_ordered`], as `accel::bvh::Bvh::trace_flat` runs it (nearer child first, conservative
/// pruning), so the result is brute force's. For `bench build`'s trace rate.
pub fn intersect(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    let test = MollerTrumbore::for_ray(ray);
    let mut best = Hit::start(ray);
    let mut stack = [(0u32, 0.0f32); MAX_DEPTH as usize + 1];
    traverse_ordered(
        tree,
        &mut stack,
        &mut best,
        |n: &Node, t_max| ray_box(ray, n.bmin(), n.bmax(), t_max),
        |slots, best| {
            for &id in &tree.prims[slots] {
                test.test(tris, id, ray, best);
            }
            ControlFlow::Continue(())
        },
    );
    best.or_none()
}

/// Node `a` and node `b` are the same bits, with `-0.0` taken equal to `+0.0`.
pub fn same_bits(a: &Node, b: &Node) -> bool {
    let z = |x: f32| if x == 0.0 { 0u32 } else { x.to_bits() };
    a.first == b.first
        && a.meta == b.meta
        && (0..3).all(|k| z(a.min[k]) == z(b.min[k]) && z(a.max[k]) == z(b.max[k]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::Promises;

    fn random_tris(n: usize, seed: u64) -> Triangles {
        let mut s = seed;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32) / (1u64 << 24) as f32
        };
        let mut v = Vec::new();
        for _ in 0..n {
            let c = [r() * 10.0, r() * 10.0, r() * 10.0];
            for _ in 0..3 {
                v.push([c[0] + r(), c[1] + r(), c[2] + r(), 0.0]);
            }
        }
        Triangles { v }
    }

    #[test]
    fn scale_and_codes() {
        assert_eq!(axis_scale(0.0), 0.0);
        for e in [1e-3f32, 0.7, 1.0, 3.0, 1023.0, 1024.0, 5e6] {
            let s = axis_scale(e);
            assert!(e * s >= 512.0 && e * s < 1024.0, "{e} {s}");
        }
        assert_eq!(expand_bits(1023), 0x0924_9249);
        assert_eq!(expand_bits(1), 1);
        assert_eq!(expand_bits(2), 8);
    }

    #[test]
    fn valid_trees() {
        for (n, order) in [1usize, 2, 3, 7, 100, 1000]
            .into_iter()
            .flat_map(|n| Order::ALL.map(|o| (n, o)))
        {
            let tris = random_tris(n, n as u64);
            let l = build_with(&tris, order);
            assert_eq!(l.tree.nodes.len(), 2 * n - 1);
            l.tree
                .validate(
                    n,
                    |i| tris.bounds_of(i),
                    Promises {
                        children_inside_parent: true,
                        leaf_box_bounds_triangles: true,
                    },
                )
                .unwrap();
            let stats = crate::BuildStats::from_tree(&l.tree, 0.0);
            assert_eq!(stats.max_leaf_depth, l.depth, "n {n}");
            assert!(l.depth <= MAX_DEPTH);
        }
    }

    #[test]
    fn traversal_equals_brute_force() {
        let tris = random_tris(500, 11);
        let l = build(&tris);
        let mut s = 5u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32) / (1u64 << 24) as f32
        };
        for _ in 0..2000 {
            let o = glam::Vec3::new(r() * 12.0 - 1.0, r() * 12.0 - 1.0, -5.0);
            let d = glam::Vec3::new(r() - 0.5, r() - 0.5, 1.0);
            let ray = Ray::new(o, d);
            let a = intersect(&l.tree, &tris, &ray);
            let b = crate::brute::intersect_all(&tris, &ray);
            assert_eq!((a.prim, a.t.to_bits()), (b.prim, b.t.to_bits()));
        }
    }

    #[test]
    fn coincident_triangles_still_a_tree() {
        // Every code equal: the index tie-break alone shapes the tree.
        let mut v = Vec::new();
        for _ in 0..300 {
            v.extend([
                [0.0, 0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
            ]);
        }
        let tris = Triangles { v };
        let l = build(&tris);
        assert_eq!(l.tree.nodes.len(), 599);
        l.tree
            .validate(300, |i| tris.bounds_of(i), crate::bvh::PROMISES)
            .unwrap();
        assert!(l.depth <= MAX_DEPTH);
    }
}
