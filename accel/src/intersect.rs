//! The ray, the hit record and the two intersection tests every structure uses
//! (CPU here, mirrored operation for operation in `render/src/gpu/shaders/common.wgsl`).
//!
//! Hit order is total and independent of traversal order: a hit replaces the current
//! one when its `t` is smaller, or equal with a smaller triangle id. So every structure
//! that finds the same set of candidate hits returns the same bits as brute force.

use crate::geom::{Aabb, Triangles};
use crate::watertight_error::{gamma, t_error};
use glam::Vec3;

/// A ray `origin + t * dir`; hits count for `t` in `(max(0, t_min), t_max]` (Embree's
/// convention: `tnear < t <= tfar`). `dir` need not be unit length: the cameras use
/// `forward + sx*right + sy*up`, so `t` is the eye-space depth.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
    /// `1 / dir` per component (±inf for zero components).
    pub inv_dir: Vec3,
    /// Hits at `t <= t_min` do not count (0 for camera rays).
    pub t_min: f32,
    /// Hits at `t > t_max` do not count (`+inf` for camera rays). A NaN range (or an
    /// empty one, `t_max <= t_min`) hits nothing.
    pub t_max: f32,
}

impl Ray {
    /// A ray over `(0, inf)`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray::segment(origin, dir, 0.0, f32::INFINITY)
    }
    /// A ray over `(t_min, t_max]`.
    pub fn segment(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Self {
        Ray {
            origin,
            dir,
            inv_dir: Vec3::ONE / dir,
            t_min,
            t_max,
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
    /// Where every traversal starts: no hit yet, at the ray's `t_max` (so a hit is kept
    /// only when `t <= t_max`, and boxes beyond `t_max` are pruned). [`Hit::NONE`] for a
    /// camera ray; finish with [`Hit::or_none`].
    #[inline(always)]
    pub fn start(ray: &Ray) -> Hit {
        Hit {
            t: ray.t_max,
            ..Hit::NONE
        }
    }
    /// The same hit to the bit: triangle, and `t`, `u`, `v` bit for bit (what the
    /// structures promise against brute force).
    pub fn same_bits(&self, o: &Hit) -> bool {
        self.prim == o.prim
            && self.t.to_bits() == o.t.to_bits()
            && self.u.to_bits() == o.u.to_bits()
            && self.v.to_bits() == o.v.to_bits()
    }
    /// `self` when it is a hit, else [`Hit::NONE`] (whatever `t` the search ended at).
    #[inline(always)]
    pub fn or_none(self) -> Hit {
        if self.is_hit() {
            self
        } else {
            Hit::NONE
        }
    }
    /// The total order of hits: nearer first, then lower triangle id.
    #[inline(always)]
    pub fn better_than(&self, t: f32, prim: u32) -> bool {
        t < self.t || (t == self.t && prim < self.prim)
    }
}

/// `gamma(3)` of Higham / pbrt: bound on the relative rounding error of the slab test.
pub const SLAB_GAMMA3: f32 = gamma(3);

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
/// mirror). Returns `(t, u, v)` for a hit with `t > max(0, ray.t_min)`; `u`, `v` are the barycentric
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
    if t > 0.0 && t > ray.t_min && t.is_finite() {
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

/// Factor on the best `t` that a traversal passes to [`ray_box`] as its `t_max`
/// ([`prune_t`]). `ray_box` already allows `2 * gamma(3)` of rounding in the slab
/// distances, but a triangle test's `t` can be off by more: on a mesh 10^6 from the
/// origin, a ray through a vertex got a Möller–Trumbore `t` 5.4e-7 (relative) before
/// the slab distance of the cell face through that vertex. A larger `t_max` only
/// visits a few more nodes, never changes a result.
pub const T_MAX_SLACK: f32 = 1.0 + 1.0 / 131072.0;

/// The `t_max` every traversal passes to [`ray_box`] when the best hit so far is at
/// `best_t` (mirrored as `prune_t` in `cast.wgsl`).
#[inline(always)]
pub fn prune_t(best_t: f32) -> f32 {
    best_t * T_MAX_SLACK
}

/// For a node whose box `ray_box` accepted earlier with a larger `t_max` at entry
/// distance `entry`: `ray_box(.., prune_t(best_t))` would still accept it exactly when
/// `entry <= pop_limit(best_t)` (the exit side was already checked), so traversals that
/// keep entry distances on their stack test this instead of the box.
#[inline(always)]
pub fn pop_limit(best_t: f32) -> f32 {
    prune_t(best_t) * (1.0 + 2.0 * SLAB_GAMMA3)
}

/// The two queries of a ray: the closest hit, or any hit (occlusion, where a traversal
/// stops at the first hit it finds in the ray's range).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Query {
    #[default]
    Closest,
    Any,
}

impl Query {
    pub fn name(&self) -> &'static str {
        match self {
            Query::Closest => "closest",
            Query::Any => "any",
        }
    }
}

/// Which ray/triangle test a caster uses: the method-name suffix (`+watertight`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Isect {
    /// [`ray_triangle`]: Möller–Trumbore in f32 (the default, no suffix).
    #[default]
    MollerTrumbore,
    /// [`Watertight`]: Woop, Benthin and Wald (2013).
    Watertight,
}

impl Isect {
    pub const ALL: [Isect; 2] = [Isect::MollerTrumbore, Isect::Watertight];
    /// What a method name carries after the structure: `""` or `"+watertight"`.
    pub fn suffix(&self) -> &'static str {
        match self {
            Isect::MollerTrumbore => "",
            Isect::Watertight => "+watertight",
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Isect::MollerTrumbore => "moller-trumbore",
            Isect::Watertight => "watertight",
        }
    }
}

