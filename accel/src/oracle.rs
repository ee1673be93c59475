//! The f64 oracle's ray and triangle test, and brute force over every triangle
//! (`cpu-cast:brute-f64`). The conservative BVH over the same test
//! (`cpu-cast:bvh-f64`) is in [`crate::bvh_f64`].
//!
//! The ray's f32 origin and direction are widened exactly; Möller–Trumbore runs in f64.
//! A hit is accepted only when its `t` also lies in the slab interval of the
//! triangle's own box, padded by [`PAD_REL`] ([`RayF64::slab`]). That check rejects
//! nothing a true hit could give (the padding is far above f64 rounding for any ray
//! that is not within ~1e-6 rad of the triangle's plane) and it makes the BVH's
//! equality with brute force a theorem instead of a hope: the slab interval of a box
//! computed in f64 grows monotonically with the box (rounding to nearest is monotone),
//! so every ancestor of the winning triangle's leaf contains `t` in its own interval
//! and no traversal that prunes only boxes entered beyond the best `t` can miss it.

use crate::geom::Triangles;
use crate::intersect::{Hit, Ray};
use glam::DVec3;

/// Relative padding of every box the oracle tests (triangle boxes and BVH node boxes
/// alike): `PAD_REL * (largest |coordinate| + largest extent)` on every side, 2^-30.
pub const PAD_REL: f64 = 1.0 / 1073741824.0;

/// A box in f64 padded by [`PAD_REL`]; built from exact f32 bounds.
#[derive(Clone, Copy, Debug)]
pub struct PaddedBox {
    pub lo: DVec3,
    pub hi: DVec3,
}

impl PaddedBox {
    /// Pads `[min, max]` (f32 values widened exactly). The padding grows with the box
    /// (larger coordinates, larger extent), so a box that contains another contains
    /// its padded version too, bit for bit.
    pub fn new(min: DVec3, max: DVec3) -> PaddedBox {
        let mag = min.abs().max(max.abs()).max_element();
        let ext = (max - min).max_element();
        let pad = PAD_REL * (mag + ext);
        PaddedBox {
            lo: min - DVec3::splat(pad),
            hi: max + DVec3::splat(pad),
        }
    }
}

/// The oracle's ray: origin, direction and `1 / direction` in f64.
#[derive(Clone, Copy, Debug)]
pub struct RayF64 {
    pub o: DVec3,
    pub d: DVec3,
    inv: DVec3,
}

impl RayF64 {
    pub fn new(ray: &Ray) -> RayF64 {
        let o = ray.origin.as_dvec3();
        let d = ray.dir.as_dvec3();
        RayF64 {
            o,
            d,
            inv: DVec3::ONE / d,
        }
    }

    /// The interval `[enter, exit]` of `t` (unclamped) where the ray is inside `b`;
    /// `enter > exit` when it misses. A zero direction component constrains nothing
    /// when the origin lies within that axis's slab and empties the interval otherwise
    /// (an explicit test, no `0 * inf`). Each bound is a monotone function of the box
    /// planes, so a larger box gives a larger interval, bit for bit.
    #[inline(always)]
    pub fn slab(&self, b: &PaddedBox) -> (f64, f64) {
        let mut enter = f64::NEG_INFINITY;
        let mut exit = f64::INFINITY;
        for k in 0..3 {
            let (lo, hi, o, d) = (b.lo[k], b.hi[k], self.o[k], self.d[k]);
            if d == 0.0 {
                if o < lo || o > hi {
                    return (f64::INFINITY, f64::NEG_INFINITY);
                }
            } else {
                let t0 = (lo - o) * self.inv[k];
                let t1 = (hi - o) * self.inv[k];
                enter = enter.max(t0.min(t1));
                exit = exit.min(t0.max(t1));
            }
        }
        (enter, exit)
    }

    /// Möller–Trumbore in f64, two-sided, then the padded-box check: `(t, u, v)` for a
    /// hit with `t_min < t <= t_max` (Embree's convention, as for every caster).
    #[inline(always)]
    pub fn triangle(
        &self,
        [a, b, c]: [DVec3; 3],
        t_min: f64,
        t_max: f64,
    ) -> Option<(f64, f64, f64)> {
        let (o, d) = (self.o, self.d);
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
        if !(t > t_min && t <= t_max) {
            return None;
        }
        let (enter, exit) = self.slab(&PaddedBox::new(a.min(b).min(c), a.max(b).max(c)));
        (enter <= t && t <= exit).then_some((t, u, v))
    }
}

