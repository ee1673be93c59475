//! The order in which a wide node's accepted children are visited: nearest first, as
//! packed keys (entry distance's bits over the slot) sorted without data-dependent
//! branches for 2-4 children (98% of the dragon's diffuse nodes with two or more
//! accepted children, NOTES.md v34), by insertion above. The order decides only which
//! boxes are culled, never the hit: hits are totally ordered (`Hit::better_than`).

/// A child's sort key: its entry distance's bits over its slot. For distances >= 0
/// (an accepted lane's, never NaN) the keys are ordered like the distances (`-0.0` is
/// folded into `+0.0`); any other value only sorts elsewhere.
#[inline(always)]
pub fn nearest_key(dist: f32, slot: usize) -> u64 {
    ((dist + 0.0).to_bits() as u64) << 32 | slot as u64
}
#[inline(always)]
pub fn key_slot(key: u64) -> usize {
    (key & 7) as usize
}
#[inline(always)]
pub fn key_dist(key: u64) -> f32 {
    f32::from_bits((key >> 32) as u32)
}

/// Sorts `e[..k]` (2 to 8 keys) ascending.
#[inline(always)]
pub fn sort_keys(e: &mut [u64; 8], k: usize) {
    #[inline(always)]
    fn cs(e: &mut [u64; 8], a: usize, b: usize) {
        let (x, y) = (e[a], e[b]);
        e[a] = x.min(y);
        e[b] = x.max(y);
    }
    match k {
        2 => cs(e, 0, 1),
        3 => {
            cs(e, 0, 1);
            cs(e, 1, 2);
            cs(e, 0, 1);
        }
        4 => {
            cs(e, 0, 1);
            cs(e, 2, 3);
            cs(e, 0, 2);
            cs(e, 1, 3);
            cs(e, 1, 2);
        }
        _ => {
            for i in 1..k {
                let v = e[i];
                let mut j = i;
                while j > 0 && e[j - 1] > v {
                    e[j] = e[j - 1];
                    j -= 1;
                }
                e[j] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::sort_keys;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The networks and the insertion sort give the ascending order, ties and repeated
    /// keys included, for every count the traversal passes (2 to 8).
    #[test]
    fn sort_keys_sorts_every_count() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let k = rng.gen_range(2..=8);
            let mut e = [u64::MAX; 8];
            for x in &mut e[..k] {
                *x = rng.gen_range(0..6u64) << 32 | rng.gen_range(0..8u64);
            }
            let mut want = e;
            want[..k].sort_unstable();
            sort_keys(&mut e, k);
            assert_eq!(e, want, "k {k}");
        }
    }
}
