//! The one switch that turns the hand-written AVX paths off: with `ACCEL_NO_AVX` set,
//! the wide BVHs' AVX box test ([`crate::wide_bvh`]) and the kd-tree's AVX2 histogram
//! take their portable twins, so both can be timed on the same machine and binary.
//! Each answer is cached once per process: the wide BVHs ask per ray.

use std::sync::OnceLock;

/// Whether the AVX paths may run: the CPU has AVX and `ACCEL_NO_AVX` is not set.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // (only x86-64 has AVX paths)
pub(crate) fn avx() -> bool {
    static AVX: OnceLock<bool> = OnceLock::new();
    *AVX.get_or_init(|| allowed() && detected(Feature::Avx))
}

/// Whether the AVX2 paths may run: the CPU has AVX2 and `ACCEL_NO_AVX` is not set.
pub(crate) fn avx2() -> bool {
    static AVX2: OnceLock<bool> = OnceLock::new();
    *AVX2.get_or_init(|| allowed() && detected(Feature::Avx2))
}

fn allowed() -> bool {
    std::env::var_os("ACCEL_NO_AVX").is_none()
}

enum Feature {
    Avx,
    Avx2,
}

#[cfg(target_arch = "x86_64")]
fn detected(f: Feature) -> bool {
    match f {
        Feature::Avx => is_x86_feature_detected!("avx"),
        Feature::Avx2 => is_x86_feature_detected!("avx2"),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detected(_: Feature) -> bool {
    false
}
