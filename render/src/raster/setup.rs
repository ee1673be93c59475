//! Triangle setup shared by the software rasterizers: transform, back-face culling,
//! clipping, projection, edge functions with a top-left fill rule, the conservative pixel
//! rectangle, and per-sample coverage, depth and perspective-correct barycentrics.
//!
//! Conventions every rasterizer here follows (and `raster_setup.wgsl` mirrors):
//! - **Samples** are pixel centres in NDC, computed exactly as `RayGen::ray` does:
//!   `sx = (x + 0.5) * sx_scale - 1`, `sy = 1 - (y + 0.5) * sy_scale` (see [`Viewport`]).
//!   The edge functions are evaluated in NDC at those very f32 values, so a rasterizer
//!   and a ray caster look at the same points.
//! - **Edge functions** are evaluated from a canonical endpoint order (the
//!   lexicographically smaller NDC point first) and then negated where the triangle runs
//!   the edge the other way. Two triangles sharing an edge therefore compute bit-identical
//!   values there, with opposite signs: with the **top-left rule** for samples exactly on
//!   the edge (left edges and top edges own them; "top" = interior below, y up in NDC),
//!   every sample on a shared edge is covered exactly once, in f32, without fixed point.
//! - **Orientation** comes from [`clip::facing_det`] of the unclipped triangle (valid
//!   across `w = 0`), so the cull decision and the sign of the edge functions agree.
//! - **Depth** is the interpolated `1/w` (`w` = eye-space depth = the ray's `t`), larger
//!   is nearer; it is linear in screen space, positive after near-plane clipping, and in
//!   f32 it resolves depth to about 1e-7 relative (z/w near 1 would give ~1e-5).
//!   Rasterizers order fragments by `(1/w larger, then triangle id smaller)`.
//! - **Barycentrics** of the *original* triangle travel through clipping
//!   (`ClipVertex::bary`) and are interpolated perspective-correctly.

use super::clip::{self, ClipVertex};
use crate::camera::{Camera, ClipTransform, RayGen};
use glam::{Vec2, Vec3, Vec4};

/// Whether back faces are culled. The methods take it from the stage plan
/// ([`RasterStages::from_plan`]); [`Cull::for_scene`] (the scene's own `two_sided`
/// flag) is for direct callers of the rasterizers (tests, tools).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cull {
    None,
    Back,
}

impl Cull {
    pub fn for_scene(scene: &crate::Scene) -> Cull {
        if scene.two_sided {
            Cull::None
        } else {
            Cull::Back
        }
    }
}

/// The per-triangle frustum work of setup.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrustumTest {
    /// Outcodes, trivial rejection, clipping of the triangles that cross a plane: safe
    /// for every scene (plan off).
    Clip,
    /// Outcodes and trivial rejection, no clipper: the plan found no triangle that
    /// crosses (or lies within rounding of) a plane.
    RejectOnly,
    /// Nothing: the plan found every triangle inside all six planes.
    None,
}

impl FrustumTest {
    /// The value of `FRUSTUM` in raster_setup.wgsl.
    pub fn wgsl_value(&self) -> u32 {
        match self {
            FrustumTest::Clip => 2,
            FrustumTest::RejectOnly => 1,
            FrustumTest::None => 0,
        }
    }
}

/// What setup runs per triangle: the stages a stage plan may leave out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RasterStages {
    pub cull: Cull,
    pub frustum: FrustumTest,
}

impl RasterStages {
    /// Every stage, no culling: what is safe without analysis (plan off).
    pub const EVERY: RasterStages = RasterStages {
        cull: Cull::None,
        frustum: FrustumTest::Clip,
    };

    /// The stages a plan asks for (`None`: plan off, [`RasterStages::EVERY`]).
    pub fn from_plan(plan: Option<&crate::analysis::StagePlan>) -> RasterStages {
        let Some(p) = plan else {
            return RasterStages::EVERY;
        };
        RasterStages {
            cull: if p.cull_allowed.value {
                Cull::Back
            } else {
                Cull::None
            },
            frustum: if p.clip_needed.value {
                FrustumTest::Clip
            } else if p.frustum_test_needed.value {
                FrustumTest::RejectOnly
            } else {
                FrustumTest::None
            },
        }
    }

