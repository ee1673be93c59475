//! A node's split into its two children: which side each reference goes to, and the
//! distribution of the node's events to the children, with the straddling triangles
//! clipped to each child cell ([`super::clip`]).

use super::chunked::{split_merge, Parallelism};
use super::clip::clipped_bounds_pair;
use super::events::{ev_kind, ev_pos, ev_tri, merge_into, push_events, Events, END, START};
use super::small::SmallRoot;
use super::work::{child_budgets, Side, Split, Work};
use crate::geom::{Aabb, Triangles};

/// Buffers reused by every split.
#[derive(Default)]
pub(super) struct Scratch {
    /// Side of each triangle in the node being split (indexed by triangle id).
    pub(super) side: Vec<Side>,
    pub(super) straddlers: Vec<u32>,
    pub(super) new_l: Events,
    pub(super) new_r: Events,
    /// Event lists of finished leaves, reused for right children (most splits are of
    /// small nodes, where three allocations per split would cost more than the work);
    /// emptied after each use of the scratch, so no list outlives its build.
    pub(super) pool: Vec<Vec<u64>>,
    /// The small node being built ([`super::small`]), and each triangle's index in it.
    pub(super) small: Box<SmallRoot>,
    pub(super) slot: Vec<u8>,
}

impl Scratch {
    /// Gives a finished node's event lists back for reuse.
    pub(super) fn recycle(&mut self, ev: Events) {
        for mut v in ev {
            v.clear();
            self.pool.push(v);
        }
    }
    fn take_list(&mut self) -> Vec<u64> {
        self.pool.pop().unwrap_or_default()
    }
}

/// Distributes the node's events to the two children (node indices `first`,
/// `first + 1`), clipping the straddling triangles to each child cell. The left child
/// reuses the node's buffers (a stable in-place compaction), the right one gets buffers
/// of the exact size; the straddlers' new events are sorted and merged in from the back.
/// In parallel (big nodes, whose split would otherwise hold up the build's first
/// levels) the clipping and the three axes run as parallel tasks, and with `Chunks` the
/// classification and each axis' distribution run in chunks too: the same result.
pub(super) fn split_node(
    tris: &Triangles,
    w: Work,
    s: &Split,
    first: u32,
    sc: &mut Scratch,
    par: Parallelism,
) -> (Work, Work) {
    let parallel = par != Parallelism::Serial;
    use rayon::prelude::*;
    let k = s.axis;
    let (lcell, rcell) = s.cells(&w.cell);
    let side = &mut sc.side;

    let list = &w.ev[k];
    let (mut nl, mut nr) = match par {
        Parallelism::Chunks(len) => classify_chunked(list, s, side, &mut sc.straddlers, len),
        _ => classify(list, s, side, &mut sc.straddlers),
    };

    let depth = w.depth + 1;
    let child = |node, cell, n, budget, ev| Work {
        node,
        cell,
        depth,
        n,
        budget,
        ev,
    };
    if sc.straddlers.is_empty() && (nl == 0 || nr == 0) {
        // An empty-space cut (over half the splits of a typical tree, a third of its
        // references' levels; NOTES.md v43): one child gets every reference, its events
        // unchanged, which is what the distribution below gives them; the other none.
        let (bl, br) = child_budgets(w.budget, w.n, nl, nr);
        let empty: Events = [sc.take_list(), sc.take_list(), sc.take_list()];
        let (lev, rev) = if nr == 0 {
            (w.ev, empty)
        } else {
            (empty, w.ev)
        };
        return (
            child(first, lcell, nl, bl, lev),
            child(first + 1, rcell, nr, br, rev),
        );
    }

    let nr_only = nr;
    for a in 0..3 {
        sc.new_l[a].clear();
        sc.new_r[a].clear();
    }
    let clip = |t: u32| clipped_bounds_pair(tris, t as usize, &lcell, &rcell);
    let mut add = |t: u32, (l, r): (Option<Aabb>, Option<Aabb>)| {
        if let Some(b) = l {
            push_events(&b, t, &mut sc.new_l);
            nl += 1;
        }
        if let Some(b) = r {
            push_events(&b, t, &mut sc.new_r);
            nr += 1;
        }
    };
    if parallel {
        let clipped: Vec<_> = sc.straddlers.par_iter().map(|&t| clip(t)).collect();
        for (&t, c) in sc.straddlers.iter().zip(clipped) {
            add(t, c);
        }
    } else {
        for &t in &sc.straddlers {
            add(t, clip(t));
        }
    }

    let mut lev = w.ev;
    let rev = if let Parallelism::Chunks(len) = par {
        distribute_chunked(&mut lev, &mut sc.new_l, &mut sc.new_r, &sc.side, len)
    } else {
        let mut rev: Events = [sc.take_list(), sc.take_list(), sc.take_list()];
        let side = &sc.side;
        // one axis: its events split by side, the straddlers' new ones merged in (the
        // new lists' push order does not matter: they are sorted, and keys are distinct)
        type ListPair<'a> = (&'a mut Vec<u64>, &'a mut Vec<u64>);
        let distribute = |((v, r), (new_l, new_r)): (ListPair<'_>, ListPair<'_>)| {
            // At most two events per reference; one spare slot, written but not kept.
            r.clear();
            r.reserve_exact(2 * nr_only + 1 + new_r.len());
            let (mut wl, mut wr) = (0, 0);
            {
                // Without branches: every event is written to both lists and kept where
                // its side says (the sides of the other axes' events are in no order a
                // branch predictor could learn).
                let out = &mut r.spare_capacity_mut()[..2 * nr_only + 1];
                let (vs, side) = (v.as_mut_slice(), side.as_slice());
                for i in 0..vs.len() {
                    let e = vs[i];
                    let sd = side[ev_tri(e)];
                    vs[wl] = e;
                    wl += (sd == Side::Left) as usize;
                    out[wr].write(e);
                    wr += (sd == Side::Right) as usize;
                }
            }
            v.truncate(wl);
            // SAFETY: the first `wr` slots of the spare capacity were written above.
            unsafe { r.set_len(wr) };
            new_l.sort_unstable();
            new_r.sort_unstable();
            merge_into(v, new_l);
            merge_into(r, new_r);
        };
        if parallel {
            lev.par_iter_mut()
                .zip(rev.par_iter_mut())
                .zip(sc.new_l.par_iter_mut().zip(sc.new_r.par_iter_mut()))
                .for_each(distribute);
        } else {
            lev.iter_mut()
                .zip(rev.iter_mut())
                .zip(sc.new_l.iter_mut().zip(sc.new_r.iter_mut()))
                .for_each(distribute);
        }
        rev
    };
    let (bl, br) = child_budgets(w.budget, w.n, nl, nr);
    (
        child(first, lcell, nl, bl, lev),
        child(first + 1, rcell, nr, br, rev),
    )
}

