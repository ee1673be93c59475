//! `gpu-cast:<structure>`: GPU ray casting, one thread per pixel, over the shared flat
//! layout uploaded byte for byte (triangles as `array<vec4f>`, `accel::Node` as the
//! WGSL `Node`, `prims` as `array<u32>`).
//!
//! `cwbvh` has its own 80-byte wide node (`accel::cwbvh::CwNode`, mirrored as `CwNode`
//! in `shaders/cast_cwbvh.wgsl`); `cast.wgsl` reads the nodes as `array<TreeNode>`, and
//! [`kernel_wgsl`] writes in which struct `TreeNode` is.
//!
//! Each structure has its own kernel (`shaders/cast_<structure>.wgsl`), a transcription
//! of its CPU traversal in `accel`, built from `common.wgsl` (ray generation, ray/box,
//! ray/triangle, node decoding, hit order) and `cast.wgsl` (bindings, leaf test, entry
//! point). Because the hit order is total and the box test conservative, every kernel
//! returns what the CPU returns; the only differences a GPU may add come from its
//! arithmetic (fused multiply-add, division), which the tests count.
//!
//! Per-thread stacks have a fixed size, written into the kernel at pipeline creation
//! from the tree's depth (the same bound the CPU traversal documents). A traversal that
//! would push past it stops, marks its pixel [`OVERFLOW_ID`] and counts itself in an
//! output buffer. Every loop of the kernels is followed by a test of its condition: a
//! loop the adapter ended from outside (llvmpipe stops an invocation's loops after
//! 65535 iterations in all) marks its pixel [`CUT_ID`] and is counted too. The slots
//! and ids come from [`super::status`]. [`Renderer::render`] and [`Renderer::time`]
//! turn a non-zero count into a [`KernelStopped`] error, so no pixel is ever silently
//! wrong.

use super::kernels::{self, Value};
use super::status::{self, KernelStopped, Stop};
use super::{
    buffers,
    timing::{time_frames, GpuTimer},
    GpuContext,
};
use crate::camera::{Camera, RayGen};
use crate::hitbuffer::HitBuffer;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
use accel::intersect::Isect;
use accel::intersect::SLAB_GAMMA3;
use accel::{StructureKind, Triangles};
use anyhow::{bail, Result};
use std::time::Instant;

pub mod rays;

pub use super::kernels::{STRUCTURES, VISIT_SLOTS};

pub use super::status::{CUT_ID, OVERFLOW_ID};

/// The uniform of the kernels (`CastParams` in common.wgsl), 80 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CastParams {
    pub rg: RayGen,
    /// `1 + 2 * gamma(3)`: the exit-distance padding of `accel::intersect::ray_box`.
    pub slab_pad: f32,
    /// `+inf` (WGSL cannot spell it as a literal).
    pub inf: f32,
    pub n_tris: u32,
    pub n_nodes: u32,
}

/// The padding factor exactly as `accel::intersect::ray_box` computes it (in f32).
pub fn slab_pad() -> f32 {
    1.0 + 2.0 * SLAB_GAMMA3
}

/// The kernel file of a structure, `None` where there is no GPU kernel.
pub fn kernel_source(kind: StructureKind) -> Option<&'static str> {
    kernels::cast_part(kind).map(|p| p.wgsl)
}

/// Stack entries the traversal of `kind` needs on a tree whose deepest leaf is at
/// `depth` (root 0), by the bounds each CPU traversal documents; 0 for brute force.
pub fn stack_size_for(kind: StructureKind, depth: u32) -> u32 {
    match kind {
        StructureKind::Brute
        | StructureKind::BvhObvhs
        | StructureKind::Bvh4
        | StructureKind::Bvh8
        | StructureKind::Bvh8Packet => 0,
        StructureKind::OctreeSeed => accel::octree_seed::seed_stack_size(depth),
        StructureKind::Octree => accel::octree::octree_stack_size(depth),
        // one far child per level plus the two children of the popped node
        StructureKind::KdTree => depth + 1,
        // one far child per internal level
        StructureKind::Bvh => depth.max(1),
        // one node group per level above the deepest node, which is one level above
        // the deepest leaf slot (`depth`)
        StructureKind::Cwbvh => depth.saturating_sub(1).max(1),
    }
}

