//! `hw-raster`: the GPU's own rasterizer through a wgpu render pipeline (the seed's
//! OpenGL row), then a compute pass that turns each pixel's triangle id into its
//! HitBuffer entry.
//!
//! - **Raster pass** (`shaders/hw_raster.wgsl`, `vs_main` / `fs_main`): the scene's
//!   pre-gathered triangle array is the vertex stream as it is (non-indexed, 3 vertices
//!   per triangle in id order, `[x, y, z, 0]` read as `Float32x4`); the vertex shader
//!   transforms by `Camera::clip_transform_reversed` (eye-relative, reversed-Z depth)
//!   and passes `vertex_index / 3`, the triangle id,
//!   flat to the fragment shader, which writes it to an `R32Uint` target cleared to
//!   `NONE`. This works on every adapter; `@builtin(primitive_index)` would need the
//!   PRIMITIVE_INDEX feature and saves nothing here. Depth is `Depth32Float` with
//!   reversed Z (1 at near, 0 at far: float precision where the depths are small),
//!   compare `Greater`, cleared to 0. Primitives are processed in submission order, so at exactly
//!   equal depth the first drawn, the lower id, keeps the pixel: the software
//!   rasterizers' tie rule. Culling: none, with the plan on or off. The stage plan may
//!   allow it, but here it would not keep the bits: the hardware's snapped vertices
//!   cover silhouette samples that the exact test puts outside both triangles of a
//!   fold, and its interpolated depth can then let the back face win (measured: 1 pixel
//!   of sphere:2000 zoom50 at 160x120 on lavapipe), so `set_plan` leaves culling off
//!   and says why ([`crate::plan`]). [`HwRasterRenderer::with_cull`] still builds a
//!   culling pipeline (counter-clockwise, NDC y up, as front: `raster::setup`'s rule)
//!   for tools and tests.
//!   Clipping, fill rule and sub-pixel snapping (8 bits on most GPUs and on lavapipe)
//!   are the hardware's own, so silhouette pixels may differ from a ray caster's:
//!   those compare as edge or depth ties, and the tests count them.
//! - **Resolve pass** (`resolve_main`): per pixel, the ray through its centre
//!   (`primary_ray`, = `RayGen::ray`) against the chosen triangle with the ray casters'
//!   own test; where that test misses (the hardware covered a sample the exact test puts
//!   just outside), the plane intersection with clamped barycentrics
//!   (`raster_resolve.wgsl`, mirror of `raster::resolve`), so the values stay finite.
//!
//! Timing: one timestamp pair around the raster pass and one around the resolve pass.
//! `render_ms` is the span of both (what a HitBuffer costs, as for every other method);
//! the two parts are kept per run ([`HwRasterRenderer::last_pass_ms`]) and their medians
//! are in the build notes.

use super::setup::{Cull, RasterStages};
use crate::analysis::StagePlan;
use crate::camera::{Camera, RayGen};
use crate::gpu::shader::{shader_source, COMMON};
use crate::gpu::{
    buffers,
    timing::{time_frames, GpuTimer},
    GpuContext,
};
use crate::hitbuffer::HitBuffer;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
use anyhow::{bail, Result};
use std::time::Instant;

const HW_RASTER: &str = include_str!("../gpu/shaders/hw_raster.wgsl");

/// The uniform of both passes (`HwParams` in hw_raster.wgsl), 144 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct HwParams {
    view_proj: [f32; 16],
    rg: RayGen,
    depth_a: f32,
    depth_b: f32,
    n_tris: u32,
    pad: u32,
}

/// Counters of the last `render`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct HwStats {
    /// Pixels the hardware covered.
    pub covered: u32,
    /// Covered pixels whose ray misses the chosen triangle by the exact test (edge
    /// samples where the hardware's snapping and the ray test disagree): plane fallback.
    pub ray_fallbacks: u32,
    /// Of those, rays parallel to the triangle's plane (`t` from the depth buffer).
    pub parallel: u32,
}