    /// The plan's reasons for what these stages leave out (empty for `EVERY`).
    pub fn skipped(&self, plan: Option<&crate::analysis::StagePlan>) -> Vec<String> {
        let mut v = Vec::new();
        let Some(p) = plan else {
            return v;
        };
        match self.frustum {
            FrustumTest::Clip => {}
            FrustumTest::RejectOnly => {
                v.push(format!("clipping ({})", p.clip_needed.reason));
            }
            FrustumTest::None => {
                v.push(format!("clipping ({})", p.clip_needed.reason));
                v.push(format!(
                    "frustum test and rejection ({})",
                    p.frustum_test_needed.reason
                ));
            }
        }
        if self.cull == Cull::Back {
            v.push(format!(
                "back-facing triangles, culled ({})",
                p.cull_allowed.reason
            ));
        }
        v
    }
}

/// The image and the sample positions of its pixel centres, with the same scale factors
/// as the ray generator (`RayGen::sx_scale = 2/W`, `sy_scale = 2/H`).
#[derive(Clone, Copy, Debug)]
pub struct Viewport {
    pub width: u32,
    pub height: u32,
    pub sx_scale: f32,
    pub sy_scale: f32,
}

impl Viewport {
    pub fn from_raygen(rg: &RayGen) -> Viewport {
        Viewport {
            width: rg.width,
            height: rg.height,
            sx_scale: rg.sx_scale,
            sy_scale: rg.sy_scale,
        }
    }
    pub fn for_camera(cam: &Camera) -> Viewport {
        Viewport::from_raygen(&cam.raygen())
    }
    /// NDC x of the centre of column `x` (bit-identical to `RayGen::ray`).
    #[inline(always)]
    pub fn sample_x(&self, x: u32) -> f32 {
        (x as f32 + 0.5) * self.sx_scale - 1.0
    }
    /// NDC y of the centre of row `y` (row 0 at the top; bit-identical to `RayGen::ray`).
    #[inline(always)]
    pub fn sample_y(&self, y: u32) -> f32 {
        1.0 - (y as f32 + 0.5) * self.sy_scale
    }
}

/// Inclusive pixel rectangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl PixelRect {
    pub fn pixels(&self) -> u64 {
        (self.x1 - self.x0 + 1) as u64 * (self.y1 - self.y0 + 1) as u64
    }
}

/// One edge function, already oriented so the triangle's interior is positive:
/// `value(p) = sign * ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x))` with
/// `(a, b)` the edge's endpoints in canonical order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    pub ax: f32,
    pub ay: f32,
    pub dx: f32,
    pub dy: f32,
    /// +1 or -1 (exact, so the negation is exact).
    pub sign: f32,
    /// Top-left rule: whether samples with value exactly 0 belong to this triangle.
    pub owns_zero: bool,
}

impl Edge {
    /// The edge from `p` to `q` of a triangle with orientation `orient` (+1: counter-
    /// clockwise in NDC, y up; -1: clockwise).
    pub fn new(p: Vec2, q: Vec2, orient: f32) -> Edge {
        let forward = p.x < q.x || (p.x == q.x && p.y <= q.y);
        let (a, b, flip) = if forward { (p, q, 1.0) } else { (q, p, -1.0) };
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let sign = orient * flip;
        // Gradient of the oriented value; it points into the triangle.
        let (gx, gy) = (-sign * dy, sign * dx);
        let owns_zero = gx > 0.0 || (gx == 0.0 && gy < 0.0);
        Edge {
            ax: a.x,
            ay: a.y,
            dx,
            dy,
            sign,
            owns_zero,
        }
    }
    #[inline(always)]
    pub fn value(&self, sx: f32, sy: f32) -> f32 {
        self.sign * (self.dx * (sy - self.ay) - self.dy * (sx - self.ax))
    }
    #[inline(always)]
    pub fn covers(&self, e: f32) -> bool {
        e > 0.0 || (e == 0.0 && self.owns_zero)
    }
}

