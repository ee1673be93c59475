// gpu-raster-tiled, stage (c), coarse raster: each bin's list into TILE_SIZE x
// TILE_SIZE pixel tiles. A bin's list is cut into batches of COARSE_BATCH entries, one
// workgroup per (bin, batch). As in Laine and Karras, the workgroup first marks, for
// each tile of the bin, which of the batch's triangles touch it: one bit per triangle
// in a per-tile mask in workgroup memory (each invocation takes triangles and sets the
// bit of every tile their pixel rectangle covers, atomicOr); then each invocation takes
// tiles and reads their masks in bit order, which is the batch's order. Counting sort
// again: `coarse_count` writes a count per (bin, tile of the bin, batch) into a matrix
// ordered that way, a scan gives every segment its place, `coarse_fill` writes. So a
// tile's list is its batches' segments in order: the bin's (triangle id, piece) order,
// with no order left to chance. The work is proportional to the (triangle, tile) pairs,
// and every invocation's loops are bounded (at most COARSE_BATCH / COARSE_WG triangles
// times the bin's tiles, and the tiles it owns times the mask words).
//
// Matrix layout: bin b owns the entries [base_b * BIN_TILES^2, base_{b+1} * BIN_TILES^2)
// with base_b = batch_base[b] (the exclusive scan of the bins' batch counts); inside it,
// entry (tile t of the bin, batch k) is at t * batches_b + k.

@group(0) @binding(0) var<uniform> u: TiledUniform;
@group(0) @binding(1) var<storage, read> screen: array<Rec>;
@group(0) @binding(2) var<storage, read> bin_start: array<u32>;
@group(0) @binding(3) var<storage, read> bin_list: array<u32>;
// n_bins + 1 entries: batches per bin, scanned in place into batch_base
@group(0) @binding(4) var<storage, read_write> batch_base: array<u32>;
@group(0) @binding(5) var<storage, read_write> cmatrix: array<u32>;
@group(0) @binding(6) var<storage, read_write> tile_list: array<u32>;
@group(0) @binding(7) var<storage, read_write> status: array<atomic<u32>>;
// dispatch_workgroups_indirect arguments of coarse_count and coarse_fill (bound only
// for coarse_dispatch: a buffer may not be arguments and storage of one dispatch)
@group(1) @binding(0) var<storage, read_write> coarse_args: array<u32>;

// invocations per workgroup: BIN_TILES^2 within 64..256, written in by the Rust side
const COARSE_WG: u32 = 256u;
const BIN_TILE_COUNT: u32 = BIN_TILES * BIN_TILES;
// tiles of a bin per invocation (BIN_TILES <= 32)
const COARSE_OWN: u32 = (BIN_TILE_COUNT + COARSE_WG - 1u) / COARSE_WG;
// bin-list entries per workgroup, a multiple of 32, written in by the Rust side (so that
// the masks, BIN_TILE_COUNT * COARSE_BATCH bits, stay within 8 KiB)
const COARSE_BATCH: u32 = 256u;
const MASK_WORDS: u32 = COARSE_BATCH / 32u;
const MAX_GROUPS_X: u32 = 65535u;

var<workgroup> chunk_id: array<u32, COARSE_BATCH>;
// bit j of word (t * MASK_WORDS + j / 32): triangle j of the batch touches tile t
var<workgroup> masks: array<atomic<u32>, BIN_TILE_COUNT * MASK_WORDS>;
var<workgroup> wg_batches: u32;

// The bin's list [start, end), within the buffer.
fn bin_range(b: u32) -> vec2u {
    return vec2u(min(bin_start[b], u.cap_bin), min(bin_start[b + 1u], u.cap_bin));
}

@compute @workgroup_size(64)
fn coarse_batches(@builtin(global_invocation_id) gid: vec3u) {
    let b = gid.x;
    if b < u.n_bins {
        let r = bin_range(b);
        batch_base[b] = (r.y - r.x + COARSE_BATCH - 1u) / COARSE_BATCH;
    } else if b == u.n_bins {
        batch_base[b] = 0u;
    }
}

@compute @workgroup_size(1)
fn coarse_dispatch() {
    let groups = min(atomicLoad(&status[ST_BATCHES]), u.cap_batches);
    let x = min(groups, MAX_GROUPS_X);
    coarse_args[0] = x;
    coarse_args[1] = select(1u, (groups + MAX_GROUPS_X - 1u) / MAX_GROUPS_X, groups > MAX_GROUPS_X);
    coarse_args[2] = 1u;
}

