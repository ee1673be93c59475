//! Ray packets over the 8-wide BVH (`cpu-cast:bvh8-packet`): up to [`PACKET_RAYS`]
//! coherent rays (an 8x8 pixel tile) walk the tree together, in the manner of Wald et al.
//! 2001 with the interval culling of Wald, Boulos and Shirley 2007 and the first-hit ray
//! of Wald 2007's ranged traversal.
//!
//! At a wide node, one interval test ([`interval_hit`]) rejects the children no ray of
//! the packet can enter, for all eight children at once. For each child it accepts, the
//! active rays are tested in order with the ray's own 8-wide box test until one enters
//! it (usually the first): that child is then visited by the rays from that one on,
//! the rays before it (which were tested and missed) drop out. A leaf tests each of its
//! rays against the leaf's box, then against its triangles, four at a time.
//!
//! Why it returns the same bits as single rays (and so as brute force): the hit order is
//! total, so a ray's closest hit does not depend on the order its triangles are tested
//! in, and a ray tests every triangle the single-ray traversal would test, because a ray
//! leaves a subtree only when its own box test rejects it ([`crate::intersect::ray_box`]
//! with its own `prune_t(best.t)`, at the node or at the leaf), or when the interval
//! test rejects it, which is a lower bound of what that box test computes (below), or at
//! a pop when the subtree's lower entry bound is past the ray's `pop_limit(best.t)`,
//! which the ray's own stacked entry distance would be too.
//!
//! The interval bounds: the rays of one traversal share their direction octant (each
//! axis's `1/dir` has one sign and is finite), so on every axis the near plane of the
//! slab test is the same plane for all of them, and a ray's near distance is
//! `fl(fl(p - o) * inv)`. Rounding is monotone and so are subtraction and multiplication
//! in each argument (in a direction set by the other argument's sign), so over the
//! packet's ranges of `o` and `inv` that rounded value is bounded by the same rounded
//! operations at the ends of the ranges: no extra margin is needed. The same holds for
//! the far distance, the `max`/`min` reductions and the final product, so the interval
//! test's entry is at most, and its exit at least, every ray's. Rays outside that form
//! (a direction component whose `1/dir` is zero or not finite: zero, or subnormal below
//! 2^-128; a non-finite origin or direction; a NaN range) are traced one by one. Rays are
//! grouped by the signs of `inv_dir` (the near planes the bounds use), not of `dir`.

use super::child_order::{key_slot, nearest_key, sort_keys};
use super::collapse::{WideTree, LEAF};
use super::lanes::{Axis, BoxTest, RayLanes, L8};
use super::packet::PacketTest;
use super::traverse::STACK_SIZE;
use crate::geom::Aabb;
use crate::intersect::{pop_limit, prune_t, Hit, Ray, SLAB_GAMMA3, T_MAX_SLACK};
use ::wide::f32x8;
use std::mem::MaybeUninit;

/// Rays per packet: 64 (an 8x8 tile), one bit each in a `u64` mask.
pub const PACKET_RAYS: usize = 64;

/// A stacked subtree: its reference, the rays still in it, a lower bound of their
/// entry distances, and where its box is (the parent node and slot; `u32::MAX` for the
/// root), which a leaf needs for its per-ray box test.
#[derive(Clone, Copy)]
struct Entry {
    r: u32,
    parent: u32,
    slot: u32,
    lb: f32,
    mask: u64,
}

/// The packet's ranges per axis, for the interval test, and its rays' origins and
/// inverse directions in SoA form (lanes of rays not in the packet are zero).
struct Bounds {
    o: [[f32; PACKET_RAYS]; 3],
    inv: [[f32; PACKET_RAYS]; 3],
    o_min: [f32; 3],
    o_max: [f32; 3],
    inv_min: [f32; 3],
    inv_max: [f32; 3],
    hi_near: [bool; 3],
    axis: [Axis; 3],
}

