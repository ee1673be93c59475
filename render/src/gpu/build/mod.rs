//! The GPU BVH builder: an LBVH (Karras 2012, "Maximizing parallelism in the
//! construction of BVHs, octrees and k-d trees") in WGSL compute, written in the flat
//! layout (`accel::layout`) that the `gpu-cast:bvh` kernel traces unchanged.
//!
//! The steps, their reasons and the output order are documented once, on the CPU twin
//! (`accel::lbvh`), which computes the same bits: the tests compare the two node for
//! node. Kernels (`shaders/gpu_build_*.wgsl`, after `gpu_build_common.wgsl`):
//!
//! | kernel | step |
//! |---|---|
//! | `bounds` | bounds of the doubled box centres: workgroup reduction, 6 atomics |
//! | `morton` | 30-bit codes with a power-of-two scale per axis, and ids |
//! | `radix` (`hist`, `scan`, `scatter`) x 8 | stable LSD sort, 4-bit digits, tiles of 2048 |
//! | `emit` | Karras's hierarchy, delta with the index tie-break; parents; (prefix, index) pairs |
//! | `fit` | leaves climb, the second arrival computes the box (workgroup-uniform steps with device-scope fences) |
//! | `radix` x 2 | the internal nodes sorted by prefix length (6 bits) |
//! | `dfs` (`levels`, `main` x 64) | depth first ([`Order::DepthFirst`], the default): each level's range, then the pairs top down, one dispatch per prefix length |
//! | `output` (`rank`, `main`) | prefix order ([`Order::Prefix`]): pairs at `1 + 2 rank`; then every node written at its pair |
//!
//! Every dispatch is in one compute pass (wgpu orders the dispatches by their buffer
//! uses), bracketed by timestamps where the adapter has trusted ones
//! ([`super::timer::GpuTimer`]); the wall clock around submit and wait is always
//! taken. Buffers are allocated once per triangle count ([`GpuLbvh::new`]), outside the
//! timed build.
//!
//! Leaves hold one triangle; `prims` is the sorted id array itself (the triangle buffer
//! stays in scene order, as for every structure).

use super::buffers;
use super::shader::shader_source;
use super::timer::GpuTimer;
use super::GpuContext;
use anyhow::{bail, Result};
use std::time::Instant;

pub use accel::lbvh::Order;

const COMMON: &str = include_str!("../shaders/gpu_build_common.wgsl");
const TRIBOX: &str = include_str!("../shaders/gpu_build_tribox.wgsl");
const BOUNDS: &str = include_str!("../shaders/gpu_build_bounds.wgsl");
const MORTON: &str = include_str!("../shaders/gpu_build_morton.wgsl");
const RADIX: &str = include_str!("../shaders/gpu_build_radix.wgsl");
const EMIT: &str = include_str!("../shaders/gpu_build_emit.wgsl");
const FIT: &str = include_str!("../shaders/gpu_build_fit.wgsl");
const OUTPUT: &str = include_str!("../shaders/gpu_build_output.wgsl");
const DFS: &str = include_str!("../shaders/gpu_build_dfs.wgsl");

/// Every kernel's full WGSL, `(name, source)` (for naga validation in the tests).
pub fn kernel_sources() -> Vec<(&'static str, String)> {
    [
        ("bounds", BOUNDS),
        ("morton", MORTON),
        ("radix", RADIX),
        ("emit", EMIT),
        ("fit", FIT),
        ("output", OUTPUT),
        ("dfs", DFS),
    ]
    .into_iter()
    .map(|(n, k)| (n, kernel(k)))
    .collect()
}

/// A kernel's WGSL: the common part, the triangle box where the kernel binds `tris`.
fn kernel(k: &str) -> String {
    if k.contains("var<storage, read> tris:") {
        shader_source(&[COMMON, TRIBOX, k])
    } else {
        shader_source(&[COMMON, k])
    }
}

/// Items per radix tile (`TILE` in gpu_build_radix.wgsl).
const TILE: u32 = 2048;
/// Radix passes of the Morton sort (4-bit digits over 32 bits; the codes have 30).
const MORTON_PASSES: u32 = 8;
/// Radix passes of the prefix sort (prefix lengths are at most 63: 6 bits).
const PREFIX_PASSES: u32 = 2;

/// The uniform of the build kernels (`BuildParams` in gpu_build_common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct BuildParams {
    n_tris: u32,
    n_items: u32,
    shift: u32,
    num_tiles: u32,
}

