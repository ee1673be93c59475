// Ray casting, one thread per pixel: bindings, the leaf triangle test and the entry
// point shared by the gpu-cast kernels. Each kernel file (cast_<structure>.wgsl)
// appended after this one defines `fn trace(ray: Ray) -> Hit`, which sets
// `overflowed` and returns early when its fixed stack is full, and sets `loop_cut` and
// returns early when one of its loops ended while the loop's own condition still held.
// That happens only where the adapter stops loops from outside: llvmpipe (lavapipe)
// ends every loop of an invocation once it has run 65535 iterations in all (see
// gpu::status). Every data-dependent loop is therefore followed by a test of its
// condition.

@group(0) @binding(0) var<uniform> params: CastParams;
// accel::Triangles.v: triangle i is tris[3i], tris[3i + 1], tris[3i + 2] (w unused)
@group(0) @binding(1) var<storage, read> tris: array<vec4f>;
// The structure's nodes: `TreeNode` is an alias written in by gpu::cast::kernel_wgsl,
// `Node` (the flat layout) for every kernel but cast_cwbvh.wgsl's `CwNode`.
@group(0) @binding(2) var<storage, read> nodes: array<TreeNode>;
@group(0) @binding(3) var<storage, read> prims: array<u32>;
// per pixel (prim, t bits, u bits, v bits)
@group(0) @binding(4) var<storage, read_write> hits: array<vec4u>;
// pixels that stopped early, per way of stopping (slots below); with COUNT_VISITS, the
// 64-bit totals of node loads and triangle tests (low word, then high word)
@group(0) @binding(5) var<storage, read_write> counters: array<atomic<u32>>;

// Replaced at pipeline creation from gpu::status (the one list of the ways a kernel
// stops early): the counter slots, and the prims written for such pixels (never a
// triangle id the renderer accepts: it reports the counts as errors).
const SLOT_STACK_OVERFLOW: u32 = 0u;
const SLOT_LOOP_CUT: u32 = 1u;
const OVERFLOW_ID: u32 = 0xfffffffeu;
const CUT_ID: u32 = 0xfffffffdu;

// Replaced at pipeline creation (gpu::cast::CastOptions::count_visits): 1 counts the
// node records each invocation loads (the bvh and cwbvh kernels) and the triangles it
// tests, summed over the frame into counters[SLOT_VISIT_NODES..+2] and
// counters[SLOT_VISIT_TRIS..+2]. 0 (the default) compiles the counting out.
const COUNT_VISITS: u32 = 0u;
const SLOT_VISIT_NODES: u32 = 2u;
const SLOT_VISIT_TRIS: u32 = 4u;
var<private> visit_nodes: u32 = 0u;
var<private> visit_tris: u32 = 0u;

// Adds v to the 64-bit counter at counters[slot] (low) and counters[slot + 1] (high):
// the carry is exact, as atomicAdd returns the value it added to.
fn add_wide(slot: u32, v: u32) {
    let old = atomicAdd(&counters[slot], v);
    if old + v < old {
        atomicAdd(&counters[slot + 1u], 1u);
    }
}

// Replaced at pipeline creation (gpu::cast::PixelOrder): 0 gives invocation (x, y) of
// the grid pixel (x, y); 1 walks each workgroup's square power-of-two tile in Morton
// order by local invocation index (so a 32-wide warp of a 16x16 group covers an 8x4
// block instead of a 16x2 strip).
const PIXEL_ORDER: u32 = 0u;

// The even bits of v, packed (the x of a Morton index; y is even_bits(v >> 1)).
fn even_bits(v: u32) -> u32 {
    var x = v & 0x55555555u;
    x = (x | (x >> 1u)) & 0x33333333u;
    x = (x | (x >> 2u)) & 0x0f0f0f0fu;
    x = (x | (x >> 4u)) & 0x00ff00ffu;
    x = (x | (x >> 8u)) & 0x0000ffffu;
    return x;
}

override WG_X: u32 = 8u;
override WG_Y: u32 = 8u;

var<private> overflowed: bool = false;
var<private> loop_cut: bool = false;

// Replaced at pipeline creation: 1 for the watertight triangle test (`+watertight`),
// 0 for Möller–Trumbore.
const WATERTIGHT: u32 = 0u;
// The watertight test's per-ray set-up, made once per ray in `main`.
var<private> WT_RAY: WtRay;

