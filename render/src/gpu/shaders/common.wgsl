// Shared WGSL, written once and prepended to every kernel by `gpu::shader_source`.
// Mirrors, operation for operation, accel/src/intersect.rs (ray/box, ray/triangle,
// hit order), accel/src/layout.rs (the 32-byte node and its bit fields) and
// render/src/camera.rs (RayGen::ray). Keep the two sides in step: the layout test
// (tests/tests/gpu_layout.rs) checks the structs, tests/tests/gpu_cast.rs the results.
//
// Floating point: WGSL lets an implementation assume no NaN or infinity, so no test
// here relies on seeing a NaN (the slab test keeps them out by construction, as its
// CPU twin does), and a non-finite determinant or distance is caught on the bits,
// which no compiler can fold away. Infinities from 1/0 and from the CPU are used.

// The flat node of accel::layout::Node: 32 bytes, `min` at 0, `first` at 12, `max`
// at 16, `packed` (Rust's `meta`, a reserved word in WGSL) at 28: bits 0..2 kind,
// 2..5 tag, 5..32 count.
struct Node {
    min: vec3f,
    first: u32,
    max: vec3f,
    packed: u32,
}

// accel::layout's kinds and bit fields of `packed` (kind, tag, count). The ray casters
// get Rust's values written in (gpu::kernels::node_layout_consts); the values here are
// the same, which tests/tests/gpu_kernels.rs checks.
const KIND_INTERNAL: u32 = 0u;
const KIND_LEAF: u32 = 1u;
const KIND_TRIANGLE: u32 = 2u;
const NODE_KIND_MASK: u32 = 3u;
const NODE_TAG_SHIFT: u32 = 2u;
const NODE_TAG_MASK: u32 = 7u;
const NODE_COUNT_SHIFT: u32 = 5u;

fn node_kind(packed: u32) -> u32 {
    return packed & NODE_KIND_MASK;
}
fn node_tag(packed: u32) -> u32 {
    return (packed >> NODE_TAG_SHIFT) & NODE_TAG_MASK;
}
fn node_count(packed: u32) -> u32 {
    return packed >> NODE_COUNT_SHIFT;
}

// camera::RayGen, 64 bytes.
struct RayGen {
    origin: vec3f,
    width: u32,
    forward: vec3f,
    height: u32,
    right_s: vec3f,
    sx_scale: f32,
    up_s: vec3f,
    sy_scale: f32,
}

// gpu::cast::CastParams: the one uniform of the ray casting kernels.
struct CastParams {
    rg: RayGen,
    // 1 + 2 * gamma(3), computed on the CPU in f32 (accel::intersect::ray_box)
    slab_pad: f32,
    // +inf, from the CPU: WGSL has no literal for it
    inf: f32,
    n_tris: u32,
    n_nodes: u32,
}

struct Ray {
    origin: vec3f,
    dir: vec3f,
    inv_dir: vec3f,
}

// accel::Hit. prim == NONE_ID: no hit.
struct Hit {
    t: f32,
    u: f32,
    v: f32,
    prim: u32,
}

const NONE_ID: u32 = 0xffffffffu;

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// Set by the entry point that uses ray_box, before any test (gpu::cast::CastParams):
// +inf, which WGSL cannot write as a literal, and 1 + 2 * gamma(3) as the CPU
// computes it in f32.
var<private> F32_INF: f32;
var<private> SLAB_PAD: f32;

// RayGen::ray: the ray through the centre of pixel (x, y).
fn primary_ray(rg: RayGen, x: u32, y: u32) -> Ray {
    let sx = (f32(x) + 0.5) * rg.sx_scale - 1.0;
    let sy = 1.0 - (f32(y) + 0.5) * rg.sy_scale;
    let f = rg.forward;
    let r = rg.right_s;
    let u = rg.up_s;
    let dir = vec3f(f.x + sx * r.x + sy * u.x, f.y + sx * r.y + sy * u.y, f.z + sx * r.z + sy * u.z);
    return Ray(rg.origin, dir, vec3f(1.0) / dir);
}

