//! Small nodes on bit sets, after Zhou et al. (2008, "Real-time kd-tree construction on
//! graphics hardware", its small-node stage).
//!
//! Below [`KdTreeParams::small_nodes`](super::KdTreeParams::small_nodes) references (at
//! most [`MAX_SMALL`]), a node's subtree is built without event lists: the references'
//! clipped boxes of that node, the *small root*, are kept for the whole subtree (not
//! clipped again to the cells below it), so every candidate plane below is one of their
//! bounds, and the references left of, right of and lying in each such plane are bit
//! masks over the small root's references, computed once ([`SmallRoot::set_up`]). A node
//! below is the mask of its references; its SAH counts are popcounts of that mask with a
//! plane's masks, and its split two ANDs. No events are distributed, merged or sorted
//! and no triangle is clipped.
//!
//! The counts are those of the event sweep for boxes cut to the node's cell (a box's
//! bound outside the cell is never a candidate, and `lo < p` is `max(lo, cell) < p` for a
//! plane inside the cell), with the same cost ([`AxisCost`]) and the same duplication
//! budget, so the bounds of the module notes hold. The boxes are conservative for the
//! triangle's part inside the small root's cell, so every child that can hold a point of
//! the triangle gets its reference (exactness), but a reference may also go to a child
//! its triangle misses, and planes are the small root's bounds, not the tighter ones a
//! re-clipped box would give: a slightly different tree, for a faster build (NOTES.md
//! v30 has the figures).

use super::events::{ev_kind, ev_pos, ev_tri, END, START};
use super::node_record::{leaf_node, split_node_record};
use super::sah::{split_bar, AxisCost};
use super::work::{child_budgets, Side, Work};
use super::KdTreeParams;
use crate::geom::Aabb;
use crate::layout::Node;

/// The most references a small root may have (the bits of a `u64`).
pub const MAX_SMALL: usize = 64;
/// The most position groups per axis (each reference's two bounds).
const GROUPS: usize = 2 * MAX_SMALL;

/// A small root's references and, per axis, its candidate planes: the distinct
/// positions of the references' bounds (*groups*, in increasing order), each with
/// the masks of the references that start below it, end above it, lie flat in it, and
/// have their lower or upper bound at it, and which groups hold each reference's bounds.
pub(super) struct SmallRoot {
    n: usize,
    ids: [u32; MAX_SMALL],
    groups: [usize; 3],
    pos: [[f32; GROUPS]; 3],
    /// The references whose lower bound is below the plane.
    below: [[u64; GROUPS]; 3],
    /// The references whose upper bound is above the plane.
    above: [[u64; GROUPS]; 3],
    /// The references whose lower bound is the plane.
    lows: [[u64; GROUPS]; 3],
    /// The references whose upper bound is the plane.
    highs: [[u64; GROUPS]; 3],
    /// Per axis and reference, the groups of its two bounds (one bit each, or one bit
    /// for a flat box): a node's candidates are the union over its references.
    bound_groups: [[u128; MAX_SMALL]; 3],
}

impl Default for SmallRoot {
    fn default() -> Self {
        SmallRoot {
            n: 0,
            ids: [0; MAX_SMALL],
            groups: [0; 3],
            pos: [[0.0; GROUPS]; 3],
            below: [[0; GROUPS]; 3],
            above: [[0; GROUPS]; 3],
            lows: [[0; GROUPS]; 3],
            highs: [[0; GROUPS]; 3],
            bound_groups: [[0; MAX_SMALL]; 3],
        }
    }
}

/// The mask of the first `n` references.
fn all(n: usize) -> u64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

/// A mask whose set bits [`bits`] walks (`u64` and `u128` masks).
trait Mask: Copy + PartialEq + std::ops::BitAnd<Output = Self> + std::ops::Sub<Output = Self> {
    const ZERO: Self;
    const ONE: Self;
    fn lowest(self) -> usize;
}
macro_rules! mask {
    ($t:ty) => {
        impl Mask for $t {
            const ZERO: Self = 0;
            const ONE: Self = 1;
            #[inline(always)]
            fn lowest(self) -> usize {
                self.trailing_zeros() as usize
            }
        }
    };
}
mask!(u64);
mask!(u128);

/// The bits of `m`, lowest first.
fn bits<M: Mask>(mut m: M) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != M::ZERO).then(|| {
            let i = m.lowest();
            m = m & (m - M::ONE);
            i
        })
    })
}

