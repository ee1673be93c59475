// Triangle setup shared by the GPU software rasterizers. Mirrors render/src/raster/
// clip.rs and setup.rs (read their notes for the why): clipping in homogeneous clip
// space, the clip-space facing test, projection, canonical edge functions with the
// top-left rule, the conservative pixel rectangle, and per-sample coverage, 1/w depth
// and perspective-correct barycentrics of the original triangle. Needs common.wgsl
// (RayGen, is_finite) before it.

// The uniform of the rasterizer kernels (raster::gpu_triangle::RasterParams), 144 bytes.
struct RasterParams {
    rg: RayGen,
    // camera.clip_transform().m, column-major (glam's to_cols_array), applied to
    // p - rg.origin (see to_clip)
    view_proj: mat4x4f,
    n_tris: u32,
    // 1: cull back faces (the stage plan allows it)
    cull_back: u32,
    pad0: u32,
    pad1: u32,
}

// The per-triangle frustum work, written in by the Rust side from the stage plan
// (setup::FrustumTest): 2 outcodes, rejection and clipping (plan off); 1 outcodes and
// rejection only (no triangle crosses a plane); 0 nothing (every triangle inside). A
// constant, so the stages left out are compiled out.
const FRUSTUM: u32 = 2u;

const MAX_CLIP_VERTICES: u32 = 9u;

// camera::ClipTransform::apply: the vertex made eye-relative first, then rotated and
// projected (no translation column to cancel 10^6 from the origin).
fn to_clip(m: mat4x4f, eye: vec3f, p: vec3f) -> vec4f {
    return m * vec4f(p - eye, 1.0);
}

struct ClipVertex {
    pos: vec4f,
    // barycentrics in the original triangle
    bary: vec3f,
}

struct ClipPoly {
    v: array<ClipVertex, 9>,
    len: u32,
}

// Planes: left, right, bottom, top, near (z >= 0), far (z <= w); >= 0 inside.
fn plane_distance(p: vec4f, k: u32) -> f32 {
    switch k {
        case 0u: { return p.x + p.w; }
        case 1u: { return p.w - p.x; }
        case 2u: { return p.y + p.w; }
        case 3u: { return p.w - p.y; }
        case 4u: { return p.z; }
        default: { return p.w - p.z; }
    }
}

fn outcode(p: vec4f) -> u32 {
    var c = 0u;
    for (var k = 0u; k < 6u; k++) {
        if plane_distance(p, k) < 0.0 {
            c |= 1u << k;
        }
    }
    return c;
}

// From the inside vertex towards the outside one, then the plane's coordinate exact.
fn clip_intersect(vi: ClipVertex, vo: ClipVertex, k: u32) -> ClipVertex {
    let di = plane_distance(vi.pos, k);
    let dout = plane_distance(vo.pos, k);
    let s = di / (di - dout);
    var pos = vi.pos + (vo.pos - vi.pos) * s;
    let bary = vi.bary + (vo.bary - vi.bary) * s;
    switch k {
        case 0u: { pos.x = -pos.w; }
        case 1u: { pos.x = pos.w; }
        case 2u: { pos.y = -pos.w; }
        case 3u: { pos.y = pos.w; }
        case 4u: { pos.z = 0.0; }
        default: { pos.z = pos.w; }
    }
    return ClipVertex(pos, bary);
}

// One Sutherland–Hodgman step, in place. Pushes past MAX_CLIP_VERTICES (possible only
// for slivers whose rounded distances zigzag around a plane) are dropped. The
// intersection has one call site, so the compiler's choices of fused multiply-adds
// are the same for every edge (two triangles sharing an edge get the same point).
fn clip_plane(poly: ptr<function, ClipPoly>, k: u32) {
    var out: ClipPoly;
    out.len = 0u;
    let n = (*poly).len;
    for (var i = 0u; i < n; i++) {
        let a = (*poly).v[i];
        let b = (*poly).v[select(i + 1u, 0u, i + 1u == n)];
        let a_in = plane_distance(a.pos, k) >= 0.0;
        let b_in = plane_distance(b.pos, k) >= 0.0;
        if a_in && out.len < MAX_CLIP_VERTICES {
            out.v[out.len] = a;
            out.len += 1u;
        }
        if a_in != b_in && out.len < MAX_CLIP_VERTICES {
            var vin = b;
            var vout = a;
            if a_in {
                vin = a;
                vout = b;
            }
            out.v[out.len] = clip_intersect(vin, vout, k);
            out.len += 1u;
        }
    }
    *poly = out;
}

