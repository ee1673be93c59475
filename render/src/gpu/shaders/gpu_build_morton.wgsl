// Step 2: the 30-bit Morton code of each triangle (accel::lbvh::morton) and its id,
// the (key, value) pairs of the sort.

@group(0) @binding(0) var<uniform> params: BuildParams;
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
@group(0) @binding(2) var<storage, read> bounds: array<u32>;
@group(0) @binding(3) var<storage, read_write> keys: array<u32>;
@group(0) @binding(4) var<storage, read_write> vals: array<u32>;

fn key_float(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k & 0x7fffffffu, (k & 0x80000000u) != 0u));
}

// accel::lbvh::axis_scale: 2^(136 - exponent), or 0 for an exponent outside 9..=254.
fn axis_scale(e: f32) -> f32 {
    let ex = (bitcast<u32>(e) >> 23u) & 0xffu;
    if ex < 9u || ex > 254u {
        return 0.0;
    }
    return bitcast<f32>((263u - ex) << 23u);
}

fn expand_bits(v: u32) -> u32 {
    var x = v & 1023u;
    x = (x * 0x00010001u) & 0xFF0000FFu;
    x = (x * 0x00000101u) & 0x0F00F00Fu;
    x = (x * 0x00000011u) & 0xC30C30C3u;
    x = (x * 0x00000005u) & 0x49249249u;
    return x;
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg_id: vec3u, @builtin(num_workgroups) num_wg: vec3u, @builtin(local_invocation_index) local: u32) {
    let i = linear_id(wg_id, num_wg, local, 256u);
    if i >= params.n_tris {
        return;
    }
    let lo = vec3f(key_float(~bounds[0]), key_float(~bounds[1]), key_float(~bounds[2]));
    let hi = vec3f(key_float(bounds[3]), key_float(bounds[4]), key_float(bounds[5]));
    let e = hi - lo;
    let s = vec3f(axis_scale(e.x), axis_scale(e.y), axis_scale(e.z));
    let b = tri_box(i);
    let c2 = b.lo + b.hi;
    // (c2 - lo) * s: a rounded subtract, then an exact product by a power of two
    let q = clamp((c2 - lo) * s, vec3f(0.0), vec3f(1023.0));
    let cell = vec3u(q);
    keys[i] = (expand_bits(cell.x) << 2u) | (expand_bits(cell.y) << 1u) | expand_bits(cell.z);
    vals[i] = i;
}
