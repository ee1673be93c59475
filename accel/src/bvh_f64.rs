//! `cpu-cast:bvh-f64`: the f64 oracle over a BVH, fast enough for full-size images of
//! 10^5-triangle meshes, returning exactly what brute force in f64
//! ([`crate::oracle::brute_f64`]) returns, bit for bit.
//!
//! The tree is obvhs's PLOC BVH2 in the shared flat layout ([`crate::bvh::Bvh`]); only
//! its topology is used. Node boxes are recomputed here in f64 from the triangles'
//! exact f32 vertices (leaf: union of its triangles' boxes, internal: union of its
//! children), then padded like the triangle boxes ([`PaddedBox`]). So every ancestor's
//! padded box contains the padded box of each triangle below it, bit for bit.
//!
//! Why the result equals brute force: the oracle's triangle test accepts a hit only
//! when its `t` lies in the slab interval of the triangle's padded box, computed by
//! [`RayF64::slab`]; that interval is monotone in the box, so each ancestor's interval
//! `[enter, exit]` contains the winner's `t`. The traversal drops a node only when
//! `enter > exit`, `exit <= t_min`, or `enter` is beyond the best `t` so far (strictly
//! greater, so a tie at equal `t` with a lower id is still reached): never an ancestor
//! of the winner, whose `t` is at most the best's. Every hit found is one brute force
//! accepts too (the same test), and hits are ordered by `(t, id)` in f64 as there.
//! No safety factor is needed on the prune; the padding only keeps the box check of
//! the triangle test from rejecting true hits.

use crate::bvh::Bvh;
use crate::geom::Triangles;
use crate::intersect::{Hit, Ray};
use crate::layout::NodeKind;
use crate::oracle::{verts_f64, BestF64, PaddedBox, RayF64};
use crate::stats::BuildStats;
use crate::traverse::{traverse_ordered, Best, BinaryNode, BinaryNodes};
use glam::DVec3;
use std::ops::ControlFlow;
use std::time::Instant;

/// Entries of the fixed traversal stack: the tree is [`Bvh`]'s, at most
/// [`crate::bvh::STACK_SIZE`] deep, and the stack holds one entry per level.
pub const STACK_SIZE: usize = crate::bvh::STACK_SIZE;

/// A node: its padded f64 box, and `first`/`count` as in the flat layout.
#[derive(Clone, Copy, Debug)]
struct NodeF64 {
    b: PaddedBox,
    first: u32,
    count: u32,
    leaf: bool,
}

pub struct BvhF64 {
    nodes: Vec<NodeF64>,
    prims: Vec<u32>,
    stats: BuildStats,
}

impl BvhF64 {
    pub fn build(tris: &Triangles) -> BvhF64 {
        let t0 = Instant::now();
        if tris.is_empty() {
            return BvhF64 {
                nodes: Vec::new(),
                prims: Vec::new(),
                stats: BuildStats::default(),
            };
        }
        let bvh = Bvh::build(tris);
        let tree = bvh.tree();
        let n = tree.nodes.len();
        let mut lo = vec![DVec3::INFINITY; n];
        let mut hi = vec![DVec3::NEG_INFINITY; n];
        // Children follow their parent in the array: a reverse sweep sees them first.
        for i in (0..n).rev() {
            let node = &tree.nodes[i];
            let (first, count) = (node.first as usize, node.count() as usize);
            match node.kind() {
                NodeKind::Leaf => {
                    for &id in &tree.prims[first..first + count] {
                        for p in verts_f64(tris, id as usize) {
                            lo[i] = lo[i].min(p);
                            hi[i] = hi[i].max(p);
                        }
                    }
                }
                NodeKind::Internal => {
                    assert_eq!(count, 2, "the flat BVH is binary");
                    for c in first..first + count {
                        lo[i] = lo[i].min(lo[c]);
                        hi[i] = hi[i].max(hi[c]);
                    }
                }
                NodeKind::Triangle => unreachable!("the BVH has no TRIANGLE cells"),
            }
        }
        let nodes = (0..n)
            .map(|i| {
                let node = &tree.nodes[i];
                // A node over no triangle (none in practice) gets a point box: it holds
                // nothing to find.
                let (l, h) = if lo[i].cmple(hi[i]).all() {
                    (lo[i], hi[i])
                } else {
                    (DVec3::ZERO, DVec3::ZERO)
                };
                NodeF64 {
                    b: PaddedBox::new(l, h),
                    first: node.first,
                    count: node.count(),
                    leaf: node.kind() == NodeKind::Leaf,
                }
            })
            .collect();
        let mut stats = BuildStats::from_tree(tree, t0.elapsed().as_secs_f64() * 1e3);
        stats.bytes = n * std::mem::size_of::<NodeF64>() + tree.prims.len() * 4;
        BvhF64 {
            nodes,
            prims: tree.prims.clone(),
            stats,
        }
    }

