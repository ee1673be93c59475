//! The reference renderer: Intel Embree 4, one scene with the robust flag, one
//! `rtcIntersect1` per pixel centre (the same rays as every other ray caster).

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::scene::Scene;
use anyhow::{Context, Result};
use embree4_rs::geometry::TriangleMeshGeometry;
use embree4_rs::{CommittedScene, Device, SceneOptions};
use rayon::prelude::*;

/// A committed Embree scene, ready for rays.
pub struct EmbreeScene {
    scene: CommittedScene,
    /// Device, geometry and commit: what the reference renderer pays.
    pub build_ms: f64,
    /// `rtcCommitScene` alone (Embree's BVH build), for `bench build`.
    pub commit_ms: f64,
}

impl EmbreeScene {
    /// Builds the Embree scene. `robust` sets `RTC_SCENE_FLAG_ROBUST` (the reference
    /// always uses it; the stress report also shows the default mode).
    pub fn new(scene: &Scene, robust: bool) -> Result<EmbreeScene> {
        let t0 = std::time::Instant::now();
        let device = Device::try_new(None).context(
            "Embree: cannot create a device (is libembree4 installed? run scripts/setup.sh)",
        )?;
        let flags = if robust {
            embree4_sys::RTCSceneFlags::ROBUST
        } else {
            embree4_sys::RTCSceneFlags::NONE
        };
        let es = embree4_rs::Scene::try_new(
            device,
            SceneOptions {
                flags,
                ..Default::default()
            },
        )
        .context("Embree: cannot create a scene")?;
        let verts: Vec<(f32, f32, f32)> =
            scene.positions.iter().map(|p| (p[0], p[1], p[2])).collect();
        let idx: Vec<(u32, u32, u32)> = scene.indices.iter().map(|f| (f[0], f[1], f[2])).collect();
        let geom = TriangleMeshGeometry::try_new(&es.device, &verts, &idx)
            .context("Embree: cannot create the triangle mesh")?;
        es.attach_geometry(&geom)
            .context("Embree: cannot attach the mesh")?;
        let t_commit = std::time::Instant::now();
        let committed = es.commit().context("Embree: cannot commit the scene")?;
        Ok(EmbreeScene {
            scene: committed,
            build_ms: t0.elapsed().as_secs_f64() * 1e3,
            commit_ms: t_commit.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// Closest hit of one ray: `(prim, t, u, v)`.
    #[inline]
    pub fn intersect(&self, ray: &accel::Ray) -> accel::Hit {
        let r = embree4_sys::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            dir_x: ray.dir.x,
            dir_y: ray.dir.y,
            dir_z: ray.dir.z,
            tnear: 0.0,
            tfar: f32::INFINITY,
            ..Default::default()
        };
        match self.scene.intersect_1(r, None) {
            Ok(Some(h)) => accel::Hit {
                t: h.ray.tfar,
                u: h.hit.u,
                v: h.hit.v,
                prim: h.hit.primID,
            },
            _ => accel::Hit::NONE,
        }
    }

    /// One ray per pixel centre, rows in parallel.
    pub fn render(&self, cam: &Camera) -> HitBuffer {
        let rg = cam.raygen();
        let mut hb = HitBuffer::new(cam.width, cam.height);
        let w = cam.width as usize;
        let rows: Vec<Vec<accel::Hit>> = (0..cam.height)
            .into_par_iter()
            .map(|y| {
                (0..cam.width)
                    .map(|x| self.intersect(&rg.ray(x, y)))
                    .collect()
            })
            .collect();
        for (y, row) in rows.iter().enumerate() {
            for (x, h) in row.iter().enumerate() {
                hb.set(y * w + x, h);
            }
        }
        hb
    }
}
