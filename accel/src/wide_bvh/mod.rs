//! Wide BVHs for the CPU (`bvh4`, `bvh8`, `bvh8-packet`): an obvhs BVH2
//! ([`crate::bvh::Bvh`] built with [`bvh2_params`]) collapsed into 4- or 8-wide nodes
//! ([`collapse`]), every child box of a node tested in one SIMD operation per slab
//! ([`lanes`], the `wide` crate), children visited nearest first ([`traverse`]), and
//! leaf triangles tested four at a time from SoA packets ([`packet`]), Möller–Trumbore
//! or watertight.
//!
//! Every SIMD test computes, lane by lane, the same f32 operations as the scalar test
//! it replaces (`ray_box`, `ray_triangle`, `Watertight`), so the wide BVHs return the
//! same bits as `cpu-cast:brute` on every ray. No flat layout (no GPU kernel): the wide
//! nodes are a CPU format.

#[cfg(target_arch = "x86_64")]
pub mod avx;
pub mod child_order;
pub mod collapse;
pub mod lanes;
pub mod packet;
pub mod ray_packets;
pub mod traverse;

use crate::bvh::{Bvh, BvhParams, BvhPreset};
use crate::geom::Triangles;
use crate::intersect::{Hit, Isect, Query, Ray};
use crate::layout::FlatTree;
use crate::stats::{BuildStats, SAH_INTERSECT_COST, SAH_TRAVERSAL_COST};
use crate::structure::{Accel, StructureKind};
use collapse::{WideTree, LEAF};
use lanes::{Lanes, L4, L8};
use packet::{MollerTrumbore4, Watertight4};
use std::time::Instant;

/// The BVH2 that the wide BVHs collapse: obvhs's `very_slow_build` (against
/// `medium_build`: PLOC's search distance cut to 1 in fewer levels,
/// `search_depth_threshold` 1 against 3; reinsertion over every node before and after
/// the leaf collapse, against 5% and 10%; 128-bit Morton codes), 4 triangles a leaf as
/// in the `quality` preset, `pre_split` off (the BVH never splits references,
/// [`BvhParams`]). Against the `quality` preset's `medium_build`
/// (2-core dev machine, 2 threads; NOTES.md v39): SAH of the 8-wide tree 24.88 → 22.32
/// on the dragon, 23.45 → 22.37 on the 10^6 sphere; diffuse rays 4-12% faster
/// (median 8%), primary rays 5-7%; but the build takes 2.7x as long on the dragon (142
/// → 385 ms) and 4.9x on the 10^6 sphere (1.09 → 5.34 s), mostly in the full
/// reinsertion (reinserting half the nodes, 2.0x and 2.7x, lost the speed-up).
pub fn bvh2_params() -> BvhParams {
    let mut p = BvhParams::preset(BvhPreset::Quality);
    p.build = obvhs::BvhBuildParams {
        pre_split: false,
        max_prims_per_leaf: p.build.max_prims_per_leaf,
        ..obvhs::BvhBuildParams::very_slow_build()
    };
    p
}

/// A BVH2 collapsed to `L::N`-wide nodes.
pub struct WideBvh<L: Lanes> {
    tree: WideTree<L>,
    kind: StructureKind,
    stats: BuildStats,
}

/// 4-wide nodes (`cpu-cast:bvh4`).
pub type Bvh4 = WideBvh<L4>;
/// 8-wide nodes (`cpu-cast:bvh8`).
pub type Bvh8 = WideBvh<L8>;

impl Bvh4 {
    pub fn build(tris: &Triangles) -> Bvh4 {
        WideBvh::build_as(tris, StructureKind::Bvh4)
    }
}

impl Bvh8 {
    pub fn build(tris: &Triangles) -> Bvh8 {
        WideBvh::build_as(tris, StructureKind::Bvh8)
    }
}

impl<L: Lanes> WideBvh<L> {
    /// Builds the BVH2 with [`bvh2_params`] and collapses it; the build time covers
    /// both.
    fn build_as(tris: &Triangles, kind: StructureKind) -> WideBvh<L> {
        let t0 = Instant::now();
        let bvh2 = Bvh::build_with(tris, &bvh2_params());
        let tree = collapse::collapse::<L>(bvh2.tree(), tris);
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let stats = stats(&tree, build_ms);
        WideBvh { tree, kind, stats }
    }

    pub fn tree(&self) -> &WideTree<L> {
        &self.tree
    }

    /// The per-ray traversal with the chosen triangle test.
    pub fn intersect_ray(&self, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.tree.intersect::<MollerTrumbore4>(ray),
            Isect::Watertight => self.tree.intersect::<Watertight4>(ray),
        }
    }

    /// The per-ray any-hit traversal (early exit at the first hit in the ray's range).
    pub fn any_hit_ray(&self, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => self.tree.any_hit::<MollerTrumbore4>(ray),
            Isect::Watertight => self.tree.any_hit::<Watertight4>(ray),
        }
    }
}