struct Pipelines {
    bounds: wgpu::ComputePipeline,
    morton: wgpu::ComputePipeline,
    hist: wgpu::ComputePipeline,
    scan: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
    fit: wgpu::ComputePipeline,
    rank: wgpu::ComputePipeline,
    output: wgpu::ComputePipeline,
    levels: wgpu::ComputePipeline,
    dfs: wgpu::ComputePipeline,
    layouts: [wgpu::BindGroupLayout; 7],
}

fn pipelines(ctx: &GpuContext) -> Result<Pipelines> {
    let device = &ctx.device;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let kinds = [
        "urw", "urrww", "urrwww", "urwwwww", "urrrrww", "urrrrrww", "urrrw",
    ];
    let layouts = kinds.map(|k| buffers::compute_layout(ctx, "gpu-build", k));
    let make = |src: &str, layout: &wgpu::BindGroupLayout, entry: &str| {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&format!("gpu-build:{entry}")),
            source: wgpu::ShaderSource::Wgsl(kernel(src).into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gpu-build"),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&format!("gpu-build:{entry}")),
            layout: Some(&pl),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    };
    let p = Pipelines {
        bounds: make(BOUNDS, &layouts[0], "main"),
        morton: make(MORTON, &layouts[1], "main"),
        hist: make(RADIX, &layouts[2], "hist_main"),
        scan: make(RADIX, &layouts[2], "scan_main"),
        scatter: make(RADIX, &layouts[2], "scatter_main"),
        emit: make(EMIT, &layouts[3], "main"),
        fit: make(FIT, &layouts[4], "main"),
        rank: make(OUTPUT, &layouts[5], "rank_main"),
        output: make(OUTPUT, &layouts[5], "main"),
        levels: make(DFS, &layouts[6], "levels_main"),
        dfs: make(DFS, &layouts[6], "dfs_main"),
        layouts,
    };
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!(
            "gpu-build: pipeline creation failed on {}: {e}",
            ctx.info.name
        );
    }
    Ok(p)
}

/// How a build was timed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildTime {
    /// Timestamps around the build's compute pass, where the adapter has trusted ones.
    pub gpu_ms: Option<f64>,
    /// Wall clock around submit and wait (the clears and the pass).
    pub wall_ms: f64,
}

impl BuildTime {
    /// The figure to report: the timestamps where there are any, else the wall clock.
    pub fn ms(&self) -> f64 {
        self.gpu_ms.unwrap_or(self.wall_ms)
    }
    pub fn clock(&self) -> &'static str {
        if self.gpu_ms.is_some() {
            "gpu-timestamps"
        } else {
            "wall-submit-wait"
        }
    }
}

/// The builder for one triangle buffer: pipelines, every buffer and bind group.
pub struct GpuLbvh {
    ctx: &'static GpuContext,
    n: u32,
    order: Order,
    pair: wgpu::Buffer,
    p: Pipelines,
    bounds: wgpu::Buffer,
    flags: wgpu::Buffer,
    vals_a: wgpu::Buffer,
    keys_a: wgpu::Buffer,
    boxes: wgpu::Buffer,
    nodes: wgpu::Buffer,
    groups: Vec<wgpu::BindGroup>,
    timer: GpuTimer,
}

/// Workgroups for `items` at `per` items each, as (x, y) under the per-dimension limit.
fn grid(ctx: &GpuContext, items: u32, per: u32) -> (u32, u32) {
    let g = items.div_ceil(per);
    let max = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    if g <= max {
        (g, 1)
    } else {
        (max, g.div_ceil(max))
    }
}

fn dispatch(pass: &mut wgpu::ComputePass, (x, y): (u32, u32)) {
    if x > 0 && y > 0 {
        pass.dispatch_workgroups(x, y, 1);
    }
}

impl GpuLbvh {
    /// Pipelines and buffers for building over `tris` (`n` triangles, 3 `vec4f` each,
    /// a STORAGE buffer), in the default [`Order`].
    pub fn new(tris: &wgpu::Buffer, n: u32) -> Result<GpuLbvh> {
        Self::new_with(tris, n, Order::default())
    }