/// The distribution of [`split_node`] in parallel chunks, the three axes at once: each
/// axis' events split by side, each side merged with its sorted new events
/// ([`split_merge`]). Returns the right child's lists; `lev` becomes the left one's.
fn distribute_chunked(
    lev: &mut Events,
    new_l: &mut Events,
    new_r: &mut Events,
    side: &[Side],
    len: usize,
) -> Events {
    use rayon::prelude::*;
    let mut rev: Events = Default::default();
    lev.par_iter_mut()
        .zip(rev.par_iter_mut())
        .zip(new_l.par_iter_mut().zip(new_r.par_iter_mut()))
        .for_each(|((v, r), (new_l, new_r))| {
            new_l.sort_unstable();
            new_r.sort_unstable();
            *r = split_merge(v, |e| side[ev_tri(e)], new_l, new_r, len);
        });
    rev
}

/// Classifies the references of a node by the split axis' sorted events `list`: writes
/// every reference's side, collects the straddlers, and returns the references that go
/// left and right only. A box ending on the plane is left only, one starting on it right
/// only, planar ones on it go where the SAH put them. One pass: a box's start comes
/// before its end in the sorted list, so its side is final at its end (or planar)
/// event, where it is counted.
fn classify(
    list: &[u64],
    s: &Split,
    side: &mut [Side],
    straddlers: &mut Vec<u32>,
) -> (usize, usize) {
    let p = s.pos;
    let (mut nl, mut nr) = (0usize, 0usize);
    straddlers.clear();
    for &e in list {
        let pos = ev_pos(e);
        let t = ev_tri(e);
        let got = match ev_kind(e) {
            START => {
                side[t] = if pos >= p { Side::Right } else { Side::Both };
                continue;
            }
            // (a box that starts at or above the plane cannot end at or below it: it
            // would be flat, one planar event)
            END if pos <= p => Side::Left,
            END => side[t],
            _ => planar_side(pos, s),
        };
        side[t] = got;
        nl += (got == Side::Left) as usize;
        nr += (got == Side::Right) as usize;
        if got == Side::Both {
            straddlers.push(t as u32);
        }
    }
    (nl, nr)
}

/// The side of a box flat on the split axis at `pos`.
#[inline(always)]
fn planar_side(pos: f32, s: &Split) -> Side {
    if pos < s.pos || (pos == s.pos && s.planar == Side::Left) {
        Side::Left
    } else {
        Side::Right
    }
}

/// [`classify`] in parallel chunks of about `len` events, with the same sides, counts
/// and straddlers (these in another order, which the split does not see: their new
/// events are sorted). No pass depends on the order of a box's two events: every
/// reference is first marked `Both` (at its start or planar event), then its deciding
/// event, if any, overwrites that (a start at or above the plane: right; an end at or
/// below it: left; a planar event: the planar rule); a reference has at most one.
fn classify_chunked(
    list: &[u64],
    s: &Split,
    side: &mut [Side],
    straddlers: &mut Vec<u32>,
    len: usize,
) -> (usize, usize) {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU8, Ordering::Relaxed};
    let p = s.pos;
    // SAFETY: `Side` is `repr(u8)` and `AtomicU8` has the layout of `u8`; only valid
    // `Side` values are stored, and the exclusive borrow is held for the whole function.
    let cells: &[AtomicU8] = unsafe { &*(side as *mut [Side] as *const [AtomicU8]) };
    let put = |t: usize, v: Side| cells[t].store(v as u8, Relaxed);
    let chunks = list.par_chunks(len.max(1));
    chunks.clone().for_each(|c| {
        for &e in c.iter().filter(|&&e| ev_kind(e) != END) {
            put(ev_tri(e), Side::Both);
        }
    });
    let (nl, nr) = chunks
        .clone()
        .map(|c| {
            let (mut l, mut r) = (0usize, 0usize);
            for &e in c {
                let pos = ev_pos(e);
                let got = match ev_kind(e) {
                    START if pos >= p => Side::Right,
                    END if pos <= p => Side::Left,
                    START | END => continue,
                    _ => planar_side(pos, s),
                };
                put(ev_tri(e), got);
                l += (got == Side::Left) as usize;
                r += (got == Side::Right) as usize;
            }
            (l, r)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    let both = |e: u64| cells[ev_tri(e)].load(Relaxed) == Side::Both as u8;
    *straddlers = list
        .par_iter()
        .filter(|&&e| ev_kind(e) == START && both(e))
        .map(|&e| ev_tri(e) as u32)
        .collect();
    (nl, nr)
}
