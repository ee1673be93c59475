//! The surface area heuristic: one sweep per axis over a node's sorted events
//! evaluates the SAH at every event position and picks the cheapest plane, if it beats
//! a leaf and stays within the node's duplication budget.

use super::chunked::{group_bounds, Parallelism};
use super::events::{ev_kind, from_ord, END, PLANAR, START};
use super::work::{Side, Split, Work};
use super::KdTreeParams;
use crate::geom::Aabb;
use rayon::prelude::*;

/// The cost a plane must beat to split a node of cell `cell`, `n` references and depth
/// `depth` (a leaf's cost), or `None` where the node is a leaf whatever its planes:
/// `leaf_size` references or fewer, the depth limit, or a cell of zero or infinite area.
/// Both builders (the event sweep and the small nodes' bit sets) ask this.
pub(super) fn split_bar(
    cell: &Aabb,
    n: usize,
    depth: u32,
    depth_limit: u32,
    prm: &KdTreeParams,
) -> Option<f32> {
    let sa = cell.area();
    (n > prm.leaf_size && depth < depth_limit && sa > 0.0 && sa.is_finite())
        .then_some(prm.intersect_cost * n as f32)
}

/// Sweeps the three sorted event lists and returns the cheapest plane, if it costs less
/// than `leaf` ([`split_bar`]). In parallel, the three axes are swept at once, and with
/// `Chunks` each axis in chunks (the same result: each axis's first cheapest plane, the
/// earlier axis winning a tie, as one sweep gives).
pub(super) fn find_split(
    w: &Work,
    prm: &KdTreeParams,
    par: Parallelism,
    leaf: f32,
) -> Option<Split> {
    let chunk = match par {
        Parallelism::Chunks(len) => Some(len),
        _ => None,
    };
    let axis = |k| axis_split(w, prm, k, leaf, chunk);
    let per_axis: [Option<(f32, Split)>; 3] = if par != Parallelism::Serial {
        let (x, (y, z)) = rayon::join(|| axis(0), || rayon::join(|| axis(1), || axis(2)));
        [x, y, z]
    } else {
        [axis(0), axis(1), axis(2)]
    };
    first_cheapest(per_axis).map(|(_, s)| s)
}

/// The first of the cheapest candidates (`(cost, plane)`, `None` for none), in order:
/// what one sweep over the candidates keeps.
fn first_cheapest(c: impl IntoIterator<Item = Option<(f32, Split)>>) -> Option<(f32, Split)> {
    let mut best: Option<(f32, Split)> = None;
    for (c, s) in c.into_iter().flatten() {
        if best.is_none_or(|(b, _)| c < b) {
            best = Some((c, s));
        }
    }
    best
}

/// The SAH of one node's candidate planes on one axis (shared by the event sweep and
/// the small nodes' bit sets, `super::small`).
pub(super) struct AxisCost<'a> {
    prm: &'a KdTreeParams,
    /// The cell's bounds on the axis.
    lo: f32,
    hi: f32,
    /// Area of the two faces normal to the axis, and the rate at which the side faces'
    /// area grows along it.
    face: f32,
    girth: f32,
    inv_sa: f32,
    n: usize,
    budget: usize,
}

impl<'a> AxisCost<'a> {
    /// For a node of cell `cell`, `n` references and duplication budget `budget`; `None`
    /// when the cell is flat on axis `k` (no plane lies strictly inside it).
    pub(super) fn new(
        cell: &Aabb,
        k: usize,
        prm: &'a KdTreeParams,
        n: usize,
        budget: usize,
    ) -> Option<Self> {
        Self::with_inv_area(cell, k, prm, n, budget, 1.0 / cell.area())
    }

    /// [`Self::new`] for each axis, the cell's area divided once.
    #[inline(always)]
    pub(super) fn axes(
        cell: &Aabb,
        prm: &'a KdTreeParams,
        n: usize,
        budget: usize,
    ) -> [Option<Self>; 3] {
        let inv_sa = 1.0 / cell.area();
        std::array::from_fn(|k| Self::with_inv_area(cell, k, prm, n, budget, inv_sa))
    }

    #[inline(always)]
    fn with_inv_area(
        cell: &Aabb,
        k: usize,
        prm: &'a KdTreeParams,
        n: usize,
        budget: usize,
        inv_sa: f32,
    ) -> Option<Self> {
        let (lo, hi) = (cell.min[k], cell.max[k]);
        // not `lo >= hi`: a NaN bound must give no planes too
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(lo < hi) {
            return None;
        }
        let ext = cell.extent();
        let (e1, e2) = (ext[(k + 1) % 3], ext[(k + 2) % 3]);
        Some(AxisCost {
            prm,
            lo,
            hi,
            face: 2.0 * e1 * e2,
            girth: 2.0 * (e1 + e2),
            inv_sa,
            n,
            budget,
        })
    }

