// gpu-raster-tiled, stage (c), coarse raster: each bin's list into TILE_SIZE x
// TILE_SIZE pixel tiles. One workgroup per bin; each invocation owns some of the bin's
// tiles and walks the bin's list in order (read in chunks through workgroup memory),
// keeping the triangles whose pixel rectangle touches its tile. So a tile's list is in
// the bin's (triangle id, piece) order. `coarse_count` writes the count per tile; an
// exclusive scan over all tiles gives `tile_start`; `coarse_fill` walks again and
// writes. No atomics.

@group(0) @binding(0) var<uniform> u: TiledUniform;
@group(0) @binding(1) var<storage, read> screen: array<Rec>;
@group(0) @binding(2) var<storage, read> bin_start: array<u32>;
@group(0) @binding(3) var<storage, read> bin_list: array<u32>;
// n_tiles + 1 entries: counts, scanned in place into starts
@group(0) @binding(4) var<storage, read_write> tile_start: array<u32>;
@group(0) @binding(5) var<storage, read_write> tile_list: array<u32>;
@group(0) @binding(6) var<storage, read_write> status: array<atomic<u32>>;

// invocations per workgroup: min(BIN_TILES^2, 256), written in by the Rust side
const COARSE_WG: u32 = 256u;
// tiles of a bin per invocation (BIN_TILES <= 32)
const COARSE_OWN: u32 = (BIN_TILES * BIN_TILES + COARSE_WG - 1u) / COARSE_WG;

// the chunk of the bin's list: screen-triangle index and rectangle in tile units
var<workgroup> chunk_id: array<u32, COARSE_WG>;
var<workgroup> chunk_rect: array<vec4u, COARSE_WG>;

fn coarse(bin: u32, lid: u32, write: bool) {
    let bx = bin % u.bins_x;
    let by = bin / u.bins_x;
    // the tiles this invocation owns (tile index, or NONE_ID outside the image)
    var own: array<u32, COARSE_OWN>;
    var own_x: array<u32, COARSE_OWN>;
    var own_y: array<u32, COARSE_OWN>;
    var count: array<u32, COARSE_OWN>;
    var base: array<u32, COARSE_OWN>;
    for (var q = 0u; q < COARSE_OWN; q++) {
        let k = lid + q * COARSE_WG;
        let tx = bx * BIN_TILES + k % BIN_TILES;
        let ty = by * BIN_TILES + k / BIN_TILES;
        own_x[q] = tx;
        own_y[q] = ty;
        own[q] = select(NONE_ID, ty * u.tiles_x + tx, k < BIN_TILES * BIN_TILES && tx < u.tiles_x && ty < u.tiles_y);
        count[q] = 0u;
        base[q] = 0u;
        if write && own[q] != NONE_ID {
            base[q] = tile_start[own[q]];
        }
    }
    let start = min(bin_start[bin], u.cap_bin);
    let end = min(bin_start[bin + 1u], u.cap_bin);
    for (var c = start; c < end; c += COARSE_WG) {
        if c + lid < end {
            let s = bin_list[c + lid];
            chunk_id[lid] = s;
            chunk_rect[lid] = rec_rect(screen[s]) / TILE_SIZE;
        }
        workgroupBarrier();
        let m = min(COARSE_WG, end - c);
        for (var j = 0u; j < m; j++) {
            let r = chunk_rect[j];
            for (var q = 0u; q < COARSE_OWN; q++) {
                if own[q] != NONE_ID && own_x[q] >= r.x && own_x[q] <= r.z && own_y[q] >= r.y && own_y[q] <= r.w {
                    if write {
                        let slot = base[q] + count[q];
                        if slot < u.cap_tile {
                            tile_list[slot] = chunk_id[j];
                        }
                    }
                    count[q] += 1u;
                }
            }
        }
        workgroupBarrier();
    }
    if !write {
        for (var q = 0u; q < COARSE_OWN; q++) {
            if own[q] != NONE_ID {
                tile_start[own[q]] = count[q];
            }
        }
    }
}

@compute @workgroup_size(COARSE_WG)
fn coarse_count(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) lid: u32) {
    coarse(wid.y * u.bins_x + wid.x, lid, false);
}

@compute @workgroup_size(COARSE_WG)
fn coarse_fill(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) lid: u32) {
    coarse(wid.y * u.bins_x + wid.x, lid, true);
}
