// gpu-raster-triangle (FreePipe style): one invocation per triangle through the whole
// pipeline: transform, cull, clip (up to 9 vertices in a local array), then for each
// fan piece its pixel rectangle, edge functions and one atomic per covered sample
// (write_fragment, from raster_key64.wgsl or raster_key32.wgsl). The atomics order
// fragments by (nearer, then lower id), a total order, so the result does not depend
// on scheduling. Needs common.wgsl and raster_setup.wgsl.

@group(0) @binding(0) var<uniform> params: RasterParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;

override WG: u32 = 64u;

fn raster_piece(id: u32, v0: ClipVertex, v1: ClipVertex, v2: ClipVertex, orient: f32) {
    let rg = params.rg;
    let t = screen_triangle(v0, v1, v2, orient, rg);
    if !t.valid {
        return;
    }
    for (var y = t.rect.y; y <= t.rect.w; y++) {
        let sy = sample_y(rg, y);
        for (var x = t.rect.x; x <= t.rect.z; x++) {
            let f = sample_tri(t, vec2f(sample_x(rg, x), sy));
            if f.covered {
                write_fragment(y * rg.width + x, f.inv_w, id);
            }
        }
    }
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3u, @builtin(num_workgroups) nwg: vec3u) {
    // 2D dispatch for more than 65535 workgroups of triangles.
    let id = gid.y * (nwg.x * WG) + gid.x;
    if id >= params.n_tris {
        return;
    }
    let a = params.view_proj * vec4f(tris[3u * id].xyz, 1.0);
    let b = params.view_proj * vec4f(tris[3u * id + 1u].xyz, 1.0);
    let c = params.view_proj * vec4f(tris[3u * id + 2u].xyz, 1.0);
    let det = facing_det(a, b, c);
    if det == 0.0 || !is_finite(det) || (params.cull_back != 0u && det < 0.0) {
        return;
    }
    let orient = select(-1.0, 1.0, det > 0.0);
    let ca = outcode(a);
    let cb = outcode(b);
    let cc = outcode(c);
    if (ca & cb & cc) != 0u {
        return;
    }
    let crossing = ca | cb | cc;
    if crossing == 0u {
        // The common case: no local arrays.
        raster_piece(id, ClipVertex(a, vec3f(1.0, 0.0, 0.0)), ClipVertex(b, vec3f(0.0, 1.0, 0.0)), ClipVertex(c, vec3f(0.0, 0.0, 1.0)), orient);
        return;
    }
    var poly = clip_triangle(a, b, c, crossing);
    for (var i = 1u; i + 1u < poly.len; i++) {
        raster_piece(id, poly.v[0], poly.v[i], poly.v[i + 1u], orient);
    }
}
