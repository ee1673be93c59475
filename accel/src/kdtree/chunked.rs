//! The passes over one big node's event list cut into chunks that run in parallel,
//! each giving exactly what the serial pass gives: the top levels of a build are a few
//! huge nodes, and at many threads their serial passes would be the build's critical
//! path (NOTES.md v27-v29).
//!
//! [`group_bounds`] cuts a sorted list at position-group boundaries, so a sweep can start
//! in the middle of the list with the counts of what came before; [`split_merge`] is
//! the stable two-way partition of a list, each side merged with a few new sorted keys.

use super::events::cut;
use super::work::Side;
use rayon::prelude::*;

/// How the split work of a node runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Parallelism {
    Serial,
    /// The three axes (sweeps, distributions) and the straddlers' clipping as parallel
    /// tasks.
    Tasks,
    /// As `Tasks`, with each axis' sweep, the classification and each distribution also
    /// cut into chunks of about this many events.
    Chunks(usize),
}

/// Chunk boundaries of the sorted `list` (first 0, last `list.len()`), about `len`
/// events apart, each at the start of a position group (events share a group when
/// their upper 32 bits, the position, are equal).
pub(super) fn group_bounds(list: &[u64], len: usize) -> Vec<usize> {
    let mut b = vec![0];
    let mut i = len.max(1);
    while i < list.len() {
        while i < list.len() && list[i] >> 32 == list[i - 1] >> 32 {
            i += 1;
        }
        if i < list.len() {
            b.push(i);
        }
        i += len.max(1);
    }
    b.push(list.len());
    b.dedup();
    b
}

/// The stable two-way split of the sorted `list` by `side` (events whose side is
/// [`Side::Left`] stay in `list`, [`Side::Right`] ones go to the returned list, the others
/// to neither), each side then merged with its sorted new keys (`new_l`, `new_r`; no key
/// also in `list`): the serial distribution's result, in chunks of about `len` events run
/// in parallel.
///
/// Two passes, so each event's side is looked up once (the lookups are the cost: at
/// 10^7 triangles the side array is far bigger than a core's cache): each chunk splits
/// its events, the left ones compacted in place and the right ones into a scratch list;
/// then each chunk's two runs are merged with the new keys that fall in its key range
/// and written to their places in the two outputs.
pub(super) fn split_merge(
    list: &mut Vec<u64>,
    side: impl Fn(u64) -> Side + Sync,
    new_l: &[u64],
    new_r: &[u64],
    len: usize,
) -> Vec<u64> {
    let len = len.max(1);
    let n = list.len();
    let chunks = n.div_ceil(len).max(1);
    // chunk c's key range starts at its first key (chunk 0's at the bottom)
    let firsts: Vec<u64> = (0..chunks)
        .map(|c| list.get(c * len).copied().unwrap_or(0))
        .collect();
    let share = |new: &[u64], c: usize| -> std::ops::Range<usize> {
        let at = |c: usize| match c {
            0 => 0,
            c if c >= chunks => new.len(),
            c => new.partition_point(|&x| x < firsts[c]),
        };
        at(c)..at(c + 1)
    };
    let mut rights = bytemuck::zeroed_vec::<u64>(n);
    let counts: Vec<(usize, usize)> = list
        .par_chunks_mut(len)
        .zip(rights.par_chunks_mut(len))
        .map(|(v, r)| {
            // without branches, as the serial distribution (`split::split_node`)
            let (mut wl, mut wr) = (0, 0);
            for i in 0..v.len() {
                let e = v[i];
                let sd = side(e);
                v[wl] = e;
                wl += (sd == Side::Left) as usize;
                r[wr] = e;
                wr += (sd == Side::Right) as usize;
            }
            (wl, wr)
        })
        .collect();
    let sizes = |new: &[u64], pick: fn(&(usize, usize)) -> usize| -> Vec<usize> {
        (0..chunks)
            .map(|c| counts.get(c).map_or(0, pick) + share(new, c).len())
            .collect()
    };
    let (size_l, size_r) = (sizes(new_l, |c| c.0), sizes(new_r, |c| c.1));
    let mut out_l = bytemuck::zeroed_vec::<u64>(size_l.iter().sum());
    let mut out_r = bytemuck::zeroed_vec::<u64>(size_r.iter().sum());
    let (dst_l, dst_r) = (cut(&mut out_l, &size_l), cut(&mut out_r, &size_r));
    let (kept, rights) = (&*list, &rights);
    dst_l
        .into_par_iter()
        .zip(dst_r)
        .enumerate()
        .for_each(|(c, (dl, dr))| {
            let (wl, wr) = counts.get(c).copied().unwrap_or((0, 0));
            let at = (c * len).min(n);
            merge_to(&kept[at..at + wl], &new_l[share(new_l, c)], dl);
            merge_to(&rights[at..at + wr], &new_r[share(new_r, c)], dr);
        });
    *list = out_l;
    out_r
}

