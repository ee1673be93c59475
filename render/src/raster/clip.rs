//! Clipping in homogeneous clip space (Sutherland–Hodgman) against the six planes of the
//! wgpu/Vulkan view volume: `-w <= x <= w`, `-w <= y <= w`, `0 <= z <= w`.
//!
//! Every vertex carries the barycentric coordinates, in the *original* triangle, of the
//! point it stands for, so a clipped piece still interpolates the original triangle's
//! attributes (and, divided by `w`, does so perspective-correctly).
//!
//! Bound: each plane cuts a convex polygon into at most one more vertex, so a triangle
//! leaves the six planes with at most 3 + 6 = 9 vertices, a fan of at most 7 triangles.
//! The 9-gon is reachable (a triangle whose plane cuts the volume in a hexagon and whose
//! edges cut off three alternate corners of it), so the buffers here hold 9 vertices; the
//! often quoted "0 to 6 triangles" is the common case, not the bound.
//!
//! Watertightness: an intersection point is always computed from the vertex *inside*
//! the plane towards the one outside, and the plane's own coordinate is then set
//! exactly. So two triangles sharing an edge that crosses a plane produce bit-identical
//! points on it, and their pieces still share that edge exactly.
//!
//! `render/src/gpu/shaders/raster_setup.wgsl` mirrors this file operation for operation.

use glam::{Vec3, Vec4};

/// Most vertices a clipped triangle can have.
pub const MAX_CLIP_VERTICES: usize = 9;
/// Most triangles of the fan of a clipped triangle.
pub const MAX_CLIP_TRIANGLES: usize = MAX_CLIP_VERTICES - 2;

/// The six planes, in the order of `outcode` bits: left, right, bottom, top, near, far.
pub const PLANE_COUNT: usize = 6;

/// Signed distance (scaled by nothing: a linear form) of `p` to plane `k`; `>= 0` inside.
#[inline(always)]
pub fn plane_distance(p: Vec4, k: usize) -> f32 {
    match k {
        0 => p.x + p.w,
        1 => p.w - p.x,
        2 => p.y + p.w,
        3 => p.w - p.y,
        4 => p.z,
        _ => p.w - p.z,
    }
}

/// Bit `k` set when `p` lies outside plane `k` (distance `< 0`).
#[inline(always)]
pub fn outcode(p: Vec4) -> u32 {
    let mut c = 0;
    for k in 0..PLANE_COUNT {
        if plane_distance(p, k) < 0.0 {
            c |= 1 << k;
        }
    }
    c
}

/// A vertex in clip space and its barycentric coordinates in the original triangle
/// (`bary.x + bary.y + bary.z == 1` up to rounding; the original vertices are the unit
/// vectors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipVertex {
    pub pos: Vec4,
    pub bary: Vec3,
}

/// A convex polygon of up to `MAX_CLIP_VERTICES` vertices, in the winding order of the
/// triangle it came from.
#[derive(Clone, Copy, Debug)]
pub struct ClipPolygon {
    pub verts: [ClipVertex; MAX_CLIP_VERTICES],
    pub len: usize,
}

impl ClipPolygon {
    const ZERO: ClipVertex = ClipVertex {
        pos: Vec4::ZERO,
        bary: Vec3::ZERO,
    };

    /// The unclipped triangle `a, b, c`.
    pub fn triangle(a: Vec4, b: Vec4, c: Vec4) -> ClipPolygon {
        let mut verts = [Self::ZERO; MAX_CLIP_VERTICES];
        verts[0] = ClipVertex {
            pos: a,
            bary: Vec3::X,
        };
        verts[1] = ClipVertex {
            pos: b,
            bary: Vec3::Y,
        };
        verts[2] = ClipVertex {
            pos: c,
            bary: Vec3::Z,
        };
        ClipPolygon { verts, len: 3 }
    }

    pub fn vertices(&self) -> &[ClipVertex] {
        &self.verts[..self.len]
    }

    /// Number of fan triangles (0 when fewer than 3 vertices are left).
    pub fn triangle_count(&self) -> usize {
        self.len.saturating_sub(2)
    }

    /// Fan triangle `i`: vertices `0, i + 1, i + 2` (same winding as the input).
    pub fn fan_triangle(&self, i: usize) -> [ClipVertex; 3] {
        [self.verts[0], self.verts[i + 1], self.verts[i + 2]]
    }
}

