// gpu-raster-tiled (Laine–Karras style): declarations shared by its stages
// (tiled_setup, tiled_scan, tiled_bin, tiled_coarse, tiled_fine). Appended after
// common.wgsl and raster_setup.wgsl; BIN_SIZE and TILE_SIZE are written in by the Rust
// side (raster::tiled) when it builds the pipelines.

const BIN_SIZE: u32 = 128u;
const TILE_SIZE: u32 = 8u;
// tiles along one side of a bin
const BIN_TILES: u32 = BIN_SIZE / TILE_SIZE;

// raster::tiled::layout::TiledUniform, 192 bytes.
struct TiledUniform {
    raster: RasterParams,
    bins_x: u32,
    bins_y: u32,
    tiles_x: u32,
    tiles_y: u32,
    // capacities of the screen-triangle, bin-list and tile-list buffers (entries)
    cap_screen: u32,
    cap_bin: u32,
    cap_tile: u32,
    // screen triangles per bin-raster invocation, and the number of such batches
    batch: u32,
    n_batches: u32,
    n_bins: u32,
    n_tiles: u32,
    // capacity of the coarse raster's batches (workgroups)
    cap_batches: u32,
}

// Slots of the status buffer (array<atomic<u32>>). The first three are exact totals,
// written by the scans whatever the capacities; the Rust side compares them with the
// capacities and re-runs the frame with larger buffers when one was too small.
const ST_SCREEN: u32 = 0u;
const ST_BIN: u32 = 1u;
const ST_TILE: u32 = 2u;
const ST_CULLED: u32 = 3u;
const ST_CLIPPED_AWAY: u32 = 4u;
const ST_CLIPPED_PARTLY: u32 = 5u;
const ST_FRAGMENTS: u32 = 6u;
const ST_FALLBACKS: u32 = 7u;
const ST_COVERED: u32 = 8u;
// invocations whose loops ended early: llvmpipe (lavapipe) stops all loops of an
// invocation after 65535 iterations in all; a real GPU never does. Non-zero: an error.
// Replaced at pipeline creation (gpu::status::TILED_LOOP_CUT).
const ST_CUT: u32 = 9u;
// coarse-raster batches (workgroups) of this frame
const ST_BATCHES: u32 = 10u;
// back faces culled (of ST_CULLED, which counts edge-on triangles too)
const ST_BACK_CULLED: u32 = 11u;

// One screen triangle (setup::ScreenTri without the barycentric planes, which the
// resolve does not need: it recomputes u, v from the ray), 80 bytes.
struct Rec {
    // edge k (opposite vertex k): canonical first endpoint a (xy) and b - a (zw)
    e0: vec4f,
    e1: vec4f,
    e2: vec4f,
    inv_w: vec3f,
    id: u32,
    // bit k: edge k has sign -1; bit 3 + k: edge k owns samples exactly on it
    flags: u32,
    // inclusive pixel rectangle: x0 | y0 << 16, x1 | y1 << 16
    rect_lo: u32,
    rect_hi: u32,
    pad: u32,
}

fn edge_flags(e: Edge, k: u32) -> u32 {
    return select(0u, 1u << k, e.sign < 0.0) | select(0u, 8u << k, e.owns_zero);
}

fn make_rec(id: u32, t: ScreenTri) -> Rec {
    var r: Rec;
    r.e0 = vec4f(t.e0.a, t.e0.d);
    r.e1 = vec4f(t.e1.a, t.e1.d);
    r.e2 = vec4f(t.e2.a, t.e2.d);
    r.inv_w = t.inv_w;
    r.id = id;
    r.flags = edge_flags(t.e0, 0u) | edge_flags(t.e1, 1u) | edge_flags(t.e2, 2u);
    r.rect_lo = t.rect.x | (t.rect.y << 16u);
    r.rect_hi = t.rect.z | (t.rect.w << 16u);
    r.pad = 0u;
    return r;
}

fn rec_edge(e: vec4f, flags: u32, k: u32) -> Edge {
    return Edge(e.xy, e.zw, select(1.0, -1.0, ((flags >> k) & 1u) != 0u), ((flags >> (3u + k)) & 1u) != 0u);
}

// The ScreenTri a Rec stands for, for sample_tri (its barycentric planes are zero: only
// coverage and 1/w are used, bit-identical to the full triangle's).
fn rec_tri(r: Rec) -> ScreenTri {
    var t: ScreenTri;
    t.e0 = rec_edge(r.e0, r.flags, 0u);
    t.e1 = rec_edge(r.e1, r.flags, 1u);
    t.e2 = rec_edge(r.e2, r.flags, 2u);
    t.inv_w = r.inv_w;
    t.bw0 = vec3f(0.0);
    t.bw1 = vec3f(0.0);
    t.bw2 = vec3f(0.0);
    t.rect = rec_rect(r);
    t.valid = true;
    return t;
}

// x0, y0, x1, y1 (inclusive)
fn rec_rect(r: Rec) -> vec4u {
    return vec4u(r.rect_lo & 0xffffu, r.rect_lo >> 16u, r.rect_hi & 0xffffu, r.rect_hi >> 16u);
}

// setup::fragment_wins: nearer (larger 1/w), then the lower id.
fn fragment_wins(inv_w: f32, id: u32, best_inv_w: f32, best_id: u32) -> bool {
    return inv_w > best_inv_w || (inv_w == best_inv_w && id < best_id);
}

// The index of an invocation in a 1D or 2D grid of 1D workgroups of `wg`.
fn grid_index(wid: vec3u, nwg: vec3u, lid: u32, wg: u32) -> u32 {
    return (wid.y * nwg.x + wid.x) * wg + lid;
}
