//! The kd-tree's top levels by binned SAH (after Shevtsov, Soupikov and Kapustin 2007,
//! and Wald 2007's binned BVH build): a node with more than
//! [`KdTreeParams::binned_above`] references keeps them as a list of triangles with
//! their clipped boxes ([`Ref`]), not as sorted events. Its plane is the cheapest of
//! [`BINS`]` + 1` evenly spaced candidates per axis over its references' bounds (the
//! bounds themselves included, so empty space is cut off exactly), counted exactly at
//! each candidate, so the duplication budget holds as in the sweep. Nodes of 2^16
//! references and more (`KdTreeParams::sampled_from`) estimate the counts, from every
//! 2nd, 4th or 8th reference (a sample of at least 2^15), and then count the chosen
//! plane exactly, binning in full where that split would break the budget or not beat
//! a leaf: so the budget still holds, for a half to an eighth of the binning (on a 10^7
//! sphere, SAH 107.690 → 107.670 with every 8th above 2^18; NOTES.md v38 and v44).
//! The one difference in the cost: references lying flat in a candidate plane always go
//! below it here, where the sweep sends them to the cheaper side. A level is then one
//! parallel pass that bins and one that distributes: no sort of the root's 6n events
//! and no serial pass on the critical path. Below the threshold a node's events are
//! made and sorted ([`into_work`]) and the sweep takes over; so does a node where no
//! candidate beats a leaf, so its every event position is still tried (for a big node,
//! with the sweep's parallelism: `KdParallel`).
//!
//! Serial or parallel (`parallel`), the passes cut the list into the same chunks and
//! keep their order, so the tree does not depend on it or on the thread count.

use super::bin_slots_avx2;
use super::clip::clipped_bounds_pair;
use super::events::{bucket_sort, cut, push_axis_events, Events};
use super::sah::AxisCost;
use super::work::{child_budgets, Side, Split, Work};
use super::KdTreeParams;
use crate::geom::{Aabb, Triangles};
use glam::Vec3;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Candidate planes per axis, less one (a power of two: [`bin_slots_avx2`] divides by
/// it exactly).
pub(super) const BINS: usize = 256;
const _: () = assert!(BINS.is_power_of_two());
/// References per parallel chunk of a pass.
const CHUNK: usize = 1 << 14;

/// A reference: a triangle and the bounds of its part in the node's cell.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub(super) struct Ref {
    min: [f32; 3],
    max: [f32; 3],
    tri: u32,
}

impl Ref {
    pub(super) fn new(b: &Aabb, tri: u32) -> Ref {
        Ref {
            min: b.min.into(),
            max: b.max.into(),
            tri,
        }
    }
    pub(super) fn aabb(&self) -> Aabb {
        Aabb::new(Vec3::from(self.min), Vec3::from(self.max))
    }
    pub(super) fn tri(&self) -> u32 {
        self.tri
    }
    /// Where the reference goes for the plane at `p` on axis `k`, by the rule of
    /// [`slots`]: below only when its box ends at or below the plane (a box flat in it
    /// too), else above only when it starts at or above it, else both.
    #[inline(always)]
    fn side(&self, k: usize, p: f32) -> Side {
        if self.max[k] <= p {
            Side::Left
        } else if self.min[k] >= p {
            Side::Right
        } else {
            Side::Both
        }
    }
}

/// A node of the binned levels.
pub(super) struct BinNode {
    pub(super) cell: Aabb,
    /// The union of the references' boxes (inside `cell`).
    pub(super) bounds: Aabb,
    pub(super) refs: Vec<Ref>,
    pub(super) depth: u32,
    pub(super) budget: usize,
}

/// One axis' candidate planes: `BINS + 1` of them from `lo` (`p[0]`) to `hi`
/// (`p[BINS]`), non-decreasing.
struct Planes {
    scale: f32,
    /// Whether the guess from the spacing is never more than one plane off (so one
    /// comparison either side corrects it): the planes' rounding and the guess's, in
    /// units of the spacing, stay below a quarter.
    one_off: bool,
    p: [f32; BINS + 1],
    /// The construction's f64 start and width (`p[j]` is `(lo + width * (j / BINS)) as
    /// f32`), for the eight lanes.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    lo: f64,
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    width: f64,
}

