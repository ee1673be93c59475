//! The one list of methods: stable names, and how each is prepared for a scene and run.
//! The CLI, the tests, the benches and the report all go through this list, so adding a
//! method is one place.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{RayBuffer, Traced};
use crate::scene::Scene;
use accel::intersect::{Isect, Query};
use accel::{BuildStats, StructureKind};
use anyhow::Result;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Intel Embree 4, robust flag: the reference.
    Embree,
    /// CPU ray casting over an `accel` structure, f32, with the chosen triangle test
    /// (`cpu-cast:<structure>` or `cpu-cast:<structure>+watertight`).
    CpuCast(StructureKind, Isect),
    /// CPU brute force in f64 throughout: the independent oracle.
    CpuCastBruteF64,
    /// The same oracle over a BVH with a conservative f64 traversal
    /// (`accel::bvh_f64`): the same bits as `CpuCastBruteF64`, fast enough for
    /// full-size images of large meshes.
    CpuCastBvhF64,
    /// CPU software rasterizer (tiles over rayon), `raster::cpu`.
    CpuRaster,
    /// GPU rasterizer, one invocation per triangle, exact via atomics, `raster::gpu_triangle`.
    GpuRasterTriangle,
    /// GPU ray casting (WGSL compute, one thread per pixel) over a flat structure, with
    /// the chosen triangle test (`gpu-cast:<structure>[+watertight]`).
    GpuCast(StructureKind, Isect),
    /// The GPU's own rasterizer (wgpu render pipeline) plus a resolve pass, `raster::hw`.
    HwRaster,
    /// Laine–Karras style tiled rasterizer in WGSL compute (setup, bin, coarse, fine),
    /// `raster::tiled`.
    GpuRasterTiled,
    /// Picks the method predicted fastest for the scene and view (`auto`).
    Auto,
}

impl Method {
    /// Every registered method, in report order.
    pub fn all() -> Vec<Method> {
        let mut v = vec![
            Method::Embree,
            Method::CpuCastBruteF64,
            Method::CpuCastBvhF64,
        ];
        for isect in Isect::ALL {
            v.extend(
                StructureKind::ALL
                    .iter()
                    .map(|&k| Method::CpuCast(k, isect)),
            );
        }
        v.push(Method::CpuRaster);
        v.push(Method::GpuRasterTriangle);
        for isect in Isect::ALL {
            v.extend(
                crate::gpu::cast::STRUCTURES
                    .iter()
                    .map(|&k| Method::GpuCast(k, isect)),
            );
        }
        v.push(Method::HwRaster);
        v.push(Method::GpuRasterTiled);
        v.push(Method::Auto);
        v
    }

    pub fn name(&self) -> String {
        match self {
            Method::Embree => "embree".into(),
            Method::CpuCast(k, i) => format!("cpu-cast:{}{}", k.name(), i.suffix()),
            Method::CpuCastBruteF64 => "cpu-cast:brute-f64".into(),
            Method::CpuCastBvhF64 => "cpu-cast:bvh-f64".into(),
            Method::CpuRaster => "cpu-raster".into(),
            Method::GpuRasterTriangle => "gpu-raster-triangle".into(),
            Method::GpuCast(k, i) => format!("gpu-cast:{}{}", k.name(), i.suffix()),
            Method::HwRaster => "hw-raster".into(),
            Method::GpuRasterTiled => "gpu-raster-tiled".into(),
            Method::Auto => "auto".into(),
        }
    }