// Ray::octant: bit k set when direction component k is negative.
fn ray_octant(ray: Ray) -> u32 {
    return select(0u, 1u, ray.dir.x < 0.0) | select(0u, 2u, ray.dir.y < 0.0) | select(0u, 4u, ray.dir.z < 0.0);
}

// Hit::better_than: nearer first, then lower triangle id.
fn better_than(best: Hit, t: f32, prim: u32) -> bool {
    return t < best.t || (t == best.t && prim < best.prim);
}

const BOX_MISS: f32 = -1.0;

// accel::intersect::ray_box: the entry distance (>= 0) when the ray meets the box
// within (0, t_max], else BOX_MISS. An axis with a zero direction component and the
// origin on one of its planes (where 0 * inf would be NaN) constrains nothing; with
// that, no NaN reaches min/max and the builtins equal glam's and Rust's.
fn ray_box(ray: Ray, bmin: vec3f, bmax: vec3f, t_max: f32) -> f32 {
    let t0 = (bmin - ray.origin) * ray.inv_dir;
    let t1 = (bmax - ray.origin) * ray.inv_dir;
    let on_plane = (ray.dir == vec3f(0.0)) & ((ray.origin == bmin) | (ray.origin == bmax));
    let tn = select(min(t0, t1), vec3f(-F32_INF), on_plane);
    let tf = select(max(t0, t1), vec3f(F32_INF), on_plane);
    let t_enter = max(max(max(tn.x, tn.y), tn.z), 0.0);
    let t_exit = min(min(min(tf.x, tf.y), tf.z), t_max) * SLAB_PAD;
    return select(BOX_MISS, t_enter, t_enter <= t_exit);
}

// accel::intersect::ray_triangle, Möller–Trumbore, two-sided. Returns (t, u, v) with
// t > 0 for a hit, t = -1 for a miss.
fn ray_triangle(ray: Ray, v0: vec3f, v1: vec3f, v2: vec3f) -> vec3f {
    let miss = vec3f(-1.0, 0.0, 0.0);
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = cross3(ray.dir, e2);
    let det = dot3(e1, p);
    if det == 0.0 || !is_finite(det) {
        return miss;
    }
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = dot3(s, p) * inv;
    if !(u >= 0.0 && u <= 1.0) {
        return miss;
    }
    let q = cross3(s, e1);
    let v = dot3(ray.dir, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return miss;
    }
    let t = dot3(e2, q) * inv;
    if t > 0.0 && is_finite(t) {
        return vec3f(t, u, v);
    }
    return miss;
}

