// Step 4: Karras's hierarchy (accel::lbvh::karras_node), one invocation per internal
// node, over the sorted codes; delta(i, j) is the common prefix of code << 32 | index.
// Writes the children, the parents (internal nodes at [0, m), leaves at [m, m + n)),
// the (prefix length, index) pairs of the prefix-order sort, and per node its prefix
// length and the leaves under its left child (the depth-first order's offsets).

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> codes: array<u32>;
@group(0) @binding(2) var<storage, read_write> children: array<u32>;
@group(0) @binding(3) var<storage, read_write> parent: array<u32>;
@group(0) @binding(4) var<storage, read_write> dkeys: array<u32>;
@group(0) @binding(5) var<storage, read_write> dvals: array<u32>;
// per internal node: prefix length << 26 | leaves under the left child
@group(0) @binding(6) var<storage, read_write> info: array<u32>;

fn delta(i: i32, j: i32) -> i32 {
    if j < 0 || j >= i32(params.n_tris) {
        return -1;
    }
    let a = codes[i];
    let b = codes[j];
    if a == b {
        return 32 + i32(countLeadingZeros(u32(i ^ j)));
    }
    return i32(countLeadingZeros(a ^ b));
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let ui = linear_id(wg_id, num_wg, local, 256u);
    let m = params.n_tris - 1u;
    if ui >= m {
        return;
    }
    let i = i32(ui);
    let d = select(-1, 1, delta(i, i + 1) - delta(i, i - 1) >= 0);
    let dmin = delta(i, i - d);
    var lmax = 2;
    while delta(i, i + lmax * d) > dmin {
        lmax *= 2;
    }
    var l = 0;
    for (var t = lmax / 2; t >= 1; t /= 2) {
        if delta(i, i + (l + t) * d) > dmin {
            l += t;
        }
    }
    let j = i + l * d;
    let dnode = delta(i, j);
    var s = 0;
    var t = l;
    loop {
        t = (t + 1) >> 1u;
        if delta(i, i + (s + t) * d) > dnode {
            s += t;
        }
        if t <= 1 {
            break;
        }
    }
    let gamma = i + s * d + min(d, 0);
    var left = u32(gamma);
    var right = u32(gamma + 1);
    if min(i, j) == gamma {
        left |= LEAF_BIT;
        parent[m + u32(gamma)] = ui;
    } else {
        parent[u32(gamma)] = ui;
    }
    if max(i, j) == gamma + 1 {
        right |= LEAF_BIT;
        parent[m + u32(gamma + 1)] = ui;
    } else {
        parent[u32(gamma + 1)] = ui;
    }
    children[2u * ui] = left;
    children[2u * ui + 1u] = right;
    dkeys[ui] = u32(dnode);
    info[ui] = (u32(dnode) << 26u) | u32(gamma - min(i, j) + 1);
    dvals[ui] = ui;
    if ui == 0u {
        parent[0] = NONE;
    }
}
