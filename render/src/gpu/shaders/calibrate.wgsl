// A fixed amount of arithmetic, for the clock calibration of gpu::calibrate: every
// invocation runs ITERS dependent multiply-adds on a value it loads and stores, so the
// dispatch time follows the SM clock (it touches 4 bytes per invocation of memory).

@group(0) @binding(0) var<storage, read_write> data: array<f32>;

// Replaced at pipeline creation.
const ITERS: u32 = 1024u;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&data) {
        return;
    }
    var x = data[i];
    var k = 0u;
    for (; k < ITERS; k++) {
        x = fma(x, 0.999999, 1e-7);
    }
    data[i] = x;
}