/// The full WGSL of a kernel with its stack size, triangle test and the traversal's
/// `t_max` slack (`accel::intersect::T_MAX_SLACK`, with the CPU's bits) written in.
pub fn kernel_wgsl(kind: StructureKind, stack_size: u32, isect: Isect) -> Result<String> {
    kernel_wgsl_with(kind, stack_size, isect, false, PixelOrder::RowMajor)
}

/// Which pixel each invocation of a workgroup casts (a traversal experiment, issue 16).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PixelOrder {
    /// Invocation (x, y) of the dispatch grid casts pixel (x, y).
    #[default]
    RowMajor,
    /// Each workgroup's tile in Morton order by local invocation index; the workgroup
    /// must be square with a power-of-two side.
    Morton,
}

/// u32 words of the `counters` buffer.
const COUNTER_WORDS: u64 = 6;

/// Bytes of one node record of `kind`'s layout (what a counted node load reads).
pub fn node_record_bytes(kind: StructureKind) -> usize {
    match kind {
        StructureKind::Cwbvh => std::mem::size_of::<accel::cwbvh::CwNode>(),
        _ => std::mem::size_of::<accel::Node>(),
    }
}

/// [`kernel_wgsl`], with the visit counters compiled in when `count_visits`, and the
/// pixel order.
pub fn kernel_wgsl_with(
    kind: StructureKind,
    stack_size: u32,
    isect: Isect,
    count_visits: bool,
    order: PixelOrder,
) -> Result<String> {
    let mut params = vec![
        (
            "WATERTIGHT",
            Value::U32((isect == Isect::Watertight) as u32),
        ),
        ("COUNT_VISITS", Value::U32(count_visits as u32)),
        (
            "PIXEL_ORDER",
            Value::U32((order == PixelOrder::Morton) as u32),
        ),
    ];
    if kind != StructureKind::Brute {
        params.push(("STACK_SIZE", Value::U32(stack_size.max(1))));
    }
    kernels::cast(kind)?.wgsl(&params)
}

/// Options of [`GpuCastRenderer::with_options`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CastOptions {
    /// Stack entries per thread; `None`: what the tree needs ([`stack_size_for`]).
    /// Smaller values are for tests of the overflow path.
    pub stack_size: Option<u32>,
    /// Workgroup size (x, y) in pixels.
    pub workgroup: (u32, u32),
    /// The ray/triangle test (the method-name suffix `+watertight`).
    pub isect: Isect,
    /// Debug mode, not for timing: count node loads and triangle tests per pixel and
    /// read the totals back ([`GpuCastRenderer::last_visits`]); `bvh` and `cwbvh` only.
    pub count_visits: bool,
    /// Which pixel each invocation casts ([`PixelOrder`]); same image either way.
    pub pixel_order: PixelOrder,
    /// Ray-buffer traces: at most this many rays per dispatch (`None`: what one storage
    /// binding holds). Smaller values are for tests of the split.
    pub max_rays_per_dispatch: Option<u32>,
}

impl Default for CastOptions {
    fn default() -> Self {
        CastOptions {
            stack_size: None,
            workgroup: (8, 8),
            isect: Isect::MollerTrumbore,
            count_visits: false,
            pixel_order: PixelOrder::RowMajor,
            max_rays_per_dispatch: None,
        }
    }
}

