// gpu-raster-tiled: exclusive prefix sum of a u32 array in place, the counting sort
// behind every queue of the pipeline. `scan_blocks` scans blocks of SCAN_BLOCK
// elements and writes each block's total to `sums`; the Rust side scans `sums` the same
// way (recursively) and `scan_add` adds the scanned block offsets back. The level made
// of one block writes the grand total to status[slot]. Deterministic: no atomics.

struct ScanParams {
    n: u32,
    // status slot for the grand total (used when top == 1)
    slot: u32,
    top: u32,
    pad: u32,
}

@group(0) @binding(0) var<uniform> sp: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;
@group(0) @binding(3) var<storage, read_write> status: array<atomic<u32>>;

const SCAN_WG: u32 = 256u;
const SCAN_PER: u32 = 4u;
const SCAN_BLOCK: u32 = 1024u;

var<workgroup> part: array<u32, SCAN_WG>;

@compute @workgroup_size(SCAN_WG)
fn scan_blocks(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let blk = wid.y * nwg.x + wid.x;
    // Padding workgroups of a 2D grid: nothing to do (and no write may be clamped
    // onto a real element).
    if blk * SCAN_BLOCK >= sp.n {
        return;
    }
    let base = blk * SCAN_BLOCK + lid * SCAN_PER;
    var v: array<u32, SCAN_PER>;
    var s = 0u;
    for (var k = 0u; k < SCAN_PER; k++) {
        let i = base + k;
        var x = 0u;
        if i < sp.n {
            x = data[i];
        }
        v[k] = s;
        s += x;
    }
    part[lid] = s;
    workgroupBarrier();
    // Hillis–Steele inclusive scan of the per-invocation sums.
    for (var off = 1u; off < SCAN_WG; off <<= 1u) {
        var add = 0u;
        if lid >= off {
            add = part[lid - off];
        }
        workgroupBarrier();
        part[lid] += add;
        workgroupBarrier();
    }
    let before = part[lid] - s;
    for (var k = 0u; k < SCAN_PER; k++) {
        let i = base + k;
        if i < sp.n {
            data[i] = v[k] + before;
        }
    }
    if lid == SCAN_WG - 1u {
        sums[blk] = part[lid];
        if sp.top != 0u {
            atomicStore(&status[sp.slot], part[lid]);
        }
    }
}

@compute @workgroup_size(SCAN_WG)
fn scan_add(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) lid: u32) {
    let blk = wid.y * nwg.x + wid.x;
    if blk * SCAN_BLOCK >= sp.n {
        return;
    }
    let add = sums[blk];
    for (var k = 0u; k < SCAN_PER; k++) {
        let i = blk * SCAN_BLOCK + lid * SCAN_PER + k;
        if i < sp.n {
            data[i] += add;
        }
    }
}