    pub fn stats(&self) -> &BuildStats {
        &self.stats
    }

    /// The closest hit in the ray's range (`(0, inf]` for camera rays): the same bits as
    /// `brute_f64(tris, ray)`.
    pub fn intersect(&self, tris: &Triangles, ray: &Ray) -> Hit {
        let (t_min, t_max) = crate::oracle::range_f64(ray);
        self.intersect_in(tris, ray, t_min, t_max)
    }

    /// The closest hit with `t_min < t <= t_max`: the same bits as
    /// `brute_f64_in(tris, ray, t_min, t_max)`. Nearer child first, a stack of
    /// (node, entry distance).
    pub fn intersect_in(&self, tris: &Triangles, ray: &Ray, t_min: f64, t_max: f64) -> Hit {
        // The root test bounds the entry by `t_max` itself; `Closest::box_limit` is
        // `best.t.min(t_max)`, which for a NaN `t_max` is +inf (f64::min ignores NaN).
        // The root rejects every ray then, and no triangle accepts a hit either.
        if t_max.is_nan() {
            return Hit::NONE;
        }
        let r = RayF64::new(ray);
        let mut best = Closest {
            best: BestF64::NONE,
            t_max,
        };
        let mut stack = [(0u32, 0.0f64); STACK_SIZE];
        traverse_ordered(
            &Nodes(&self.nodes),
            &mut stack,
            &mut best,
            // Entry distance of a node that may hold a hit better than `bound`.
            |n: &NodeF64, bound: f64| {
                let (enter, exit) = r.slab(&n.b);
                (enter <= exit && exit > t_min && enter <= bound).then_some(enter)
            },
            |slots, best| {
                for &id in &self.prims[slots] {
                    if let Some((t, u, v)) = r.triangle(verts_f64(tris, id as usize), t_min, t_max)
                    {
                        best.best.offer(t, u, v, id);
                    }
                }
                ControlFlow::Continue(())
            },
        );
        best.best.hit()
    }

    /// Whether any triangle is hit with `t_min < t <= t_max`: the same answer as
    /// `brute_f64_any_in` (every ancestor of a hit brute force accepts is entered
    /// before `t_max`, by the argument of the module doc). A depth-first walk, first
    /// child first (no distances on the stack), until a leaf holds a hit.
    pub fn any_hit_in(&self, tris: &Triangles, ray: &Ray, t_min: f64, t_max: f64) -> bool {
        let r = RayF64::new(ray);
        let mut found = AnyHit(false);
        let mut stack = [(0u32, ()); STACK_SIZE];
        traverse_ordered(
            &Nodes(&self.nodes),
            &mut stack,
            &mut found,
            |n: &NodeF64, ()| {
                let (enter, exit) = r.slab(&n.b);
                (enter <= exit && exit > t_min && enter <= t_max).then_some(())
            },
            |slots, found| {
                if self.prims[slots].iter().any(|&id| {
                    r.triangle(verts_f64(tris, id as usize), t_min, t_max)
                        .is_some()
                }) {
                    found.0 = true;
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            },
        );
        found.0
    }
}

/// The nodes as [`traverse_ordered`] sees them: an internal node's children are
/// `first` and `first + 1`.
struct Nodes<'a>(&'a [NodeF64]);

