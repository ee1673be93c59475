//! The rounding-error bound on the watertight test's `t` (Pharr, Jakob and Humphreys,
//! *Physically Based Rendering*, 3rd ed., §3.9.6), written once for the scalar test
//! (`intersect::Watertight`) and for its four-lane twin (`wide_bvh::packet`), so both
//! round the same operations in the same order and reject the same hits.
//!
//! Why: the test computes `t` from the triangle's vertices moved to the ray origin and
//! sheared, so a surface that lies a rounding error *behind* the origin of a ray leaving
//! it can come out at a tiny positive `t` (a shadow ray from 1.5e-5 off a Cornell box
//! wall "hit" the wall at t = 3e-8, moving away from it). Brute force kept that hit, and a
//! box test of the wall's flat leaf, conservative for the exact ray, rejected it: the
//! wide BVH disagreed with brute force. Embree and Möller–Trumbore both miss there. A
//! hit whose `t` is not above this bound may lie behind the origin, and is no hit.
//!
//! The bound is pbrt's, first order (it drops the products of error terms), with one
//! change: the shear's error (`a[kx] - sx * a[kz]`, `|sx| <= 1`) grows with the
//! *unscaled* height `|a[kz]|`, which pbrt takes from the height scaled by `1 / d[kz]`; for
//! the long directions of shadow segments (`|d|` in the hundreds on the Cornell box) that
//! bound was too small, and a random search of grazing slivers found behind-the-origin
//! hits it accepted. With the unscaled heights the same search found none. A search, not
//! a proof.

use std::ops::{Add, Mul};

/// `gamma(n)` of Higham / pbrt: the bound on the relative error of `n` f32 roundings.
pub const fn gamma(n: u32) -> f32 {
    let e = f32::EPSILON * 0.5;
    n as f32 * e / (1.0 - n as f32 * e)
}

/// What the bound is computed on: `f32`, or SIMD lanes of it.
pub trait ErrorLanes: Copy + Add<Output = Self> + Mul<Output = Self> {
    fn splat(x: f32) -> Self;
    fn abs(self) -> Self;
    /// `self > b ? self : b` (`maxps`: `b` where either is NaN).
    fn max_ps(self, b: Self) -> Self;
}

impl ErrorLanes for f32 {
    #[inline(always)]
    fn splat(x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn max_ps(self, b: f32) -> f32 {
        if self > b {
            self
        } else {
            b
        }
    }
}

/// The bound on the error of `t = (e[0] z[0] + e[1] z[1] + e[2] z[2]) * rcp`, from the
/// three vertices moved to the origin and sheared (`x`, `y`: their 2D coordinates; `h`:
/// their heights `a[kz]` before the shear; `z`: those heights scaled by `1 / d[kz]`), the
/// edge values `e` and `rcp = 1 / (e[0] + e[1] + e[2])`; pbrt's `deltaT`, with `h` in
/// the shear's error (module docs). Never negative; NaN where an input is or where an
/// infinite term meets a zero one, and then no `t` is above it.
#[inline(always)]
pub fn t_error<F: ErrorLanes>(x: [F; 3], y: [F; 3], h: [F; 3], z: [F; 3], e: [F; 3], rcp: F) -> F {
    let max3 = |p: [F; 3]| p[0].abs().max_ps(p[1].abs()).max_ps(p[2].abs());
    let (mx, my, mh, mz, me) = (max3(x), max3(y), max3(h), max3(z), max3(e));
    let g = |n| F::splat(gamma(n));
    let dz = g(3) * mz;
    let dx = g(5) * (mx + mh);
    let dy = g(5) * (my + mh);
    let de = F::splat(2.0) * (g(2) * mx * my + dy * mx + dx * my);
    F::splat(3.0) * (g(3) * me * mz + de * mz + dz * me) * rcp.abs()
}

#[cfg(test)]
mod tests {
    use crate::intersect::{Ray, Watertight};
    use glam::Vec3;

    /// The Cornell box's left wall (x = 0) and the shadow ray that "hit" it from 1.5e-5
    /// in front, moving away (found by the workload test through `bvh4+watertight`):
    /// without the bound the test returned t = 2.97e-8. Rays towards the wall still
    /// hit it: from 100 off, and from 1e-2 off (t about 3.7e-5, far above the bound).
    #[test]
    fn a_surface_behind_the_origin_is_no_hit() {
        let wall = [
            Vec3::new(0.0, 0.0, 559.2),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 548.8, 0.0),
        ];
        let test = |o: Vec3, d: Vec3| {
            let ray = Ray::segment(o, d, 0.0, 1.0);
            Watertight::new(&ray).intersect(&ray, wall[0], wall[1], wall[2])
        };
        let o = Vec3::new(1.5258788e-5, 226.46898, 55.93878);
        let away = Vec3::new(271.26532, 316.84302, 218.57336);
        assert_eq!(test(o, away), None);
        let towards = Vec3::new(-271.26532, 316.84302, 218.57336);
        let far = Vec3::new(100.0, 226.46898, 55.93878);
        let (t, _, _) = test(far, towards).expect("the wall from in front");
        assert!((t - 100.0 / 271.26532).abs() < 1e-6, "t {t}");
        let near = Vec3::new(1e-2, 226.46898, 55.93878);
        assert!(test(near, towards).is_some());
    }

    /// A grazing sliver 100 units along a direction of length 100, whose plane lies
    /// behind the origin (exact t -0.0099): the computed t is 0.565, above pbrt's bound
    /// with the scaled heights (0.336) and below this one with the unscaled (24.0); with
    /// the direction normalised both bounds reject it.
    #[test]
    fn a_long_direction_does_not_shrink_the_bound() {
        let v = [
            Vec3::new(40.792_767, 84.629_97, -18.134_089),
            Vec3::new(-194.338_49, 315.807_37, -30.317_139),
            Vec3::new(445.311_95, -313.087, 2.826_032),
        ];
        let o = Vec3::new(81.364_69, 44.740_284, -16.031_784);
        let d = Vec3::new(-71.259_06, 70.060_78, -3.692_259_8);
        for d in [d, d.normalize()] {
            let ray = Ray::new(o, d);
            assert_eq!(
                Watertight::new(&ray).intersect(&ray, v[0], v[1], v[2]),
                None,
                "{d}"
            );
        }
    }
}
