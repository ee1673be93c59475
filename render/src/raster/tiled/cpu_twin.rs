//! CPU twins of the bin and coarse stages of `gpu-raster-tiled` (tiled_bin.wgsl,
//! tiled_coarse.wgsl): from the setup stage's screen triangles they compute the same
//! lists, in the same layout, with the same rules: a screen triangle goes into every
//! bin its pixel rectangle touches (`rect / BIN_SIZE`) and, within a bin, into every
//! tile its rectangle touches (`rect / TILE_SIZE`, clamped to the bin): conservative
//! rectangle tests, no edge tests. Each list is in screen-triangle order: the GPU's
//! counting sorts (count, scan, fill over batches in order) keep that order without
//! atomics, and so do these.

use super::layout::{FrameLayout, ScreenRec};
use super::lists::{BinLists, StageLists, TileLists};

/// Exclusive prefix sum in place; returns the total.
fn exclusive_scan(v: &mut [u32]) -> u32 {
    let mut sum = 0u32;
    for x in v.iter_mut() {
        let c = *x;
        *x = sum;
        sum += c;
    }
    sum
}

/// The bin raster (`bin_count`, the scan, `bin_starts`, `bin_fill`) on the CPU.
pub fn bin_lists(layout: &FrameLayout, screen: &[ScreenRec]) -> BinLists {
    let l = layout;
    let bin_size = l.params.bin_size;
    let mut counts = vec![0u32; l.matrix_len as usize];
    let mut per_bin: Vec<Vec<u32>> = vec![Vec::new(); l.n_bins as usize];
    for (s, rec) in screen.iter().enumerate() {
        let batch = s as u32 / l.batch;
        let [x0, y0, x1, y1] = rec.rect().map(|c| c / bin_size);
        for by in y0..=y1 {
            for bx in x0..=x1 {
                let b = l.bin_index(bx, by);
                counts[l.matrix_index(b, batch) as usize] += 1;
                per_bin[b as usize].push(s as u32);
            }
        }
    }
    // the matrix as bin_fill leaves it: each segment's start (the scan) plus its count
    let mut matrix = counts.clone();
    exclusive_scan(&mut matrix);
    for (m, c) in matrix.iter_mut().zip(&counts) {
        *m += c;
    }
    let mut start: Vec<u32> = per_bin.iter().map(|v| v.len() as u32).collect();
    start.push(0);
    exclusive_scan(&mut start);
    BinLists {
        matrix,
        start,
        list: per_bin.concat(),
    }
}

/// The coarse raster (`coarse_batches`, its scan, `coarse_count`, the scan,
/// `coarse_fill`) on the CPU, from the bin lists `bins`.
pub fn tile_lists(layout: &FrameLayout, screen: &[ScreenRec], bins: &BinLists) -> TileLists {
    let l = layout;
    let p = &l.params;
    let (along, count, chunk) = (p.tiles_along_bin(), p.bin_tiles(), p.coarse_batch());
    // batches per bin, scanned into each bin's first batch
    let mut batch_base: Vec<u32> = (0..l.n_bins)
        .map(|b| (bins.bin(b).len() as u32).div_ceil(chunk))
        .collect();
    batch_base.push(0);
    exclusive_scan(&mut batch_base);
    // segments[(bin's first batch + k) * count + t]: batch k's triangles on tile t
    let total_batches = batch_base[l.n_bins as usize] as usize;
    let mut segments: Vec<Vec<u32>> = vec![Vec::new(); total_batches * count as usize];
    for b in 0..l.n_bins {
        let base = batch_base[b as usize];
        // the bin's tiles, in tile coordinates
        let t0 = [(b % l.bins_x) * along, (b / l.bins_x) * along];
        for (k, batch) in bins.bin(b).chunks(chunk as usize).enumerate() {
            for &s in batch {
                let r = screen[s as usize].rect().map(|c| c / p.tile_size);
                // clamped to the bin, in the bin's tile coordinates (u32 as in WGSL)
                let lo = [r[0].max(t0[0]) - t0[0], r[1].max(t0[1]) - t0[1]];
                let hi = [
                    r[2].min(t0[0] + along - 1).wrapping_sub(t0[0]),
                    r[3].min(t0[1] + along - 1).wrapping_sub(t0[1]),
                ];
                for ty in lo[1]..=hi[1] {
                    for tx in lo[0]..=hi[0] {
                        let t = ty * along + tx;
                        segments[((base as usize + k) * count as usize) + t as usize].push(s);
                    }
                }
            }
        }
    }
    // The count matrix: bin b's entries from base_b * count, entry (tile t, batch k)
    // at t * batches_b + k; its exclusive scan places the segments, and the list is
    // the segments in matrix order.
    let mut cmatrix = vec![0u32; l.cmatrix_len as usize];
    let mut order = Vec::with_capacity(segments.len());
    for b in 0..l.n_bins as usize {
        let (base, next) = (batch_base[b] as usize, batch_base[b + 1] as usize);
        let batches = next - base;
        for t in 0..count as usize {
            for k in 0..batches {
                let seg = (base + k) * count as usize + t;
                cmatrix[base * count as usize + t * batches + k] = segments[seg].len() as u32;
                order.push(seg);
            }
        }
    }
    exclusive_scan(&mut cmatrix);
    let list = order
        .into_iter()
        .flat_map(|seg| segments[seg].iter().copied())
        .collect();
    TileLists {
        batch_base,
        cmatrix,
        list,
    }
}

