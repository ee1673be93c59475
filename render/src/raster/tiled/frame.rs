//! The GPU side of one `gpu-raster-tiled` frame: its buffers (sized by a
//! [`FrameLayout`]), the bind groups of the five stages, the multi-level scans of the
//! four counting sorts ([`Scan`]), and the read-back of the stages' lists.

use super::layout::{FrameLayout, ScreenRec, TiledUniform, ST_BATCHES, ST_BIN, ST_SCREEN, ST_TILE};
use super::lists::{BinLists, StageLists, TileLists};
use super::pipelines::{Entry, PipeKey, Pipelines, Stage};
use crate::gpu::{buffers, GpuContext};
use anyhow::Result;

/// Elements per block of `scan_blocks` (`SCAN_BLOCK` of tiled_scan.wgsl).
const SCAN_BLOCK: u32 = 1024;

/// `ScanParams` in tiled_scan.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct ScanParams {
    n: u32,
    slot: u32,
    top: u32,
    pad: u32,
}

/// Dispatch grid for `groups` workgroups: 1D up to the per-dimension limit, else 2D
/// (the kernels drop the padding workgroups).
pub(crate) fn grid(groups: u32, max: u32) -> (u32, u32) {
    let groups = groups.max(1);
    if groups <= max {
        (groups, 1)
    } else {
        (max, groups.div_ceil(max))
    }
}

/// An exclusive scan of `n` u32 in place, over as many levels as it takes; its grand
/// total goes to status slot `slot`.
pub(crate) struct Scan {
    /// Per level: workgroups (blocks) and the bind group (data, sums).
    levels: Vec<(u32, wgpu::BindGroup)>,
    _buffers: Vec<wgpu::Buffer>,
}

impl Scan {
    fn new(
        ctx: &GpuContext,
        stage: &Stage,
        data: &wgpu::Buffer,
        n: u32,
        slot: u32,
        status: &wgpu::Buffer,
    ) -> Result<Scan> {
        let mut levels = Vec::new();
        let mut keep = Vec::new();
        let mut n = n;
        let mut data = data.clone();
        loop {
            let blocks = n.div_ceil(SCAN_BLOCK);
            let top = blocks == 1;
            let sums = buffers::storage(
                ctx,
                "gpu-raster-tiled scan sums",
                blocks as u64 * 4,
                wgpu::BufferUsages::empty(),
            )?;
            let p = ScanParams {
                n,
                slot,
                top: top as u32,
                pad: 0,
            };
            let ub = wgpu::util::DeviceExt::create_buffer_init(
                &ctx.device,
                &wgpu::util::BufferInitDescriptor {
                    label: Some("gpu-raster-tiled scan params"),
                    contents: bytemuck::bytes_of(&p),
                    usage: wgpu::BufferUsages::UNIFORM,
                },
            );
            let bg = buffers::bind_group(
                ctx,
                "gpu-raster-tiled scan",
                &stage.layout,
                &[&ub, &data, &sums, status],
            );
            levels.push((blocks, bg));
            keep.push(ub);
            keep.push(sums.clone());
            if top {
                break;
            }
            data = sums;
            n = blocks;
        }
        Ok(Scan {
            levels,
            _buffers: keep,
        })
    }

