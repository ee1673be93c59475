//! `gpu-raster-tiled`: a sort-middle tiled rasterizer in WGSL compute after Laine and
//! Karras ("High-Performance Software Rasterization on GPUs", HPG 2011), in four
//! stages, each its own compute pass (and timestamp pair):
//!
//! 1. **Setup** (`tiled_setup.wgsl`): one invocation per triangle: transform, cull,
//!    clip, and per surviving fan piece the edge functions and pixel rectangle, all with
//!    the shared `raster_setup.wgsl` (the WGSL mirror of [`super::setup`] and
//!    [`super::clip`], so the screen triangles, edge values and top-left rule are
//!    `cpu-raster`'s). Clipping is against the six planes of the view volume, only
//!    those a vertex lies outside of: the guard band is the view volume itself, which
//!    keeps every screen coordinate within [-1, 1] and the pieces identical to
//!    `cpu-raster`'s. A counting pass, an exclusive scan and a writing pass put the
//!    pieces in (triangle id, piece) order.
//! 2. **Bin raster** (`tiled_bin.wgsl`): screen triangles into `bin_size` px bins by
//!    their rectangles, through a (bin, batch) count matrix and its scan: each bin's list
//!    is in triangle order.
//! 3. **Coarse raster** (`tiled_coarse.wgsl`): each bin's list cut into batches of 256
//!    entries, one workgroup per (bin, batch) (an indirect dispatch: the batch count is
//!    known on the GPU only); each tile of the bin keeps, in order, the triangles whose
//!    rectangle touches it; counts per (bin, tile, batch), scan, fill. Every invocation
//!    runs a bounded number of loop iterations, so long bin lists spread over many
//!    workgroups.
//!
//! **Adapters that cut loops.** llvmpipe (lavapipe, CI) stops all loops of a shader
//! invocation after 65535 iterations in all. The kernels check that each loop ran to
//! its own end and count the invocations that did not; a non-zero count is an error
//! (never a silently incomplete image). Only the bin raster (batch x bins touched) and
//! the fine raster (a tile's list) can run long, for large triangles over many small
//! bins or for tiles under very many triangles.
//! 4. **Fine raster** (`tiled_fine.wgsl`): one workgroup per `tile_size` px tile, one
//!    invocation per pixel, the depth test in registers on `(1/w larger, then id
//!    smaller)`, no atomics on the framebuffer; then `t`, `u`, `v` from the pixel's ray
//!    (`raster_resolve.wgsl`, as `hw-raster` and `cpu-raster`).
//!
//! **Queues.** Every list is filled by a counting sort: a counting pass, a scan (whose
//! total lands in a status buffer), a writing pass. The totals are exact, but they are
//! known on the GPU only after the pass that needs the buffer was recorded, so each
//! buffer has a capacity (first guessed from the scene, then the largest total seen)
//! and every write checks it. After a frame the status is read: when a total passed its
//! capacity, the buffers grow to it and the frame runs again. No triangle is ever
//! dropped from a returned image; `last_stats.reruns` counts the re-runs.
//!
//! **Determinism.** The final per-pixel choice is a minimum under a total order, and
//! every list is in triangle order anyway: the same bits on every run, for every bin
//! and tile size.
//!
//! **Stage plan** ([`crate::plan`]). With a plan, setup is compiled with the frustum work
//! the plan needs (`FRUSTUM` of raster_setup.wgsl: no clipper, or no frustum test), back
//! faces are culled where the plan allows it (counted apart, `ST_BACK_CULLED`), and the
//! bin and tile sizes are the plan's ([`TiledParams::from_plan`]). Each (sizes, frustum)
//! variant's pipelines are built in `set_plan` and cached. Plan off: every stage, no
//! culling, the sizes the renderer was made with (128 and 8 by default).
//!
//! **Modules.** [`params`]: bin and tile sizes and queue capacities; [`layout`]: every
//! size and count of a frame ([`FrameLayout`], no GPU), the uniform and the status
//! slots; [`pipelines`]: the WGSL modules, entry points and passes by name; `frame`:
//! buffers, bind groups and scans of a frame; [`lists`]: the bin and tile lists as the
//! GPU keeps them; [`cpu_twin`]: the bin and coarse stages on the CPU, to check the
//! GPU's lists against.

pub mod cpu_twin;
mod frame;
pub mod layout;
pub mod lists;
pub mod params;
pub mod pipelines;

