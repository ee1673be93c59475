// hw-raster: the GPU's own rasterizer (render pipeline), then a compute pass that turns
// each pixel's triangle id into a HitBuffer entry. Appended after common.wgsl and
// raster_resolve.wgsl (resolve_hit).
//
// Raster: a non-indexed vertex stream (accel::Triangles.v, 3 vertices per triangle, in
// id order), the triangle id = vertex_index / 3 passed flat to the fragment stage and
// written to an R32Uint target; Depth32Float, compare Less. The API processes
// primitives in submission order, so at exactly equal depth the first drawn, the lower
// id, keeps the pixel: the same tie rule as the software rasterizers. Clipping, fill
// rule (top-left) and sub-pixel snapping are the hardware's own.

struct HwParams {
    view_proj: mat4x4f,
    rg: RayGen,
    // 1/w = (z + depth_a) / depth_b for a Depth32Float value z of the projection
    depth_a: f32,
    depth_b: f32,
    n_tris: u32,
    pad: u32,
}

@group(0) @binding(0) var<uniform> params: HwParams;

struct VsOut {
    @builtin(position) pos: vec4f,
    @location(0) @interpolate(flat) id: u32,
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @location(0) p: vec4f) -> VsOut {
    var o: VsOut;
    // camera::ClipTransform: eye-relative first (no translation column)
    o.pos = params.view_proj * vec4f(p.xyz - params.rg.origin, 1.0);
    o.id = vi / 3u;
    return o;
}

@fragment
fn fs_main(@location(0) @interpolate(flat) id: u32) -> @location(0) u32 {
    return id;
}

// accel::Triangles.v, also the vertex stream above
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var id_tex: texture_2d<u32>;
@group(0) @binding(3) var depth_tex: texture_depth_2d;
// per pixel (prim, t bits, u bits, v bits), the layout gpu-cast writes too
@group(0) @binding(4) var<storage, read_write> hits: array<vec4u>;
// [0]: covered pixels, [1]: pixels whose ray missed the triangle the hardware chose
// (plane fallback), [2]: of those, rays parallel to the plane
@group(0) @binding(5) var<storage, read_write> counters: array<atomic<u32>>;

@compute @workgroup_size(8, 8)
fn resolve_main(@builtin(global_invocation_id) gid: vec3u) {
    let rg = params.rg;
    if gid.x >= rg.width || gid.y >= rg.height {
        return;
    }
    let i = gid.y * rg.width + gid.x;
    let id = textureLoad(id_tex, gid.xy, 0).x;
    if id >= params.n_tris {
        hits[i] = vec4u(NONE_ID, 0u, 0u, 0u);
        return;
    }
    atomicAdd(&counters[0], 1u);
    let z = textureLoad(depth_tex, gid.xy, 0);
    let inv_w = (z + params.depth_a) / params.depth_b;
    let b = 3u * id;
    let r = resolve_hit(primary_ray(rg, gid.x, gid.y), tris[b].xyz, tris[b + 1u].xyz, tris[b + 2u].xyz, inv_w);
    if r.kind != RESOLVE_EXACT {
        atomicAdd(&counters[1], 1u);
        if r.kind == RESOLVE_PARALLEL {
            atomicAdd(&counters[2], 1u);
        }
    }
    hits[i] = vec4u(id, bitcast<u32>(r.t), bitcast<u32>(r.u), bitcast<u32>(r.v));
}