// Clips against the planes in `crossing` (bits as outcode); len 0 when nothing is left.
fn clip_triangle(a: vec4f, b: vec4f, c: vec4f, crossing: u32) -> ClipPoly {
    var poly: ClipPoly;
    poly.v[0] = ClipVertex(a, vec3f(1.0, 0.0, 0.0));
    poly.v[1] = ClipVertex(b, vec3f(0.0, 1.0, 0.0));
    poly.v[2] = ClipVertex(c, vec3f(0.0, 0.0, 1.0));
    poly.len = 3u;
    for (var k = 0u; k < 6u; k++) {
        if (crossing & (1u << k)) != 0u {
            clip_plane(&poly, k);
            if poly.len < 3u {
                poly.len = 0u;
                return poly;
            }
        }
    }
    return poly;
}

// raster::clip::facing_det: > 0 when the front (CCW side) faces the eye.
fn facing_det(a: vec4f, b: vec4f, c: vec4f) -> f32 {
    return a.x * (b.y * c.w - b.w * c.y) - a.y * (b.x * c.w - b.w * c.x) + a.w * (b.x * c.y - b.y * c.x);
}

// setup::Edge: value = sign * ((b - a) x (s - a)) from the canonical endpoint order.
struct Edge {
    a: vec2f,
    d: vec2f,
    sign: f32,
    owns_zero: bool,
}

fn make_edge(p: vec2f, q: vec2f, orient: f32) -> Edge {
    let fwd = p.x < q.x || (p.x == q.x && p.y <= q.y);
    let a = select(q, p, fwd);
    let b = select(p, q, fwd);
    let d = b - a;
    let sign = orient * select(-1.0, 1.0, fwd);
    let gx = -sign * d.y;
    let gy = sign * d.x;
    return Edge(a, d, sign, gx > 0.0 || (gx == 0.0 && gy < 0.0));
}

// An explicit fma: the rounding is then the same wherever the compiler inlines this
// (a contracted a*b - c*d could round differently at different call sites, and the
// two triangles of a shared edge evaluate it at different sites).
fn edge_value(e: Edge, s: vec2f) -> f32 {
    return e.sign * fma(e.d.x, s.y - e.a.y, -(e.d.y * (s.x - e.a.x)));
}

fn edge_covers(e: Edge, value: f32) -> bool {
    return value > 0.0 || (value == 0.0 && e.owns_zero);
}

// setup::ScreenTri. Edge k is opposite vertex k. rect: inclusive x0, y0, x1, y1.
struct ScreenTri {
    e0: Edge,
    e1: Edge,
    e2: Edge,
    inv_w: vec3f,
    bw0: vec3f,
    bw1: vec3f,
    bw2: vec3f,
    rect: vec4u,
    valid: bool,
}

// NDC of pixel centres, the formula of primary_ray, with explicit fmas so every call
// site gives the same bits (primary_ray itself may differ from these by an ulp where the
// compiler leaves its multiply-add unfused; ~1e-7 NDC, below the ray/matrix mismatch).
fn sample_x(rg: RayGen, x: u32) -> f32 {
    return fma(f32(x) + 0.5, rg.sx_scale, -1.0);
}
fn sample_y(rg: RayGen, y: u32) -> f32 {
    return fma(-(f32(y) + 0.5), rg.sy_scale, 1.0);
}

// setup::pixel_rect; valid == false when empty or non-finite.
fn pixel_rect(p0: vec2f, p1: vec2f, p2: vec2f, rg: RayGen, rect: ptr<function, vec4u>) -> bool {
    let mn = min(min(p0, p1), p2);
    let mx = max(max(p0, p1), p2);
    if !(is_finite(mn.x) && is_finite(mn.y) && is_finite(mx.x) && is_finite(mx.y)) {
        return false;
    }
    let fx0 = floor((mn.x + 1.0) / rg.sx_scale - 0.5) - 1.0;
    let fx1 = ceil((mx.x + 1.0) / rg.sx_scale - 0.5) + 1.0;
    let fy0 = floor((1.0 - mx.y) / rg.sy_scale - 0.5) - 1.0;
    let fy1 = ceil((1.0 - mn.y) / rg.sy_scale - 0.5) + 1.0;
    let wm = f32(rg.width - 1u);
    let hm = f32(rg.height - 1u);
    if fx1 < 0.0 || fy1 < 0.0 || fx0 > wm || fy0 > hm {
        return false;
    }
    *rect = vec4u(u32(max(fx0, 0.0)), u32(max(fy0, 0.0)), u32(min(fx1, wm)), u32(min(fy1, hm)));
    return true;
}

