// Step 5: bottom-up boxes, one invocation per leaf climbing towards the root; at each
// internal node the first arrival stops and the second computes the box (min / max of
// left and right, in that order, as accel::lbvh) and its height, and climbs on.
//
// Memory order: boxes are atomics (device-coherent), and every step of the climb is in
// a loop that is uniform over the workgroup, so that storageBarrier() (an acquire-
// release fence of device scope) can sit between a node's box stores and the next
// arrival counter increment (release), and between an increment that found the
// sibling done and the loads of the sibling's box (acquire). A path has at most 64
// internal nodes (accel::lbvh, depth), so 64 steps always suffice; the loop leaves
// early once no invocation of the workgroup climbs.

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read> ids: array<u32>;
@group(0) @binding(3) var<storage, read> children: array<u32>;
@group(0) @binding(4) var<storage, read> parent: array<u32>;
@group(0) @binding(5) var<storage, read_write> flags: array<atomic<u32>>;
// per internal node: min xyz, max xyz (f32 bits), height, unused
@group(0) @binding(6) var<storage, read_write> boxes: array<atomic<u32>>;

var<workgroup> live: array<atomic<u32>, 2>;

struct Fit {
    b: Box3,
    h: u32,
}

fn child_fit(c: u32) -> Fit {
    if (c & LEAF_BIT) != 0u {
        return Fit(tri_box(ids[c & ~LEAF_BIT]), 0u);
    }
    let o = 8u * c;
    let lo = vec3f(bitcast<f32>(atomicLoad(&boxes[o])), bitcast<f32>(atomicLoad(&boxes[o + 1u])), bitcast<f32>(atomicLoad(&boxes[o + 2u])));
    let hi = vec3f(bitcast<f32>(atomicLoad(&boxes[o + 3u])), bitcast<f32>(atomicLoad(&boxes[o + 4u])), bitcast<f32>(atomicLoad(&boxes[o + 5u])));
    return Fit(Box3(lo, hi), atomicLoad(&boxes[o + 6u]));
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let k = linear_id(wg_id, num_wg, local, 256u);
    let n = params.n_tris;
    let m = n - 1u;
    var climbing = k < n && n > 1u;
    var me = k | LEAF_BIT;
    var fit = Fit(Box3(vec3f(0.0), vec3f(0.0)), 0u);
    var p = NONE;
    if climbing {
        fit = Fit(tri_box(ids[k]), 0u);
        p = parent[m + k];
    }
    if local == 0u {
        atomicStore(&live[0], 0u);
        atomicStore(&live[1], 0u);
    }
    workgroupBarrier();
    for (var step = 0u; step < 65u; step++) {
        let slot = step & 1u;
        var second = false;
        if climbing {
            second = atomicAdd(&flags[p], 1u) == 1u;
            climbing = second;
        }
        if second {
            atomicAdd(&live[slot], 1u);
        }
        if local == 0u {
            atomicStore(&live[1u - slot], 0u);
        }
        storageBarrier();
        if workgroupUniformLoad(&live[slot]) == 0u {
            break;
        }
        if second {
            let cl = children[2u * p];
            let cr = children[2u * p + 1u];
            var l = fit;
            var r = fit;
            if cl == me {
                r = child_fit(cr);
            } else {
                l = child_fit(cl);
            }
            fit = Fit(Box3(min(l.b.lo, r.b.lo), max(l.b.hi, r.b.hi)), 1u + max(l.h, r.h));
            let o = 8u * p;
            atomicStore(&boxes[o], bitcast<u32>(fit.b.lo.x));
            atomicStore(&boxes[o + 1u], bitcast<u32>(fit.b.lo.y));
            atomicStore(&boxes[o + 2u], bitcast<u32>(fit.b.lo.z));
            atomicStore(&boxes[o + 3u], bitcast<u32>(fit.b.hi.x));
            atomicStore(&boxes[o + 4u], bitcast<u32>(fit.b.hi.y));
            atomicStore(&boxes[o + 5u], bitcast<u32>(fit.b.hi.z));
            atomicStore(&boxes[o + 6u], fit.h);
            me = p;
            p = parent[p];
            climbing = p != NONE;
        }
        storageBarrier();
    }
}
