//! The one list of methods: stable names, and how each is prepared for a scene and run.
//! The CLI, the tests, the benches and the report all go through this list, so adding a
//! method is one place.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{RayBuffer, Traced};
use crate::scene::Scene;
use accel::intersect::{Isect, Query};
use accel::StructureKind;
use anyhow::Result;
use std::time::Instant;

pub use crate::method::Method;
pub use crate::renderer::{BuildInfo, BuildStatsJson, Clock, PlanUse, Renderer, Timings};

impl Method {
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
            Method::GpuCastBvhGpuBuild => Box::new(crate::gpu::build::renderer(scene)?),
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