/// A screen-space triangle (one fan piece of a clipped triangle) ready to sample.
/// Edge `k` is the one opposite vertex `k`, so its value is proportional to vertex `k`'s
/// screen-space weight.
#[derive(Clone, Copy, Debug)]
pub struct ScreenTri {
    /// Id of the original triangle.
    pub id: u32,
    pub edges: [Edge; 3],
    /// `1/w` of the three vertices.
    pub inv_w: [f32; 3],
    /// Original-triangle barycentrics of the three vertices, divided by `w`.
    pub bary_w: [Vec3; 3],
    /// Pixels whose centres may be covered (conservative; `sample` decides exactly).
    pub rect: PixelRect,
}

/// A covered sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
    /// Interpolated `1/w` (larger is nearer).
    pub inv_w: f32,
    /// Perspective-correct barycentrics of the original triangle's vertices 1 and 2.
    pub u: f32,
    pub v: f32,
}

/// Edges steeper than this (|dy| >= ROW_SPAN_MIN_SLOPE * |dx|) narrow a row's span;
/// flatter ones are left to the pixel rectangle, where x* = a.x + dx (sy - a.y) / dy
/// would be ill-conditioned.
pub const ROW_SPAN_MIN_SLOPE: f32 = 1e-2;
/// Pixels added on each side of a row's span for rounding (of x* and of the sample test).
pub const ROW_SPAN_MARGIN: f32 = 2.0;
/// Rectangles narrower than this many pixels are scanned whole: narrowing would cost
/// more than the samples it saves.
pub const ROW_SPAN_MIN_WIDTH: u32 = 16;

impl ScreenTri {
    /// Columns `(x0, x1)` of the row at NDC `sy` that may hold covered samples: the
    /// rectangle's columns narrowed by the triangle's steep edges, widened by
    /// `ROW_SPAN_MARGIN` pixels. Conservative (f32 error of x* is ~1e-5 NDC, the margin
    /// two pixels), so scanning the span instead of the rectangle's row changes no result,
    /// only the number of samples tested. `None` when empty.
    #[inline]
    pub fn row_span(&self, sy: f32, vp: &Viewport) -> Option<(u32, u32)> {
        if self.rect.x1 - self.rect.x0 < ROW_SPAN_MIN_WIDTH {
            return Some((self.rect.x0, self.rect.x1));
        }
        let (mut lo, mut hi) = (self.rect.x0 as f32, self.rect.x1 as f32);
        for e in &self.edges {
            // not `<`: an edge whose slope test is NaN is skipped too
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(e.dy.abs() >= ROW_SPAN_MIN_SLOPE * e.dx.abs()) || e.dy == 0.0 {
                continue;
            }
            let xs = e.ax + e.dx * (sy - e.ay) / e.dy;
            let px = (xs + 1.0) / vp.sx_scale - 0.5;
            if !px.is_finite() {
                continue;
            }
            // The value grows with x when -sign * dy > 0: inside to the right of x*.
            if -e.sign * e.dy > 0.0 {
                lo = lo.max(floor(px) - ROW_SPAN_MARGIN);
            } else {
                hi = hi.min(ceil(px) + ROW_SPAN_MARGIN);
            }
        }
        (lo <= hi).then_some((lo as u32, hi as u32))
    }

    /// Coverage of the sample at NDC `(sx, sy)` with the top-left rule: the three edge
    /// values and their sum, `None` when not covered.
    #[inline(always)]
    fn coverage(&self, sx: f32, sy: f32) -> Option<([f32; 3], f32)> {
        let e0 = self.edges[0].value(sx, sy);
        let e1 = self.edges[1].value(sx, sy);
        let e2 = self.edges[2].value(sx, sy);
        if !(self.edges[0].covers(e0) && self.edges[1].covers(e1) && self.edges[2].covers(e2)) {
            return None;
        }
        let sum = e0 + e1 + e2;
        (sum > 0.0).then_some(([e0, e1, e2], sum))
    }

    /// The depth `1/w` of the sample at NDC `(sx, sy)` when covered: what a z-buffer
    /// needs (the same bits as `sample(..).inv_w`).
    #[inline(always)]
    pub fn sample_depth(&self, sx: f32, sy: f32) -> Option<f32> {
        let ([e0, e1, e2], sum) = self.coverage(sx, sy)?;
        Some((e0 * self.inv_w[0] + e1 * self.inv_w[1] + e2 * self.inv_w[2]) / sum)
    }

