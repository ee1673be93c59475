// Pixel keys through one 64-bit atomicMax (SHADER_INT64 + SHADER_INT64_ATOMIC_MIN_MAX):
// high word bitcast(1/w) (positive f32 bits order like u32: larger = nearer), low word
// ~id (larger = lower id). The buffer is cleared to 0 (= empty) before the pass. As
// little-endian words this is the layout raster_resolve.wgsl reads: (~id, 1/w bits).
@group(0) @binding(2) var<storage, read_write> keys: array<atomic<u64>>;

fn write_fragment(pixel: u32, inv_w: f32, id: u32) {
    atomicMax(&keys[pixel], (u64(bitcast<u32>(inv_w)) << 32u) | u64(~id));
}