/// The 8-wide BVH traversed by ray packets (`cpu-cast:bvh8-packet`, [`ray_packets`]):
/// the same tree as [`Bvh8`]; single rays take its per-ray traversal.
pub struct Bvh8Packet {
    bvh: Bvh8,
}

impl Bvh8Packet {
    pub fn build(tris: &Triangles) -> Bvh8Packet {
        Bvh8Packet {
            bvh: WideBvh::build_as(tris, StructureKind::Bvh8Packet),
        }
    }

    pub fn tree(&self) -> &WideTree<L8> {
        &self.bvh.tree
    }

    /// Hits of up to [`ray_packets::PACKET_RAYS`] rays into `out`, closest or (`any`)
    /// any, with the chosen triangle test.
    pub fn trace_rays(&self, rays: &[Ray], isect: Isect, any: bool, out: &mut [Hit]) {
        match (isect, any) {
            (Isect::MollerTrumbore, false) => self.packet::<MollerTrumbore4, false>(rays, out),
            (Isect::MollerTrumbore, true) => self.packet::<MollerTrumbore4, true>(rays, out),
            (Isect::Watertight, false) => self.packet::<Watertight4, false>(rays, out),
            (Isect::Watertight, true) => self.packet::<Watertight4, true>(rays, out),
        }
    }

    /// The AVX box test where the CPU has it (the same bits), else the portable one.
    fn packet<T: packet::PacketTest, const ANY: bool>(&self, rays: &[Ray], out: &mut [Hit]) {
        #[cfg(target_arch = "x86_64")]
        if avx::available() {
            // SAFETY: AVX is available.
            return unsafe { avx::trace_packet8::<T, ANY>(&self.bvh.tree, rays, out) };
        }
        self.bvh
            .tree
            .trace_packet::<T, ANY, lanes::Portable>(rays, out)
    }
}

