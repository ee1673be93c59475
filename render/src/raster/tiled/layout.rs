//! The sizes of one `gpu-raster-tiled` frame: [`FrameLayout`] holds every count and
//! buffer size a frame needs (bins, tiles, bin-raster batches, the two count matrices,
//! the queues), computed from the parameters, the image size, the triangle count and
//! the queue capacities, without a GPU. Also the data the stages share with the Rust
//! side: the uniform ([`TiledUniform`]), a screen triangle ([`ScreenRec`]) and the
//! slots of the status buffer.

use super::params::{Capacities, TiledParams};
use crate::gpu::status;
use crate::raster::gpu_triangle::RasterParams;
use anyhow::{bail, Result};

// Status slots (tiled_common.wgsl). The first three are the exact totals of the queues.
pub(crate) const ST_SCREEN: usize = 0;
pub(crate) const ST_BIN: usize = 1;
pub(crate) const ST_TILE: usize = 2;
pub(crate) const ST_CULLED: usize = 3;
pub(crate) const ST_CLIPPED_AWAY: usize = 4;
pub(crate) const ST_CLIPPED_PARTLY: usize = 5;
pub(crate) const ST_FRAGMENTS: usize = 6;
pub(crate) const ST_FALLBACKS: usize = 7;
pub(crate) const ST_COVERED: usize = 8;
pub(crate) const ST_CUT: usize = status::TILED_LOOP_CUT.index as usize;
pub(crate) const ST_BATCHES: usize = 10;
pub(crate) const ST_BACK_CULLED: usize = 11;
/// Entries of the status buffer.
pub const STATUS_SLOTS: usize = 16;

/// Bytes of one screen triangle ([`ScreenRec`], `Rec` of tiled_common.wgsl).
pub const REC_BYTES: u64 = 80;
/// The (bin, batch) count matrix is kept under this many entries by the batch size.
const MATRIX_ENTRIES: u64 = 1 << 22;
/// Smallest batch of screen triangles per bin-raster invocation.
const MIN_BATCH: u32 = 16;

/// One screen triangle as the setup stage writes it (`Rec` in tiled_common.wgsl), 80
/// bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ScreenRec {
    /// Edge k (opposite vertex k): canonical first endpoint a (xy) and b - a (zw).
    pub e: [[f32; 4]; 3],
    pub inv_w: [f32; 3],
    /// The triangle's id.
    pub id: u32,
    /// Bit k: edge k has sign -1; bit 3 + k: edge k owns samples exactly on it.
    pub flags: u32,
    /// Inclusive pixel rectangle: x0 | y0 << 16, x1 | y1 << 16.
    pub rect_lo: u32,
    pub rect_hi: u32,
    pub pad: u32,
}

impl ScreenRec {
    /// The inclusive pixel rectangle `[x0, y0, x1, y1]` (`rec_rect`).
    pub fn rect(&self) -> [u32; 4] {
        [
            self.rect_lo & 0xffff,
            self.rect_lo >> 16,
            self.rect_hi & 0xffff,
            self.rect_hi >> 16,
        ]
    }
}

/// The uniform of every stage (`TiledUniform` in tiled_common.wgsl), 192 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct TiledUniform {
    pub raster: RasterParams,
    pub bins_x: u32,
    pub bins_y: u32,
    pub tiles_x: u32,
    pub tiles_y: u32,
    pub cap_screen: u32,
    pub cap_bin: u32,
    pub cap_tile: u32,
    pub batch: u32,
    pub n_batches: u32,
    pub n_bins: u32,
    pub n_tiles: u32,
    pub cap_batches: u32,
}

/// Every size and count of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameLayout {
    pub params: TiledParams,
    pub width: u32,
    pub height: u32,
    /// Triangles of the scene (one setup invocation each).
    pub n_tris: u32,
    /// The queue capacities the frame is sized for (the first guess raised to the
    /// floors of the image size where it still was a guess).
    pub caps: Capacities,
    pub bins_x: u32,
    pub bins_y: u32,
    pub n_bins: u32,
    /// Tiles over the image (one fine-raster workgroup each).
    pub tiles_x: u32,
    pub tiles_y: u32,
    pub n_tiles: u32,
    /// Screen triangles per bin-raster invocation, and the number of such batches over
    /// the screen-triangle capacity.
    pub batch: u32,
    pub n_batches: u32,
    /// Entries of the (bin, batch) count matrix, bin-major, and one for the total.
    pub matrix_len: u32,
    /// Coarse-raster workgroups the bin lists can need at most: a bin's list in
    /// batches of `coarse_batch`, at most one partial batch per bin.
    pub cap_batches: u32,
    /// Entries of the (bin, tile of the bin, batch) count matrix and one for the total.
    pub cmatrix_len: u32,
}

