//! The binned levels' histogram with AVX2: a reference's six bounds (three axes' minima
//! and maxima) counted against their axes' planes in one 8-lane pass, where the scalar
//! count ([`super::binned`]'s `Planes::count`) takes six dependent chains.
//!
//! The counts are the scalar ones, bit for bit: the guess is the same f32 arithmetic
//! (subtract, multiply, clamp, truncate), and the planes it is corrected against are not
//! loaded but recomputed with the scalar construction's f64 operations in the same order
//! (`(lo + width * (j / bins)) as f32`, with `bins` a power of two so `j / bins` is the
//! exact product by its reciprocal), so no gather is needed (slow on some Intel parts
//! with the Downfall mitigation). It serves only axes whose guess is at most one plane
//! off (the scalar `one_off` case); the caller falls back otherwise.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Three axes' evenly spaced planes: plane `j` of axis `k` is
/// `(lo[k] + width[k] * (j / bins)) as f32`, its first `first[k]`, the guess's scale
/// `scale[k]`.
#[cfg(target_arch = "x86_64")]
pub(super) struct Grid {
    pub(super) lo: [f64; 3],
    pub(super) width: [f64; 3],
    pub(super) first: [f32; 3],
    pub(super) scale: [f32; 3],
}

/// Whether [`add_slots`] may run here: the CPU has AVX2 and `ACCEL_NO_AVX` is not set
/// (the switch the wide BVHs' AVX path reads too: [`crate::simd_switch`]).
pub(super) fn available() -> bool {
    crate::simd_switch::avx2()
}

/// Adds every `stride`th reference of `refs` (each `[min; 3], [max; 3], id` as bits) to
/// `h`: per axis `k`, one at its start slot `s` (`h[k][s]`) and one at its end slot `e`
/// (`h[k][N / 2 + e]`), where `s` counts the planes below its minimum (at or below it,
/// unless its box is flat on the axis) and `e` those below its maximum.
///
/// # Safety
/// Call only where [`available`] says so, with `bins` a power of two, `N == 2 * (bins +
/// 2)` (start slots, then end slots), and a grid whose guess is at most one plane off on
/// every axis.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn add_slots<const N: usize>(
    refs: &[[u32; 7]],
    stride: usize,
    grid: &Grid,
    bins: usize,
    h: &mut [[u32; N]; 3],
) {
    debug_assert!(bins.is_power_of_two() && N == 2 * (bins + 2));
    // lanes 0..3: the three minima; 3..6: the three maxima; 6, 7: unused (zero)
    let lanes = |a: [f32; 3]| _mm256_setr_ps(a[0], a[1], a[2], a[0], a[1], a[2], 0.0, 0.0);
    let c = Consts {
        lo: [
            _mm256_setr_pd(grid.lo[0], grid.lo[1], grid.lo[2], grid.lo[0]),
            _mm256_setr_pd(grid.lo[1], grid.lo[2], 0.0, 0.0),
        ],
        width: [
            _mm256_setr_pd(grid.width[0], grid.width[1], grid.width[2], grid.width[0]),
            _mm256_setr_pd(grid.width[1], grid.width[2], 0.0, 0.0),
        ],
        inv_bins: _mm256_set1_pd(1.0 / bins as f64),
    };
    let first = lanes(grid.first);
    let scale = lanes(grid.scale);
    let top = _mm256_set1_ps(bins as f32);
    let top_i = _mm256_set1_epi32(bins as i32);
    let one = _mm256_set1_epi32(1);
    let load = _mm256_setr_epi32(-1, -1, -1, -1, -1, -1, 0, 0);
    // each minimum's lane against its maximum's
    let swap = _mm256_setr_epi32(3, 4, 5, 0, 1, 2, 6, 7);
    let min_lanes = _mm256_castsi256_ps(_mm256_setr_epi32(-1, -1, -1, 0, 0, 0, 0, 0));
    let max_lanes = _mm256_castsi256_ps(_mm256_setr_epi32(0, 0, 0, -1, -1, -1, 0, 0));
    let half = N / 2;
    let mut out = [0i32; 8];
    for r in refs.iter().step_by(stride) {
        // (a masked load: the 28-byte record is not read past its end)
        let x = _mm256_maskload_ps(r.as_ptr() as *const f32, load);
        // strict where the lane is a maximum, or a minimum whose box is flat there
        let flat = _mm256_cmp_ps::<_CMP_EQ_OQ>(x, _mm256_permutevar8x32_ps(x, swap));
        let strict = _mm256_or_ps(_mm256_and_ps(flat, min_lanes), max_lanes);
        // the guess; `max` first with the guess as its first operand, so NaN gives 0
        let f = _mm256_mul_ps(_mm256_sub_ps(x, first), scale);
        let f = _mm256_min_ps(_mm256_max_ps(f, _mm256_setzero_ps()), top);
        let g = _mm256_add_epi32(_mm256_cvttps_epi32(f), one);
        // down by one unless plane g - 1 is below x (a true mask is -1)
        let g1 = _mm256_sub_epi32(g, one);
        let b1 = below(plane(g1, &c), x, strict);
        let g = _mm256_sub_epi32(g1, _mm256_castps_si256(b1));
        // up by one if g <= bins and plane g is below x
        let b2 = below(plane(_mm256_min_epi32(g, top_i), &c), x, strict);
        let over = _mm256_cmpgt_epi32(g, top_i);
        let b2 = _mm256_andnot_si256(over, _mm256_castps_si256(b2));
        let g = _mm256_sub_epi32(g, b2);
        _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, g);
        for k in 0..3 {
            h[k][out[k] as usize] += 1;
            h[k][half + out[3 + k] as usize] += 1;
        }
    }
}

/// The planes' construction, per lane, in two halves of four f64 lanes.
#[cfg(target_arch = "x86_64")]
struct Consts {
    lo: [__m256d; 2],
    width: [__m256d; 2],
    inv_bins: __m256d,
}

/// Plane `j` of each lane's axis, as the scalar construction rounds it.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn plane(j: __m256i, c: &Consts) -> __m256 {
    let half = |j: __m128i, i: usize| {
        let t = _mm256_mul_pd(_mm256_cvtepi32_pd(j), c.inv_bins);
        _mm256_cvtpd_ps(_mm256_add_pd(c.lo[i], _mm256_mul_pd(c.width[i], t)))
    };
    let lo = half(_mm256_castsi256_si128(j), 0);
    let hi = half(_mm256_extracti128_si256::<1>(j), 1);
    _mm256_set_m128(hi, lo)
}

/// Per lane: the plane `p` is below `x` (strictly where `strict`), as a mask.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn below(p: __m256, x: __m256, strict: __m256) -> __m256 {
    let lt = _mm256_cmp_ps::<_CMP_LT_OQ>(p, x);
    let le = _mm256_cmp_ps::<_CMP_LE_OQ>(p, x);
    _mm256_blendv_ps(le, lt, strict)
}