impl Planes {
    /// `None` when `lo == hi` (the references are flat there: no plane cuts them).
    fn new(lo: f32, hi: f32) -> Option<Planes> {
        // not `lo >= hi`: a NaN bound must give no planes too
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(lo < hi) {
            return None;
        }
        // In f64, where the width of any f32 range is finite and exact; rounding to f32
        // is monotone, so the planes never decrease, and the ends are `lo` and `hi`.
        let (lo64, w) = (lo as f64, hi as f64 - lo as f64);
        let p = std::array::from_fn(|j| (lo64 + w * (j as f64 / BINS as f64)) as f32);
        // (only the guess in `count` uses the scale: an infinite one is still exact)
        let scale = (BINS as f64 / w) as f32;
        // A plane is off its exact place by at most half an ulp of the larger end (one
        // ulp here, for margin); the guess `(x - lo) * scale` by three roundings of
        // relative size 2^-24 (counted as four) of at most BINS + 1 spacings, as long as
        // `x - lo` cannot overflow in f32 (a range wider than f32::MAX: the loops).
        let ulp = (lo.abs().max(hi.abs()) as f64) * f64::powi(2.0, -23);
        let err = ulp * BINS as f64 / w + (BINS + 1) as f64 * 4.0 * f64::powi(2.0, -24);
        let one_off = scale.is_finite() && w <= f32::MAX as f64 && err < 0.25;
        Some(Planes {
            scale,
            one_off,
            p,
            lo: lo64,
            width: w,
        })
    }

    /// How many planes lie below `x` (`strict`) or at or below it: a guess from the
    /// spacing, corrected by comparisons, so exact.
    #[inline(always)]
    fn count(&self, x: f32, strict: bool) -> usize {
        let below = |j: usize| {
            if strict {
                self.p[j] < x
            } else {
                self.p[j] <= x
            }
        };
        // (clamped first, so the cast cannot saturate; NaN, never a box bound, gives 0)
        let f = ((x - self.p[0]) * self.scale).clamp(0.0, BINS as f32);
        let mut g = f as i32 as usize + 1; // (in 0..=BINS: one signed conversion)
        if self.one_off {
            // The count is g - 1, g or g + 1 (`one_off`); without branches, since which
            // one is not predictable.
            g -= !below(g - 1) as usize;
            return g + ((g <= BINS) & below(g.min(BINS))) as usize;
        }
        while g > 0 && !below(g - 1) {
            g -= 1;
        }
        while g <= BINS && below(g) {
            g += 1;
        }
        g
    }
}

/// Per axis, the references by their start slot `s` (those right of plane `j` only
/// are the ones with `s > j`), then by their end slot `e` (left of plane `j` only: `e <=
/// j`): slots `0..=BINS + 1` each.
const SLOTS: usize = BINS + 2;
type Hist = [[u32; 2 * SLOTS]; 3];

/// A reference is left of plane `p` only when its box ends at or below it (a flat box
/// in the plane too: the binned levels put those left), right only when it starts at or
/// above it and is not left; otherwise it straddles the plane. These slots count it so.
#[inline(always)]
fn slots(planes: &Planes, lo: f32, hi: f32) -> (usize, usize) {
    let s = planes.count(lo, lo == hi);
    let e = planes.count(hi, true);
    (s, e)
}

/// The histograms of every `stride`th reference of `refs` on the axes that have planes:
/// eight lanes at once ([`bin_slots_avx2`]) where every axis has planes with a guess at
/// most one off and the CPU has AVX2, the same counts.
fn histogram(refs: &[Ref], stride: usize, planes: &[(usize, Planes)]) -> Box<Hist> {
    histogram_by(refs, stride, planes, true)
}

/// [`histogram`], with the eight lanes only where `lanes` allows them (and the CPU has
/// them: checked here).
fn histogram_by(refs: &[Ref], stride: usize, planes: &[(usize, Planes)], lanes: bool) -> Box<Hist> {
    let mut h: Box<Hist> = Box::new([[0; 2 * SLOTS]; 3]);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = lanes; // (no lanes but x86-64's)
    #[cfg(target_arch = "x86_64")]
    if let [(0, x), (1, y), (2, z)] = planes {
        if x.one_off && y.one_off && z.one_off && lanes && bin_slots_avx2::available() {
            let axes = [x, y, z];
            let grid = bin_slots_avx2::Grid {
                lo: axes.map(|a| a.lo),
                width: axes.map(|a| a.width),
                first: axes.map(|a| a.p[0]),
                scale: axes.map(|a| a.scale),
            };
            let records: &[[u32; 7]] = bytemuck::cast_slice(refs);
            // SAFETY: AVX2 is there (`available`), BINS is a power of two, the
            // histogram has 2 * SLOTS entries per axis, and every axis is `one_off`.
            unsafe { bin_slots_avx2::add_slots(records, stride, &grid, BINS, &mut h) };
            return h;
        }
    }
    for r in refs.iter().step_by(stride) {
        for (k, pl) in planes {
            let (s, e) = slots(pl, r.min[*k], r.max[*k]);
            h[*k][s] += 1;
            h[*k][SLOTS + e] += 1;
        }
    }
    h
}