// setup::screen_triangle: one clipped triangle (all w > 0) ready to sample.
fn screen_triangle(v0: ClipVertex, v1: ClipVertex, v2: ClipVertex, orient: f32, rg: RayGen) -> ScreenTri {
    var t: ScreenTri;
    t.inv_w = vec3f(1.0 / v0.pos.w, 1.0 / v1.pos.w, 1.0 / v2.pos.w);
    let p0 = v0.pos.xy / v0.pos.w;
    let p1 = v1.pos.xy / v1.pos.w;
    let p2 = v2.pos.xy / v2.pos.w;
    var rect: vec4u;
    t.valid = pixel_rect(p0, p1, p2, rg, &rect);
    t.rect = rect;
    t.e0 = make_edge(p1, p2, orient);
    t.e1 = make_edge(p2, p0, orient);
    t.e2 = make_edge(p0, p1, orient);
    t.bw0 = v0.bary * t.inv_w.x;
    t.bw1 = v1.bary * t.inv_w.y;
    t.bw2 = v2.bary * t.inv_w.z;
    return t;
}

// setup::Fragment.
struct Fragment {
    covered: bool,
    // interpolated 1/w, larger is nearer
    inv_w: f32,
    u: f32,
    v: f32,
}

fn sample_tri(t: ScreenTri, s: vec2f) -> Fragment {
    var f = Fragment(false, 0.0, 0.0, 0.0);
    let e0 = edge_value(t.e0, s);
    let e1 = edge_value(t.e1, s);
    let e2 = edge_value(t.e2, s);
    if !(edge_covers(t.e0, e0) && edge_covers(t.e1, e1) && edge_covers(t.e2, e2)) {
        return f;
    }
    let sum = e0 + e1 + e2;
    if !(sum > 0.0) {
        return f;
    }
    let num = e0 * t.inv_w.x + e1 * t.inv_w.y + e2 * t.inv_w.z;
    let b = (t.bw0 * e0 + t.bw1 * e1 + t.bw2 * e2) / num;
    return Fragment(true, num / sum, b.y, b.z);
}

// setup::ScreenTri::row_span: the columns (x, y inclusive) of the row at NDC sy that
// may hold covered samples, rect narrowed by the steep edges and widened by 2 pixels
// (rects under 16 pixels wide are scanned whole); empty when x > y.
const ROW_SPAN_MIN_SLOPE: f32 = 1e-2;
const ROW_SPAN_MARGIN: f32 = 2.0;

fn edge_bound(e: Edge, sy: f32, rg: RayGen, span: ptr<function, vec2f>) {
    if !(abs(e.d.y) >= ROW_SPAN_MIN_SLOPE * abs(e.d.x)) || e.d.y == 0.0 {
        return;
    }
    let xs = e.a.x + e.d.x * (sy - e.a.y) / e.d.y;
    let px = (xs + 1.0) / rg.sx_scale - 0.5;
    if !is_finite(px) {
        return;
    }
    if -e.sign * e.d.y > 0.0 {
        (*span).x = max((*span).x, floor(px) - ROW_SPAN_MARGIN);
    } else {
        (*span).y = min((*span).y, ceil(px) + ROW_SPAN_MARGIN);
    }
}

const ROW_SPAN_MIN_WIDTH: u32 = 16u;

fn row_span(t: ScreenTri, sy: f32, rg: RayGen) -> vec2u {
    if t.rect.z - t.rect.x < ROW_SPAN_MIN_WIDTH {
        return vec2u(t.rect.x, t.rect.z);
    }
    var span = vec2f(f32(t.rect.x), f32(t.rect.z));
    edge_bound(t.e0, sy, rg, &span);
    edge_bound(t.e1, sy, rg, &span);
    edge_bound(t.e2, sy, rg, &span);
    if span.x > span.y {
        return vec2u(1u, 0u);
    }
    return vec2u(u32(span.x), u32(span.y));
}
