//! GPU timing with timestamp queries (pairs of begin/end writes around passes), or the
//! wall clock around submit and wait where the adapter has none.

use super::GpuContext;
use anyhow::Result;

pub use super::timer::GpuTimer;

/// What [`time_frames`] measured: the timings, and per timed frame the milliseconds of
/// each timestamped pass (empty when the timer has no timestamps).
pub struct FrameTimes {
    pub timings: crate::renderer::Timings,
    pub per_pass_ms: Vec<Vec<f64>>,
}

/// The least time the warm-up of [`time_frames`] keeps a real GPU busy. GPU clocks
/// follow the load: the H100 and H200 of the device machine idled at 345 MHz (1980 MHz
/// maximum), and short rows timed right after CPU-side work measured 2-5x slower than
/// the same kernels in a run that kept the GPU busy (NOTES.md, v3 and v5). The warm-up
/// alone did not prevent it; the clock check of [`time_frames`] does.
pub const WARMUP_MIN_MS: f64 = 100.0;

/// After a discarded sample the GPU is kept busy this long before the next try, doubled
/// after each discard of the row up to [`REWARM_MAX_MS`].
pub const REWARM_START_MS: f64 = 50.0;
pub const REWARM_MAX_MS: f64 = 1600.0;

/// Submits untimed frames back to back (batches of 8 between waits) until at least
/// `min_frames` ran and `min_ms` passed.
fn keep_busy(
    ctx: &GpuContext,
    min_frames: usize,
    min_ms: f64,
    encode: &mut impl FnMut(bool) -> Result<wgpu::CommandBuffer>,
) -> Result<()> {
    let t0 = std::time::Instant::now();
    let mut done = 0;
    while done < min_frames || t0.elapsed().as_secs_f64() * 1e3 < min_ms {
        for _ in 0..8 {
            ctx.queue.submit([encode(false)?]);
            done += 1;
            if done >= min_frames && t0.elapsed().as_secs_f64() * 1e3 >= min_ms {
                break;
            }
        }
        ctx.wait()?;
    }
    Ok(())
}

/// The timing loop every GPU renderer shares.
///
/// 1. Clock check set-up: on an NVIDIA card whose SM clock NVML reads
///    ([`super::clock::reader`]), every sample is checked; elsewhere, on an adapter with
///    trustworthy timestamps, a fixed calibration dispatch runs first until it is settled
///    ([`super::calibrate::settle`]); on CPU-emulated adapters the clock is not read.
/// 2. Warm-up: `warmup` untimed frames, and on a real GPU at least [`WARMUP_MIN_MS`] of
///    frames back to back.
/// 3. `reps` timed frames, each submitted and waited for. Wall time is taken around
///    submit and wait; where the timer has timestamps, a frame's render time is the span
///    from the first of its `passes` passes to the end of the last, else its wall time.
///    The SM clock is read before the submit and after the wait; a sample whose lower
///    reading is under [`super::clock::LOW_CLOCK_FRACTION`] of the maximum is discarded
///    (as nvbench does), the GPU is kept busy for a growing time, and the sample is taken
///    again, up to `4 * reps + 4` discards per call; samples kept past that limit are
///    counted in the `clock_check` note.
///
/// `encode(timed)` records one frame's commands.
pub fn time_frames(
    ctx: &GpuContext,
    timer: &GpuTimer,
    passes: u32,
    warmup: usize,
    reps: usize,
    mut encode: impl FnMut(bool) -> Result<wgpu::CommandBuffer>,
) -> Result<FrameTimes> {
    use crate::renderer::{Clock, Timings};
    let real_gpu = !ctx.is_cpu_emulated();
    let reader = if real_gpu {
        super::clock::reader(&ctx.info.name)
    } else {
        None
    };
    let mut clock_check = if !real_gpu {
        "clock not read (CPU-emulated adapter)".to_string()
    } else if let Some(r) = reader {
        format!("nvml (max SM clock {} MHz)", r.max_sm_mhz)
    } else {
        "clock not read (no NVML)".to_string()
    };
    if reader.is_none() && real_gpu && timer.available() {
        // The calibration kernel is cached for the shared context only.
        if let Ok(shared) = GpuContext::shared() {
            if std::ptr::eq(shared, ctx) {
                if let Some(c) = super::calibrate::settle(shared)? {
                    clock_check = format!(
                        "calibrated: {} dispatches, last {:.3} ms, best {:.3} ms{}",
                        c.runs,
                        c.last_ms,
                        c.best_ms,
                        if c.settled { "" } else { " (not settled)" }
                    );
                }
            }
        }
    }
    let floor_ms = if warmup > 0 && real_gpu {
        WARMUP_MIN_MS
    } else {
        0.0
    };
    keep_busy(ctx, warmup, floor_ms, &mut encode)?;
    let mut render_ms = Vec::with_capacity(reps);
    let mut wall_ms = Vec::with_capacity(reps);
    let mut per_pass_ms = Vec::new();
    let mut clocks: Vec<f64> = Vec::new();
    let mut discarded = 0usize;
    let mut kept_low = 0usize;
    let max_discards = 4 * reps + 4;
    let mut rewarm_ms = REWARM_START_MS;
    while render_ms.len() < reps {
        let cmd = encode(true)?;
        let before = reader.and_then(|r| r.sm_mhz());
        let t0 = std::time::Instant::now();
        ctx.queue.submit([cmd]);
        ctx.wait()?;
        let wall = t0.elapsed().as_secs_f64() * 1e3;
        let after = reader.and_then(|r| r.sm_mhz());
        let mhz = match (before, after) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let times = timer.read_ms(ctx, passes)?;
        if let (Some(r), Some(m)) = (reader, mhz) {
            if r.is_low(m) {
                if discarded < max_discards {
                    discarded += 1;
                    keep_busy(ctx, 1, rewarm_ms, &mut encode)?;
                    rewarm_ms = (rewarm_ms * 2.0).min(REWARM_MAX_MS);
                    continue;
                }
                kept_low += 1;
            }
        }
        if let Some(m) = mhz {
            clocks.push(m as f64);
        }
        wall_ms.push(wall);
        match times {
            Some((per, span)) => {
                render_ms.push(span);
                per_pass_ms.push(per);
            }
            None => render_ms.push(wall),
        }
    }
    if kept_low > 0 {
        clock_check.push_str(&format!(
            "; {kept_low} samples kept with the clock under {:.0}% after {discarded} discards",
            super::clock::LOW_CLOCK_FRACTION * 100.0
        ));
    }
    let clock = if timer.available() {
        Clock::GpuTimestamp
    } else {
        Clock::WallSubmitWait
    };
    Ok(FrameTimes {
        timings: Timings {
            clock,
            render_ms,
            wall_ms,
            gpu_clock_mhz: median(&clocks),
            discarded_samples: discarded,
            clock_check,
        },
        per_pass_ms,
    })
}

/// The median of `v` (`None` when empty).
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}
