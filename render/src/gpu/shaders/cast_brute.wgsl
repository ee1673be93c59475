// gpu-cast:brute: every triangle for every pixel (accel::brute::intersect_all).

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    for (var i = 0u; i < params.n_tris; i++) {
        test_triangle(i, ray, &best);
        if ANY_HIT == 1u && best.prim != NONE_ID {
            return best;
        }
    }
    return best;
}