impl FrameLayout {
    /// The layout of a `width` x `height` frame of `n_tris` triangles with queue
    /// capacities `caps`; when `guessed_caps` (the capacities are still the first guess)
    /// the bin and tile capacities get floors from the image size (a few large
    /// triangles make long lists).
    pub fn new(
        params: &TiledParams,
        (width, height): (u32, u32),
        n_tris: u32,
        caps: Capacities,
        guessed_caps: bool,
    ) -> Result<FrameLayout> {
        let (w, h) = (width, height);
        if w > 0xffff || h > 0xffff {
            bail!("gpu-raster-tiled: {w}x{h} is larger than the 65535 px the packed pixel rectangles hold");
        }
        let p = params;
        let (bins_x, bins_y) = (w.div_ceil(p.bin_size), h.div_ceil(p.bin_size));
        let (tiles_x, tiles_y) = (w.div_ceil(p.tile_size), h.div_ceil(p.tile_size));
        let n_bins = bins_x * bins_y;
        let n_tiles = tiles_x * tiles_y;
        let mut caps = caps;
        if guessed_caps {
            caps.bin = caps.bin.max(n_bins.saturating_mul(4));
            caps.tile = caps.tile.max(n_tiles.saturating_mul(2));
        }
        let batch = (caps.screen as u64 * n_bins as u64)
            .div_ceil(MATRIX_ENTRIES)
            .max(MIN_BATCH as u64) as u32;
        let n_batches = caps.screen.div_ceil(batch);
        let matrix_len = n_bins as u64 * n_batches as u64 + 1;
        if matrix_len > u32::MAX as u64 {
            bail!("gpu-raster-tiled: the bin count matrix would have {matrix_len} entries");
        }
        let cap_batches = caps.bin.div_ceil(p.coarse_batch()) + n_bins;
        let cmatrix_len = cap_batches as u64 * p.bin_tiles() as u64 + 1;
        if cmatrix_len > u32::MAX as u64 {
            bail!("gpu-raster-tiled: the tile count matrix would have {cmatrix_len} entries");
        }
        Ok(FrameLayout {
            params: *p,
            width: w,
            height: h,
            n_tris,
            caps,
            bins_x,
            bins_y,
            n_bins,
            tiles_x,
            tiles_y,
            n_tiles,
            batch,
            n_batches,
            matrix_len: matrix_len as u32,
            cap_batches,
            cmatrix_len: cmatrix_len as u32,
        })
    }

    /// The uniform of this frame for a camera's `raster` parameters.
    pub(crate) fn uniform(&self, raster: RasterParams) -> TiledUniform {
        TiledUniform {
            raster,
            bins_x: self.bins_x,
            bins_y: self.bins_y,
            tiles_x: self.tiles_x,
            tiles_y: self.tiles_y,
            cap_screen: self.caps.screen,
            cap_bin: self.caps.bin,
            cap_tile: self.caps.tile,
            batch: self.batch,
            n_batches: self.n_batches,
            n_bins: self.n_bins,
            n_tiles: self.n_tiles,
            cap_batches: self.cap_batches,
        }
    }

    /// Entries of the piece counts (one per triangle and a last 0), scanned into the
    /// screen triangles' offsets.
    pub fn piece_len(&self) -> u32 {
        self.n_tris + 1
    }
    pub fn piece_offset_bytes(&self) -> u64 {
        self.piece_len() as u64 * 4
    }
    pub fn screen_bytes(&self) -> u64 {
        self.caps.screen as u64 * REC_BYTES
    }
    pub fn matrix_bytes(&self) -> u64 {
        self.matrix_len as u64 * 4
    }
    /// `bin_start` (the coarse stage's `batch_base` too): one entry per bin and one.
    pub fn per_bin_bytes(&self) -> u64 {
        (self.n_bins as u64 + 1) * 4
    }
    pub fn bin_list_bytes(&self) -> u64 {
        self.caps.bin as u64 * 4
    }
    pub fn cmatrix_bytes(&self) -> u64 {
        self.cmatrix_len as u64 * 4
    }
    pub fn tile_list_bytes(&self) -> u64 {
        self.caps.tile as u64 * 4
    }
    /// The hit buffer: (prim, t, u, v) per pixel.
    pub fn hits_bytes(&self) -> u64 {
        self.width as u64 * self.height as u64 * 16
    }
    /// Bytes of the frame's buffers (queues, matrices, per-bin arrays, hits), as
    /// `TiledRenderer::frame_bytes` reports them (before the buffers' own rounding).
    pub fn buffer_sizes(&self) -> [u64; 8] {
        [
            self.screen_bytes(),
            self.matrix_bytes(),
            self.per_bin_bytes(),
            self.bin_list_bytes(),
            self.per_bin_bytes(),
            self.cmatrix_bytes(),
            self.tile_list_bytes(),
            self.hits_bytes(),
        ]
    }

