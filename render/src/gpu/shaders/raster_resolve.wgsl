// From "triangle id covers this pixel" to a HitBuffer entry, shared by every GPU
// rasterizer; mirrors render/src/raster/resolve.rs. Append after common.wgsl.
//
// resolve_hit: the pixel's ray against the original triangle with common.wgsl's
// ray_triangle (the ray casters' own test, so t, u, v match theirs bit for bit where
// they agree on the triangle). Where that test misses (a sample within rounding of an
// edge, covered by the rasterizer's own rules), the ray's intersection with the
// triangle's plane, barycentrics clamped into the triangle (RESOLVE_PLANE); where the
// ray is parallel to the plane, t = 1 / (1/w) from the rasterizer's depth
// (RESOLVE_PARALLEL). Every value is finite.

const RESOLVE_EXACT: u32 = 0u;
const RESOLVE_PLANE: u32 = 1u;
const RESOLVE_PARALLEL: u32 = 2u;

struct Resolved {
    t: f32,
    u: f32,
    v: f32,
    kind: u32,
}

// raster::resolve::ray_plane: Möller–Trumbore without range checks. w = 1 when valid.
fn ray_plane(ray: Ray, v0: vec3f, v1: vec3f, v2: vec3f) -> vec4f {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = cross3(ray.dir, e2);
    let det = dot3(e1, p);
    if det == 0.0 || !is_finite(det) {
        return vec4f(0.0);
    }
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = dot3(s, p) * inv;
    let q = cross3(s, e1);
    let v = dot3(ray.dir, q) * inv;
    let t = dot3(e2, q) * inv;
    if !(is_finite(t) && is_finite(u) && is_finite(v)) {
        return vec4f(0.0);
    }
    return vec4f(t, u, v, 1.0);
}

// raster::resolve::resolve_hit. inv_w: the rasterizer's interpolated 1/w there.
fn resolve_hit(ray: Ray, v0: vec3f, v1: vec3f, v2: vec3f, inv_w: f32) -> Resolved {
    let h = ray_triangle(ray, v0, v1, v2);
    if h.x > 0.0 {
        return Resolved(h.x, h.y, h.z, RESOLVE_EXACT);
    }
    var depth_t = 0.0;
    if inv_w > 0.0 && is_finite(1.0 / inv_w) {
        depth_t = 1.0 / inv_w;
    }
    let pl = ray_plane(ray, v0, v1, v2);
    if pl.w != 1.0 {
        return Resolved(depth_t, 0.0, 0.0, RESOLVE_PARALLEL);
    }
    let u = clamp(pl.y, 0.0, 1.0);
    let v = clamp(pl.z, 0.0, 1.0 - u);
    return Resolved(select(depth_t, pl.x, pl.x > 0.0), u, v, RESOLVE_PLANE);
}
