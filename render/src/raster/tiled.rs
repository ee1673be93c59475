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

use super::gpu_shared::{hits_to_buffer, RESOLVE_WGSL};
use super::gpu_triangle::{RasterParams, RASTER_SETUP};
use super::setup::{Cull, FrustumTest, RasterStages};
use crate::analysis::StagePlan;
use crate::camera::Camera;
use crate::gpu::shader::{set_u32_const, shader_source, COMMON};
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
use anyhow::{bail, Result};
use std::collections::HashMap;
use std::time::Instant;

const TILED_COMMON: &str = include_str!("../gpu/shaders/tiled_common.wgsl");
const TILED_SETUP: &str = include_str!("../gpu/shaders/tiled_setup.wgsl");
const TILED_SCAN: &str = include_str!("../gpu/shaders/tiled_scan.wgsl");
const TILED_BIN: &str = include_str!("../gpu/shaders/tiled_bin.wgsl");
const TILED_COARSE: &str = include_str!("../gpu/shaders/tiled_coarse.wgsl");
const TILED_FINE: &str = include_str!("../gpu/shaders/tiled_fine.wgsl");

/// Bin and tile sizes of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct TiledParams {
    /// Bin edge in pixels (bin raster). Default 128, as Laine and Karras.
    pub bin_size: u32,
    /// Tile edge in pixels (coarse and fine raster; one fine workgroup is one tile, one
    /// invocation per pixel). Default 8, as Laine and Karras. Must divide `bin_size`,
    /// with at most 32 tiles along a bin.
    pub tile_size: u32,
}

impl Default for TiledParams {
    fn default() -> Self {
        TiledParams {
            bin_size: 128,
            tile_size: 8,
        }
    }
}

impl TiledParams {
    /// The plan's bin and tile sizes (a bin size of 0, "one bin holds the image", is the
    /// default 128 px bin, which then is one bin).
    pub fn from_plan(plan: &StagePlan) -> TiledParams {
        let d = TiledParams::default();
        TiledParams {
            bin_size: if plan.bin_size.value == 0 {
                d.bin_size
            } else {
                plan.bin_size.value
            },
            tile_size: plan.tile_size.value,
        }
    }

    pub fn check(&self, ctx: &GpuContext) -> Result<()> {
        let (b, t) = (self.bin_size, self.tile_size);
        if t == 0 || b == 0 || b % t != 0 {
            bail!("gpu-raster-tiled: the tile size {t} must divide the bin size {b}");
        }
        if b / t > 32 {
            bail!(
                "gpu-raster-tiled: {} tiles along a bin ({b}/{t}); at most 32",
                b / t
            );
        }
        let lim = &ctx.limits;
        if t * t > lim.max_compute_invocations_per_workgroup
            || t > lim.max_compute_workgroup_size_x
            || t > lim.max_compute_workgroup_size_y
        {
            bail!("gpu-raster-tiled: a {t}x{t} tile is one workgroup of {} invocations, over the limits of {}", t * t, ctx.info.name);
        }
        let shared = self.coarse_shared_bytes().max(self.fine_shared_bytes());
        if shared > lim.max_compute_workgroup_storage_size {
            bail!("gpu-raster-tiled: bins {b} / tiles {t} need {shared} bytes of workgroup memory, over the {} of {}", lim.max_compute_workgroup_storage_size, ctx.info.name);
        }
        Ok(())
    }
    /// Tiles of a bin.
    fn bin_tiles(&self) -> u32 {
        (self.bin_size / self.tile_size).pow(2)
    }
    /// Invocations of a coarse-raster workgroup: one per tile of the bin, within 64..256
    /// (the triangle phase uses them all; small groups also run long on llvmpipe).
    fn coarse_wg(&self) -> u32 {
        self.bin_tiles().clamp(64, 256)
    }
    /// Bin-list entries per coarse-raster workgroup: a multiple of 32 (one mask word),
    /// at most 256, with the tile masks (bin tiles x entries bits) within 8 KiB.
    fn coarse_batch(&self) -> u32 {
        32 * (2048 / self.bin_tiles()).clamp(1, 8)
    }
    fn coarse_shared_bytes(&self) -> u32 {
        4 * self.coarse_batch() + self.bin_tiles() * self.coarse_batch() / 8 + 4
    }
    /// Screen triangles per fine-raster chunk (80 bytes each in workgroup memory).
    fn fine_chunk(&self) -> u32 {
        (self.tile_size * self.tile_size).min(128)
    }
    fn fine_shared_bytes(&self) -> u32 {
        80 * self.fine_chunk() + 12
    }
}

