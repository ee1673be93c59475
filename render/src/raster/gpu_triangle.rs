//! `gpu-raster-triangle`: the seed's FreePipe-style GPU rasterizer, one invocation per
//! triangle through the whole pipeline (`shaders/raster_triangle.wgsl`), made exact with
//! atomics on a per-pixel key that orders fragments by (nearer `1/w`, then lower id):
//!
//! - [`KeyMode::Atomic64`] where the adapter has `SHADER_INT64` and
//!   `SHADER_INT64_ATOMIC_MIN_MAX` (lavapipe and the H100 do): one pass, one 64-bit
//!   `atomicMax` per covered sample on `bits(1/w) << 32 | !id` (`raster_key64.wgsl`).
//!   `atomicMax` on that key is the brief's `atomicMin` on (depth, id) with depth
//!   stored as `1/w` (larger is nearer) and the id complemented, so a zero-filled buffer
//!   (`clear_buffer`, no clear kernel) means "empty".
//! - [`KeyMode::TwoPass32`] otherwise: depth first, then the id among fragments of the
//!   winning depth, both with 32-bit `atomicMax` (`raster_key32.wgsl`); the second pass
//!   recomputes each fragment with the same code, so it finds the same depth bits.
//!
//! A per-pixel resolve pass (`raster_resolve_pass.wgsl` over `raster_resolve.wgsl`'s
//! `resolve_hit`) then turns the key into the HitBuffer entry from the pixel's ray
//! against the original triangle (common.wgsl's `primary_ray` and `ray_triangle`).
//! Because the key order is total, every run gives the same bits.
//!
//! Large triangles are this design's weakness: one invocation walks every pixel of its
//! triangle (row spans, four samples per iteration), so a screen-filling triangle is one
//! thread for the whole image, and triangles sharing a warp wait for the slowest lane.
//! Two remedies, neither changing a bit of the result: [`default_bands`] replicates
//! each triangle of a scene of few triangles over up to 64 invocations that share its
//! pixel rows (each still runs the whole per-triangle pipeline), and
//! [`default_workgroup`] sizes workgroups so the GPU gets enough of them.
//! Edge functions and sample positions use explicit `fma` and the per-piece code has one
//! call site, so the compiler's contraction choices cannot differ between the two
//! triangles of a shared edge (watertightness). On llvmpipe, which silently ends a
//! shader invocation's loops after 65535 iterations in all, a triangle that needs more
//! is counted and `render`/`time` return an error (tests render small images there).
//!
//! With a stage plan ([`crate::plan`]) the kernel is compiled with the frustum work the
//! plan needs (`FRUSTUM` in raster_setup.wgsl: no clipper, or no frustum test at all;
//! one pipeline set per variant, built in `set_plan` and cached) and culls back faces
//! where the plan allows it; the kernel counts culled back faces (per workgroup) and
//! clipped triangles.

use super::setup::{Cull, FrustumTest, RasterStages};
use crate::analysis::StagePlan;
use crate::camera::{Camera, RayGen};
use crate::gpu::shader::set_u32_const;
use crate::gpu::shader::{shader_source, COMMON};
use crate::gpu::status::{self, KernelStopped, Stop};
use crate::gpu::{
    buffers,
    timing::{time_frames, GpuTimer},
    GpuContext,
};
use crate::hitbuffer::HitBuffer;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
use accel::Triangles;
use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::time::Instant;

pub const RASTER_SETUP: &str = include_str!("../gpu/shaders/raster_setup.wgsl");
const RESOLVE_PASS: &str = include_str!("../gpu/shaders/raster_resolve_pass.wgsl");
const RASTER_TRIANGLE: &str = include_str!("../gpu/shaders/raster_triangle.wgsl");
const KEY64: &str = include_str!("../gpu/shaders/raster_key64.wgsl");
const KEY32: &str = include_str!("../gpu/shaders/raster_key32.wgsl");

