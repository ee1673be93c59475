//! Timestamp queries: pairs of begin/end writes around the passes of a frame, resolved
//! and read back in milliseconds (`None` where the adapter has none, or where they are
//! not trusted). Its own file so that the timing loop (`timing`) and the clock
//! calibration (`calibrate`) both use it without importing each other.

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
