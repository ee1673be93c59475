//! Triangles with bit-identical bounding boxes, found before the BVH build (why:
//! [`BoxGroups`]): the usual mesh has none, and its boxes go to obvhs as they are.
//!
//! Groups are numbered in the order of their smallest triangle id and hold their ids
//! ascending, so group `g` sits near triangle `g` of the mesh: the flattening walks the
//! groups in tree order with the same memory locality as ungrouped triangles (a first
//! version ordered the groups by hash, which scattered every access).

use crate::geom::{Aabb, Triangles};
use crate::obvhs_tree::BoxGroups;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// The exact key of a box: its six coordinates' bits.
type Key = (u64, u64, u64);

fn key(b: &Aabb) -> Key {
    let pack = |a: f32, b: f32| (a.to_bits() as u64) << 32 | b.to_bits() as u64;
    (
        pack(b.min.x, b.min.y),
        pack(b.min.z, b.max.x),
        pack(b.max.y, b.max.z),
    )
}

/// FxHash-style mixing of the key (std's SipHash is several times slower here). The
/// partition takes the high bits, which the final multiplication mixes best.
fn hash(k: &Key) -> u64 {
    const M: u64 = 0x51_7c_c1_b7_27_22_0a_95;
    let mix = |h: u64, x: u64| (h.rotate_left(5) ^ x).wrapping_mul(M);
    mix(mix(mix(0, k.0), k.1), k.2)
}

/// One box per group of triangles with bit-identical boxes, and the groups; `None`
/// for the groups when no box repeats (then the boxes are the triangles' own).
pub(crate) fn distinct_boxes(tris: &Triangles) -> (Vec<Aabb>, Option<BoxGroups>) {
    let boxes = tris.boxes();
    match groups_of(&boxes, hash) {
        None => (boxes, None),
        Some(g) => {
            let distinct = g.start[..g.start.len() - 1]
                .par_iter()
                .map(|&s| boxes[g.ids[s as usize] as usize])
                .collect();
            (distinct, Some(g))
        }
    }
}

/// Ids per radix bucket (the partition's target; a bucket's table stays in cache).
const BUCKET: usize = 2048;

/// A bucket's repeated keys are sorted in parallel from this many on.
const PAR_SORT_FROM: usize = 1 << 15;

/// Marks a bucket-table slot whose entry is already in the bucket's repeat list.
const LISTED: u32 = 1 << 31;