    /// [`GpuLbvh::new`] with the children pairs in `order`.
    pub fn new_with(tris: &wgpu::Buffer, n: u32, order: Order) -> Result<GpuLbvh> {
        let ctx = GpuContext::shared()?;
        if n >= 1 << 26 {
            bail!("gpu-build: {n} triangles; at most 2^26 - 1 (the left-leaf count's 26 bits)");
        }
        let p = pipelines(ctx)?;
        let n64 = n as u64;
        let m64 = n64.saturating_sub(1);
        let tiles = n.div_ceil(TILE).max(1);
        let tiles_m = n.saturating_sub(1).div_ceil(TILE).max(1);
        let rw = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let st = |label: &str, bytes: u64| buffers::storage(ctx, label, bytes, rw);
        let bounds = st("gpu-build bounds", 32)?;
        let keys_a = st("gpu-build keys a", 4 * n64)?;
        let vals_a = st("gpu-build ids", 4 * n64)?;
        let keys_b = st("gpu-build keys b", 4 * n64)?;
        let vals_b = st("gpu-build vals b", 4 * n64)?;
        let dkeys = st("gpu-build prefix keys", 4 * m64)?;
        let dvals = st("gpu-build prefix vals", 4 * m64)?;
        let hist = st("gpu-build histograms", 4 * 16 * tiles as u64)?;
        let children = st("gpu-build children", 8 * m64)?;
        let parent = st("gpu-build parents", 4 * (m64 + n64))?;
        let flags = st("gpu-build arrival flags", 4 * m64)?;
        let boxes = st("gpu-build boxes", 32 * m64)?;
        let info = st("gpu-build prefix and left leaves", 4 * m64)?;
        let pair = st("gpu-build pairs", 4 * (128 + m64))?;
        let nodes = st("gpu-build nodes", 32 * (2 * n64).saturating_sub(1))?;

        // uniforms: [main, morton passes.., prefix passes..]
        let mut params = vec![BuildParams {
            n_tris: n,
            n_items: n,
            shift: 0,
            num_tiles: tiles,
        }];
        for pass in 0..MORTON_PASSES {
            params.push(BuildParams {
                n_tris: n,
                n_items: n,
                shift: 4 * pass,
                num_tiles: tiles,
            });
        }
        for pass in 0..PREFIX_PASSES {
            params.push(BuildParams {
                n_tris: n,
                n_items: n.saturating_sub(1),
                shift: 4 * pass,
                num_tiles: tiles_m,
            });
        }
        let ubufs: Vec<wgpu::Buffer> = params
            .iter()
            .map(|q| {
                let b = buffers::uniform::<BuildParams>(ctx, "gpu-build params");
                ctx.queue.write_buffer(&b, 0, bytemuck::bytes_of(q));
                b
            })
            .collect();
        let bg = |layout: &wgpu::BindGroupLayout, res: &[&wgpu::Buffer]| {
            buffers::bind_group(ctx, "gpu-build", layout, res)
        };
        let l = &p.layouts;
        let u0 = &ubufs[0];
        // bind groups in dispatch order: bounds, morton, 8 radix, emit, fit, 2 radix, output
        let mut groups = vec![
            bg(&l[0], &[u0, tris, &bounds]),
            bg(&l[1], &[u0, tris, &bounds, &keys_a, &vals_a]),
        ];
        for pass in 0..MORTON_PASSES as usize {
            let u = &ubufs[1 + pass];
            groups.push(if pass % 2 == 0 {
                bg(&l[2], &[u, &keys_a, &vals_a, &hist, &keys_b, &vals_b])
            } else {
                bg(&l[2], &[u, &keys_b, &vals_b, &hist, &keys_a, &vals_a])
            });
        }
        groups.push(bg(
            &l[3],
            &[u0, &keys_a, &children, &parent, &dkeys, &dvals, &info],
        ));
        groups.push(bg(
            &l[4],
            &[u0, tris, &vals_a, &children, &parent, &flags, &boxes],
        ));
        for pass in 0..PREFIX_PASSES as usize {
            let u = &ubufs[1 + MORTON_PASSES as usize + pass];
            groups.push(if pass % 2 == 0 {
                bg(&l[2], &[u, &dkeys, &dvals, &hist, &keys_b, &vals_b])
            } else {
                bg(&l[2], &[u, &keys_b, &vals_b, &hist, &dkeys, &dvals])
            });
        }
        groups.push(bg(
            &l[5],
            &[u0, tris, &vals_a, &children, &boxes, &dvals, &pair, &nodes],
        ));
        // depth first: levels (main params), then one per prefix length
        groups.push(bg(&l[6], &[u0, &children, &dvals, &info, &pair]));
        for level in 0..64u32 {
            let b = buffers::uniform::<BuildParams>(ctx, "gpu-build level");
            ctx.queue.write_buffer(
                &b,
                0,
                bytemuck::bytes_of(&BuildParams {
                    n_tris: n,
                    n_items: n.saturating_sub(1),
                    shift: level,
                    num_tiles: 0,
                }),
            );
            groups.push(bg(&l[6], &[&b, &children, &dvals, &info, &pair]));
        }
        Ok(GpuLbvh {
            ctx,
            n,
            order,
            pair,
            p,
            bounds,
            flags,
            vals_a,
            keys_a,
            boxes,
            nodes,
            groups,
            timer: GpuTimer::new(ctx, 1),
        })
    }

