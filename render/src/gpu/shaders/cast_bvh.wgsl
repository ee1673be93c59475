// gpu-cast:bvh: the flat BVH, nearer child first (accel::bvh::Bvh::intersect_flat).
// Both children are tested; with both hit, the far one is pushed with its entry
// distance and the near one followed; popped entries are dropped when the box test
// with the current closest hit would reject them.

// Replaced at pipeline creation with the tree's need (its deepest leaf).
const STACK_SIZE: u32 = 64u;

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    if params.n_nodes == 0u {
        return best;
    }
    let root = nodes[0];
    if COUNT_VISITS == 1u {
        visit_nodes += 1u;
    }
    if ray_box(ray, root.min, root.max, prune_t(best.t)) < 0.0 {
        return best;
    }
    var stack_node: array<u32, STACK_SIZE>;
    var stack_t: array<f32, STACK_SIZE>;
    var sp = 0u;
    var cur = 0u;
    // `cur` is a node still to visit. Both loops leave by their conditions only, so that
    // a condition still true after a loop shows the adapter cut it short (cast.wgsl).
    var live = true;
    while live {
        let n = nodes[cur];
        let first = n.first;
        if COUNT_VISITS == 1u {
            visit_nodes += 1u;
        }
        if node_kind(n.packed) == KIND_INTERNAL {
            let a = nodes[first];
            let b = nodes[first + 1u];
            if COUNT_VISITS == 1u {
                visit_nodes += 2u;
            }
            let ta = ray_box(ray, a.min, a.max, prune_t(best.t));
            let tb = ray_box(ray, b.min, b.max, prune_t(best.t));
            if ta >= 0.0 && tb >= 0.0 {
                let a_near = ta <= tb;
                if sp == STACK_SIZE {
                    overflowed = true;
                    return best;
                }
                stack_node[sp] = select(first, first + 1u, a_near);
                stack_t[sp] = select(ta, tb, a_near);
                sp += 1u;
                cur = select(first + 1u, first, a_near);
                continue;
            }
            if ta >= 0.0 {
                cur = first;
                continue;
            }
            if tb >= 0.0 {
                cur = first + 1u;
                continue;
            }
        } else {
            if !test_leaf(first, node_count(n.packed), ray, &best) {
                loop_cut = true;
                return best;
            }
            if found_any(best) {
                return best;
            }
        }
        // Pop the next node that ray_box(.., prune_t(best.t)) would still accept: its
        // box passed with a larger t_max when pushed, so that test is `entry <= pop_limit`.
        let limit = pop_limit(best.t);
        live = false;
        while !live && sp > 0u {
            sp -= 1u;
            if stack_t[sp] <= limit {
                cur = stack_node[sp];
                live = true;
            }
        }
        if !live && sp > 0u {
            loop_cut = true;
            return best;
        }
    }
    if live {
        loop_cut = true;
    }
    return best;
}
