//! GPU timing with timestamp queries (pairs of begin/end writes around passes), or the
//! wall clock around submit and wait where the adapter has none.

use super::GpuContext;
use anyhow::Result;

pub struct GpuTimer {
    set: Option<wgpu::QuerySet>,
    resolve: Option<wgpu::Buffer>,
    pairs: u32,
    period_ns: f64,
}

impl GpuTimer {
    /// A timer for up to `pairs` timed passes per frame (`None` inside when the adapter
    /// has no timestamp queries).
    /// On CPU-emulated adapters (lavapipe) the timestamps are not used: there they were
    /// seen to bracket only the recording of a compute pass (0.02 ms for a pass whose
    /// submit-to-finish wall time was 130 ms), so the wall clock is the honest measure.
    pub fn new(ctx: &GpuContext, pairs: u32) -> GpuTimer {
        if !ctx.has_timestamps() || ctx.is_cpu_emulated() {
            return GpuTimer {
                set: None,
                resolve: None,
                pairs,
                period_ns: 0.0,
            };
        }
        let set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2 * pairs,
        });
        let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamp resolve"),
            size: 16 * pairs as u64,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        GpuTimer {
            set: Some(set),
            resolve: Some(resolve),
            pairs,
            period_ns: ctx.queue.get_timestamp_period() as f64,
        }
    }

    pub fn available(&self) -> bool {
        self.set.is_some()
    }

    /// Timestamp writes for compute pass `i` (begin and end of the pass).
    pub fn compute_writes(&self, i: u32) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        assert!(i < self.pairs);
        self.set.as_ref().map(|s| wgpu::ComputePassTimestampWrites {
            query_set: s,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// Timestamp writes for render pass `i`.
    pub fn render_writes(&self, i: u32) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        assert!(i < self.pairs);
        self.set.as_ref().map(|s| wgpu::RenderPassTimestampWrites {
            query_set: s,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// Records the resolve of all queries into the encoder (call after the passes).
    pub fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        if let (Some(s), Some(b)) = (&self.set, &self.resolve) {
            enc.resolve_query_set(s, 0..2 * self.pairs, b, 0);
        }
    }

    /// Reads the resolved timestamps: milliseconds of each of the first `used` passes,
    /// and the span from the first pass's start to the last one's end.
    pub fn read_ms(&self, ctx: &GpuContext, used: u32) -> Result<Option<(Vec<f64>, f64)>> {
        let Some(b) = &self.resolve else {
            return Ok(None);
        };
        let bytes = super::buffers::read_back(ctx, b, 16 * self.pairs as u64)?;
        let ts: &[u64] = bytemuck::cast_slice(&bytes);
        let ms = |a: u64, b: u64| b.saturating_sub(a) as f64 * self.period_ns * 1e-6;
        let per: Vec<f64> = (0..used as usize)
            .map(|i| ms(ts[2 * i], ts[2 * i + 1]))
            .collect();
        let span = if used > 0 {
            ms(ts[0], ts[2 * used as usize - 1])
        } else {
            0.0
        };
        Ok(Some((per, span)))
    }
}

/// What [`time_frames`] measured: the timings, and per timed frame the milliseconds of
/// each timestamped pass (empty when the timer has no timestamps).
pub struct FrameTimes {
    pub timings: crate::methods::Timings,
    pub per_pass_ms: Vec<Vec<f64>>,
}

/// The least time the warm-up of [`time_frames`] keeps a real GPU busy. GPU clocks
/// follow the load: the H100 of the device machine idled at 345 MHz (P0, 1980 MHz
/// maximum), and short rows timed right after CPU-side work measured 2-5x slower than
/// the same kernels in a run that kept the GPU busy (NOTES.md, v3).
pub const WARMUP_MIN_MS: f64 = 250.0;

/// The timing loop every GPU renderer shares: `warmup` untimed frames (and at least
/// [`WARMUP_MIN_MS`] of them back to back on a real GPU), then `reps`
/// timed ones, each submitted and waited for. Wall time is taken around submit and
/// wait; where the timer has timestamps, a frame's render time is the span from the
/// first of its `passes` passes to the end of the last, else its wall time.
/// `encode(timed)` records one frame's commands.
pub fn time_frames(
    ctx: &GpuContext,
    timer: &GpuTimer,
    passes: u32,
    warmup: usize,
    reps: usize,
    mut encode: impl FnMut(bool) -> Result<wgpu::CommandBuffer>,
) -> Result<FrameTimes> {
    use crate::methods::{Clock, Timings};
    // Untimed warm-up: `warmup` frames, and on a real GPU also at least
    // WARMUP_MIN_MS of frames submitted back to back (batches of 8 between waits).
    let floor_ms = if warmup > 0 && !ctx.is_cpu_emulated() {
        WARMUP_MIN_MS
    } else {
        0.0
    };
    let t0 = std::time::Instant::now();
    let mut done = 0;
    while done < warmup || t0.elapsed().as_secs_f64() * 1e3 < floor_ms {
        for _ in 0..8 {
            ctx.queue.submit([encode(false)?]);
            done += 1;
            if done >= warmup && t0.elapsed().as_secs_f64() * 1e3 >= floor_ms {
                break;
            }
        }
        ctx.wait()?;
    }
    let mut render_ms = Vec::with_capacity(reps);
    let mut wall_ms = Vec::with_capacity(reps);
    let mut per_pass_ms = Vec::new();
    for _ in 0..reps {
        let cmd = encode(true)?;
        let t0 = std::time::Instant::now();
        ctx.queue.submit([cmd]);
        ctx.wait()?;
        let wall = t0.elapsed().as_secs_f64() * 1e3;
        wall_ms.push(wall);
        match timer.read_ms(ctx, passes)? {
            Some((per, span)) => {
                render_ms.push(span);
                per_pass_ms.push(per);
            }
            None => render_ms.push(wall),
        }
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
        },
        per_pass_ms,
    })
}
