//! The allocator of the `bench` program and of the timing examples (which include this
//! file), so the examples time what `bench` does.
//!
//! mimalloc, not the system allocator: the builders allocate and free large buffers
//! level by level, and glibc's malloc hands those back to the kernel and faults them in
//! again (a 10^7-triangle kd-tree build: 812k page faults with glibc, 52k with mimalloc;
//! NOTES.md v38). It serves Rust's allocations only: Embree, in C++, keeps its own.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay` (its index in `mimalloc.h`'s `mi_option_e`, the
/// same in v2 and v3; the Rust binding names no constant for it).
const PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Tells mimalloc never to return freed memory to the kernel. By default (mimalloc 3.3)
/// it purges memory a second after it is freed, and a build that frees a level's buffers and
/// allocates the next level's faults the same pages in again, zeroed by the kernel
/// (huge pages, 2 MiB a fault): 10^6-triangle kd-tree on one thread, 35-45k faults and
/// 240-450 ms of system time, against none and 110-150 ms (NOTES.md v39). The cost is
/// that the process keeps its peak memory until it exits, which a benchmark run does
/// anyway.
///
/// # Safety
/// Call it first in `main`, before any other thread starts: mimalloc reads its options
/// unsynchronised (when it frees, here), so setting one beside other threads races.
pub unsafe fn keep_freed_memory() {
    // SAFETY: sets one integer option, with no other thread (the caller's promise)
    unsafe { libmimalloc_sys::mi_option_set(PURGE_DELAY, -1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The index is the purge delay's: its default in mimalloc 3.3 (1,000 ms). Only
    /// read: setting it beside the other tests' threads would race (`keep_freed_memory`).
    #[test]
    fn purge_delay_is_the_option() {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
            eprintln!("MIMALLOC_PURGE_DELAY is set: its default cannot be checked");
            return;
        }
        // SAFETY: reads an integer option
        let delay = unsafe { libmimalloc_sys::mi_option_get(PURGE_DELAY) };
        assert_eq!(
            delay, 1000,
            "option {PURGE_DELAY} is not mimalloc's purge delay"
        );
    }
}
