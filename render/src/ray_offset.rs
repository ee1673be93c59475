//! Where a secondary ray starts: Wächter and Binder, "A Fast and Robust Method for
//! Avoiding Self-Intersection", Ray Tracing Gems (2019), chapter 6.
//!
//! The hit point `p` is computed from the barycentrics (it lies on the triangle's plane
//! up to f32 rounding), then moved along the geometric normal by a fixed number of
//! units in the last place of each coordinate (`INT_SCALE * n` ULPs): an offset that
//! grows with the magnitude of `p`, as its rounding error does, so it works 10^6 from
//! the origin as well as near it. Within `ORIGIN` of zero, where ULPs become tiny, a
//! small absolute offset `FLOAT_SCALE * n` is used instead. The constants are the
//! chapter's.

use glam::Vec3;

/// Below this magnitude a coordinate gets the absolute offset `FLOAT_SCALE * n`.
pub const ORIGIN: f32 = 1.0 / 32.0;
/// The absolute offset per unit of normal near the origin.
pub const FLOAT_SCALE: f32 = 1.0 / 65536.0;
/// ULPs of offset per unit of normal elsewhere.
pub const INT_SCALE: f32 = 256.0;

/// `p` moved off its surface along `n` (unit length, pointing to the side the ray
/// leaves into).
pub fn offset_ray(p: Vec3, n: Vec3) -> Vec3 {
    let one = |p: f32, n: f32| -> f32 {
        // C's float-to-int conversion: truncation toward zero.
        let of_i = (INT_SCALE * n) as i32;
        let p_i =
            f32::from_bits(
                (p.to_bits() as i32).wrapping_add(if p < 0.0 { -of_i } else { of_i }) as u32,
            );
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            p_i
        }
    };
    Vec3::new(one(p.x, n.x), one(p.y, n.y), one(p.z, n.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_by_ulps_away_from_the_origin_and_absolutely_near_it() {
        let n = Vec3::new(0.0, 1.0, 0.0);
        let p = Vec3::new(1000.0, 1000.0, 0.01);
        let q = offset_ray(p, n);
        assert_eq!(q.x, 1000.0);
        assert_eq!(q.y.to_bits() - p.y.to_bits(), 256);
        assert_eq!(q.z, 0.01);
        let q = offset_ray(Vec3::new(0.0, -0.001, 0.0), n);
        assert_eq!(q.y, -0.001 + FLOAT_SCALE);
        // a negative coordinate moved along +n grows toward +inf too
        let q = offset_ray(Vec3::new(0.0, -5.0, 0.0), n);
        assert!(q.y > -5.0);
        let q = offset_ray(Vec3::new(0.0, -5.0, 0.0), -n);
        assert!(q.y < -5.0);
    }
}