fn cull_slot(c: Cull) -> usize {
    match c {
        Cull::None => 0,
        Cull::Back => 1,
    }
}

/// The raster pipeline (vertex stream, depth, id target) with cull mode `cull`.
fn raster_pipeline(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    cull: Cull,
) -> wgpu::RenderPipeline {
    let attrs = [wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x4,
        offset: 0,
        shader_location: 0,
    }];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("hw-raster"),
        layout: None,
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: 16,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &attrs,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: match cull {
                Cull::None => None,
                Cull::Back => Some(wgpu::Face::Back),
            },
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            // reversed Z (Camera::clip_transform_reversed): nearer is greater
            depth_compare: Some(wgpu::CompareFunction::Greater),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: wgpu::TextureFormat::R32Uint,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The full WGSL of both passes.
pub fn wgsl() -> String {
    shader_source(&[COMMON, super::gpu_shared::RESOLVE_WGSL, HW_RASTER])
}

struct Frame {
    width: u32,
    height: u32,
    id_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    hits: wgpu::Buffer,
    raster_bg: wgpu::BindGroup,
    resolve_bg: wgpu::BindGroup,
}

pub struct HwRasterRenderer {
    ctx: &'static GpuContext,
    n_tris: u32,
    cull: Cull,
    plan: Option<StagePlan>,
    module: wgpu::ShaderModule,
    vertices: wgpu::Buffer,
    /// The raster pipeline of `cull` (index 0: none, 1: back).
    raster: [Option<wgpu::RenderPipeline>; 2],
    resolve: wgpu::ComputePipeline,
    params: wgpu::Buffer,
    counters: wgpu::Buffer,
    timer: GpuTimer,
    frame: Option<Frame>,
    upload_ms: f64,
    /// Counters of the last `render`.
    pub last_stats: HwStats,
    /// Per timed run of the last `time`: (raster pass, resolve pass) GPU milliseconds
    /// (empty where the adapter has no timestamps).
    pub last_pass_ms: Vec<(f64, f64)>,
}

impl HwRasterRenderer {
    /// Plan off: no culling.
    pub fn new(scene: &Scene) -> Result<HwRasterRenderer> {
        Self::with_cull(scene, Cull::None)
    }