    /// Coverage of the sample at NDC `(sx, sy)` with the top-left rule, and its depth
    /// and barycentrics.
    #[inline(always)]
    pub fn sample(&self, sx: f32, sy: f32) -> Option<Fragment> {
        let ([e0, e1, e2], sum) = self.coverage(sx, sy)?;
        let num = e0 * self.inv_w[0] + e1 * self.inv_w[1] + e2 * self.inv_w[2];
        let inv_w = num / sum;
        let b = (self.bary_w[0] * e0 + self.bary_w[1] * e1 + self.bary_w[2] * e2) / num;
        Some(Fragment {
            inv_w,
            u: b.y,
            v: b.z,
        })
    }
}

/// `f32::floor` without the libm call that x86-64 without SSE4.1 makes of it (it is hot
/// in setup and row spans); the same value for every finite input.
#[inline(always)]
fn floor(x: f32) -> f32 {
    // not `>=`: NaN must take this branch
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(x.abs() < 8_388_608.0) {
        return x; // |x| >= 2^23 is integral already (or NaN, passed on)
    }
    let i = x as i32 as f32;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

/// `f32::ceil`, as `floor` above.
#[inline(always)]
fn ceil(x: f32) -> f32 {
    -floor(-x)
}

/// Whether fragment `(inv_w, id)` beats the stored `(best_inv_w, best_id)`: nearer, or
/// as near with a lower id. `best_id == u32::MAX` with `best_inv_w == 0` is empty.
#[inline(always)]
pub fn fragment_wins(inv_w: f32, id: u32, best_inv_w: f32, best_id: u32) -> bool {
    inv_w > best_inv_w || (inv_w == best_inv_w && id < best_id)
}

/// What happened to one triangle in setup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetupOutcome {
    /// Seen edge-on (determinant 0 or not finite, never visible).
    Culled,
    /// Back-facing, culled (with `Cull::Back` only).
    BackFace,
    /// Entirely outside the view volume, or clipped away.
    Clipped,
    /// Emitted `pieces` screen triangles (1..=7; 0 when every piece was off screen
    /// after rounding); `clipped` when some vertex lay outside the view volume.
    Emitted { pieces: usize, clipped: bool },
}

/// Transforms triangle `id` (world-space vertices) with `ct` and sets it up:
/// `emit` is called with each screen triangle of its clipped fan, in fan order. Every
/// frustum stage runs ([`FrustumTest::Clip`]).
pub fn setup_triangle(
    id: u32,
    verts: [Vec3; 3],
    ct: &ClipTransform,
    cull: Cull,
    vp: &Viewport,
    emit: impl FnMut(ScreenTri),
) -> SetupOutcome {
    let stages = RasterStages {
        cull,
        frustum: FrustumTest::Clip,
    };
    setup_triangle_with(id, verts, ct, &stages, vp, emit)
}