/// The point where segment `inside -> outside` meets plane `k`, with the plane's
/// coordinate set exactly (see the module notes on watertightness).
#[inline(always)]
fn intersect(inside: &ClipVertex, outside: &ClipVertex, k: usize) -> ClipVertex {
    let di = plane_distance(inside.pos, k);
    let dout = plane_distance(outside.pos, k);
    let s = di / (di - dout);
    let mut pos = inside.pos + (outside.pos - inside.pos) * s;
    let bary = inside.bary + (outside.bary - inside.bary) * s;
    match k {
        0 => pos.x = -pos.w,
        1 => pos.x = pos.w,
        2 => pos.y = -pos.w,
        3 => pos.y = pos.w,
        4 => pos.z = 0.0,
        _ => pos.z = pos.w,
    }
    ClipVertex { pos, bary }
}

/// Clips `poly` against plane `k` (one Sutherland–Hodgman step).
pub fn clip_plane(poly: &ClipPolygon, k: usize) -> ClipPolygon {
    let mut out = ClipPolygon {
        verts: [ClipPolygon::ZERO; MAX_CLIP_VERTICES],
        len: 0,
    };
    let n = poly.len;
    let mut push = |v: ClipVertex| {
        // A convex polygon gains at most one vertex per plane; only a sliver whose
        // rounded distances zigzag around the plane could ask for more: dropped.
        if out.len < MAX_CLIP_VERTICES {
            out.verts[out.len] = v;
            out.len += 1;
        }
    };
    for i in 0..n {
        let a = &poly.verts[i];
        let b = &poly.verts[(i + 1) % n];
        let da = plane_distance(a.pos, k);
        let db = plane_distance(b.pos, k);
        if da >= 0.0 {
            push(*a);
            if db < 0.0 {
                push(intersect(a, b, k));
            }
        } else if db >= 0.0 {
            push(intersect(b, a, k));
        }
    }
    out
}

/// Clips the triangle `a, b, c` (clip-space positions) against the view volume. Only the
/// planes some vertex lies outside of are applied; a triangle entirely outside one plane
/// comes back empty.
pub fn clip_triangle(a: Vec4, b: Vec4, c: Vec4) -> ClipPolygon {
    let (ca, cb, cc) = (outcode(a), outcode(b), outcode(c));
    let mut poly = ClipPolygon::triangle(a, b, c);
    if ca & cb & cc != 0 {
        poly.len = 0;
        return poly;
    }
    let crossing = ca | cb | cc;
    for k in 0..PLANE_COUNT {
        if crossing & (1 << k) != 0 {
            poly = clip_plane(&poly, k);
            if poly.len < 3 {
                poly.len = 0;
                return poly;
            }
        }
    }
    poly
}

/// Orientation of the triangle's projection, from clip space and valid even when it
/// crosses `w = 0`: the determinant of the rows `(x, y, w)` of the three vertices. It is
/// `> 0` exactly when the triangle's front (the side its counter-clockwise winding faces,
/// normal `(b - a) x (c - a)`) faces the eye.
#[inline(always)]
pub fn facing_det(a: Vec4, b: Vec4, c: Vec4) -> f32 {
    a.x * (b.y * c.w - b.w * c.y) - a.y * (b.x * c.w - b.w * c.x) + a.w * (b.x * c.y - b.y * c.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inside_all(p: Vec4) -> bool {
        (0..PLANE_COUNT).all(|k| plane_distance(p, k) >= -1e-5 * p.w.abs().max(1.0))
    }

    #[test]
    fn triangle_inside_is_unchanged() {
        let p = clip_triangle(
            Vec4::new(0.0, 0.0, 0.5, 1.0),
            Vec4::new(0.5, 0.0, 0.5, 1.0),
            Vec4::new(0.0, 0.5, 0.5, 1.0),
        );
        assert_eq!(p.len, 3);
        assert_eq!(p.verts[1].bary, Vec3::Y);
    }

    #[test]
    fn triangle_outside_one_plane_is_empty() {
        let p = clip_triangle(
            Vec4::new(2.0, 0.0, 0.5, 1.0),
            Vec4::new(3.0, 0.0, 0.5, 1.0),
            Vec4::new(2.0, 0.5, 0.5, 1.0),
        );
        assert_eq!(p.triangle_count(), 0);
    }

    #[test]
    fn clipped_vertices_lie_in_the_volume_and_keep_barycentrics() {
        let (a, b, c) = (
            Vec4::new(-3.0, -0.2, 0.5, 1.0),
            Vec4::new(3.0, -0.1, 0.5, 1.0),
            Vec4::new(0.0, 3.0, 0.5, 1.0),
        );
        let p = clip_triangle(a, b, c);
        assert!(p.len >= 3);
        for v in p.vertices() {
            assert!(inside_all(v.pos), "{v:?}");
            let back = a * v.bary.x + b * v.bary.y + c * v.bary.z;
            assert!(
                (back - v.pos).abs().max_element() < 1e-5,
                "{back:?} vs {:?}",
                v.pos
            );
        }
    }
}