/// Both twins from the setup stage's `screen` triangles.
pub fn stage_lists(layout: &FrameLayout, screen: &[ScreenRec]) -> StageLists {
    let bins = bin_lists(layout, screen);
    let tiles = tile_lists(layout, screen, &bins);
    StageLists {
        layout: *layout,
        screen: screen.to_vec(),
        bins,
        tiles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::tiled::params::{Capacities, TiledParams};

    fn rec(x0: u32, y0: u32, x1: u32, y1: u32) -> ScreenRec {
        ScreenRec {
            rect_lo: x0 | y0 << 16,
            rect_hi: x1 | y1 << 16,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    /// 64 x 40 px: 2 x 2 bins of 32 px, each 4 x 4 tiles of 8 px.
    fn layout(n: u32) -> FrameLayout {
        let p = TiledParams {
            bin_size: 32,
            tile_size: 8,
        };
        let caps = Capacities {
            screen: n,
            bin: 4 * n,
            tile: 16 * n,
        };
        FrameLayout::new(&p, (64, 40), n, caps, false).unwrap()
    }

    #[test]
    fn rectangles_go_to_the_bins_and_tiles_they_touch() {
        let screen = [rec(0, 0, 5, 5), rec(30, 0, 33, 9), rec(10, 33, 63, 39)];
        let l = layout(3);
        let t = stage_lists(&l, &screen);
        assert_eq!(t.bins.bin(0), [0, 1]);
        assert_eq!(t.bins.bin(1), [1]);
        assert_eq!(t.bins.bin(2), [2]);
        assert_eq!(t.bins.bin(3), [2]);
        assert_eq!(t.bins.start, [0, 2, 3, 4, 5]);
        // one batch of 16 triangles: matrix entry per bin, ends of its segment
        assert_eq!(l.n_batches, 1);
        assert_eq!(t.bins.matrix, [2, 3, 4, 5, 5]);
        let tile = |b: u32, tx: u32, ty: u32| t.tiles.tile(&l, b, ty * 4 + tx).to_vec();
        assert_eq!(tile(0, 0, 0), [0]);
        assert_eq!(tile(0, 3, 0), [1]);
        assert_eq!(tile(0, 3, 1), [1]);
        assert_eq!(tile(1, 0, 0), [1]);
        assert_eq!(tile(1, 0, 1), [1]);
        assert!(tile(1, 1, 0).is_empty());
        // the bottom strip: tile rows 4 of the image, the bins' row 0; tiles 1..3 and 0..3
        for tx in 0..4 {
            assert_eq!(tile(2, tx, 0).is_empty(), tx == 0, "bin 2 tile {tx}");
            assert_eq!(tile(3, tx, 0), [2]);
            assert!(tile(3, tx, 1).is_empty());
        }
        assert_eq!(t.tiles.batch_base, [0, 1, 2, 3, 4]);
        assert_eq!(t.tiles.list.len(), 3 + 2 + 3 + 4);
        assert_eq!(*t.tiles.cmatrix.last().unwrap(), 12);
    }

    #[test]
    fn long_bin_lists_cut_into_coarse_batches_keep_triangle_order() {
        // 600 triangles in bin 3 (one tile each, cycling over the 4 tiles of its only
        // row in the image), more than two coarse batches of 256, and bin-raster
        // batches of 16
        let n = 600;
        let screen: Vec<ScreenRec> = (0..n)
            .map(|i| {
                let x = 32 + 8 * (i % 4);
                rec(x, 32, x + 7, 39)
            })
            .collect();
        let l = layout(n);
        assert_eq!(l.params.coarse_batch(), 256);
        let t = stage_lists(&l, &screen);
        assert_eq!(t.bins.bin(3), (0..n).collect::<Vec<_>>());
        assert_eq!(t.tiles.batch_base, [0, 0, 0, 0, 3]);
        for tx in 0..4 {
            let want: Vec<u32> = (0..n).filter(|i| i % 4 == tx).collect();
            assert_eq!(t.tiles.tile(&l, 3, tx), want);
        }
        // bin 3's segments (its first batch is 0): 16 tiles x 3 batches, the (tile,
        // batch) entries in order
        let seg = |tx: u32, k: u32| t.tiles.cmatrix[(tx * 3 + k) as usize];
        assert_eq!(seg(0, 0), 0);
        assert_eq!(seg(0, 1), 64);
        assert_eq!(seg(0, 2), 128);
        assert_eq!(seg(1, 0), 150);
        assert_eq!(t.bins.matrix[(3 * l.n_batches) as usize], 16);
    }
}