/// The uniform of the rasterizer kernels (`RasterParams` in raster_setup.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RasterParams {
    pub rg: RayGen,
    /// `camera.clip_transform().m`, column-major: applied to `p - rg.origin`.
    pub view_proj: [f32; 16],
    pub n_tris: u32,
    /// 1: cull back faces.
    pub cull_back: u32,
    pub pad: [u32; 2],
}

impl RasterParams {
    pub fn new(cam: &Camera, n_tris: u32, cull: Cull) -> RasterParams {
        RasterParams {
            rg: cam.raygen(),
            view_proj: cam.clip_transform().m.to_cols_array(),
            n_tris,
            cull_back: (cull == Cull::Back) as u32,
            pad: [0; 2],
        }
    }
}

/// How the per-pixel key is updated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyMode {
    /// One pass of 64-bit atomicMax.
    Atomic64,
    /// Two passes of 32-bit atomicMax (depth, then id).
    TwoPass32,
}

impl KeyMode {
    /// The best mode the context supports.
    pub fn for_context(ctx: &GpuContext) -> KeyMode {
        let need = wgpu::Features::SHADER_INT64 | wgpu::Features::SHADER_INT64_ATOMIC_MIN_MAX;
        if ctx.features.contains(need) {
            KeyMode::Atomic64
        } else {
            KeyMode::TwoPass32
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            KeyMode::Atomic64 => "64-bit atomicMax",
            KeyMode::TwoPass32 => "two passes of 32-bit atomicMax",
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuTriangleOptions {
    /// `None`: the best the adapter supports. `Some(TwoPass32)` tests the fallback.
    pub key_mode: Option<KeyMode>,
    /// Invocations per workgroup; `None`: [`default_workgroup`] of the invocation count.
    pub workgroup: Option<u32>,
    /// Invocations per triangle, each taking every `bands`-th pixel row of it; `None`:
    /// [`default_bands`].
    pub bands: Option<u32>,
}

/// Workgroups the default aims for at least (where the scene has enough triangles).
pub const MIN_WORKGROUPS: usize = 256;

/// Triangles per workgroup by default: 64, halved while the scene would give fewer than
/// [`MIN_WORKGROUPS`] workgroups, down to 1. A scene of a few large triangles (the
/// Cornell box: 32) then runs one triangle per workgroup, each in its own warp and
/// spread over the GPU, instead of all in lockstep in one warp, where every iteration
/// waits for the slowest lane (measured on the H100 at 1920x1080, Cornell zoom50: 221 ms
/// with 64 per workgroup, 58 ms with 1); a scene of many small triangles keeps full
/// warps (dragon base: 0.14 ms with 64, 0.54 ms with 1).
/// Invocations the default band count aims for at least: 64 per workgroup times
/// [`MIN_WORKGROUPS`].
pub const MIN_INVOCATIONS: usize = 64 * MIN_WORKGROUPS;

/// Invocations per triangle by default: 1 for scenes of at least [`MIN_INVOCATIONS`]
/// triangles, else the power of two that brings the invocations up to it, at most 64.
/// Every invocation runs its triangle's whole pipeline (transform, cull, clip, setup)
/// and samples rows `band, band + bands, ...` of it: the FreePipe scheme with each
/// triangle replicated, so that a scene of a few huge triangles (the Cornell box)
/// no longer leaves all but 32 lanes of the GPU idle. The atomics make the result
/// independent of how rows are shared out (the same bits for every band count).
pub fn default_bands(n_tris: usize) -> u32 {
    let mut b = 1u32;
    while b < 64 && n_tris * (b as usize) < MIN_INVOCATIONS {
        b *= 2;
    }
    b
}

pub fn default_workgroup(n_tris: usize) -> u32 {
    let mut wg = 64u32;
    while wg > 1 && n_tris / (wg as usize) < MIN_WORKGROUPS {
        wg /= 2;
    }
    wg
}

/// Creates a compute pipeline, turning validation errors into an error naming `label`.
fn pipeline(
    ctx: &GpuContext,
    label: &str,
    src: String,
    layout: &wgpu::BindGroupLayout,
    entry: &str,
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline> {
    let device = &ctx.device;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: Some(&pl),
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!(
            "{label}: pipeline creation failed on {}: {e}",
            ctx.info.name
        );
    }
    Ok(p)
}

/// The raster pass pipeline(s) of `mode` with the frustum variant `frustum`.
fn raster_pipelines(
    ctx: &GpuContext,
    mode: KeyMode,
    wg: u32,
    bands: u32,
    layout: &wgpu::BindGroupLayout,
    frustum: FrustumTest,
) -> Result<Vec<wgpu::ComputePipeline>> {
    let key = match mode {
        KeyMode::Atomic64 => KEY64,
        KeyMode::TwoPass32 => KEY32,
    };
    let src = shader_source(&[COMMON, RASTER_SETUP, key, RASTER_TRIANGLE]);
    let src = set_u32_const(&src, "FRUSTUM", frustum.wgsl_value())?;
    let src = status::inject(&src, &[status::TRIANGLE_LOOP_CUT])?;
    match mode {
        KeyMode::Atomic64 => Ok(vec![pipeline(
            ctx,
            &format!("gpu-raster-triangle (64-bit, frustum {frustum:?})"),
            src,
            layout,
            "main",
            &[("WG", wg as f64), ("BANDS", bands as f64)],
        )?]),
        KeyMode::TwoPass32 => (0..2)
            .map(|pass| {
                pipeline(
                    ctx,
                    &format!("gpu-raster-triangle (32-bit pass {pass}, frustum {frustum:?})"),
                    src.clone(),
                    layout,
                    "main",
                    &[
                        ("WG", wg as f64),
                        ("BANDS", bands as f64),
                        ("PASS", pass as f64),
                    ],
                )
            })
            .collect(),
    }
}

/// The resolve pass, usable by any GPU rasterizer that writes pixel keys in the
/// `raster_resolve_pass.wgsl` layout (`vec2u(!id, bits(1/w))`, zero = empty).
pub struct ResolvePass {
    pub pipeline: wgpu::ComputePipeline,
    pub layout: wgpu::BindGroupLayout,
}

impl ResolvePass {
    /// Bindings: 0 `RasterParams` uniform, 1 triangles (`array<vec4f>`), 2 pixel keys
    /// (read), 3 hits (`array<vec4u>`: prim, t, u, v bits), 4 counters (`[0]` fallbacks).
    pub fn new(ctx: &GpuContext) -> Result<ResolvePass> {
        let layout = buffers::compute_layout(ctx, "raster resolve", "urrww");
        let src = shader_source(&[
            COMMON,
            RASTER_SETUP,
            super::gpu_shared::RESOLVE_WGSL,
            RESOLVE_PASS,
        ]);
        let pipeline = pipeline(ctx, "raster resolve", src, &layout, "resolve", &[])?;
        Ok(ResolvePass { pipeline, layout })
    }

    /// Workgroups of the dispatch for a `width x height` image (8x8 per group).
    pub fn workgroups(width: u32, height: u32) -> (u32, u32) {
        (width.div_ceil(8), height.div_ceil(8))
    }
}

/// Reads the resolve pass's `hits` buffer into a HitBuffer.
pub fn read_hits(
    ctx: &GpuContext,
    hits: &wgpu::Buffer,
    width: u32,
    height: u32,
) -> Result<HitBuffer> {
    let bytes = buffers::read_back(ctx, hits, width as u64 * height as u64 * 16)?;
    Ok(super::gpu_shared::hits_to_buffer(
        width,
        height,
        bytemuck::cast_slice(&bytes),
    ))
}

struct Frame {
    width: u32,
    height: u32,
    keys: wgpu::Buffer,
    hits: wgpu::Buffer,
    raster_bg: wgpu::BindGroup,
    resolve_bg: wgpu::BindGroup,
}

pub struct GpuTriangleRenderer {
    ctx: &'static GpuContext,
    mode: KeyMode,
    /// Invocations per workgroup in use.
    workgroup: u32,
    /// Invocations (row bands) per triangle in use.
    bands: u32,
    n_tris: u32,
    /// The setup stages of the current plan ([`RasterStages::EVERY`] plan off).
    stages: RasterStages,
    plan: Option<StagePlan>,
    /// Per frustum variant, one pipeline per raster pass (1 or 2).
    raster: HashMap<FrustumTest, Vec<wgpu::ComputePipeline>>,
    raster_layout: wgpu::BindGroupLayout,
    resolve: ResolvePass,
    params: wgpu::Buffer,
    tris: wgpu::Buffer,
    counters: wgpu::Buffer,
    timer: GpuTimer,
    frame: Option<Frame>,
    upload_ms: f64,
    /// Pixels of the last render whose ray missed the rasterizer's triangle (fallback).
    pub last_fallbacks: u32,
    /// Triangles of the last frame whose loops the adapter cut short (0 on real GPUs).
    pub last_cut_short: u32,
    /// Back faces culled in the last frame.
    pub last_back_culled: u32,
    /// Triangles clipped (crossing a plane, some piece kept) in the last frame.
    pub last_clipped: u32,
    /// Per pass GPU milliseconds of the last timed frame (raster pass(es), resolve).
    pub last_pass_ms: Vec<f64>,
}

impl GpuTriangleRenderer {
    /// Plan off: every stage, no culling.
    pub fn new(scene: &Scene) -> Result<GpuTriangleRenderer> {
        Self::with_options(
            &scene.triangles(),
            Cull::None,
            GpuTriangleOptions::default(),
        )
    }

    pub fn with_options(
        tris: &Triangles,
        cull: Cull,
        opts: GpuTriangleOptions,
    ) -> Result<GpuTriangleRenderer> {
        let ctx = GpuContext::shared()?;
        let best = KeyMode::for_context(ctx);
        let mode = opts.key_mode.unwrap_or(best);
        if mode == KeyMode::Atomic64 && best != KeyMode::Atomic64 {
            bail!("gpu-raster-triangle: {} lacks SHADER_INT64 / SHADER_INT64_ATOMIC_MIN_MAX for 64-bit atomics", ctx.info.name);
        }
        let bands = opts.bands.unwrap_or_else(|| default_bands(tris.len()));
        if bands == 0 || bands > 4096 {
            bail!("gpu-raster-triangle: {bands} bands per triangle; 1..=4096");
        }
        let wg = opts
            .workgroup
            .unwrap_or_else(|| default_workgroup(tris.len() * bands as usize));
        if wg == 0
            || wg > ctx.limits.max_compute_invocations_per_workgroup
            || wg > ctx.limits.max_compute_workgroup_size_x
        {
            bail!(
                "gpu-raster-triangle: workgroup {wg} is outside the adapter's limits on {}",
                ctx.info.name
            );
        }
        let raster_layout = buffers::compute_layout(ctx, "gpu-raster-triangle", "urww");
        let raster = raster_pipelines(ctx, mode, wg, bands, &raster_layout, FrustumTest::Clip)?;
        let resolve = ResolvePass::new(ctx)?;

        let t0 = Instant::now();
        let tris_buf = buffers::upload_triangles(ctx, "triangles", tris)?;
        let upload_ms = t0.elapsed().as_secs_f64() * 1e3;
        let params = buffers::uniform::<RasterParams>(ctx, "raster params");
        let counters = buffers::storage(
            ctx,
            "raster counters",
            16,
            wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        )?;
        Ok(GpuTriangleRenderer {
            ctx,
            mode,
            workgroup: wg,
            bands,
            n_tris: tris.len() as u32,
            stages: RasterStages {
                cull,
                frustum: FrustumTest::Clip,
            },
            plan: None,
            raster: HashMap::from([(FrustumTest::Clip, raster)]),
            raster_layout,
            resolve,
            params,
            tris: tris_buf,
            counters,
            timer: GpuTimer::new(ctx, 3),
            frame: None,
            upload_ms,
            last_fallbacks: 0,
            last_cut_short: 0,
            last_back_culled: 0,
            last_clipped: 0,
            last_pass_ms: Vec::new(),
        })
    }

    /// The raster pipelines of the current frustum variant.
    fn raster(&self) -> &[wgpu::ComputePipeline] {
        &self.raster[&self.stages.frustum]
    }

    /// The setup stages in use.
    pub fn stages(&self) -> RasterStages {
        self.stages
    }

    pub fn key_mode(&self) -> KeyMode {
        self.mode
    }

    /// Invocations per workgroup in use.
    pub fn workgroup(&self) -> u32 {
        self.workgroup
    }

    /// Invocations (row bands) per triangle in use.
    pub fn bands(&self) -> u32 {
        self.bands
    }

    /// Workgroups (x, y) of the per-triangle dispatch.
    fn triangle_groups(&self) -> Result<(u32, u32)> {
        let groups = (self.n_tris as u64 * self.bands as u64)
            .div_ceil(self.workgroup as u64)
            .max(1);
        let groups = u32::try_from(groups).context("gpu-raster-triangle: too many invocations")?;
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        let gx = groups.min(max);
        let gy = groups.div_ceil(gx);
        if gy > max {
            bail!(
                "gpu-raster-triangle: {} triangles need more than {max}x{max} workgroups",
                self.n_tris
            );
        }
        Ok((gx, gy))
    }

    fn prepare_frame(&mut self, cam: &Camera) -> Result<()> {
        let p = RasterParams::new(cam, self.n_tris, self.stages.cull);
        self.ctx
            .queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        if self
            .frame
            .as_ref()
            .is_some_and(|f| (f.width, f.height) == (cam.width, cam.height))
        {
            return Ok(());
        }
        let (rx, ry) = ResolvePass::workgroups(cam.width, cam.height);
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        if rx > max || ry > max {
            bail!(
                "gpu-raster-triangle: {}x{} pixels need more than {max} workgroups per dimension",
                cam.width,
                cam.height
            );
        }
        let px = cam.width as u64 * cam.height as u64;
        let keys = buffers::storage(
            self.ctx,
            "raster pixel keys",
            px * 8,
            wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
        )?;
        let hits = buffers::storage(
            self.ctx,
            "raster hits",
            px * 16,
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let d = &self.ctx.device;
        let raster_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gpu-raster-triangle"),
            layout: &self.raster_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: self.tris.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: keys.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: self.counters.as_entire_binding(),
                },
            ],
        });
        let resolve_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raster resolve"),
            layout: &self.resolve.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: self.tris.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: keys.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: hits.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: self.counters.as_entire_binding(),
                },
            ],
        });
        self.frame = Some(Frame {
            width: cam.width,
            height: cam.height,
            keys,
            hits,
            raster_bg,
            resolve_bg,
        });
        Ok(())
    }

    /// Passes timed by timestamps: the raster pass(es) and the resolve pass.
    fn passes(&self) -> u32 {
        self.raster().len() as u32 + 1
    }

    /// One frame: clear keys and counters, raster pass(es), resolve.
    fn encode(&self, timed: bool) -> Result<wgpu::CommandBuffer> {
        let f = self.frame.as_ref().expect("prepare_frame first");
        let (gx, gy) = self.triangle_groups()?;
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("gpu-raster-triangle"),
            });
        enc.clear_buffer(&f.keys, 0, None);
        enc.clear_buffer(&self.counters, 0, None);
        for (i, p) in self.raster().iter().enumerate() {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("gpu-raster-triangle raster"),
                timestamp_writes: if timed {
                    self.timer.compute_writes(i as u32)
                } else {
                    None
                },
            });
            pass.set_pipeline(p);
            pass.set_bind_group(0, &f.raster_bg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("raster resolve"),
                timestamp_writes: if timed {
                    self.timer.compute_writes(self.raster().len() as u32)
                } else {
                    None
                },
            });
            pass.set_pipeline(&self.resolve.pipeline);
            pass.set_bind_group(0, &f.resolve_bg, &[]);
            let (rx, ry) = ResolvePass::workgroups(f.width, f.height);
            pass.dispatch_workgroups(rx, ry, 1);
        }
        if timed {
            self.timer.resolve(&mut enc);
        }
        Ok(enc.finish())
    }

    /// Reads the counters of the last frame; an error when the adapter cut triangles
    /// short (see `raster_triangle.wgsl`): their pixels would be missing.
    fn read_counters(&mut self) -> Result<()> {
        let c = buffers::read_back(self.ctx, &self.counters, 16)?;
        let c: &[u32] = bytemuck::cast_slice(&c);
        self.last_fallbacks = c[0];
        self.last_cut_short = c[status::TRIANGLE_LOOP_CUT.index as usize];
        self.last_back_culled = c[2];
        self.last_clipped = c[3];
        if self.last_cut_short > 0 {
            return Err(KernelStopped {
                method: "gpu-raster-triangle".into(),
                adapter: self.ctx.info.name.clone(),
                stop: Stop::LoopCut,
                count: self.last_cut_short,
                unit: "triangles",
                what: "one invocation walks every pixel row of its triangle (or of its row band)"
                    .into(),
                fix: "render a smaller image or use a real GPU".into(),
            }
            .into());
        }
        Ok(())
    }

    /// The raw pixel keys of the last frame (`[!id, bits(1/w)]` per pixel), for tests.
    pub fn read_keys(&self) -> Result<Vec<[u32; 2]>> {
        let f = self.frame.as_ref().expect("render first");
        let bytes = buffers::read_back(self.ctx, &f.keys, f.width as u64 * f.height as u64 * 8)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }
}

