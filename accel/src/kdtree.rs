//! SAH kd-tree with "perfect splits", built in O(n log n) after Wald & Havran (2006),
//! stored in the shared flat layout and traversed front to back with an explicit stack.
//!
//! # Build
//!
//! Every triangle reference in a node carries a box: the bounds of the part of the
//! triangle inside the node's cell. Per axis, each box gives a *start* and an *end*
//! event (or one *planar* event when the box is flat on that axis). The three event
//! lists are sorted once at the root, as `u64` keys `(position, kind, triangle)`, and
//! stay sorted through every split: the references that go to one side only keep their
//! events (a stable partition), and only the triangles that straddle the plane get new
//! events, from their triangle clipped to each child cell (Sutherland–Hodgman in f64,
//! bounds rounded outwards and padded). Those few events are sorted and merged in. One
//! sweep per axis and node evaluates the SAH at every event position, so a node costs
//! O(N) plus the sort of its straddlers, and the build O(n log n).
//!
//! Cost model (relative, per ray): `traversal_cost + intersect_cost * (P_L N_L + P_R N_R)`,
//! multiplied by `empty_bonus` when one side is empty (so empty space is cut off); a
//! leaf costs `intersect_cost * N`. Planar triangles in the split plane go to the side
//! with the lower cost. A node becomes a leaf when splitting is not cheaper, when it has
//! `leaf_size` or fewer references, or at the depth limit.
//!
//! # Exactness
//!
//! The traversal tests every popped node's cell with [`ray_box`] against the current
//! best `t` (times [`T_MAX_SLACK`]), so it prunes only cells the ray cannot reach before
//! `best.t`; the hit order of [`Hit::better_than`] does the rest. For that to equal brute
//! force, every point the triangle test accepts must lie in some leaf cell that
//! references the triangle, and the cell test must accept the ray there:
//!
//! * Clipped boxes are conservative: the triangle is clipped to the child cell grown by
//!   a pad of [`PAD_ULPS`] ulps of its largest coordinate, and the bounds (rounded
//!   outwards, padded again) are intersected with the triangle's own box and the cell.
//!   A box ending on the split plane goes below only, one starting on it above only:
//!   the closed cells share the plane, and `ray_box` accepts rays lying in a face plane.
//! * The triangle test accepts some hits just outside the triangle's box: a ray with a
//!   zero y component running one ulp below a mesh edge that lies in a plane y = c is
//!   reported to hit the triangle above the edge, whose box starts at c. So every node
//!   stores its cell with the minimum moved [`BOX_MIN_ULPS`] ulps down. The maximum
//!   stays exact, so the split is still `nodes[first].max[axis]`. The build works on
//!   the true cells; the stored boxes are the only place these ulps appear.
//! * Children lie inside their parent (the below child keeps the parent's stored
//!   minimum, the above child's stored minimum is the split moved down, which is not
//!   below the parent's moved minimum), so a child's slab test never accepts a ray its
//!   parent rejects.
//! * Not covered (nor by any structure with exact boxes): the mirror case, a ray a few
//!   ulps *above* a triangle's box that the triangle test still accepts (none showed up
//!   in millions of test rays). Covering it would need the stored maximum moved up too,
//!   so the split would no longer be `nodes[first].max[axis]`.
//!
//! # Layout
//!
//! INTERNAL: `count = 2`, `tag` = split axis, children at `first` (below) and `first+1`
//! (above), the split at `nodes[first].max[axis]`. The above child's stored box starts
//! `BOX_MIN_ULPS` ulps below the split (see above), so the two children overlap by
//! those ulps. LEAF: `first`/`count` into `prims` (a triangle may be referenced by
//! several leaves; empty leaves have `count = 0`).
//! An empty scene is one empty leaf with a point box at the origin.

use crate::geom::{Aabb, Triangles};
use crate::intersect::{
    prune_t, ray_box, Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight,
};
use crate::layout::{FlatTree, Node, NodeKind, Promises, MAX_COUNT};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};
use glam::{DVec3, Vec3};
use std::time::Instant;

/// What the kd-tree promises to [`FlatTree::validate`].
pub const PROMISES: Promises = Promises {
    children_inside_parent: true,
    leaf_box_bounds_triangles: true,
};

/// Capacity of the fixed traversal stack. The stack never holds more than
/// `max_depth + 1` entries (each level leaves at most one far child behind, and a
/// popped internal node pushes two), and the build caps the depth at
/// [`MAX_DEPTH_LIMIT`], so this is always enough.
pub const STACK_SIZE: usize = 64;
/// Hard cap on the tree depth, whatever the parameters say.
pub const MAX_DEPTH_LIMIT: u32 = (STACK_SIZE - 2) as u32;
/// Pad of clipped reference boxes, in ulps of the triangle's largest coordinate
/// magnitude (covers the rounding of the clipping and of the triangle test near cell
/// boundaries; references only grow into cells within the pad).
pub const PAD_ULPS: f64 = 4.0;

/// Factor on the best `t` passed to `ray_box` as its `t_max`; found on the kd-tree, now
/// shared by every traversal (see [`crate::intersect::T_MAX_SLACK`]).
pub use crate::intersect::T_MAX_SLACK;

/// How many ulps below its cell minimum a node's stored box starts (module notes).
pub const BOX_MIN_ULPS: u32 = 4;

/// Largest triangle count: ids share a `u64` event key with a 32-bit position and a
/// 2-bit kind, and a leaf count must fit the layout.
pub const MAX_TRIANGLES: usize = if (MAX_COUNT as usize) < (1 << TRI_BITS) {
    MAX_COUNT as usize
} else {
    1 << TRI_BITS
};

