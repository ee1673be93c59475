//! Clipped reference boxes: the box of the part of a triangle inside a cell
//! (Sutherland–Hodgman in f64, bounds rounded outwards and padded by
//! [`super::PAD_ULPS`]).

use super::PAD_ULPS;
use crate::geom::{Aabb, Triangles};
use glam::{DVec3, Vec3};

/// Conservative boxes of the parts of triangle `t` inside `left` and inside `right` (a
/// straddler's two children; the triangle read and prepared once): for each cell, the
/// triangle clipped to the cell grown by the pad, its bounds rounded outwards and
/// padded, then cut to the triangle's own box and the cell. `None` where the triangle's
/// box does not meet the cell or the triangle stays farther than the pad from it.
pub(super) fn clipped_bounds_pair(
    tris: &Triangles,
    t: usize,
    left: &Aabb,
    right: &Aabb,
) -> (Option<Aabb>, Option<Aabb>) {
    let [a, b, c] = tris.verts(t);
    let tb = Aabb::of_triangle([a, b, c]);
    let mag = tb.min.abs().max(tb.max.abs()).max_element() as f64;
    let pad = PAD_ULPS * f32::EPSILON as f64 * mag;
    let v = [a.as_dvec3(), b.as_dvec3(), c.as_dvec3()];
    (
        clipped_to(v, &tb, pad, left),
        clipped_to(v, &tb, pad, right),
    )
}

/// [`clipped_bounds_pair`] for one cell: `v` the triangle in f64, `tb` its box.
fn clipped_to(v: [DVec3; 3], tb: &Aabb, pad: f64, cell: &Aabb) -> Option<Aabb> {
    let lo = cell.min.as_dvec3() - DVec3::splat(pad);
    let hi = cell.max.as_dvec3() + DVec3::splat(pad);
    let (pmin, pmax) = clip_triangle_bounds(v, lo, hi)?;
    let down = |x: f64| {
        let f = x as f32;
        if f as f64 > x {
            f.next_down()
        } else {
            f
        }
    };
    let up = |x: f64| {
        let f = x as f32;
        if (f as f64) < x {
            f.next_up()
        } else {
            f
        }
    };
    let bmin = Vec3::new(down(pmin.x - pad), down(pmin.y - pad), down(pmin.z - pad));
    let bmax = Vec3::new(up(pmax.x + pad), up(pmax.y + pad), up(pmax.z + pad));
    let r = Aabb::new(bmin, bmax).intersection(tb).intersection(cell);
    if r.is_empty() {
        None
    } else {
        Some(r)
    }
}

/// Bounds of triangle `v` clipped to the box `[lo, hi]` (Sutherland–Hodgman; a
/// triangle clipped by six planes has at most nine vertices).
pub(super) fn clip_triangle_bounds(v: [DVec3; 3], lo: DVec3, hi: DVec3) -> Option<(DVec3, DVec3)> {
    let mut a = [DVec3::ZERO; 12];
    let mut b = [DVec3::ZERO; 12];
    a[..3].copy_from_slice(&v);
    let mut na = 3;
    for axis in 0..3 {
        for upper in [false, true] {
            let c = if upper { hi[axis] } else { lo[axis] };
            // Signed distance to the plane, >= 0 inside.
            let inside = |q: DVec3| if upper { c - q[axis] } else { q[axis] - c };
            let n_in = a[..na].iter().filter(|&&q| inside(q) >= 0.0).count();
            if n_in == na {
                continue;
            }
            if n_in == 0 {
                return None;
            }
            let mut nb = 0;
            for i in 0..na {
                let p = a[i];
                let q = a[(i + 1) % na];
                let (dp, dq) = (inside(p), inside(q));
                if dp >= 0.0 {
                    b[nb] = p;
                    nb += 1;
                }
                if (dp >= 0.0) != (dq >= 0.0) {
                    let mut x = p + (q - p) * (dp / (dp - dq));
                    x[axis] = c;
                    b[nb] = x;
                    nb += 1;
                }
            }
            std::mem::swap(&mut a, &mut b);
            na = nb;
        }
    }
    let mut mn = a[0];
    let mut mx = a[0];
    for q in &a[1..na] {
        mn = mn.min(*q);
        mx = mx.max(*q);
    }
    Some((mn, mx))
}
