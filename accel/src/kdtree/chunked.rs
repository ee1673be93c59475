//! The passes over one big node's event list cut into chunks that run in parallel,
//! each giving exactly what the serial pass gives: the top levels of a build are a few
//! huge nodes, and at many threads their serial passes would be the build's critical
//! path (NOTES.md v27-v29).
//!
//! [`group_bounds`] cuts a sorted list at position-group boundaries, so a sweep can start
//! in the middle of the list with the counts of what came before; [`filter_merge`] is
//! the stable partition of a list merged with a few new sorted keys.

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

/// The keys of the sorted `list` that `keep` accepts, merged with the sorted `new`
/// (no key in both), in chunks of about `len` events run in parallel: the same list as
/// a stable filter followed by a merge.
pub(super) fn filter_merge(
    list: &[u64],
    keep: impl Fn(u64) -> bool + Sync,
    new: &[u64],
    len: usize,
) -> Vec<u64> {
    let len = len.max(1);
    let chunks = list.len().div_ceil(len).max(1);
    // chunk c holds list[c*len..] and the new keys below the next chunk's first key
    let new_at = |c: usize| -> usize {
        if c == 0 {
            0
        } else if c >= chunks {
            new.len()
        } else {
            new.partition_point(|&x| x < list[c * len])
        }
    };
    let part = |c: usize| &list[(c * len).min(list.len())..((c + 1) * len).min(list.len())];
    let counts: Vec<usize> = (0..chunks)
        .into_par_iter()
        .map(|c| part(c).iter().filter(|&&e| keep(e)).count() + new_at(c + 1) - new_at(c))
        .collect();
    let mut out = vec![0u64; counts.iter().sum()];
    let mut slices = Vec::with_capacity(chunks);
    let mut rest = out.as_mut_slice();
    for &n in &counts {
        let (s, r) = rest.split_at_mut(n);
        slices.push(s);
        rest = r;
    }
    slices.into_par_iter().enumerate().for_each(|(c, dst)| {
        let mut a = part(c).iter().copied().filter(|&e| keep(e)).peekable();
        let mut b = new[new_at(c)..new_at(c + 1)].iter().copied().peekable();
        for slot in dst.iter_mut() {
            *slot = match (a.peek(), b.peek()) {
                (Some(&x), Some(&y)) if y < x => b.next().unwrap(),
                (Some(_), _) => a.next().unwrap(),
                _ => b.next().unwrap(),
            };
        }
    });
    out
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
    fn filter_merge_is_filter_then_merge() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [0usize, 1, 7, 100, 3000] {
            let mut keys: Vec<u64> = (0..2 * n as u64 + 50).map(|_| rng.gen()).collect();
            keys.sort_unstable();
            keys.dedup();
            let (mut list, mut new) = (Vec::new(), Vec::new());
            for k in keys {
                if rng.gen_bool(0.8) {
                    list.push(k)
                } else {
                    new.push(k)
                }
            }
            let keep = |e: u64| e % 3 != 0;
            let mut want: Vec<u64> = list.iter().copied().filter(|&e| keep(e)).collect();
            want.extend_from_slice(&new);
            want.sort_unstable();
            for len in [1, 3, 64, 10_000] {
                assert_eq!(
                    filter_merge(&list, keep, &new, len),
                    want,
                    "n {n}, len {len}"
                );
            }
        }
    }
}