/// Build parameters. Costs are relative to one ray/triangle test.
#[derive(Clone, Debug, PartialEq)]
pub struct KdTreeParams {
    /// Cost of visiting an internal node (default 1.0).
    pub traversal_cost: f32,
    /// Cost of one ray/triangle test (default 1.5).
    pub intersect_cost: f32,
    /// Factor applied to the cost of a split with an empty side (default 0.8).
    pub empty_bonus: f32,
    /// Depth limit; `None` picks `8 + 1.3 * log2(n)`, at most `max_depth_cap`.
    pub max_depth: Option<u32>,
    /// Upper bound of the automatic depth limit (default 40).
    pub max_depth_cap: u32,
    /// Nodes with this many references or fewer become leaves (default 1).
    pub leaf_size: usize,
}

impl Default for KdTreeParams {
    fn default() -> Self {
        KdTreeParams {
            traversal_cost: 1.0,
            intersect_cost: 1.5,
            empty_bonus: 0.8,
            max_depth: None,
            max_depth_cap: 40,
            leaf_size: 1,
        }
    }
}

impl KdTreeParams {
    /// The depth limit used for `n` triangles (never above [`MAX_DEPTH_LIMIT`]).
    pub fn depth_limit(&self, n: usize) -> u32 {
        let d = match self.max_depth {
            Some(d) => d,
            None => ((8.0 + 1.3 * (n.max(1) as f64).log2()) as u32).min(self.max_depth_cap),
        };
        d.min(MAX_DEPTH_LIMIT)
    }
}

/// A built kd-tree.
pub struct KdTree {
    tree: FlatTree,
    stats: BuildStats,
    max_depth: u32,
}

impl KdTree {
    /// Builds with [`KdTreeParams::default`].
    pub fn build(tris: &Triangles) -> KdTree {
        Self::build_with(tris, &KdTreeParams::default())
    }

    /// Builds with the given parameters. Panics only for more than [`MAX_TRIANGLES`]
    /// triangles.
    pub fn build_with(tris: &Triangles, params: &KdTreeParams) -> KdTree {
        let t0 = Instant::now();
        let (tree, max_depth) = build_tree(tris, params);
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let stats = BuildStats::from_tree(&tree, build_ms);
        KdTree {
            tree,
            stats,
            max_depth,
        }
    }

    pub fn tree(&self) -> &FlatTree {
        &self.tree
    }
    /// Depth of the deepest leaf (root = 0).
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }
    /// Traversal stack entries needed by [`intersect_tree`] on this tree
    /// (`max_depth + 1`); the GPU traversal sizes its stack from this.
    pub fn stack_size(&self) -> usize {
        self.max_depth as usize + 1
    }
}