    /// The scan's dispatches: blocks up the levels, then the offsets back down.
    pub fn encode(&self, pass: &mut wgpu::ComputePass, pipes: &Pipelines, max: u32) {
        for (blocks, bg) in &self.levels {
            let (x, y) = grid(*blocks, max);
            pass.set_pipeline(pipes.get(Entry::ScanBlocks));
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        for (blocks, bg) in self.levels.iter().rev().skip(1) {
            let (x, y) = grid(*blocks, max);
            pass.set_pipeline(pipes.get(Entry::ScanAdd));
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
    }
}

/// The buffers every frame shares (made with the renderer).
pub(crate) struct SharedBuffers<'a> {
    pub uniform: &'a wgpu::Buffer,
    pub tris: &'a wgpu::Buffer,
    pub piece_offset: &'a wgpu::Buffer,
    pub status: &'a wgpu::Buffer,
}

/// Everything that depends on the image size and the capacities.
pub(crate) struct Frame {
    pub layout: FrameLayout,
    /// The pipeline set the bind groups were made for.
    pub key: PipeKey,
    pub uniform: TiledUniform,
    pub screen: wgpu::Buffer,
    pub matrix: wgpu::Buffer,
    pub bin_start: wgpu::Buffer,
    pub bin_list: wgpu::Buffer,
    pub batch_base: wgpu::Buffer,
    pub cmatrix: wgpu::Buffer,
    pub coarse_args: wgpu::Buffer,
    pub tile_list: wgpu::Buffer,
    pub hits: wgpu::Buffer,
    pub setup_bg: wgpu::BindGroup,
    pub bin_bg: wgpu::BindGroup,
    pub coarse_bg: wgpu::BindGroup,
    /// group 1 of `coarse_dispatch`: the indirect arguments
    pub args_bg: wgpu::BindGroup,
    pub fine_bg: wgpu::BindGroup,
    pub piece_scan: Scan,
    pub matrix_scan: Scan,
    pub batch_scan: Scan,
    pub tile_scan: Scan,
    /// Bytes of the frame's GPU buffers (queues, matrix, hits).
    pub bytes: u64,
}

impl Frame {
    /// The buffers, bind groups and scans of a frame of `layout` for the pipeline set
    /// `key` (`pipes`). The lists and matrices may be copied from (read back).
    pub fn new(
        ctx: &GpuContext,
        layout: FrameLayout,
        key: PipeKey,
        pipes: &Pipelines,
        uniform: TiledUniform,
        shared: &SharedBuffers,
    ) -> Result<Frame> {
        let l = &layout;
        let read = wgpu::BufferUsages::COPY_SRC;
        let screen = buffers::storage(
            ctx,
            "gpu-raster-tiled screen triangles",
            l.screen_bytes(),
            read,
        )?;
        let matrix = buffers::storage(
            ctx,
            "gpu-raster-tiled bin count matrix",
            l.matrix_bytes(),
            wgpu::BufferUsages::COPY_DST | read,
        )?;
        let bin_start =
            buffers::storage(ctx, "gpu-raster-tiled bin starts", l.per_bin_bytes(), read)?;
        let bin_list =
            buffers::storage(ctx, "gpu-raster-tiled bin lists", l.bin_list_bytes(), read)?;
        let batch_base = buffers::storage(
            ctx,
            "gpu-raster-tiled coarse batches per bin",
            l.per_bin_bytes(),
            read,
        )?;
        let cmatrix = buffers::storage(
            ctx,
            "gpu-raster-tiled tile count matrix",
            l.cmatrix_bytes(),
            wgpu::BufferUsages::COPY_DST | read,
        )?;
        let coarse_args = buffers::storage(
            ctx,
            "gpu-raster-tiled coarse dispatch",
            16,
            wgpu::BufferUsages::INDIRECT,
        )?;
        let tile_list = buffers::storage(
            ctx,
            "gpu-raster-tiled tile lists",
            l.tile_list_bytes(),
            read,
        )?;
        let hits = buffers::storage(
            ctx,
            "gpu-raster-tiled hits",
            l.hits_bytes(),
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let bytes = [
            &screen,
            &matrix,
            &bin_start,
            &bin_list,
            &batch_base,
            &cmatrix,
            &tile_list,
            &hits,
        ]
        .iter()
        .map(|b| b.size())
        .sum();
        let u = shared.uniform;
        let st = shared.status;
        let setup_bg = buffers::bind_group(
            ctx,
            "tiled setup",
            &pipes.setup.layout,
            &[u, shared.tris, shared.piece_offset, &screen, st],
        );
        let bin_bg = buffers::bind_group(
            ctx,
            "tiled bin",
            &pipes.bin.layout,
            &[u, &screen, &matrix, &bin_start, &bin_list, st],
        );
        let coarse_bg = buffers::bind_group(
            ctx,
            "tiled coarse",
            &pipes.coarse.layout,
            &[
                u,
                &screen,
                &bin_start,
                &bin_list,
                &batch_base,
                &cmatrix,
                &tile_list,
                st,
            ],
        );
        let args_bg = buffers::bind_group(
            ctx,
            "tiled coarse dispatch",
            pipes.coarse.extra.as_ref().unwrap(),
            &[&coarse_args],
        );
        let fine_bg = buffers::bind_group(
            ctx,
            "tiled fine",
            &pipes.fine.layout,
            &[
                u,
                shared.tris,
                &screen,
                &batch_base,
                &cmatrix,
                &hits,
                st,
                &tile_list,
            ],
        );
        let scan = &pipes.scan;
        let piece_scan = Scan::new(
            ctx,
            scan,
            shared.piece_offset,
            l.piece_len(),
            ST_SCREEN as u32,
            st,
        )?;
        let matrix_scan = Scan::new(ctx, scan, &matrix, l.matrix_len, ST_BIN as u32, st)?;
        let batch_scan = Scan::new(ctx, scan, &batch_base, l.n_bins + 1, ST_BATCHES as u32, st)?;
        let tile_scan = Scan::new(ctx, scan, &cmatrix, l.cmatrix_len, ST_TILE as u32, st)?;
        Ok(Frame {
            layout,
            key,
            uniform,
            screen,
            matrix,
            bin_start,
            bin_list,
            batch_base,
            cmatrix,
            coarse_args,
            tile_list,
            hits,
            setup_bg,
            bin_bg,
            coarse_bg,
            args_bg,
            fine_bg,
            piece_scan,
            matrix_scan,
            batch_scan,
            tile_scan,
            bytes,
        })
    }

    /// The setup, bin and coarse stages' output of the last frame that ran, read back;
    /// `status` is that frame's status and every queue must have fit its capacity.
    pub fn read_lists(&self, ctx: &GpuContext, status: &[u32]) -> Result<StageLists> {
        let l = &self.layout;
        let (n_screen, n_bin, n_tile) = (status[ST_SCREEN], status[ST_BIN], status[ST_TILE]);
        anyhow::ensure!(
            n_screen <= l.caps.screen && n_bin <= l.caps.bin && n_tile <= l.caps.tile,
            "gpu-raster-tiled: the last frame's queues overflowed (status {status:?})"
        );
        let words = |b: &wgpu::Buffer, n: u32| -> Result<Vec<u32>> {
            if n == 0 {
                return Ok(Vec::new());
            }
            let bytes = buffers::read_back(ctx, b, n as u64 * 4)?;
            Ok(bytemuck::pod_collect_to_vec(&bytes))
        };
        let screen: Vec<ScreenRec> = if n_screen == 0 {
            Vec::new()
        } else {
            let bytes = buffers::read_back(ctx, &self.screen, n_screen as u64 * 80)?;
            bytemuck::pod_collect_to_vec(&bytes)
        };
        Ok(StageLists {
            layout: *l,
            screen,
            bins: BinLists {
                matrix: words(&self.matrix, l.matrix_len)?,
                start: words(&self.bin_start, l.n_bins + 1)?,
                list: words(&self.bin_list, n_bin)?,
            },
            tiles: TileLists {
                batch_base: words(&self.batch_base, l.n_bins + 1)?,
                cmatrix: words(&self.cmatrix, l.cmatrix_len)?,
                list: words(&self.tile_list, n_tile)?,
            },
        })
    }
}
