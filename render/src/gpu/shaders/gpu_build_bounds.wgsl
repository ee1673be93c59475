// Step 1: the bounds of c2 = box.min + box.max over the triangles (accel::lbvh, step 1).
// A workgroup reduction, then one atomicMax per component on order-preserving keys:
// slots 0..3 hold ~key(min), slots 3..6 key(max), so a cleared (zero) buffer is the
// identity of both.

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> bounds: array<atomic<u32>>;

var<workgroup> red_lo: array<vec3f, 256>;
var<workgroup> red_hi: array<vec3f, 256>;

// The order-preserving key of a float (larger float, larger key).
fn float_key(x: f32) -> u32 {
    let u = bitcast<u32>(x);
    return select(u | 0x80000000u, ~u, (u & 0x80000000u) != 0u);
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let i = linear_id(wg_id, num_wg, local, 256u);
    // Invocations past the end repeat triangle 0 (neutral for min and max).
    let b = tri_box(select(0u, i, i < params.n_tris));
    let c2 = b.lo + b.hi;
    red_lo[local] = c2;
    red_hi[local] = c2;
    workgroupBarrier();
    for (var s = 128u; s > 0u; s >>= 1u) {
        if local < s {
            red_lo[local] = min(red_lo[local], red_lo[local + s]);
            red_hi[local] = max(red_hi[local], red_hi[local + s]);
        }
        workgroupBarrier();
    }
    if local == 0u {
        let lo = red_lo[0];
        let hi = red_hi[0];
        atomicMax(&bounds[0], ~float_key(lo.x));
        atomicMax(&bounds[1], ~float_key(lo.y));
        atomicMax(&bounds[2], ~float_key(lo.z));
        atomicMax(&bounds[3], float_key(hi.x));
        atomicMax(&bounds[4], float_key(hi.y));
        atomicMax(&bounds[5], float_key(hi.z));
    }
}
