// The resolve pass of the software GPU rasterizers, one invocation per pixel: reads
// the pixel key (vec2u: x = ~id, y = bitcast(1/w); y == 0 means no fragment, as the
// raster_key*.wgsl variants write it) and writes the HitBuffer entry (prim, t, u, v
// bits) with resolve_hit. counters[0]: pixels that needed the fallback.
// Needs common.wgsl, raster_setup.wgsl (RasterParams) and raster_resolve.wgsl.

@group(0) @binding(0) var<uniform> params: RasterParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read> pixel_keys: array<vec2u>;
@group(0) @binding(3) var<storage, read_write> hits: array<vec4u>;
@group(0) @binding(4) var<storage, read_write> counters: array<atomic<u32>>;

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3u) {
    let rg = params.rg;
    if gid.x >= rg.width || gid.y >= rg.height {
        return;
    }
    let i = gid.y * rg.width + gid.x;
    let key = pixel_keys[i];
    if key.y == 0u {
        hits[i] = vec4u(NONE_ID, 0u, 0u, 0u);
        return;
    }
    let id = ~key.x;
    let b = 3u * id;
    let r = resolve_hit(primary_ray(rg, gid.x, gid.y), tris[b].xyz, tris[b + 1u].xyz, tris[b + 2u].xyz, bitcast<f32>(key.y));
    if r.kind != RESOLVE_EXACT {
        atomicAdd(&counters[0], 1u);
    }
    hits[i] = vec4u(id, bitcast<u32>(r.t), bitcast<u32>(r.u), bitcast<u32>(r.v));
}
