//! Clock calibration where the SM clock cannot be read (no NVML: another vendor's GPU,
//! or NVIDIA without its management library): before a row is timed, a fixed dispatch
//! (`shaders/calibrate.wgsl`, [`kernels::calibrate`]) is run and timed with timestamps until its time is within
//! [`SETTLED_WITHIN`] of the best seen, i.e. until the clock has stopped ramping up.
//! Only for adapters with trustworthy timestamps (never on CPU-emulated ones).

use super::buffers;
use super::kernels::{self, Value};
use super::timer::GpuTimer;
use super::GpuContext;
use anyhow::Result;
use std::sync::OnceLock;
use std::time::Instant;

/// A row may start when the latest calibration dispatch is within 3% of the best.
pub const SETTLED_WITHIN: f64 = 1.03;
/// Dispatches at least, and wall time at most, of one calibration.
const MIN_RUNS: usize = 5;
const MAX_MS: f64 = 2000.0;
/// Invocations and multiply-adds per invocation: about 0.1-0.3 ms on an H100 at boost.
const INVOCATIONS: u32 = 256 * 1024;
const ITERS: u32 = 4096;

struct Kernel {
    pipeline: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
    timer: GpuTimer,
}

static KERNEL: OnceLock<Option<Kernel>> = OnceLock::new();

fn kernel(ctx: &'static GpuContext) -> Result<Option<&'static Kernel>> {
    if let Some(k) = KERNEL.get() {
        return Ok(k.as_ref());
    }
    let timer = GpuTimer::new(ctx, 1);
    if !timer.available() {
        return Ok(KERNEL.get_or_init(|| None).as_ref());
    }
    let kernel = kernels::calibrate();
    let src = kernel.wgsl(&[("ITERS", Value::U32(ITERS))])?;
    let module = ctx
        .device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("calibrate"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
    let layout = buffers::compute_layout(ctx, "calibrate", kernel.bindings[0]);
    let pl = ctx
        .device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("calibrate"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
    let pipeline = ctx
        .device
        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("calibrate"),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
    let init: Vec<f32> = (0..INVOCATIONS).map(|i| (i % 97) as f32 * 0.01).collect();
    let data = buffers::storage_init(
        ctx,
        "calibrate data",
        bytemuck::cast_slice(&init),
        wgpu::BufferUsages::empty(),
    )?;
    let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("calibrate"),
        layout: &layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: data.as_entire_binding(),
        }],
    });
    Ok(KERNEL
        .get_or_init(|| {
            Some(Kernel {
                pipeline,
                bind_group,
                timer,
            })
        })
        .as_ref())
}

/// What one calibration did.
#[derive(Clone, Copy, Debug, Default)]
pub struct Calibration {
    /// Dispatches run.
    pub runs: usize,
    /// The best and the last dispatch time (ms).
    pub best_ms: f64,
    pub last_ms: f64,
    /// Whether the last run came within [`SETTLED_WITHIN`] of the best before the
    /// time limit.
    pub settled: bool,
}

/// Runs the calibration dispatch until it is settled (see the module doc). `None`
/// where the adapter has no trustworthy timestamps.
pub fn settle(ctx: &'static GpuContext) -> Result<Option<Calibration>> {
    if ctx.is_cpu_emulated() {
        return Ok(None);
    }
    let Some(k) = kernel(ctx)? else {
        return Ok(None);
    };
    let t0 = Instant::now();
    let mut c = Calibration {
        best_ms: f64::INFINITY,
        ..Default::default()
    };
    while t0.elapsed().as_secs_f64() * 1e3 < MAX_MS {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("calibrate"),
                timestamp_writes: k.timer.compute_writes(0),
            });
            pass.set_pipeline(&k.pipeline);
            pass.set_bind_group(0, &k.bind_group, &[]);
            pass.dispatch_workgroups(INVOCATIONS / 256, 1, 1);
        }
        k.timer.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        ctx.wait()?;
        let Some((per, _)) = k.timer.read_ms(ctx, 1)? else {
            return Ok(None);
        };
        c.runs += 1;
        c.last_ms = per[0];
        c.best_ms = c.best_ms.min(c.last_ms);
        if c.runs >= MIN_RUNS && c.last_ms <= c.best_ms * SETTLED_WITHIN {
            c.settled = true;
            break;
        }
    }
    Ok(Some(c))
}