/// The groups of bit-identical boxes among `boxes` (`None` if every box is distinct),
/// numbered by smallest id, ids ascending; `hash` spreads keys (any function gives the
/// same groups: keys are compared exactly). Every pass is parallel and O(n) but the
/// sorts of repeated keys: ids are partitioned by the hash's top bits into buckets of
/// about [`BUCKET`], each bucket finds its repeated hashes in a small table of its own,
/// and only those ids are sorted by exact key (in parallel where there are many: all
/// copies of one box fall in one bucket). (A concurrent hash table over all ids was
/// slower: its compare-and-swap per box serialises the cache misses; so was sorting
/// every bucket.)
fn groups_of(boxes: &[Aabb], hash: impl Fn(&Key) -> u64 + Sync) -> Option<BoxGroups> {
    let n = boxes.len();
    if n < 2 {
        return None;
    }
    assert!(n < LISTED as usize, "{n} boxes: ids must fit in 31 bits");
    let bits = (n / BUCKET).next_power_of_two().trailing_zeros().min(16);
    let buckets = 1usize << bits;
    // the top `bits` bits choose the bucket, the next 32 are the bucket's hash
    let split = |h: u64| {
        (
            h.checked_shr(64 - bits).unwrap_or(0) as usize,
            (h << bits >> 32) as u32,
        )
    };
    let chunk = n.div_ceil(rayon::current_num_threads() * 4).max(1 << 12);
    let parts = n.div_ceil(chunk);

    // radix partition: per-chunk histograms, offsets bucket-major then chunk order (so
    // ids ascend within a bucket), scatter of (bucket hash, id)
    let hashed: Vec<u64> = boxes.par_iter().map(|b| hash(&key(b))).collect();
    let hist: Vec<Vec<u32>> = hashed
        .par_chunks(chunk)
        .map(|c| {
            let mut h = vec![0u32; buckets];
            for &x in c {
                h[split(x).0] += 1;
            }
            h
        })
        .collect();
    let mut offsets = vec![vec![0u32; buckets]; parts];
    let mut bucket_len = vec![0usize; buckets];
    let mut at = 0u32;
    for b in 0..buckets {
        for c in 0..parts {
            offsets[c][b] = at;
            at += hist[c][b];
            bucket_len[b] += hist[c][b] as usize;
        }
    }
    let mut parted = vec![(0u32, 0u32); n];
    {
        let out = Scatter::new(&mut parted);
        hashed
            .par_chunks(chunk)
            .zip(offsets.par_iter_mut())
            .enumerate()
            .for_each(|(c, (hs, off))| {
                for (k, &x) in hs.iter().enumerate() {
                    let (b, h) = split(x);
                    // SAFETY: the offsets give every id its own slot
                    unsafe { out.write(off[b] as usize, (h, (c * chunk + k) as u32)) };
                    off[b] += 1;
                }
            });
    }
    drop(hashed);

    // per bucket: a group of 2+ ids gives every id but its smallest that representative
    // and its rank in the group, and the smallest the group's size
    let mut rep: Vec<u32> = (0..n as u32).into_par_iter().collect();
    let mut rank = vec![0u32; n];
    let mut size = vec![1u32; n];
    let repeated = AtomicBool::new(false);
    {
        let (rep_w, rank_w, size_w) = (
            Scatter::new(&mut rep),
            Scatter::new(&mut rank),
            Scatter::new(&mut size),
        );
        let mut slices = Vec::with_capacity(buckets);
        let mut rest = &parted[..];
        for &len in &bucket_len {
            let (s, r) = rest.split_at(len);
            slices.push(s);
            rest = r;
        }
        slices.into_par_iter().for_each_init(
            || (Vec::new(), Vec::new(), Vec::new()),
            |(table, listed, run), s| {
                // open addressing on the bucket hash; `listed`: every entry whose hash
                // another entry shares (true repeats, and 32-bit collisions)
                let tb = (2 * s.len()).next_power_of_two().trailing_zeros();
                let mask = (1usize << tb) - 1;
                table.clear();
                table.resize(mask + 1, u32::MAX);
                listed.clear();
                for (k, &(h, _)) in s.iter().enumerate() {
                    let mut j = h.checked_shr(32 - tb).unwrap_or(0) as usize & mask;
                    loop {
                        let t = table[j];
                        if t == u32::MAX {
                            table[j] = k as u32;
                            break;
                        }
                        let first = (t & !LISTED) as usize;
                        if s[first].0 == h {
                            if t & LISTED == 0 {
                                listed.push(first);
                                table[j] = t | LISTED;
                            }
                            listed.push(k);
                            break;
                        }
                        j = (j + 1) & mask;
                    }
                }
                if listed.is_empty() {
                    return;
                }
                run.clear();
                run.extend(
                    listed
                        .iter()
                        .map(|&k| (key(&boxes[s[k].1 as usize]), s[k].1)),
                );
                if run.len() >= PAR_SORT_FROM {
                    run.par_sort_unstable();
                } else {
                    run.sort_unstable();
                }
                let mut a = 0;
                while a < run.len() {
                    let b = a + run[a..].iter().take_while(|e| e.0 == run[a].0).count();
                    if b - a > 1 {
                        repeated.store(true, Relaxed);
                        let first = run[a].1 as usize;
                        // SAFETY: every id is in one bucket and one group
                        unsafe { size_w.write(first, (b - a) as u32) };
                        for (r, &(_, id)) in run[a..b].iter().enumerate().skip(1) {
                            unsafe {
                                rep_w.write(id as usize, first as u32);
                                rank_w.write(id as usize, r as u32);
                            }
                        }
                    }
                    a = b;
                }
            },
        );
    }
    drop(parted);
    if !repeated.into_inner() {
        return None;
    }

    // group numbers in id order of the representatives and each group's first slot:
    // per chunk its representatives and their triangles, a prefix over chunks, then
    // each chunk numbers its own
    let is_rep = |i: usize| rep[i] as usize == i;
    let per_chunk: Vec<(u32, u32)> = (0..parts)
        .into_par_iter()
        .map(|c| {
            let range = c * chunk..((c + 1) * chunk).min(n);
            range
                .filter(|&i| is_rep(i))
                .fold((0, 0), |(g, t), i| (g + 1, t + size[i]))
        })
        .collect();
    let mut first = Vec::with_capacity(parts);
    let (mut groups, mut slots) = (0u32, 0u32);
    for &(g, t) in &per_chunk {
        first.push((groups, slots));
        groups += g;
        slots += t;
    }
    let mut number = vec![0u32; n];
    let mut start = vec![0u32; groups as usize + 1];
    start[groups as usize] = n as u32;
    {
        let start_w = Scatter::new(&mut start);
        number
            .par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(c, num)| {
                let (mut g, mut t) = first[c];
                for (k, num) in num.iter_mut().enumerate() {
                    let i = c * chunk + k;
                    if is_rep(i) {
                        // SAFETY: group numbers are unique
                        unsafe { start_w.write(g as usize, t) };
                        *num = g;
                        g += 1;
                        t += size[i];
                    }
                }
            });
    }
    let mut ids = vec![0u32; n];
    {
        let ids_w = Scatter::new(&mut ids);
        (0..n).into_par_iter().for_each(|i| {
            let g = number[rep[i] as usize] as usize;
            // SAFETY: a group's ranks are 0..size, distinct
            unsafe { ids_w.write((start[g] + rank[i]) as usize, i as u32) };
        });
    }
    Some(BoxGroups { start, ids })
}

