//! Closest-hit (and any-hit) traversal of the wide tree: all child boxes of a node in
//! one SIMD test, the accepted children visited nearest first (sorted by entry
//! distance, the others stacked with their entry distances; any-hit rays take them in
//! slot order, unsorted), leaves tested a packet at a time. The search starts at [`Hit::start`] (the ray's `t_max`), so boxes beyond
//! `t_max` are pruned and a hit is kept only when `t <= t_max`; the packet tests reject
//! `t <= max(0, t_min)` as the scalar tests do.
//!
//! Pruning is the scalar BVH's ([`crate::bvh::Bvh::intersect_flat`]): a child is
//! skipped only when `ray_box(.., prune_t(best.t))` rejects it (the lane test is that
//! test), and a stacked child only when its entry distance is past
//! `pop_limit(best.t)`. So the result is the same bits as brute force.

use super::child_order::{key_dist, key_slot, nearest_key, sort_keys};
use super::collapse::{WideTree, LEAF};
use super::lanes::{BoxTest, Lanes, Portable, L8};
use super::packet::PacketTest;
use crate::bvh::STACK_SIZE as BVH2_STACK_SIZE;
use crate::intersect::{pop_limit, prune_t, ray_box, Hit, Ray};
use std::mem::MaybeUninit;

/// Stack entries: `N - 1` siblings per level of a tree at most
/// [`crate::bvh::STACK_SIZE`] deep (collapse.rs), for `N` up to 8.
pub const STACK_SIZE: usize = BVH2_STACK_SIZE * 7 + 1;

/// Fixed stack of (child reference, entry distance), left uninitialised: zeroing 3.6 KB
/// per ray would cost about as much as a few node visits.
struct Stack {
    a: [MaybeUninit<(u32, f32)>; STACK_SIZE],
    n: usize,
}

impl Stack {
    #[inline(always)]
    fn new() -> Stack {
        Stack {
            a: [const { MaybeUninit::uninit() }; STACK_SIZE],
            n: 0,
        }
    }
    #[inline(always)]
    fn push(&mut self, e: (u32, f32)) {
        self.a[self.n].write(e);
        self.n += 1;
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, f32)> {
        self.n = self.n.checked_sub(1)?;
        // SAFETY: every slot below the old `n` was written by `push`.
        Some(unsafe { self.a[self.n].assume_init() })
    }
}

impl<L: Lanes> WideTree<L> {
    /// Closest hit along `ray` in its range `(max(0, t_min), t_max]` with the packet
    /// test `T`.
    #[inline(never)]
    pub fn intersect<T: PacketTest>(&self, ray: &Ray) -> Hit {
        self.dispatch::<T, false>(ray)
    }

    /// Any hit along `ray` in its range (occlusion): the traversal of
    /// [`WideTree::intersect`] returning after the first packet that holds a hit.
    #[inline(never)]
    pub fn any_hit<T: PacketTest>(&self, ray: &Ray) -> Hit {
        self.dispatch::<T, true>(ray)
    }

    /// 8-wide trees take the AVX traversal where the CPU has AVX (`avx.rs`, the same
    /// bits); everything else the portable one.
    #[inline(always)]
    fn dispatch<T: PacketTest, const ANY: bool>(&self, ray: &Ray) -> Hit {
        #[cfg(target_arch = "x86_64")]
        if let Some(t8) = (self as &dyn std::any::Any).downcast_ref::<WideTree<L8>>() {
            if super::avx::available() {
                // SAFETY: AVX is available.
                return unsafe { super::avx::trace8::<T, ANY>(t8, ray) };
            }
        }
        self.trace::<T, ANY, Portable>(ray)
    }

    /// The traversal of [`WideTree::intersect`] with the box test `B`; with `ANY`, it
    /// returns at the first hit in the ray's range.
    #[inline(always)]
    pub fn trace<T: PacketTest, const ANY: bool, B: BoxTest<L>>(&self, ray: &Ray) -> Hit {
        let mut best = Hit::start(ray);
        let Some(root) = self.root else {
            return Hit::NONE;
        };
        let rb = &self.root_box;
        if ray_box(ray, rb.min, rb.max, prune_t(best.t)).is_none() {
            return Hit::NONE;
        }
        let test = T::for_ray(ray);
        let lanes = L::splat_ray(ray);
        let mut stack = Stack::new();
        let mut cur = root;
        loop {
            if cur & LEAF == 0 {
                let n = &self.nodes[cur as usize];
                let (hit, dist) = B::hit(&lanes, ray, &n.lo, &n.hi, prune_t(best.t));
                let mut mask = hit & ((1u32 << n.count) - 1);
                let child = n.child.as_ref();
                if mask != 0 {
                    if mask & (mask - 1) == 0 {
                        cur = child[mask.trailing_zeros() as usize];
                        continue;
                    }
                    let d = L::lanes(&dist);
                    // any hit ends the search: no sort, the children in slot order (the
                    // sort cost more than the earlier hits it found, NOTES.md v22)
                    if ANY {
                        let first = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        while mask != 0 {
                            let i = mask.trailing_zeros() as usize;
                            mask &= mask - 1;
                            stack.push((child[i], d[i]));
                        }
                        cur = child[first];
                        continue;
                    }
                    // nearest first (`child_order`)
                    let mut e = [0u64; 8];
                    let mut k = 0;
                    while mask != 0 {
                        let i = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        e[k] = nearest_key(d[i], i);
                        k += 1;
                    }
                    sort_keys(&mut e, k);
                    for &key in e[1..k].iter().rev() {
                        stack.push((child[key_slot(key)], key_dist(key)));
                    }
                    cur = child[key_slot(e[0])];
                    continue;
                }
            } else {
                let mut p = (cur & !LEAF) as usize;
                loop {
                    test.test(&self.packets, p, ray, &mut best);
                    if ANY && best.is_hit() {
                        return best;
                    }
                    if self.packets.get(p).more == 0 {
                        break;
                    }
                    p += 1;
                }
            }
            let limit = pop_limit(best.t);
            loop {
                let Some((c, entry)) = stack.pop() else {
                    return best.or_none();
                };
                if entry <= limit {
                    cur = c;
                    break;
                }
            }
        }
    }
}