/// [`setup_triangle`] with the stages of a plan: with [`FrustumTest::RejectOnly`] a
/// triangle wholly outside a plane is rejected and any other goes unclipped, with
/// [`FrustumTest::None`] every triangle goes unclipped. Both are exact only where the
/// plan said so (no triangle crosses or nearly touches a plane, resp. every triangle is
/// inside all of them): then the clipper would have returned the triangle itself.
pub fn setup_triangle_with(
    id: u32,
    verts: [Vec3; 3],
    ct: &ClipTransform,
    stages: &RasterStages,
    vp: &Viewport,
    mut emit: impl FnMut(ScreenTri),
) -> SetupOutcome {
    let c = verts.map(|p| ct.apply(p));
    let det = clip::facing_det(c[0], c[1], c[2]);
    if det == 0.0 || !det.is_finite() {
        return SetupOutcome::Culled;
    }
    if stages.cull == Cull::Back && det < 0.0 {
        return SetupOutcome::BackFace;
    }
    let orient = if det > 0.0 { 1.0 } else { -1.0 };
    let clipped = match stages.frustum {
        FrustumTest::None => false,
        FrustumTest::RejectOnly => {
            let (a, b, cc) = (
                clip::outcode(c[0]),
                clip::outcode(c[1]),
                clip::outcode(c[2]),
            );
            if a & b & cc != 0 {
                return SetupOutcome::Clipped;
            }
            false
        }
        FrustumTest::Clip => (clip::outcode(c[0]) | clip::outcode(c[1]) | clip::outcode(c[2])) != 0,
    };
    if !clipped {
        // The common case, without the clipper's 9-vertex buffers.
        let v = [
            ClipVertex {
                pos: c[0],
                bary: Vec3::X,
            },
            ClipVertex {
                pos: c[1],
                bary: Vec3::Y,
            },
            ClipVertex {
                pos: c[2],
                bary: Vec3::Z,
            },
        ];
        let t = screen_triangle(id, &v, orient, vp);
        let pieces = t.is_some() as usize;
        if let Some(t) = t {
            emit(t);
        }
        return SetupOutcome::Emitted { pieces, clipped };
    }
    let poly = clip::clip_triangle(c[0], c[1], c[2]);
    if poly.triangle_count() == 0 {
        return SetupOutcome::Clipped;
    }
    let mut n = 0;
    for i in 0..poly.triangle_count() {
        if let Some(t) = screen_triangle(id, &poly.fan_triangle(i), orient, vp) {
            emit(t);
            n += 1;
        }
    }
    SetupOutcome::Emitted { pieces: n, clipped }
}

/// Projects one clipped triangle (all `w > 0`) and builds its edges and pixel rectangle.
/// `None` when it covers no pixel rectangle (off screen after rounding, or non-finite).
pub fn screen_triangle(
    id: u32,
    v: &[ClipVertex; 3],
    orient: f32,
    vp: &Viewport,
) -> Option<ScreenTri> {
    let inv_w = [1.0 / v[0].pos.w, 1.0 / v[1].pos.w, 1.0 / v[2].pos.w];
    let p: [Vec2; 3] =
        std::array::from_fn(|k| Vec2::new(v[k].pos.x / v[k].pos.w, v[k].pos.y / v[k].pos.w));
    let rect = pixel_rect(p, vp)?;
    let edges = [
        Edge::new(p[1], p[2], orient),
        Edge::new(p[2], p[0], orient),
        Edge::new(p[0], p[1], orient),
    ];
    let bary_w = [
        v[0].bary * inv_w[0],
        v[1].bary * inv_w[1],
        v[2].bary * inv_w[2],
    ];
    Some(ScreenTri {
        id,
        edges,
        inv_w,
        bary_w,
        rect,
    })
}

/// The pixels whose centres can lie in the NDC bounding box of `p`, widened by one pixel
/// each way for rounding, clamped to the image. `None` when empty or non-finite.
pub fn pixel_rect(p: [Vec2; 3], vp: &Viewport) -> Option<PixelRect> {
    let (min, max) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
    if !(min.is_finite() && max.is_finite()) {
        return None;
    }
    // Invert sx = (x + 0.5) * sx_scale - 1 and sy = 1 - (y + 0.5) * sy_scale.
    let fx0 = floor((min.x + 1.0) / vp.sx_scale - 0.5) - 1.0;
    let fx1 = ceil((max.x + 1.0) / vp.sx_scale - 0.5) + 1.0;
    let fy0 = floor((1.0 - max.y) / vp.sy_scale - 0.5) - 1.0;
    let fy1 = ceil((1.0 - min.y) / vp.sy_scale - 0.5) + 1.0;
    let (wm, hm) = ((vp.width - 1) as f32, (vp.height - 1) as f32);
    if fx1 < 0.0 || fy1 < 0.0 || fx0 > wm || fy0 > hm {
        return None;
    }
    Some(PixelRect {
        x0: fx0.max(0.0) as u32,
        y0: fy0.max(0.0) as u32,
        x1: fx1.min(wm) as u32,
        y1: fy1.min(hm) as u32,
    })
}

/// Clip-space position of a world point (for tests and tools).
pub fn to_clip(ct: &ClipTransform, p: Vec3) -> Vec4 {
    ct.apply(p)
}
