//! Collapse of the binary BVH (the flat tree of [`crate::bvh::Bvh`]) into a tree of
//! `N`-wide nodes with SoA child boxes, and of its leaves into triangle packets.
//!
//! A wide node made from a BVH2 internal node takes as children the forest of at most
//! `N` BVH2 subtrees of least SAH cost (`crate::wide_children`; cost 1 per wide node and
//! 1 per leaf packet, each times its area; a BVH2 leaf, or a subtree of at most
//! `LEAF_TRIS` triangles, is a leaf slot). It replaced a greedy collapse (open the
//! largest child while the children fit): on the dragon 4% less SAH cost and 30% fewer
//! nodes (NOTES.md v25). Every wide child box is the BVH2
//! box of that child (which contains its subtree: the BVH2 promises children inside
//! parents and leaves bounding their triangles), so the traversal's box test stays the
//! conservative scalar one. A leaf's triangles (those of its BVH2 subtree) are cut into
//! packets of four.
//!
//! Each wide level consumes at least one BVH2 level, so the wide tree is no deeper than
//! the BVH2 (at most [`crate::bvh::STACK_SIZE`]), and a traversal holds at most
//! `N - 1` stacked siblings per level.

use super::lanes::Lanes;
use super::packet::{Packets, PACKET};
use crate::geom::{Aabb, Triangles};
use crate::layout::{FlatTree, NodeKind};
use crate::wide_children::{Candidate, WideChildren};

/// Cost of one wide node's box test and of one leaf packet's test, relative.
const C_NODE: f32 = 1.0;
const C_PACKET: f32 = 1.0;
/// A BVH2 subtree of at most this many triangles (two packets) may become one leaf.
const LEAF_TRIS: usize = 2 * PACKET;

/// Child reference bit: set for a leaf (the rest is its first packet), clear for a
/// wide node (the rest is its index).
pub const LEAF: u32 = 1 << 31;

/// One wide node: the boxes of up to `N` children, per axis, and their references.
/// Slots past `count` hold the box `[+inf, +inf]` and are masked off by the traversal.
/// Cache-line aligned: an 8-wide node is exactly 4 lines, a 4-wide node 2.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct WideNode<L: Lanes> {
    pub lo: [L::F; 3],
    pub hi: [L::F; 3],
    pub child: L::Idx,
    pub count: u32,
}

impl<L: Lanes> WideNode<L> {
    /// Box of child slot `i`.
    pub fn child_box(&self, i: usize) -> Aabb {
        let get = |v: &[L::F; 3]| {
            glam::Vec3::new(L::lanes(&v[0])[i], L::lanes(&v[1])[i], L::lanes(&v[2])[i])
        };
        Aabb::new(get(&self.lo), get(&self.hi))
    }
}

/// The collapsed tree. `root` is a child reference (`None` for no triangles).
#[derive(Clone, Debug)]
pub struct WideTree<L: Lanes> {
    pub nodes: Vec<WideNode<L>>,
    pub packets: Packets,
    pub root: Option<u32>,
    pub root_box: Aabb,
    /// Deepest leaf (a root leaf is at depth 0).
    pub depth: u32,
}

/// A box with a NaN coordinate becomes the infinite box (always accepted): the SIMD
/// box test is exact only without NaN (lanes.rs), and accepting more is conservative.
fn sanitized(b: Aabb) -> Aabb {
    if b.min.is_nan() || b.max.is_nan() {
        Aabb::new(glam::Vec3::NEG_INFINITY, glam::Vec3::INFINITY)
    } else {
        b
    }
}

