// gpu-cast:octree: the improved octree, front to back (accel::octree::intersect_octree).
// Children are visited in the order of octants k ^ ray octant, k = 0..8; a popped
// node whose entry distance is beyond the closest hit is skipped. After each loop, a
// condition that still holds means the adapter cut the loop short (cast.wgsl, `loop_cut`).

// Replaced at pipeline creation with the tree's need (octree_stack_size(max_depth)).
const STACK_SIZE: u32 = 64u;

fn trace(ray: Ray) -> Hit {
    var best = no_hit();
    if params.n_nodes == 0u {
        return best;
    }
    let root = nodes[0];
    let t_root = ray_box(ray, root.min, root.max, prune_t(best.t));
    if t_root < 0.0 {
        return best;
    }
    let oct = ray_octant(ray);
    // node and the entry distance of its box when it was pushed
    var stack_node: array<u32, STACK_SIZE>;
    var stack_t: array<f32, STACK_SIZE>;
    stack_node[0] = 0u;
    stack_t[0] = t_root;
    var top = 1u;
    while top > 0u {
        top -= 1u;
        let index = stack_node[top];
        // What ray_box(.., prune_t(best.t)) would still accept (a hit at equal t with
        // a lower id can still win, and sit on the box face).
        if stack_t[top] > pop_limit(best.t) {
            continue;
        }
        let node = nodes[index];
        let first = node.first;
        let count = node_count(node.packed);
        if node_kind(node.packed) == KIND_LEAF {
            if !test_leaf(first, count, ray, &best) {
                loop_cut = true;
                return best;
            }
            if found_any(best) {
                return best;
            }
            continue;
        }
        // Slot k holds the child of octant k ^ oct, so slot 0 is the nearest cell.
        var slot_node = array<u32, 8>(NONE_ID, NONE_ID, NONE_ID, NONE_ID, NONE_ID, NONE_ID, NONE_ID, NONE_ID);
        var slot_t: array<f32, 8>;
        let end = first + count;
        var c = first;
        for (; c < end; c++) {
            let child = nodes[c];
            let t = ray_box(ray, child.min, child.max, prune_t(best.t));
            if t >= 0.0 {
                let s = node_tag(child.packed) ^ oct;
                slot_node[s] = c;
                slot_t[s] = t;
            }
        }
        if c < end {
            loop_cut = true;
            return best;
        }
        // Push far to near so the nearest is popped first.
        var s = 8;
        for (; s > 0; s--) {
            let n = slot_node[s - 1];
            if n != NONE_ID {
                if top == STACK_SIZE {
                    overflowed = true;
                    return best;
                }
                stack_node[top] = n;
                stack_t[top] = slot_t[s - 1];
                top += 1u;
            }
        }
        if s > 0 {
            loop_cut = true;
            return best;
        }
    }
    if top > 0u {
        loop_cut = true;
    }
    return best;
}