/// The sorted `a` and `b` (no key in both) merged into `out` (of their total length).
fn merge_to(a: &[u64], b: &[u64], out: &mut [u64]) {
    let (mut i, mut j) = (0, 0);
    for slot in out.iter_mut() {
        if j == b.len() || (i < a.len() && a[i] < b[j]) {
            *slot = a[i];
            i += 1;
        } else {
            *slot = b[j];
            j += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn bounds_start_position_groups() {
        // positions with long runs of equal keys
        let list: Vec<u64> = (0..1000u64).map(|i| (i / 37) << 32 | i).collect();
        for len in [1, 5, 36, 37, 100, 999, 1000, 5000] {
            let b = group_bounds(&list, len);
            assert_eq!((b[0], *b.last().unwrap()), (0, list.len()));
            assert!(b.windows(2).all(|w| w[0] < w[1]));
            for &i in &b[1..b.len() - 1] {
                assert_ne!(list[i] >> 32, list[i - 1] >> 32, "len {len}, bound {i}");
            }
        }
        assert_eq!(group_bounds(&[], 4), vec![0]);
    }

    #[test]
    fn split_merge_is_partition_then_merge() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [0usize, 1, 7, 100, 3000] {
            let mut keys: Vec<u64> = (0..2 * n as u64 + 50).map(|_| rng.gen()).collect();
            keys.sort_unstable();
            keys.dedup();
            let (mut list, mut new_l, mut new_r) = (Vec::new(), Vec::new(), Vec::new());
            for k in keys {
                match rng.gen_range(0..10) {
                    0 => new_l.push(k),
                    1 => new_r.push(k),
                    _ => list.push(k),
                }
            }
            // both sides, one side only, and neither, by key
            let side = |e: u64| match e % 5 {
                0 | 1 => Side::Left,
                2 | 3 => Side::Right,
                _ => Side::Both,
            };
            let want = |s: Side, new: &[u64]| {
                let mut w: Vec<u64> = list.iter().copied().filter(|&e| side(e) == s).collect();
                w.extend_from_slice(new);
                w.sort_unstable();
                w
            };
            let (want_l, want_r) = (want(Side::Left, &new_l), want(Side::Right, &new_r));
            for len in [1, 3, 64, 10_000] {
                let mut got_l = list.clone();
                let got_r = split_merge(&mut got_l, side, &new_l, &new_r, len);
                assert_eq!(got_l, want_l, "n {n}, len {len}");
                assert_eq!(got_r, want_r, "n {n}, len {len}");
                // every event on one side, or on neither
                for all in [Side::Left, Side::Right, Side::Both] {
                    let mut got_l = list.clone();
                    let got_r = split_merge(&mut got_l, |_| all, &[], &[], len);
                    let (wl, wr) = match all {
                        Side::Left => (list.clone(), vec![]),
                        Side::Right => (vec![], list.clone()),
                        Side::Both => (vec![], vec![]),
                    };
                    assert_eq!((got_l, got_r), (wl, wr), "n {n}, len {len}, {all:?}");
                }
            }
        }
        // an empty list: only the new keys
        let mut empty = Vec::new();
        let got_r = split_merge(&mut empty, |_| Side::Left, &[1, 5], &[2], 4);
        assert_eq!((empty, got_r), (vec![1, 5], vec![2]));
    }
}