    /// The cost of the plane at `p` with `nl` references left of it, `nr` right and `np`
    /// lying in it (which go to the cheaper side, returned with the cost); `None` when
    /// `p` is not strictly inside the cell, or when the split would duplicate more
    /// references than the node's budget (the references on both sides, classified as
    /// `split_node` does).
    #[inline(always)]
    pub(super) fn eval(&self, p: f32, nl: usize, nr: usize, np: usize) -> Option<(f32, Side)> {
        if !(p > self.lo && p < self.hi) || (nl + nr + np).saturating_sub(self.n) > self.budget {
            return None;
        }
        let prm = self.prm;
        let pl = (self.face + self.girth * (p - self.lo)) * self.inv_sa;
        let pr = (self.face + self.girth * (self.hi - p)) * self.inv_sa;
        let sah = |nl: usize, nr: usize| {
            let c = prm.traversal_cost + prm.intersect_cost * (pl * nl as f32 + pr * nr as f32);
            if nl == 0 || nr == 0 {
                c * prm.empty_bonus
            } else {
                c
            }
        };
        if np == 0 {
            return Some((sah(nl, nr), Side::Left));
        }
        let (cl, cr) = (sah(nl + np, nr), sah(nl, nr + np));
        Some(if cl <= cr {
            (cl, Side::Left)
        } else {
            (cr, Side::Right)
        })
    }
}

/// The first cheapest plane on axis `k` below the cost `limit`, with its cost; with
/// `chunk`, the sweep is cut into parallel chunks of about that many events.
fn axis_split(
    w: &Work,
    prm: &KdTreeParams,
    k: usize,
    limit: f32,
    chunk: Option<usize>,
) -> Option<(f32, Split)> {
    let cost = AxisCost::new(&w.cell, k, prm, w.n, w.budget)?;
    // The first cheapest plane of the events `part`, which start a position group, with
    // `nl` references left of its first position and `nr` right.
    let best_in = |part: &[u64], nl: usize, nr: usize| -> Option<(f32, Split)> {
        // (the best so far in plain locals: the sweep's step stays small enough to
        // inline)
        let (mut best_cost, mut best_pos, mut best_planar) = (limit, None, Side::Left);
        sweep(part, nl, nr, |p, nl, nr, np| {
            if let Some((c, planar)) = cost.eval(p, nl, nr, np) {
                if c < best_cost {
                    (best_cost, best_pos, best_planar) = (c, Some(p), planar);
                }
            }
        });
        let split = |pos| Split {
            axis: k,
            pos,
            planar: best_planar,
        };
        best_pos.map(|pos| (best_cost, split(pos)))
    };

    let list = &w.ev[k];
    let Some(len) = chunk else {
        return best_in(list, 0, w.n);
    };
    // Each chunk's counts, their prefix sums (the sweep's state at each chunk's start),
    // each chunk's first cheapest plane, then the first cheapest of those.
    let bounds = group_bounds(list, len);
    let counts: Vec<(usize, usize)> = bounds
        .par_windows(2)
        .map(|b| {
            // (references that start or lie here, references that end or lie here)
            let (mut l, mut r) = (0, 0);
            for &e in &list[b[0]..b[1]] {
                let kind = ev_kind(e);
                l += (kind != END) as usize;
                r += (kind != START) as usize;
            }
            (l, r)
        })
        .collect();
    let mut starts = Vec::with_capacity(counts.len());
    let (mut nl, mut nr) = (0usize, w.n);
    for &(l, r) in &counts {
        starts.push((nl, nr));
        nl += l;
        nr -= r;
    }
    let bests: Vec<Option<(f32, Split)>> = bounds
        .par_windows(2)
        .zip(starts)
        .map(|(b, (nl, nr))| best_in(&list[b[0]..b[1]], nl, nr))
        .collect();
    first_cheapest(bests)
}

/// The sweep over the sorted events `list` (which starts a position group): at each
/// position, `eval(pos, left, right, planar)` with the references left of it, right of
/// it and lying in it, starting from `nl` left and `nr` right. One step per event, its
/// kind counted without branches (the kinds of a mesh's events follow no pattern a
/// branch predictor could learn); the one branch is the end of a position group.
#[inline(always)]
fn sweep(
    list: &[u64],
    mut nl: usize,
    mut nr: usize,
    mut eval: impl FnMut(f32, usize, usize, usize),
) {
    // the current group's starts and planars so far
    let (mut ps, mut pp) = (0usize, 0usize);
    for (i, &e) in list.iter().enumerate() {
        let kind = ev_kind(e);
        let (end, planar) = ((kind == END) as usize, (kind == PLANAR) as usize);
        nr -= end + planar;
        pp += planar;
        ps += (kind == START) as usize;
        if list.get(i + 1).is_none_or(|&f| f >> 32 != e >> 32) {
            eval(from_ord((e >> 32) as u32), nl, nr, pp);
            nl += ps + pp;
            (ps, pp) = (0, 0);
        }
    }
}