// Written out (not the builtins) so the order of operations is accel's.
fn cross3(a: vec3f, b: vec3f) -> vec3f {
    return vec3f(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
fn dot3(a: vec3f, b: vec3f) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

// accel::intersect::Watertight (Woop, Benthin and Wald 2013): the per-ray shear onto
// the axis of the largest direction component. `k` = (kx, ky, kz).
struct WtRay {
    k: vec3u,
    shear: vec3f,
    valid: u32,
}

fn wt_setup(ray: Ray) -> WtRay {
    let a = abs(ray.dir);
    var kz = 2u;
    if a.x >= a.y && a.x >= a.z {
        kz = 0u;
    } else if a.y >= a.z {
        kz = 1u;
    }
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    let dz = ray.dir[kz];
    if dz < 0.0 {
        let s = kx;
        kx = ky;
        ky = s;
    }
    let valid = select(0u, 1u, dz != 0.0 && is_finite(dz));
    return WtRay(vec3u(kx, ky, kz), vec3f(ray.dir[kx] / dz, ray.dir[ky] / dz, 1.0 / dz), valid);
}

// a * b - c * d with one rounding error at most 1.5 ulp (Kahan, with explicit fma so
// no compiler contraction can change it from one call site to another).
fn diff_of_products(a: f32, b: f32, c: f32, d: f32) -> f32 {
    let w = c * d;
    let e = fma(-c, d, w);
    let f = fma(a, b, -w);
    return f + e;
}

// The 2D edge function p.x * q.y - p.y * q.x, evaluated with (p, q) in a canonical
// order and negated when swapped: the two triangles of a shared edge get exactly
// opposite values, which is what makes the test watertight without f64.
fn edge2(p: vec2f, q: vec2f) -> f32 {
    if p.x < q.x || (p.x == q.x && p.y < q.y) {
        return diff_of_products(p.x, q.y, p.y, q.x);
    }
    return -diff_of_products(q.x, p.y, q.y, p.x);
}

// gamma(n) of Higham / pbrt: the relative error bound of n f32 roundings.
const WT_EPS: f32 = 5.9604645e-8;
const WT_GAMMA2: f32 = 2.0 * WT_EPS / (1.0 - 2.0 * WT_EPS);
const WT_GAMMA3: f32 = 3.0 * WT_EPS / (1.0 - 3.0 * WT_EPS);
const WT_GAMMA5: f32 = 5.0 * WT_EPS / (1.0 - 5.0 * WT_EPS);

fn max3_abs(p: vec3f) -> f32 {
    return max(max(abs(p.x), abs(p.y)), abs(p.z));
}

// pbrt's bound on the rounding error of the watertight test's t, from the sheared
// vertices (x, y; h their heights before the shear, z after it), the edge values e and
// rcp = 1 / det: the CPU's `watertight_error::t_error` (a hit whose t is not above it
// may lie behind the origin). First order, as on the CPU; and WGSL promises less than
// IEEE rounding for fma (it may be unfused) and for division (2.5 ulp), so here it is
// the CPU's bound, not a proof for this arithmetic.
fn wt_t_error(x: vec3f, y: vec3f, h: vec3f, z: vec3f, e: vec3f, rcp: f32) -> f32 {
    let mx = max3_abs(x);
    let my = max3_abs(y);
    let mh = max3_abs(h);
    let mz = max3_abs(z);
    let me = max3_abs(e);
    let dz = WT_GAMMA3 * mz;
    let dx = WT_GAMMA5 * (mx + mh);
    let dy = WT_GAMMA5 * (my + mh);
    let de = 2.0 * (WT_GAMMA2 * mx * my + dy * mx + dx * my);
    return 3.0 * (WT_GAMMA3 * me * mz + de * mz + dz * me) * abs(rcp);
}

// The watertight test, two-sided, a zero edge value inside. Returns (t, u, v) with
// t above its error bound for a hit, t = -1 for a miss (as ray_triangle).
fn ray_triangle_wt(wr: WtRay, ray: Ray, v0: vec3f, v1: vec3f, v2: vec3f) -> vec3f {
    let miss = vec3f(-1.0, 0.0, 0.0);
    if wr.valid == 0u {
        return miss;
    }
    let kx = wr.k.x;
    let ky = wr.k.y;
    let kz = wr.k.z;
    let a = v0 - ray.origin;
    let b = v1 - ray.origin;
    let c = v2 - ray.origin;
    let pa = vec2f(fma(-wr.shear.x, a[kz], a[kx]), fma(-wr.shear.y, a[kz], a[ky]));
    let pb = vec2f(fma(-wr.shear.x, b[kz], b[kx]), fma(-wr.shear.y, b[kz], b[ky]));
    let pc = vec2f(fma(-wr.shear.x, c[kz], c[kx]), fma(-wr.shear.y, c[kz], c[ky]));
    let u = edge2(pc, pb);
    let v = edge2(pa, pc);
    let w = edge2(pb, pa);
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return miss;
    }
    let det = u + v + w;
    if det == 0.0 || !is_finite(det) {
        return miss;
    }
    let z = vec3f(wr.shear.z * a[kz], wr.shear.z * b[kz], wr.shear.z * c[kz]);
    let t_scaled = u * z.x + v * z.y + w * z.z;
    let rcp = 1.0 / det;
    let t = t_scaled * rcp;
    let bu = v * rcp;
    let bv = w * rcp;
    // within rounding of the origin: no hit
    let h = vec3f(a[kz], b[kz], c[kz]);
    let dt = wt_t_error(vec3f(pa.x, pb.x, pc.x), vec3f(pa.y, pb.y, pc.y), h, z, vec3f(u, v, w), rcp);
    if !(t > dt && is_finite(t) && is_finite(bu) && is_finite(bv)) {
        return miss;
    }
    return vec3f(t, bu, bv);
}