/// The histograms of every `stride`th reference of `refs`, in chunks, in parallel or
/// not: the same sums.
fn node_histogram(
    refs: &[Ref],
    planes: &[(usize, Planes)],
    parallel: bool,
    stride: usize,
) -> Box<Hist> {
    let add = |mut a: Box<Hist>, b: Box<Hist>| {
        for (a, b) in a.iter_mut().zip(b.iter()) {
            for (a, b) in a.iter_mut().zip(b) {
                *a += b;
            }
        }
        a
    };
    // (a chunk's length is a multiple of the stride, so the sample is the same)
    let sample = |c: &[Ref]| histogram(c, stride, planes);
    let h = if parallel {
        refs.par_chunks(CHUNK).map(sample).reduce_with(add)
    } else {
        refs.chunks(CHUNK).map(sample).reduce(add)
    };
    h.unwrap_or_else(|| histogram(&[], 1, planes))
}

/// The fewest references a sampled node bins (see [`find_split`]).
const SAMPLE: usize = 1 << 15;
/// The largest sampling stride (the biggest nodes').
const STRIDE: usize = 8;

/// The sampling stride of a node of `n` references: the largest power of two, up to
/// [`STRIDE`], that leaves at least [`SAMPLE`] references in the sample (1, no
/// sampling, below `2 * SAMPLE`). A power of two divides the chunks' length.
fn stride(n: usize) -> usize {
    match n / SAMPLE {
        0 | 1 => 1,
        q => (1 << q.ilog2()).min(STRIDE),
    }
}

/// The stride of `node`: [`stride`] from `prm.sampled_from` references up, else 1.
fn node_stride(node: &BinNode, prm: &KdTreeParams) -> usize {
    let n = node.refs.len();
    if n >= prm.sampled_from {
        stride(n)
    } else {
        1
    }
}

/// The cheapest candidate plane of `node` below the cost `leaf`, if any (the first of
/// the cheapest: by axis, then by position). From `prm.sampled_from` references up
/// (and `2 * SAMPLE`), the counts are estimated from every [`stride`]th reference (with
/// at least 32,768 of them in the sample, the plane is the whole list's to within the
/// noise of its cost), then counted exactly at the chosen plane: if that split would
/// duplicate more than the node's budget, or with its exact counts costs no less than
/// a leaf, the node is binned again in full. So the budget holds as for exact counts.
pub(super) fn find_split(
    node: &BinNode,
    prm: &KdTreeParams,
    leaf: f32,
    parallel: bool,
) -> Option<Chosen> {
    let n = node.refs.len();
    let stride = node_stride(node, prm);
    if stride > 1 {
        if let Some(s) = find_split_sampled(node, prm, leaf, parallel, stride) {
            // the exact counts: within the budget, and still cheaper than a leaf
            let sides = chunk_sides(&node.refs, &s, parallel);
            let (l, r) = total(&sides);
            let exact = AxisCost::new(&node.cell, s.axis, prm, n, node.budget)
                .and_then(|c| c.eval(s.pos, l, r, 0));
            if exact.is_some_and(|(c, _)| c < leaf) {
                return Some(Chosen {
                    split: s,
                    sides: Some(sides),
                });
            }
        }
    }
    let s = find_split_sampled(node, prm, leaf, parallel, 1)?;
    Some(Chosen {
        split: s,
        sides: None,
    })
}

/// A binned node's plane ([`find_split`]), with each chunk's counts of its two sides
/// ([`chunk_sides`]) where the search made them (a sampled node counts its plane
/// exactly), so that [`split`] need not count them again.
pub(super) struct Chosen {
    pub(super) split: Split,
    sides: Option<Vec<(usize, usize)>>,
}

/// The references that go left and right of `s` (both for a straddler, [`Ref::side`]),
/// counted exactly in each chunk of `refs`, in order ([`total`] sums them).
fn chunk_sides(refs: &[Ref], s: &Split, parallel: bool) -> Vec<(usize, usize)> {
    let (k, p) = (s.axis, s.pos);
    let count = |c: &[Ref]| {
        let (mut l, mut r) = (0, 0);
        for x in c {
            let side = x.side(k, p);
            l += (side != Side::Right) as usize;
            r += (side != Side::Left) as usize;
        }
        (l, r)
    };
    if parallel {
        refs.par_chunks(CHUNK).map(count).collect()
    } else {
        refs.chunks(CHUNK).map(count).collect()
    }
}

/// [`find_split`] with the counts of every `stride`th reference (all of them for 1,
/// exact), times `stride`.
fn find_split_sampled(
    node: &BinNode,
    prm: &KdTreeParams,
    leaf: f32,
    parallel: bool,
    stride: usize,
) -> Option<Split> {
    let n = node.refs.len();
    if n > u32::MAX as usize {
        return None; // (the chunk histograms count in u32)
    }
    let planes: Vec<(usize, Planes)> = (0..3)
        .filter_map(|k| Some((k, Planes::new(node.bounds.min[k], node.bounds.max[k])?)))
        .collect();
    let hist = node_histogram(&node.refs, &planes, parallel, stride);
    let mut best: Option<(f32, Split)> = None;
    for (k, pl) in &planes {
        let k = *k;
        let Some(cost) = AxisCost::new(&node.cell, k, prm, n, node.budget) else {
            continue;
        };
        let (starts, ends) = hist[k].split_at(SLOTS);
        let (mut started, mut ended) = (0usize, 0usize);
        for j in 0..=BINS {
            started += starts[j] as usize;
            ended += ends[j] as usize;
            // the references going left are those not right-only (start slot > j), so
            // `started`; those going right are those not left-only (end slot <= j)
            let (nl, nr) = ((started * stride).min(n), n - (ended * stride).min(n));
            let Some((c, _)) = cost.eval(pl.p[j], nl, nr, 0) else {
                continue;
            };
            if c < best.map_or(leaf, |b| b.0) {
                let planar = Side::Left;
                best = Some((
                    c,
                    Split {
                        axis: k,
                        pos: pl.p[j],
                        planar,
                    },
                ));
            }
        }
    }
    best.map(|(_, s)| s)
}