// Replaced at pipeline creation: 1 for an any-hit (occlusion) query, where every
// traversal returns at its first hit (cast_rays.wgsl), 0 for the closest hit.
const ANY_HIT: u32 = 0u;
// The ray's range (t_min, t_max]: (0, inf) for camera rays, set per ray by main_rays.
var<private> RAY_T_MIN: f32 = 0.0;
var<private> RAY_T_MAX: f32;

// Replaced at pipeline creation with accel::intersect::T_MAX_SLACK (CPU bits).
const T_MAX_SLACK: f32 = 1.0;

// accel::intersect::prune_t: the t_max every traversal passes to ray_box.
fn prune_t(best_t: f32) -> f32 {
    return best_t * T_MAX_SLACK;
}

// accel::intersect::pop_limit: the entry distance up to which ray_box(.., prune_t(t))
// still accepts a box it accepted before with a larger t_max.
fn pop_limit(best_t: f32) -> f32 {
    return prune_t(best_t) * SLAB_PAD;
}

// accel::intersect::TriangleTest::test
fn test_triangle(id: u32, ray: Ray, best: ptr<function, Hit>) {
    if COUNT_VISITS == 1u {
        visit_tris += 1u;
    }
    let b = 3u * id;
    var h: vec3f;
    if WATERTIGHT == 1u {
        h = ray_triangle_wt(WT_RAY, ray, tris[b].xyz, tris[b + 1u].xyz, tris[b + 2u].xyz);
    } else {
        h = ray_triangle(ray, tris[b].xyz, tris[b + 1u].xyz, tris[b + 2u].xyz);
    }
    if h.x > RAY_T_MIN && better_than(*best, h.x, id) {
        *best = Hit(h.x, h.y, h.z, id);
    }
}

// Tests prims[first .. first + count] (a leaf); false when the adapter cut the loop.
// An any-hit query stops at the first hit (the caller then returns, see `found_any`).
fn test_leaf(first: u32, count: u32, ray: Ray, best: ptr<function, Hit>) -> bool {
    let end = first + count;
    var k = first;
    for (; k < end; k++) {
        test_triangle(prims[k], ray, best);
        if ANY_HIT == 1u && (*best).prim != NONE_ID {
            return true;
        }
    }
    return k >= end;
}

// An any-hit query is answered once a hit is found: every traversal returns then.
fn found_any(best: Hit) -> bool {
    return ANY_HIT == 1u && best.prim != NONE_ID;
}

// Where every traversal starts: no hit yet, at the ray's t_max (accel's Hit::start).
fn no_hit() -> Hit {
    return Hit(RAY_T_MAX, 0.0, 0.0, NONE_ID);
}

@compute @workgroup_size(WG_X, WG_Y)
fn main(@builtin(global_invocation_id) global_id: vec3u, @builtin(workgroup_id) wg_id: vec3u, @builtin(local_invocation_index) local: u32) {
    var gid = global_id;
    if PIXEL_ORDER == 1u {
        gid = vec3u(wg_id.x * WG_X + even_bits(local), wg_id.y * WG_Y + even_bits(local >> 1u), 0u);
    }
    let rg = params.rg;
    F32_INF = params.inf;
    SLAB_PAD = params.slab_pad;
    RAY_T_MAX = params.inf;
    if gid.x >= rg.width || gid.y >= rg.height {
        return;
    }
    let i = gid.y * rg.width + gid.x;
    let ray = primary_ray(rg, gid.x, gid.y);
    if WATERTIGHT == 1u {
        WT_RAY = wt_setup(ray);
    }
    let h = trace(ray);
    if COUNT_VISITS == 1u {
        add_wide(SLOT_VISIT_NODES, visit_nodes);
        add_wide(SLOT_VISIT_TRIS, visit_tris);
    }
    if overflowed {
        atomicAdd(&counters[SLOT_STACK_OVERFLOW], 1u);
        hits[i] = vec4u(OVERFLOW_ID, 0u, 0u, 0u);
    } else if loop_cut {
        atomicAdd(&counters[SLOT_LOOP_CUT], 1u);
        hits[i] = vec4u(CUT_ID, 0u, 0u, 0u);
    } else if h.prim == NONE_ID {
        hits[i] = vec4u(NONE_ID, 0u, 0u, 0u);
    } else {
        hits[i] = vec4u(h.prim, bitcast<u32>(h.t), bitcast<u32>(h.u), bitcast<u32>(h.v));
    }
}