impl Accel for KdTree {
    fn kind(&self) -> StructureKind {
        StructureKind::KdTree
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => intersect_tree_with::<MollerTrumbore>(&self.tree, tris, ray),
            Isect::Watertight => intersect_tree_with::<Watertight>(&self.tree, tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => trace_tree::<MollerTrumbore, true>(&self.tree, tris, ray),
            Isect::Watertight => trace_tree::<Watertight, true>(&self.tree, tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

/// Front-to-back stack traversal of a kd-tree in the flat layout: pop a node, test its
/// cell with `ray_box` against the best `t` so far, test a leaf's triangles, or push the
/// far child then the near one. The tree's depth must be below [`STACK_SIZE`] (trees
/// from [`KdTree::build_with`] are). Allocation-free.
pub fn intersect_tree(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    intersect_tree_with::<MollerTrumbore>(tree, tris, ray)
}

/// [`intersect_tree`] with the chosen triangle test.
pub fn intersect_tree_with<T: TriangleTest>(tree: &FlatTree, tris: &Triangles, ray: &Ray) -> Hit {
    trace_tree::<T, false>(tree, tris, ray)
}

/// The traversal of [`intersect_tree`]; with `ANY`, it returns at the first hit in the
/// ray's range (occlusion).
pub fn trace_tree<T: TriangleTest, const ANY: bool>(
    tree: &FlatTree,
    tris: &Triangles,
    ray: &Ray,
) -> Hit {
    let test = T::for_ray(ray);
    let nodes = &tree.nodes;
    let mut best = Hit::start(ray);
    if nodes.is_empty() {
        return Hit::NONE;
    }
    let mut stack = [0u32; STACK_SIZE];
    let mut sp = 1usize;
    while sp > 0 {
        sp -= 1;
        let node = &nodes[stack[sp] as usize];
        if ray_box(ray, node.bmin(), node.bmax(), prune_t(best.t)).is_none() {
            continue;
        }
        let first = node.first;
        match node.kind() {
            NodeKind::Leaf => {
                let f = first as usize;
                for &id in &tree.prims[f..f + node.count() as usize] {
                    test.test(tris, id, ray, &mut best);
                    if ANY && best.is_hit() {
                        return best;
                    }
                }
            }
            NodeKind::Internal => {
                let (near, far) = if ray.dir[node.tag() as usize] < 0.0 {
                    (first + 1, first)
                } else {
                    (first, first + 1)
                };
                stack[sp] = far;
                stack[sp + 1] = near;
                sp += 2;
            }
            NodeKind::Triangle => {}
        }
    }
    best.or_none()
}

// ---------------------------------------------------------------------------------
// Events: `position (order-preserving bits) << 32 | kind << 30 | triangle`, so sorting
// the keys sorts by position, then end < planar < start, then triangle id.

const TRI_BITS: u32 = 30;
const TRI_MASK: u64 = (1 << TRI_BITS) - 1;
const END: u64 = 0;
const PLANAR: u64 = 1;
const START: u64 = 2;

#[inline(always)]
fn ord_bits(x: f32) -> u32 {
    let b = (x + 0.0).to_bits(); // -0.0 becomes +0.0: one position, one group
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}
#[inline(always)]
fn from_ord(o: u32) -> f32 {
    f32::from_bits(if o & 0x8000_0000 != 0 {
        o & 0x7fff_ffff
    } else {
        !o
    })
}
#[inline(always)]
fn event(pos: f32, kind: u64, tri: u32) -> u64 {
    ((ord_bits(pos) as u64) << 32) | (kind << TRI_BITS) | tri as u64
}
#[inline(always)]
fn ev_pos(e: u64) -> f32 {
    from_ord((e >> 32) as u32)
}
#[inline(always)]
fn ev_kind(e: u64) -> u64 {
    (e >> TRI_BITS) & 3
}
#[inline(always)]
fn ev_tri(e: u64) -> usize {
    (e & TRI_MASK) as usize
}

type Events = [Vec<u64>; 3];

fn push_events(b: &Aabb, tri: u32, ev: &mut Events) {
    for (k, list) in ev.iter_mut().enumerate() {
        if b.min[k] == b.max[k] {
            list.push(event(b.min[k], PLANAR, tri));
        } else {
            list.push(event(b.min[k], START, tri));
            list.push(event(b.max[k], END, tri));
        }
    }
}

/// Merges the sorted `b` into the sorted `v`, from the back, in place.
fn merge_into(v: &mut Vec<u64>, b: &[u64]) {
    if b.is_empty() {
        return;
    }
    let (mut i, mut j) = (v.len(), b.len());
    v.resize(i + j, 0);
    let mut o = v.len();
    while j > 0 {
        o -= 1;
        if i > 0 && v[i - 1] > b[j - 1] {
            i -= 1;
            v[o] = v[i];
        } else {
            j -= 1;
            v[o] = b[j];
        }
    }
}

// ---------------------------------------------------------------------------------
// Build.

struct Work {
    node: u32,
    cell: Aabb,
    depth: u32,
    /// References in this node.
    n: usize,
    ev: Events,
}

#[derive(Clone, Copy, Debug)]
struct Split {
    axis: usize,
    pos: f32,
    planar_left: bool,
}

fn build_tree(tris: &Triangles, prm: &KdTreeParams) -> (FlatTree, u32) {
    let n = tris.len();
    assert!(
        n <= MAX_TRIANGLES,
        "kd-tree: {n} triangles exceed the supported {MAX_TRIANGLES}"
    );
    if n == 0 {
        let leaf = Node::new(&Aabb::new(Vec3::ZERO, Vec3::ZERO), NodeKind::Leaf, 0, 0, 0);
        return (
            FlatTree {
                nodes: vec![leaf],
                prims: Vec::new(),
            },
            0,
        );
    }

    // Triangles with a non-finite coordinate can never pass the triangle test (their
    // determinant is NaN or infinite); they get a point box at the root's minimum.
    let finite = |b: &Aabb| b.min.is_finite() && b.max.is_finite();
    let mut root = Aabb::EMPTY;
    for i in 0..n {
        let b = tris.bounds_of(i);
        if finite(&b) {
            root = root.union(&b);
        }
    }
    if root.is_empty() {
        root = Aabb::new(Vec3::ZERO, Vec3::ZERO);
    }

    let mut ev: Events = std::array::from_fn(|_| Vec::with_capacity(2 * n));
    for i in 0..n {
        let b = tris.bounds_of(i);
        let b = if finite(&b) {
            b
        } else {
            Aabb::new(root.min, root.min)
        };
        push_events(&b, i as u32, &mut ev);
    }
    for list in ev.iter_mut() {
        list.sort_unstable();
    }

    let depth_limit = prm.depth_limit(n);
    let mut nodes = vec![Node::default()];
    let mut prims: Vec<u32> = Vec::new();
    let mut scratch = Scratch {
        side: vec![0u8; n],
        ..Default::default()
    };
    let mut max_depth = 0u32;
    let mut stack = vec![Work {
        node: 0,
        cell: root,
        depth: 0,
        n,
        ev,
    }];

    while let Some(w) = stack.pop() {
        let split = if w.n > prm.leaf_size && w.depth < depth_limit {
            find_split(&w, prm)
        } else {
            None
        };
        match split {
            None => {
                max_depth = max_depth.max(w.depth);
                let first = prims.len() as u32;
                prims.extend(
                    w.ev[0]
                        .iter()
                        .filter(|&&e| ev_kind(e) != END)
                        .map(|&e| ev_tri(e) as u32),
                );
                nodes[w.node as usize] =
                    Node::new(&stored_box(&w.cell), NodeKind::Leaf, first, w.n as u32, 0);
            }
            Some(s) => {
                let first = nodes.len() as u32;
                nodes.push(Node::default());
                nodes.push(Node::default());
                nodes[w.node as usize] = Node::new(
                    &stored_box(&w.cell),
                    NodeKind::Internal,
                    first,
                    2,
                    s.axis as u32,
                );
                let (left, right) = split_node(tris, w, &s, first, &mut scratch);
                stack.push(right);
                stack.push(left);
            }
        }
    }
    (FlatTree { nodes, prims }, max_depth)
}

/// The box a node stores for its cell: the minimum `BOX_MIN_ULPS` ulps lower (module
/// notes).
fn stored_box(cell: &Aabb) -> Aabb {
    let down = |mut x: f32| {
        for _ in 0..BOX_MIN_ULPS {
            x = x.next_down();
        }
        x
    };
    let m = cell.min;
    Aabb::new(Vec3::new(down(m.x), down(m.y), down(m.z)), cell.max)
}

/// Sweeps the three sorted event lists and returns the cheapest plane, if it beats a
/// leaf.
fn find_split(w: &Work, prm: &KdTreeParams) -> Option<Split> {
    let cell = &w.cell;
    let sa = cell.area();
    if !(sa > 0.0 && sa.is_finite()) {
        return None;
    }
    let inv_sa = 1.0 / sa;
    let ext = cell.extent();
    let sah = |pl: f32, pr: f32, nl: usize, nr: usize| {
        let c = prm.traversal_cost + prm.intersect_cost * (pl * nl as f32 + pr * nr as f32);
        if nl == 0 || nr == 0 {
            c * prm.empty_bonus
        } else {
            c
        }
    };
    let mut best_cost = prm.intersect_cost * w.n as f32;
    let mut best: Option<Split> = None;

    for k in 0..3 {
        let (lo, hi) = (cell.min[k], cell.max[k]);
        if !(lo < hi) {
            continue;
        }
        let (e1, e2) = (ext[(k + 1) % 3], ext[(k + 2) % 3]);
        let face = 2.0 * e1 * e2;
        let girth = 2.0 * (e1 + e2);
        // Evaluates the plane at `p` with `nl` references left, `nr` right and `np` in
        // the plane (which go to the cheaper side).
        let mut eval = |p: f32, nl: usize, nr: usize, np: usize| {
            let pl = (face + girth * (p - lo)) * inv_sa;
            let pr = (face + girth * (hi - p)) * inv_sa;
            let cl = sah(pl, pr, nl + np, nr);
            let cr = sah(pl, pr, nl, nr + np);
            let (c, planar_left) = if cl <= cr { (cl, true) } else { (cr, false) };
            if c < best_cost {
                best_cost = c;
                best = Some(Split {
                    axis: k,
                    pos: p,
                    planar_left,
                });
            }
        };

        let list = &w.ev[k];
        let (mut nl, mut nr) = (0usize, w.n);
        let mut i = 0;
        while i < list.len() {
            let key = list[i] >> 32;
            let pos = from_ord(key as u32);
            let (mut pe, mut pp, mut ps) = (0usize, 0usize, 0usize);
            while i < list.len() && list[i] >> 32 == key {
                match ev_kind(list[i]) {
                    END => pe += 1,
                    PLANAR => pp += 1,
                    _ => ps += 1,
                }
                i += 1;
            }
            nr -= pe + pp;
            if pos > lo && pos < hi {
                eval(pos, nl, nr, pp);
            }
            nl += ps + pp;
        }
    }
    best
}

const BOTH: u8 = 0;
const LEFT: u8 = 1;
const RIGHT: u8 = 2;

/// Buffers reused by every split.
#[derive(Default)]
struct Scratch {
    /// Side of each triangle in the node being split (indexed by triangle id).
    side: Vec<u8>,
    straddlers: Vec<u32>,
    new_l: Events,
    new_r: Events,
}

/// Distributes the node's events to the two children (node indices `first`,
/// `first + 1`), clipping the straddling triangles to each child cell. The left child
/// reuses the node's buffers (a stable in-place compaction), the right one gets buffers
/// of the exact size; the straddlers' new events are sorted and merged in from the back.
fn split_node(tris: &Triangles, w: Work, s: &Split, first: u32, sc: &mut Scratch) -> (Work, Work) {
    let (k, p) = (s.axis, s.pos);
    let mut lcell = w.cell;
    lcell.max[k] = p;
    let mut rcell = w.cell;
    rcell.min[k] = p;
    let side = &mut sc.side;

    // Classify by the split axis' events: a box ending on the plane is left only, one
    // starting on it right only, planar ones on it go where the SAH put them. One pass:
    // a box's start comes before its end in the sorted list.
    let list = &w.ev[k];
    for &e in list {
        let pos = ev_pos(e);
        let t = ev_tri(e);
        match ev_kind(e) {
            END => {
                if pos <= p {
                    side[t] = LEFT;
                }
            }
            START => side[t] = if pos >= p { RIGHT } else { BOTH },
            _ => {
                side[t] = if pos < p || (pos == p && s.planar_left) {
                    LEFT
                } else {
                    RIGHT
                }
            }
        }
    }
    let (mut nl, mut nr) = (0usize, 0usize);
    sc.straddlers.clear();
    for &e in list {
        if ev_kind(e) == END {
            continue;
        }
        match side[ev_tri(e)] {
            LEFT => nl += 1,
            RIGHT => nr += 1,
            _ => sc.straddlers.push(ev_tri(e) as u32),
        }
    }

    let nr_only = nr;
    for a in 0..3 {
        sc.new_l[a].clear();
        sc.new_r[a].clear();
    }
    for &t in &sc.straddlers {
        if let Some(b) = clipped_bounds(tris, t as usize, &lcell) {
            push_events(&b, t, &mut sc.new_l);
            nl += 1;
        }
        if let Some(b) = clipped_bounds(tris, t as usize, &rcell) {
            push_events(&b, t, &mut sc.new_r);
            nr += 1;
        }
    }

    let mut lev = w.ev;
    let mut rev: Events = Default::default();
    for a in 0..3 {
        let v = &mut lev[a];
        let r = &mut rev[a];
        // At most two events per reference.
        r.reserve_exact(2 * nr_only + sc.new_r[a].len());
        let mut wl = 0;
        for i in 0..v.len() {
            let e = v[i];
            match side[ev_tri(e)] {
                LEFT => {
                    v[wl] = e;
                    wl += 1;
                }
                RIGHT => r.push(e),
                _ => {}
            }
        }
        v.truncate(wl);
        sc.new_l[a].sort_unstable();
        sc.new_r[a].sort_unstable();
        merge_into(v, &sc.new_l[a]);
        merge_into(r, &sc.new_r[a]);
    }
    let depth = w.depth + 1;
    (
        Work {
            node: first,
            cell: lcell,
            depth,
            n: nl,
            ev: lev,
        },
        Work {
            node: first + 1,
            cell: rcell,
            depth,
            n: nr,
            ev: rev,
        },
    )
}

/// Conservative box of the part of triangle `t` inside `cell`: the triangle clipped to
/// the cell grown by the pad, its bounds rounded outwards and padded, then cut to the
/// triangle's own box and the cell. `None` when the triangle's box does not meet the
/// cell or the triangle stays farther than the pad from it.
fn clipped_bounds(tris: &Triangles, t: usize, cell: &Aabb) -> Option<Aabb> {
    let tb = tris.bounds_of(t);
    let mag = tb.min.abs().max(tb.max.abs()).max_element() as f64;
    let pad = PAD_ULPS * f32::EPSILON as f64 * mag;
    let lo = cell.min.as_dvec3() - DVec3::splat(pad);
    let hi = cell.max.as_dvec3() + DVec3::splat(pad);
    let [a, b, c] = tris.verts(t);
    let (pmin, pmax) = clip_triangle_bounds([a.as_dvec3(), b.as_dvec3(), c.as_dvec3()], lo, hi)?;
    let down = |x: f64| {
        let f = x as f32;
        if f as f64 > x {
            f.next_down()
        } else {
            f
        }
    };
    let up = |x: f64| {
        let f = x as f32;
        if (f as f64) < x {
            f.next_up()
        } else {
            f
        }
    };
    let bmin = Vec3::new(down(pmin.x - pad), down(pmin.y - pad), down(pmin.z - pad));
    let bmax = Vec3::new(up(pmax.x + pad), up(pmax.y + pad), up(pmax.z + pad));
    let r = Aabb::new(bmin, bmax).intersection(&tb).intersection(cell);
    if r.is_empty() {
        None
    } else {
        Some(r)
    }
}

/// Bounds of triangle `v` clipped to the box `[lo, hi]` (Sutherland–Hodgman; a
/// triangle clipped by six planes has at most nine vertices).
fn clip_triangle_bounds(v: [DVec3; 3], lo: DVec3, hi: DVec3) -> Option<(DVec3, DVec3)> {
    let mut a = [DVec3::ZERO; 12];
    let mut b = [DVec3::ZERO; 12];
    a[..3].copy_from_slice(&v);
    let mut na = 3;
    for axis in 0..3 {
        for upper in [false, true] {
            let c = if upper { hi[axis] } else { lo[axis] };
            // Signed distance to the plane, >= 0 inside.
            let inside = |q: DVec3| if upper { c - q[axis] } else { q[axis] - c };
            let n_in = a[..na].iter().filter(|&&q| inside(q) >= 0.0).count();
            if n_in == na {
                continue;
            }
            if n_in == 0 {
                return None;
            }
            let mut nb = 0;
            for i in 0..na {
                let p = a[i];
                let q = a[(i + 1) % na];
                let (dp, dq) = (inside(p), inside(q));
                if dp >= 0.0 {
                    b[nb] = p;
                    nb += 1;
                }
                if (dp >= 0.0) != (dq >= 0.0) {
                    let mut x = p + (q - p) * (dp / (dp - dq));
                    x[axis] = c;
                    b[nb] = x;
                    nb += 1;
                }
            }
            std::mem::swap(&mut a, &mut b);
            na = nb;
        }
    }
    let mut mn = a[0];
    let mut mx = a[0];
    for q in &a[1..na] {
        mn = mn.min(*q);
        mx = mx.max(*q);
    }
    Some((mn, mx))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brute::intersect_all;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn uv_sphere(center: Vec3, r: f32, stacks: u32, slices: u32) -> Triangles {
        let mut pos = Vec::new();
        for i in 0..=stacks {
            let th = std::f32::consts::PI * i as f32 / stacks as f32;
            for j in 0..slices {
                let ph = 2.0 * std::f32::consts::PI * j as f32 / slices as f32;
                let p = center + r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
                pos.push(p.to_array());
            }
        }
        let mut idx = Vec::new();
        for i in 0..stacks {
            for j in 0..slices {
                let a = i * slices + j;
                let b = i * slices + (j + 1) % slices;
                let c = a + slices;
                let d = b + slices;
                if i > 0 {
                    idx.push([a, b, c]);
                }
                if i + 1 < stacks {
                    idx.push([b, d, c]);
                }
            }
        }
        Triangles::from_indexed(&pos, &idx)
    }

    fn soup(rng: &mut ChaCha8Rng, n: usize, extent: f32, size: f32) -> Triangles {
        let mut v = Vec::with_capacity(3 * n);
        for _ in 0..n {
            let c = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * extent;
            for _ in 0..3 {
                let d = Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ) * size;
                let p = c + d;
                v.push([p.x, p.y, p.z, 0.0]);
            }
        }
        Triangles { v }
    }

    /// Unit quads on the integer grid of the plane `axis = c`, two triangles each.
    fn grid(v: &mut Vec<[f32; 4]>, axis: usize, c: f32, n: i32, flip: bool) {
        for i in 0..n {
            for j in 0..n {
                let q = |a: i32, b: i32| {
                    let mut p = [0.0f32; 4];
                    p[axis] = c;
                    p[(axis + 1) % 3] = a as f32;
                    p[(axis + 2) % 3] = b as f32;
                    p
                };
                let (p00, p10, p01, p11) = (q(i, j), q(i + 1, j), q(i, j + 1), q(i + 1, j + 1));
                if flip ^ ((i + j) % 2 == 0) {
                    v.extend_from_slice(&[p00, p10, p11, p00, p11, p01]);
                } else {
                    v.extend_from_slice(&[p00, p10, p01, p10, p11, p01]);
                }
            }
        }
    }

    fn build_checked(tris: &Triangles) -> KdTree {
        let kd = KdTree::build(tris);
        let r = kd
            .tree()
            .validate(tris.len(), |i| tris.bounds_of(i), PROMISES);
        assert!(r.is_ok(), "validate: {r:?}");
        assert!(kd.max_depth() <= MAX_DEPTH_LIMIT);
        assert_eq!(
            kd.stats().leaves + (kd.stats().nodes - kd.stats().leaves),
            kd.tree().nodes.len()
        );
        kd
    }

    fn bits(h: &Hit) -> (u32, u32, u32, u32) {
        (h.prim, h.t.to_bits(), h.u.to_bits(), h.v.to_bits())
    }

    /// Compares against brute force; returns the number of rays that hit something.
    fn check(tris: &Triangles, kd: &KdTree, rays: &[Ray]) -> usize {
        let mut hits = 0;
        for (i, r) in rays.iter().enumerate() {
            let a = kd.intersect(tris, r);
            let b = intersect_all(tris, r);
            assert_eq!(bits(&a), bits(&b), "ray {i} {r:?}: kd {a:?} brute {b:?}");
            hits += b.is_hit() as usize;
        }
        hits
    }

    /// Rays from outside towards the box and from inside in random directions, with
    /// some direction components set to +0 or -0 and lengths from 0.01 to 100.
    /// Rays whose origin lies exactly on a split plane of the tree (or one ulp either
    /// side), most with a zero direction component on that axis so they stay in it.
    fn split_plane_rays(rng: &mut ChaCha8Rng, kd: &KdTree, count: usize) -> Vec<Ray> {
        let nodes = &kd.tree().nodes;
        let splits: Vec<(usize, f32)> = nodes
            .iter()
            .filter(|n| n.kind() == NodeKind::Internal)
            .map(|n| {
                (
                    n.tag() as usize,
                    nodes[n.first as usize].max[n.tag() as usize],
                )
            })
            .collect();
        let b = nodes[0].bounds();
        (0..count)
            .map(|i| {
                let (k, p) = splits[rng.gen_range(0..splits.len())];
                let mut o = b.min + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * b.extent();
                o[k] = match i % 8 {
                    6 => p.next_down(),
                    7 => p.next_up(),
                    5 => p.next_down().next_down(),
                    _ => p,
                };
                let mut d = Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                if i % 4 != 3 {
                    d[k] = if i % 2 == 0 { 0.0 } else { -0.0 };
                }
                if i % 5 == 0 {
                    // Aim at a vertex lying in the plane, if the random origin allows.
                    d[(k + 1) % 3] = 0.0;
                }
                Ray::new(o, d)
            })
            .collect()
    }

    fn random_rays(rng: &mut ChaCha8Rng, b: &Aabb, count: usize) -> Vec<Ray> {
        let c = b.center();
        let r = b.extent().length().max(1e-3);
        let in_box = |rng: &mut ChaCha8Rng| {
            b.min - 0.05 * b.extent()
                + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.1 * b.extent()
        };
        (0..count)
            .map(|i| {
                let (o, mut d) = if i % 2 == 0 {
                    let u = Vec3::new(
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                    );
                    let o = c + u.normalize_or(Vec3::X) * 1.5 * r;
                    (o, in_box(rng) - o)
                } else {
                    let o = in_box(rng);
                    (
                        o,
                        Vec3::new(
                            rng.gen_range(-1.0..1.0),
                            rng.gen_range(-1.0..1.0),
                            rng.gen_range(-1.0..1.0),
                        ),
                    )
                };
                if i % 5 == 0 {
                    d[rng.gen_range(0..3)] = if rng.gen() { 0.0 } else { -0.0 };
                }
                if i % 17 == 0 {
                    let k = rng.gen_range(0..3);
                    d[k] = 0.0;
                    d[(k + 1) % 3] = -0.0;
                }
                d *= 10f32.powf(rng.gen_range(-2.0..2.0));
                Ray::new(o, d)
            })
            .collect()
    }

    #[test]
    fn sphere_and_soup_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sphere = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 32, 48);
        let kd = build_checked(&sphere);
        let rays = random_rays(&mut rng, &sphere.bounds(), 4000);
        let hits = check(&sphere, &kd, &rays);
        assert!(hits > 1000, "only {hits} hits");
        check_coverage(&sphere, &kd);
        check(&sphere, &kd, &split_plane_rays(&mut rng, &kd, 2000));

        let s = soup(&mut rng, 3000, 10.0, 0.6);
        let kd = build_checked(&s);
        let rays = random_rays(&mut rng, &s.bounds(), 4000);
        let hits = check(&s, &kd, &rays);
        assert!(hits > 1000, "only {hits} hits");
        check_coverage(&s, &kd);
    }

    /// Every triangle part strictly inside a leaf cell (by an f64 clip of the cell shrunk
    /// by a hair) must be referenced by that leaf: checks the event bookkeeping.
    fn check_coverage(tris: &Triangles, kd: &KdTree) {
        let t = kd.tree();
        let scale = tris.bounds().extent().max_element() as f64;
        for node in t.nodes.iter().filter(|n| n.kind() == NodeKind::Leaf) {
            let refs = &t.prims[node.first as usize..(node.first + node.count()) as usize];
            let lo = node.bmin().as_dvec3() + DVec3::splat(1e-6 * scale);
            let hi = node.bmax().as_dvec3() - DVec3::splat(1e-6 * scale);
            if lo.cmpgt(hi).any() {
                continue;
            }
            for i in 0..tris.len() {
                let tb = tris.bounds_of(i);
                if tb.min.as_dvec3().cmpgt(hi).any() || tb.max.as_dvec3().cmplt(lo).any() {
                    continue;
                }
                let [a, b, c] = tris.verts(i);
                if clip_triangle_bounds([a.as_dvec3(), b.as_dvec3(), c.as_dvec3()], lo, hi)
                    .is_some()
                {
                    assert!(
                        refs.contains(&(i as u32)),
                        "triangle {i} inside leaf {node:?} not referenced"
                    );
                }
            }
        }
    }

    #[test]
    fn grid_lines_and_split_planes_match_brute_force() {
        // Axis-aligned grids: two floors with opposite diagonals and walls on integer
        // planes, so split planes coincide with triangle edges and faces.
        let tris = grid_mesh();
        let kd = build_checked(&tris);
        let mut rays = Vec::new();
        for i in -1..=13 {
            for j in -1..=13 {
                for (di, dj) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)] {
                    let (x, y) = (i as f32 + di, j as f32 + dj);
                    for z in [5.0f32, 1.5, 3.0, 0.0] {
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(0.0, 0.0, -1.0)));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(-0.0, 0.0, -1.0)));
                        rays.push(Ray::new(
                            Vec3::new(x, y, z - 6.0),
                            Vec3::new(0.0, -0.0, 1.0),
                        ));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(1.0, 1.0, -1.0)));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(-1.0, 0.0, -2.0)));
                        rays.push(Ray::new(Vec3::new(x, z, y), Vec3::new(0.0, 1.0, 0.0)));
                        rays.push(Ray::new(Vec3::new(x, z, y), Vec3::new(0.0, -1.0, -0.0)));
                        rays.push(Ray::new(Vec3::new(z, x, y), Vec3::new(1.0, 0.0, 0.0)));
                        rays.push(Ray::new(Vec3::new(z, x, y), Vec3::new(1.0, 0.5, 0.25)));
                    }
                }
            }
        }
        let hits = check(&tris, &kd, &rays);
        assert!(hits > rays.len() / 4, "only {hits} of {} hit", rays.len());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        check(&tris, &kd, &random_rays(&mut rng, &tris.bounds(), 3000));
        check_coverage(&tris, &kd);
        check(&tris, &kd, &split_plane_rays(&mut rng, &kd, 3000));
    }

    #[test]
    fn degenerate_inputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);

        // Empty scene.
        let empty = Triangles::default();
        let kd = build_checked(&empty);
        assert!(kd.tree().nodes.len() <= 1);
        assert_eq!(
            kd.intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::X)),
            Hit::NONE
        );

        // Single triangle.
        let one = Triangles {
            v: vec![
                [0.0, 0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
            ],
        };
        let kd = build_checked(&one);
        let h = kd.intersect(&one, &Ray::new(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z));
        assert_eq!(h.prim, 0);
        check(&one, &kd, &random_rays(&mut rng, &one.bounds(), 500));

        // 1000 copies of one triangle: the lowest id wins.
        let mut v = Vec::new();
        for _ in 0..1000 {
            v.extend_from_slice(&[
                [0.0, 0.0, 0.0, 0.0],
                [1.0, 0.2, 0.1, 0.0],
                [0.3, 1.0, -0.2, 0.0],
            ]);
        }
        let copies = Triangles { v };
        let kd = build_checked(&copies);
        let h = kd.intersect(&copies, &Ray::new(Vec3::new(0.4, 0.4, 2.0), Vec3::NEG_Z));
        assert_eq!(h.prim, 0);
        check(&copies, &kd, &random_rays(&mut rng, &copies.bounds(), 500));

        // All triangles at one point (zero area), plus a few real ones.
        let mut v = vec![[1.0, 2.0, 3.0, 0.0]; 3 * 500];
        v.extend_from_slice(soup(&mut rng, 50, 4.0, 0.5).v.as_slice());
        let point = Triangles { v };
        let kd = build_checked(&point);
        check(&point, &kd, &random_rays(&mut rng, &point.bounds(), 1000));
        let only_point = Triangles {
            v: vec![[1.0, 2.0, 3.0, 0.0]; 3 * 500],
        };
        let kd = build_checked(&only_point);
        check(
            &only_point,
            &kd,
            &random_rays(&mut rng, &point.bounds(), 200),
        );

        // Far from the origin.
        let far = uv_sphere(Vec3::splat(1.0e6), 10.0, 24, 32);
        let kd = build_checked(&far);
        let hits = check(&far, &kd, &random_rays(&mut rng, &far.bounds(), 2000));
        assert!(hits > 300);

        // A NaN triangle among good ones: never hit, never a panic.
        let mut s = soup(&mut rng, 200, 3.0, 0.5);
        s.v[30] = [f32::NAN, 0.0, 0.0, 0.0];
        let kd = build_checked(&s);
        check(&s, &kd, &random_rays(&mut rng, &s.bounds(), 500));

        // Depth limits and leaf sizes from the parameters are respected.
        let p = KdTreeParams {
            max_depth: Some(3),
            leaf_size: 4,
            ..Default::default()
        };
        let kd = KdTree::build_with(&s, &p);
        assert!(kd.max_depth() <= 3);
        assert!(kd
            .tree()
            .validate(s.len(), |i| s.bounds_of(i), PROMISES)
            .is_ok());
        check(&s, &kd, &random_rays(&mut rng, &s.bounds(), 300));
    }

    #[test]
    fn events_keep_float_order() {
        let xs = [-1.0e30f32, -2.5, -1.0e-40, -0.0, 0.0, 1.0e-40, 1.0, 3.5e20];
        for w in xs.windows(2) {
            assert!(ord_bits(w[0]) <= ord_bits(w[1]));
            assert_eq!(from_ord(ord_bits(w[1])), w[1]);
        }
        assert_eq!(ord_bits(-0.0), ord_bits(0.0));
        let e = event(-2.5, PLANAR, 12345);
        assert_eq!((ev_pos(e), ev_kind(e), ev_tri(e)), (-2.5, PLANAR, 12345));
    }

    #[test]
    fn mesh_100k_build_and_rays() {
        let sphere = uv_sphere(Vec3::ZERO, 1.0, 224, 224);
        let kd = build_checked(&sphere);
        let s = kd.stats();
        println!(
            "kdtree on {} triangles: {:.1} ms, {} nodes, {} leaves, depth {} (limit {}), {:.2} refs/tri, {:.2} prims/leaf, SAH {:.1}",
            sphere.len(),
            s.build_ms,
            s.nodes,
            s.leaves,
            kd.max_depth(),
            KdTreeParams::default().depth_limit(sphere.len()),
            s.references as f64 / sphere.len() as f64,
            s.mean_prims_per_leaf,
            s.sah_cost
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let hits = check(&sphere, &kd, &random_rays(&mut rng, &sphere.bounds(), 400));
        assert!(hits > 100);
    }

    /// `cargo test -p accel --release kdtree::tests::mesh_1m -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn mesh_1m_build_time() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for tris in [
            uv_sphere(Vec3::ZERO, 1.0, 708, 708),
            soup(&mut rng, 1_000_000, 100.0, 0.8),
        ] {
            let kd = build_checked(&tris);
            let s = kd.stats();
            println!(
                "kdtree on {} triangles: {:.0} ms, {} nodes, {} leaves, depth {}, {:.2} refs/tri",
                tris.len(),
                s.build_ms,
                s.nodes,
                s.leaves,
                kd.max_depth(),
                s.references as f64 / tris.len() as f64
            );
            check(&tris, &kd, &random_rays(&mut rng, &tris.bounds(), 200));
        }
    }

    fn grid_mesh() -> Triangles {
        let mut v = Vec::new();
        grid(&mut v, 2, 0.0, 12, false);
        grid(&mut v, 2, 3.0, 12, true);
        grid(&mut v, 0, 4.0, 12, false);
        grid(&mut v, 1, 7.0, 12, true);
        Triangles { v }
    }

    /// Rays that once disagreed with brute force (see `BOX_MIN_ULPS`, `T_MAX_SLACK`).
    #[test]
    fn regressions() {
        // In the plane one ulp below a ring of the sphere, with a zero y component: the
        // triangle test accepts a triangle whose box starts one ulp above the ray.
        let s = uv_sphere(Vec3::new(0.1, 0.2, -0.3), 1.0, 40, 60);
        let kd = build_checked(&s);
        let r = Ray::new(
            Vec3::new(0.7827371, -0.10901704, 0.15281379),
            Vec3::new(0.88166714, 0.0, -0.28438425),
        );
        assert_eq!(check(&s, &kd, &[r]), 1);
        // Through a vertex 10^6 from the origin: the triangle's `t` lies 5.4e-7 before
        // the slab distance of the cell face through that vertex.
        let s = uv_sphere(Vec3::splat(1.0e6), 10.0, 30, 40);
        let kd = build_checked(&s);
        let r = Ray::new(
            Vec3::new(1000005.75, 1000009.94, 999999.0),
            Vec3::new(-0.86553526, 0.0, 0.0),
        );
        assert_eq!(check(&s, &kd, &[r]), 1);
        // The slab test of the triangle's own box, with t_max = its Möller–Trumbore t,
        // rejects it: 2*gamma(3) does not cover that t's error, `T_MAX_SLACK` does.
        let h = intersect_all(&s, &r);
        let tb = s.bounds_of(h.prim as usize);
        assert_eq!(crate::intersect::ray_aabb(&r, &tb, h.t), None);
        assert!(crate::intersect::ray_aabb(&r, &tb, h.t * T_MAX_SLACK).is_some());
    }

    /// Millions of rays against brute force (about 3 minutes in the test profile):
    /// `cargo test -p accel kdtree::tests::soak -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn soak() {
        for seed in 0..12u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let meshes = vec![
                uv_sphere(Vec3::new(0.1, 0.2, -0.3), 1.0 + seed as f32, 40, 60),
                uv_sphere(Vec3::splat(1.0e6), 10.0, 30, 40),
                grid_mesh(),
                soup(&mut rng, 3000, 10.0, 0.6),
                soup(&mut rng, 2000, 1.0e5, 40.0),
            ];
            for tris in meshes {
                let kd = build_checked(&tris);
                let mut rays = random_rays(&mut rng, &tris.bounds(), 30000);
                rays.extend(split_plane_rays(&mut rng, &kd, 30000));
                check(&tris, &kd, &rays);
                println!(
                    "seed {seed}: {} triangles, {} rays agree",
                    tris.len(),
                    rays.len()
                );
            }
        }
    }
}