/// A chunk's part of a child's list, to write.
type Slots<'a> = &'a mut [MaybeUninit<Ref>];

/// What one chunk wrote of a split: how many references to each child, and their
/// bounds.
struct Share {
    nl: usize,
    nr: usize,
    lb: Aabb,
    rb: Aabb,
}

/// Splits `node` at its plane `c` (found by [`find_split`]): each reference goes to the
/// side(s) its box reaches, by the rule of [`slots`], a straddling triangle clipped to
/// each child cell as in the event builder. The children keep the chunks' order. Each
/// chunk's references are counted first ([`chunk_sides`], unless the search did) and
/// then written straight into the children's lists (each chunk into its own part), not
/// into lists of its own that are then copied again.
pub(super) fn split(
    tris: &Triangles,
    node: BinNode,
    c: Chosen,
    parallel: bool,
) -> (BinNode, BinNode) {
    let s = &c.split;
    let (k, p) = (s.axis, s.pos);
    let (lcell, rcell) = s.cells(&node.cell);
    let child = |cell, bounds, refs, budget| BinNode {
        cell,
        bounds,
        refs,
        depth: node.depth + 1,
        budget,
    };
    // Each chunk's counts (the search's, where it made them), unless the bounds already
    // say every reference goes to one side. A straddler is counted on both sides; its
    // clip to a child can still come out empty, and then its chunk writes fewer
    // references than it counted.
    let by_bounds = one_side(&node, s);
    let sides = match (by_bounds, c.sides) {
        (Some(_), _) => Vec::new(),
        (None, Some(sides)) => sides,
        (None, None) => chunk_sides(&node.refs, s, parallel),
    };
    let (nl, nr) = total(&sides);
    // else no reference on one side: all of them on the other
    let side = by_bounds.or(match (nl, nr) {
        (_, 0) => Some(Side::Left),
        (0, _) => Some(Side::Right),
        _ => None,
    });
    if let Some(side) = side {
        // an empty-space cut: every reference, unclipped and in order, to one child
        // (what the pass below gives it), with the node's bounds; none to the other
        let n = node.refs.len();
        let (nl, nr) = if side == Side::Left { (n, 0) } else { (0, n) };
        let (bl, br) = child_budgets(node.budget, n, nl, nr);
        let none = || (Aabb::EMPTY, Vec::new());
        let ((lb, l), (rb, r)) = match side {
            Side::Left => ((node.bounds, node.refs), none()),
            _ => (none(), (node.bounds, node.refs)),
        };
        return (child(lcell, lb, l, bl), child(rcell, rb, r, br));
    }
    let (mut l, mut r) = (Vec::<Ref>::with_capacity(nl), Vec::<Ref>::with_capacity(nr));
    let (lsizes, rsizes): (Vec<usize>, Vec<usize>) = sides.iter().copied().unzip();
    let lparts = cut(&mut l.spare_capacity_mut()[..nl], &lsizes);
    let rparts = cut(&mut r.spare_capacity_mut()[..nr], &rsizes);
    let part = |(c, (lo, ro)): (&[Ref], (Slots, Slots))| {
        let mut h = Share {
            nl: 0,
            nr: 0,
            lb: Aabb::EMPTY,
            rb: Aabb::EMPTY,
        };
        let mut left = |x: Ref, b: &Aabb| {
            lo[h.nl].write(x);
            h.nl += 1;
            h.lb = h.lb.union(b);
        };
        let mut right = |x: Ref, b: &Aabb| {
            ro[h.nr].write(x);
            h.nr += 1;
            h.rb = h.rb.union(b);
        };
        for x in c {
            match x.side(k, p) {
                Side::Left => left(*x, &x.aabb()),
                Side::Right => right(*x, &x.aabb()),
                Side::Both => {
                    let (cl, cr) = clipped_bounds_pair(tris, x.tri as usize, &lcell, &rcell);
                    if let Some(b) = cl {
                        left(Ref::new(&b, x.tri), &b);
                    }
                    if let Some(b) = cr {
                        right(Ref::new(&b, x.tri), &b);
                    }
                }
            }
        }
        h
    };
    let shares: Vec<Share> = if parallel {
        let parts = lparts.into_par_iter().zip(rparts);
        node.refs.par_chunks(CHUNK).zip(parts).map(part).collect()
    } else {
        let parts = lparts.into_iter().zip(rparts);
        node.refs.chunks(CHUNK).zip(parts).map(part).collect()
    };
    let n = node.refs.len();
    drop(node.refs);
    let lb = shares.iter().fold(Aabb::EMPTY, |a, h| a.union(&h.lb));
    let rb = shares.iter().fold(Aabb::EMPTY, |a, h| a.union(&h.rb));
    let wrote = |sizes: &[usize], f: fn(&Share) -> usize| {
        sizes
            .iter()
            .zip(&shares)
            .map(|(&c, h)| (c, f(h)))
            .collect::<Vec<_>>()
    };
    close_gaps(&mut l, &wrote(&lsizes, |h| h.nl));
    close_gaps(&mut r, &wrote(&rsizes, |h| h.nr));
    let (bl, br) = child_budgets(node.budget, n, l.len(), r.len());
    (child(lcell, lb, l, bl), child(rcell, rb, r, br))
}