impl BinaryNodes for Nodes<'_> {
    type Node = NodeF64;
    #[inline(always)]
    fn nodes(&self) -> &[NodeF64] {
        self.0
    }
    #[inline(always)]
    fn node(n: &NodeF64) -> BinaryNode {
        let first = n.first as usize;
        if n.leaf {
            BinaryNode::Leaf(first..first + n.count as usize)
        } else {
            BinaryNode::Internal { first }
        }
    }
}

/// The closest-hit search: nodes entered beyond the best `t` (or `t_max`) are dropped,
/// ties at equal `t` kept (`enter <= bound`).
struct Closest {
    best: BestF64,
    t_max: f64,
}

impl Best for Closest {
    type T = f64;
    #[inline(always)]
    fn box_limit(&self) -> f64 {
        self.best.t.min(self.t_max)
    }
    #[inline(always)]
    fn pop_limit(&self) -> f64 {
        self.best.t.min(self.t_max)
    }
}

/// The any-hit search: whether a hit was found; nothing is pruned by distance.
struct AnyHit(bool);

impl Best for AnyHit {
    type T = ();
    #[inline(always)]
    fn box_limit(&self) {}
    #[inline(always)]
    fn pop_limit(&self) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::oracle::{brute_f64, brute_f64_any_in, brute_f64_in};
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A soup of random triangles, some coincident (ties) and some slivers.
    fn soup(rng: &mut ChaCha8Rng, n: usize) -> Triangles {
        let mut v = Vec::new();
        for i in 0..n {
            let c = Vec3::new(
                rng.gen_range(-5.0..5.0),
                rng.gen_range(-5.0..5.0),
                rng.gen_range(-5.0..5.0),
            );
            let s = if i % 7 == 0 { 1e-3 } else { 0.6 };
            let mut tri = [[0.0f32; 4]; 3];
            for p in &mut tri {
                let q = c + Vec3::new(
                    rng.gen_range(-0.6..0.6),
                    rng.gen_range(-s..s),
                    rng.gen_range(-0.6..0.6),
                );
                *p = [q.x, q.y, q.z, 0.0];
            }
            v.extend(tri);
            if i % 11 == 0 {
                v.extend(tri);
            }
        }
        Triangles { v }
    }

    #[test]
    fn random_rays_match_brute_f64() {
        let mut rng = ChaCha8Rng::seed_from_u64(20);
        let tris = soup(&mut rng, 600);
        let bvh = BvhF64::build(&tris);
        let mut hits = 0;
        for k in 0..4000 {
            let o = Vec3::new(
                rng.gen_range(-6.0..6.0),
                rng.gen_range(-6.0..6.0),
                rng.gen_range(-6.0..6.0),
            );
            let mut d = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            if k % 5 == 0 {
                d[k % 3] = 0.0;
            }
            let ray = Ray::new(o, d);
            let want = brute_f64(&tris, &ray);
            let got = bvh.intersect(&tris, &ray);
            assert!(
                Hit::same_bits(&got, &want),
                "ray {k} {ray:?}: {got:?} != {want:?}"
            );
            hits += want.is_hit() as usize;
            let (t0, t1) = (rng.gen_range(0.0..3.0), rng.gen_range(3.0..12.0));
            let want = brute_f64_in(&tris, &ray, t0, t1);
            let got = bvh.intersect_in(&tris, &ray, t0, t1);
            assert!(
                Hit::same_bits(&got, &want),
                "ray {k} in ({t0}, {t1}): {got:?} != {want:?}"
            );
            assert_eq!(
                bvh.any_hit_in(&tris, &ray, t0, t1),
                brute_f64_any_in(&tris, &ray, t0, t1),
                "any hit, ray {k} in ({t0}, {t1})"
            );
            assert_eq!(want.is_hit(), brute_f64_any_in(&tris, &ray, t0, t1));
        }
        assert!(hits > 400, "the rays must hit often enough to test: {hits}");
    }

    #[test]
    fn empty_scene_misses() {
        let tris = Triangles::default();
        let bvh = BvhF64::build(&tris);
        let ray = Ray::new(Vec3::ZERO, Vec3::X);
        assert!(!bvh.intersect(&tris, &ray).is_hit());
    }
}