impl Bounds {
    fn of(rays: &[Ray], mask: u64) -> Bounds {
        let mut b = Bounds {
            o: [[0.0; PACKET_RAYS]; 3],
            inv: [[0.0; PACKET_RAYS]; 3],
            o_min: [f32::INFINITY; 3],
            o_max: [f32::NEG_INFINITY; 3],
            inv_min: [f32::INFINITY; 3],
            inv_max: [f32::NEG_INFINITY; 3],
            hi_near: [false; 3],
            axis: [Axis::LoNear; 3],
        };
        for r in bits(mask) {
            let ray = &rays[r];
            for k in 0..3 {
                b.o_min[k] = b.o_min[k].min(ray.origin[k]);
                b.o_max[k] = b.o_max[k].max(ray.origin[k]);
                b.inv_min[k] = b.inv_min[k].min(ray.inv_dir[k]);
                b.inv_max[k] = b.inv_max[k].max(ray.inv_dir[k]);
                b.hi_near[k] = ray.inv_dir[k] < 0.0;
                b.axis[k] = Axis::of(ray.inv_dir[k]);
                b.o[k][r] = ray.origin[k];
                b.inv[k][r] = ray.inv_dir[k];
            }
        }
        b
    }

    /// Bit `i` set where ray `8g + i`'s own `ray_box(ray, bx, prune_t(t[8g + i]))`
    /// accepts `bx`: that test on eight rays at once (the same operations as
    /// `ray_box`, whose per-axis `min`/`max` is the near/far selection for these rays,
    /// and no NaN can arise: lanes.rs). `t = -inf` rejects.
    #[inline(always)]
    fn enters(&self, g: usize, bx: &Aabb, t: &[f32; PACKET_RAYS]) -> u32 {
        let ld = |a: &[f32; PACKET_RAYS]| {
            f32x8::from(<[f32; 8]>::try_from(&a[8 * g..8 * g + 8]).unwrap())
        };
        let mut enter = f32x8::ZERO;
        let mut exit = ld(t) * f32x8::splat(T_MAX_SLACK);
        for k in 0..3 {
            let (o, inv) = (ld(&self.o[k]), ld(&self.inv[k]));
            let (near, far) = if self.hi_near[k] {
                (bx.max[k], bx.min[k])
            } else {
                (bx.min[k], bx.max[k])
            };
            enter = enter.fast_max((f32x8::splat(near) - o) * inv);
            exit = exit.fast_min((f32x8::splat(far) - o) * inv);
        }
        let exit = exit * f32x8::splat(1.0 + 2.0 * SLAB_GAMMA3);
        enter.simd_le(exit).to_bitmask()
    }

    /// [`L8::splat_ray`] of a ray of the packet, without its checks: a packable ray has
    /// no zero component, is finite, and has the packet's near planes.
    #[inline(always)]
    fn lanes(&self, ray: &Ray) -> RayLanes<f32x8> {
        let s = |v: glam::Vec3| [f32x8::splat(v.x), f32x8::splat(v.y), f32x8::splat(v.z)];
        RayLanes {
            o: s(ray.origin),
            inv: s(ray.inv_dir),
            zero: [false; 3],
            axis: self.axis,
            finite: true,
        }
    }
}

/// The best `t` of every live ray, twice (the other lanes `-inf` in one copy and `+inf`
/// in the other), for the packet's bounds in a few SIMD operations: the interval test's
/// `t_max` (the largest `prune_t(best.t)`) and the smallest `pop_limit(best.t)` (below
/// it no ray leaves a subtree at a pop).
#[repr(C, align(32))]
struct Limits {
    hi: [f32; PACKET_RAYS],
    lo: [f32; PACKET_RAYS],
}

impl Limits {
    fn new() -> Limits {
        Limits {
            hi: [f32::NEG_INFINITY; PACKET_RAYS],
            lo: [f32::INFINITY; PACKET_RAYS],
        }
    }
    #[inline(always)]
    fn set(&mut self, r: usize, t: f32) {
        self.hi[r] = t;
        self.lo[r] = t;
    }
    #[inline(always)]
    fn remove(&mut self, r: usize) {
        self.hi[r] = f32::NEG_INFINITY;
        self.lo[r] = f32::INFINITY;
    }
    /// `(t_max, min_limit)`; `prune_t` and `pop_limit` are increasing, so they are those
    /// of the largest and smallest `t`.
    #[inline(always)]
    fn bounds(&self) -> (f32, f32) {
        let lane = |a: &[f32; PACKET_RAYS], i: usize| {
            f32x8::from(<[f32; 8]>::try_from(&a[8 * i..8 * i + 8]).unwrap())
        };
        let (mut hi, mut lo) = (lane(&self.hi, 0), lane(&self.lo, 0));
        for i in 1..PACKET_RAYS / 8 {
            hi = hi.fast_max(lane(&self.hi, i));
            lo = lo.fast_min(lane(&self.lo, i));
        }
        let hi = hi
            .as_array()
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        let lo = lo.as_array().iter().fold(f32::INFINITY, |a, &b| a.min(b));
        (prune_t(hi), pop_limit(lo))
    }
}