/// The bits `lo..hi` of a `u128` (`lo <= hi <= 128`).
fn range128(lo: usize, hi: usize) -> u128 {
    let below = |n: usize| {
        if n >= 128 {
            u128::MAX
        } else {
            (1u128 << n) - 1
        }
    };
    below(hi) & !below(lo)
}

impl SmallRoot {
    /// Takes the references of `w` (at most [`MAX_SMALL`]) and their boxes from its
    /// events, in the order of its first list; `slot` is scratch indexed by triangle id.
    pub(super) fn set_up(&mut self, w: &Work, slot: &mut [u8]) {
        assert!(w.n <= MAX_SMALL, "small root of {} references", w.n);
        let mut n = 0;
        for &e in w.ev[0].iter().filter(|&&e| ev_kind(e) != END) {
            self.ids[n] = ev_tri(e) as u32;
            slot[ev_tri(e)] = n as u8;
            n += 1;
        }
        debug_assert_eq!(n, w.n);
        self.n = n;
        for k in 0..3 {
            self.axis(k, &w.ev[k], slot);
        }
    }

    /// Axis `k`'s groups and masks: one walk over its sorted events, a group of equal
    /// positions at a time.
    fn axis(&mut self, k: usize, list: &[u64], slot: &[u8]) {
        let everyone = all(self.n);
        self.bound_groups[k][..self.n].fill(0);
        let (mut started, mut ended) = (0u64, 0u64);
        let (mut i, mut g) = (0, 0);
        while i < list.len() {
            let key = list[i] >> 32;
            let (mut lows, mut highs) = (0u64, 0u64);
            while i < list.len() && list[i] >> 32 == key {
                let e = list[i];
                let j = slot[ev_tri(e)];
                let kind = ev_kind(e);
                if kind != END {
                    lows |= 1 << j;
                }
                if kind != START {
                    highs |= 1 << j;
                }
                i += 1;
            }
            ended |= highs;
            for j in bits(lows | highs) {
                self.bound_groups[k][j] |= 1 << g;
            }
            self.pos[k][g] = ev_pos(list[i - 1]);
            self.below[k][g] = started;
            self.above[k][g] = everyone & !ended;
            self.lows[k][g] = lows;
            self.highs[k][g] = highs;
            started |= lows;
            g += 1;
        }
        self.groups[k] = g;
    }

    /// The references flat at group `g` of axis `k` (both bounds on it).
    #[inline(always)]
    fn flat(&self, k: usize, g: usize) -> u64 {
        self.lows[k][g] & self.highs[k][g]
    }

    /// Every axis' whole range of groups: the small root's.
    fn all_groups(&self) -> [(u8, u8); 3] {
        self.groups.map(|g| (0, g as u8))
    }
}

/// A node below the small root: its references as a mask, and per axis the groups
/// that may lie inside its cell (`lo..hi`).
struct Item {
    node: u32,
    cell: Aabb,
    depth: u32,
    set: u64,
    n: usize,
    budget: usize,
    groups: [(u8, u8); 3],
}

/// A small node's chosen plane: axis, group and where flat references go.
#[derive(Clone, Copy)]
struct Plane {
    axis: usize,
    g: usize,
    planar: Side,
}

/// The first cheapest plane of `it` that costs less than `leaf`, as
/// [`super::sah::find_split`] picks one: among the positions of its references' bounds,
/// by axis, then by the first reference (in mask order, lower bound before upper) with
/// a bound there.
#[inline(always)]
fn find_plane(r: &SmallRoot, it: &Item, prm: &KdTreeParams, leaf: f32) -> Option<Plane> {
    let mut best_cost = leaf;
    let mut best: Option<(Plane, u32)> = None;
    let count = |m: u64| (it.set & m).count_ones() as usize;
    // per axis, the groups with a bound of the node's references (a deep node has few
    // references among its small root's many groups)
    let mut with_bounds = [0u128; 3];
    for j in bits(it.set) {
        for (m, g) in with_bounds.iter_mut().zip(&r.bound_groups) {
            *m |= g[j];
        }
    }
    let costs = AxisCost::axes(&it.cell, prm, it.n, it.budget);
    for (k, (with_bounds, cost)) in with_bounds.into_iter().zip(costs).enumerate() {
        let Some(cost) = cost else {
            continue;
        };
        // those groups inside the cell, in order
        let (lo, hi) = it.groups[k];
        for g in bits(with_bounds & range128(lo as usize, hi as usize)) {
            let (lm, hm) = (it.set & r.lows[k][g], it.set & r.highs[k][g]);
            // the node's references flat here (`SmallRoot::flat`)
            let np = (lm & hm).count_ones() as usize;
            let (nl, nr) = (count(r.below[k][g]), count(r.above[k][g]));
            let Some((c, planar)) = cost.eval(r.pos[k][g], nl, nr, np) else {
                continue;
            };
            if c > best_cost || c.is_nan() {
                continue;
            }
            // the order in which one walk over the references' bounds meets the plane
            let first = (2 * lm.trailing_zeros()).min(2 * hm.trailing_zeros() + 1);
            let earlier = c < best_cost
                || best.is_some_and(|(b, f)| c == best_cost && b.axis == k && first < f);
            if earlier {
                best_cost = c;
                best = Some((Plane { axis: k, g, planar }, first));
            }
        }
    }
    best.map(|(p, _)| p)
}

