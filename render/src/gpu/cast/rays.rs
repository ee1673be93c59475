//! The ray-buffer path of `gpu-cast:<structure>` (`shaders/cast_rays.wgsl`): the same
//! structure kernel's `trace`, fed from a [`RayBuffer`] instead of the camera, for the
//! closest-hit and the any-hit query (one pipeline each, `ANY_HIT` written in).
//!
//! A buffer larger than one storage binding (`max_storage_buffer_binding_size`, or
//! `max_buffer_size` if smaller; 32 bytes per ray) is split into chunks, each with its
//! own ray and result buffers and bind group, dispatched one after the other in one
//! compute pass (so one timestamp pair covers the whole trace). A chunk needing more
//! workgroups than one dimension allows is dispatched in 2D.

use super::{slab_pad, CastParams, GpuCastRenderer};
use crate::gpu::{buffers, kernels, timing::time_frames};
use crate::hitbuffer::HitBuffer;
use crate::rays::{Occlusion, RayBuffer, RayEntry, Traced};
use crate::renderer::Timings;
use accel::intersect::Query;
use anyhow::{bail, Result};

/// Rays per workgroup (1D).
const WG_RAYS: u32 = 64;

/// What the ray path keeps between calls: its layout, pipelines (built on first use),
/// and the chunks of the buffer uploaded last.
#[derive(Default)]
pub(super) struct RayState {
    layout: Option<wgpu::BindGroupLayout>,
    pipelines: [Option<wgpu::ComputePipeline>; 2],
    chunks: Vec<Chunk>,
}

struct Chunk {
    n: u32,
    out_bytes: u64,
    out: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

fn slot(q: Query) -> usize {
    match q {
        Query::Closest => 0,
        Query::Any => 1,
    }
}

/// The full WGSL of the ray-buffer kernel: [`super::kernel_wgsl`] with
/// `cast_rays.wgsl` appended and `ANY_HIT` written in.
pub fn kernel_wgsl_rays(
    kind: accel::StructureKind,
    stack_size: u32,
    isect: accel::intersect::Isect,
    query: Query,
) -> Result<String> {
    use crate::gpu::kernels::Value;
    let mut params = vec![
        (
            "WATERTIGHT",
            Value::U32((isect == accel::intersect::Isect::Watertight) as u32),
        ),
        ("COUNT_VISITS", Value::U32(0)),
        ("PIXEL_ORDER", Value::U32(0)),
        ("ANY_HIT", Value::U32((query == Query::Any) as u32)),
    ];
    if kind != accel::StructureKind::Brute {
        params.push(("STACK_SIZE", Value::U32(stack_size.max(1))));
    }
    kernels::cast_rays(kind)?.wgsl(&params)
}

impl GpuCastRenderer {
    /// Rays per dispatch: what one storage binding holds (or the test override of
    /// `CastOptions::max_rays_per_dispatch`), a multiple of the workgroup size.
    pub fn rays_per_dispatch(&self) -> u32 {
        let lim = &self.ctx.limits;
        let bytes = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        let by_limit = (bytes / std::mem::size_of::<RayEntry>() as u64).min(u32::MAX as u64) as u32;
        let n = self
            .opts
            .max_rays_per_dispatch
            .map_or(by_limit, |m| m.min(by_limit));
        (n / WG_RAYS * WG_RAYS).max(WG_RAYS)
    }