pub use layout::{FrameLayout, ScreenRec};
pub use lists::{BinLists, StageLists, TileLists};
pub use params::{Capacities, TiledParams};
pub use pipelines::stage_wgsl;

use frame::{grid, Frame, SharedBuffers};
use layout::{
    TiledUniform, STATUS_SLOTS, ST_BACK_CULLED, ST_BIN, ST_CLIPPED_AWAY, ST_CLIPPED_PARTLY,
    ST_COVERED, ST_CULLED, ST_CUT, ST_FALLBACKS, ST_FRAGMENTS, ST_SCREEN, ST_TILE,
};
use pipelines::{Entry, Pass, PipeKey, Pipelines, BIN_WG, COARSE_BATCHES_WG, SETUP_WG};

use super::gpu_shared::hits_to_buffer;
use super::gpu_triangle::RasterParams;
use super::setup::{Cull, FrustumTest, RasterStages};
use crate::analysis::StagePlan;
use crate::camera::Camera;
use crate::gpu::status::{KernelStopped, Stop};
use crate::gpu::{
    buffers,
    timing::{time_frames, GpuTimer},
    GpuContext,
};
use crate::hitbuffer::HitBuffer;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
use accel::Triangles;
use anyhow::{bail, Result};
use std::collections::HashMap;
use std::time::Instant;

/// Counters of the last `render`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct TiledStats {
    pub triangles: u32,
    /// Back-facing (culling on) or edge-on.
    pub culled: u32,
    /// Of those, back-facing ones (0 with culling off).
    pub back_faces_culled: u32,
    /// Outside the view volume or clipped away.
    pub clipped_away: u32,
    /// Needed clipping against some plane and survived.
    pub clipped_partly: u32,
    /// Screen triangles (fan pieces) after setup.
    pub screen_triangles: u32,
    /// (screen triangle, bin) entries.
    pub bin_entries: u32,
    /// (screen triangle, tile) entries.
    pub tile_entries: u32,
    /// Covered samples before the depth test.
    pub fragments: u32,
    /// Pixels with a triangle.
    pub covered: u32,
    /// Pixels whose ray missed the chosen triangle (plane fallback).
    pub ray_fallbacks: u32,
    /// Frames re-run because a queue was too small (0 once the capacities fit).
    pub reruns: u32,
}

pub struct TiledRenderer {
    ctx: &'static GpuContext,
    /// Bin and tile sizes in use.
    pub params: TiledParams,
    /// The sizes of plan off (the constructor's).
    base_params: TiledParams,
    /// The setup stages of the current plan ([`RasterStages::EVERY`] plan off).
    stages: RasterStages,
    plan: Option<StagePlan>,
    /// Why the plan's sizes were not taken (the adapter's limits), if so.
    params_note: Option<String>,
    n_tris: u32,
    tris: wgpu::Buffer,
    piece_offset: wgpu::Buffer,
    uniform: wgpu::Buffer,
    status: wgpu::Buffer,
    pipes: HashMap<PipeKey, Pipelines>,
    caps: Capacities,
    /// Whether the capacities are still the first guess (then they get floors from the
    /// image size: a few large triangles make long tile lists).
    guessed_caps: bool,
    frame: Option<Frame>,
    timer: GpuTimer,
    upload_ms: f64,
    /// Counters of the last `render`.
    pub last_stats: TiledStats,
    /// Per timed run of the last `time`: GPU milliseconds of setup, bin, coarse, fine.
    pub last_stage_ms: Vec<[f64; 4]>,
}

impl TiledRenderer {
    /// Plan off: every stage, no culling, default sizes.
    pub fn new(scene: &Scene) -> Result<TiledRenderer> {
        Self::with_params(&scene.triangles(), Cull::None, TiledParams::default())
    }