/// The set bits of `m`, lowest first.
#[inline(always)]
fn bits(mut m: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            i
        })
    })
}

/// Bit `i` set where some ray of the packet may enter child `i` (a superset of the
/// children any ray's own box test accepts with `t_max` at most `t_max`), and a lower
/// bound of every ray's entry distance per child (module docs).
#[inline(always)]
fn interval_hit(b: &Bounds, lo: &[f32x8; 3], hi: &[f32x8; 3], t_max: f32) -> (u32, f32x8) {
    let mut enter = f32x8::ZERO;
    let mut exit = f32x8::splat(t_max);
    for k in 0..3 {
        let (i0, i1) = (f32x8::splat(b.inv_min[k]), f32x8::splat(b.inv_max[k]));
        let (o_lo, o_hi) = (f32x8::splat(b.o_min[k]), f32x8::splat(b.o_max[k]));
        // the near plane's difference is smallest (inv > 0) or largest (inv < 0) at one
        // end of the origin range, the far plane's the other way round
        let (dn, df) = if b.hi_near[k] {
            (hi[k] - o_lo, lo[k] - o_hi)
        } else {
            (lo[k] - o_hi, hi[k] - o_lo)
        };
        enter = enter.fast_max((dn * i0).fast_min(dn * i1));
        exit = exit.fast_min((df * i0).fast_max(df * i1));
    }
    let exit = exit * f32x8::splat(1.0 + 2.0 * SLAB_GAMMA3);
    (enter.simd_le(exit).to_bitmask(), enter)
}

/// The octant of `ray` by the signs of `1/dir` (bit k: axis k's near plane is `hi`).
#[inline(always)]
fn near_planes(ray: &Ray) -> usize {
    let inv = ray.inv_dir;
    (inv.x < 0.0) as usize | ((inv.y < 0.0) as usize) << 1 | ((inv.z < 0.0) as usize) << 2
}

/// Whether `ray` can ride in a packet: finite origin and direction, a finite nonzero
/// `1/dir` on every axis (so every axis has a near plane), a non-NaN range.
#[inline(always)]
pub fn packable(ray: &Ray) -> bool {
    ray.origin.is_finite()
        && (0..3).all(|k| Axis::of(ray.inv_dir[k]) != Axis::Either && ray.dir[k].is_finite())
        && !ray.t_max.is_nan()
        && !ray.t_min.is_nan()
}

/// Fewest rays of one octant worth a packet traversal.
pub const MIN_PACKET: u32 = 8;
/// Largest spread of the rays' unit directions (per component) worth a packet
/// traversal: about 11 degrees.
pub const MAX_SPREAD: f32 = 0.2;

/// Whether the rays `m` (of one octant) are worth a packet traversal: enough of them,
/// with nearly parallel directions (a camera tile, shadow rays from a tile to one
/// light). Diffuse and ambient-occlusion rays fail it and go one by one: a packet's
/// interval test would accept nearly everything and every ray would wait on the others.
fn coherent(rays: &[Ray], m: u64) -> bool {
    if m.count_ones() < MIN_PACKET {
        return false;
    }
    let (mut lo, mut hi) = (glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY);
    for r in bits(m) {
        let d = rays[r].dir.normalize();
        lo = lo.min(d);
        hi = hi.max(d);
    }
    (hi - lo).max_element() <= MAX_SPREAD
}

/// The stack of [`Entry`]s, left uninitialised as in the single-ray traversal.
struct Stack {
    a: [MaybeUninit<Entry>; STACK_SIZE],
    n: usize,
}