/// The uniform of every stage (`TiledUniform` in tiled_common.wgsl), 192 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct TiledUniform {
    raster: RasterParams,
    bins_x: u32,
    bins_y: u32,
    tiles_x: u32,
    tiles_y: u32,
    cap_screen: u32,
    cap_bin: u32,
    cap_tile: u32,
    batch: u32,
    n_batches: u32,
    n_bins: u32,
    n_tiles: u32,
    cap_batches: u32,
}

/// `ScanParams` in tiled_scan.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct ScanParams {
    n: u32,
    slot: u32,
    top: u32,
    pad: u32,
}

// Status slots (tiled_common.wgsl).
const ST_SCREEN: usize = 0;
const ST_BIN: usize = 1;
const ST_TILE: usize = 2;
const ST_CULLED: usize = 3;
const ST_CLIPPED_AWAY: usize = 4;
const ST_CLIPPED_PARTLY: usize = 5;
const ST_FRAGMENTS: usize = 6;
const ST_FALLBACKS: usize = 7;
const ST_COVERED: usize = 8;
const ST_CUT: usize = status::TILED_LOOP_CUT.index as usize;
const ST_BATCHES: usize = 10;
const ST_BACK_CULLED: usize = 11;
const STATUS_SLOTS: usize = 16;

const SCAN_BLOCK: u32 = 1024;
const SETUP_WG: u32 = 64;
const BIN_WG: u32 = 64;
/// Bytes of one screen triangle (`Rec`).
const REC_BYTES: u64 = 80;
/// The (bin, batch) count matrix is kept under this many entries by the batch size.
const MATRIX_ENTRIES: u64 = 1 << 22;
/// Smallest batch of screen triangles per bin-raster invocation.
const MIN_BATCH: u32 = 16;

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

/// Capacities (entries) of the three queues.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Capacities {
    pub screen: u32,
    pub bin: u32,
    pub tile: u32,
}

/// Dispatch grid for `groups` workgroups: 1D up to the per-dimension limit, else 2D
/// (the kernels drop the padding workgroups).
fn grid(groups: u32, max: u32) -> (u32, u32) {
    let groups = groups.max(1);
    if groups <= max {
        (groups, 1)
    } else {
        (max, groups.div_ceil(max))
    }
}

fn bind(
    ctx: &GpuContext,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    bufs: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let entries: Vec<_> = bufs
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// One stage's module and its pipelines (one per entry point), sharing one layout for
/// group 0. An entry point named with a leading `+` also gets group 1: one read-write
/// storage buffer of its own (an indirect-dispatch argument buffer, which may not be
/// bound in the dispatches that read it as arguments).
struct Stage {
    layout: wgpu::BindGroupLayout,
    extra: Option<wgpu::BindGroupLayout>,
    pipelines: Vec<wgpu::ComputePipeline>,
}

impl Stage {
    fn new(
        ctx: &GpuContext,
        label: &str,
        src: String,
        kinds: &str,
        entries: &[&str],
    ) -> Result<Stage> {
        let device = &ctx.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = buffers::compute_layout(ctx, label, kinds);
        let extra = entries
            .iter()
            .any(|e| e.starts_with('+'))
            .then(|| buffers::compute_layout(ctx, label, "w"));
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pl_extra = extra.as_ref().map(|x| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(&layout), Some(x)],
                immediate_size: 0,
            })
        });
        let pipelines = entries
            .iter()
            .map(|e| {
                let (name, layout) = match e.strip_prefix('+') {
                    Some(n) => (n, pl_extra.as_ref().unwrap()),
                    None => (*e, &pl),
                };
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(&format!("{label} {name}")),
                    layout: Some(layout),
                    module: &module,
                    entry_point: Some(name),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!(
                "gpu-raster-tiled {label}: pipeline creation failed on {}: {e}",
                ctx.info.name
            );
        }
        Ok(Stage {
            layout,
            extra,
            pipelines,
        })
    }
}