    pub fn parse(s: &str) -> Result<Method> {
        Method::all()
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown method '{s}'; the methods are: {}",
                    Method::all()
                        .iter()
                        .map(|m| m.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    }

    /// The references: Embree and the two forms of the f64 oracle. They run every
    /// stage (no plan), and `auto` never picks them.
    pub fn is_reference(&self) -> bool {
        matches!(
            self,
            Method::Embree | Method::CpuCastBruteF64 | Method::CpuCastBvhF64
        )
    }

    /// Whether the method runs on the GPU (and so needs an adapter). `auto` runs on
    /// the GPU exactly when it picks among GPU methods: when a non-CPU-emulated adapter
    /// exists (`auto::uses_gpu`, which opens the shared GPU context).
    pub fn is_gpu(&self) -> bool {
        match self {
            Method::Auto => crate::auto::uses_gpu(),
            _ => matches!(
                self,
                Method::GpuCast(..)
                    | Method::HwRaster
                    | Method::GpuRasterTriangle
                    | Method::GpuRasterTiled
            ),
        }
    }

    /// Whether the method draws the camera's view only and cannot trace a ray buffer:
    /// the rasterizers, and `auto` (which picks among them by a primary-ray cost model).
    /// [`Renderer::trace`] of such a method is an error.
    pub fn serves_primary_only(&self) -> bool {
        matches!(
            self,
            Method::CpuRaster
                | Method::GpuRasterTriangle
                | Method::HwRaster
                | Method::GpuRasterTiled
                | Method::Auto
        )
    }

    /// Builds what the method needs for `scene` (structure, GPU buffers).
    pub fn prepare(&self, scene: &Scene) -> Result<Box<dyn Renderer>> {
        Ok(match *self {
            Method::Embree => Box::new(EmbreeRenderer::new(scene)?),
            Method::CpuCast(kind, isect) => {
                let tris = scene.triangles();
                let t0 = Instant::now();
                let accel = accel::registry::build(kind, &tris);
                let wall_build_ms = t0.elapsed().as_secs_f64() * 1e3;
                Box::new(CpuCastRenderer {
                    tris,
                    accel,
                    isect,
                    wall_build_ms,
                })
            }
            Method::CpuCastBruteF64 => Box::new(BruteF64Renderer {
                tris: scene.triangles(),
            }),
            Method::CpuCastBvhF64 => {
                let tris = scene.triangles();
                let bvh = accel::bvh_f64::BvhF64::build(&tris);
                Box::new(BvhF64Renderer { tris, bvh })
            }
            Method::CpuRaster => Box::new(crate::raster::cpu::CpuRasterRenderer::new(scene)),
            Method::GpuRasterTriangle => Box::new(
                crate::raster::gpu_triangle::GpuTriangleRenderer::new(scene)?,
            ),
            Method::GpuCast(kind, isect) => {
                Box::new(crate::gpu::cast::GpuCastRenderer::new(scene, kind, isect)?)
            }
            Method::HwRaster => Box::new(crate::raster::hw::HwRasterRenderer::new(scene)?),
            Method::GpuRasterTiled => Box::new(crate::raster::tiled::TiledRenderer::new(scene)?),
            Method::Auto => Box::new(crate::auto::AutoRenderer::new(scene)?),
        })
    }

    /// [`Method::prepare`] with the stage plan of the scene and the view to render first
    /// (`None`: plan off, every stage). Applies the scene-level decision (a ray caster
    /// below the structure threshold builds no structure, [`crate::plan::PlannedCast`])
    /// and then [`Renderer::set_plan`]. See [`crate::plan`] for the flow.
    pub fn prepare_with(
        &self,
        scene: &Scene,
        plan: Option<&crate::analysis::StagePlan>,
    ) -> Result<Box<dyn Renderer>> {
        let name = self.name();
        let mut r: Box<dyn Renderer> = if let Some(fallback) = crate::plan::brute_fallback(*self) {
            Box::new(crate::plan::PlannedCast::new(scene, *self, fallback, plan)?)
        } else if self.is_reference() {
            Box::new(crate::plan::NoPlan::new(
                self.prepare(scene)?,
                "a reference runs every stage",
            ))
        } else if name.contains("-cast:") {
            Box::new(crate::plan::NoPlan::new(
                self.prepare(scene)?,
                "brute force builds no structure, and a ray caster clips and culls nothing",
            ))
        } else {
            self.prepare(scene)?
        };
        r.set_plan(plan)?;
        Ok(r)
    }
}

/// How the render time was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Clock {
    /// `std::time::Instant` around the whole render on the CPU.
    Wall,
    /// GPU timestamp queries around the dispatch/draw (wall times are kept too).
    GpuTimestamp,
    /// Wall clock around submit and wait (the adapter has no timestamp queries).
    WallSubmitWait,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Timings {
    pub clock: Clock,
    /// Per timed run, milliseconds of the render alone (GPU time where `clock` says so).
    pub render_ms: Vec<f64>,
    /// Per timed run, wall milliseconds (submit to completion for GPU methods).
    pub wall_ms: Vec<f64>,
    /// GPU methods: the median SM clock (MHz) over the kept samples, where NVML reads
    /// it (`gpu::clock`); `None` elsewhere.
    pub gpu_clock_mhz: Option<f64>,
    /// Samples discarded because the SM clock was low, and taken again.
    pub discarded_samples: usize,
    /// How the GPU clock was checked: "nvml", "calibrated (...)", "clock not read (...)";
    /// "cpu" for CPU methods.
    pub clock_check: String,
}

impl Timings {
    /// Wall-clock timings of a CPU method.
    pub fn cpu_wall(ms: Vec<f64>) -> Timings {
        Timings {
            clock: Clock::Wall,
            render_ms: ms.clone(),
            wall_ms: ms,
            gpu_clock_mhz: None,
            discarded_samples: 0,
            clock_check: "cpu".into(),
        }
    }
}

/// Build (structure, upload) information of a prepared method.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BuildInfo {
    /// Structure build time (0 where there is none).
    pub build_ms: f64,
    /// Upload to the GPU (0 for CPU methods).
    pub upload_ms: f64,
    /// Bytes of the structure (nodes and references; triangles excluded).
    pub structure_bytes: usize,
    pub stats: Option<BuildStatsJson>,
    /// Free text: what was built with which parameters.
    pub notes: String,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BuildStatsJson {
    pub nodes: usize,
    pub leaves: usize,
    pub max_leaf_depth: u32,
    pub mean_leaf_depth: f64,
    pub mean_prims_per_leaf: f64,
    pub references: usize,
    pub bytes: usize,
    pub sah_cost: f64,
}

impl From<&BuildStats> for BuildStatsJson {
    fn from(s: &BuildStats) -> Self {
        BuildStatsJson {
            nodes: s.nodes,
            leaves: s.leaves,
            max_leaf_depth: s.max_leaf_depth,
            mean_leaf_depth: s.mean_leaf_depth,
            mean_prims_per_leaf: s.mean_prims_per_leaf,
            references: s.references,
            bytes: s.bytes,
            sah_cost: s.sah_cost,
        }
    }
}

/// A method prepared for one scene.
pub trait Renderer {
    /// Renders one frame and returns its HitBuffer.
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer>;
    /// Times `reps` renders after `warmup` untimed ones. GPU methods override this to
    /// time without reading the HitBuffer back.
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        for _ in 0..warmup {
            self.render(cam)?;
        }
        let mut ms = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t0 = Instant::now();
            std::hint::black_box(self.render(cam)?);
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Timings::cpu_wall(ms))
    }
    /// Traces a ray buffer: closest hit (a HitBuffer of `rays x 1`) or any hit (a bit
    /// per ray). Rays that are not [`valid`](crate::rays::RayEntry::is_valid) are misses.
    /// Ray casters and Embree implement it; the default is the error of a method that
    /// serves primary rays only ([`Method::serves_primary_only`]).
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        let _ = (rays, query);
        anyhow::bail!(
            "this method serves primary rays only (it rasterizes the camera's view); trace ray buffers with a ray caster or embree"
        )
    }
    /// Times `reps` traces of `rays` after `warmup` untimed ones, with the contract of
    /// [`Renderer::time`] (GPU methods: timestamps, no read-back).
    fn time_trace(
        &mut self,
        rays: &RayBuffer,
        query: Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        for _ in 0..warmup {
            self.trace(rays, query)?;
        }
        let mut ms = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t0 = Instant::now();
            std::hint::black_box(self.trace(rays, query)?);
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Timings::cpu_wall(ms))
    }
    fn build_info(&self) -> BuildInfo;
    /// Takes the stage plan for the frames that follow (`None`: plan off, every stage).
    /// Called outside timing, once per view; it may build pipelines or a structure. The
    /// default ignores the plan: the renderer has no stage a plan can leave out.
    fn set_plan(&mut self, plan: Option<&crate::analysis::StagePlan>) -> Result<()> {
        let _ = plan;
        Ok(())
    }
    /// What the plan changed in the last frame (see [`crate::plan::PlanUse`]).
    fn plan_use(&self) -> crate::plan::PlanUse {
        crate::plan::PlanUse::not_applicable(false, "this renderer runs every stage")
    }
}

