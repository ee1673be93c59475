// gpu-cast:brute: every triangle for every pixel (accel::brute::intersect_all).

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    var i = 0u;
    for (; i < params.n_tris; i++) {
        test_triangle(i, ray, &best);
        if ANY_HIT == 1u && best.prim != NONE_ID {
            return best;
        }
    }
    // the loop's condition still holds: the adapter ended it (cast.wgsl)
    if i < params.n_tris {
        loop_cut = true;
    }
    return best;
}