/// The subtree of the small root `w` (set up in `r`), appended to `nodes` and `prims`
/// in the order the event builder writes them (a split appends its two children, the
/// left one is built first); returns its deepest leaf's depth.
#[inline(always)]
fn build(r: &SmallRoot, job: Job) -> u32 {
    let Job {
        w,
        prm,
        depth_limit,
        nodes,
        prims,
    } = job;
    let mut max_depth = 0;
    let mut stack = Vec::with_capacity(2 * depth_limit as usize + 2);
    stack.push(Item {
        node: w.node,
        cell: w.cell,
        depth: w.depth,
        set: all(r.n),
        n: r.n,
        budget: w.budget,
        groups: r.all_groups(),
    });
    while let Some(it) = stack.pop() {
        let plane = split_bar(&it.cell, it.n, it.depth, depth_limit, prm)
            .and_then(|leaf| find_plane(r, &it, prm, leaf));
        let Some(s) = plane else {
            max_depth = max_depth.max(it.depth);
            let first = prims.len() as u32;
            prims.extend(bits(it.set).map(|j| r.ids[j]));
            nodes[it.node as usize] = leaf_node(&it.cell, first, it.n as u32);
            continue;
        };
        let (k, g) = (s.axis, s.g);
        let flat = r.flat(k, g);
        let to = |side: Side| if s.planar == side { flat } else { 0 };
        let left = it.set & (r.below[k][g] | to(Side::Left));
        let right = it.set & (r.above[k][g] | to(Side::Right));
        let (nl, nr) = (left.count_ones() as usize, right.count_ones() as usize);
        let (bl, br) = child_budgets(it.budget, it.n, nl, nr);
        let first = nodes.len() as u32;
        nodes.push(Node::default());
        nodes.push(Node::default());
        nodes[it.node as usize] = split_node_record(&it.cell, first, k);
        let p = r.pos[k][g];
        let (mut lcell, mut rcell) = (it.cell, it.cell);
        lcell.max[k] = p;
        rcell.min[k] = p;
        // the groups inside each child: those below the plane's, those above it
        let (mut lg, mut rg) = (it.groups, it.groups);
        lg[k].1 = g as u8;
        rg[k].0 = g as u8 + 1;
        let child = |node, cell, set, n, budget, groups| Item {
            node,
            cell,
            depth: it.depth + 1,
            set,
            n,
            budget,
            groups,
        };
        stack.push(child(first + 1, rcell, right, nr, br, rg));
        stack.push(child(first, lcell, left, nl, bl, lg));
    }
    max_depth
}

/// [`build`] compiled with the `popcnt` instruction (baseline x86-64 has none, and
/// `count_ones` is then a dozen instructions; the same counts either way).
///
/// # Safety
/// Call only where the CPU has `popcnt`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn build_popcnt(r: &SmallRoot, job: Job) -> u32 {
    build(r, job)
}

/// A small node's subtree to build: the node `w` (whose `node` is its slot in `nodes`),
/// the parameters and depth limit, and the arrays it is appended to.
pub(super) struct Job<'a> {
    pub(super) w: &'a Work,
    pub(super) prm: &'a KdTreeParams,
    pub(super) depth_limit: u32,
    pub(super) nodes: &'a mut Vec<Node>,
    pub(super) prims: &'a mut Vec<u32>,
}

