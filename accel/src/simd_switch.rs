//! The one switch that turns the hand-written AVX paths off: with `ACCEL_NO_AVX` set,
//! the wide BVHs' AVX box test ([`crate::wide_bvh`]) and the kd-tree's AVX2 histogram
//! take their portable twins, so both can be timed on the same machine and binary.

use std::sync::OnceLock;

/// Whether the hand-written AVX and AVX2 paths may run (`ACCEL_NO_AVX` unset; read once
/// per process). Each path still checks that the CPU has its instructions.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) fn avx_allowed() -> bool {
    static ALLOWED: OnceLock<bool> = OnceLock::new();
    *ALLOWED.get_or_init(|| std::env::var_os("ACCEL_NO_AVX").is_none())
}
