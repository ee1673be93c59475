//! The build's events and their packed `u64` key.
//!
//! Per axis, every reference box gives a *start* and an *end* event at its minimum and
//! maximum on that axis, or one *planar* event when it is flat there. An event is one
//! `u64`:
//!
//! ```text
//!  63                  32 31  30 29                        0
//! +----------------------+------+---------------------------+
//! | position (ord bits)  | kind |       triangle id         |
//! +----------------------+------+---------------------------+
//! ```
//!
//! - bits 32..64: the position, an `f32` mapped by [`ord_bits`] to a `u32` whose
//!   unsigned order is the float order (positives get the sign bit set, negatives have
//!   every bit inverted; `-0.0` is first folded into `+0.0`, so the two are one
//!   position). [`from_ord`] maps it back.
//! - bits 30..32: the kind, [`END`] 0 < [`PLANAR`] 1 < [`START`] 2.
//! - bits 0..30: the triangle id ([`TRI_BITS`] bits, so at most 2^30 triangles:
//!   [`super::MAX_TRIANGLES`]).
//!
//! So sorting the keys as integers sorts the events by position (the SAH sweep takes
//! the events at one position as one group; a box's start comes before its end, which
//! the one-pass classification of a split relies on), then end < planar < start, then
//! triangle id (one fixed order, so the build is deterministic).

use crate::geom::Aabb;
use rayon::prelude::*;

pub(super) const TRI_BITS: u32 = 30;
pub(super) const TRI_MASK: u64 = (1 << TRI_BITS) - 1;
pub(super) const END: u64 = 0;
pub(super) const PLANAR: u64 = 1;
pub(super) const START: u64 = 2;

#[inline(always)]
pub(super) fn ord_bits(x: f32) -> u32 {
    let b = (x + 0.0).to_bits(); // -0.0 becomes +0.0: one position, one group
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}
#[inline(always)]
pub(super) fn from_ord(o: u32) -> f32 {
    f32::from_bits(if o & 0x8000_0000 != 0 {
        o & 0x7fff_ffff
    } else {
        !o
    })
}
#[inline(always)]
pub(super) fn event(pos: f32, kind: u64, tri: u32) -> u64 {
    ((ord_bits(pos) as u64) << 32) | (kind << TRI_BITS) | tri as u64
}
#[inline(always)]
pub(super) fn ev_pos(e: u64) -> f32 {
    from_ord((e >> 32) as u32)
}
#[inline(always)]
pub(super) fn ev_kind(e: u64) -> u64 {
    (e >> TRI_BITS) & 3
}
#[inline(always)]
pub(super) fn ev_tri(e: u64) -> usize {
    (e & TRI_MASK) as usize
}

pub(super) type Events = [Vec<u64>; 3];

pub(super) fn push_events(b: &Aabb, tri: u32, ev: &mut Events) {
    for (k, list) in ev.iter_mut().enumerate() {
        push_axis_events(list, b.min[k], b.max[k], tri);
    }
}

/// The events of a box from `lo` to `hi` on one axis: one planar event, or a start and
/// an end.
#[inline(always)]
fn box_events(lo: f32, hi: f32, tri: u32) -> (u64, Option<u64>) {
    if lo == hi {
        (event(lo, PLANAR, tri), None)
    } else {
        (event(lo, START, tri), Some(event(hi, END, tri)))
    }
}

/// The events of box `b` on axis `k` ([`box_events`]).
#[inline(always)]
pub(super) fn axis_events(b: &Aabb, k: usize, tri: u32) -> impl Iterator<Item = u64> {
    let (first, second) = box_events(b.min[k], b.max[k], tri);
    std::iter::once(first).chain(second)
}

/// Appends the events of a box from `lo` to `hi` on one axis to `list` ([`box_events`];
/// pushed, not `extend`ed from [`axis_events`], which checks the capacity per event).
#[inline(always)]
pub(super) fn push_axis_events(list: &mut Vec<u64>, lo: f32, hi: f32, tri: u32) {
    let (first, second) = box_events(lo, hi, tri);
    list.push(first);
    if let Some(e) = second {
        list.push(e);
    }
}

/// Merges the sorted `b` into the sorted `v`, from the back, in place.
pub(super) fn merge_into(v: &mut Vec<u64>, b: &[u64]) {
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

/// The root's sorted events on axis `k` (triangle `i`'s box is `boxes[i]`): written in
/// parallel, each chunk of boxes into its own part of the list (counted first: a
/// collect of unknown length gathers pieces and copies them, twice the time), then
/// sorted by their upper bits (position and kind) with a stable radix sort: the list is
/// written in triangle order, and a triangle has at most one event of a kind per axis,
/// so events equal there are already in triangle order, and the result is the list
/// sorted by the whole key.
pub(super) fn root_events(boxes: &[Aabb], k: usize) -> Vec<u64> {
    const CHUNK: usize = 1 << 15;
    let chunks = boxes.par_chunks(CHUNK);
    let counts: Vec<usize> = chunks
        .clone()
        .map(|c| c.iter().map(|b| 1 + (b.min[k] != b.max[k]) as usize).sum())
        .collect();
    let mut list = vec![0u64; counts.iter().sum()];
    cut(&mut list, &counts)
        .into_par_iter()
        .zip(chunks.enumerate())
        .for_each(|(part, (ci, chunk))| {
            let evs = chunk
                .iter()
                .enumerate()
                .flat_map(|(i, b)| axis_events(b, k, (ci * CHUNK + i) as u32));
            for (slot, e) in part.iter_mut().zip(evs) {
                *slot = e;
            }
        });
    radix_sort_from_bit(&mut list, TRI_BITS);
    list
}

/// `out` cut into consecutive slices of the given sizes (for parallel writers).
pub(super) fn cut<'a, T>(mut out: &'a mut [T], sizes: &[usize]) -> Vec<&'a mut [T]> {
    let mut parts = Vec::with_capacity(sizes.len());
    for &k in sizes {
        let (part, rest) = out.split_at_mut(k);
        parts.push(part);
        out = rest;
    }
    parts
}