    fn ray_pipeline(&mut self, query: Query) -> Result<()> {
        if self.rays.pipelines[slot(query)].is_some() {
            return Ok(());
        }
        let ctx = self.ctx;
        let device = &ctx.device;
        let kinds = kernels::cast_rays(self.kind)?.bindings[0];
        let layout = self
            .rays
            .layout
            .get_or_insert_with(|| buffers::compute_layout(ctx, "gpu-cast rays", kinds))
            .clone();
        let src = kernel_wgsl_rays(self.kind, self.stack_size, self.opts.isect, query)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&format!("gpu-cast:{} rays", self.kind.name())),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gpu-cast rays"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let constants = [("WG_RAYS", WG_RAYS as f64)];
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&format!(
                "gpu-cast:{} rays {}",
                self.kind.name(),
                query.name()
            )),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main_rays"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!(
                "gpu-cast:{} ({} rays): pipeline creation failed on {}: {e}",
                self.kind.name(),
                query.name(),
                ctx.info.name
            );
        }
        self.rays.pipelines[slot(query)] = Some(pipeline);
        Ok(())
    }

    /// Uploads `rays` in chunks with result buffers for `query`, and the uniform.
    fn upload_rays(&mut self, rays: &RayBuffer, query: Query) -> Result<()> {
        self.ray_pipeline(query)?;
        let p = CastParams {
            rg: bytemuck::Zeroable::zeroed(),
            slab_pad: slab_pad(),
            inf: f32::INFINITY,
            n_tris: self.n_tris,
            n_nodes: self.n_nodes,
        };
        self.ctx
            .queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        let per = self.rays_per_dispatch() as usize;
        let max_groups = self.ctx.limits.max_compute_workgroups_per_dimension as u64;
        if (per as u64).div_ceil(WG_RAYS as u64) > max_groups * max_groups {
            bail!("gpu-cast: {per} rays per dispatch need more than {max_groups}^2 workgroups");
        }
        let layout = self
            .rays
            .layout
            .as_ref()
            .expect("ray_pipeline makes the layout");
        let mut chunks = Vec::new();
        for (k, part) in rays.rays.chunks(per).enumerate() {
            let n = part.len() as u32;
            let ray_buf = buffers::storage_init(
                self.ctx,
                &format!("gpu-cast rays {k}"),
                bytemuck::cast_slice(part),
                wgpu::BufferUsages::empty(),
            )?;
            let out_bytes = match query {
                Query::Closest => n as u64 * 16,
                Query::Any => (n as u64).div_ceil(4) * 16,
            };
            let out = buffers::storage(
                self.ctx,
                &format!("gpu-cast ray hits {k}"),
                out_bytes,
                wgpu::BufferUsages::COPY_SRC,
            )?;
            let bufs = [
                &self.params,
                &self.tris,
                &self.nodes,
                &self.prims,
                &out,
                &self.counters,
                &ray_buf,
            ];
            let bind_group = buffers::bind_group(self.ctx, "gpu-cast rays", layout, &bufs);
            chunks.push(Chunk {
                n,
                out_bytes,
                out,
                bind_group,
            });
        }
        self.rays.chunks = chunks;
        Ok(())
    }

    /// One trace's commands: clear the counter, one pass with a dispatch per chunk.
    fn encode_rays(&self, query: Query, timed: bool) -> wgpu::CommandBuffer {
        let pipeline = self.rays.pipelines[slot(query)]
            .as_ref()
            .expect("upload_rays builds the pipeline");
        self.encode_pass("gpu-cast rays", timed, |pass| {
            pass.set_pipeline(pipeline);
            let max = self.ctx.limits.max_compute_workgroups_per_dimension;
            for c in &self.rays.chunks {
                let groups = c.n.div_ceil(WG_RAYS);
                let gx = groups.min(max);
                pass.set_bind_group(0, &c.bind_group, &[]);
                pass.dispatch_workgroups(gx, groups.div_ceil(gx), 1);
            }
        })
    }

    /// Dispatches per chunk of the last upload (what the tests of the split read).
    pub fn ray_dispatches(&self) -> usize {
        self.rays.chunks.len()
    }

    /// Traces `rays` and reads the results back; a ray that stopped early (an overflowed
    /// stack, a loop cut short by the adapter: `gpu::status`) makes it an error.
    pub fn trace_rays(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        self.upload_rays(rays, query)?;
        self.ctx.queue.submit([self.encode_rays(query, false)]);
        let mut out = match query {
            Query::Closest => Traced::Closest(HitBuffer::new(rays.len() as u32, 1)),
            Query::Any => Traced::Any(Occlusion::new(rays.len())),
        };
        let mut base = 0usize;
        for c in &self.rays.chunks {
            let bytes = buffers::read_back(self.ctx, &c.out, c.out_bytes)?;
            let words: &[u32] = bytemuck::cast_slice(&bytes);
            match &mut out {
                Traced::Closest(hb) => {
                    for (j, h) in words.chunks_exact(4).take(c.n as usize).enumerate() {
                        if h[0] != HitBuffer::NONE {
                            let i = base + j;
                            hb.prim[i] = h[0];
                            hb.t[i] = f32::from_bits(h[1]);
                            hb.u[i] = f32::from_bits(h[2]);
                            hb.v[i] = f32::from_bits(h[3]);
                        }
                    }
                }
                Traced::Any(o) => {
                    for (j, &w) in words.iter().take(c.n as usize).enumerate() {
                        o.set(base + j, w == 1);
                    }
                }
            }
            base += c.n as usize;
        }
        self.read_counters()?;
        if let Some(e) = self.stop_error() {
            return Err(e.into());
        }
        Ok(out)
    }

    /// Times the trace of `rays` (uploaded once, outside the timing) with
    /// [`time_frames`]: timestamps around the pass, nothing read back but them and, at
    /// the end, the overflow counter.
    pub fn time_trace_rays(
        &mut self,
        rays: &RayBuffer,
        query: Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        self.upload_rays(rays, query)?;
        let ft = time_frames(self.ctx, &self.timer, 1, warmup, reps, |t| {
            Ok(self.encode_rays(query, t))
        })?;
        self.read_counters()?;
        if let Some(e) = self.stop_error() {
            return Err(e.into());
        }
        Ok(ft.timings)
    }
}