/// Collapses the binary `bvh2` (INTERNAL nodes of two children and LEAF nodes only,
/// children after parents) over `tris`.
pub fn collapse<L: Lanes>(bvh2: &FlatTree, tris: &Triangles) -> WideTree<L> {
    let mut out = WideTree {
        nodes: Vec::new(),
        packets: Packets::default(),
        root: None,
        root_box: Aabb::EMPTY,
        depth: 0,
    };
    let nodes = &bvh2.nodes;
    let Some(root) = nodes.first() else {
        return out;
    };
    // Packets of the triangles under BVH2 node `n` (a leaf, or a subtree the SAH choice
    // made one leaf); `None` for no triangles (no child slot for it).
    let mut ids: Vec<u32> = Vec::new();
    let mut walk: Vec<usize> = Vec::new();
    let mut emit_leaf = |packets: &mut Packets, n: usize| -> Option<u32> {
        ids.clear();
        walk.clear();
        walk.push(n);
        while let Some(i) = walk.pop() {
            let node = &nodes[i];
            match node.kind() {
                NodeKind::Internal => {
                    walk.push(node.first as usize + 1);
                    walk.push(node.first as usize);
                }
                _ => ids.extend_from_slice(
                    &bvh2.prims[node.first as usize..(node.first + node.count()) as usize],
                ),
            }
        }
        let ids = &ids[..];
        if ids.is_empty() {
            return None;
        }
        let first = packets.len() as u32;
        assert!(first < LEAF, "too many packets");
        let chunks = ids.len().div_ceil(PACKET);
        for (k, c) in ids.chunks(PACKET).enumerate() {
            packets.push(tris, c, k + 1 < chunks);
        }
        Some(LEAF | first)
    };
    out.root_box = sanitized(root.bounds());
    match root.kind() {
        NodeKind::Leaf => {
            out.root = emit_leaf(&mut out.packets, 0);
            return out;
        }
        NodeKind::Internal => {}
        NodeKind::Triangle => panic!("collapse: TRIANGLE cells are not a BVH"),
    }
    // A wide node's slot is taken when its parent is written (the parent needs the index)
    // and filled when the node is popped from the stack: `empty` is what the slot holds
    // until then, a node with no children.
    let empty = WideNode::<L> {
        lo: [L::pack(&[], f32::INFINITY); 3],
        hi: [L::pack(&[], f32::INFINITY); 3],
        child: L::idx(0),
        count: 0,
    };
    out.nodes.push(empty);
    out.root = Some(0);
    // (BVH2 internal node, wide slot, depth of that wide node)
    let mut stack = vec![(0usize, 0usize, 0u32)];
    // triangles under each BVH2 node
    let mut under = vec![0usize; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let n = &nodes[i];
        under[i] = if n.kind() == NodeKind::Internal {
            under[n.first as usize] + under[n.first as usize + 1]
        } else {
            n.count() as usize
        };
    }
    let choice = WideChildren::new(nodes.len(), L::N, (0..nodes.len()).rev(), |i| {
        let n = &nodes[i];
        let area = n.bounds().area();
        let internal = n.kind() == NodeKind::Internal;
        assert!(!internal || n.count() == 2, "BVH2 node {i} is not binary");
        Candidate {
            kids: internal.then_some((n.first as usize, n.first as usize + 1)),
            node_cost: area * C_NODE,
            leaf_cost: (!internal || under[i] <= LEAF_TRIS)
                .then(|| area * C_PACKET * under[i].div_ceil(PACKET) as f32),
        }
    });
    let mut kids: Vec<usize> = Vec::with_capacity(L::N);
    while let Some((src, dst, depth)) = stack.pop() {
        kids.clear();
        choice.children(src, &mut kids);
        let mut lo = [[f32::INFINITY; 8]; 3];
        let mut hi = [[f32::INFINITY; 8]; 3];
        let mut child = L::idx(0);
        let mut count = 0usize;
        for &k in &kids {
            let kind = if choice.is_leaf(k) {
                NodeKind::Leaf
            } else {
                nodes[k].kind()
            };
            let r = match kind {
                NodeKind::Leaf => match emit_leaf(&mut out.packets, k) {
                    Some(r) => {
                        out.depth = out.depth.max(depth + 1);
                        r
                    }
                    None => continue,
                },
                NodeKind::Internal => {
                    let slot = out.nodes.len();
                    assert!((slot as u32) < LEAF, "too many nodes");
                    out.nodes.push(empty);
                    stack.push((k, slot, depth + 1));
                    slot as u32
                }
                NodeKind::Triangle => panic!("collapse: TRIANGLE cells are not a BVH"),
            };
            let b = sanitized(nodes[k].bounds());
            for a in 0..3 {
                lo[a][count] = b.min[a];
                hi[a][count] = b.max[a];
            }
            child.as_mut()[count] = r;
            count += 1;
        }
        out.nodes[dst] = WideNode {
            lo: lo.map(|v| L::pack(&v[..L::N], f32::INFINITY)),
            hi: hi.map(|v| L::pack(&v[..L::N], f32::INFINITY)),
            child,
            count: count as u32,
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::Bvh;
    use crate::wide_bvh::lanes::{L4, L8};
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn soup(seed: u64, n: usize) -> Triangles {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 4.0;
            for _ in 0..3 {
                let p = c + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.2;
                v.push([p.x, p.y, p.z, 0.0]);
            }
        }
        Triangles { v }
    }

    /// Every triangle in exactly one packet lane (below `count`), every child box
    /// containing its subtree (wide children and leaf triangles), fewer wide nodes than
    /// the BVH2 has internal ones, and the depth bound of the module docs.
    fn check<L: Lanes>(tris: &Triangles) {
        let bvh = Bvh::build(tris);
        let w = collapse::<L>(bvh.tree(), tris);
        assert!(
            w.depth <= bvh.max_depth().max(1),
            "{} > {}",
            w.depth,
            bvh.max_depth()
        );
        let mut seen = vec![0u32; tris.len()];
        let tri_box = |p: usize, b: &Aabb, seen: &mut Vec<u32>| {
            let mut p = p;
            loop {
                let pk = w.packets.get(p);
                assert!((1..=PACKET as u32).contains(&pk.count));
                for i in 0..pk.count as usize {
                    let id = pk.ids[i] as usize;
                    seen[id] += 1;
                    assert!(b.contains_box(&tris.bounds_of(id)), "triangle {id}");
                    assert_eq!(w.packets.lane_verts(p, i), tris.verts(id));
                }
                if pk.more == 0 {
                    break;
                }
                p += 1;
            }
        };
        let Some(root) = w.root else {
            assert!(tris.is_empty());
            return;
        };
        let mut stack = vec![(root, w.root_box)];
        let mut visited_nodes = 0;
        while let Some((r, b)) = stack.pop() {
            if r & LEAF != 0 {
                tri_box((r & !LEAF) as usize, &b, &mut seen);
                continue;
            }
            visited_nodes += 1;
            let n = &w.nodes[r as usize];
            assert!(n.count >= 2 && n.count as usize <= L::N);
            for i in 0..n.count as usize {
                let cb = n.child_box(i);
                assert!(b.contains_box(&cb), "child {i} of node {r}");
                stack.push((n.child.as_ref()[i], cb));
            }
            for i in n.count as usize..L::N {
                assert_eq!(n.child_box(i).min, Vec3::INFINITY);
            }
        }
        assert_eq!(visited_nodes, w.nodes.len(), "unreachable nodes");
        assert!(
            seen.iter().all(|&c| c == 1),
            "triangles not referenced exactly once"
        );
        // Fewer nodes than the BVH2's internal nodes: the collapse really widens.
        let internal2 = bvh
            .tree()
            .nodes
            .iter()
            .filter(|n| n.kind() == NodeKind::Internal)
            .count();
        if internal2 > 8 {
            assert!(
                w.nodes.len() * 3 <= internal2 * 2,
                "{} wide nodes for {internal2}",
                w.nodes.len()
            );
        }
    }

    #[test]
    fn infinite_and_huge_coordinates_collapse() {
        // boxes whose areas overflow f32 or are NaN: the SAH choice still gives a tree
        for bad in [f32::INFINITY, f32::NEG_INFINITY, 1.5e19] {
            let mut tris = soup(7, 300);
            tris.v[5][1] = bad;
            tris.v[400][0] = -bad;
            let bvh = Bvh::build(&tris);
            for w in [
                collapse::<L4>(bvh.tree(), &tris).packets.len(),
                collapse::<L8>(bvh.tree(), &tris).packets.len(),
            ] {
                assert!(w >= 300 / PACKET, "{bad}: {w} packets");
            }
            if bad.is_finite() {
                check::<L4>(&tris);
                check::<L8>(&tris);
            }
        }
    }

    #[test]
    fn collapse_references_every_triangle_once() {
        for (seed, n) in [(1, 1), (2, 3), (3, 9), (4, 500), (5, 20_000)] {
            let tris = soup(seed, n);
            check::<L4>(&tris);
            check::<L8>(&tris);
        }
        check::<L4>(&Triangles::default());
        // Coincident triangles: one leaf holding many (several packets).
        let one = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let tris = Triangles::from_indexed(&one, &vec![[0, 1, 2]; 37]);
        check::<L4>(&tris);
        check::<L8>(&tris);
    }
}