/// The per-resolution part: the hit buffer and the bind group that names it.
struct Frame {
    width: u32,
    height: u32,
    hits: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// What [`GpuCastRenderer::from_parts`] needs: a tree on the GPU and its figures.
pub struct Parts {
    /// The kernel to run (the tree's layout).
    pub kind: StructureKind,
    /// The structure's name in messages (`gpu-cast:<label>`).
    pub label: String,
    /// Triangles (3 `vec4f` each), nodes, leaf triangle ids: STORAGE buffers.
    pub tris: wgpu::Buffer,
    pub nodes: wgpu::Buffer,
    pub prims: wgpu::Buffer,
    pub n_tris: u32,
    pub n_nodes: u32,
    /// Depth of the deepest leaf (root 0): sets the stack.
    pub tree_depth: u32,
    pub build_ms: f64,
    pub upload_ms: f64,
    pub stats: accel::BuildStats,
    /// How the tree was built, first words of [`BuildInfo::notes`].
    pub build_notes: String,
}

pub struct GpuCastRenderer {
    ctx: &'static GpuContext,
    kind: StructureKind,
    label: String,
    build_notes: String,
    opts: CastOptions,
    stack_size: u32,
    tree_depth: u32,
    n_tris: u32,
    n_nodes: u32,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    params: wgpu::Buffer,
    tris: wgpu::Buffer,
    nodes: wgpu::Buffer,
    prims: wgpu::Buffer,
    counters: wgpu::Buffer,
    timer: GpuTimer,
    frame: Option<Frame>,
    build_ms: f64,
    upload_ms: f64,
    stats: accel::BuildStats,
    last_overflows: u32,
    last_cuts: u32,
    last_visits: Visits,
    rays: rays::RayState,
}

/// Totals of the last frame in the visit-counting mode ([`CastOptions::count_visits`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Visits {
    /// Node records loaded (bvh: the node and, for an inner node, its two children;
    /// cwbvh: one wide node per visit).
    pub node_loads: u64,
    /// Ray/triangle tests.
    pub tri_tests: u64,
    /// Bytes of one node record ([`node_record_bytes`]).
    pub node_bytes: usize,
}

impl Visits {
    /// Bytes per ray over `rays` rays: node records plus, per triangle test, its index
    /// (4 bytes) and its three vertices (48 bytes, `vec4f` each with w unused).
    pub fn bytes_per_ray(&self, rays: u64) -> f64 {
        (self.node_loads as f64 * self.node_bytes as f64 + self.tri_tests as f64 * 52.0)
            / rays.max(1) as f64
    }
}

impl GpuCastRenderer {
    /// Builds `kind` over the scene's triangles and uploads it (shared GPU context).
    pub fn new(scene: &Scene, kind: StructureKind, isect: Isect) -> Result<GpuCastRenderer> {
        let opts = CastOptions {
            isect,
            ..Default::default()
        };
        Self::with_options(&scene.triangles(), kind, opts)
    }

    pub fn with_options(
        tris: &Triangles,
        kind: StructureKind,
        opts: CastOptions,
    ) -> Result<GpuCastRenderer> {
        let ctx = GpuContext::shared()?;
        if kernel_source(kind).is_none() {
            bail!(
                "gpu-cast: structure {} has no layout of ours to run on the GPU",
                kind.name()
            );
        }
        if opts.count_visits && !matches!(kind, StructureKind::Bvh | StructureKind::Cwbvh) {
            bail!(
                "gpu-cast: visit counting is compiled into the bvh and cwbvh kernels only, not {}",
                kind.name()
            );
        }
        let t0 = Instant::now();
        let accel = accel::registry::build(kind, tris);
        let wall_build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let stats = accel.stats().clone();
        let build_ms = if stats.build_ms > 0.0 || kind == StructureKind::Brute {
            stats.build_ms
        } else {
            wall_build_ms
        };
        let flat = accel.flat();
        let wide = accel.wide();
        let tree_depth = if flat.is_some() || wide.is_some() {
            stats.max_leaf_depth
        } else {
            0
        };

        // Upload: the buffers, then an empty submit and wait so the copies are done.
        let t1 = Instant::now();
        let empty = accel::FlatTree::default();
        let tree = flat.unwrap_or(&empty);
        let tris_buf = buffers::storage_init(
            ctx,
            "triangles",
            bytemuck::cast_slice(&tris.v),
            wgpu::BufferUsages::empty(),
        )?;
        let (node_bytes, prims, n_nodes): (&[u8], &[u32], usize) = match wide {
            Some(w) => (bytemuck::cast_slice(&w.nodes), &w.prims, w.nodes.len()),
            None => (
                bytemuck::cast_slice(&tree.nodes),
                &tree.prims,
                tree.nodes.len(),
            ),
        };
        let nodes_buf =
            buffers::storage_init(ctx, "nodes", node_bytes, wgpu::BufferUsages::empty())?;
        let prims_buf = buffers::storage_init(
            ctx,
            "prims",
            bytemuck::cast_slice(prims),
            wgpu::BufferUsages::empty(),
        )?;
        ctx.queue.submit([]);
        ctx.wait()?;
        let upload_ms = t1.elapsed().as_secs_f64() * 1e3;

        Self::from_parts(
            Parts {
                kind,
                label: kind.name().to_string(),
                tris: tris_buf,
                nodes: nodes_buf,
                prims: prims_buf,
                n_tris: tris.len() as u32,
                n_nodes: n_nodes as u32,
                tree_depth,
                build_ms,
                upload_ms,
                stats,
                build_notes: format!("{} with default parameters", kind.name()),
            },
            opts,
        )
    }