    pub fn with_cull(scene: &Scene, cull: Cull) -> Result<HwRasterRenderer> {
        let ctx = GpuContext::shared()?;
        let device = &ctx.device;
        let tris = scene.triangles();
        let n_tris = tris.len() as u32;
        if tris.len() as u64 * 3 > u32::MAX as u64 {
            bail!(
                "hw-raster: {} triangles are more vertices than one draw can index",
                tris.len()
            );
        }

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("hw-raster"),
            source: wgpu::ShaderSource::Wgsl(wgsl().into()),
        });
        let raster = raster_pipeline(device, &module, cull);
        let resolve = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("hw-raster resolve"),
            layout: None,
            module: &module,
            entry_point: Some("resolve_main"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!(
                "hw-raster: pipeline creation failed on {}: {e}",
                ctx.info.name
            );
        }

        let t0 = Instant::now();
        let vertices = buffers::storage_init(
            ctx,
            "hw-raster vertices",
            bytemuck::cast_slice(&tris.v),
            wgpu::BufferUsages::VERTEX,
        )?;
        ctx.queue.submit([]);
        ctx.wait()?;
        let upload_ms = t0.elapsed().as_secs_f64() * 1e3;
        let params = buffers::uniform::<HwParams>(ctx, "hw-raster params");
        let counters = buffers::storage(
            ctx,
            "hw-raster counters",
            16,
            wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        )?;
        Ok(HwRasterRenderer {
            ctx,
            n_tris,
            cull,
            plan: None,
            raster: {
                let mut r = [None, None];
                r[cull_slot(cull)] = Some(raster);
                r
            },
            module,
            vertices,
            resolve,
            params,
            counters,
            timer: GpuTimer::new(ctx, 2),
            frame: None,
            upload_ms,
            last_stats: HwStats::default(),
            last_pass_ms: Vec::new(),
        })
    }

    fn prepare_frame(&mut self, cam: &Camera) -> Result<()> {
        // reversed Z: z = c1 + c2 / w, so 1/w = (z - c1) / c2
        let (c1, c2) = cam.reversed_depth();
        let p = HwParams {
            view_proj: cam.clip_transform_reversed().m.to_cols_array(),
            rg: cam.raygen(),
            depth_a: (-c1) as f32,
            depth_b: c2 as f32,
            n_tris: self.n_tris,
            pad: 0,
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
        let (w, h) = (cam.width, cam.height);
        let max_tex = self.ctx.limits.max_texture_dimension_2d;
        if w > max_tex || h > max_tex {
            bail!(
                "hw-raster: {w}x{h} is larger than the adapter's 2D texture limit {max_tex} on {}",
                self.ctx.info.name
            );
        }
        let max_wg = self.ctx.limits.max_compute_workgroups_per_dimension;
        if w.div_ceil(8) > max_wg || h.div_ceil(8) > max_wg {
            bail!(
                "hw-raster: {w}x{h} needs more than {max_wg} workgroups per dimension on {}",
                self.ctx.info.name
            );
        }
        let device = &self.ctx.device;
        let texture = |label: &str, format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
        };
        let id_view =
            texture("hw-raster ids", wgpu::TextureFormat::R32Uint).create_view(&Default::default());
        let depth_view = texture("hw-raster depth", wgpu::TextureFormat::Depth32Float)
            .create_view(&Default::default());
        let hits = buffers::storage(
            self.ctx,
            "hw-raster hits",
            w as u64 * h as u64 * 16,
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let raster_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("hw-raster"),
            layout: &self.raster_pipeline().get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: self.params.as_entire_binding(),
            }],
        });
        let resolve_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("hw-raster resolve"),
            layout: &self.resolve.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: self.vertices.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&id_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&depth_view),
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
            width: w,
            height: h,
            id_view,
            depth_view,
            hits,
            raster_bg,
            resolve_bg,
        });
        Ok(())
    }

    /// One frame: clear the counters, the raster pass, the resolve pass (each with its
    /// timestamp pair when `timed`), the timestamp resolve.
    fn encode(&self, timed: bool) -> wgpu::CommandBuffer {
        let f = self.frame.as_ref().expect("prepare_frame first");
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("hw-raster"),
            });
        enc.clear_buffer(&self.counters, 0, None);
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("hw-raster"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &f.id_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: HitBuffer::NONE as f64,
                            g: 0.0,
                            b: 0.0,
                            a: 0.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &f.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: if timed {
                    self.timer.render_writes(0)
                } else {
                    None
                },
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(self.raster_pipeline());
            pass.set_bind_group(0, &f.raster_bg, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.draw(0..3 * self.n_tris, 0..1);
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("hw-raster resolve"),
                timestamp_writes: if timed {
                    self.timer.compute_writes(1)
                } else {
                    None
                },
            });
            pass.set_pipeline(&self.resolve);
            pass.set_bind_group(0, &f.resolve_bg, &[]);
            pass.dispatch_workgroups(f.width.div_ceil(8), f.height.div_ceil(8), 1);
        }
        if timed {
            self.timer.resolve(&mut enc);
        }
        enc.finish()
    }

    fn raster_pipeline(&self) -> &wgpu::RenderPipeline {
        self.raster[cull_slot(self.cull)]
            .as_ref()
            .expect("the pipeline of the cull mode in use is built")
    }

    /// The cull mode of the pipeline in use.
    pub fn cull(&self) -> Cull {
        self.cull
    }

    fn read_stats(&mut self) -> Result<HwStats> {
        let c = buffers::read_back(self.ctx, &self.counters, 12)?;
        let c: &[u32] = bytemuck::cast_slice(&c);
        self.last_stats = HwStats {
            covered: c[0],
            ray_fallbacks: c[1],
            parallel: c[2],
        };
        Ok(self.last_stats)
    }

    /// Median raster and resolve milliseconds of the last `time` (None without
    /// timestamps or before any timing).
    pub fn median_pass_ms(&self) -> Option<(f64, f64)> {
        if self.last_pass_ms.is_empty() {
            return None;
        }
        let med = |mut v: Vec<f64>| {
            v.sort_by(|a, b| a.total_cmp(b));
            v[v.len() / 2]
        };
        Some((
            med(self.last_pass_ms.iter().map(|p| p.0).collect()),
            med(self.last_pass_ms.iter().map(|p| p.1).collect()),
        ))
    }
}

