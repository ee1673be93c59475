// Pixel keys through 32-bit atomics, two passes over the triangles (for adapters
// without 64-bit atomic min/max): PASS 0 keeps the largest bitcast(1/w) per pixel in
// word 2i+1; PASS 1 recomputes every fragment bit for bit and, where its depth equals
// the winner's, keeps the largest ~id in word 2i. Same layout and meaning as
// raster_key64.wgsl; cleared to 0 before PASS 0.
@group(0) @binding(2) var<storage, read_write> keys: array<atomic<u32>>;

override PASS: u32 = 0u;

fn write_fragment(pixel: u32, inv_w: f32, id: u32) {
    let d = bitcast<u32>(inv_w);
    if PASS == 0u {
        atomicMax(&keys[2u * pixel + 1u], d);
    } else if atomicLoad(&keys[2u * pixel + 1u]) == d {
        atomicMax(&keys[2u * pixel], ~id);
    }
}
