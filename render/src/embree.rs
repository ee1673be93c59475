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

/// Embree's `RTCRayHit8` (rtcore_ray.h), which `embree4-sys` 0.0.10 does not bind: eight
/// rays SoA, 32-byte aligned, then the hit with Embree 4.4's `instPrimID` and spare room
/// after it (as for [`RayHit`]).
#[repr(C, align(32))]
struct RayHit8 {
    org: [[f32; 8]; 3],
    tnear: [f32; 8],
    dir: [[f32; 8]; 3],
    time: [f32; 8],
    tfar: [f32; 8],
    mask: [u32; 8],
    id: [u32; 8],
    flags: [u32; 8],
    ng: [[f32; 8]; 3],
    u: [f32; 8],
    v: [f32; 8],
    prim_id: [u32; 8],
    geom_id: [u32; 8],
    inst_id: [u32; 8],
    inst_prim_id: [u32; 8],
    _spare: [u32; 16],
}

/// The lanes of a packet call (`-1` valid, `0` not), 32-byte aligned as Embree wants.
#[repr(C, align(32))]
struct Valid8([i32; 8]);

extern "C" {
    fn rtcIntersect8(
        valid: *const i32,
        scene: sys::RTCScene,
        rayhit: *mut RayHit8,
        args: *mut sys::RTCIntersectArguments,
    );
}

/// A committed Embree scene, ready for rays.
pub struct EmbreeScene {
    device: sys::RTCDevice,
    scene: sys::RTCScene,
    pub build_ms: f64,
    /// `rtcCommitScene` alone (Embree's BVH build), for `bench build`.
    pub commit_ms: f64,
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
            commit_ms: 0.0,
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
        let t_commit = std::time::Instant::now();
        unsafe { sys::rtcCommitScene(es.scene) };
        es.commit_ms = t_commit.elapsed().as_secs_f64() * 1e3;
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

    /// Closest hits of up to 8 rays in one packet call (`rtcIntersect8`, Embree's
    /// packet API; the same scene and flags as [`EmbreeScene::intersect`]). `out[i]` is
    /// ray `i`'s hit; lanes past `rays.len()` are left alone.
    pub fn intersect8(&self, rays: &[accel::Ray], out: &mut [accel::Hit]) {
        assert!(rays.len() <= 8 && out.len() >= rays.len());
        let mut p = RayHit8 {
            org: [[0.0; 8]; 3],
            tnear: [0.0; 8],
            dir: [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 8], [1.0; 8]],
            time: [0.0; 8],
            tfar: [0.0; 8],
            mask: [u32::MAX; 8],
            id: [0; 8],
            flags: [0; 8],
            ng: [[0.0; 8]; 3],
            u: [0.0; 8],
            v: [0.0; 8],
            prim_id: [sys::RTC_INVALID_GEOMETRY_ID; 8],
            geom_id: [sys::RTC_INVALID_GEOMETRY_ID; 8],
            inst_id: [sys::RTC_INVALID_GEOMETRY_ID; 8],
            inst_prim_id: [sys::RTC_INVALID_GEOMETRY_ID; 8],
            _spare: [0; 16],
        };
        let mut valid = Valid8([0; 8]);
        for (i, r) in rays.iter().enumerate() {
            for k in 0..3 {
                p.org[k][i] = r.origin[k];
                p.dir[k][i] = r.dir[k];
            }
            p.tnear[i] = r.t_min;
            p.tfar[i] = r.t_max;
            valid.0[i] = -1;
        }
        // SAFETY: both structs are 32-byte aligned and laid out as Embree 4.4 reads
        // them (with spare room); the scene is committed.
        unsafe { rtcIntersect8(valid.0.as_ptr(), self.scene, &mut p, null_mut()) };
        // `i` is the lane of the packet's arrays as well as the slot of `out`
        #[allow(clippy::needless_range_loop)]
        for i in 0..rays.len() {
            out[i] = if p.geom_id[i] != sys::RTC_INVALID_GEOMETRY_ID {
                accel::Hit {
                    t: p.tfar[i],
                    u: p.u[i],
                    v: p.v[i],
                    prim: p.prim_id[i],
                }
            } else {
                accel::Hit::NONE
            };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::RayBuffer;

    /// `rtcIntersect8` returns `rtcIntersect1`'s hits bit for bit, on camera rays (8
    /// consecutive pixels a packet, the last packet partial) and on rays with a finite
    /// range.
    #[test]
    fn packet_call_equals_single_rays() {
        for name in ["sphere:2000", "knot:3000", "cornell"] {
            let scene = crate::load_scene(name, None).unwrap();
            let es = EmbreeScene::new(&scene, true).unwrap();
            let cam = crate::camera_for(&scene, crate::View::Base, 61, 37);
            let mut rays: Vec<accel::Ray> = RayBuffer::primary(&cam)
                .rays
                .iter()
                .map(|e| e.ray())
                .collect();
            for (i, r) in rays.iter_mut().enumerate() {
                if i % 3 == 0 {
                    r.t_max = 1.5;
                    r.t_min = 0.1;
                }
            }
            let mut hits = 0;
            let mut out = [accel::Hit::NONE; 8];
            for c in rays.chunks(8) {
                es.intersect8(c, &mut out);
                for (r, h) in c.iter().zip(&out) {
                    let one = es.intersect(r);
                    assert_eq!(
                        (h.prim, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()),
                        (one.prim, one.t.to_bits(), one.u.to_bits(), one.v.to_bits()),
                        "{name} {r:?}"
                    );
                    hits += one.is_hit() as usize;
                }
            }
            assert!(hits > 100, "{name}: only {hits} hits");
        }
    }
}
