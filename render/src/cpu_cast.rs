//! CPU ray casting: one ray per pixel centre, rows spread over threads with rayon.
//! `cpu-cast:<structure>` uses an `accel` structure in f32; `cpu-cast:brute-f64` is the
//! independent double-precision oracle.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use accel::intersect::Isect;
use accel::{Accel, Hit, Triangles};
use glam::DVec3;
use rayon::prelude::*;

/// Renders with any per-ray function, rows in parallel.
pub fn cast_rows(cam: &Camera, f: impl Fn(&accel::Ray) -> Hit + Sync) -> HitBuffer {
    let rg = cam.raygen();
    let w = cam.width as usize;
    let mut hb = HitBuffer::new(cam.width, cam.height);
    let rows: Vec<Vec<Hit>> = (0..cam.height)
        .into_par_iter()
        .map(|y| (0..cam.width).map(|x| f(&rg.ray(x, y))).collect())
        .collect();
    for (y, row) in rows.iter().enumerate() {
        for (x, h) in row.iter().enumerate() {
            hb.set(y * w + x, h);
        }
    }
    hb
}

pub fn cast(cam: &Camera, accel: &dyn Accel, tris: &Triangles) -> HitBuffer {
    cast_rows(cam, |r| accel.intersect(tris, r))
}

/// [`cast`] with the chosen ray/triangle test.
pub fn cast_with(cam: &Camera, accel: &dyn Accel, tris: &Triangles, isect: Isect) -> HitBuffer {
    cast_rows(cam, |r| accel.intersect_with(tris, r, isect))
}

/// Möller–Trumbore in f64 throughout (the ray's f32 origin and direction are widened
/// exactly). Returns `(t, u, v)`.
fn ray_triangle_f64(o: DVec3, d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, f64, f64)> {
    let e1 = b - a;
    let e2 = c - a;
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some((t, u, v))
}

/// The f64 brute-force oracle for one ray (closest hit in the ray's range `(t_min,
/// t_max]`, compared in f64, lower id on equal t).
pub fn brute_f64(tris: &Triangles, ray: &accel::Ray) -> Hit {
    brute_f64_trace(tris, ray, false)
}

/// [`brute_f64`] for an any-hit query: the first triangle (in index order) hit in the
/// ray's range.
pub fn brute_f64_any(tris: &Triangles, ray: &accel::Ray) -> Hit {
    brute_f64_trace(tris, ray, true)
}

fn brute_f64_trace(tris: &Triangles, ray: &accel::Ray, any: bool) -> Hit {
    let o = ray.origin.as_dvec3();
    let d = ray.dir.as_dvec3();
    let (t_min, t_max) = (ray.t_min as f64, ray.t_max as f64);
    let mut best: Option<(f64, f64, f64, u32)> = None;
    for i in 0..tris.len() {
        let [a, b, c] = tris.verts(i).map(|p| p.as_dvec3());
        if let Some((t, u, v)) = ray_triangle_f64(o, d, a, b, c) {
            if t > t_min && t <= t_max && best.is_none_or(|bb| t < bb.0) {
                best = Some((t, u, v, i as u32));
                if any {
                    break;
                }
            }
        }
    }
    match best {
        Some((t, u, v, id)) => Hit {
            t: t as f32,
            u: u as f32,
            v: v as f32,
            prim: id,
        },
        None => Hit::NONE,
    }
}

/// The worker threads the CPU casters run on (rayon's global pool).
pub fn threads() -> usize {
    rayon::current_num_threads()
}
