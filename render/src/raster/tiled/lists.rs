//! The bin and tile lists of one `gpu-raster-tiled` frame in the form the GPU keeps
//! them (flat lists with the offsets of their segments), read back from the GPU or
//! computed by the CPU twins ([`super::cpu_twin`]), and the accessors of one bin's or
//! one tile's list.

use super::layout::{FrameLayout, ScreenRec};

/// The bin raster's output.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BinLists {
    /// The (bin, batch) count matrix as `bin_fill` leaves it: entry
    /// [`FrameLayout::matrix_index`] is the end of that segment of the lists (its start
    /// plus its count); the last entry is the total.
    pub matrix: Vec<u32>,
    /// Per bin its first entry in `list`, and the total (`n_bins + 1` entries).
    pub start: Vec<u32>,
    /// The lists of screen triangles (indices into the setup stage's array), bin after
    /// bin.
    pub list: Vec<u32>,
}

impl BinLists {
    /// Bin `b`'s screen triangles.
    pub fn bin(&self, b: u32) -> &[u32] {
        &self.list[self.start[b as usize] as usize..self.start[b as usize + 1] as usize]
    }
}

/// The coarse raster's output.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TileLists {
    /// Per bin the first of its coarse-raster batches (workgroups), and the total
    /// (`n_bins + 1` entries).
    pub batch_base: Vec<u32>,
    /// The scanned (bin, tile of the bin, batch) count matrix: each entry the start of
    /// that segment of `list` (layout in tiled_coarse.wgsl), the last one the total.
    pub cmatrix: Vec<u32>,
    /// The lists of screen triangles, tile after tile (bin-major).
    pub list: Vec<u32>,
}

impl TileLists {
    /// The list of tile `t` (`ty * BIN_TILES + tx` inside the bin) of bin `b`, as the
    /// fine raster reads it.
    pub fn tile(&self, layout: &FrameLayout, b: u32, t: u32) -> &[u32] {
        let base = self.batch_base[b as usize];
        let batches = self.batch_base[b as usize + 1] - base;
        let m = (base * layout.params.bin_tiles() + t * batches) as usize;
        &self.list[self.cmatrix[m] as usize..self.cmatrix[m + batches as usize] as usize]
    }
}

/// What the setup, bin and coarse stages of one frame produced.
#[derive(Clone, Debug)]
pub struct StageLists {
    pub layout: FrameLayout,
    /// The setup stage's screen triangles, in (triangle id, piece) order.
    pub screen: Vec<ScreenRec>,
    pub bins: BinLists,
    pub tiles: TileLists,
}
