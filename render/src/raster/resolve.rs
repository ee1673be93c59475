//! From "which triangle covers this pixel" to a HitBuffer entry: `t`, `u`, `v` come from
//! the pixel's own ray (`RayGen::ray`) against the *original* triangle, with the very
//! test the ray casters use (`accel::intersect::ray_triangle`), so a rasterizer and a
//! ray caster that agree on the triangle agree on the bits of `t`, `u`, `v`.
//!
//! Where the rasterizer covers a sample that the ray test rejects (the sample lies on or
//! within rounding of an edge, and the two tests round differently), the entry falls
//! back to the ray's intersection with the triangle's *plane*, barycentrics clamped into
//! the triangle, so the buffer stays finite and the hit reads as an edge graze; if even
//! the plane is parallel to the ray, `t = 1 / (1/w)` from the rasterizer's depth.
//! The WGSL `resolve_pixel` in `raster_resolve.wgsl` mirrors this.

use accel::intersect::ray_triangle;
use accel::{Hit, Ray, Triangles};
use glam::Vec3;

/// Möller–Trumbore without its range checks, operations in the order of `ray_triangle`:
/// the ray's intersection with the triangle's plane as `(t, u, v)`, `None` when the ray
/// is parallel to the plane or the values are not finite.
#[inline]
pub fn ray_plane(ray: &Ray, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = cross(ray.dir, e2);
    let det = dot(e1, p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = dot(s, p) * inv;
    let q = cross(s, e1);
    let v = dot(ray.dir, q) * inv;
    let t = dot(e2, q) * inv;
    (t.is_finite() && u.is_finite() && v.is_finite()).then_some((t, u, v))
}

#[inline(always)]
fn cross(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(
        a.y * b.z - a.z * b.y,
        a.z * b.x - a.x * b.z,
        a.x * b.y - a.y * b.x,
    )
}
#[inline(always)]
fn dot(a: Vec3, b: Vec3) -> f32 {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// Barycentrics clamped into the triangle: `u` to [0, 1], then `v` to [0, 1 - u].
#[inline(always)]
pub fn clamp_bary(u: f32, v: f32) -> (f32, f32) {
    let u = u.clamp(0.0, 1.0);
    (u, v.clamp(0.0, 1.0 - u))
}

/// The HitBuffer entry of a pixel whose ray is `ray`, covered by triangle `id` at
/// rasterizer depth `inv_w`. The flag is true when the exact ray test hit (false: the
/// fallback was used).
#[inline]
pub fn resolve_hit(ray: &Ray, tris: &Triangles, id: u32, inv_w: f32) -> (Hit, bool) {
    let [a, b, c] = tris.verts(id as usize);
    if let Some((t, u, v)) = ray_triangle(ray, a, b, c) {
        return (Hit { t, u, v, prim: id }, true);
    }
    let depth_t = if inv_w > 0.0 && (1.0 / inv_w).is_finite() {
        1.0 / inv_w
    } else {
        0.0
    };
    let hit = match ray_plane(ray, a, b, c) {
        Some((t, u, v)) => {
            let (u, v) = clamp_bary(u, v);
            Hit {
                t: if t > 0.0 { t } else { depth_t },
                u,
                v,
                prim: id,
            }
        }
        None => Hit {
            t: depth_t,
            u: 0.0,
            v: 0.0,
            prim: id,
        },
    };
    (hit, false)
}