struct EmbreeRenderer {
    scene: crate::embree::EmbreeScene,
}

impl EmbreeRenderer {
    fn new(scene: &Scene) -> Result<Self> {
        Ok(EmbreeRenderer {
            scene: crate::embree::EmbreeScene::new(scene, true)?,
        })
    }
}

impl Renderer for EmbreeRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        Ok(self.scene.render(cam))
    }
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        Ok(self.scene.trace(rays, query))
    }
    fn build_info(&self) -> BuildInfo {
        BuildInfo {
            build_ms: self.scene.build_ms,
            notes: "Embree 4 BVH, RTC_SCENE_FLAG_ROBUST, rtcIntersect1 per pixel (rtcOccluded1 for any-hit rays)".into(),
            ..Default::default()
        }
    }
}

struct CpuCastRenderer {
    tris: accel::Triangles,
    accel: Box<dyn accel::Accel>,
    isect: Isect,
    wall_build_ms: f64,
}

impl Renderer for CpuCastRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        Ok(crate::cpu_cast::cast_with(
            cam,
            self.accel.as_ref(),
            &self.tris,
            self.isect,
        ))
    }
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        let (accel, tris, isect) = (self.accel.as_ref(), &self.tris, self.isect);
        Ok(crate::rays::trace_cpu(rays, query, |r| {
            accel.trace(tris, r, isect, query)
        }))
    }
    fn build_info(&self) -> BuildInfo {
        let s = self.accel.stats();
        let has_tree = self.accel.kind() != StructureKind::Brute;
        BuildInfo {
            build_ms: if s.build_ms > 0.0 {
                s.build_ms
            } else if has_tree {
                self.wall_build_ms
            } else {
                0.0
            },
            upload_ms: 0.0,
            structure_bytes: s.bytes,
            stats: has_tree.then(|| s.into()),
            notes: match (self.isect, self.accel.kind()) {
                (Isect::MollerTrumbore, k) => format!("{} with default parameters, Möller–Trumbore", k.name()),
                (Isect::Watertight, StructureKind::BvhObvhs) => "obvhs tree, our conservative traversal (Ize 2013 box test), watertight triangle test (Woop et al. 2013)".into(),
                (Isect::Watertight, k) => format!("{} with default parameters, watertight triangle test (Woop et al. 2013)", k.name()),
            },
        }
    }
}