/// A ray/triangle test with its per-ray set-up, so that every traversal is written
/// once and instantiated per test (no dynamic dispatch in the inner loop).
pub trait TriangleTest {
    /// Per-ray set-up (none for Möller–Trumbore; the shear for the watertight test).
    fn for_ray(ray: &Ray) -> Self;
    /// Tests triangle `id` and keeps it in `best` when it is better by the hit order.
    fn test(&self, tris: &Triangles, id: u32, ray: &Ray, best: &mut Hit);
}

/// [`ray_triangle`] as a [`TriangleTest`].
pub struct MollerTrumbore;

impl TriangleTest for MollerTrumbore {
    #[inline(always)]
    fn for_ray(_: &Ray) -> Self {
        MollerTrumbore
    }
    #[inline(always)]
    fn test(&self, tris: &Triangles, id: u32, ray: &Ray, best: &mut Hit) {
        test_triangle(tris, id, ray, best)
    }
}

/// The watertight ray/triangle test of Woop, Benthin and Wald (JCGT 2013).
///
/// Per ray: `kz` is the axis of the largest direction component, `kx`, `ky` the next
/// two (swapped when `dir[kz] < 0`, which keeps the winding), and the shear
/// `(sx, sy, sz)` maps the ray to the `+z` axis. Per triangle, the vertices are moved
/// to the ray origin, sheared into 2D, and the three 2D edge functions `u`, `v`, `w`
/// are evaluated. An edge shared by two triangles is computed from the same two
/// sheared vertices in both, and `a*b - c*d` is exactly `-(c*d - a*b)` in IEEE
/// arithmetic, so a ray through the edge is inside (or on the edge of) at least one of
/// them: no ray leaks between adjacent triangles. Edge values that come out exactly 0
/// are recomputed in f64 from the same sheared f32 coordinates (exact products), as
/// the paper prescribes, so the sign of a nearly-zero edge value is the true one.
/// A zero edge value counts as inside (the test is two-sided and conservative).
///
/// The GPU mirror (`common.wgsl`, `ray_triangle_wt`) has no f64: it evaluates every
/// edge function as an FMA difference of products in a canonical vertex order, which
/// keeps the exact antisymmetry that makes it watertight.
pub struct Watertight {
    k: [usize; 3],
    shear: Vec3,
    /// False for a zero direction (no axis to shear onto): every test misses.
    valid: bool,
}

impl Watertight {
    /// The per-ray set-up.
    pub fn new(ray: &Ray) -> Watertight {
        let a = ray.dir.abs();
        // largest component; ties go to the lower axis (as the WGSL mirror)
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if ray.dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = ray.dir[kz];
        let valid = dz != 0.0 && dz.is_finite();
        let shear = Vec3::new(ray.dir[kx] / dz, ray.dir[ky] / dz, 1.0 / dz);
        Watertight {
            k: [kx, ky, kz],
            shear,
            valid,
        }
    }

    /// The axes `[kx, ky, kz]` (`kz`: the largest direction component).
    pub fn axes(&self) -> [usize; 3] {
        self.k
    }
    /// The shear `(dir[kx] / dir[kz], dir[ky] / dir[kz], 1 / dir[kz])`.
    pub fn shear(&self) -> Vec3 {
        self.shear
    }
    /// False for a direction with no axis to shear onto: every test misses.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// `(t, u, v)` for a hit with `t` above its rounding-error bound (below it the
    /// surface may lie behind the origin, [`crate::watertight_error`]; `u`, `v` the
    /// weights of vertices 1 and 2).
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
        if !self.valid {
            return None;
        }
        let [kx, ky, kz] = self.k;
        let (sx, sy, sz) = (self.shear.x, self.shear.y, self.shear.z);
        let a = v0 - ray.origin;
        let b = v1 - ray.origin;
        let c = v2 - ray.origin;
        let ax = a[kx] - sx * a[kz];
        let ay = a[ky] - sy * a[kz];
        let bx = b[kx] - sx * b[kz];
        let by = b[ky] - sy * b[kz];
        let cx = c[kx] - sx * c[kz];
        let cy = c[ky] - sy * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            let d =
                |p: f32, q: f32, r: f32, s: f32| (p as f64 * q as f64 - r as f64 * s as f64) as f32;
            u = d(cx, by, cy, bx);
            v = d(ax, cy, ay, cx);
            w = d(bx, ay, by, ax);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let az = sz * a[kz];
        let bz = sz * b[kz];
        let cz = sz * c[kz];
        let t_scaled = u * az + v * bz + w * cz;
        let rcp = 1.0 / det;
        let t = t_scaled * rcp;
        // within rounding of the origin: no hit (`watertight_error`)
        let h = [a[kz], b[kz], c[kz]];
        let dt = t_error([ax, bx, cx], [ay, by, cy], h, [az, bz, cz], [u, v, w], rcp);
        if !(t > dt && t > ray.t_min && t.is_finite()) {
            return None;
        }
        let (bu, bv) = (v * rcp, w * rcp);
        if !(bu.is_finite() && bv.is_finite()) {
            return None;
        }
        Some((t, bu, bv))
    }
}

impl TriangleTest for Watertight {
    #[inline(always)]
    fn for_ray(ray: &Ray) -> Self {
        Watertight::new(ray)
    }
    #[inline(always)]
    fn test(&self, tris: &Triangles, id: u32, ray: &Ray, best: &mut Hit) {
        let [a, b, c] = tris.verts(id as usize);
        if let Some((t, u, v)) = self.intersect(ray, a, b, c) {
            if best.better_than(t, id) {
                *best = Hit { t, u, v, prim: id };
            }
        }
    }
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
