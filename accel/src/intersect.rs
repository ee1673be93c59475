//! The ray, the hit record and the two intersection tests every structure uses
//! (CPU here, mirrored operation for operation in `render/src/gpu/shaders/common.wgsl`).
//!
//! Hit order is total and independent of traversal order: a hit replaces the current
//! one when its `t` is smaller, or equal with a smaller triangle id. So every structure
//! that finds the same set of candidate hits returns the same bits as brute force.

use crate::geom::{Aabb, Triangles};
use glam::Vec3;

/// A ray `origin + t * dir`, `t` in `(0, t_max)`. `dir` need not be unit length: the
/// cameras use `forward + sx*right + sy*up`, so `t` is the eye-space depth.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
    /// `1 / dir` per component (±inf for zero components).
    pub inv_dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray {
            origin,
            dir,
            inv_dir: Vec3::ONE / dir,
        }
    }
    /// Octant of the direction: bit k set when component k is negative.
    pub fn octant(&self) -> u32 {
        (self.dir.x < 0.0) as u32
            | ((self.dir.y < 0.0) as u32) << 1
            | ((self.dir.z < 0.0) as u32) << 2
    }
}

/// The closest hit found so far. `prim == Hit::NONE_ID` means no hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
}

impl Hit {
    pub const NONE_ID: u32 = u32::MAX;
    pub const NONE: Hit = Hit {
        t: f32::INFINITY,
        u: 0.0,
        v: 0.0,
        prim: Hit::NONE_ID,
    };
    pub fn is_hit(&self) -> bool {
        self.prim != Hit::NONE_ID
    }
    /// The total order of hits: nearer first, then lower triangle id.
    #[inline(always)]
    pub fn better_than(&self, t: f32, prim: u32) -> bool {
        t < self.t || (t == self.t && prim < self.prim)
    }
}

/// `gamma(3)` of Higham / pbrt: bound on the relative rounding error of the slab test.
pub const SLAB_GAMMA3: f32 = 3.0 * (f32::EPSILON * 0.5) / (1.0 - 3.0 * (f32::EPSILON * 0.5));

/// Slab test. Returns the entry distance (clamped to 0) when the ray meets the box
/// within `(0, t_max]`, else `None`. The exit distance is enlarged by `1 + 2*gamma(3)`
/// (Ize 2013 / pbrt) so rounding never rejects a box that holds a hit the triangle test
/// would accept: that is what makes every structure bit-identical to brute force.
///
/// Zero direction components give ±inf in `inv_dir`, which the slab formula handles,
/// except when the origin lies exactly on one of that axis's planes: then `0 * inf` is
/// NaN. That axis then constrains nothing (the ray runs inside the boundary plane, which
/// belongs to the box), so its interval is set to (-inf, inf) by an explicit select on
/// `dir == 0 && (o == min || o == max)` — never by testing for NaN, which GPU compilers
/// may fold away. The WGSL `ray_box` mirrors this.
#[inline(always)]
pub fn ray_box(ray: &Ray, min: Vec3, max: Vec3, t_max: f32) -> Option<f32> {
    let t0 = (min - ray.origin) * ray.inv_dir;
    let t1 = (max - ray.origin) * ray.inv_dir;
    let parallel_on_plane =
        ray.dir.cmpeq(Vec3::ZERO) & (ray.origin.cmpeq(min) | ray.origin.cmpeq(max));
    let tn = Vec3::select(parallel_on_plane, Vec3::NEG_INFINITY, t0.min(t1));
    let tf = Vec3::select(parallel_on_plane, Vec3::INFINITY, t0.max(t1));
    let t_enter = tn.x.max(tn.y).max(tn.z).max(0.0);
    let t_exit = tf.x.min(tf.y).min(tf.z).min(t_max) * (1.0 + 2.0 * SLAB_GAMMA3);
    if t_enter <= t_exit {
        Some(t_enter)
    } else {
        None
    }
}

#[inline(always)]
pub fn ray_aabb(ray: &Ray, b: &Aabb, t_max: f32) -> Option<f32> {
    ray_box(ray, b.min, b.max, t_max)
}

/// Möller–Trumbore, two-sided, in f32 with a fixed order of operations (see the WGSL
/// mirror). Returns `(t, u, v)` for a hit with `t > 0`; `u`, `v` are the barycentric
/// weights of vertices 1 and 2.
#[inline(always)]
pub fn ray_triangle(ray: &Ray, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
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
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, e1);
    let v = dot(ray.dir, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = dot(e2, q) * inv;
    if t > 0.0 && t.is_finite() {
        Some((t, u, v))
    } else {
        None
    }
}

// Written out so the order of operations is fixed and identical to the WGSL code.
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

/// Tests triangle `id` and keeps it in `best` when it is better by the hit order.
#[inline(always)]
pub fn test_triangle(tris: &Triangles, id: u32, ray: &Ray, best: &mut Hit) {
    let [a, b, c] = tris.verts(id as usize);
    if let Some((t, u, v)) = ray_triangle(ray, a, b, c) {
        if best.better_than(t, id) {
            *best = Hit { t, u, v, prim: id };
        }
    }
}