/// Moves each part of `v`'s spare capacity (`(counted, written)`, in order: its first
/// `written` slots written) down to follow the one before, then takes them all as the
/// list's contents. Parts are full but where a straddler's clip came out empty, so the
/// moves are rare.
fn close_gaps(v: &mut Vec<Ref>, parts: &[(usize, usize)]) {
    debug_assert!(v.is_empty());
    let spare = v.spare_capacity_mut();
    let (mut from, mut to) = (0, 0);
    for &(counted, written) in parts {
        debug_assert!(written <= counted);
        if from != to {
            spare.copy_within(from..from + written, to);
        }
        from += counted;
        to += written;
    }
    // SAFETY: every part's first `written` slots were written (`split`'s chunks), and
    // the moves above made them the first `to` slots of the spare capacity, in order.
    unsafe { v.set_len(to) };
}

/// The side every reference of `node` goes to for `s` ([`Ref::side`]), if their bounds
/// say they all go to one (where the plane is their lower end, the counts tell:
/// [`split`]).
fn one_side(node: &BinNode, s: &Split) -> Option<Side> {
    let (k, p) = (s.axis, s.pos);
    let (lo, hi) = (node.bounds.min[k], node.bounds.max[k]);
    if hi <= p {
        Some(Side::Left)
    } else if lo > p {
        Some(Side::Right)
    } else {
        None
    }
}