/// The full WGSL of one stage, with the bin and tile sizes written in.
pub fn stage_wgsl(params: &TiledParams, stage: &str) -> Result<String> {
    let (body, resolve) = match stage {
        "setup" => (TILED_SETUP, false),
        "scan" => (TILED_SCAN, false),
        "bin" => (TILED_BIN, false),
        "coarse" => (TILED_COARSE, false),
        "fine" => (TILED_FINE, true),
        _ => bail!("gpu-raster-tiled: no stage '{stage}'"),
    };
    let src = if stage == "scan" {
        // the scan needs nothing of the rest
        body.to_string()
    } else {
        let parts: Vec<&str> = if resolve {
            vec![COMMON, RASTER_SETUP, RESOLVE_WGSL, TILED_COMMON, body]
        } else {
            vec![COMMON, RASTER_SETUP, TILED_COMMON, body]
        };
        let s = shader_source(&parts);
        let s = set_u32_const(&s, "BIN_SIZE", params.bin_size)?;
        let s = status::inject(&s, &[status::TILED_LOOP_CUT])?;
        set_u32_const(&s, "TILE_SIZE", params.tile_size)?
    };
    Ok(match stage {
        "coarse" => set_u32_const(
            &set_u32_const(&src, "COARSE_WG", params.coarse_wg())?,
            "COARSE_BATCH",
            params.coarse_batch(),
        )?,
        "fine" => set_u32_const(&src, "FINE_CHUNK", params.fine_chunk())?,
        _ => src,
    })
}

/// An exclusive scan of `n` u32 in place, over as many levels as it takes; its grand
/// total goes to status slot `slot`.
struct Scan {
    /// Per level: workgroups (blocks) and the bind group (data, sums).
    levels: Vec<(u32, wgpu::BindGroup)>,
    _buffers: Vec<wgpu::Buffer>,
}

impl Scan {
    fn new(
        ctx: &GpuContext,
        stage: &Stage,
        data: &wgpu::Buffer,
        n: u32,
        slot: u32,
        status: &wgpu::Buffer,
    ) -> Result<Scan> {
        let mut levels = Vec::new();
        let mut keep = Vec::new();
        let mut n = n;
        let mut data = data.clone();
        loop {
            let blocks = n.div_ceil(SCAN_BLOCK);
            let top = blocks == 1;
            let sums = buffers::storage(
                ctx,
                "gpu-raster-tiled scan sums",
                blocks as u64 * 4,
                wgpu::BufferUsages::empty(),
            )?;
            let p = ScanParams {
                n,
                slot,
                top: top as u32,
                pad: 0,
            };
            let ub = wgpu::util::DeviceExt::create_buffer_init(
                &ctx.device,
                &wgpu::util::BufferInitDescriptor {
                    label: Some("gpu-raster-tiled scan params"),
                    contents: bytemuck::bytes_of(&p),
                    usage: wgpu::BufferUsages::UNIFORM,
                },
            );
            let bg = bind(
                ctx,
                "gpu-raster-tiled scan",
                &stage.layout,
                &[&ub, &data, &sums, status],
            );
            levels.push((blocks, bg));
            keep.push(ub);
            keep.push(sums.clone());
            if top {
                break;
            }
            data = sums;
            n = blocks;
        }
        Ok(Scan {
            levels,
            _buffers: keep,
        })
    }