impl Stack {
    #[inline(always)]
    fn push(&mut self, e: Entry) {
        self.a[self.n].write(e);
        self.n += 1;
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<Entry> {
        self.n = self.n.checked_sub(1)?;
        // SAFETY: every slot below the old `n` was written by `push`.
        Some(unsafe { self.a[self.n].assume_init() })
    }
}

impl WideTree<L8> {
    /// Closest hits (or, with `ANY`, any hits) of `rays` (at most [`PACKET_RAYS`]) into
    /// `out`, the box test `B` per ray: rays grouped by octant into packets, the rest
    /// one by one. The same bits as [`WideTree::trace`] per ray.
    #[inline(always)]
    pub fn trace_packet<T: PacketTest, const ANY: bool, B: BoxTest<L8>>(
        &self,
        rays: &[Ray],
        out: &mut [Hit],
    ) {
        assert!(rays.len() <= PACKET_RAYS && out.len() == rays.len());
        let mut by_octant = [0u64; 8];
        for (i, ray) in rays.iter().enumerate() {
            if packable(ray) {
                by_octant[near_planes(ray)] |= 1 << i;
            } else {
                out[i] = self.trace::<T, ANY, B>(ray);
            }
        }
        for m in by_octant {
            if coherent(rays, m) {
                self.trace_octant::<T, ANY, B>(rays, m, out);
            } else {
                for i in bits(m) {
                    out[i] = self.trace::<T, ANY, B>(&rays[i]);
                }
            }
        }
    }

    /// The packet traversal of the rays `mask` of `rays`, which share their octant.
    #[inline(always)]
    fn trace_octant<T: PacketTest, const ANY: bool, B: BoxTest<L8>>(
        &self,
        rays: &[Ray],
        mask: u64,
        out: &mut [Hit],
    ) {
        let mut best = [Hit::NONE; PACKET_RAYS];
        for r in bits(mask) {
            best[r] = Hit::start(&rays[r]);
        }
        let Some(root) = self.root else {
            for r in bits(mask) {
                out[r] = Hit::NONE;
            }
            return;
        };
        let bounds = Bounds::of(rays, mask);
        let rb = &self.root_box;
        let mut limits = Limits::new();
        for r in bits(mask) {
            limits.set(r, best[r].t);
        }
        let mut live = 0u64;
        for g in 0..PACKET_RAYS / 8 {
            if mask >> (8 * g) & 0xff != 0 {
                live |= (bounds.enters(g, rb, &limits.hi) as u64) << (8 * g);
            }
        }
        live &= mask;
        for r in bits(mask & !live) {
            limits.remove(r);
        }
        if live == 0 {
            for r in bits(mask) {
                out[r] = Hit::NONE;
            }
            return;
        }
        // the largest prune bound and the smallest pop limit over the live rays,
        // refreshed after every leaf
        let (mut t_max, mut min_limit) = limits.bounds();
        let mut stack = Stack {
            a: [const { MaybeUninit::uninit() }; STACK_SIZE],
            n: 0,
        };
        let mut cur = Entry {
            r: root,
            parent: u32::MAX,
            slot: 0,
            lb: 0.0,
            mask: live,
        };
        'walk: loop {
            if cur.r & LEAF == 0 {
                let n = &self.nodes[cur.r as usize];
                let (ia, lb) = interval_hit(&bounds, &n.lo, &n.hi, t_max);
                let mut open = ia & ((1u32 << n.count) - 1);
                // the first ray of the node's rays that enters each child, and its
                // entry distance (the order the children are visited in)
                let mut first = [0u32; 8];
                let mut dist = [0.0f32; 8];
                let mut todo = cur.mask;
                while open != 0 && todo != 0 {
                    let r = todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    let ray_lanes = bounds.lanes(&rays[r]);
                    let (h, d) = B::hit(&ray_lanes, &rays[r], &n.lo, &n.hi, prune_t(best[r].t));
                    let mut new = h & open;
                    open &= !h;
                    let d = d.as_array();
                    while new != 0 {
                        let c = new.trailing_zeros() as usize;
                        new &= new - 1;
                        first[c] = r as u32;
                        dist[c] = d[c];
                    }
                }
                let mut hit = ia & ((1u32 << n.count) - 1) & !open;
                if hit != 0 {
                    let lb = lb.as_array();
                    let child = n.child.as_ref();
                    let entry = |c: usize| Entry {
                        r: child[c],
                        parent: cur.r,
                        slot: c as u32,
                        lb: lb[c],
                        mask: cur.mask & (u64::MAX << first[c]),
                    };
                    if hit & (hit - 1) == 0 {
                        cur = entry(hit.trailing_zeros() as usize);
                        continue 'walk;
                    }
                    // children nearest first (by their first ray's entry, as keys of
                    // the single-ray traversal: the order only decides what is culled),
                    // the others stacked
                    let mut order = [0u64; 8];
                    let mut k = 0;
                    while hit != 0 {
                        let c = hit.trailing_zeros() as usize;
                        hit &= hit - 1;
                        order[k] = nearest_key(dist[c], c);
                        k += 1;
                    }
                    sort_keys(&mut order, k);
                    for &key in order[1..k].iter().rev() {
                        stack.push(entry(key_slot(key)));
                    }
                    cur = entry(key_slot(order[0]));
                    continue 'walk;
                }
            } else {
                let bx = if cur.parent == u32::MAX {
                    self.root_box
                } else {
                    self.nodes[cur.parent as usize].child_box(cur.slot as usize)
                };
                if self.leaf::<T, ANY>(rays, &bounds, cur, &bx, &mut best, &mut live, &mut limits) {
                    if ANY && live == 0 {
                        break 'walk;
                    }
                    (t_max, min_limit) = limits.bounds();
                }
            }
            loop {
                let Some(mut e) = stack.pop() else {
                    break 'walk;
                };
                e.mask &= live;
                if e.lb > min_limit {
                    for r in bits(e.mask) {
                        if e.lb > pop_limit(best[r].t) {
                            e.mask &= !(1 << r);
                        }
                    }
                }
                if e.mask != 0 {
                    cur = e;
                    break;
                }
            }
        }
        for r in bits(mask) {
            out[r] = best[r].or_none();
        }
    }