impl Renderer for GpuTriangleRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        self.prepare_frame(cam)?;
        let cmd = self.encode(false)?;
        self.ctx.queue.submit([cmd]);
        let f = self.frame.as_ref().unwrap();
        let hb = read_hits(self.ctx, &f.hits, f.width, f.height)?;
        self.read_counters()?;
        Ok(hb)
    }

    /// Timestamps around the raster and resolve passes (render_ms: first pass start to
    /// last pass end) where the adapter has them; wall clock around submit and wait
    /// (which includes the clears) always. Nothing is read back but the timestamps.
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.prepare_frame(cam)?;
        let ft = time_frames(self.ctx, &self.timer, self.passes(), warmup, reps, |t| {
            self.encode(t)
        })?;
        if let Some(last) = ft.per_pass_ms.last() {
            self.last_pass_ms = last.clone();
        }
        // The counters are cleared per frame and every frame is the same work.
        self.read_counters()?;
        Ok(ft.timings)
    }

    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        let stages = RasterStages::from_plan(plan);
        if !self.raster.contains_key(&stages.frustum) {
            let p = raster_pipelines(
                self.ctx,
                self.mode,
                self.workgroup,
                self.bands,
                &self.raster_layout,
                stages.frustum,
            )?;
            self.raster.insert(stages.frustum, p);
        }
        self.stages = stages;
        self.plan = plan.cloned();
        Ok(())
    }

    fn plan_use(&self) -> crate::plan::PlanUse {
        crate::plan::PlanUse {
            plan_on: self.plan.is_some(),
            applies: true,
            skipped: self.stages.skipped(self.plan.as_ref()),
            culling: self.stages.cull == Cull::Back,
            back_faces_culled: Some(self.last_back_culled as u64),
            triangles_clipped: Some(self.last_clipped as u64),
            ..Default::default()
        }
    }

    fn build_info(&self) -> BuildInfo {
        BuildInfo {
            upload_ms: self.upload_ms,
            notes: format!(
                "{} invocation(s) per triangle (row bands), {} per workgroup, {}, frustum {:?}, back-face culling {}, resolve pass from the pixel ray; {}",
                self.bands,
                self.workgroup,
                self.mode.name(),
                self.stages.frustum,
                if self.stages.cull == Cull::Back { "on" } else { "off" },
                self.plan_use().summary(),
            ),
            ..Default::default()
        }
    }
}