/// Writes by parallel tasks into one slice, each index written by one task only.
struct Scatter<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: the writers promise disjoint indices (`write`).
unsafe impl<T: Send> Sync for Scatter<'_, T> {}

impl<'a, T: Copy> Scatter<'a, T> {
    fn new(s: &'a mut [T]) -> Self {
        Scatter {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _slice: std::marker::PhantomData,
        }
    }

    /// # Safety
    /// No other task reads or writes index `i` while the slice is shared.
    unsafe fn write(&self, i: usize, v: T) {
        assert!(i < self.len);
        // SAFETY: in bounds; exclusive by the caller's promise
        unsafe { self.ptr.add(i).write(v) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{uv_sphere, Quads};
    use glam::Vec3;
    use std::collections::BTreeMap;

    /// The groups by a plain ordered map: every key's ids ascending, groups in order
    /// of their smallest id.
    fn reference(boxes: &[Aabb]) -> Option<BoxGroups> {
        let mut by_key: BTreeMap<Key, Vec<u32>> = BTreeMap::new();
        for (i, b) in boxes.iter().enumerate() {
            by_key.entry(key(b)).or_default().push(i as u32);
        }
        if by_key.len() == boxes.len() {
            return None;
        }
        let mut groups: Vec<Vec<u32>> = by_key.into_values().collect();
        groups.sort_by_key(|g| g[0]);
        let mut start = vec![0u32];
        let mut ids = Vec::new();
        for g in groups {
            ids.extend(g);
            start.push(ids.len() as u32);
        }
        Some(BoxGroups { start, ids })
    }

    fn same(a: &Option<BoxGroups>, b: &Option<BoxGroups>) -> bool {
        match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => a.start == b.start && a.ids == b.ids,
            _ => false,
        }
    }

    /// A UV sphere (a quad's two triangles often share a box), 50 coincident
    /// triangles, and an axis-aligned grid (both triangles of a quad have its box).
    fn repeating_mesh() -> Triangles {
        let sphere = uv_sphere(Vec3::ZERO, 1.0, 40, 60, Quads::Abd);
        let mut pos: Vec<[f32; 3]> = (0..sphere.len())
            .flat_map(|i| sphere.verts(i).map(|v| v.to_array()))
            .collect();
        let mut idx: Vec<[u32; 3]> = (0..sphere.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        let base = pos.len() as u32;
        pos.extend([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]]);
        idx.extend(std::iter::repeat_n([base, base + 1, base + 2], 50));
        let g = pos.len() as u32;
        for j in 0..=30 {
            for i in 0..=30 {
                pos.push([i as f32 * 0.1, j as f32 * 0.1, 2.0]);
            }
        }
        for j in 0..30 {
            for i in 0..30 {
                let a = g + j * 31 + i;
                idx.push([a, a + 1, a + 32]);
                idx.push([a, a + 32, a + 31]);
            }
        }
        Triangles::from_indexed(&pos, &idx)
    }

    #[test]
    fn groups_equal_the_ordered_map_ones() {
        let tris = repeating_mesh();
        let boxes = tris.boxes();
        let want = reference(&boxes);
        let g = want.as_ref().expect("this mesh repeats boxes");
        assert!(
            g.start.len() - 1 <= tris.len() - 49 - 900,
            "{} groups",
            g.start.len() - 1
        );
        assert!(same(&groups_of(&boxes, hash), &want));
        // every key in one probe chain: the exact key compare alone keeps groups apart
        assert!(same(&groups_of(&boxes, |_| 0), &want));
        assert!(same(
            &groups_of(&boxes, |k| hash(k) & 0xff00_0000_0000_0000),
            &want
        ));
        let (distinct, groups) = distinct_boxes(&tris);
        let groups = groups.unwrap();
        assert_eq!(distinct.len(), groups.start.len() - 1);
        for (g, d) in distinct.iter().enumerate() {
            for &id in &groups.ids[groups.start[g] as usize..groups.start[g + 1] as usize] {
                assert_eq!(key(d), key(&boxes[id as usize]));
            }
        }
    }

    #[test]
    fn distinct_boxes_give_no_groups() {
        let sphere = uv_sphere(Vec3::ZERO, 1.0, 12, 16, Quads::Abd);
        let tris = Triangles::from_indexed(
            &(0..sphere.len())
                .flat_map(|i| {
                    sphere
                        .verts(i)
                        .map(|v| (v + Vec3::splat(i as f32)).to_array())
                })
                .collect::<Vec<_>>(),
            &(0..sphere.len() as u32)
                .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
                .collect::<Vec<_>>(),
        );
        let boxes = tris.boxes();
        assert!(reference(&boxes).is_none());
        assert!(groups_of(&boxes, hash).is_none());
        assert!(groups_of(&boxes, |_| 7).is_none());
        let (d, g) = distinct_boxes(&tris);
        assert!(g.is_none() && d.len() == tris.len());
        assert!(groups_of(&boxes[..1], hash).is_none() && groups_of(&[], hash).is_none());
    }

    /// Signed zeros and NaN coordinates are keys like any other (bits, not values):
    /// `-0.0` and `+0.0` boxes stay apart, two NaN boxes of the same bits group.
    #[test]
    fn keys_are_bits() {
        let b = |x: f32| Aabb::new(Vec3::splat(x), Vec3::splat(x));
        let boxes = [b(0.0), b(-0.0), b(f32::NAN), b(0.0), b(f32::NAN), b(1.0)];
        let want = reference(&boxes);
        assert_eq!(want.as_ref().unwrap().start, vec![0, 2, 3, 5, 6]);
        assert_eq!(want.as_ref().unwrap().ids, vec![0, 3, 1, 2, 4, 5]);
        assert!(same(&groups_of(&boxes, hash), &want));
        assert!(same(&groups_of(&boxes, |_| 0), &want));
    }

    /// Coincident triangles among distinct ones: one group. With 40,000 copies among
    /// 120,000 boxes the partition runs over several chunks and 64 buckets, and the one
    /// bucket that holds every copy sorts them in parallel.
    #[test]
    fn many_copies_of_one_box() {
        for (n, every) in [(3000, 3), (120_000, 3)] {
            let mut boxes: Vec<Aabb> = (0..n)
                .map(|i| Aabb::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5)))
                .collect();
            let copy = Aabb::new(Vec3::ZERO, Vec3::ONE);
            for i in (0..n).step_by(every) {
                boxes[i] = copy;
            }
            boxes.extend(std::iter::repeat_n(copy, n / 3));
            let want = reference(&boxes);
            let g = want.as_ref().unwrap();
            assert_eq!(g.start[1] - g.start[0], (2 * n / 3) as u32);
            assert!(same(&groups_of(&boxes, hash), &want));
        }
    }

    /// Random repeats among 300,000 boxes (256 buckets): hashes that keep only their top
    /// bits leave buckets empty, crowd others and make bucket hashes collide; the groups
    /// stay the exact ones.
    #[test]
    fn random_repeats_under_weak_hashes() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let distinct: Vec<Aabb> = (0..200_000)
            .map(|i| {
                Aabb::new(
                    Vec3::splat(i as f32),
                    Vec3::splat(i as f32 + rng.gen::<f32>()),
                )
            })
            .collect();
        let boxes: Vec<Aabb> = (0..300_000)
            .map(|_| distinct[rng.gen_range(0..distinct.len())])
            .collect();
        let want = reference(&boxes);
        assert!(want.is_some());
        for h in [
            hash as fn(&Key) -> u64,
            |k| hash(k) >> 40,
            |k| hash(k) & 0xff00_0000_0000_0000,
            |k| hash(k) & 0xffff_ffff_0000_0000,
        ] {
            assert!(same(&groups_of(&boxes, h), &want));
        }
    }
}