    /// The leaf `cur` (box `bx`) for each of its rays that its own box test lets in;
    /// with `ANY`, rays that find a hit leave `live`. Returns whether a ray's best hit
    /// changed (or a ray left).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn leaf<T: PacketTest, const ANY: bool>(
        &self,
        rays: &[Ray],
        bounds: &Bounds,
        cur: Entry,
        bx: &Aabb,
        best: &mut [Hit; PACKET_RAYS],
        live: &mut u64,
        limits: &mut Limits,
    ) -> bool {
        let first = (cur.r & !LEAF) as usize;
        let mut changed = false;
        let mut enter = 0u64;
        for g in 0..PACKET_RAYS / 8 {
            if cur.mask >> (8 * g) & 0xff != 0 {
                enter |= (bounds.enters(g, bx, &limits.hi) as u64) << (8 * g);
            }
        }
        for r in bits(cur.mask & enter) {
            let ray = &rays[r];
            let test = T::for_ray(ray);
            let before = best[r].t;
            let mut p = first;
            loop {
                test.test(&self.packets, p, ray, &mut best[r]);
                if ANY && best[r].is_hit() {
                    *live &= !(1 << r);
                    limits.remove(r);
                    changed = true;
                    break;
                }
                if self.packets.get(p).more == 0 {
                    break;
                }
                p += 1;
            }
            if !ANY && best[r].t != before {
                limits.set(r, best[r].t);
                changed = true;
            }
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brute::intersect_all_with;
    use crate::intersect::{ray_box, Isect, MollerTrumbore, Watertight};
    use crate::wide_bvh::lanes::Portable;
    use crate::wide_bvh::packet::{MollerTrumbore4, Watertight4};
    use crate::wide_bvh::Bvh8Packet;
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A packet of 1 to 64 rays: from one eye (a camera tile) or from jittered origins,
    /// in a narrow or a wide cone (mixed octants), some with zero direction components,
    /// a finite `t_max` or a positive `t_min`.
    fn packet(rng: &mut ChaCha8Rng, b: &Aabb) -> Vec<Ray> {
        let n = if rng.gen_bool(0.7) {
            64
        } else {
            rng.gen_range(1..=64)
        };
        let eye =
            b.center() + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * b.extent() * 3.0;
        let aim = b.center() + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * b.extent();
        let spread = if rng.gen_bool(0.8) { 0.02 } else { 1.0 };
        let jitter = if rng.gen_bool(0.5) { 0.0 } else { 0.05 };
        let segment = rng.gen_bool(0.3);
        (0..n)
            .map(|_| {
                let o = eye + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * jitter;
                let mut d = (aim - eye).normalize()
                    + (Vec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5) * spread;
                if rng.gen_bool(0.03) {
                    d[rng.gen_range(0..3)] = 0.0;
                }
                if segment {
                    Ray::segment(o, d, rng.gen_range(0.0..0.5), rng.gen_range(0.5..4.0))
                } else {
                    Ray::new(o, d)
                }
            })
            .collect()
    }

    /// Every ray of every packet: the closest hit is brute force's bits (both triangle
    /// tests, AVX where the CPU has it and the portable box test), and the any-hit
    /// answer is a hit exactly where brute force finds one.
    #[test]
    fn packets_equal_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(64);
        let mut hits = 0;
        let mut total = 0;
        let mut packets = 0;
        for offset in [0.0, 1.0e6] {
            let tris = crate::wide_bvh::tests::scene(&mut rng, offset);
            let bvh = Bvh8Packet::build(&tris);
            let b = tris.bounds();
            for _ in 0..300 {
                let rays = packet(&mut rng, &b);
                let mask = rays
                    .iter()
                    .enumerate()
                    .fold(0u64, |m, (i, r)| m | (packable(r) as u64) << i);
                packets += (0..8)
                    .filter(|&o| {
                        let m = mask
                            & rays
                                .iter()
                                .enumerate()
                                .fold(0, |m, (i, r)| m | ((near_planes(r) == o) as u64) << i);
                        coherent(&rays, m)
                    })
                    .count();
                for isect in Isect::ALL {
                    let want: Vec<Hit> = rays
                        .iter()
                        .map(|r| match isect {
                            Isect::MollerTrumbore => intersect_all_with::<MollerTrumbore>(&tris, r),
                            Isect::Watertight => intersect_all_with::<Watertight>(&tris, r),
                        })
                        .collect();
                    let mut got = vec![Hit::NONE; rays.len()];
                    bvh.trace_rays(&rays, isect, false, &mut got);
                    let mut portable = vec![Hit::NONE; rays.len()];
                    match isect {
                        Isect::MollerTrumbore => bvh
                            .tree()
                            .trace_packet::<MollerTrumbore4, false, Portable>(&rays, &mut portable),
                        Isect::Watertight => bvh
                            .tree()
                            .trace_packet::<Watertight4, false, Portable>(&rays, &mut portable),
                    }
                    let mut any = vec![Hit::NONE; rays.len()];
                    bvh.trace_rays(&rays, isect, true, &mut any);
                    for i in 0..rays.len() {
                        assert!(
                            Hit::same_bits(&got[i], &want[i]),
                            "{isect:?} ray {i} {:?}: {:?} != brute {:?}",
                            rays[i],
                            got[i],
                            want[i]
                        );
                        assert!(
                            Hit::same_bits(&portable[i], &want[i]),
                            "portable {isect:?} ray {i}"
                        );
                        assert_eq!(
                            any[i].is_hit(),
                            want[i].is_hit(),
                            "any-hit {isect:?} ray {i}"
                        );
                        hits += want[i].is_hit() as usize;
                        total += 1;
                    }
                }
            }
        }
        assert!(hits > total / 4, "only {hits} of {total} rays hit");
        assert!(packets > 250, "only {packets} packet traversals");
    }

    /// The interval test accepts every child some ray's own box test accepts, with an
    /// entry bound at most that ray's entry, and the eight-ray box test accepts exactly
    /// what `ray_box` accepts (random nodes and packets sharing an octant).
    #[test]
    fn interval_test_bounds_every_ray() {
        use crate::wide_bvh::lanes::tests::random_children;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut accepted = 0;
        for _ in 0..20_000 {
            let (lo, hi) = random_children(&mut rng, 8, false);
            let col =
                |v: &[[f32; 3]], k: usize| f32x8::from_array(std::array::from_fn(|i| v[i][k]));
            let (l, h) = (
                [0, 1, 2].map(|k| col(&lo, k)),
                [0, 1, 2].map(|k| col(&hi, k)),
            );
            let sign = Vec3::new(
                if rng.gen_bool(0.5) { 1.0 } else { -1.0 },
                if rng.gen_bool(0.5) { 1.0 } else { -1.0 },
                if rng.gen_bool(0.5) { 1.0 } else { -1.0 },
            );
            let base = Vec3::new(
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
            );
            let rays: Vec<Ray> = (0..8)
                .map(|_| {
                    let o =
                        base + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * rng.gen_range(0.0..2.0);
                    let d = Vec3::new(
                        rng.gen_range(0.01..1.0),
                        rng.gen_range(0.01..1.0),
                        rng.gen_range(0.01..1.0),
                    );
                    Ray::new(o, d * sign)
                })
                .collect();
            let t_max = if rng.gen_bool(0.5) {
                f32::INFINITY
            } else {
                rng.gen_range(0.0..6.0)
            };
            let bounds = Bounds::of(&rays, 0xff);
            let (mask, lb) = interval_hit(&bounds, &l, &h, t_max);
            // the eight-ray box test is `ray_box` ray by ray
            let mut t = [f32::NEG_INFINITY; PACKET_RAYS];
            t[..8].fill(t_max / T_MAX_SLACK);
            for i in 0..8 {
                let bx = Aabb::new(Vec3::from(lo[i]), Vec3::from(hi[i]));
                let got = bounds.enters(0, &bx, &t);
                for (r, ray) in rays.iter().enumerate() {
                    let want = ray_box(ray, bx.min, bx.max, prune_t(t[r])).is_some();
                    assert_eq!(
                        got >> r & 1 == 1,
                        want,
                        "ray {r} {ray:?} box {bx:?} t {}",
                        t[r]
                    );
                }
                assert_eq!(bounds.enters(0, &bx, &[f32::NEG_INFINITY; PACKET_RAYS]), 0);
            }
            for ray in &rays {
                for i in 0..8 {
                    if let Some(t) = ray_box(ray, Vec3::from(lo[i]), Vec3::from(hi[i]), t_max) {
                        assert!(mask >> i & 1 == 1, "child {i} rejected for {ray:?}");
                        assert!(
                            lb.as_array()[i] <= t,
                            "entry bound {} > {t}",
                            lb.as_array()[i]
                        );
                        accepted += 1;
                    }
                }
            }
        }
        assert!(accepted > 10_000, "only {accepted} accepted");
    }

    /// A coordinate or direction component from anywhere in f32: zeros of both signs,
    /// small grid values, magnitudes from 1e-45 to 1e38.
    fn wild(rng: &mut ChaCha8Rng) -> f32 {
        match rng.gen_range(0..10) {
            0 => 0.0,
            1 => -0.0,
            2 => rng.gen_range(-4i32..4) as f32 * 0.5,
            _ => {
                let e = rng.gen_range(-45i32..39);
                let m: f32 = rng.gen_range(1.0..2.0);
                let v = m * 10f32.powi(e);
                if rng.gen_bool(0.5) {
                    v
                } else {
                    -v
                }
            }
        }
    }

    /// The bounds at extreme values (coordinates from 1e-45 to 1e38, half-infinite and
    /// infinite boxes, origins on box planes, `t_max` of -1, -0, `f32::MAX` and inf): the
    /// eight-ray leaf test and the lane test are `ray_box`, and the interval test accepts
    /// every child a ray accepts with an entry bound at most that ray's entry.
    #[test]
    fn interval_and_leaf_tests_at_extreme_values() {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut acc = 0u64;
        for it in 0..40_000 {
            let mut lo = [[0f32; 3]; 8];
            let mut hi = [[0f32; 3]; 8];
            for i in 0..8 {
                for k in 0..3 {
                    let (a, b) = (wild(&mut rng), wild(&mut rng));
                    let (a, b) = if rng.gen_bool(0.05) {
                        (f32::NEG_INFINITY, b)
                    } else {
                        (a, b)
                    };
                    let (a, b) = if rng.gen_bool(0.05) {
                        (a, f32::INFINITY)
                    } else {
                        (a, b)
                    };
                    lo[i][k] = a.min(b);
                    hi[i][k] = a.max(b);
                }
                if rng.gen_bool(0.05) {
                    lo[i] = [f32::NEG_INFINITY; 3];
                    hi[i] = [f32::INFINITY; 3];
                }
            }
            let col =
                |v: &[[f32; 3]; 8], k: usize| f32x8::from_array(std::array::from_fn(|i| v[i][k]));
            let (l, h) = (
                [0, 1, 2].map(|k| col(&lo, k)),
                [0, 1, 2].map(|k| col(&hi, k)),
            );
            let sign = [0, 1, 2].map(|_| if rng.gen_bool(0.5) { 1.0f32 } else { -1.0 });
            let base = Vec3::new(wild(&mut rng), wild(&mut rng), wild(&mut rng));
            let n = rng.gen_range(1..=64);
            let mut rays = Vec::new();
            while rays.len() < n {
                let o = if rng.gen_bool(0.5) {
                    base
                } else {
                    Vec3::new(wild(&mut rng), wild(&mut rng), wild(&mut rng))
                };
                let o = if rng.gen_bool(0.3) {
                    Vec3::new(lo[0][0], hi[1][1], o.z)
                } else {
                    o
                };
                let d = Vec3::new(
                    wild(&mut rng).abs() * sign[0],
                    wild(&mut rng).abs() * sign[1],
                    wild(&mut rng).abs() * sign[2],
                );
                let tm = match rng.gen_range(0..6) {
                    0 => f32::INFINITY,
                    1 => -0.0,
                    2 => -1.0,
                    3 => f32::MAX,
                    _ => wild(&mut rng).abs(),
                };
                let r = Ray::segment(o, d, 0.0, tm);
                if packable(&r) && r.origin.is_finite() {
                    rays.push(r);
                }
            }
            let mask = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
            let b = Bounds::of(&rays, mask);
            let mut t = [f32::NEG_INFINITY; PACKET_RAYS];
            for (r, ray) in rays.iter().enumerate() {
                t[r] = ray.t_max;
            }
            let t_max = prune_t(
                rays.iter()
                    .map(|r| r.t_max)
                    .fold(f32::NEG_INFINITY, f32::max),
            );
            let (m, lb) = interval_hit(&b, &l, &h, t_max);
            for i in 0..8 {
                let bx = Aabb::new(Vec3::from(lo[i]), Vec3::from(hi[i]));
                let mut got = 0u64;
                for g in 0..8 {
                    got |= (b.enters(g, &bx, &t) as u64) << (8 * g);
                }
                for (r, ray) in rays.iter().enumerate() {
                    let want = ray_box(ray, bx.min, bx.max, prune_t(ray.t_max));
                    assert_eq!(
                        got >> r & 1 == 1,
                        want.is_some(),
                        "enters it {it} ray {r} {ray:?} box {bx:?}"
                    );
                    // the lanes test too
                    let (hm, hd) = <Portable as BoxTest<L8>>::hit(
                        &b.lanes(ray),
                        ray,
                        &l,
                        &h,
                        prune_t(ray.t_max),
                    );
                    assert_eq!(hm >> i & 1 == 1, want.is_some(), "lanes it {it}");
                    if let Some(e) = want {
                        assert_eq!(hd.as_array()[i], e);
                        assert!(m >> i & 1 == 1, "interval rejects it {it} child {i} ray {ray:?} box {bx:?} t_max {t_max}");
                        assert!(
                            lb.as_array()[i] <= e,
                            "lb {} > {e} it {it}",
                            lb.as_array()[i]
                        );
                        acc += 1;
                    }
                    let e_nolimit = ray_box(ray, bx.min, bx.max, f32::INFINITY);
                    if let Some(e) = e_nolimit {
                        assert!(lb.as_array()[i] <= e, "lb2 it {it}");
                    }
                }
            }
        }
        assert!(acc > 10000);
    }
}