    /// Where the children pairs go.
    pub fn order(&self) -> Order {
        self.order
    }

    /// Triangles of the scene.
    pub fn len(&self) -> u32 {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// Nodes of the built tree (`2n - 1`).
    pub fn n_nodes(&self) -> u32 {
        (2 * self.n).saturating_sub(1)
    }
    /// The flat nodes (`accel::Node`, 32 bytes each) once built.
    pub fn nodes(&self) -> &wgpu::Buffer {
        &self.nodes
    }
    /// The triangle ids of the leaves (`prims` of the flat layout) once built.
    pub fn prims(&self) -> &wgpu::Buffer {
        &self.vals_a
    }

    /// Builds the tree; returns how long it took.
    pub fn build(&self) -> Result<BuildTime> {
        if self.n == 0 {
            return Ok(BuildTime {
                gpu_ms: self.timer.available().then_some(0.0),
                wall_ms: 0.0,
            });
        }
        let ctx = self.ctx;
        let n = self.n;
        let m = n - 1;
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("gpu-build"),
            });
        enc.clear_buffer(&self.bounds, 0, None);
        if m > 0 {
            enc.clear_buffer(&self.flags, 0, None);
            enc.clear_buffer(&self.pair, 0, Some(512));
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("gpu-build"),
                timestamp_writes: self.timer.compute_writes(0),
            });
            let mut g = self.groups.iter();
            let p = &self.p;
            let run = |pass: &mut wgpu::ComputePass,
                       pl: &wgpu::ComputePipeline,
                       bg: &wgpu::BindGroup,
                       wg: (u32, u32)| {
                pass.set_pipeline(pl);
                pass.set_bind_group(0, bg, &[]);
                dispatch(pass, wg);
            };
            let radix = |pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, items: u32| {
                let tiles = grid(ctx, items, TILE);
                pass.set_bind_group(0, bg, &[]);
                pass.set_pipeline(&p.hist);
                dispatch(pass, tiles);
                pass.set_pipeline(&p.scan);
                dispatch(pass, (1, 1));
                pass.set_pipeline(&p.scatter);
                dispatch(pass, tiles);
            };
            run(&mut pass, &p.bounds, g.next().unwrap(), grid(ctx, n, 256));
            run(&mut pass, &p.morton, g.next().unwrap(), grid(ctx, n, 256));
            for _ in 0..MORTON_PASSES {
                radix(&mut pass, g.next().unwrap(), n);
            }
            let emit = g.next().unwrap();
            let fit = g.next().unwrap();
            if m > 0 {
                run(&mut pass, &p.emit, emit, grid(ctx, m, 256));
                run(&mut pass, &p.fit, fit, grid(ctx, n, 256));
            }
            for _ in 0..PREFIX_PASSES {
                let bg = g.next().unwrap();
                if m > 0 {
                    radix(&mut pass, bg, m);
                }
            }
            let out = g.next().unwrap();
            let levels = g.next().unwrap();
            if m > 0 {
                match self.order {
                    Order::Prefix => run(&mut pass, &p.rank, out, grid(ctx, m, 256)),
                    Order::DepthFirst => {
                        run(&mut pass, &p.levels, levels, grid(ctx, m, 256));
                        // a fixed grid striding over each level's nodes
                        let wg = (m.div_ceil(256).min(1024), 1);
                        for bg in g.by_ref().take(64) {
                            run(&mut pass, &p.dfs, bg, wg);
                        }
                    }
                }
            }
            run(&mut pass, &p.output, out, grid(ctx, m.max(1), 256));
        }
        self.timer.resolve(&mut enc);
        let cmd = enc.finish();
        let t0 = Instant::now();
        ctx.queue.submit([cmd]);
        ctx.wait()?;
        let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
        let gpu_ms = self.timer.read_ms(ctx, 1)?.map(|(per, _)| per[0]);
        Ok(BuildTime { gpu_ms, wall_ms })
    }

    /// Depth of the deepest leaf of the built tree (root 0): the root's height.
    pub fn depth(&self) -> Result<u32> {
        if self.n <= 1 {
            return Ok(0);
        }
        let b = buffers::read_back(self.ctx, &self.boxes, 32)?;
        Ok(bytemuck::cast_slice::<u8, u32>(&b)[6])
    }

    /// The built tree, read back (tests, statistics).
    pub fn download(&self) -> Result<accel::FlatTree> {
        if self.n == 0 {
            return Ok(accel::FlatTree::default());
        }
        let nodes = buffers::read_back(self.ctx, &self.nodes, 32 * self.n_nodes() as u64)?;
        let prims = buffers::read_back(self.ctx, &self.vals_a, 4 * self.n as u64)?;
        Ok(accel::FlatTree {
            nodes: bytemuck::cast_slice(&nodes).to_vec(),
            prims: bytemuck::cast_slice(&prims).to_vec(),
        })
    }

    /// The sorted Morton codes and the bounds words (tests).
    pub fn download_codes(&self) -> Result<(Vec<u32>, [f32; 6])> {
        if self.n == 0 {
            return Ok((Vec::new(), [0.0; 6]));
        }
        let codes = buffers::read_back(self.ctx, &self.keys_a, 4 * self.n as u64)?;
        let b = buffers::read_back(self.ctx, &self.bounds, 32)?;
        let w: &[u32] = bytemuck::cast_slice(&b);
        let key_float = |k: u32| {
            f32::from_bits(if k & 0x8000_0000 != 0 {
                k & 0x7fff_ffff
            } else {
                !k
            })
        };
        let mut bounds = [0.0; 6];
        for a in 0..3 {
            bounds[a] = key_float(!w[a]);
            bounds[3 + a] = key_float(w[3 + a]);
        }
        Ok((bytemuck::cast_slice(&codes).to_vec(), bounds))
    }
}