/// The sums of per-chunk counts ([`chunk_sides`]).
fn total(sides: &[(usize, usize)]) -> (usize, usize) {
    sides.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// The node as the event builder's work item (`node` 0): its references' events, each
/// axis sorted by [`bucket_sort`] over the node's bounds (the three axes in parallel, or
/// not: keys are distinct, so the lists are the same). `bucket_sort` hands the biggest
/// lists to the radix sort, which is stable by position and kind; the references are in
/// increasing triangle order (the root's are, and a split keeps their order), so the
/// events of one position and kind are too, and that sorts the whole keys.
pub(super) fn into_work(b: BinNode, parallel: bool) -> Work {
    let mut ev: Events = Default::default();
    debug_assert!(b.refs.windows(2).all(|w| w[0].tri < w[1].tri));
    let axis = |(k, list): (usize, &mut Vec<u64>)| {
        list.reserve_exact(2 * b.refs.len());
        for r in &b.refs {
            push_axis_events(list, r.min[k], r.max[k], r.tri);
        }
        bucket_sort(list, b.bounds.min[k], b.bounds.max[k]);
    };
    if parallel {
        ev.par_iter_mut().enumerate().for_each(axis);
    } else {
        ev.iter_mut().enumerate().for_each(axis);
    }
    Work {
        node: 0,
        cell: b.cell,
        depth: b.depth,
        n: b.refs.len(),
        budget: b.budget,
        ev,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A unit UV sphere at `center` and its triangles' references.
    fn sphere(center: Vec3, rings: u32, segments: u32) -> (Triangles, Vec<Ref>) {
        use crate::test_util::{uv_sphere, Quads};
        let tris = uv_sphere(center, 1.0, rings, segments, Quads::AbcNoPoles);
        let refs = (0..tris.len())
            .map(|t| Ref::new(&tris.bounds_of(t), t as u32))
            .collect();
        (tris, refs)
    }

    /// The root node of `refs` over the triangles' bounds, with a duplication budget.
    fn root(tris: &Triangles, refs: &[Ref], budget: usize) -> BinNode {
        let b = tris.bounds();
        BinNode {
            cell: b,
            bounds: b,
            refs: refs.to_vec(),
            depth: 0,
            budget,
        }
    }

    /// Values around the planes: on them, one ulp either side, outside the range.
    fn probes(pl: &Planes, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let mut x: Vec<f32> =
            pl.p.iter()
                .flat_map(|&p| [p, p.next_up(), p.next_down()])
                .collect();
        x.extend([
            pl.p[0] - 1.0,
            pl.p[BINS] + 1.0,
            f32::NEG_INFINITY,
            f32::INFINITY,
        ]);
        // (drawn in f64: the width of the widest range overflows f32)
        let (lo, hi) = (pl.p[0] as f64, pl.p[BINS] as f64);
        x.extend((0..500).map(|_| rng.gen_range(lo..hi) as f32));
        x
    }

    /// The count is the planes' count by comparison, over ranges from one ulp wide to
    /// huge ones far from the origin.
    #[test]
    fn plane_counts_are_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let ranges = [
            (0.0f32, 1.0f32),
            (-3.7, 1.0e-3),
            (1.0e6, 1.0e6 + 0.5),
            (5.0, 5.0f32.next_up()),
            (-1.0e30, 1.0e30),
            // wider than f32::MAX: `x - lo` overflows, so the guess is far off
            (-3.0e38, 3.0e38),
            (1.0, 1.0 + 255.0 * f32::EPSILON),
            // planes a few ulps apart, counted by the one-off correction
            (1.0, 1.0 + 2.0e-4),
            (-1.0 - 1.3e-4, -1.0),
        ];
        let mut one_off = [0; 2];
        for (lo, hi) in ranges {
            let pl = Planes::new(lo, hi).unwrap();
            one_off[pl.one_off as usize] += 1;
            if hi as f64 - lo as f64 > f32::MAX as f64 {
                assert!(!pl.one_off);
            }
            assert!(pl.p.windows(2).all(|w| w[0] <= w[1]));
            assert_eq!((pl.p[0], pl.p[BINS]), (lo, hi));
            for x in probes(&pl, &mut rng) {
                let le = pl.p.iter().filter(|&&p| p <= x).count();
                let lt = pl.p.iter().filter(|&&p| p < x).count();
                assert_eq!(pl.count(x, false), le, "[{lo}, {hi}] x {x}");
                assert_eq!(pl.count(x, true), lt, "[{lo}, {hi}] x {x}");
            }
        }
        assert!(
            one_off[0] > 0 && one_off[1] > 0,
            "both ways of counting: {one_off:?}"
        );
        assert!(Planes::new(2.0, 2.0).is_none());
    }

    /// At every plane, the histogram's counts (the left-only and right-only
    /// references that `find_split` reads) are the ones the split's rule gives, for
    /// boxes that start, end or lie flat on planes.
    #[test]
    fn histogram_counts_are_the_split_rule() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let pl = Planes::new(-1.0, 3.0).unwrap();
        let mut refs = Vec::new();
        for i in 0..3000u32 {
            let pick = |rng: &mut ChaCha8Rng| match rng.gen_range(0..3) {
                0 => pl.p[rng.gen_range(0..=BINS)],
                1 => rng.gen_range(-1.0..3.0f32),
                _ => pl.p[rng.gen_range(0..=BINS)].next_up(),
            };
            let (a, b) = (pick(&mut rng), pick(&mut rng));
            let (a, b) = if i % 5 == 0 {
                (a, a)
            } else {
                (a.min(b), a.max(b))
            };
            let v = Vec3::new(a, 0.0, 0.0);
            let w = Vec3::new(b, 1.0, 1.0);
            refs.push(Ref::new(&Aabb::new(v, w), i));
        }
        let planes = [(0, pl)];
        let h = histogram(&refs, 1, &planes);
        let pl = &planes[0].1;
        let (mut started, mut ended) = (0usize, 0usize);
        for j in 0..=BINS {
            started += h[0][j] as usize;
            ended += h[0][SLOTS + j] as usize;
            let p = pl.p[j];
            let left = refs.iter().filter(|r| r.max[0] <= p).count();
            // not `max > p`: the complement of the left rule, so a NaN bound is not left
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let right = refs
                .iter()
                .filter(|r| !(r.max[0] <= p) && r.min[0] >= p)
                .count();
            assert_eq!(ended, left, "plane {j}");
            assert_eq!(refs.len() - started, right, "plane {j}");
        }
    }

    /// The eight-lane histogram is the scalar one, count for count, over grids from a few
    /// ulps to 1e30 wide and far from the origin, for boxes with bounds on the planes,
    /// one ulp off them, between them, outside the range and flat on an axis, with and
    /// without a sampling stride.
    #[test]
    fn lanes_count_as_the_scalar_histogram() {
        if !bin_slots_avx2::available() {
            eprintln!("no AVX2 here: nothing to compare");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let ranges = [
            (0.0f32, 1.0f32),
            (-3.7, 1.0e-3),
            (1.0e6, 1.0e6 + 0.5),
            (-1.0e30, 1.0e30),
            (1.0, 1.0 + 2.0e-4),
            (-1.0 - 1.3e-4, -1.0),
            (-7.5e3, -7.4e3),
        ];
        let mut compared = 0;
        for axes in 0..ranges.len() {
            // three axes of different ranges
            let pick = |k: usize| ranges[(axes + 2 * k) % ranges.len()];
            let planes: Vec<(usize, Planes)> = (0..3)
                .map(|k| (k, Planes::new(pick(k).0, pick(k).1).unwrap()))
                .collect();
            if !planes.iter().all(|(_, p)| p.one_off) {
                continue;
            }
            let probe: Vec<Vec<f32>> = planes.iter().map(|(_, p)| probes(p, &mut rng)).collect();
            let refs: Vec<Ref> = (0..5000u32)
                .map(|i| {
                    let mut bound = |k: usize| {
                        let (a, b) = (
                            probe[k][rng.gen_range(0..probe[k].len())],
                            probe[k][rng.gen_range(0..probe[k].len())],
                        );
                        if i % 7 == k as u32 {
                            (a, a) // flat on axis k
                        } else {
                            (a.min(b), a.max(b))
                        }
                    };
                    let (x, y, z) = (bound(0), bound(1), bound(2));
                    let b = Aabb::new(Vec3::new(x.0, y.0, z.0), Vec3::new(x.1, y.1, z.1));
                    Ref::new(&b, i)
                })
                .collect();
            for stride in [1, 3, STRIDE] {
                let lanes = histogram_by(&refs, stride, &planes, true);
                let scalar = histogram_by(&refs, stride, &planes, false);
                assert!(
                    lanes[..] == scalar[..],
                    "ranges from {axes}, stride {stride}"
                );
                compared += 1;
            }
        }
        assert!(compared >= 12, "{compared} grids compared");
    }

    /// The gaps a split's chunks leave where a straddler's clip came out empty close up,
    /// the written references kept in order: gaps in the first, a middle and the last
    /// part, an empty part, and none at all.
    #[test]
    fn gaps_close_in_order() {
        let at = |t: u32| Ref::new(&Aabb::new(Vec3::splat(t as f32), Vec3::splat(t as f32)), t);
        for parts in [
            vec![(3, 1), (4, 4), (2, 0), (0, 0), (5, 3), (3, 2)],
            vec![(2, 2), (3, 3)],
            vec![(4, 0)],
            vec![],
        ] {
            let counted: usize = parts.iter().map(|p| p.0).sum();
            let mut v = Vec::with_capacity(counted);
            let (mut from, mut want) = (0, Vec::new());
            for &(c, w) in &parts {
                for i in 0..w {
                    let t = (from + i) as u32;
                    v.spare_capacity_mut()[from + i].write(at(t));
                    want.push(t);
                }
                from += c;
            }
            close_gaps(&mut v, &parts);
            let got: Vec<u32> = v.iter().map(Ref::tri).collect();
            assert_eq!(got, want, "{parts:?}");
        }
    }

    /// On a node of several chunks: the parallel histogram is the serial one, and the
    /// chosen plane's split gives children of at most the counted sizes (fewer only
    /// where a straddler's clipped part is empty), the same serially and in parallel,
    /// with their bounds the union of their boxes, inside their cells.
    #[test]
    fn split_is_what_the_counts_say() {
        let (tris, refs) = sphere(Vec3::new(0.1, 0.2, 0.3), 120, 200);
        assert!(refs.len() > 2 * CHUNK);
        let b = tris.bounds();
        let node = || root(&tris, &refs, refs.len());
        let planes: Vec<(usize, Planes)> = (0..3)
            .map(|k| (k, Planes::new(b.min[k], b.max[k]).unwrap()))
            .collect();
        let (hp, hs) = (
            node_histogram(&refs, &planes, true, 1),
            node_histogram(&refs, &planes, false, 1),
        );
        assert!(hp[..] == hs[..]);
        assert!(hs[..] == histogram(&refs, 1, &planes)[..]);
        let sampled = |parallel| node_histogram(&refs, &planes, parallel, STRIDE);
        assert!(sampled(true)[..] == sampled(false)[..]);
        let every: Vec<Ref> = refs.iter().step_by(STRIDE).copied().collect();
        let every = histogram(&every, 1, &planes);
        assert!(sampled(true)[..] == every[..]);
        let prm = KdTreeParams::default();
        let leaf = prm.intersect_cost * refs.len() as f32;
        let c = find_split(&node(), &prm, leaf, true).expect("a sphere splits");
        let s = c.split;
        let s2 = find_split(&node(), &prm, leaf, false).unwrap().split;
        assert_eq!((s.axis, s.pos.to_bits()), (s2.axis, s2.pos.to_bits()));
        let (k, p) = (s.axis, s.pos);
        let nl = refs
            .iter()
            .filter(|r| !(r.min[k] >= p && r.max[k] > p))
            .count();
        // not `max > p`: the complement of the left rule, so a NaN bound is not left
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let nr = refs.iter().filter(|r| !(r.max[k] <= p)).count();
        let (l, r) = split(&tris, node(), c, true);
        // the counts handed over by a sampled node's search: the same children
        let counted = Chosen {
            split: s,
            sides: Some(chunk_sides(&refs, &s, false)),
        };
        let (l2, r2) = split(&tris, node(), counted, false);
        assert!(l.refs.len() <= nl && r.refs.len() <= nr);
        assert!(l.refs.len() + r.refs.len() > refs.len());
        for (a, b) in [(&l, &l2), (&r, &r2)] {
            assert!(
                bytemuck::cast_slice::<_, u8>(&a.refs) == bytemuck::cast_slice::<_, u8>(&b.refs)
            );
            let u = a.refs.iter().fold(Aabb::EMPTY, |u, r| u.union(&r.aabb()));
            assert_eq!(u, a.bounds);
            assert!(a.cell.contains_box(&a.bounds));
        }
        assert_eq!(l.cell.max[k], p);
        assert_eq!(r.cell.min[k], p);
        // each child's references stay in triangle order, so its events (sorted by
        // position and kind only) are sorted by their whole keys, strictly
        for c in [l, r] {
            assert!(c.refs.windows(2).all(|w| w[0].tri < w[1].tri));
            for parallel in [false, true] {
                let w = into_work(
                    BinNode {
                        refs: c.refs.clone(),
                        ..c
                    },
                    parallel,
                );
                for list in &w.ev {
                    assert!(list.windows(2).all(|x| x[0] < x[1]));
                    assert!(list.len() >= c.refs.len());
                }
            }
        }
    }

    /// The stride leaves at least `SAMPLE` references in the sample, doubling at each
    /// power of two up to `STRIDE`, and divides a chunk.
    #[test]
    fn strides_keep_a_full_sample() {
        for n in [
            0,
            1,
            SAMPLE,
            2 * SAMPLE - 1,
            2 * SAMPLE,
            4 * SAMPLE - 1,
            4 * SAMPLE,
            8 * SAMPLE - 1,
            8 * SAMPLE,
            100 * SAMPLE,
        ] {
            let s = stride(n);
            assert!(
                s.is_power_of_two() && s <= STRIDE && CHUNK.is_multiple_of(s),
                "{n}: {s}"
            );
            assert!(s == 1 || n / s >= SAMPLE, "{n}: {s}");
            // the largest such stride
            assert!(s == STRIDE || n / (2 * s) < SAMPLE, "{n}: {s}");
        }
        assert_eq!(stride(2 * SAMPLE), 2);
        assert_eq!(stride(8 * SAMPLE), STRIDE);
    }

    /// A node of the largest stride takes the plane of its sample where that
    /// split fits its budget, and otherwise the exact counts' plane, which fits it.
    #[test]
    fn sampled_planes_keep_the_budget() {
        let (tris, refs) = sphere(Vec3::ZERO, 380, 380);
        let n = refs.len();
        assert_eq!(stride(n), STRIDE);
        let prm = KdTreeParams::default();
        let leaf = prm.intersect_cost * n as f32;
        let node = |budget| root(&tris, &refs, budget);
        let same = |a: &Split, b: &Split| (a.axis, a.pos.to_bits()) == (b.axis, b.pos.to_bits());
        let side_counts =
            |refs: &[Ref], s: &Split, parallel| total(&chunk_sides(refs, s, parallel));
        // a roomy budget: the sample's plane, the same in parallel
        let big = node(n);
        let c = find_split(&big, &prm, leaf, true).unwrap();
        let s = c.split;
        // the exact counts it made, handed to the split: each chunk's, as it counts them
        assert_eq!(c.sides, Some(chunk_sides(&refs, &s, false)));
        assert!(same(
            &s,
            &find_split_sampled(&big, &prm, leaf, false, STRIDE).unwrap()
        ));
        assert!(same(
            &s,
            &find_split(&big, &prm, leaf, false).unwrap().split
        ));
        // never sampled: the exact counts' plane
        let never = KdTreeParams {
            sampled_from: usize::MAX,
            ..prm.clone()
        };
        let exact = find_split_sampled(&big, &prm, leaf, true, 1).unwrap();
        assert!(same(
            &exact,
            &find_split(&big, &never, leaf, true).unwrap().split
        ));
        let (l, r) = side_counts(&refs, &s, true);
        assert_eq!((l, r), side_counts(&refs, &s, false));
        // a budget just under that plane's duplicates: another plane, within it
        let tight = node(l + r - n - 1);
        let t = find_split(&tight, &prm, leaf, true).unwrap().split;
        let (tl, tr) = side_counts(&refs, &t, false);
        assert!(tl + tr - n < l + r - n, "{tl} {tr} against {l} {r}");
        assert!(same(
            &t,
            &find_split_sampled(&tight, &prm, leaf, true, 1).unwrap()
        ));
        // no budget: a plane that cuts no reference, or none
        if let Some(z) = find_split(&node(0), &prm, leaf, true).map(|c| c.split) {
            let (zl, zr) = side_counts(&refs, &z, true);
            assert_eq!(zl + zr, n);
        }
    }
}
