//! Every way a GPU kernel can stop before its work is done, the status slot where the
//! kernel counts it, and the error the renderer makes of a non-zero count. A renderer
//! never returns the image of a frame in which one of these happened.
//!
//! | stop | kernels | counted in | becomes |
//! |---|---|---|---|
//! | [`Stop::StackOverflow`] | `gpu-cast:*` traversals (fixed per-thread stack) | [`CAST_STACK_OVERFLOW`], pixel [`OVERFLOW_ID`] | [`KernelStopped`] error (the stack is sized from the tree depth: only a forced small stack overflows) |
//! | [`Stop::LoopCut`] | `gpu-cast:*` (every loop), `gpu-raster-triangle` (row and span loops), `gpu-raster-tiled` (bin, coarse, fine walks) | [`CAST_LOOP_CUT`] (pixel [`CUT_ID`]), [`TRIANGLE_LOOP_CUT`], [`TILED_LOOP_CUT`] | [`KernelStopped`] error naming the adapter's loop limit and a fix |
//! | [`Stop::QueueOverflow`] | `gpu-raster-tiled` (screen-triangle, bin and tile lists) | exact totals in its status buffer against the capacities | the frame runs again with larger buffers; [`KernelStopped`] after 8 re-runs |
//!
//! **Loop cuts.** llvmpipe (lavapipe) keeps one counter per shader invocation (per SIMD
//! batch of invocations, in fact) for all its loops together, and ends whatever loop is
//! running once that counter has counted 65535 iterations; a real GPU has no such limit.
//! A kernel proves each data-dependent loop ran to its end by testing, after the loop,
//! the loop's own condition: if it still holds, the loop was ended from outside.
//!
//! Loops that are not checked are bounded by constants and run before any unbounded
//! loop of their invocation, so the counter cannot reach its limit in them: the clipper
//! (`raster_setup.wgsl`: 6 planes of at most 9 vertices), the fan of a clipped polygon
//! (`tiled_setup.wgsl`, at most 7 pieces), the scans (`tiled_scan.wgsl`, constant
//! trip counts) and the bin search (`tiled_coarse.wgsl` `bin_of_batch`, at most 32
//! steps). `hw_raster.wgsl`, `raster_resolve.wgsl` and `raster_resolve_pass.wgsl` have
//! no loops.
//!
//! The slot numbers and marker ids below are written into the WGSL at pipeline creation
//! ([`inject`]), so Rust and WGSL cannot disagree.

use super::shader::set_u32_const;
use anyhow::Result;
use std::fmt;

/// A way a kernel invocation can stop before its work is done.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// A traversal needed more entries than its fixed stack has.
    StackOverflow,
    /// The adapter ended a loop before the loop's own condition did.
    LoopCut,
    /// A list was longer than its buffer (writes past the capacity are dropped).
    QueueOverflow,
}

/// One status slot: the `const NAME: u32` of the WGSL that names it, and its index in the
/// kernel's status (counter) buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    pub wgsl: &'static str,
    pub index: u32,
}

/// `gpu-cast` `counters`: pixels whose traversal overflowed its stack.
pub const CAST_STACK_OVERFLOW: Slot = Slot {
    wgsl: "SLOT_STACK_OVERFLOW",
    index: 0,
};
/// `gpu-cast` `counters`: pixels whose loops the adapter cut short.
pub const CAST_LOOP_CUT: Slot = Slot {
    wgsl: "SLOT_LOOP_CUT",
    index: 1,
};
/// Slots of the `gpu-cast` kernels' `counters` buffer.
pub const CAST_SLOTS: [Slot; 2] = [CAST_STACK_OVERFLOW, CAST_LOOP_CUT];
/// `gpu-raster-triangle` `raster_counters`: triangles whose loops were cut short (slot 0
/// is the resolve's fallback count, 2 and 3 culling and clipping counts).
pub const TRIANGLE_LOOP_CUT: Slot = Slot {
    wgsl: "SLOT_LOOP_CUT",
    index: 1,
};
/// `gpu-raster-tiled` `status`: invocations whose loops were cut short (the other slots
/// of that buffer are totals and statistics, `raster::tiled`).
pub const TILED_LOOP_CUT: Slot = Slot {
    wgsl: "ST_CUT",
    index: 9,
};

/// The prim id of a `gpu-cast` pixel whose traversal overflowed its stack.
pub const OVERFLOW_ID: u32 = 0xffff_fffe;
/// The prim id of a `gpu-cast` pixel whose loops the adapter cut short.
pub const CUT_ID: u32 = 0xffff_fffd;
/// The marker ids of the `gpu-cast` kernels, as (WGSL constant, value).
pub const CAST_IDS: [(&str, u32); 2] = [("OVERFLOW_ID", OVERFLOW_ID), ("CUT_ID", CUT_ID)];

/// llvmpipe's limit on loop iterations per shader invocation (all loops together).
pub const LLVMPIPE_LOOP_LIMIT: u32 = 65535;

/// The per-invocation loop limit of the adapter named `adapter`, where one is known.
pub fn loop_limit(adapter: &str) -> Option<u32> {
    adapter
        .to_lowercase()
        .contains("llvmpipe")
        .then_some(LLVMPIPE_LOOP_LIMIT)
}

