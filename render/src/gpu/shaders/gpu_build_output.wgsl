// Steps 6 and 7: in the prefix order, the position of each internal node's pair of
// children, 1 + 2 rank (`rank_main`, from the sorted (prefix, index) pairs; the
// depth-first order computes them in gpu_build_dfs.wgsl instead), then the flat layout
// (`main`): the children of internal node i at pair(i) (left) and pair(i) + 1 (right),
// the root at 0; a leaf is LEAF, first = its sorted position, count 1
// (accel::layout::Node).

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read> ids: array<u32>;
@group(0) @binding(3) var<storage, read> children: array<u32>;
@group(0) @binding(4) var<storage, read> boxes: array<u32>;
@group(0) @binding(5) var<storage, read> sorted_nodes: array<u32>;
// [0, 128): the prefix levels' start and end (gpu_build_dfs.wgsl); [128, 128 + m): per
// internal node the position of its pair of children
@group(0) @binding(6) var<storage, read_write> pair: array<u32>;
// accel::layout::Node as 8 words: min xyz, first, max xyz, meta
@group(0) @binding(7) var<storage, read_write> nodes: array<u32>;

const PAIR_BASE: u32 = 128u;

@compute @workgroup_size(256)
fn rank_main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let r = linear_id(wg_id, num_wg, local, 256u);
    if r < params.n_tris - 1u {
        pair[PAIR_BASE + sorted_nodes[r]] = 1u + 2u * r;
    }
}

// kind 0 INTERNAL / 1 LEAF, count at bit 5
fn write_node(at: u32, b: Box3, first: u32, packed: u32) {
    let o = 8u * at;
    nodes[o] = bitcast<u32>(b.lo.x);
    nodes[o + 1u] = bitcast<u32>(b.lo.y);
    nodes[o + 2u] = bitcast<u32>(b.lo.z);
    nodes[o + 3u] = first;
    nodes[o + 4u] = bitcast<u32>(b.hi.x);
    nodes[o + 5u] = bitcast<u32>(b.hi.y);
    nodes[o + 6u] = bitcast<u32>(b.hi.z);
    nodes[o + 7u] = packed;
}

const META_INTERNAL2: u32 = 64u; // kind 0, count 2
const META_LEAF1: u32 = 33u;     // kind 1, count 1

fn internal_box(j: u32) -> Box3 {
    let o = 8u * j;
    return Box3(
        vec3f(bitcast<f32>(boxes[o]), bitcast<f32>(boxes[o + 1u]), bitcast<f32>(boxes[o + 2u])),
        vec3f(bitcast<f32>(boxes[o + 3u]), bitcast<f32>(boxes[o + 4u]), bitcast<f32>(boxes[o + 5u])),
    );
}

fn write_child(at: u32, c: u32) {
    if (c & LEAF_BIT) != 0u {
        let k = c & ~LEAF_BIT;
        write_node(at, tri_box(ids[k]), k, META_LEAF1);
    } else {
        write_node(at, internal_box(c), pair[PAIR_BASE + c], META_INTERNAL2);
    }
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let i = linear_id(wg_id, num_wg, local, 256u);
    let n = params.n_tris;
    if n == 1u {
        if i == 0u {
            write_node(0u, tri_box(ids[0]), 0u, META_LEAF1);
        }
        return;
    }
    if i >= n - 1u {
        return;
    }
    let base = pair[PAIR_BASE + i];
    write_child(base, children[2u * i]);
    write_child(base + 1u, children[2u * i + 1u]);
    if i == 0u {
        write_node(0u, internal_box(0u), base, META_INTERNAL2);
    }
}