    /// The bin of pixel bin coordinates `(bx, by)`.
    pub fn bin_index(&self, bx: u32, by: u32) -> u32 {
        by * self.bins_x + bx
    }
    /// The (bin, batch) entry of the bin count matrix (`walk_batch`).
    pub fn matrix_index(&self, bin: u32, batch: u32) -> u32 {
        bin * self.n_batches + batch
    }
    /// The bin and the tile of the bin (`(ty * BIN_TILES + tx)` inside it) that hold
    /// image tile `(tx, ty)` (as the fine raster finds its list).
    pub fn tile_of_bin(&self, tx: u32, ty: u32) -> (u32, u32) {
        let bt = self.params.tiles_along_bin();
        (self.bin_index(tx / bt, ty / bt), (ty % bt) * bt + tx % bt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn caps(screen: u32, bin: u32, tile: u32) -> Capacities {
        Capacities { screen, bin, tile }
    }

    #[test]
    fn mirrors_of_the_wgsl_structs_have_their_sizes() {
        assert_eq!(std::mem::size_of::<ScreenRec>() as u64, REC_BYTES);
        assert_eq!(std::mem::size_of::<TiledUniform>(), 192);
    }

    #[test]
    fn counts_of_a_small_frame() {
        let p = TiledParams::default();
        let l = FrameLayout::new(&p, (160, 120), 1000, caps(1189, 2378, 4756), false).unwrap();
        assert_eq!((l.bins_x, l.bins_y, l.n_bins), (2, 1, 2));
        assert_eq!((l.tiles_x, l.tiles_y, l.n_tiles), (20, 15, 300));
        // 1189 x 2 entries is far under 2^22: the smallest batch
        assert_eq!((l.batch, l.n_batches), (16, 75));
        assert_eq!(l.matrix_len, 2 * 75 + 1);
        // 2378 / 256 rounded up, plus one partial batch per bin
        assert_eq!(l.cap_batches, 10 + 2);
        assert_eq!(l.cmatrix_len, 12 * 256 + 1);
        assert_eq!(
            l.buffer_sizes(),
            [
                1189 * 80,
                151 * 4,
                12,
                2378 * 4,
                12,
                3073 * 4,
                4756 * 4,
                160 * 120 * 16
            ]
        );
        assert_eq!(l.piece_offset_bytes(), 1001 * 4);
        // the last tile of the image: bin 1, tile (3, 14) of its 16 x 16
        assert_eq!(l.tile_of_bin(19, 14), (1, 14 * 16 + 3));
        assert_eq!(l.matrix_index(1, 4), 79);
    }

    #[test]
    fn guessed_capacities_get_floors_from_the_image() {
        let p = TiledParams {
            bin_size: 16,
            tile_size: 4,
        };
        let c = caps(100, 200, 400);
        let l = FrameLayout::new(&p, (1000, 500), 10, c, true).unwrap();
        assert_eq!((l.bins_x, l.bins_y), (63, 32));
        assert_eq!((l.tiles_x, l.tiles_y), (250, 125));
        assert_eq!(l.caps, caps(100, 63 * 32 * 4, 250 * 125 * 2));
        let kept = FrameLayout::new(&p, (1000, 500), 10, c, false).unwrap();
        assert_eq!(kept.caps, c);
    }

    #[test]
    fn large_frames_take_larger_bin_raster_batches() {
        let p = TiledParams {
            bin_size: 16,
            tile_size: 8,
        };
        let c = caps(10_000_000, 20_000_000, 40_000_000);
        let l = FrameLayout::new(&p, (4096, 4096), 9_000_000, c, false).unwrap();
        assert_eq!(l.n_bins, 256 * 256);
        let want = (10_000_000u64 * 65536).div_ceil(1 << 22) as u32;
        assert_eq!(l.batch, want);
        assert_eq!(l.n_batches, 10_000_000u32.div_ceil(want));
        assert!(l.matrix_len as u64 <= (1 << 22) + 65536 + 1);
    }

    #[test]
    fn sizes_past_the_limits_are_errors() {
        let p = TiledParams::default();
        let c = caps(100, 200, 400);
        assert!(FrameLayout::new(&p, (70000, 10), 1, c, false).is_err());
        let huge = caps(100, u32::MAX, 400);
        let e = FrameLayout::new(&p, (128, 128), 1, huge, false).unwrap_err();
        assert!(format!("{e}").contains("tile count matrix"), "{e}");
    }
}