impl Renderer for HwRasterRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        self.prepare_frame(cam)?;
        self.ctx.queue.submit([self.encode(false)]);
        let f = self.frame.as_ref().unwrap();
        let bytes = buffers::read_back(self.ctx, &f.hits, f.width as u64 * f.height as u64 * 16)?;
        let hb =
            super::gpu_shared::hits_to_buffer(cam.width, cam.height, bytemuck::cast_slice(&bytes));
        self.read_stats()?;
        Ok(hb)
    }

    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.prepare_frame(cam)?;
        let ft = time_frames(self.ctx, &self.timer, 2, warmup, reps, |t| {
            Ok(self.encode(t))
        })?;
        self.last_pass_ms = ft.per_pass_ms.iter().map(|p| (p[0], p[1])).collect();
        Ok(ft.timings)
    }

    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        // Never culls for a plan (see the module notes): the result would not be the
        // same bits at silhouettes. The machinery below serves `with_cull` pipelines.
        let cull = Cull::None;
        if self.raster[cull_slot(cull)].is_none() {
            let device = &self.ctx.device;
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let p = raster_pipeline(device, &self.module, cull);
            if let Some(e) = pollster::block_on(scope.pop()) {
                bail!(
                    "hw-raster: pipeline creation failed on {}: {e}",
                    self.ctx.info.name
                );
            }
            self.raster[cull_slot(cull)] = Some(p);
        }
        if cull != self.cull {
            // The raster bind group was made from the other pipeline's layout.
            self.frame = None;
        }
        self.cull = cull;
        self.plan = plan.cloned();
        Ok(())
    }

    fn plan_use(&self) -> crate::plan::PlanUse {
        let stages = RasterStages {
            cull: self.cull,
            frustum: super::setup::FrustumTest::Clip,
        };
        let allowed = self.plan.as_ref().is_some_and(|p| p.cull_allowed.value);
        crate::plan::PlanUse {
            plan_on: self.plan.is_some(),
            applies: false,
            skipped: stages.skipped(self.plan.as_ref()),
            culling: self.cull == Cull::Back,
            note: format!(
                "clipping is the hardware's own{}",
                if allowed {
                    "; culling allowed by the plan but not applied: the hardware's snapped silhouettes and interpolated depth can let a back face win a pixel"
                } else {
                    ""
                }
            ),
            ..Default::default()
        }
    }

    fn build_info(&self) -> BuildInfo {
        let passes = match self.median_pass_ms() {
            Some((r, s)) => {
                format!("last timing, medians: raster pass {r:.4} ms, resolve pass {s:.4} ms")
            }
            None => "no timing yet".into(),
        };
        BuildInfo {
            upload_ms: self.upload_ms,
            notes: format!(
                "wgpu render pipeline: non-indexed vertex stream, id = vertex_index/3 (flat), Depth32Float reversed-Z Greater (equal depth: first drawn = lower id), R32Uint id target, back-face culling {}; compute resolve of t/u/v from the pixel ray (8x8); render_ms = raster + resolve; {passes}; last render: {} covered, {} ray fallbacks; {}",
                if self.cull == Cull::Back { "on" } else { "off" },
                self.last_stats.covered,
                self.last_stats.ray_fallbacks,
                self.ctx.describe()
            ) + "; " + &self.plan_use().summary(),
            ..Default::default()
        }
    }
}
