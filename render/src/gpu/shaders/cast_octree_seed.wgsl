// gpu-cast:octree-seed: Algorithm 2 of the seed (accel::octree_seed::intersect_seed).
// A stack of (node, next child to hand out); the root goes on without a box test; an
// INTERNAL node on top hands out its children in array order, pushing one when the
// ray meets its box before the closest hit so far; a LEAF on top tests the triangles
// of its TRIANGLE cells and is popped. After each loop, a condition that still holds
// means the adapter cut the loop short (cast.wgsl, `loop_cut`).

// Replaced at pipeline creation with the tree's need (seed_stack_size(max_depth)).
const STACK_SIZE: u32 = 64u;

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    if params.n_nodes == 0u {
        return best;
    }
    // .x node, .y next child
    var stack: array<vec2u, STACK_SIZE>;
    stack[0] = vec2u(0u, 0u);
    var top = 1u;
    while top > 0u {
        let entry = stack[top - 1u];
        let node = nodes[entry.x];
        let count = node_count(node.packed);
        if entry.y >= count {
            top -= 1u;
        } else if node_kind(node.packed) == KIND_LEAF {
            let end = node.first + count;
            var c = node.first;
            for (; c < end; c++) {
                test_triangle(nodes[c].first, ray, &best);
                if ANY_HIT == 1u && best.prim != NONE_ID {
                    return best;
                }
            }
            if c < end {
                loop_cut = true;
                return best;
            }
            top -= 1u;
        } else {
            let c = node.first + entry.y;
            stack[top - 1u].y = entry.y + 1u;
            let child = nodes[c];
            if ray_box(ray, child.min, child.max, prune_t(best.t)) >= 0.0 {
                if top == STACK_SIZE {
                    overflowed = true;
                    return best;
                }
                stack[top] = vec2u(c, 0u);
                top += 1u;
            }
        }
    }
    if top > 0u {
        loop_cut = true;
    }
    return best;
}
