//! The reference renderer: Intel Embree 4, one scene with the robust flag, one
//! `rtcIntersect1` per ray (the same rays as every other ray caster), and `rtcOccluded1`
//! for any-hit queries.
//!
//! Written on the raw `embree4-sys` bindings: `embree4-rs` 0.0.16 keeps the scene handle
//! private and has no occlusion query. The device, scene and geometry calls are the ones
//! `embree4-rs` makes, with each error read back with `rtcGetDeviceError`.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{Occlusion, RayBuffer, Traced};
use crate::scene::Scene;
use accel::intersect::Query;
use anyhow::{bail, Result};
use embree4_sys as sys;
use rayon::prelude::*;
use std::ptr::null_mut;

/// `RTCRayHit` as Embree wants it: 16-byte aligned, with room after it. The bindings
/// come from Embree 4.2's headers, but the library is 4.4, whose `RTCHit` also holds
/// `instPrimID` (instance arrays): it writes 4 bytes past the 4.2 struct, which
/// corrupted the caller's stack before this padding.
#[repr(C, align(16))]
struct RayHit {
    rh: sys::RTCRayHit,
    _spare: [u32; 8],
}

/// `RTCRay`, 16-byte aligned as `rtcOccluded1` requires.
#[repr(C, align(16))]
struct Ray16(sys::RTCRay);

/// A committed Embree scene, ready for rays.
pub struct EmbreeScene {
    device: sys::RTCDevice,
    scene: sys::RTCScene,
    pub build_ms: f64,
}

// A committed scene is read-only; Embree's ray queries are thread-safe on it.
unsafe impl Send for EmbreeScene {}
unsafe impl Sync for EmbreeScene {}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        unsafe {
            if !self.scene.is_null() {
                sys::rtcReleaseScene(self.scene);
            }
            sys::rtcReleaseDevice(self.device);
        }
    }
}

fn check(device: sys::RTCDevice, what: &str) -> Result<()> {
    let e = unsafe { sys::rtcGetDeviceError(device) };
    if e != sys::RTCError::NONE {
        bail!("Embree: {what}: {e:?}");
    }
    Ok(())
}

impl EmbreeScene {
    /// Builds the Embree scene. `robust` sets `RTC_SCENE_FLAG_ROBUST` (the reference
    /// always uses it; the stress report also shows the default mode).
    pub fn new(scene: &Scene, robust: bool) -> Result<EmbreeScene> {
        let t0 = std::time::Instant::now();
        let device = unsafe { sys::rtcNewDevice(null_mut()) };
        if device.is_null() {
            bail!("Embree: cannot create a device (is libembree4 installed? run scripts/setup.sh)");
        }
        // From here on, Drop releases what was made.
        let mut es = EmbreeScene {
            device,
            scene: null_mut(),
            build_ms: 0.0,
        };
        es.scene = unsafe { sys::rtcNewScene(device) };
        if es.scene.is_null() {
            check(device, "cannot create a scene")?;
            bail!("Embree: cannot create a scene");
        }
        if robust {
            unsafe { sys::rtcSetSceneFlags(es.scene, sys::RTCSceneFlags::ROBUST) };
            check(device, "cannot set the robust flag")?;
        }
        let geom = unsafe { sys::rtcNewGeometry(device, sys::RTCGeometryType::TRIANGLE) };
        if geom.is_null() {
            check(device, "cannot create the triangle mesh")?;
            bail!("Embree: cannot create the triangle mesh");
        }
        let fill = || -> Result<()> {
            let vb = unsafe {
                sys::rtcSetNewGeometryBuffer(
                    geom,
                    sys::RTCBufferType::VERTEX,
                    0,
                    sys::RTCFormat::FLOAT3,
                    12,
                    scene.positions.len(),
                )
            } as *mut [f32; 3];
            check(device, "cannot create the vertex buffer")?;
            if vb.is_null() {
                bail!("Embree: cannot create the vertex buffer");
            }
            let ib = unsafe {
                sys::rtcSetNewGeometryBuffer(
                    geom,
                    sys::RTCBufferType::INDEX,
                    0,
                    sys::RTCFormat::UINT3,
                    12,
                    scene.indices.len(),
                )
            } as *mut [u32; 3];
            check(device, "cannot create the index buffer")?;
            if ib.is_null() {
                bail!("Embree: cannot create the index buffer");
            }
            unsafe {
                std::slice::from_raw_parts_mut(vb, scene.positions.len())
                    .copy_from_slice(&scene.positions);
                std::slice::from_raw_parts_mut(ib, scene.indices.len())
                    .copy_from_slice(&scene.indices);
                sys::rtcCommitGeometry(geom);
            }
            check(device, "cannot commit the triangle mesh")?;
            unsafe { sys::rtcAttachGeometry(es.scene, geom) };
            check(device, "cannot attach the mesh")
        };
        let filled = fill();
        // The scene holds its own reference once attached.
        unsafe { sys::rtcReleaseGeometry(geom) };
        filled?;
        unsafe { sys::rtcCommitScene(es.scene) };
        check(device, "cannot commit the scene")?;
        es.build_ms = t0.elapsed().as_secs_f64() * 1e3;
        Ok(es)
    }

    fn rtc_ray(ray: &accel::Ray) -> sys::RTCRay {
        sys::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            dir_x: ray.dir.x,
            dir_y: ray.dir.y,
            dir_z: ray.dir.z,
            tnear: ray.t_min,
            tfar: ray.t_max,
            ..Default::default()
        }
    }

    /// Closest hit of one ray in its range (`rtcIntersect1`).
    #[inline]
    pub fn intersect(&self, ray: &accel::Ray) -> accel::Hit {
        let mut padded = RayHit {
            rh: sys::RTCRayHit {
                ray: Self::rtc_ray(ray),
                hit: Default::default(),
            },
            _spare: [0; 8],
        };
        unsafe { sys::rtcIntersect1(self.scene, &mut padded.rh, null_mut()) };
        let rh = &padded.rh;
        if rh.hit.geomID != sys::RTC_INVALID_GEOMETRY_ID {
            accel::Hit {
                t: rh.ray.tfar,
                u: rh.hit.u,
                v: rh.hit.v,
                prim: rh.hit.primID,
            }
        } else {
            accel::Hit::NONE
        }
    }

    /// Whether anything lies in the ray's range (`rtcOccluded1`, which sets `tfar` to
    /// `-inf` when it finds a hit).
    #[inline]
    pub fn occluded(&self, ray: &accel::Ray) -> bool {
        let mut r = Ray16(Self::rtc_ray(ray));
        unsafe { sys::rtcOccluded1(self.scene, &mut r.0, null_mut()) };
        r.0.tfar == f32::NEG_INFINITY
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

    /// Every ray of the buffer (invalid rays are misses, not passed to Embree).
    pub fn trace(&self, rays: &RayBuffer, query: Query) -> Traced {
        match query {
            Query::Closest => crate::rays::trace_cpu(rays, query, |r| self.intersect(r)),
            Query::Any => {
                let bits: Vec<bool> = rays
                    .rays
                    .par_iter()
                    .with_min_len(256)
                    .map(|e| e.is_valid() && self.occluded(&e.ray()))
                    .collect();
                Traced::Any(Occlusion::from_bools(bits))
            }
        }
    }
}
