// Step 3: a stable LSD radix sort of (key, value) pairs, 4-bit digits, tiles of 2048
// items. Per pass: `hist` counts each tile's digits (digit-major: hist[d * tiles + t]),
// `scan` turns the counts into exclusive offsets (one workgroup), `scatter` writes each
// item at its digit's offset plus its rank among the tile's items of that digit in
// item order (each invocation owns 16 consecutive items: counts per digit and
// invocation, scanned digit-major over the tile). Items keep their order within a
// digit, so the sort is stable: from id order, ties in code stay in id order.

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> keys_in: array<u32>;
@group(0) @binding(2) var<storage, read> vals_in: array<u32>;
@group(0) @binding(3) var<storage, read_write> hist: array<u32>;
@group(0) @binding(4) var<storage, read_write> keys_out: array<u32>;
@group(0) @binding(5) var<storage, read_write> vals_out: array<u32>;

const TILE: u32 = 2048u;
const DIGITS: u32 = 16u;

var<workgroup> h16: array<atomic<u32>, 16>;

fn tile_id(wg_id: vec3u, num_wg: vec3u) -> u32 {
    return wg_id.y * num_wg.x + wg_id.x;
}

@compute @workgroup_size(256)
fn hist_main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let tile = tile_id(wg_id, num_wg);
    if tile >= params.num_tiles {
        return;
    }
    if local < DIGITS {
        atomicStore(&h16[local], 0u);
    }
    workgroupBarrier();
    let base = tile * TILE;
    for (var j = 0u; j < 8u; j++) {
        let idx = base + j * 256u + local;
        if idx < params.n_items {
            atomicAdd(&h16[(keys_in[idx] >> params.shift) & 15u], 1u);
        }
    }
    workgroupBarrier();
    if local < DIGITS {
        hist[local * params.num_tiles + tile] = atomicLoad(&h16[local]);
    }
}

var<workgroup> sums: array<u32, 256>;

// Exclusive scan of hist[0 .. 16 * tiles], one workgroup: each invocation a contiguous
// chunk, a Hillis-Steele scan of the chunk sums, then the chunk rewritten.
@compute @workgroup_size(256)
fn scan_main(@builtin(local_invocation_index) local: u32) {
    let len = DIGITS * params.num_tiles;
    let chunk = (len + 255u) / 256u;
    let start = min(local * chunk, len);
    let end = min(start + chunk, len);
    var s = 0u;
    for (var k = start; k < end; k++) {
        s += hist[k];
    }
    sums[local] = s;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off <<= 1u) {
        var v = sums[local];
        if local >= off {
            v += sums[local - off];
        }
        workgroupBarrier();
        sums[local] = v;
        workgroupBarrier();
    }
    var run = sums[local] - s;
    for (var k = start; k < end; k++) {
        let c = hist[k];
        hist[k] = run;
        run += c;
    }
}

const SC_WG: u32 = 128u;
const PER: u32 = 16u;

// cnt[d * SC_WG + invocation]
var<workgroup> cnt: array<u32, 2048>;
var<workgroup> sc_sums: array<u32, 128>;
var<workgroup> gbase: array<u32, 16>;

@compute @workgroup_size(128)
fn scatter_main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let tile = tile_id(wg_id, num_wg);
    if tile >= params.num_tiles {
        return;
    }
    for (var d = 0u; d < DIGITS; d++) {
        cnt[d * SC_WG + local] = 0u;
    }
    let first = tile * TILE + local * PER;
    var my_keys: array<u32, 16>;
    for (var j = 0u; j < PER; j++) {
        let idx = first + j;
        if idx < params.n_items {
            let k = keys_in[idx];
            my_keys[j] = k;
            let d = (k >> params.shift) & 15u;
            cnt[d * SC_WG + local] += 1u;
        }
    }
    workgroupBarrier();
    // exclusive scan of cnt, digit-major; invocation t owns entries [16 t, 16 t + 16)
    var s = 0u;
    for (var e = 0u; e < 16u; e++) {
        s += cnt[local * 16u + e];
    }
    sc_sums[local] = s;
    workgroupBarrier();
    for (var off = 1u; off < SC_WG; off <<= 1u) {
        var v = sc_sums[local];
        if local >= off {
            v += sc_sums[local - off];
        }
        workgroupBarrier();
        sc_sums[local] = v;
        workgroupBarrier();
    }
    var run = sc_sums[local] - s;
    for (var e = 0u; e < 16u; e++) {
        let c = cnt[local * 16u + e];
        cnt[local * 16u + e] = run;
        run += c;
    }
    workgroupBarrier();
    if local < DIGITS {
        // global offset of the tile's digit, less the digit's start within the tile
        gbase[local] = hist[local * params.num_tiles + tile] - cnt[local * SC_WG];
    }
    workgroupBarrier();
    for (var j = 0u; j < PER; j++) {
        let idx = first + j;
        if idx < params.n_items {
            let k = my_keys[j];
            let d = (k >> params.shift) & 15u;
            let slot = d * SC_WG + local;
            let dst = gbase[d] + cnt[slot];
            cnt[slot] += 1u;
            keys_out[dst] = k;
            vals_out[dst] = vals_in[idx];
        }
    }
}
