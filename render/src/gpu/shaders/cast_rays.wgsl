// Ray-buffer entry point of the gpu-cast kernels (gpu/cast/rays.rs): one thread per
// ray of a RayBuffer chunk, through the structure kernel's `trace`. Appended to the
// module of common.wgsl + cast.wgsl + cast_<structure>.wgsl, with ANY_HIT written in.
//
// Output (binding 4, `hits`): closest hit, per ray (prim, t bits, u bits, v bits) as
// `main` writes per pixel; any hit, one u32 per ray packed four to a vec4u: 1 hit,
// 0 miss, 2 overflowed, 3 loop cut short (gpu::status: the renderer makes both an
// error). A ray that is not valid (rays::RayEntry::is_valid: a non-finite
// origin or direction component, t_min not finite or negative, t_max NaN) is a miss
// without a trace; the tests are on the bits (WGSL may assume no NaN).

// rays::RayEntry, 32 bytes.
struct RayIn {
    origin: vec3f,
    t_min: f32,
    dir: vec3f,
    t_max: f32,
}

@group(0) @binding(6) var<storage, read> rays: array<RayIn>;

override WG_RAYS: u32 = 64u;

fn is_nan_bits(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7fffffffu) > 0x7f800000u;
}

fn ray_valid(r: RayIn) -> bool {
    let o = is_finite(r.origin.x) && is_finite(r.origin.y) && is_finite(r.origin.z);
    let d = is_finite(r.dir.x) && is_finite(r.dir.y) && is_finite(r.dir.z);
    // t_min >= 0 on the bits: +0.0 or a positive finite value (sign bit clear)
    let t0 = is_finite(r.t_min) && (bitcast<u32>(r.t_min) & 0x80000000u) == 0u;
    return o && d && t0 && !is_nan_bits(r.t_max);
}

@compute @workgroup_size(WG_RAYS)
fn main_rays(@builtin(global_invocation_id) gid: vec3u, @builtin(num_workgroups) nwg: vec3u) {
    F32_INF = params.inf;
    SLAB_PAD = params.slab_pad;
    // 2D dispatch where one dimension of workgroups is not enough
    let i = gid.y * nwg.x * WG_RAYS + gid.x;
    if i >= arrayLength(&rays) {
        return;
    }
    let r = rays[i];
    var h = Hit(0.0, 0.0, 0.0, NONE_ID);
    if ray_valid(r) {
        let ray = Ray(r.origin, r.dir, vec3f(1.0) / r.dir);
        RAY_T_MIN = r.t_min;
        RAY_T_MAX = r.t_max;
        if WATERTIGHT == 1u {
            WT_RAY = wt_setup(ray);
        }
        h = trace(ray);
    }
    if overflowed {
        atomicAdd(&counters[SLOT_STACK_OVERFLOW], 1u);
    } else if loop_cut {
        atomicAdd(&counters[SLOT_LOOP_CUT], 1u);
    }
    if ANY_HIT == 1u {
        var word = select(0u, 1u, h.prim != NONE_ID);
        if overflowed {
            word = 2u;
        } else if loop_cut {
            word = 3u;
        }
        hits[i / 4u][i % 4u] = word;
    } else if overflowed {
        hits[i] = vec4u(OVERFLOW_ID, 0u, 0u, 0u);
    } else if loop_cut {
        hits[i] = vec4u(CUT_ID, 0u, 0u, 0u);
    } else if h.prim == NONE_ID {
        hits[i] = vec4u(NONE_ID, 0u, 0u, 0u);
    } else {
        hits[i] = vec4u(h.prim, bitcast<u32>(h.t), bitcast<u32>(h.u), bitcast<u32>(h.v));
    }
}