    /// The renderer over a tree already on the GPU (`parts`: its buffers, its depth, how
    /// long its build took), e.g. the one `gpu::build` made: the kernel of `parts.kind`.
    pub fn from_parts(parts: Parts, opts: CastOptions) -> Result<GpuCastRenderer> {
        let ctx = GpuContext::shared()?;
        let Parts {
            kind,
            label,
            tris: tris_buf,
            nodes: nodes_buf,
            prims: prims_buf,
            n_tris,
            n_nodes,
            tree_depth,
            build_ms,
            upload_ms,
            stats,
            build_notes,
        } = parts;
        let stack_size = opts
            .stack_size
            .unwrap_or_else(|| stack_size_for(kind, tree_depth));
        let (wx, wy) = opts.workgroup;
        let lim = &ctx.limits;
        if wx == 0
            || wy == 0
            || wx * wy > lim.max_compute_invocations_per_workgroup
            || wx > lim.max_compute_workgroup_size_x
            || wy > lim.max_compute_workgroup_size_y
        {
            bail!(
                "gpu-cast: workgroup {wx}x{wy} is outside the adapter's limits on {}",
                ctx.info.name
            );
        }

        let device = &ctx.device;
        if opts.pixel_order == PixelOrder::Morton && (wx != wy || !wx.is_power_of_two()) {
            bail!(
                "gpu-cast: Morton pixel order needs a square power-of-two workgroup, not {wx}x{wy}"
            );
        }
        let src = kernel_wgsl_with(
            kind,
            stack_size,
            opts.isect,
            opts.count_visits,
            opts.pixel_order,
        )?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&format!("gpu-cast:{label}")),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = buffers::compute_layout(ctx, "gpu-cast", kernels::cast(kind)?.bindings[0]);
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gpu-cast"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let constants = [("WG_X", wx as f64), ("WG_Y", wy as f64)];
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&format!("gpu-cast:{label}")),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!(
                "gpu-cast:{label}: pipeline creation failed on {}: {e}",
                ctx.info.name
            );
        }

        let params = buffers::uniform::<CastParams>(ctx, "gpu-cast params");
        let counters = buffers::storage(
            ctx,
            "gpu-cast counters",
            4 * COUNTER_WORDS,
            wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        )?;
        Ok(GpuCastRenderer {
            ctx,
            kind,
            opts,
            stack_size,
            tree_depth,
            n_tris,
            n_nodes,
            label,
            build_notes,
            pipeline,
            layout,
            params,
            tris: tris_buf,
            nodes: nodes_buf,
            prims: prims_buf,
            counters,
            timer: GpuTimer::new(ctx, 1),
            frame: None,
            build_ms,
            upload_ms,
            stats,
            last_overflows: 0,
            last_cuts: 0,
            last_visits: Visits::default(),
            rays: Default::default(),
        })
    }

    pub fn kind(&self) -> StructureKind {
        self.kind
    }

    /// Stack entries per thread the kernel was built with (0 for brute force).
    pub fn stack_size(&self) -> u32 {
        if self.kind == StructureKind::Brute {
            0
        } else {
            self.stack_size.max(1)
        }
    }

    /// Pixels whose traversal overflowed its stack in the last render or timing run.
    pub fn last_overflows(&self) -> u32 {
        self.last_overflows
    }

    /// Pixels whose loops the adapter cut short in the last render or timing run.
    pub fn last_cuts(&self) -> u32 {
        self.last_cuts
    }

    /// Node loads and triangle tests of the last frame, where the renderer was made with
    /// [`CastOptions::count_visits`]; `None` otherwise.
    pub fn last_visits(&self) -> Option<Visits> {
        self.opts.count_visits.then_some(self.last_visits)
    }

    /// Writes the uniform and makes sure the hit buffer fits the camera's image.
    fn prepare_frame(&mut self, cam: &Camera) -> Result<()> {
        let p = CastParams {
            rg: cam.raygen(),
            slab_pad: slab_pad(),
            inf: f32::INFINITY,
            n_tris: self.n_tris,
            n_nodes: self.n_nodes,
        };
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
        let (wx, wy) = self.opts.workgroup;
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        if cam.width.div_ceil(wx) > max || cam.height.div_ceil(wy) > max {
            bail!(
                "gpu-cast: {}x{} pixels need more than {max} workgroups per dimension on {}",
                cam.width,
                cam.height,
                self.ctx.info.name
            );
        }
        let size = cam.width as u64 * cam.height as u64 * 16;
        let hits = buffers::storage(
            self.ctx,
            "gpu-cast hits",
            size,
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let bind_group = self
            .ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("gpu-cast"),
                layout: &self.layout,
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
                        resource: self.nodes.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: self.prims.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: hits.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: self.counters.as_entire_binding(),
                    },
                ],
            });
        self.frame = Some(Frame {
            width: cam.width,
            height: cam.height,
            hits,
            bind_group,
        });
        Ok(())
    }

    /// One frame's commands: clear the counters, the dispatch (timestamped when
    /// `timed` and the adapter can), the timestamp resolve.
    fn encode(&self, timed: bool) -> wgpu::CommandBuffer {
        let f = self.frame.as_ref().expect("prepare_frame first");
        self.encode_pass("gpu-cast", timed, |pass| {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &f.bind_group, &[]);
            let (wx, wy) = self.opts.workgroup;
            pass.dispatch_workgroups(f.width.div_ceil(wx), f.height.div_ceil(wy), 1);
        })
    }

    /// The commands every cast submits: clear the counters, one compute pass that
    /// `dispatch` fills (timestamped when `timed` and the adapter can), the timestamp
    /// resolve. Shared by the camera frame and the ray buffers (`cast/rays.rs`).
    fn encode_pass(
        &self,
        label: &str,
        timed: bool,
        dispatch: impl FnOnce(&mut wgpu::ComputePass<'_>),
    ) -> wgpu::CommandBuffer {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        enc.clear_buffer(&self.counters, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: if timed {
                    self.timer.compute_writes(0)
                } else {
                    None
                },
            });
            dispatch(&mut pass);
        }
        if timed {
            self.timer.resolve(&mut enc);
        }
        enc.finish()
    }

    /// Reads the counters of the last frame; returns the pixels that stopped early.
    fn read_counters(&mut self) -> Result<u32> {
        let c = buffers::read_back(self.ctx, &self.counters, 4 * COUNTER_WORDS)?;
        let c: &[u32] = bytemuck::cast_slice(&c);
        self.last_overflows = c[status::CAST_STACK_OVERFLOW.index as usize];
        self.last_cuts = c[status::CAST_LOOP_CUT.index as usize];
        let wide = |slot: u32| c[slot as usize] as u64 | (c[slot as usize + 1] as u64) << 32;
        self.last_visits = Visits {
            node_loads: wide(VISIT_SLOTS[0].1),
            tri_tests: wide(VISIT_SLOTS[1].1),
            node_bytes: node_record_bytes(self.kind),
        };
        Ok(self.last_overflows + self.last_cuts)
    }

    /// The error of the last frame's counters, if any pixel stopped early.
    fn stop_error(&self) -> Option<KernelStopped> {
        let method = format!("gpu-cast:{}{}", self.label, self.opts.isect.suffix());
        let adapter = self.ctx.info.name.clone();
        if self.last_overflows > 0 {
            return Some(KernelStopped {
                method,
                adapter,
                stop: Stop::StackOverflow,
                count: self.last_overflows,
                unit: "pixels",
                what: format!(
                    "the traversal stack ({} entries, tree depth {})",
                    self.stack_size(),
                    self.tree_depth
                ),
                fix: "the stack is sized from the tree's depth: only a smaller stack set by hand overflows".into(),
            });
        }
        if self.last_cuts > 0 {
            let limit = status::loop_limit(&adapter).unwrap_or(status::LLVMPIPE_LOOP_LIMIT);
            let (what, fix) = if self.kind == StructureKind::Brute {
                (
                    format!("brute force tests all {} triangles of the scene in one loop per pixel", self.n_tris),
                    format!("use a structure instead of brute force (gpu-cast:bvh), a scene of at most {limit} triangles, or a real GPU (the image size does not change the loop)"),
                )
            } else {
                (
                    "these pixels' traversals (node visits plus leaf triangle tests) needed more, as where many triangles overlap along a ray".to_string(),
                    "use another structure, a smaller scene, or a real GPU".to_string(),
                )
            };
            return Some(KernelStopped {
                method,
                adapter,
                stop: Stop::LoopCut,
                count: self.last_cuts,
                unit: "pixels",
                what,
                fix,
            });
        }
        None
    }

    /// Renders and reads back without judging the counters: pixels whose traversal
    /// overflowed hold [`OVERFLOW_ID`], pixels whose loops were cut [`CUT_ID`] (t = u =
    /// v = 0); returns their count too (for tests: [`Renderer::render`] never returns
    /// such an image).
    pub fn render_raw(&mut self, cam: &Camera) -> Result<(HitBuffer, u32)> {
        self.prepare_frame(cam)?;
        self.ctx.queue.submit([self.encode(false)]);
        let f = self.frame.as_ref().unwrap();
        let bytes = buffers::read_back(self.ctx, &f.hits, f.width as u64 * f.height as u64 * 16)?;
        let raw: &[[u32; 4]] = bytemuck::cast_slice(&bytes);
        let mut hb = HitBuffer::new(cam.width, cam.height);
        for (i, h) in raw.iter().enumerate() {
            if h[0] != HitBuffer::NONE {
                hb.prim[i] = h[0];
                hb.t[i] = f32::from_bits(h[1]);
                hb.u[i] = f32::from_bits(h[2]);
                hb.v[i] = f32::from_bits(h[3]);
            }
        }
        let n = self.read_counters()?;
        Ok((hb, n))
    }
}