/// Builds the subtree of `job`'s small node (set up in `r`); returns its deepest leaf's
/// depth.
pub(super) fn subtree(r: &SmallRoot, job: Job) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("popcnt") {
        // SAFETY: checked just above.
        return unsafe { build_popcnt(r, job) };
    }
    build(r, job)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kdtree::events::push_events;
    use glam::Vec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random boxes on a coarse grid (so bounds coincide and flat boxes occur), as a
    /// node's events.
    fn random_work(rng: &mut ChaCha8Rng, n: usize) -> (Work, Vec<Aabb>) {
        let mut ev: super::super::events::Events = Default::default();
        let mut boxes = Vec::new();
        for t in 0..n {
            let a = Vec3::new(
                rng.gen_range(0..8) as f32,
                rng.gen_range(0..8) as f32,
                rng.gen_range(0..8) as f32,
            );
            let d = Vec3::new(
                rng.gen_range(0..3) as f32,
                rng.gen_range(0..3) as f32,
                rng.gen_range(0..3) as f32,
            );
            let b = Aabb::new(a, a + d);
            push_events(&b, 3 * t as u32 + 1, &mut ev);
            boxes.push(b);
        }
        for l in &mut ev {
            l.sort_unstable();
        }
        let w = Work {
            node: 0,
            cell: Aabb::new(Vec3::ZERO, Vec3::splat(10.0)),
            depth: 0,
            n,
            budget: 3 * n,
            ev,
        };
        (w, boxes)
    }

    /// Every group is a distinct bound of the boxes, in increasing order, every bound
    /// is in one, and each group's masks are the references left of, right of, flat
    /// in and with a bound at its plane, counted directly from the boxes.
    #[test]
    fn masks_are_the_boxes_sides() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut slot = vec![0u8; 3 * MAX_SMALL + 2];
        let mut r = Box::<SmallRoot>::default();
        for n in [1, 2, 7, 33, 63, 64] {
            for _ in 0..20 {
                let (w, boxes) = random_work(&mut rng, n);
                r.set_up(&w, &mut slot);
                assert_eq!(r.n, n);
                let b = |i: usize| &boxes[(r.ids[i] as usize - 1) / 3];
                for k in 0..3 {
                    let groups = r.groups[k];
                    let pos = &r.pos[k][..groups];
                    assert!(pos.windows(2).all(|w| w[0] < w[1]), "{pos:?}");
                    for i in 0..n {
                        assert!(pos.contains(&b(i).min[k]) && pos.contains(&b(i).max[k]));
                    }
                    for (g, &p) in pos.iter().enumerate() {
                        let want = |f: &dyn Fn(&Aabb) -> bool| {
                            (0..n).filter(|&i| f(b(i))).fold(0u64, |m, i| m | 1 << i)
                        };
                        assert_eq!(r.below[k][g], want(&|b| b.min[k] < p));
                        assert_eq!(r.above[k][g], want(&|b| b.max[k] > p));
                        assert_eq!(r.flat(k, g), want(&|b| b.min[k] == p && b.max[k] == p));
                        assert_eq!(r.lows[k][g], want(&|b| b.min[k] == p));
                        assert_eq!(r.highs[k][g], want(&|b| b.max[k] == p));
                    }
                    // each reference's bound groups: those of its two bounds
                    for i in 0..n {
                        let at = |x: f32| 1u128 << pos.iter().position(|&p| p == x).unwrap();
                        assert_eq!(r.bound_groups[k][i], at(b(i).min[k]) | at(b(i).max[k]));
                    }
                }
            }
        }
    }

    /// On any node below a small root (a random subset of its references, a random
    /// cell), the plane is the one a walk over the references' bounds in mask order
    /// (lower bound, then upper) picks: the first cheapest, each position evaluated
    /// once.
    #[test]
    fn plane_is_the_first_cheapest_in_mask_order() {
        let prm = KdTreeParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut slot = vec![0u8; 3 * MAX_SMALL + 2];
        let mut r = Box::<SmallRoot>::default();
        let (mut found, mut ties) = (0, 0);
        for n in [2, 5, 20, 64] {
            for _ in 0..200 {
                let (w, boxes) = random_work(&mut rng, n);
                r.set_up(&w, &mut slot);
                let set = rng.gen::<u64>() & all(n) | 1;
                let mut corner = |r: std::ops::Range<i32>| {
                    Vec3::from_array(std::array::from_fn(|_| rng.gen_range(r.clone()) as f32))
                };
                let cell = Aabb::new(corner(0..4), corner(6..11));
                let it = Item {
                    node: 0,
                    cell,
                    depth: 0,
                    set,
                    n: set.count_ones() as usize,
                    budget: rng.gen_range(0..2 * n),
                    groups: r.all_groups(),
                };
                let Some(leaf) = split_bar(&cell, it.n, 0, u32::MAX, &prm) else {
                    continue;
                };
                // the walk: every reference's bounds in mask order, each position once
                let mut want: Option<(usize, f32, f32)> = None;
                let mut costs = Vec::new();
                for k in 0..3 {
                    let Some(cost) = AxisCost::new(&cell, k, &prm, it.n, it.budget) else {
                        continue;
                    };
                    let mut seen = Vec::new();
                    for j in bits(set) {
                        let b = &boxes[(r.ids[j] as usize - 1) / 3];
                        for p in [b.min[k], b.max[k]] {
                            if seen.contains(&p) {
                                continue;
                            }
                            seen.push(p);
                            let g = (0..r.groups[k]).find(|&g| r.pos[k][g] == p).unwrap();
                            let m = |x: u64| (x & set).count_ones() as usize;
                            let (nl, nr, np) =
                                (m(r.below[k][g]), m(r.above[k][g]), m(r.flat(k, g)));
                            if let Some((c, _)) = cost.eval(p, nl, nr, np) {
                                costs.push(c);
                                if c < want.map_or(leaf, |w| w.2) {
                                    want = Some((k, p, c));
                                }
                            }
                        }
                    }
                }
                let got = find_plane(&r, &it, &prm, leaf).map(|pl| (pl.axis, r.pos[pl.axis][pl.g]));
                assert_eq!(got, want.map(|w| (w.0, w.1)), "n {n} set {set:x}");
                if let Some(w) = want {
                    found += 1;
                    ties += (costs.iter().filter(|&&c| c == w.2).count() > 1) as usize;
                }
            }
        }
        assert!(found > 300 && ties > 8, "found {found}, ties {ties}");
    }

    /// At the small root (whose boxes are the events'), the bit sets find a plane of
    /// exactly the event sweep's cost, or none where it finds none.
    #[test]
    fn root_plane_costs_what_the_sweep_finds() {
        use crate::kdtree::chunked::Parallelism;
        use crate::kdtree::sah::find_split;
        let prm = KdTreeParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut slot = vec![0u8; 3 * MAX_SMALL + 2];
        let mut r = Box::<SmallRoot>::default();
        let (mut found, mut none) = (0, 0);
        for n in [2, 3, 10, 40, 64] {
            for _ in 0..50 {
                let (mut w, _) = random_work(&mut rng, n);
                w.budget = rng.gen_range(0..2 * n);
                r.set_up(&w, &mut slot);
                let it = Item {
                    node: 0,
                    cell: w.cell,
                    depth: 0,
                    set: all(n),
                    n,
                    budget: w.budget,
                    groups: r.all_groups(),
                };
                let leaf = split_bar(&w.cell, n, 0, u32::MAX, &prm).unwrap();
                let got = find_plane(&r, &it, &prm, leaf);
                let want = find_split(&w, &prm, Parallelism::Serial, leaf);
                match (got, want) {
                    (None, None) => none += 1,
                    (Some(g), Some(s)) => {
                        let cost = |k, p, nl, nr, np| {
                            AxisCost::new(&w.cell, k, &prm, n, w.budget)
                                .unwrap()
                                .eval(p, nl, nr, np)
                                .unwrap()
                                .0
                        };
                        let m = |x: u64| x.count_ones() as usize;
                        let (k, c) = (g.axis, g.g);
                        let gc = cost(
                            k,
                            r.pos[k][c],
                            m(r.below[k][c]),
                            m(r.above[k][c]),
                            m(r.flat(k, c)),
                        );
                        // the sweep's plane, counted with the masks of its group
                        let sc = (0..r.groups[s.axis])
                            .find(|&c| r.pos[s.axis][c] == s.pos)
                            .map(|c| {
                                let k = s.axis;
                                cost(
                                    k,
                                    s.pos,
                                    m(r.below[k][c]),
                                    m(r.above[k][c]),
                                    m(r.flat(k, c)),
                                )
                            })
                            .unwrap();
                        assert_eq!(gc.to_bits(), sc.to_bits(), "n {n}");
                        found += 1;
                    }
                    (g, s) => panic!("n {n}: bit sets {:?}, sweep {:?}", g.is_some(), s),
                }
            }
        }
        assert!(found > 100 && none > 0, "found {found}, none {none}");
    }
}