    pub fn with_params(tris: &Triangles, cull: Cull, params: TiledParams) -> Result<TiledRenderer> {
        let ctx = GpuContext::shared()?;
        params.check(ctx)?;
        let n = tris.len() as u32;
        let pipes = HashMap::from([(
            (params, FrustumTest::Clip),
            Pipelines::new(ctx, &params, FrustumTest::Clip)?,
        )]);

        let t0 = Instant::now();
        let tris_buf = buffers::upload_triangles(ctx, "gpu-raster-tiled triangles", tris)?;
        let upload_ms = t0.elapsed().as_secs_f64() * 1e3;
        let piece_offset = buffers::storage(
            ctx,
            "gpu-raster-tiled piece offsets",
            (n as u64 + 1) * 4,
            wgpu::BufferUsages::COPY_DST,
        )?;
        let uniform = buffers::uniform::<TiledUniform>(ctx, "gpu-raster-tiled uniform");
        let status = buffers::storage(
            ctx,
            "gpu-raster-tiled status",
            STATUS_SLOTS as u64 * 4,
            wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        )?;
        // First guesses; the real totals replace them after the first frame.
        let caps = Capacities::first_guess(n);
        Ok(TiledRenderer {
            ctx,
            params,
            base_params: params,
            stages: RasterStages {
                cull,
                frustum: FrustumTest::Clip,
            },
            plan: None,
            params_note: None,
            n_tris: n,
            tris: tris_buf,
            piece_offset,
            uniform,
            status,
            pipes,
            caps,
            guessed_caps: true,
            frame: None,
            timer: GpuTimer::new(ctx, 4),
            upload_ms,
            last_stats: TiledStats::default(),
            last_stage_ms: Vec::new(),
        })
    }

    fn key(&self) -> PipeKey {
        (self.params, self.stages.frustum)
    }

    /// The pipelines in use.
    fn p(&self) -> &Pipelines {
        &self.pipes[&self.key()]
    }

    /// The setup stages in use.
    pub fn stages(&self) -> RasterStages {
        self.stages
    }

    /// The current queue capacities (entries).
    pub fn capacities(&self) -> Capacities {
        self.caps
    }

    /// Sets the queue capacities (at least 1 each), e.g. to exercise the overflow path;
    /// they still grow as a frame needs.
    pub fn set_capacities(&mut self, caps: Capacities) {
        self.caps = Capacities {
            screen: caps.screen.max(1),
            bin: caps.bin.max(1),
            tile: caps.tile.max(1),
        };
        self.guessed_caps = false;
        self.frame = None;
    }

    /// Bytes of the GPU buffers of the current frame setup (queues, count matrix,
    /// hit buffer), 0 before the first frame.
    pub fn frame_bytes(&self) -> u64 {
        self.frame.as_ref().map_or(0, |f| f.bytes)
    }

    /// The layout of the current frame setup, `None` before the first frame.
    pub fn frame_layout(&self) -> Option<FrameLayout> {
        self.frame.as_ref().map(|f| f.layout)
    }

    /// Runs one checked frame for `cam` (re-run until its queues fit, as `render`) and
    /// reads back what its setup, bin and coarse stages produced: the screen
    /// triangles and the bin and tile lists with their offsets, to hold against the CPU
    /// twins' ([`cpu_twin`]).
    pub fn stage_lists(&mut self, cam: &Camera) -> Result<StageLists> {
        let (s, reruns) = self.run_checked(cam)?;
        self.last_stats = self.stats_from(&s, reruns);
        self.frame
            .as_ref()
            .expect("a frame ran")
            .read_lists(self.ctx, &s)
    }

