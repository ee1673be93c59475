//! Clipped reference boxes: the box of the part of a triangle inside a cell
//! (Sutherland–Hodgman in f64, bounds rounded outwards and padded by
//! [`super::PAD_ULPS`]).

use super::PAD_ULPS;
use crate::geom::{Aabb, Triangles};
use glam::{DVec3, Vec3};

/// Conservative boxes of the parts of triangle `t` inside `left` and inside `right` (a
/// straddler's two children, which differ on one axis only; the triangle read and
/// prepared once): for each cell, the triangle clipped to the cell grown by the pad,
/// its bounds rounded outwards and padded, then cut to the triangle's own box and the
/// cell. `None` where the triangle's box does not meet the cell or the triangle stays
/// farther than the pad from it. The triangle is clipped once to the parent cell (both
/// cells' union) and that polygon cut at the plane, in both directions: in exact
/// arithmetic the same sets as clipping to each cell; in f64 the order of the steps
/// changes the points by roundings far below the pad (the f32 boxes came out bit for bit
/// the same in the test below and on the built-in scenes, but need not always).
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
    let Some(k) = (0..3).find(|&k| left.max[k] < right.max[k]) else {
        return (
            clipped_to(v, &tb, pad, left),
            clipped_to(v, &tb, pad, right),
        );
    };
    let parent = left.union(right);
    let (lo, hi) = padded(&parent, pad);
    let mut poly = Polygon::new(v);
    if !poly.clip_box(lo, hi) {
        return (None, None);
    }
    let half = |cell: &Aabb, upper: bool| {
        let c = if upper {
            cell.max[k] as f64 + pad
        } else {
            cell.min[k] as f64 - pad
        };
        padded_box(poly.clipped_bounds(k, c, upper)?, pad, &tb, cell)
    };
    (half(left, true), half(right, false))
}

/// The cell grown by the pad, in f64.
fn padded(cell: &Aabb, pad: f64) -> (DVec3, DVec3) {
    (
        cell.min.as_dvec3() - DVec3::splat(pad),
        cell.max.as_dvec3() + DVec3::splat(pad),
    )
}

/// [`clipped_bounds_pair`] for one cell: `v` the triangle in f64, `tb` its box.
fn clipped_to(v: [DVec3; 3], tb: &Aabb, pad: f64, cell: &Aabb) -> Option<Aabb> {
    let (lo, hi) = padded(cell, pad);
    padded_box(clip_triangle_bounds(v, lo, hi)?, pad, tb, cell)
}