/// Triangle `i` of `tris` in f64 (exact).
#[inline(always)]
pub fn verts_f64(tris: &Triangles, i: usize) -> [DVec3; 3] {
    tris.verts(i).map(|p| p.as_dvec3())
}

/// The best hit so far in f64: nearer `t` first, then the lower triangle id (brute
/// force visits ids in ascending order and keeps the first of equal `t`s).
#[derive(Clone, Copy, Debug)]
pub struct BestF64 {
    pub t: f64,
    pub u: f64,
    pub v: f64,
    pub prim: u32,
}

impl BestF64 {
    pub const NONE: BestF64 = BestF64 {
        t: f64::INFINITY,
        u: 0.0,
        v: 0.0,
        prim: Hit::NONE_ID,
    };
    #[inline(always)]
    pub fn offer(&mut self, t: f64, u: f64, v: f64, prim: u32) {
        if t < self.t || (t == self.t && prim < self.prim) {
            *self = BestF64 { t, u, v, prim };
        }
    }
    pub fn hit(&self) -> Hit {
        if self.prim == Hit::NONE_ID {
            return Hit::NONE;
        }
        Hit {
            t: self.t as f32,
            u: self.u as f32,
            v: self.v as f32,
            prim: self.prim,
        }
    }
}

/// The ray's range in f64: hits count for `t` in `(max(0, t_min), t_max]`, as for
/// every caster (`Ray`).
pub fn range_f64(ray: &Ray) -> (f64, f64) {
    (ray.t_min.max(0.0) as f64, ray.t_max as f64)
}

/// The f64 brute-force oracle for one ray: every triangle, closest hit in the ray's
/// range (`(0, inf]` for camera rays), lower id on equal `t`.
pub fn brute_f64(tris: &Triangles, ray: &Ray) -> Hit {
    let (t_min, t_max) = range_f64(ray);
    brute_f64_in(tris, ray, t_min, t_max)
}

/// [`brute_f64`] for hits with `t_min < t <= t_max`.
pub fn brute_f64_in(tris: &Triangles, ray: &Ray, t_min: f64, t_max: f64) -> Hit {
    let r = RayF64::new(ray);
    let mut best = BestF64::NONE;
    for i in 0..tris.len() {
        if let Some((t, u, v)) = r.triangle(verts_f64(tris, i), t_min, t_max) {
            best.offer(t, u, v, i as u32);
        }
    }
    best.hit()
}

/// Any hit with `t_min < t <= t_max` (brute force, f64): the oracle of any-hit queries.
pub fn brute_f64_any_in(tris: &Triangles, ray: &Ray, t_min: f64, t_max: f64) -> bool {
    let r = RayF64::new(ray);
    (0..tris.len()).any(|i| r.triangle(verts_f64(tris, i), t_min, t_max).is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn padded_box_contains_padded_inner_box() {
        let outer = PaddedBox::new(DVec3::new(-3.0, 0.0, 1.0), DVec3::new(5.0, 2.0, 1.0));
        let inner = PaddedBox::new(DVec3::new(-1.0, 0.5, 1.0), DVec3::new(4.0, 2.0, 1.0));
        assert!(outer.lo.cmple(inner.lo).all() && outer.hi.cmpge(inner.hi).all());
        assert!(
            outer.lo.z < 1.0 && outer.hi.z > 1.0,
            "a flat box gets a thickness"
        );
    }

    #[test]
    fn zero_direction_component_outside_the_slab_misses() {
        let b = PaddedBox::new(DVec3::ZERO, DVec3::ONE);
        let r = RayF64::new(&Ray::new(
            Vec3::new(0.5, 2.0, -1.0),
            Vec3::new(0.0, 0.0, 1.0),
        ));
        let (e, x) = r.slab(&b);
        assert!(e > x);
        let r = RayF64::new(&Ray::new(
            Vec3::new(0.5, 1.0, -1.0),
            Vec3::new(0.0, 0.0, 1.0),
        ));
        let (e, x) = r.slab(&b);
        assert!(e <= x && (e - 1.0).abs() < 1e-6);
    }

    #[test]
    fn equal_t_goes_to_the_lower_id() {
        // Two coincident triangles: brute force keeps the first.
        let p = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]];
        let tris = Triangles::from_indexed(&p, &[[0, 1, 2], [0, 1, 2]]);
        let ray = Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::Z);
        let h = brute_f64(&tris, &ray);
        assert_eq!((h.prim, h.t), (0, 1.0));
        let mut best = BestF64::NONE;
        best.offer(1.0, 0.0, 0.0, 1);
        best.offer(1.0, 0.0, 0.0, 0);
        best.offer(1.0, 0.0, 0.0, 3);
        assert_eq!(best.prim, 0);
    }
}
