// gpu-raster-tiled, stage (b), bin raster: screen triangles into BIN_SIZE x BIN_SIZE
// pixel bins by their pixel rectangles. The screen-triangle array is cut into batches
// of `u.batch` consecutive triangles, one invocation each, which walks its batch in
// order. `bin_count` counts per (bin, batch) into a bin-major matrix; an exclusive scan
// of the matrix gives each (bin, batch) segment its place, so a bin's list is its
// batches' segments one after the other, each in triangle order: the list is in
// (triangle id, piece) order, with no atomics and the same on every run. `bin_starts`
// extracts each bin's first entry; `bin_fill` walks the batches again and writes.

@group(0) @binding(0) var<uniform> u: TiledUniform;
@group(0) @binding(1) var<storage, read> screen: array<Rec>;
// n_bins * n_batches + 1 entries: counts, then offsets, then (during bin_fill) cursors
@group(0) @binding(2) var<storage, read_write> matrix: array<u32>;
// n_bins + 1 entries
@group(0) @binding(3) var<storage, read_write> bin_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> bin_list: array<u32>;
@group(0) @binding(5) var<storage, read_write> status: array<atomic<u32>>;

const BIN_WG: u32 = 64u;

// The bins a screen triangle's rectangle touches: bx0, by0, bx1, by1 (inclusive).
fn bin_range(s: u32) -> vec4u {
    return rec_rect(screen[s]) / BIN_SIZE;
}

// The screen triangles of this frame that fit the buffer.
fn screen_count() -> u32 {
    return min(atomicLoad(&status[ST_SCREEN]), u.cap_screen);
}

fn walk_batch(batch: u32, write: bool) {
    let first = batch * u.batch;
    let last = min(first + u.batch, screen_count());
    var complete = true;
    var s = first;
    for (; s < last; s++) {
        let b = bin_range(s);
        var by = b.y;
        for (; by <= b.w; by++) {
            var bx = b.x;
            for (; bx <= b.z; bx++) {
                let m = (by * u.bins_x + bx) * u.n_batches + batch;
                let k = matrix[m];
                if write && k < u.cap_bin {
                    bin_list[k] = s;
                }
                matrix[m] = k + 1u;
            }
            complete = complete && bx > b.z;
        }
        complete = complete && by > b.w;
    }
    if !(complete && s >= last) {
        atomicAdd(&status[ST_CUT], 1u);
    }
}

@compute @workgroup_size(BIN_WG)
fn bin_count(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let batch = grid_index(wid, nwg, lid, BIN_WG);
    if batch < u.n_batches {
        walk_batch(batch, false);
    }
}

@compute @workgroup_size(BIN_WG)
fn bin_starts(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let b = grid_index(wid, nwg, lid, BIN_WG);
    if b <= u.n_bins {
        // the extra last matrix entry holds the total after the scan
        bin_start[b] = matrix[b * u.n_batches];
    }
}

@compute @workgroup_size(BIN_WG)
fn bin_fill(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let batch = grid_index(wid, nwg, lid, BIN_WG);
    if batch < u.n_batches {
        walk_batch(batch, true);
    }
}
