// gpu-cast:cwbvh: the compressed wide BVH of Ylitie, Karras and Laine (2017), 8 children
// per 80-byte node, traversed with the paper's node-group stack, step for step as its CPU
// twin accel::cwbvh::Cwbvh::intersect_counted (the module docs there give every bit).
//
// A group is (child_base, hits << 24 | imask): the hit internal children of one node
// (bit 24 + (slot ^ oct_inv), popped highest first, so nearer-by-octant first) and the
// node's imask, whose bits below a slot give that child's index. Each node decodes its 8
// child boxes (p + q * scale: the product is exact, so a fused multiply-add gives the
// same bits) and tests them with the shared conservative ray_box; the hit leaves'
// triangles (a 24-bit mask over prims[prim_base..]) are tested right after the node.

// accel::cwbvh::CwNode, 80 bytes. e_imask: bytes 0..3 the scale exponents e[x, y, z],
// byte 3 imask. Each vec2u holds 8 bytes, byte s = slot s (little endian).
struct CwNode {
    p: vec3f,
    e_imask: u32,
    child_base: u32,
    prim_base: u32,
    child_meta: vec2u,
    qlo_x: vec2u,
    qhi_x: vec2u,
    qlo_y: vec2u,
    qhi_y: vec2u,
    qlo_z: vec2u,
    qhi_z: vec2u,
}

// Replaced at pipeline creation with the tree's need (its deepest node).
const STACK_SIZE: u32 = 32u;

// Byte `slot` of 8 bytes held in a vec2u.
fn slot_byte(v: vec2u, slot: u32) -> u32 {
    return (v[slot >> 2u] >> ((slot & 3u) * 8u)) & 0xffu;
}

// accel::cwbvh::scale_of: the power of two of exponent byte e.
fn scale_of(e: u32) -> f32 {
    return bitcast<f32>(e << 23u);
}

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    if params.n_nodes == 0u {
        return best;
    }
    let oct_inv = ray_octant(ray) ^ 7u;
    var stack: array<vec2u, STACK_SIZE>;
    var sp = 0u;
    // the root: the one internal child of a virtual group
    var group = vec2u(0u, 0x80000000u);
    // Every loop leaves by its condition only, so that a condition still true after a
    // loop shows the adapter cut it short (cast.wgsl).
    var live = true;
    while live {
        if (group.y & 0xff000000u) != 0u {
            let bit = firstLeadingBit(group.y & 0xff000000u);
            let hits_imask = group.y;
            group.y &= ~(1u << bit);
            if (group.y & 0xff000000u) != 0u {
                if sp == STACK_SIZE {
                    overflowed = true;
                    return best;
                }
                stack[sp] = group;
                sp += 1u;
            }
            let slot = (bit - 24u) ^ oct_inv;
            let n = nodes[group.x + countOneBits(hits_imask & ((1u << slot) - 1u))];
            if COUNT_VISITS == 1u {
                visit_nodes += 1u;
            }
            let s = vec3f(scale_of(n.e_imask & 0xffu), scale_of((n.e_imask >> 8u) & 0xffu), scale_of((n.e_imask >> 16u) & 0xffu));
            let imask = n.e_imask >> 24u;
            var hits = 0u;
            var tri_hits = 0u;
            var c = 0u;
            for (; c < 8u; c++) {
                let m = slot_byte(n.child_meta, c);
                if m == 0u {
                    continue;
                }
                let lo = n.p + vec3f(f32(slot_byte(n.qlo_x, c)), f32(slot_byte(n.qlo_y, c)), f32(slot_byte(n.qlo_z, c))) * s;
                let hi = n.p + vec3f(f32(slot_byte(n.qhi_x, c)), f32(slot_byte(n.qhi_y, c)), f32(slot_byte(n.qhi_z, c))) * s;
                if ray_box(ray, lo, hi, prune_t(best.t)) < 0.0 {
                    continue;
                }
                if (imask & (1u << c)) != 0u {
                    hits |= 1u << (24u + (c ^ oct_inv));
                } else {
                    tri_hits |= (m >> 5u) << (m & 31u);
                }
            }
            if c < 8u {
                loop_cut = true;
                return best;
            }
            group = vec2u(n.child_base, hits | imask);
            while tri_hits != 0u {
                let b = firstLeadingBit(tri_hits);
                tri_hits &= ~(1u << b);
                test_triangle(prims[n.prim_base + b], ray, &best);
                if found_any(best) {
                    return best;
                }
            }
            if tri_hits != 0u {
                loop_cut = true;
                return best;
            }
        } else if sp > 0u {
            sp -= 1u;
            group = stack[sp];
        } else {
            live = false;
        }
    }
    if live {
        loop_cut = true;
    }
    return best;
}
