//! The registry: how each [`Method`] is prepared for a scene ([`Method::prepare`]) and
//! wrapped for the stage plan ([`Method::prepare_with`]). The CLI, the tests, the
//! benches and the report all go through it, so adding a method is the `Method` enum
//! ([`crate::method`]) and one arm here.
//!
//! Its files: [`cpu`] (Embree, the CPU casters, the f64 oracle), [`planned`] (the plan
//! wrappers [`PlannedCast`] and [`NoPlan`]) and [`auto`] (the `auto` method).

pub mod auto;
pub mod cpu;
pub mod planned;

use crate::analysis::StagePlan;
use crate::method::Method;
use crate::renderer::Renderer;
use crate::scene::Scene;
use anyhow::Result;

pub use planned::{NoPlan, PlannedCast};

impl Method {
    /// Builds what the method needs for `scene` (structure, GPU buffers).
    pub fn prepare(&self, scene: &Scene) -> Result<Box<dyn Renderer>> {
        Ok(match *self {
            Method::Embree => Box::new(cpu::EmbreeRenderer::new(scene)?),
            Method::CpuCast(kind, isect) => Box::new(cpu::CpuCastRenderer::new(scene, kind, isect)),
            Method::CpuCastBruteF64 => Box::new(cpu::BruteF64Renderer::new(scene)),
            Method::CpuCastBvhF64 => Box::new(cpu::BvhF64Renderer::new(scene)),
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
            Method::Auto => Box::new(auto::AutoRenderer::new(scene)?),
        })
    }

    /// [`Method::prepare`] with the stage plan of the scene and the view to render first
    /// (`None`: plan off, every stage). Applies the scene-level decision (a ray caster
    /// below the structure threshold builds no structure, [`PlannedCast`]) and then
    /// [`Renderer::set_plan`]. See [`crate::plan`] for the flow.
    pub fn prepare_with(
        &self,
        scene: &Scene,
        plan: Option<&StagePlan>,
    ) -> Result<Box<dyn Renderer>> {
        let mut r: Box<dyn Renderer> = if let Some(fallback) = self.brute_fallback() {
            Box::new(PlannedCast::new(scene, *self, fallback, plan)?)
        } else if self.is_reference() {
            Box::new(NoPlan::new(
                self.prepare(scene)?,
                "a reference runs every stage",
            ))
        } else if self.is_brute() {
            Box::new(NoPlan::new(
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