/// Sorts `list` by its bits from `lo` up, stably (keys equal there keep their order):
/// parallel LSD radix passes of at most 12 bits (three for an event's 34 bits of
/// position and kind), each a histogram per chunk, then every chunk scattering its keys
/// to their places; a digit that every key shares is skipped. Lists of up to about
/// 2^15 keys are one chunk. Lists under 2^12 keys are sorted by the standard library's
/// stable sort. For the root's lists and the biggest node lists ([`bucket_sort`] takes
/// the others). It needs a second buffer of the list's length (at the root of a
/// 10^7-triangle build, 160 MB an axis for the sort's duration).
pub(super) fn radix_sort_from_bit(list: &mut Vec<u64>, lo: u32) {
    debug_assert!(lo < 64);
    let n = list.len();
    if n < 1 << 12 {
        list.sort_by_key(|&e| e >> lo);
        return;
    }
    let chunk = (n / (4 * rayon::current_num_threads())).max(1 << 14);
    let chunks = n.div_ceil(chunk);
    let mut buf = bytemuck::zeroed_vec::<u64>(n);
    let passes = (64 - lo).div_ceil(12);
    let mut shift = lo;
    for p in 0..passes {
        let bits = (64 - shift).div_ceil(passes - p);
        let (buckets, mask) = (1usize << bits, (1u64 << bits) - 1);
        let digit = |e: u64| ((e >> shift) & mask) as usize;
        let hist: Vec<Vec<usize>> = list
            .par_chunks(chunk)
            .map(|c| {
                let mut h = vec![0usize; buckets];
                for &e in c {
                    h[digit(e)] += 1;
                }
                h
            })
            .collect();
        let total = |b: usize| hist.iter().map(|h| h[b]).sum::<usize>();
        if (0..buckets).any(|b| total(b) == n) {
            shift += bits;
            continue;
        }
        // chunk c's first slot for digit b: every key of a lower digit, then the keys of
        // digit b in earlier chunks
        let mut at = vec![vec![0usize; buckets]; chunks];
        let mut sum = 0;
        for b in 0..buckets {
            for c in 0..chunks {
                at[c][b] = sum;
                sum += hist[c][b];
            }
        }
        let out = Slots(buf.as_mut_ptr());
        list.par_chunks(chunk).zip(at).for_each(|(c, mut at)| {
            let out = &out;
            for &e in c {
                let d = digit(e);
                // SAFETY: the slots `at` hands out are disjoint across chunks and digits
                // (prefix sums of the counts) and lie below `n`, the length of `buf`.
                unsafe { out.0.add(at[d]).write(e) };
                at[d] += 1;
            }
        });
        std::mem::swap(list, &mut buf);
        shift += bits;
    }
}

/// Sorts the distinct event keys `list`, whose positions are finite (the builder's
/// boxes are) and lie in `lo..=hi` (keys outside are only slower), by their whole key:
/// one counting pass over `n / 4` buckets evenly spaced over the range, each key
/// scattered to its bucket, then each bucket sorted (an insertion sort for the few keys
/// a bucket mostly has). A position's bucket never decreases with it (a difference, a
/// product and a saturating cast, each monotone), so the buckets in order are the keys
/// in order. For a node's lists (thousands to a few hundred thousand keys, in cache):
/// one scatter where the radix sort takes three. The biggest lists still get
/// [`radix_sort_from_bit`], which runs in parallel.
pub(super) fn bucket_sort(list: &mut Vec<u64>, lo: f32, hi: f32) {
    let n = list.len();
    if n < 1 << 10 {
        list.sort_unstable();
        return;
    }
    if n > 1 << 18 {
        radix_sort_from_bit(list, TRI_BITS);
        return;
    }
    debug_assert!(list.iter().all(|&e| ev_pos(e).is_finite()));
    let buckets = n / 4;
    let (lo, width) = (lo as f64, hi as f64 - lo as f64);
    // (a range of zero width, or a NaN one: every key in bucket 0, sorted there)
    let scale = if width > 0.0 {
        buckets as f64 / width
    } else {
        0.0
    };
    let bucket = |e: u64| (((ev_pos(e) as f64 - lo) * scale) as usize).min(buckets - 1);
    // each bucket's first slot, from a count per bucket
    let mut at = vec![0u32; buckets + 1];
    for &e in list.iter() {
        at[bucket(e) + 1] += 1;
    }
    for b in 0..buckets {
        at[b + 1] += at[b];
    }
    let mut out = bytemuck::zeroed_vec::<u64>(n);
    let mut next = at.clone();
    for &e in list.iter() {
        let b = bucket(e);
        out[next[b] as usize] = e;
        next[b] += 1;
    }
    for b in at.windows(2) {
        let part = &mut out[b[0] as usize..b[1] as usize];
        if part.len() > 16 {
            part.sort_unstable();
            continue;
        }
        for i in 1..part.len() {
            let (e, mut j) = (part[i], i);
            while j > 0 && part[j - 1] > e {
                part[j] = part[j - 1];
                j -= 1;
            }
            part[j] = e;
        }
    }
    *list = out;
}

/// The output of a radix pass, written by parallel chunks at disjoint indices.
struct Slots(*mut u64);
// SAFETY: see `radix_sort_from_bit`: every index is written by one task only.
unsafe impl Sync for Slots {}