/// Writes the slot indices into their `const` declarations of `src`.
pub fn inject(src: &str, slots: &[Slot]) -> Result<String> {
    let mut s = src.to_string();
    for slot in slots {
        s = set_u32_const(&s, slot.wgsl, slot.index)?;
    }
    Ok(s)
}

/// The `gpu-cast` kernels' slots and marker ids written into `src`.
pub fn inject_cast(src: &str) -> Result<String> {
    let mut s = inject(src, &CAST_SLOTS)?;
    for (name, id) in CAST_IDS {
        s = set_u32_const(&s, name, id)?;
    }
    Ok(s)
}

/// The error of a frame in which `count` invocations of a kernel stopped early. Its
/// text names the method, the adapter, the reason and a fix; the report shows the row
/// as "not run: <text>" ([`not_run_reason`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KernelStopped {
    /// The method name (`gpu-cast:brute`, `gpu-raster-tiled`, ...).
    pub method: String,
    /// The adapter's name.
    pub adapter: String,
    pub stop: Stop,
    /// How many invocations stopped, and what one is ("pixels", "triangles", ...).
    pub count: u32,
    pub unit: &'static str,
    /// What in this method needed more than the adapter or the buffers allow.
    pub what: String,
    /// How to get a complete frame.
    pub fix: String,
}

impl KernelStopped {
    /// The adapter's limit in words: "the adapter's per-invocation loop limit (65535 on
    /// llvmpipe)", or without a figure where none is known.
    fn loop_limit_words(&self) -> String {
        match loop_limit(&self.adapter) {
            Some(n) => format!(
                "the adapter ends a shader invocation's loops after {n} iterations in all (llvmpipe's per-invocation loop limit; a real GPU has none)"
            ),
            None => "the adapter ended loops of a shader invocation before their conditions did (a per-invocation loop limit)".into(),
        }
    }
}

impl fmt::Display for KernelStopped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (m, n, u, a) = (&self.method, self.count, self.unit, &self.adapter);
        match self.stop {
            Stop::StackOverflow => write!(f, "{m}: {n} {u} overflowed {} on {a}", self.what)?,
            Stop::LoopCut => write!(
                f,
                "{m}: {n} {u} had their loops cut short on {a}: {}, and {}",
                self.loop_limit_words(),
                self.what
            )?,
            Stop::QueueOverflow => write!(f, "{m}: {n} {u} overflowed {} on {a}", self.what)?,
        }
        if !self.fix.is_empty() {
            write!(f, "; {}", self.fix)?;
        }
        Ok(())
    }
}

impl std::error::Error for KernelStopped {}

/// The reason to show for a row that did not run because a kernel stopped early
/// ([`KernelStopped`] anywhere in `e`'s chain), `None` for any other error.
pub fn not_run_reason(e: &anyhow::Error) -> Option<String> {
    e.chain()
        .find_map(|c| c.downcast_ref::<KernelStopped>())
        .map(|k| k.to_string())
}

/// A row's status for an error: "not run: <reason>" for a kernel stop, else
/// "failed: <error>".
pub fn status_of(e: &anyhow::Error) -> String {
    match not_run_reason(e) {
        Some(r) => format!("not run: {r}"),
        None => format!("failed: {e:#}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_injected_and_errors_are_recognised() {
        let src = "const SLOT_STACK_OVERFLOW: u32 = 7u;\nconst SLOT_LOOP_CUT: u32 = 7u;\nconst OVERFLOW_ID: u32 = 0u;\nconst CUT_ID: u32 = 0u;\n";
        let s = inject_cast(src).unwrap();
        assert!(s.contains("SLOT_STACK_OVERFLOW: u32 = 0u;"), "{s}");
        assert!(s.contains("SLOT_LOOP_CUT: u32 = 1u;"), "{s}");
        assert!(s.contains(&format!("CUT_ID: u32 = {CUT_ID}u;")), "{s}");
        assert!(inject("no slots here", &CAST_SLOTS).is_err());
        // distinct slots within a buffer, distinct markers outside the triangle ids
        assert_ne!(CAST_STACK_OVERFLOW.index, CAST_LOOP_CUT.index);
        assert_ne!(OVERFLOW_ID, CUT_ID);

        let k = KernelStopped {
            method: "gpu-cast:brute".into(),
            adapter: "llvmpipe (LLVM 15.0.6, 256 bits)".into(),
            stop: Stop::LoopCut,
            count: 12,
            unit: "pixels",
            what: "brute force tests 70000 triangles per pixel in one loop".into(),
            fix: "use a structure".into(),
        };
        let text = k.to_string();
        for part in [
            "gpu-cast:brute",
            "llvmpipe",
            "65535",
            "cut short",
            "12 pixels",
            "use a structure",
        ] {
            assert!(text.contains(part), "{part} missing in {text}");
        }
        let e = anyhow::Error::new(k).context("rendering dragon");
        assert_eq!(not_run_reason(&e).as_deref(), Some(text.as_str()));
        assert_eq!(status_of(&e), format!("not run: {text}"));
        let other = anyhow::anyhow!("boom");
        assert_eq!(not_run_reason(&other), None);
        assert_eq!(status_of(&other), "failed: boom");
        assert_eq!(loop_limit("NVIDIA H100 80GB HBM3"), None);
    }
}
