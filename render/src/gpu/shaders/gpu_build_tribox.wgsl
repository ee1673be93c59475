// Prepended to the gpu_build_* kernels that bind `tris`.

// accel::Triangles::bounds_of: min / max of the three vertices, in this order.
fn tri_box(i: u32) -> Box3 {
    let a = tris[3u * i].xyz;
    let b = tris[3u * i + 1u].xyz;
    let c = tris[3u * i + 2u].xyz;
    return Box3(min(min(a, b), c), max(max(a, b), c));
}
