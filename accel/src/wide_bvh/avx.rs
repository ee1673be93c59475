//! The 8-wide box test in one AVX register per coordinate, chosen at run time.
//!
//! The build targets baseline x86-64 (SSE2), where `wide`'s `f32x8` is two SSE registers,
//! so every box-test operation of an 8-wide node costs two instructions. Where the CPU has
//! AVX (`is_x86_feature_detected!`, checked once per process), [`trace8`] runs the same
//! traversal compiled with AVX enabled and this box test written with `std::arch`
//! intrinsics. It is the portable test ([`super::lanes::L8`]'s `hit`) operation for
//! operation: `vminps`/`vmaxps` are `minps`/`maxps` on eight lanes (`a < b ? a : b`, NaN
//! included), the compares are the same ordered quiet predicates (`_CMP_EQ_OQ`,
//! `_CMP_LE_OQ`), the select is the same blend and the operand order is the same, so the
//! mask and entry distances are the same bits (tested against the portable test on random
//! nodes). No FMA: the products and sums are rounded separately, as in the portable code.

#![cfg(target_arch = "x86_64")]

use super::collapse::WideTree;
use super::lanes::{Axis, BoxTest, Lanes, RayLanes, L8};
use super::packet::PacketTest;
use crate::intersect::{Hit, Ray, SLAB_GAMMA3};
use ::wide::f32x8;
use std::arch::x86_64::*;

/// Whether this CPU runs AVX, unless `ACCEL_NO_AVX` is set (to time the portable path on
/// the same machine: [`crate::simd_switch`]).
pub fn available() -> bool {
    crate::simd_switch::avx()
}

/// The AVX box test ([`BoxTest`] for 8-wide nodes); only reached through [`trace8`].
pub struct Avx8;

#[inline(always)]
fn reg(v: &f32x8) -> __m256 {
    // SAFETY: f32x8 is 32 bytes of eight f32 lanes; loadu has no alignment demand and
    // this is only reached inside `trace8`, which runs only where AVX is available.
    unsafe { _mm256_loadu_ps(v.as_array().as_ptr()) }
}

#[inline(always)]
fn back(v: __m256) -> f32x8 {
    let mut a = [0.0f32; 8];
    // SAFETY: as in `reg`.
    unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
    f32x8::from_array(a)
}

impl BoxTest<L8> for Avx8 {
    #[inline(always)]
    fn hit(
        r: &RayLanes<f32x8>,
        ray: &Ray,
        lo: &[f32x8; 3],
        hi: &[f32x8; 3],
        t_max: f32,
    ) -> (u32, f32x8) {
        if !r.finite {
            return L8::hit(r, ray, lo, hi, t_max);
        }
        // SAFETY: AVX is enabled in every function this is inlined into (`trace8`).
        unsafe {
            let mut tn = [_mm256_setzero_ps(); 3];
            let mut tf = [_mm256_setzero_ps(); 3];
            for k in 0..3 {
                let (o, inv) = (reg(&r.o[k]), reg(&r.inv[k]));
                let (l, h) = (reg(&lo[k]), reg(&hi[k]));
                let t0 = _mm256_mul_ps(_mm256_sub_ps(l, o), inv);
                let t1 = _mm256_mul_ps(_mm256_sub_ps(h, o), inv);
                let (n, f) = match r.axis[k] {
                    Axis::LoNear => (t0, t1),
                    Axis::HiNear => (t1, t0),
                    Axis::Either => {
                        let mut n = _mm256_min_ps(t0, t1);
                        let mut f = _mm256_max_ps(t0, t1);
                        if r.zero[k] {
                            let on = _mm256_or_ps(
                                _mm256_cmp_ps::<_CMP_EQ_OQ>(o, l),
                                _mm256_cmp_ps::<_CMP_EQ_OQ>(o, h),
                            );
                            n = _mm256_blendv_ps(n, _mm256_set1_ps(f32::NEG_INFINITY), on);
                            f = _mm256_blendv_ps(f, _mm256_set1_ps(f32::INFINITY), on);
                        }
                        (n, f)
                    }
                };
                tn[k] = n;
                tf[k] = f;
            }
            let t_enter = _mm256_max_ps(
                _mm256_max_ps(_mm256_max_ps(tn[0], tn[1]), tn[2]),
                _mm256_setzero_ps(),
            );
            let t_exit = _mm256_mul_ps(
                _mm256_min_ps(
                    _mm256_min_ps(_mm256_min_ps(tf[0], tf[1]), tf[2]),
                    _mm256_set1_ps(t_max),
                ),
                _mm256_set1_ps(1.0 + 2.0 * SLAB_GAMMA3),
            );
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_exit)) as u32;
            (mask, back(t_enter))
        }
    }
}

/// [`WideTree::trace`] over an 8-wide tree with the AVX box test, compiled with AVX.
///
/// # Safety
/// Call only where [`available`] is true.
#[target_feature(enable = "avx")]
pub unsafe fn trace8<T: PacketTest, const ANY: bool>(tree: &WideTree<L8>, ray: &Ray) -> Hit {
    tree.trace::<T, ANY, Avx8>(ray)
}

/// [`WideTree::trace_packet`] with the AVX box test, compiled with AVX.
///
/// # Safety
/// Call only where [`available`] is true.
#[target_feature(enable = "avx")]
pub unsafe fn trace_packet8<T: PacketTest, const ANY: bool>(
    tree: &WideTree<L8>,
    rays: &[Ray],
    out: &mut [Hit],
) {
    tree.trace_packet::<T, ANY, Avx8>(rays, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wide_bvh::lanes::tests::{random_children, random_ray};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[target_feature(enable = "avx")]
    unsafe fn hit_avx(
        r: &RayLanes<f32x8>,
        ray: &Ray,
        lo: &[f32x8; 3],
        hi: &[f32x8; 3],
        t_max: f32,
    ) -> (u32, f32x8) {
        Avx8::hit(r, ray, lo, hi, t_max)
    }

    /// Mask and accepted distances are the portable test's bits on random nodes (zero
    /// direction components with origins on box planes, flat and infinite boxes, NaN
    /// coordinates and finite `t_max` included).
    #[test]
    fn avx_box_test_equals_portable() {
        if !available() {
            eprintln!("no AVX on this CPU: test skipped");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut accepted = 0;
        for _ in 0..50_000 {
            let (lo, hi) = random_children(&mut rng, 8, true);
            let (ray, t_max) = random_ray(&mut rng);
            let col =
                |v: &[[f32; 3]], k: usize| f32x8::from_array(std::array::from_fn(|i| v[i][k]));
            let (lo, hi) = (
                [0, 1, 2].map(|k| col(&lo, k)),
                [0, 1, 2].map(|k| col(&hi, k)),
            );
            let r = L8::splat_ray(&ray);
            let want = L8::hit(&r, &ray, &lo, &hi, t_max);
            // SAFETY: AVX checked above.
            let got = unsafe { hit_avx(&r, &ray, &lo, &hi, t_max) };
            assert_eq!(got.0, want.0, "mask, {ray:?} t_max {t_max} {lo:?} {hi:?}");
            for i in 0..8 {
                if want.0 >> i & 1 == 1 {
                    assert_eq!(
                        got.1.as_array()[i].to_bits(),
                        want.1.as_array()[i].to_bits(),
                        "lane {i} distance, {ray:?}"
                    );
                    accepted += 1;
                }
            }
        }
        assert!(accepted > 50_000, "only {accepted} accepted lanes");
    }
}
