// Step 6, depth first (accel::lbvh::Order::DepthFirst): the position of each internal
// node's pair of children, top down. `levels_main` finds where each prefix length
// starts and ends in the sorted (prefix, node) order; then one `dfs_main` dispatch per
// prefix length (params.shift is the length) places the pairs of the children of that
// level's nodes, whose own pairs an earlier dispatch placed (a parent's prefix is
// shorter than its children's): left child at pair + 2, right child at
// pair + 2 * leaves(left).

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> children: array<u32>;
@group(0) @binding(2) var<storage, read> sorted_nodes: array<u32>;
// prefix length << 26 | leaves under the left child
@group(0) @binding(3) var<storage, read> info: array<u32>;
// [0, 64): start of each prefix length, [64, 128): end; [128, 128 + m): pairs
@group(0) @binding(4) var<storage, read_write> pair: array<u32>;

const PAIR_BASE: u32 = 128u;

@compute @workgroup_size(256)
fn levels_main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let r = linear_id(wg_id, num_wg, local, 256u);
    let m = params.n_tris - 1u;
    if r >= m {
        return;
    }
    let d = info[sorted_nodes[r]] >> 26u;
    if r == 0u || (info[sorted_nodes[r - 1u]] >> 26u) != d {
        pair[d] = r;
    }
    if r == m - 1u || (info[sorted_nodes[r + 1u]] >> 26u) != d {
        pair[64u + d] = r + 1u;
    }
    if r == 0u {
        // the root (alone at the shortest prefix): its children at 1 and 2
        pair[PAIR_BASE] = 1u;
    }
}

@compute @workgroup_size(256)
fn dfs_main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let level = params.shift;
    let start = pair[level];
    let end = pair[64u + level];
    let stride = num_wg.x * num_wg.y * 256u;
    for (var r = start + linear_id(wg_id, num_wg, local, 256u); r < end; r += stride) {
        let x = sorted_nodes[r];
        let p = pair[PAIR_BASE + x];
        let l = children[2u * x];
        let rc = children[2u * x + 1u];
        if (l & LEAF_BIT) == 0u {
            pair[PAIR_BASE + l] = p + 2u;
        }
        if (rc & LEAF_BIT) == 0u {
            pair[PAIR_BASE + rc] = p + 2u * (info[x] & 0x3ffffffu);
        }
    }
}
