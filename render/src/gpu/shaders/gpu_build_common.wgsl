// Shared by the gpu_build_* kernels (render/src/gpu/build/mod.rs; CPU twin: accel/src/lbvh.rs).

// gpu::build::BuildParams, one uniform per dispatch group.
struct BuildParams {
    // triangles in the scene
    n_tris: u32,
    // items of a radix pass (n_tris for the Morton sort, n_tris - 1 for the prefix sort)
    n_items: u32,
    // the digit's shift of a radix pass
    shift: u32,
    // radix tiles of n_items
    num_tiles: u32,
}

const LEAF_BIT: u32 = 0x80000000u;
const NONE: u32 = 0xffffffffu;

// Invocation index over a dispatch of (x, y) workgroups of `wg` invocations (the host
// splits large dispatches over y: at most 65535 workgroups per dimension).
fn linear_id(wg_id: vec3u, num_wg: vec3u, local: u32, wg: u32) -> u32 {
    return (wg_id.y * num_wg.x + wg_id.x) * wg + local;
}

struct Box3 {
    lo: vec3f,
    hi: vec3f,
}