    /// Makes the frame's buffers fit the camera and the capacities, and writes the
    /// uniform.
    fn prepare_frame(&mut self, cam: &Camera) -> Result<()> {
        let raster = RasterParams::new(cam, self.n_tris, self.stages.cull);
        let key = self.key();
        if let Some(f) = &mut self.frame {
            let l = &f.layout;
            if (l.width, l.height) == (cam.width, cam.height) && l.caps == self.caps && f.key == key
            {
                f.uniform.raster = raster;
                self.ctx
                    .queue
                    .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&f.uniform));
                return Ok(());
            }
        }
        self.frame = None;
        let ctx = self.ctx;
        let layout = FrameLayout::new(
            &self.params,
            (cam.width, cam.height),
            self.n_tris,
            self.caps,
            self.guessed_caps,
        )?;
        let max = ctx.limits.max_compute_workgroups_per_dimension;
        let (tiles_x, tiles_y) = (layout.tiles_x, layout.tiles_y);
        if tiles_x > max || tiles_y > max {
            bail!("gpu-raster-tiled: {tiles_x}x{tiles_y} tiles is more workgroups per dimension than {max} on {}", ctx.info.name);
        }
        self.caps = layout.caps;
        let uniform = layout.uniform(raster);
        let shared = SharedBuffers {
            uniform: &self.uniform,
            tris: &self.tris,
            piece_offset: &self.piece_offset,
            status: &self.status,
        };
        let frame = Frame::new(ctx, layout, key, &self.pipes[&key], uniform, &shared)?;
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        self.frame = Some(frame);
        Ok(())
    }

    /// One frame's commands: clears, then the four stages as four compute passes (each
    /// with its timestamp pair when `timed`).
    fn encode(&self, timed: bool) -> wgpu::CommandBuffer {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("gpu-raster-tiled"),
            });
        for pass in Pass::ALL {
            self.encode_pass(&mut enc, pass, timed);
        }
        if timed {
            self.timer.resolve(&mut enc);
        }
        enc.finish()
    }

    /// One stage (setup with the frame's clears, bin, coarse, fine) as one compute pass.
    fn encode_pass(&self, enc: &mut wgpu::CommandEncoder, stage: Pass, timed: bool) {
        let f = self.frame.as_ref().expect("prepare_frame first");
        let u = &f.uniform;
        let pp = self.p();
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        if stage == Pass::Setup {
            enc.clear_buffer(&self.status, 0, None);
            // The entries no counting pass writes: the last count of the scanned piece
            // counts (0, so the scan's total is the sum of the real counts) and the two
            // matrices, whose counting passes only touch the entries of existing batches.
            enc.clear_buffer(&self.piece_offset, self.n_tris as u64 * 4, Some(4));
            enc.clear_buffer(&f.matrix, 0, None);
            enc.clear_buffer(&f.cmatrix, 0, None);
        }
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(stage.label()),
            timestamp_writes: if timed {
                self.timer.compute_writes(stage.index())
            } else {
                None
            },
        });
        match stage {
            Pass::Setup => {
                let (x, y) = grid(self.n_tris.div_ceil(SETUP_WG), max);
                pass.set_pipeline(pp.get(Entry::SetupCount));
                pass.set_bind_group(0, &f.setup_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
                f.piece_scan.encode(&mut pass, pp, max);
                pass.set_pipeline(pp.get(Entry::SetupWrite));
                pass.set_bind_group(0, &f.setup_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
            Pass::Bin => {
                let (x, y) = grid(u.n_batches.div_ceil(BIN_WG), max);
                pass.set_pipeline(pp.get(Entry::BinCount));
                pass.set_bind_group(0, &f.bin_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
                f.matrix_scan.encode(&mut pass, pp, max);
                let (sx, sy) = grid((u.n_bins + 1).div_ceil(BIN_WG), max);
                pass.set_pipeline(pp.get(Entry::BinStarts));
                pass.set_bind_group(0, &f.bin_bg, &[]);
                pass.dispatch_workgroups(sx, sy, 1);
                pass.set_pipeline(pp.get(Entry::BinFill));
                pass.dispatch_workgroups(x, y, 1);
            }
            Pass::Coarse => {
                pass.set_pipeline(pp.get(Entry::CoarseBatches));
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.dispatch_workgroups((u.n_bins + 1).div_ceil(COARSE_BATCHES_WG), 1, 1);
                f.batch_scan.encode(&mut pass, pp, max);
                pass.set_pipeline(pp.get(Entry::CoarseDispatch));
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.set_bind_group(1, &f.args_bg, &[]);
                pass.dispatch_workgroups(1, 1, 1);
                pass.set_pipeline(pp.get(Entry::CoarseCount));
                pass.dispatch_workgroups_indirect(&f.coarse_args, 0);
                f.tile_scan.encode(&mut pass, pp, max);
                pass.set_pipeline(pp.get(Entry::CoarseFill));
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.dispatch_workgroups_indirect(&f.coarse_args, 0);
            }
            Pass::Fine => {
                pass.set_pipeline(pp.get(Entry::Fine));
                pass.set_bind_group(0, &f.fine_bg, &[]);
                pass.dispatch_workgroups(u.tiles_x, u.tiles_y, 1);
            }
        }
    }

    /// Wall milliseconds of each stage (setup, bin, coarse, fine), each submitted and
    /// waited for on its own after one checked frame: a stage profile for adapters
    /// without timestamps (lavapipe). Includes each submission's overhead.
    pub fn profile_stages_wall(&mut self, cam: &Camera) -> Result<[f64; 4]> {
        let (s, reruns) = self.run_checked(cam)?;
        self.last_stats = self.stats_from(&s, reruns);
        let mut ms = [0.0; 4];
        for (stage, m) in Pass::ALL.into_iter().zip(ms.iter_mut()) {
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("gpu-raster-tiled stage"),
                });
            self.encode_pass(&mut enc, stage, false);
            let cmd = enc.finish();
            let t0 = Instant::now();
            self.ctx.queue.submit([cmd]);
            self.ctx.wait()?;
            *m = t0.elapsed().as_secs_f64() * 1e3;
        }
        let s = self.read_status()?;
        self.check_cut(&s)?;
        Ok(ms)
    }

    fn read_status(&self) -> Result<[u32; STATUS_SLOTS]> {
        let b = buffers::read_back(self.ctx, &self.status, STATUS_SLOTS as u64 * 4)?;
        let mut s = [0u32; STATUS_SLOTS];
        s.copy_from_slice(bytemuck::cast_slice(&b));
        Ok(s)
    }

    /// Grows the capacities to the totals of `s` where they did not fit; true if any
    /// grew. New capacities get 1/8 headroom so a slightly different view does not
    /// re-run again.
    fn grow(&mut self, s: &[u32; STATUS_SLOTS]) -> bool {
        let need = |total: u32, cap: u32| {
            if total > cap {
                Some(total.saturating_add(total / 8).saturating_add(64))
            } else {
                None
            }
        };
        let mut grew = false;
        if let Some(c) = need(s[ST_SCREEN], self.caps.screen) {
            self.caps.screen = c;
            grew = true;
        }
        if let Some(c) = need(s[ST_BIN], self.caps.bin) {
            self.caps.bin = c;
            grew = true;
        }
        if let Some(c) = need(s[ST_TILE], self.caps.tile) {
            self.caps.tile = c;
            grew = true;
        }
        grew
    }

    /// Runs frames until no queue overflowed (growing the buffers between runs) and
    /// returns the status of the good one and the number of re-runs.
    fn run_checked(&mut self, cam: &Camera) -> Result<([u32; STATUS_SLOTS], u32)> {
        let mut reruns = 0;
        loop {
            self.prepare_frame(cam)?;
            self.ctx.queue.submit([self.encode(false)]);
            let s = self.read_status()?;
            if !self.grow(&s) {
                self.check_cut(&s)?;
                return Ok((s, reruns));
            }
            self.guessed_caps = false;
            reruns += 1;
            // Each run fills every queue up to the first that overflowed, so the
            // totals only grow between runs: this ends after a few runs.
            if reruns > 8 {
                return Err(KernelStopped {
                    method: "gpu-raster-tiled".into(),
                    adapter: self.ctx.info.name.clone(),
                    stop: Stop::QueueOverflow,
                    count: reruns,
                    unit: "frames",
                    what: format!("their queues (status {s:?}) and still did after growing them"),
                    fix: "a smaller scene or image may fit".into(),
                }
                .into());
            }
        }
    }

    /// An error when the adapter stopped some invocation's loops early (llvmpipe does
    /// after 65535 iterations in all): that frame is incomplete.
    fn check_cut(&self, s: &[u32; STATUS_SLOTS]) -> Result<()> {
        if s[ST_CUT] > 0 {
            return Err(KernelStopped {
                method: "gpu-raster-tiled".into(),
                adapter: self.ctx.info.name.clone(),
                stop: Stop::LoopCut,
                count: s[ST_CUT],
                unit: "invocations",
                what: format!(
                    "a bin-raster batch (triangles x bins) or a tile list (bins {} px, tiles {} px) needed more",
                    self.params.bin_size, self.params.tile_size
                ),
                fix: "other bin and tile sizes or a smaller image may fit, or use a real GPU".into(),
            }
            .into());
        }
        Ok(())
    }

    fn stats_from(&self, s: &[u32; STATUS_SLOTS], reruns: u32) -> TiledStats {
        TiledStats {
            triangles: self.n_tris,
            culled: s[ST_CULLED],
            back_faces_culled: s[ST_BACK_CULLED],
            clipped_away: s[ST_CLIPPED_AWAY],
            clipped_partly: s[ST_CLIPPED_PARTLY],
            screen_triangles: s[ST_SCREEN],
            bin_entries: s[ST_BIN],
            tile_entries: s[ST_TILE],
            fragments: s[ST_FRAGMENTS],
            covered: s[ST_COVERED],
            ray_fallbacks: s[ST_FALLBACKS],
            reruns,
        }
    }

    /// Median GPU milliseconds per stage (setup, bin, coarse, fine) of the last `time`.
    pub fn median_stage_ms(&self) -> Option<[f64; 4]> {
        if self.last_stage_ms.is_empty() {
            return None;
        }
        Some(std::array::from_fn(|k| {
            let mut v: Vec<f64> = self.last_stage_ms.iter().map(|s| s[k]).collect();
            v.sort_by(|a, b| a.total_cmp(b));
            v[v.len() / 2]
        }))
    }
}

