// gpu-raster-tiled, stage (a), triangle setup: one invocation per triangle through
// transform, cull and clip (raster_setup.wgsl, as cpu-raster), each surviving fan piece
// projected with its edge functions and pixel rectangle. `setup_count` writes the
// number of pieces per triangle (and the culling counters); after an exclusive scan of
// those counts, `setup_write` recomputes the same pieces and writes them at their
// offsets, so the screen-triangle array is in (triangle id, piece) order on every run
// and its exact size is known (status[ST_SCREEN]) without atomics on a queue.

@group(0) @binding(0) var<uniform> u: TiledUniform;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
// n_tris + 1 entries: counts, scanned in place into offsets
@group(0) @binding(2) var<storage, read_write> piece_offset: array<u32>;
@group(0) @binding(3) var<storage, read_write> screen: array<Rec>;
@group(0) @binding(4) var<storage, read_write> status: array<atomic<u32>>;

const SETUP_WG: u32 = 64u;

var<workgroup> wg_culled: atomic<u32>;
var<workgroup> wg_clipped_away: atomic<u32>;
var<workgroup> wg_clipped_partly: atomic<u32>;
var<workgroup> wg_back: atomic<u32>;

const OUTCOME_EMITTED: u32 = 0u;
const OUTCOME_CULLED: u32 = 1u;
const OUTCOME_CLIPPED_AWAY: u32 = 2u;
const OUTCOME_EMITTED_CLIPPED: u32 = 3u;
const OUTCOME_BACK: u32 = 4u;

// One piece: counted, and written at `slot` when `write` (and the buffer has room).
fn emit(id: u32, v0: ClipVertex, v1: ClipVertex, v2: ClipVertex, orient: f32, write: bool, slot: u32) -> u32 {
    let t = screen_triangle(v0, v1, v2, orient, u.raster.rg);
    if !t.valid {
        return 0u;
    }
    if write && slot < u.cap_screen {
        screen[slot] = make_rec(id, t);
    }
    return 1u;
}

// setup::setup_triangle: vec2u(pieces emitted, outcome).
fn setup_triangle(id: u32, write: bool, base: u32) -> vec2u {
    let m = u.raster.view_proj;
    let eye = u.raster.rg.origin;
    let a = to_clip(m, eye, tris[3u * id].xyz);
    let b = to_clip(m, eye, tris[3u * id + 1u].xyz);
    let c = to_clip(m, eye, tris[3u * id + 2u].xyz);
    let det = facing_det(a, b, c);
    if det == 0.0 || !is_finite(det) {
        return vec2u(0u, OUTCOME_CULLED);
    }
    if u.raster.cull_back != 0u && det < 0.0 {
        return vec2u(0u, OUTCOME_BACK);
    }
    let orient = select(-1.0, 1.0, det > 0.0);
    // FRUSTUM (raster_setup.wgsl) compiles out what the stage plan leaves out.
    var crossing = 0u;
    if FRUSTUM != 0u {
        let ca = outcode(a);
        let cb = outcode(b);
        let cc = outcode(c);
        if (ca & cb & cc) != 0u {
            return vec2u(0u, OUTCOME_CLIPPED_AWAY);
        }
        if FRUSTUM == 2u {
            crossing = ca | cb | cc;
        }
    }
    if FRUSTUM != 2u || crossing == 0u {
        // the common case, without the clipper's local arrays
        let n = emit(id, ClipVertex(a, vec3f(1.0, 0.0, 0.0)), ClipVertex(b, vec3f(0.0, 1.0, 0.0)), ClipVertex(c, vec3f(0.0, 0.0, 1.0)), orient, write, base);
        return vec2u(n, OUTCOME_EMITTED);
    }
    let poly = clip_triangle(a, b, c, crossing);
    if poly.len < 3u {
        return vec2u(0u, OUTCOME_CLIPPED_AWAY);
    }
    var n = 0u;
    for (var i = 1u; i + 1u < poly.len; i++) {
        n += emit(id, poly.v[0], poly.v[i], poly.v[i + 1u], orient, write, base + n);
    }
    return vec2u(n, OUTCOME_EMITTED_CLIPPED);
}

@compute @workgroup_size(SETUP_WG)
fn setup_count(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        atomicStore(&wg_culled, 0u);
        atomicStore(&wg_clipped_away, 0u);
        atomicStore(&wg_clipped_partly, 0u);
        atomicStore(&wg_back, 0u);
    }
    workgroupBarrier();
    let id = grid_index(wid, nwg, lid, SETUP_WG);
    if id < u.raster.n_tris {
        let r = setup_triangle(id, false, 0u);
        piece_offset[id] = r.x;
        switch r.y {
            case OUTCOME_CULLED: { atomicAdd(&wg_culled, 1u); }
            case OUTCOME_BACK: {
                atomicAdd(&wg_culled, 1u);
                atomicAdd(&wg_back, 1u);
            }
            case OUTCOME_CLIPPED_AWAY: { atomicAdd(&wg_clipped_away, 1u); }
            case OUTCOME_EMITTED_CLIPPED: { atomicAdd(&wg_clipped_partly, 1u); }
            default: {}
        }
    }
    workgroupBarrier();
    if lid == 0u {
        atomicAdd(&status[ST_CULLED], atomicLoad(&wg_culled));
        atomicAdd(&status[ST_CLIPPED_AWAY], atomicLoad(&wg_clipped_away));
        atomicAdd(&status[ST_CLIPPED_PARTLY], atomicLoad(&wg_clipped_partly));
        atomicAdd(&status[ST_BACK_CULLED], atomicLoad(&wg_back));
    }
}

@compute @workgroup_size(SETUP_WG)
fn setup_write(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let id = grid_index(wid, nwg, lid, SETUP_WG);
    if id < u.raster.n_tris && piece_offset[id + 1u] != piece_offset[id] {
        setup_triangle(id, true, piece_offset[id]);
    }
}
