//! The parameters of `gpu-raster-tiled`: bin and tile sizes ([`TiledParams`], with the
//! workgroup and batch sizes of the coarse and fine stages that follow from them) and
//! the capacities of its three queues ([`Capacities`]).

use crate::analysis::StagePlan;
use crate::gpu::GpuContext;
use anyhow::{bail, Result};

/// Bin and tile sizes of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct TiledParams {
    /// Bin edge in pixels (bin raster). Default 128, as Laine and Karras.
    pub bin_size: u32,
    /// Tile edge in pixels (coarse and fine raster; one fine workgroup is one tile, one
    /// invocation per pixel). Default 8, as Laine and Karras. Must divide `bin_size`,
    /// with at most 32 tiles along a bin.
    pub tile_size: u32,
}

impl Default for TiledParams {
    fn default() -> Self {
        TiledParams {
            bin_size: 128,
            tile_size: 8,
        }
    }
}

impl TiledParams {
    /// The plan's bin and tile sizes (a bin size of 0, "one bin holds the image", is the
    /// default 128 px bin, which then is one bin).
    pub fn from_plan(plan: &StagePlan) -> TiledParams {
        let d = TiledParams::default();
        TiledParams {
            bin_size: if plan.bin_size.value == 0 {
                d.bin_size
            } else {
                plan.bin_size.value
            },
            tile_size: plan.tile_size.value,
        }
    }

    pub fn check(&self, ctx: &GpuContext) -> Result<()> {
        let (b, t) = (self.bin_size, self.tile_size);
        if t == 0 || b == 0 || b % t != 0 {
            bail!("gpu-raster-tiled: the tile size {t} must divide the bin size {b}");
        }
        if b / t > 32 {
            bail!(
                "gpu-raster-tiled: {} tiles along a bin ({b}/{t}); at most 32",
                b / t
            );
        }
        let lim = &ctx.limits;
        if t * t > lim.max_compute_invocations_per_workgroup
            || t > lim.max_compute_workgroup_size_x
            || t > lim.max_compute_workgroup_size_y
        {
            bail!("gpu-raster-tiled: a {t}x{t} tile is one workgroup of {} invocations, over the limits of {}", t * t, ctx.info.name);
        }
        let shared = self.coarse_shared_bytes().max(self.fine_shared_bytes());
        if shared > lim.max_compute_workgroup_storage_size {
            bail!("gpu-raster-tiled: bins {b} / tiles {t} need {shared} bytes of workgroup memory, over the {} of {}", lim.max_compute_workgroup_storage_size, ctx.info.name);
        }
        Ok(())
    }

    /// Tiles along one side of a bin (`BIN_TILES` of tiled_common.wgsl).
    pub fn tiles_along_bin(&self) -> u32 {
        self.bin_size / self.tile_size
    }
    /// Tiles of a bin (`BIN_TILE_COUNT` of tiled_coarse.wgsl).
    pub fn bin_tiles(&self) -> u32 {
        self.tiles_along_bin().pow(2)
    }
    /// Invocations of a coarse-raster workgroup: one per tile of the bin, within 64..256
    /// (the triangle phase uses them all; small groups also run long on llvmpipe).
    pub fn coarse_wg(&self) -> u32 {
        self.bin_tiles().clamp(64, 256)
    }
    /// Bin-list entries per coarse-raster workgroup: a multiple of 32 (one mask word),
    /// at most 256, with the tile masks (bin tiles x entries bits) within 8 KiB.
    pub fn coarse_batch(&self) -> u32 {
        32 * (2048 / self.bin_tiles()).clamp(1, 8)
    }
    fn coarse_shared_bytes(&self) -> u32 {
        4 * self.coarse_batch() + self.bin_tiles() * self.coarse_batch() / 8 + 4
    }
    /// Screen triangles per fine-raster chunk (80 bytes each in workgroup memory).
    pub fn fine_chunk(&self) -> u32 {
        (self.tile_size * self.tile_size).min(128)
    }
    fn fine_shared_bytes(&self) -> u32 {
        80 * self.fine_chunk() + 12
    }
}

/// Capacities (entries) of the three queues.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Capacities {
    pub screen: u32,
    pub bin: u32,
    pub tile: u32,
}

impl Capacities {
    /// The first guess for `n_tris` triangles, before any frame ran (the real totals
    /// replace it after the first frame).
    pub fn first_guess(n_tris: u32) -> Capacities {
        let screen = n_tris.saturating_add(n_tris / 8).saturating_add(64);
        Capacities {
            screen,
            bin: screen.saturating_mul(2),
            tile: screen.saturating_mul(4),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_and_fine_sizes_follow_the_bin_and_tile_sizes() {
        let d = TiledParams::default();
        assert_eq!((d.tiles_along_bin(), d.bin_tiles()), (16, 256));
        assert_eq!(
            (d.coarse_wg(), d.coarse_batch(), d.fine_chunk()),
            (256, 256, 64)
        );
        assert_eq!(d.coarse_shared_bytes(), 4 * 256 + 256 * 256 / 8 + 4);
        let big = TiledParams {
            bin_size: 256,
            tile_size: 8,
        };
        assert_eq!(
            (big.bin_tiles(), big.coarse_wg(), big.coarse_batch()),
            (1024, 256, 64)
        );
        let small = TiledParams {
            bin_size: 16,
            tile_size: 8,
        };
        assert_eq!(
            (small.bin_tiles(), small.coarse_wg(), small.coarse_batch()),
            (4, 64, 256)
        );
        let fat = TiledParams {
            bin_size: 64,
            tile_size: 16,
        };
        assert_eq!(fat.fine_chunk(), 128);
        assert_eq!(
            Capacities::first_guess(1000),
            Capacities {
                screen: 1189,
                bin: 2378,
                tile: 4756
            }
        );
    }
}