impl Renderer for GpuCastRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        let (hb, _) = self.render_raw(cam)?;
        if let Some(e) = self.stop_error() {
            return Err(e.into());
        }
        Ok(hb)
    }

    /// Timestamps around the compute pass where the adapter has them, wall clock around
    /// submit and wait always; nothing is read back but the timestamps and, at the end,
    /// the counters (a frame that stopped early fails the timing too).
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.prepare_frame(cam)?;
        let ft = time_frames(self.ctx, &self.timer, 1, warmup, reps, |t| {
            Ok(self.encode(t))
        })?;
        // Every frame is the same dispatch, and the counter is cleared per frame: the
        // last frame's count stands for all.
        self.read_counters()?;
        if let Some(e) = self.stop_error() {
            return Err(e.into());
        }
        Ok(ft.timings)
    }

    fn trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
    ) -> Result<crate::rays::Traced> {
        self.trace_rays(rays, query)
    }

    fn time_trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        self.time_trace_rays(rays, query, warmup, reps)
    }

    fn build_info(&self) -> BuildInfo {
        let has_tree = self.kind != StructureKind::Brute;
        let (wx, wy) = self.opts.workgroup;
        let stack = if has_tree {
            format!(
                "stack {} entries for tree depth {}",
                self.stack_size(),
                self.tree_depth
            )
        } else {
            "no stack".into()
        };
        BuildInfo {
            build_ms: self.build_ms,
            upload_ms: self.upload_ms,
            structure_bytes: self.stats.bytes,
            stats: has_tree.then(|| (&self.stats).into()),
            notes: format!(
                "{}, {}, WGSL compute one thread per pixel, workgroup {wx}x{wy} ({:?} pixel order), {stack}; overflowed pixels in the last run: {}; loop-cut pixels in the last run: {}; {}",
                self.build_notes,
                match self.opts.isect {
                    Isect::MollerTrumbore => "Möller–Trumbore",
                    Isect::Watertight => "watertight triangle test (Woop et al. 2013, FMA difference of products)",
                },
                self.opts.pixel_order,
                self.last_overflows,
                self.last_cuts,
                self.ctx.describe()
            ),
        }
    }
}
