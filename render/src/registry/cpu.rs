//! The renderers the registry builds itself: Embree (the reference), the CPU ray
//! casters over `accel` structures, and the f64 oracle in its two forms.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{RayBuffer, Traced};
use crate::renderer::{BuildInfo, Renderer};
use crate::scene::Scene;
use accel::intersect::{Isect, Query};
use accel::StructureKind;
use anyhow::Result;
use std::time::Instant;

pub struct EmbreeRenderer {
    scene: crate::embree::EmbreeScene,
}

impl EmbreeRenderer {
    pub fn new(scene: &Scene) -> Result<Self> {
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

pub struct CpuCastRenderer {
    tris: accel::Triangles,
    accel: Box<dyn accel::Accel>,
    isect: Isect,
    wall_build_ms: f64,
}

impl CpuCastRenderer {
    /// Builds `kind` over the scene's triangles (timed on the wall clock where the
    /// structure does not time itself).
    pub fn new(scene: &Scene, kind: StructureKind, isect: Isect) -> CpuCastRenderer {
        let tris = scene.triangles();
        let t0 = Instant::now();
        let accel = accel::registry::build(kind, &tris);
        let wall_build_ms = t0.elapsed().as_secs_f64() * 1e3;
        CpuCastRenderer {
            tris,
            accel,
            isect,
            wall_build_ms,
        }
    }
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
        if accel.packet_rays() > 1 {
            return Ok(crate::rays::trace_cpu_grouped(
                rays,
                query,
                accel.packet_rays(),
                |r, out| accel.trace_many(tris, r, isect, query, out),
            ));
        }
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
                (isect, StructureKind::Bvh8Packet) => format!(
                    "the bvh8 tree traversed by packets of 64 rays (8x8 pixel tiles; 64 consecutive rays of a ray buffer), {}",
                    match isect {
                        Isect::MollerTrumbore => "Möller–Trumbore",
                        Isect::Watertight => "watertight triangle test (Woop et al. 2013)",
                    }
                ),
                (Isect::MollerTrumbore, k) => format!("{} with default parameters, Möller–Trumbore", k.name()),
                (Isect::Watertight, StructureKind::BvhObvhs) => "obvhs tree, our conservative traversal (Ize 2013 box test), watertight triangle test (Woop et al. 2013)".into(),
                (Isect::Watertight, k) => format!("{} with default parameters, watertight triangle test (Woop et al. 2013)", k.name()),
            },
        }
    }
}

pub struct BruteF64Renderer {
    tris: accel::Triangles,
}

impl BruteF64Renderer {
    pub fn new(scene: &Scene) -> BruteF64Renderer {
        BruteF64Renderer {
            tris: scene.triangles(),
        }
    }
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

pub struct BvhF64Renderer {
    tris: accel::Triangles,
    bvh: accel::bvh_f64::BvhF64,
}

impl BvhF64Renderer {
    pub fn new(scene: &Scene) -> BvhF64Renderer {
        let tris = scene.triangles();
        let bvh = accel::bvh_f64::BvhF64::build(&tris);
        BvhF64Renderer { tris, bvh }
    }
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