/// The f64 bounds `(pmin, pmax)` rounded outwards to f32 and padded, cut to the
/// triangle's box `tb` and the cell; `None` if nothing is left.
fn padded_box((pmin, pmax): (DVec3, DVec3), pad: f64, tb: &Aabb, cell: &Aabb) -> Option<Aabb> {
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

/// The signed distance of `q` to the plane `x[axis] = c`, >= 0 on the kept side (below
/// the plane for `upper`).
#[inline(always)]
fn distance(q: DVec3, axis: usize, c: f64, upper: bool) -> f64 {
    if upper {
        c - q[axis]
    } else {
        q[axis] - c
    }
}

/// A convex polygon of at most nine vertices (a triangle clipped by six planes).
struct Polygon {
    v: [DVec3; 12],
    n: usize,
}

impl Polygon {
    fn new(t: [DVec3; 3]) -> Polygon {
        let mut v = [DVec3::ZERO; 12];
        v[..3].copy_from_slice(&t);
        Polygon { v, n: 3 }
    }

    /// One Sutherland–Hodgman step against the plane `x[axis] = c`, keeping the side
    /// below it for `upper` and above it otherwise: hands `out` the kept polygon's
    /// vertices in order (the kept ones and the edges' crossings).
    #[inline(always)]
    fn walk(&self, axis: usize, c: f64, upper: bool, mut out: impl FnMut(DVec3)) {
        let inside = |q: DVec3| distance(q, axis, c, upper);
        let a = &self.v[..self.n];
        for i in 0..self.n {
            let p = a[i];
            let q = a[(i + 1) % self.n];
            let (dp, dq) = (inside(p), inside(q));
            if dp >= 0.0 {
                out(p);
            }
            if (dp >= 0.0) != (dq >= 0.0) {
                let mut x = p + (q - p) * (dp / (dp - dq));
                x[axis] = c;
                out(x);
            }
        }
    }

    /// The bounds of the part [`Polygon::clip`] would keep, without writing it out;
    /// `None` when nothing is left.
    fn clipped_bounds(&self, axis: usize, c: f64, upper: bool) -> Option<(DVec3, DVec3)> {
        let mut b: Option<(DVec3, DVec3)> = None;
        self.walk(axis, c, upper, |x| {
            b = Some(b.map_or((x, x), |(mn, mx)| (mn.min(x), mx.max(x))))
        });
        b
    }

    /// Keeps the part on the inside of the plane `x[axis] = c` (below it for `upper`,
    /// above it otherwise); false when nothing is left.
    fn clip(&mut self, axis: usize, c: f64, upper: bool) -> bool {
        let inside = |q: &DVec3| distance(*q, axis, c, upper) >= 0.0;
        let n_in = self.v[..self.n].iter().filter(|q| inside(q)).count();
        if n_in == self.n {
            return true;
        }
        if n_in == 0 {
            self.n = 0;
            return false;
        }
        let (mut b, mut nb) = ([DVec3::ZERO; 12], 0);
        self.walk(axis, c, upper, |x| {
            b[nb] = x;
            nb += 1;
        });
        (self.v, self.n) = (b, nb);
        true
    }

    /// Clips to the box `[lo, hi]`, axis by axis, lower plane first; false when
    /// nothing is left.
    fn clip_box(&mut self, lo: DVec3, hi: DVec3) -> bool {
        (0..3).all(|k| self.clip(k, lo[k], false) && self.clip(k, hi[k], true))
    }

    /// The bounds of a polygon with a vertex.
    fn bounds(&self) -> (DVec3, DVec3) {
        let a = &self.v[..self.n];
        a[1..]
            .iter()
            .fold((a[0], a[0]), |(mn, mx), q| (mn.min(*q), mx.max(*q)))
    }
}

/// Bounds of triangle `v` clipped to the box `[lo, hi]` (Sutherland–Hodgman).
pub(super) fn clip_triangle_bounds(v: [DVec3; 3], lo: DVec3, hi: DVec3) -> Option<(DVec3, DVec3)> {
    let mut poly = Polygon::new(v);
    poly.clip_box(lo, hi).then(|| poly.bounds())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Clipping once to the parent and cutting at the plane gives each child the box
    /// clipping to that child gives, for triangles crossing every kind of face.
    #[test]
    fn pair_is_each_cell_clipped() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut v = Vec::new();
        let n = 4000;
        for _ in 0..3 * n {
            let p: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-2.0..2.0));
            v.push([p[0], p[1], p[2], 0.0]);
        }
        let tris = Triangles { v };
        let (mut both, mut one, mut none) = (0, 0, 0);
        for t in 0..n {
            let lo = Vec3::from_array(std::array::from_fn(|_| rng.gen_range(-1.5..0.0)));
            let hi = Vec3::from_array(std::array::from_fn(|_| rng.gen_range(0.0..1.5)));
            let parent = Aabb::new(lo, hi);
            let k = rng.gen_range(0..3);
            let p = rng.gen_range(lo[k]..hi[k]);
            let (mut left, mut right) = (parent, parent);
            left.max[k] = p;
            right.min[k] = p;
            let got = clipped_bounds_pair(&tris, t, &left, &right);
            let tb = tris.bounds_of(t);
            let mag = tb.min.abs().max(tb.max.abs()).max_element() as f64;
            let pad = PAD_ULPS * f32::EPSILON as f64 * mag;
            let [a, b, c] = tris.verts(t);
            let tv = [a.as_dvec3(), b.as_dvec3(), c.as_dvec3()];
            let want = (
                clipped_to(tv, &tb, pad, &left),
                clipped_to(tv, &tb, pad, &right),
            );
            assert_eq!(got, want, "triangle {t}");
            match want {
                (Some(_), Some(_)) => both += 1,
                (None, None) => none += 1,
                _ => one += 1,
            }
        }
        assert!(both > 100 && one > 100 && none > 100, "{both} {one} {none}");
    }
}
