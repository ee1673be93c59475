//! CPU ray casting: one ray per pixel centre, rows spread over threads with rayon.
//! `cpu-cast:<structure>` uses an `accel` structure in f32; `cpu-cast:brute-f64` is the
//! independent double-precision oracle, `cpu-cast:bvh-f64` the same oracle over a BVH.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use accel::intersect::Isect;
use accel::{Accel, Hit, Triangles};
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

/// Tile side for structures that trace rays in packets: 8x8 pixels, 64 rays.
pub const TILE: u32 = 8;

/// Renders with a function that traces a tile's rays together (row-major within the
/// tile, partial tiles at the right and bottom edges), rows of tiles in parallel.
pub fn cast_tiles(cam: &Camera, f: impl Fn(&[accel::Ray], &mut [Hit]) + Sync) -> HitBuffer {
    let rg = cam.raygen();
    let (w, h) = (cam.width, cam.height);
    let mut hb = HitBuffer::new(w, h);
    let bands: Vec<Vec<(u32, u32, Hit)>> = (0..h.div_ceil(TILE))
        .into_par_iter()
        .map(|ty| {
            let mut band = Vec::with_capacity((w * TILE) as usize);
            let (mut rays, mut px, mut hits) = (Vec::new(), Vec::new(), Vec::new());
            for tx in 0..w.div_ceil(TILE) {
                rays.clear();
                px.clear();
                for y in ty * TILE..((ty + 1) * TILE).min(h) {
                    for x in tx * TILE..((tx + 1) * TILE).min(w) {
                        rays.push(rg.ray(x, y));
                        px.push((x, y));
                    }
                }
                hits.resize(rays.len(), Hit::NONE);
                f(&rays, &mut hits);
                band.extend(px.iter().zip(&hits).map(|(&(x, y), &h)| (x, y, h)));
            }
            band
        })
        .collect();
    for (x, y, h) in bands.iter().flatten() {
        hb.set(*y as usize * w as usize + *x as usize, h);
    }
    hb
}

pub fn cast(cam: &Camera, accel: &dyn Accel, tris: &Triangles) -> HitBuffer {
    cast_rows(cam, |r| accel.intersect(tris, r))
}

/// [`cast`] with the chosen ray/triangle test; in tiles of [`TILE`]x[`TILE`] pixels for
/// a structure that traces packets ([`Accel::packet_rays`]).
pub fn cast_with(cam: &Camera, accel: &dyn Accel, tris: &Triangles, isect: Isect) -> HitBuffer {
    if accel.packet_rays() > 1 {
        let q = accel::intersect::Query::Closest;
        cast_tiles(cam, |rays, out| accel.trace_many(tris, rays, isect, q, out))
    } else {
        cast_rows(cam, |r| accel.intersect_with(tris, r, isect))
    }
}

/// The f64 brute-force oracle for one ray (closest hit, lower id on equal t); see
/// `accel::oracle`, which also holds the test that `cpu-cast:bvh-f64` shares.
pub use accel::oracle::brute_f64;

/// [`brute_f64`] for an any-hit query: a hit (the closest one, so the oracle's answer
/// carries its triangle) when any triangle is hit in the ray's range, else a miss.
pub fn brute_f64_any(tris: &Triangles, ray: &accel::Ray) -> Hit {
    let (t_min, t_max) = accel::oracle::range_f64(ray);
    if accel::oracle::brute_f64_any_in(tris, ray, t_min, t_max) {
        brute_f64(tris, ray)
    } else {
        Hit::NONE
    }
}

/// The worker threads the CPU casters run on (rayon's global pool).
pub fn threads() -> usize {
    rayon::current_num_threads()
}
