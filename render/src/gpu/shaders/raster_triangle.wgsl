// gpu-raster-triangle (FreePipe style): one invocation per triangle through the whole
// pipeline: transform, cull, clip (up to 9 vertices in a local array), then for each
// fan piece its pixel rectangle, edge functions and one atomic per covered sample
// (write_fragment, from raster_key64.wgsl or raster_key32.wgsl). The atomics order
// fragments by (nearer, then lower id), a total order, so the result does not depend
// on scheduling. Needs common.wgsl and raster_setup.wgsl.

@group(0) @binding(0) var<uniform> params: RasterParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
// [SLOT_LOOP_CUT]: triangles whose loops the adapter cut short (see below); [0] is the
// resolve's; [2]: back faces culled; [3]: triangles clipped (crossing a plane, some
// piece kept).
@group(0) @binding(3) var<storage, read_write> raster_counters: array<atomic<u32>>;
// Replaced at pipeline creation (gpu::status::TRIANGLE_LOOP_CUT).
const SLOT_LOOP_CUT: u32 = 1u;

override WG: u32 = 64u;
// Invocations per triangle (raster::gpu_triangle::default_bands): invocation k of a
// triangle samples its pixel rows rect.y + k, rect.y + k + BANDS, ...
override BANDS: u32 = 1u;

// Back faces culled by this workgroup (one global atomic per workgroup, not per triangle).
var<workgroup> wg_back: atomic<u32>;

// One sample: coverage, depth, the atomic.
fn raster_sample(t: ScreenTri, x: u32, y: u32, sy: f32, id: u32) {
    let f = sample_tri(t, vec2f(sample_x(params.rg, x), sy));
    if f.covered {
        write_fragment(y * params.rg.width + x, f.inv_w, id);
    }
}

// Samples one fan piece, row by row over its row spans, four samples per iteration
// (independent, so one invocation keeps several in flight). Returns false when a loop
// ended before its own condition did: llvmpipe (lavapipe) silently stops every loop of
// an invocation once the invocation has run 65535 loop iterations in all, so a large
// triangle is cut short there; the caller counts it, and the renderer turns the count
// into an error instead of a wrong image. Real GPUs have no such cap.
fn raster_piece(id: u32, band: u32, v0: ClipVertex, v1: ClipVertex, v2: ClipVertex, orient: f32) -> bool {
    let rg = params.rg;
    let t = screen_triangle(v0, v1, v2, orient, rg);
    if !t.valid {
        return true;
    }
    var y = t.rect.y + band;
    while y <= t.rect.w {
        let sy = sample_y(rg, y);
        let span = row_span(t, sy, rg);
        var x = span.x;
        while x <= span.y {
            raster_sample(t, x, y, sy, id);
            if x + 1u <= span.y {
                raster_sample(t, x + 1u, y, sy, id);
            }
            if x + 2u <= span.y {
                raster_sample(t, x + 2u, y, sy, id);
            }
            if x + 3u <= span.y {
                raster_sample(t, x + 3u, y, sy, id);
            }
            x += 4u;
        }
        if x <= span.y {
            return false;
        }
        y += BANDS;
    }
    return y > t.rect.w;
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    // 2D dispatch for more than 65535 workgroups; BANDS invocations per triangle.
    let inv = gid.y * (nwg.x * WG) + gid.x;
    let id = inv / BANDS;
    let band = inv % BANDS;
    if lid == 0u {
        atomicStore(&wg_back, 0u);
    }
    workgroupBarrier();
    let live = id < params.n_tris;
    var a = vec4f(0.0);
    var b = vec4f(0.0);
    var c = vec4f(0.0);
    if live {
        a = to_clip(params.view_proj, params.rg.origin, tris[3u * id].xyz);
        b = to_clip(params.view_proj, params.rg.origin, tris[3u * id + 1u].xyz);
        c = to_clip(params.view_proj, params.rg.origin, tris[3u * id + 2u].xyz);
    }
    let det = facing_det(a, b, c);
    let edge_on = det == 0.0 || !is_finite(det);
    let back = live && !edge_on && params.cull_back != 0u && det < 0.0;
    if back && band == 0u {
        atomicAdd(&wg_back, 1u);
    }
    workgroupBarrier();
    if lid == 0u {
        let n = atomicLoad(&wg_back);
        if n > 0u {
            atomicAdd(&raster_counters[2], n);
        }
    }
    if !live || edge_on || back {
        return;
    }
    let orient = select(-1.0, 1.0, det > 0.0);
    // FRUSTUM (raster_setup.wgsl) compiles out what the stage plan leaves out.
    var crossing = 0u;
    if FRUSTUM != 0u {
        let ca = outcode(a);
        let cb = outcode(b);
        let cc = outcode(c);
        if (ca & cb & cc) != 0u {
            return;
        }
        if FRUSTUM == 2u {
            crossing = ca | cb | cc;
        }
    }
    // Unclipped (the common case) the piece is the triangle itself and no local array
    // is read; either way raster_piece has one call site (see edge_value on why).
    var poly: ClipPoly;
    var pieces = 1u;
    if FRUSTUM == 2u && crossing != 0u {
        poly = clip_triangle(a, b, c, crossing);
        pieces = max(poly.len, 2u) - 2u;
        if pieces > 0u && band == 0u {
            atomicAdd(&raster_counters[3], 1u);
        }
    }
    var complete = true;
    var i = 0u;
    while i < pieces {
        var p0 = ClipVertex(a, vec3f(1.0, 0.0, 0.0));
        var p1 = ClipVertex(b, vec3f(0.0, 1.0, 0.0));
        var p2 = ClipVertex(c, vec3f(0.0, 0.0, 1.0));
        if FRUSTUM == 2u && crossing != 0u {
            p0 = poly.v[0];
            p1 = poly.v[i + 1u];
            p2 = poly.v[i + 2u];
        }
        let ok = raster_piece(id, band, p0, p1, p2, orient);
        complete = complete && ok;
        i++;
    }
    if !complete || i < pieces {
        atomicAdd(&raster_counters[SLOT_LOOP_CUT], 1u);
    }
}