// The bin whose batches hold global batch g: the last b with batch_base[b] <= g.
fn bin_of_batch(g: u32) -> u32 {
    var lo = 0u;
    var hi = u.n_bins - 1u;
    for (var step = 0u; step < 32u && lo < hi; step++) {
        let mid = (lo + hi + 1u) / 2u;
        if batch_base[mid] <= g {
            lo = mid;
        } else {
            hi = mid - 1u;
        }
    }
    return lo;
}

fn coarse(g: u32, lid: u32, write: bool) {
    let b = bin_of_batch(g);
    let base = batch_base[b];
    let batches = batch_base[b + 1u] - base;
    let k = g - base;
    let r = bin_range(b);
    let first = r.x + k * COARSE_BATCH;
    let n = min(COARSE_BATCH, r.y - first);
    // the bin's tiles, in tile coordinates
    let t0 = vec2u(b % u.bins_x, b / u.bins_x) * BIN_TILES;
    var complete = true;
    var i = lid;
    for (; i < BIN_TILE_COUNT * MASK_WORDS; i += COARSE_WG) {
        atomicStore(&masks[i], 0u);
    }
    complete = complete && i >= BIN_TILE_COUNT * MASK_WORDS;
    workgroupBarrier();
    // Triangles: set their bit in every tile of the bin their rectangle touches.
    var j = lid;
    for (; j < n; j += COARSE_WG) {
        let s = bin_list[first + j];
        chunk_id[j] = s;
        let rt = rec_rect(screen[s]) / TILE_SIZE;
        let lo = max(rt.xy, t0) - t0;
        let hi = min(rt.zw, t0 + BIN_TILES - 1u) - t0;
        let bit = 1u << (j & 31u);
        var ty = lo.y;
        for (; ty <= hi.y; ty++) {
            var tx = lo.x;
            for (; tx <= hi.x; tx++) {
                atomicOr(&masks[(ty * BIN_TILES + tx) * MASK_WORDS + j / 32u], bit);
            }
            complete = complete && tx > hi.x;
        }
        complete = complete && ty > hi.y;
    }
    complete = complete && j >= n;
    workgroupBarrier();
    // Tiles: count the bits, or write the triangles in bit order.
    var q = 0u;
    for (; q < COARSE_OWN; q++) {
        let t = lid + q * COARSE_WG;
        if t >= BIN_TILE_COUNT {
            break;
        }
        let m = base * BIN_TILE_COUNT + t * batches + k;
        if write {
            var slot = cmatrix[m];
            var w = 0u;
            for (; w < MASK_WORDS; w++) {
                var bits = atomicLoad(&masks[t * MASK_WORDS + w]);
                var guard = 0u;
                for (; bits != 0u && guard < 32u; guard++) {
                    if slot < u.cap_tile {
                        tile_list[slot] = chunk_id[w * 32u + firstTrailingBit(bits)];
                    }
                    slot += 1u;
                    bits &= bits - 1u;
                }
                complete = complete && bits == 0u;
            }
            complete = complete && w >= MASK_WORDS;
        } else {
            var count = 0u;
            var w = 0u;
            for (; w < MASK_WORDS; w++) {
                count += countOneBits(atomicLoad(&masks[t * MASK_WORDS + w]));
            }
            complete = complete && w >= MASK_WORDS;
            cmatrix[m] = count;
        }
    }
    if !complete {
        atomicAdd(&status[ST_CUT], 1u);
    }
}

@compute @workgroup_size(COARSE_WG)
fn coarse_count(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        wg_batches = min(atomicLoad(&status[ST_BATCHES]), u.cap_batches);
    }
    // the batch count, uniform across the workgroup (its barrier is in coarse())
    let batches = workgroupUniformLoad(&wg_batches);
    let g = wid.y * nwg.x + wid.x;
    if g < batches {
        coarse(g, lid, false);
    }
}

@compute @workgroup_size(COARSE_WG)
fn coarse_fill(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        wg_batches = min(atomicLoad(&status[ST_BATCHES]), u.cap_batches);
    }
    // the batch count, uniform across the workgroup (its barrier is in coarse())
    let batches = workgroupUniformLoad(&wg_batches);
    let g = wid.y * nwg.x + wid.x;
    if g < batches {
        coarse(g, lid, true);
    }
}