    fn encode(&self, pass: &mut wgpu::ComputePass, stage: &Stage, max: u32) {
        for (blocks, bg) in &self.levels {
            let (x, y) = grid(*blocks, max);
            pass.set_pipeline(&stage.pipelines[0]);
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        for (blocks, bg) in self.levels.iter().rev().skip(1) {
            let (x, y) = grid(*blocks, max);
            pass.set_pipeline(&stage.pipelines[1]);
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
    }
}

/// Everything that depends on the image size and the capacities.
struct Frame {
    width: u32,
    height: u32,
    caps: Capacities,
    /// The pipeline set the bind groups were made for.
    key: PipeKey,
    uniform: TiledUniform,
    hits: wgpu::Buffer,
    matrix: wgpu::Buffer,
    cmatrix: wgpu::Buffer,
    coarse_args: wgpu::Buffer,
    setup_bg: wgpu::BindGroup,
    bin_bg: wgpu::BindGroup,
    coarse_bg: wgpu::BindGroup,
    /// group 1 of `coarse_dispatch`: the indirect arguments
    args_bg: wgpu::BindGroup,
    fine_bg: wgpu::BindGroup,
    piece_scan: Scan,
    matrix_scan: Scan,
    batch_scan: Scan,
    tile_scan: Scan,
    /// Bytes of the frame's GPU buffers (queues, matrix, hits).
    bytes: u64,
}

/// A pipeline set: bin and tile sizes, frustum variant of setup.
type PipeKey = (TiledParams, FrustumTest);

/// The five stages' pipelines of one [`PipeKey`].
struct Pipelines {
    setup: Stage,
    scan: Stage,
    bin: Stage,
    coarse: Stage,
    fine: Stage,
}

impl Pipelines {
    fn new(ctx: &GpuContext, params: &TiledParams, frustum: FrustumTest) -> Result<Pipelines> {
        let setup_src = crate::gpu::shader::set_u32_const(
            &stage_wgsl(params, "setup")?,
            "FRUSTUM",
            frustum.wgsl_value(),
        )?;
        Ok(Pipelines {
            setup: Stage::new(
                ctx,
                "setup",
                setup_src,
                "urwww",
                &["setup_count", "setup_write"],
            )?,
            scan: Stage::new(
                ctx,
                "scan",
                stage_wgsl(params, "scan")?,
                "uwww",
                &["scan_blocks", "scan_add"],
            )?,
            bin: Stage::new(
                ctx,
                "bin",
                stage_wgsl(params, "bin")?,
                "urwwww",
                &["bin_count", "bin_starts", "bin_fill"],
            )?,
            coarse: Stage::new(
                ctx,
                "coarse",
                stage_wgsl(params, "coarse")?,
                "urrrwwww",
                &[
                    "coarse_batches",
                    "+coarse_dispatch",
                    "coarse_count",
                    "coarse_fill",
                ],
            )?,
            fine: Stage::new(
                ctx,
                "fine",
                stage_wgsl(params, "fine")?,
                "urrrrwwr",
                &["fine"],
            )?,
        })
    }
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
        let tris_buf = buffers::storage_init(
            ctx,
            "gpu-raster-tiled triangles",
            bytemuck::cast_slice(&tris.v),
            wgpu::BufferUsages::empty(),
        )?;
        ctx.queue.submit([]);
        ctx.wait()?;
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
        let screen = n.saturating_add(n / 8).saturating_add(64);
        let caps = Capacities {
            screen,
            bin: screen.saturating_mul(2),
            tile: screen.saturating_mul(4),
        };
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

    /// Makes the frame's buffers fit the camera and the capacities, and writes the
    /// uniform.
    fn prepare_frame(&mut self, cam: &Camera) -> Result<()> {
        let raster = RasterParams::new(cam, self.n_tris, self.stages.cull);
        let key = self.key();
        if let Some(f) = &mut self.frame {
            if (f.width, f.height) == (cam.width, cam.height) && f.caps == self.caps && f.key == key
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
        let (w, h) = (cam.width, cam.height);
        if w > 0xffff || h > 0xffff {
            bail!("gpu-raster-tiled: {w}x{h} is larger than the 65535 px the packed pixel rectangles hold");
        }
        let p = &self.params;
        let (bins_x, bins_y) = (w.div_ceil(p.bin_size), h.div_ceil(p.bin_size));
        let (tiles_x, tiles_y) = (w.div_ceil(p.tile_size), h.div_ceil(p.tile_size));
        let max = ctx.limits.max_compute_workgroups_per_dimension;
        if tiles_x > max || tiles_y > max {
            bail!("gpu-raster-tiled: {tiles_x}x{tiles_y} tiles is more workgroups per dimension than {max} on {}", ctx.info.name);
        }
        let n_bins = bins_x * bins_y;
        let n_tiles = tiles_x * tiles_y;
        if self.guessed_caps {
            self.caps.bin = self.caps.bin.max(n_bins.saturating_mul(4));
            self.caps.tile = self.caps.tile.max(n_tiles.saturating_mul(2));
        }
        let caps = self.caps;
        let batch = (caps.screen as u64 * n_bins as u64)
            .div_ceil(MATRIX_ENTRIES)
            .max(MIN_BATCH as u64) as u32;
        let n_batches = caps.screen.div_ceil(batch);
        let matrix_len = n_bins as u64 * n_batches as u64 + 1;
        if matrix_len > u32::MAX as u64 {
            bail!("gpu-raster-tiled: the bin count matrix would have {matrix_len} entries");
        }
        // Coarse raster: a bin's list in batches of COARSE_BATCH, at most one partial
        // batch per bin; its (bin, tile, batch) count matrix and one extra entry.
        let cap_batches = caps.bin.div_ceil(p.coarse_batch()) + n_bins;
        let bin_tiles = (p.bin_size / p.tile_size).pow(2);
        let cmatrix_len = cap_batches as u64 * bin_tiles as u64 + 1;
        if cmatrix_len > u32::MAX as u64 {
            bail!("gpu-raster-tiled: the tile count matrix would have {cmatrix_len} entries");
        }
        let uniform = TiledUniform {
            raster,
            bins_x,
            bins_y,
            tiles_x,
            tiles_y,
            cap_screen: caps.screen,
            cap_bin: caps.bin,
            cap_tile: caps.tile,
            batch,
            n_batches,
            n_bins,
            n_tiles,
            cap_batches,
        };
        let none = wgpu::BufferUsages::empty();
        let screen = buffers::storage(
            ctx,
            "gpu-raster-tiled screen triangles",
            caps.screen as u64 * REC_BYTES,
            none,
        )?;
        let matrix = buffers::storage(
            ctx,
            "gpu-raster-tiled bin count matrix",
            matrix_len * 4,
            wgpu::BufferUsages::COPY_DST,
        )?;
        let bin_start = buffers::storage(
            ctx,
            "gpu-raster-tiled bin starts",
            (n_bins as u64 + 1) * 4,
            none,
        )?;
        let bin_list =
            buffers::storage(ctx, "gpu-raster-tiled bin lists", caps.bin as u64 * 4, none)?;
        let batch_base = buffers::storage(
            ctx,
            "gpu-raster-tiled coarse batches per bin",
            (n_bins as u64 + 1) * 4,
            none,
        )?;
        let cmatrix = buffers::storage(
            ctx,
            "gpu-raster-tiled tile count matrix",
            cmatrix_len * 4,
            wgpu::BufferUsages::COPY_DST,
        )?;
        let coarse_args = buffers::storage(
            ctx,
            "gpu-raster-tiled coarse dispatch",
            16,
            wgpu::BufferUsages::INDIRECT,
        )?;
        let tile_list = buffers::storage(
            ctx,
            "gpu-raster-tiled tile lists",
            caps.tile as u64 * 4,
            none,
        )?;
        let hits = buffers::storage(
            ctx,
            "gpu-raster-tiled hits",
            w as u64 * h as u64 * 16,
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let bytes = [
            &screen,
            &matrix,
            &bin_start,
            &bin_list,
            &batch_base,
            &cmatrix,
            &tile_list,
            &hits,
        ]
        .iter()
        .map(|b| b.size())
        .sum();
        let u = &self.uniform;
        let st = &self.status;
        let pp = &self.pipes[&key];
        let setup_bg = bind(
            ctx,
            "tiled setup",
            &pp.setup.layout,
            &[u, &self.tris, &self.piece_offset, &screen, st],
        );
        let bin_bg = bind(
            ctx,
            "tiled bin",
            &pp.bin.layout,
            &[u, &screen, &matrix, &bin_start, &bin_list, st],
        );
        let coarse_bg = bind(
            ctx,
            "tiled coarse",
            &pp.coarse.layout,
            &[
                u,
                &screen,
                &bin_start,
                &bin_list,
                &batch_base,
                &cmatrix,
                &tile_list,
                st,
            ],
        );
        let args_bg = bind(
            ctx,
            "tiled coarse dispatch",
            pp.coarse.extra.as_ref().unwrap(),
            &[&coarse_args],
        );
        let fine_bg = bind(
            ctx,
            "tiled fine",
            &pp.fine.layout,
            &[
                u,
                &self.tris,
                &screen,
                &batch_base,
                &cmatrix,
                &hits,
                st,
                &tile_list,
            ],
        );
        let piece_scan = Scan::new(
            ctx,
            &pp.scan,
            &self.piece_offset,
            self.n_tris + 1,
            ST_SCREEN as u32,
            st,
        )?;
        let matrix_scan = Scan::new(ctx, &pp.scan, &matrix, matrix_len as u32, ST_BIN as u32, st)?;
        let batch_scan = Scan::new(
            ctx,
            &pp.scan,
            &batch_base,
            n_bins + 1,
            ST_BATCHES as u32,
            st,
        )?;
        let tile_scan = Scan::new(
            ctx,
            &pp.scan,
            &cmatrix,
            cmatrix_len as u32,
            ST_TILE as u32,
            st,
        )?;
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        self.frame = Some(Frame {
            width: w,
            height: h,
            caps,
            key,
            uniform,
            hits,
            matrix,
            cmatrix,
            coarse_args,
            setup_bg,
            bin_bg,
            coarse_bg,
            args_bg,
            fine_bg,
            piece_scan,
            matrix_scan,
            batch_scan,
            tile_scan,
            bytes,
        });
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
        for stage in 0..4 {
            self.encode_stage(&mut enc, stage, timed);
        }
        if timed {
            self.timer.resolve(&mut enc);
        }
        enc.finish()
    }

    /// Stage `stage` (0 setup with the frame's clears, 1 bin, 2 coarse, 3 fine) as one
    /// compute pass.
    fn encode_stage(&self, enc: &mut wgpu::CommandEncoder, stage: u32, timed: bool) {
        let f = self.frame.as_ref().expect("prepare_frame first");
        let u = &f.uniform;
        let pp = self.p();
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        let label = ["tiled setup", "tiled bin", "tiled coarse", "tiled fine"][stage as usize];
        if stage == 0 {
            enc.clear_buffer(&self.status, 0, None);
            // The entries no counting pass writes: the last count of the scanned piece
            // counts (0, so the scan's total is the sum of the real counts) and the two
            // matrices, whose counting passes only touch the entries of existing batches.
            enc.clear_buffer(&self.piece_offset, self.n_tris as u64 * 4, Some(4));
            enc.clear_buffer(&f.matrix, 0, None);
            enc.clear_buffer(&f.cmatrix, 0, None);
        }
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes: if timed {
                self.timer.compute_writes(stage)
            } else {
                None
            },
        });
        match stage {
            0 => {
                let (x, y) = grid(self.n_tris.div_ceil(SETUP_WG), max);
                pass.set_pipeline(&pp.setup.pipelines[0]);
                pass.set_bind_group(0, &f.setup_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
                f.piece_scan.encode(&mut pass, &pp.scan, max);
                pass.set_pipeline(&pp.setup.pipelines[1]);
                pass.set_bind_group(0, &f.setup_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
            1 => {
                let (x, y) = grid(u.n_batches.div_ceil(BIN_WG), max);
                pass.set_pipeline(&pp.bin.pipelines[0]);
                pass.set_bind_group(0, &f.bin_bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
                f.matrix_scan.encode(&mut pass, &pp.scan, max);
                let (sx, sy) = grid((u.n_bins + 1).div_ceil(BIN_WG), max);
                pass.set_pipeline(&pp.bin.pipelines[1]);
                pass.set_bind_group(0, &f.bin_bg, &[]);
                pass.dispatch_workgroups(sx, sy, 1);
                pass.set_pipeline(&pp.bin.pipelines[2]);
                pass.dispatch_workgroups(x, y, 1);
            }
            2 => {
                pass.set_pipeline(&pp.coarse.pipelines[0]);
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.dispatch_workgroups((u.n_bins + 1).div_ceil(64), 1, 1);
                f.batch_scan.encode(&mut pass, &pp.scan, max);
                pass.set_pipeline(&pp.coarse.pipelines[1]);
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.set_bind_group(1, &f.args_bg, &[]);
                pass.dispatch_workgroups(1, 1, 1);
                pass.set_pipeline(&pp.coarse.pipelines[2]);
                pass.dispatch_workgroups_indirect(&f.coarse_args, 0);
                f.tile_scan.encode(&mut pass, &pp.scan, max);
                pass.set_pipeline(&pp.coarse.pipelines[3]);
                pass.set_bind_group(0, &f.coarse_bg, &[]);
                pass.dispatch_workgroups_indirect(&f.coarse_args, 0);
            }
            _ => {
                pass.set_pipeline(&pp.fine.pipelines[0]);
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
        for (stage, m) in ms.iter_mut().enumerate() {
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("gpu-raster-tiled stage"),
                });
            self.encode_stage(&mut enc, stage as u32, false);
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
        let bytes = buffers::read_back(self.ctx, &f.hits, f.width as u64 * f.height as u64 * 16)?;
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