impl Renderer for TiledRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        let (s, reruns) = self.run_checked(cam)?;
        self.last_stats = self.stats_from(&s, reruns);
        let f = self.frame.as_ref().unwrap();
        let bytes = buffers::read_back(self.ctx, &f.hits, f.layout.hits_bytes())?;
        Ok(hits_to_buffer(
            cam.width,
            cam.height,
            bytemuck::cast_slice(&bytes),
        ))
    }

    /// One checked frame first (it sizes the queues for this view), then the warm-up
    /// and timed frames, which cannot overflow; the status of the last one is checked.
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.run_checked(cam)?;
        let ft = time_frames(self.ctx, &self.timer, 4, warmup, reps, |t| {
            Ok(self.encode(t))
        })?;
        self.last_stage_ms = ft
            .per_pass_ms
            .iter()
            .map(|p| [p[0], p[1], p[2], p[3]])
            .collect();
        let s = self.read_status()?;
        self.check_cut(&s)?;
        if self.grow(&s) {
            bail!("gpu-raster-tiled: a queue overflowed during timing although the view did not change (status {s:?})");
        }
        Ok(ft.timings)
    }

    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        let stages = RasterStages::from_plan(plan);
        let mut params = self.base_params;
        self.params_note = None;
        if let Some(p) = plan {
            let want = TiledParams::from_plan(p);
            match want.check(self.ctx) {
                Ok(()) => params = want,
                Err(e) => {
                    self.params_note = Some(format!("the plan's sizes were not taken: {e:#}"))
                }
            }
        }
        let key = (params, stages.frustum);
        if !self.pipes.contains_key(&key) {
            let p = Pipelines::new(self.ctx, &params, stages.frustum)?;
            self.pipes.insert(key, p);
        }
        self.params = params;
        self.stages = stages;
        self.plan = plan.cloned();
        Ok(())
    }

    fn plan_use(&self) -> crate::plan::PlanUse {
        let mut settings = Vec::new();
        if let Some(p) = &self.plan {
            if self.params_note.is_none() {
                settings.push(format!(
                    "bins {} px ({})",
                    self.params.bin_size, p.bin_size.reason
                ));
                settings.push(format!(
                    "tiles {} px ({})",
                    self.params.tile_size, p.tile_size.reason
                ));
            }
        }
        crate::plan::PlanUse {
            plan_on: self.plan.is_some(),
            applies: true,
            skipped: self.stages.skipped(self.plan.as_ref()),
            settings,
            culling: self.stages.cull == Cull::Back,
            back_faces_culled: Some(self.last_stats.back_faces_culled as u64),
            triangles_clipped: Some(self.last_stats.clipped_partly as u64),
            note: self.params_note.clone().unwrap_or_default(),
        }
    }

    fn build_info(&self) -> BuildInfo {
        let stages = match self.median_stage_ms() {
            Some(m) => format!("last timing, medians: setup {:.4} ms, bin {:.4} ms, coarse {:.4} ms, fine+resolve {:.4} ms", m[0], m[1], m[2], m[3]),
            None => "no timing yet".into(),
        };
        let s = &self.last_stats;
        BuildInfo {
            upload_ms: self.upload_ms,
            notes: format!(
                "Laine-Karras style WGSL compute pipeline (setup, bin, coarse, fine), bins {b}x{b} px, tiles {t}x{t} px (TiledParams defaults 128 and 8), frustum {fr:?}, back-face culling {cull}; {plan}; queues by counting sort, capacities screen {cs} / bin {cb} / tile {ct} entries ({mib:.1} MiB of frame buffers); {stages}; last render: {} screen triangles, {} bin and {} tile entries, {} fragments, {} ray fallbacks, {} re-runs; {}",
                s.screen_triangles,
                s.bin_entries,
                s.tile_entries,
                s.fragments,
                s.ray_fallbacks,
                s.reruns,
                self.ctx.describe(),
                b = self.params.bin_size,
                t = self.params.tile_size,
                cull = if self.stages.cull == Cull::Back { "on" } else { "off" },
                fr = self.stages.frustum,
                plan = self.plan_use().summary(),
                cs = self.caps.screen,
                cb = self.caps.bin,
                ct = self.caps.tile,
                mib = self.frame_bytes() as f64 / 1048576.0,
            ),
            ..Default::default()
        }
    }
}
