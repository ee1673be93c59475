// gpu-cast:kdtree: front-to-back stack traversal (accel::kdtree::intersect_tree). Pop a
// node, test its cell against the closest hit so far, test a leaf's triangles, or push
// the far child then the near one. After each loop, a condition that still holds means
// the adapter cut the loop short (cast.wgsl, `loop_cut`).

// Replaced at pipeline creation with the tree's need (KdTree::stack_size).
const STACK_SIZE: u32 = 64u;

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    if params.n_nodes == 0u {
        return best;
    }
    var stack: array<u32, STACK_SIZE>;
    stack[0] = 0u;
    var sp = 1u;
    while sp > 0u {
        sp -= 1u;
        let node = nodes[stack[sp]];
        if ray_box(ray, node.min, node.max, prune_t(best.t)) < 0.0 {
            continue;
        }
        let first = node.first;
        let kind = node_kind(node.packed);
        if kind == KIND_LEAF {
            if !test_leaf(first, node_count(node.packed), ray, &best) {
                loop_cut = true;
                return best;
            }
            if found_any(best) {
                return best;
            }
        } else if kind == KIND_INTERNAL {
            let neg = ray.dir[node_tag(node.packed)] < 0.0;
            let near = select(first, first + 1u, neg);
            let far = select(first + 1u, first, neg);
            if sp + 2u > STACK_SIZE {
                overflowed = true;
                return best;
            }
            stack[sp] = far;
            stack[sp + 1u] = near;
            sp += 2u;
        }
    }
    if sp > 0u {
        loop_cut = true;
    }
    return best;
}