struct BruteF64Renderer {
    tris: accel::Triangles,
}

impl Renderer for BruteF64Renderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        let tris = &self.tris;
        Ok(crate::cpu_cast::cast_rows(cam, |r| {
            crate::cpu_cast::brute_f64(tris, r)
        }))
    }
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        let tris = &self.tris;
        Ok(crate::rays::trace_cpu(rays, query, |r| match query {
            Query::Closest => crate::cpu_cast::brute_f64(tris, r),
            Query::Any => crate::cpu_cast::brute_f64_any(tris, r),
        }))
    }
    fn build_info(&self) -> BuildInfo {
        BuildInfo {
            notes: "every triangle tested per ray in f64".into(),
            ..Default::default()
        }
    }
}

struct BvhF64Renderer {
    tris: accel::Triangles,
    bvh: accel::bvh_f64::BvhF64,
}

impl Renderer for BvhF64Renderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        let (tris, bvh) = (&self.tris, &self.bvh);
        Ok(crate::cpu_cast::cast_rows(cam, |r| bvh.intersect(tris, r)))
    }
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        let (tris, bvh) = (&self.tris, &self.bvh);
        Ok(crate::rays::trace_cpu(rays, query, |r| match query {
            Query::Closest => bvh.intersect(tris, r),
            Query::Any => {
                let (t_min, t_max) = accel::oracle::range_f64(r);
                if bvh.any_hit_in(tris, r, t_min, t_max) {
                    // the closest hit, so the answer carries a triangle like brute-f64's
                    bvh.intersect(tris, r)
                } else {
                    accel::Hit::NONE
                }
            }
        }))
    }
    fn build_info(&self) -> BuildInfo {
        let s = self.bvh.stats();
        BuildInfo {
            build_ms: s.build_ms,
            structure_bytes: s.bytes,
            stats: Some(s.into()),
            notes: "obvhs PLOC BVH2, boxes recomputed and padded in f64, conservative f64 traversal; the f64 test of brute-f64 (same bits)".into(),
            ..Default::default()
        }
    }
}