impl Accel for Bvh8Packet {
    fn kind(&self) -> StructureKind {
        StructureKind::Bvh8Packet
    }
    fn intersect_with(&self, _tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        self.bvh.intersect_ray(ray, isect)
    }
    fn any_hit_with(&self, _tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        self.bvh.any_hit_ray(ray, isect)
    }
    fn packet_rays(&self) -> usize {
        ray_packets::PACKET_RAYS
    }
    /// Packets of up to [`ray_packets::PACKET_RAYS`] rays.
    fn trace_many(
        &self,
        _tris: &Triangles,
        rays: &[Ray],
        isect: Isect,
        query: Query,
        out: &mut [Hit],
    ) {
        assert_eq!(rays.len(), out.len());
        for (rays, out) in rays
            .chunks(ray_packets::PACKET_RAYS)
            .zip(out.chunks_mut(ray_packets::PACKET_RAYS))
        {
            self.trace_rays(rays, isect, query == Query::Any, out);
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        None
    }
    fn stats(&self) -> &BuildStats {
        &self.bvh.stats
    }
}

/// Build statistics of the wide tree, as [`BuildStats::from_tree`] counts them for the
/// flat layout: nodes are wide nodes plus leaves, bytes are nodes plus packets.
fn stats<L: Lanes>(t: &WideTree<L>, build_ms: f64) -> BuildStats {
    let mut s = BuildStats {
        build_ms,
        bytes: t.nodes.len() * std::mem::size_of::<collapse::WideNode<L>>() + t.packets.bytes(),
        ..Default::default()
    };
    let Some(root) = t.root else {
        return s;
    };
    let root_area = t.root_box.area().max(f32::MIN_POSITIVE) as f64;
    let mut depth_sum = 0u64;
    let mut stack = vec![(root, t.root_box, 0u32)];
    while let Some((r, b, d)) = stack.pop() {
        s.nodes += 1;
        let rel = b.area() as f64 / root_area;
        if r & LEAF != 0 {
            let mut p = (r & !LEAF) as usize;
            let mut count = 0;
            loop {
                count += t.packets.get(p).count as usize;
                if t.packets.get(p).more == 0 {
                    break;
                }
                p += 1;
            }
            s.leaves += 1;
            s.references += count;
            s.max_leaf_depth = s.max_leaf_depth.max(d);
            depth_sum += d as u64;
            s.sah_cost += rel * count as f64 * SAH_INTERSECT_COST as f64;
        } else {
            s.sah_cost += rel * SAH_TRAVERSAL_COST as f64;
            let n = &t.nodes[r as usize];
            for i in 0..n.count as usize {
                stack.push((n.child.as_ref()[i], n.child_box(i), d + 1));
            }
        }
    }
    if s.leaves > 0 {
        s.mean_leaf_depth = depth_sum as f64 / s.leaves as f64;
        s.mean_prims_per_leaf = s.references as f64 / s.leaves as f64;
    }
    s
}

impl<L: Lanes> Accel for WideBvh<L> {
    fn kind(&self) -> StructureKind {
        self.kind
    }
    /// `tris` is not read: the packets hold copies of the vertices.
    fn intersect_with(&self, _tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        self.intersect_ray(ray, isect)
    }
    /// `tris` is not read, as for [`Accel::intersect_with`].
    fn any_hit_with(&self, _tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        self.any_hit_ray(ray, isect)
    }
    fn flat(&self) -> Option<&FlatTree> {
        None
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brute::intersect_all_with;
    use crate::intersect::{MollerTrumbore, Watertight};
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A jittered grid of quads (shared edges and vertices, exact zeros in the
    /// watertight edge functions for axis-aligned rays) plus a random soup.
    pub(super) fn scene(rng: &mut ChaCha8Rng, offset: f32) -> Triangles {
        let mut pos = Vec::new();
        let mut idx = Vec::new();
        let n = 24u32;
        for j in 0..=n {
            for i in 0..=n {
                let z = if rng.gen_bool(0.5) {
                    0.0
                } else {
                    rng.gen_range(-0.05..0.05)
                };
                pos.push([i as f32 * 0.125 + offset, j as f32 * 0.125, z + offset]);
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                idx.push([a, a + 1, a + n + 2]);
                idx.push([a, a + n + 2, a + n + 1]);
            }
        }
        for _ in 0..2000 {
            let c = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 3.0 + Vec3::splat(offset);
            let base = pos.len() as u32;
            for _ in 0..3 {
                let p = c + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.3;
                pos.push(p.to_array());
            }
            idx.push([base, base + 1, base + 2]);
        }
        Triangles::from_indexed(&pos, &idx)
    }

    /// Random rays, some aimed at grid vertices along axes (zero direction components,
    /// origins on box planes), compared with brute force bit for bit, both tests.
    fn check<L: Lanes>(w: &WideBvh<L>, tris: &Triangles, rng: &mut ChaCha8Rng, n: usize) -> usize {
        let b = tris.bounds();
        let mut hits = 0;
        for k in 0..n {
            let ray = if k % 4 == 0 {
                // straight down a grid line: origin on vertex coordinates
                let i = rng.gen_range(0..=24) as f32 * 0.125 + b.min.x;
                let j = rng.gen_range(0..=24) as f32 * 0.125;
                let o = Vec3::new(i, j + b.min.y, b.max.z + 1.0);
                let d = if rng.gen_bool(0.5) {
                    Vec3::new(0.0, 0.0, -1.0)
                } else {
                    Vec3::new(-0.0, 0.0, -1.0)
                };
                Ray::new(o, d)
            } else {
                let o = b.center()
                    + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * b.extent() * 2.0;
                let t =
                    b.center() + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * b.extent();
                Ray::new(o, t - o)
            };
            let want = intersect_all_with::<MollerTrumbore>(tris, &ray);
            let got = w.intersect_ray(&ray, Isect::MollerTrumbore);
            assert!(
                Hit::same_bits(&got, &want),
                "MT ray {k} {ray:?}: {got:?} != brute {want:?}"
            );
            let want_wt = intersect_all_with::<Watertight>(tris, &ray);
            let got = w.intersect_ray(&ray, Isect::Watertight);
            assert!(
                Hit::same_bits(&got, &want_wt),
                "WT ray {k} {ray:?}: {got:?} != brute {want_wt:?}"
            );
            hits += want.is_hit() as usize;
        }
        hits
    }

    #[test]
    fn wide_bvhs_equal_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for offset in [0.0, 1.0e6] {
            let tris = scene(&mut rng, offset);
            let hits = check(&Bvh4::build(&tris), &tris, &mut rng, 3000)
                + check(&Bvh8::build(&tris), &tris, &mut rng, 3000);
            assert!(hits > 1500, "only {hits} hits (offset {offset})");
        }
        // tiny and empty scenes: root leaf, no root
        let one = Triangles::from_indexed(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        );
        assert!(check(&Bvh4::build(&one), &one, &mut rng, 500) > 0);
        let empty = Triangles::default();
        let ray = Ray::new(Vec3::ZERO, Vec3::ONE);
        assert_eq!(
            Bvh8::build(&empty).intersect_ray(&ray, Isect::Watertight),
            Hit::NONE
        );
        // non-finite rays take the scalar box test
        let tris = scene(&mut rng, 0.0);
        let w = Bvh4::build(&tris);
        for ray in [
            Ray::new(Vec3::new(f32::INFINITY, 0.5, 0.5), Vec3::X),
            Ray::new(Vec3::new(0.5, 0.5, 5.0), Vec3::new(0.0, f32::NAN, -1.0)),
        ] {
            for isect in Isect::ALL {
                let want = match isect {
                    Isect::MollerTrumbore => intersect_all_with::<MollerTrumbore>(&tris, &ray),
                    Isect::Watertight => intersect_all_with::<Watertight>(&tris, &ray),
                };
                assert!(Hit::same_bits(&w.intersect_ray(&ray, isect), &want));
            }
        }
    }
}