/// The scene's triangles in a STORAGE buffer (3 `vec4f` each), uploaded and waited for.
pub fn upload_triangles(tris: &accel::Triangles) -> Result<wgpu::Buffer> {
    buffers::upload_triangles(GpuContext::shared()?, "triangles", tris)
}

/// A flat tree's nodes and prims in STORAGE buffers, uploaded and waited for.
pub fn upload_tree(tree: &accel::FlatTree) -> Result<(wgpu::Buffer, wgpu::Buffer)> {
    let ctx = GpuContext::shared()?;
    let none = wgpu::BufferUsages::empty();
    let nodes = buffers::storage_init(ctx, "nodes", bytemuck::cast_slice(&tree.nodes), none)?;
    let prims = buffers::storage_init(ctx, "prims", bytemuck::cast_slice(&tree.prims), none)?;
    ctx.queue.submit([]);
    ctx.wait()?;
    Ok((nodes, prims))
}

/// `gpu-cast:bvh-gpubuild`: uploads the triangles, builds the LBVH on the GPU (once to
/// warm up, then the timed build that [`crate::renderer::BuildInfo::build_ms`]
/// reports), and returns the `gpu-cast:bvh` kernel over it. The tree is read back
/// once, after the timing, for its statistics (`bench build`, the report).
pub fn renderer(scene: &crate::scene::Scene) -> Result<super::cast::GpuCastRenderer> {
    let tris = scene.triangles();
    let t0 = Instant::now();
    let tris_buf = upload_triangles(&tris)?;
    let upload_ms = t0.elapsed().as_secs_f64() * 1e3;
    let b = GpuLbvh::new(&tris_buf, tris.len() as u32)?;
    b.build()?;
    let time = b.build()?;
    let depth = b.depth()?;
    let tree = b.download()?;
    let mut stats = accel::BuildStats::from_tree(&tree, time.ms());
    stats.stages = vec![("gpu lbvh", time.ms())];
    super::cast::GpuCastRenderer::from_parts(
        super::cast::Parts {
            kind: accel::StructureKind::Bvh,
            label: "bvh-gpubuild".into(),
            tris: tris_buf,
            nodes: b.nodes().clone(),
            prims: b.prims().clone(),
            n_tris: b.len(),
            n_nodes: b.n_nodes(),
            tree_depth: depth,
            build_ms: time.ms(),
            upload_ms,
            stats,
            build_notes: format!(
                "LBVH built on the GPU (Karras 2012, one triangle per leaf; build {:.3} ms by {})",
                time.ms(),
                time.clock()
            ),
        },
        Default::default(),
    )
}
