//! The surface area heuristic: one sweep per axis over a node's sorted events
//! evaluates the SAH at every event position and picks the cheapest plane, if it beats
//! a leaf and stays within the node's duplication budget.

use super::events::{ev_kind, from_ord, END, PLANAR};
use super::split::{Side, Split, Work};
use super::KdTreeParams;

/// Sweeps the three sorted event lists and returns the cheapest plane, if it beats a
/// leaf. With `parallel`, the three axes are swept at once (the same result: each
/// axis's first cheapest plane, the earlier axis winning a tie, as one sweep gives).
pub(super) fn find_split(w: &Work, prm: &KdTreeParams, parallel: bool) -> Option<Split> {
    let sa = w.cell.area();
    if !(sa > 0.0 && sa.is_finite()) {
        return None;
    }
    let leaf = prm.intersect_cost * w.n as f32;
    let axis = |k| axis_split(w, prm, k, leaf);
    let per_axis: [Option<(f32, Split)>; 3] = if parallel {
        let (x, (y, z)) = rayon::join(|| axis(0), || rayon::join(|| axis(1), || axis(2)));
        [x, y, z]
    } else {
        [axis(0), axis(1), axis(2)]
    };
    let mut best: Option<(f32, Split)> = None;
    for (c, s) in per_axis.into_iter().flatten() {
        if best.is_none_or(|(b, _)| c < b) {
            best = Some((c, s));
        }
    }
    best.map(|(_, s)| s)
}

/// The first cheapest plane on axis `k` below the cost `limit`, with its cost.
fn axis_split(w: &Work, prm: &KdTreeParams, k: usize, limit: f32) -> Option<(f32, Split)> {
    let cell = &w.cell;
    let inv_sa = 1.0 / cell.area();
    let ext = cell.extent();
    let sah = |pl: f32, pr: f32, nl: usize, nr: usize| {
        let c = prm.traversal_cost + prm.intersect_cost * (pl * nl as f32 + pr * nr as f32);
        if nl == 0 || nr == 0 {
            c * prm.empty_bonus
        } else {
            c
        }
    };
    let mut best_cost = limit;
    let mut best: Option<Split> = None;
    let (lo, hi) = (cell.min[k], cell.max[k]);
    if !(lo < hi) {
        return None;
    }
    let (e1, e2) = (ext[(k + 1) % 3], ext[(k + 2) % 3]);
    let face = 2.0 * e1 * e2;
    let girth = 2.0 * (e1 + e2);
    // Evaluates the plane at `p` with `nl` references left, `nr` right and `np` in
    // the plane (which go to the cheaper side).
    let mut eval = |p: f32, nl: usize, nr: usize, np: usize| {
        // References on both sides (classified as `split_node` does): a split
        // that would duplicate more than the node's budget is not a candidate.
        if (nl + nr + np).saturating_sub(w.n) > w.budget {
            return;
        }
        let pl = (face + girth * (p - lo)) * inv_sa;
        let pr = (face + girth * (hi - p)) * inv_sa;
        let cl = sah(pl, pr, nl + np, nr);
        let cr = sah(pl, pr, nl, nr + np);
        let (c, planar) = if cl <= cr {
            (cl, Side::Left)
        } else {
            (cr, Side::Right)
        };
        if c < best_cost {
            best_cost = c;
            best = Some(Split {
                axis: k,
                pos: p,
                planar,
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
    best.map(|s| (best_cost, s))
}
