// gpu-raster-tiled, stage (d), fine raster: one workgroup per TILE_SIZE x TILE_SIZE
// tile, one invocation per pixel. The tile's list is read in chunks into workgroup
// memory; every pixel samples each triangle at its centre (sample_tri: the edge
// functions and top-left rule of cpu-raster) and keeps the best (1/w, id) in registers,
// nearer first, then the lower id, so no atomics touch the framebuffer. Then the
// pixel's HitBuffer entry from its ray (raster_resolve.wgsl resolve_hit). Needs
// common.wgsl, raster_setup.wgsl, raster_resolve.wgsl, tiled_common.wgsl.

@group(0) @binding(0) var<uniform> u: TiledUniform;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read> screen: array<Rec>;
// the coarse stage's batch_base and scanned count matrix (layout in tiled_coarse.wgsl)
@group(0) @binding(3) var<storage, read> batch_base: array<u32>;
@group(0) @binding(4) var<storage, read> cmatrix: array<u32>;
@group(0) @binding(7) var<storage, read> tile_list: array<u32>;
// per pixel (prim, t bits, u bits, v bits)
@group(0) @binding(5) var<storage, read_write> hits: array<vec4u>;
@group(0) @binding(6) var<storage, read_write> status: array<atomic<u32>>;

const FINE_WG: u32 = TILE_SIZE * TILE_SIZE;
// screen triangles per chunk: min(FINE_WG, 256), written in by the Rust side
const FINE_CHUNK: u32 = 64u;

var<workgroup> chunk: array<Rec, FINE_CHUNK>;
var<workgroup> wg_fragments: atomic<u32>;
var<workgroup> wg_fallbacks: atomic<u32>;
var<workgroup> wg_covered: atomic<u32>;

@compute @workgroup_size(TILE_SIZE, TILE_SIZE)
fn fine(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid3: vec3u, @builtin(local_invocation_index) lid: u32) {
    let rg = u.raster.rg;
    if lid == 0u {
        atomicStore(&wg_fragments, 0u);
        atomicStore(&wg_fallbacks, 0u);
        atomicStore(&wg_covered, 0u);
    }
    // the tile's list: from its first batch segment to the next tile's
    let b = (wid.y / BIN_TILES) * u.bins_x + wid.x / BIN_TILES;
    let t = (wid.y % BIN_TILES) * BIN_TILES + wid.x % BIN_TILES;
    let base = batch_base[b];
    let batches = batch_base[b + 1u] - base;
    let m = base * BIN_TILES * BIN_TILES + t * batches;
    let px = wid.x * TILE_SIZE + lid3.x;
    let py = wid.y * TILE_SIZE + lid3.y;
    let inside = px < rg.width && py < rg.height;
    let s = vec2f(sample_x(rg, px), sample_y(rg, py));
    let start = min(cmatrix[m], u.cap_tile);
    let end = min(cmatrix[m + batches], u.cap_tile);
    var best_w = 0.0;
    var best_id = NONE_ID;
    var fragments = 0u;
    var complete = true;
    var c = start;
    for (; c < end; c += FINE_CHUNK) {
        if lid < FINE_CHUNK && c + lid < end {
            chunk[lid] = screen[tile_list[c + lid]];
        }
        workgroupBarrier();
        let n = min(FINE_CHUNK, end - c);
        if inside {
            var j = 0u;
            for (; j < n; j++) {
                // the rectangle first: most of a tile's triangles miss most of its pixels
                let lo = chunk[j].rect_lo;
                let hi = chunk[j].rect_hi;
                if px < (lo & 0xffffu) || px > (hi & 0xffffu) || py < (lo >> 16u) || py > (hi >> 16u) {
                    continue;
                }
                let r = chunk[j];
                let f = sample_tri(rec_tri(r), s);
                if f.covered {
                    fragments += 1u;
                    if fragment_wins(f.inv_w, r.id, best_w, best_id) {
                        best_w = f.inv_w;
                        best_id = r.id;
                    }
                }
            }
            complete = complete && j >= n;
        }
        workgroupBarrier();
    }
    if !(complete && c >= end) {
        atomicAdd(&status[ST_CUT], 1u);
    }
    if inside {
        let i = py * rg.width + px;
        if best_id == NONE_ID {
            hits[i] = vec4u(NONE_ID, 0u, 0u, 0u);
        } else {
            let v = 3u * best_id;
            let h = resolve_hit(primary_ray(rg, px, py), tris[v].xyz, tris[v + 1u].xyz, tris[v + 2u].xyz, best_w);
            hits[i] = vec4u(best_id, bitcast<u32>(h.t), bitcast<u32>(h.u), bitcast<u32>(h.v));
            atomicAdd(&wg_covered, 1u);
            if h.kind != RESOLVE_EXACT {
                atomicAdd(&wg_fallbacks, 1u);
            }
        }
        if fragments > 0u {
            atomicAdd(&wg_fragments, fragments);
        }
    }
    workgroupBarrier();
    if lid == 0u {
        atomicAdd(&status[ST_FRAGMENTS], atomicLoad(&wg_fragments));
        atomicAdd(&status[ST_FALLBACKS], atomicLoad(&wg_fallbacks));
        atomicAdd(&status[ST_COVERED], atomicLoad(&wg_covered));
    }
}
