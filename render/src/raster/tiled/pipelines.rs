//! The compute pipelines of `gpu-raster-tiled`: its five WGSL modules
//! ([`Kernel`]: setup, scan, bin, coarse, fine), their entry points by name
//! ([`Entry`]), the four timed passes a frame runs ([`Pass`]), and one pipeline set per
//! (sizes, frustum variant) ([`Pipelines`]).

use super::params::TiledParams;
use crate::gpu::shader::{set_u32_const, shader_source, COMMON};
use crate::gpu::{buffers, status, GpuContext};
use crate::raster::gpu_shared::RESOLVE_WGSL;
use crate::raster::gpu_triangle::RASTER_SETUP;
use crate::raster::setup::FrustumTest;
use anyhow::{bail, Result};

const TILED_COMMON: &str = include_str!("../../gpu/shaders/tiled_common.wgsl");
const TILED_SETUP: &str = include_str!("../../gpu/shaders/tiled_setup.wgsl");
const TILED_SCAN: &str = include_str!("../../gpu/shaders/tiled_scan.wgsl");
const TILED_BIN: &str = include_str!("../../gpu/shaders/tiled_bin.wgsl");
const TILED_COARSE: &str = include_str!("../../gpu/shaders/tiled_coarse.wgsl");
const TILED_FINE: &str = include_str!("../../gpu/shaders/tiled_fine.wgsl");

/// Invocations per workgroup of `setup_count` and `setup_write` (`SETUP_WG`).
pub(crate) const SETUP_WG: u32 = 64;
/// Invocations per workgroup of the bin raster's entry points (`BIN_WG`).
pub(crate) const BIN_WG: u32 = 64;
/// Invocations per workgroup of `coarse_batches`.
pub(crate) const COARSE_BATCHES_WG: u32 = 64;

/// One WGSL module of the pipeline (tiled_<name>.wgsl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    Setup,
    Scan,
    Bin,
    Coarse,
    Fine,
}

impl Kernel {
    pub const ALL: [Kernel; 5] = [
        Kernel::Setup,
        Kernel::Scan,
        Kernel::Bin,
        Kernel::Coarse,
        Kernel::Fine,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Setup => "setup",
            Kernel::Scan => "scan",
            Kernel::Bin => "bin",
            Kernel::Coarse => "coarse",
            Kernel::Fine => "fine",
        }
    }

    pub fn from_name(name: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Binding kinds of group 0 (`buffers::compute_layout`: uniform, read, write).
    fn bindings(self) -> &'static str {
        match self {
            Kernel::Setup => "urwww",
            Kernel::Scan => "uwww",
            Kernel::Bin => "urwwww",
            Kernel::Coarse => "urrrwwww",
            Kernel::Fine => "urrrrwwr",
        }
    }

    /// Its entry points, in the order of [`Entry`].
    fn entries(self) -> &'static [Entry] {
        match self {
            Kernel::Setup => &[Entry::SetupCount, Entry::SetupWrite],
            Kernel::Scan => &[Entry::ScanBlocks, Entry::ScanAdd],
            Kernel::Bin => &[Entry::BinCount, Entry::BinStarts, Entry::BinFill],
            Kernel::Coarse => &[
                Entry::CoarseBatches,
                Entry::CoarseDispatch,
                Entry::CoarseCount,
                Entry::CoarseFill,
            ],
            Kernel::Fine => &[Entry::Fine],
        }
    }

    fn body(self) -> &'static str {
        match self {
            Kernel::Setup => TILED_SETUP,
            Kernel::Scan => TILED_SCAN,
            Kernel::Bin => TILED_BIN,
            Kernel::Coarse => TILED_COARSE,
            Kernel::Fine => TILED_FINE,
        }
    }
}

/// An entry point of one of the [`Kernel`]s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entry {
    SetupCount,
    SetupWrite,
    ScanBlocks,
    ScanAdd,
    BinCount,
    BinStarts,
    BinFill,
    CoarseBatches,
    CoarseDispatch,
    CoarseCount,
    CoarseFill,
    Fine,
}

impl Entry {
    /// The WGSL function name.
    pub fn name(self) -> &'static str {
        match self {
            Entry::SetupCount => "setup_count",
            Entry::SetupWrite => "setup_write",
            Entry::ScanBlocks => "scan_blocks",
            Entry::ScanAdd => "scan_add",
            Entry::BinCount => "bin_count",
            Entry::BinStarts => "bin_starts",
            Entry::BinFill => "bin_fill",
            Entry::CoarseBatches => "coarse_batches",
            Entry::CoarseDispatch => "coarse_dispatch",
            Entry::CoarseCount => "coarse_count",
            Entry::CoarseFill => "coarse_fill",
            Entry::Fine => "fine",
        }
    }

    /// Whether it also gets group 1: one read-write storage buffer of its own (the
    /// indirect-dispatch arguments, which may not be bound in the dispatches that read
    /// them as arguments).
    pub fn has_group1(self) -> bool {
        self == Entry::CoarseDispatch
    }
}

/// The four compute passes of a frame, each with its timestamp pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// Setup, with the frame's clears before it.
    Setup,
    Bin,
    Coarse,
    Fine,
}

impl Pass {
    pub const ALL: [Pass; 4] = [Pass::Setup, Pass::Bin, Pass::Coarse, Pass::Fine];

    /// Its timestamp pair and its place in the per-stage milliseconds.
    pub fn index(self) -> u32 {
        self as u32
    }

    pub fn label(self) -> &'static str {
        match self {
            Pass::Setup => "tiled setup",
            Pass::Bin => "tiled bin",
            Pass::Coarse => "tiled coarse",
            Pass::Fine => "tiled fine",
        }
    }
}

/// The full WGSL of one stage ("setup", "scan", "bin", "coarse" or "fine"), with the
/// bin and tile sizes written in.
pub fn stage_wgsl(params: &TiledParams, stage: &str) -> Result<String> {
    let Some(kernel) = Kernel::from_name(stage) else {
        bail!("gpu-raster-tiled: no stage '{stage}'");
    };
    kernel_wgsl(params, kernel)
}

fn kernel_wgsl(params: &TiledParams, kernel: Kernel) -> Result<String> {
    let body = kernel.body();
    let src = if kernel == Kernel::Scan {
        // the scan needs nothing of the rest
        body.to_string()
    } else {
        let parts: Vec<&str> = if kernel == Kernel::Fine {
            vec![COMMON, RASTER_SETUP, RESOLVE_WGSL, TILED_COMMON, body]
        } else {
            vec![COMMON, RASTER_SETUP, TILED_COMMON, body]
        };
        let s = shader_source(&parts);
        let s = set_u32_const(&s, "BIN_SIZE", params.bin_size)?;
        let s = status::inject(&s, &[status::TILED_LOOP_CUT])?;
        set_u32_const(&s, "TILE_SIZE", params.tile_size)?
    };
    Ok(match kernel {
        Kernel::Coarse => set_u32_const(
            &set_u32_const(&src, "COARSE_WG", params.coarse_wg())?,
            "COARSE_BATCH",
            params.coarse_batch(),
        )?,
        Kernel::Fine => set_u32_const(&src, "FINE_CHUNK", params.fine_chunk())?,
        _ => src,
    })
}

/// One kernel's module and its pipelines (one per entry point), sharing one layout for
/// group 0; entry points with [`Entry::has_group1`] get the layout `extra` for group 1.
pub(crate) struct Stage {
    kernel: Kernel,
    pub layout: wgpu::BindGroupLayout,
    pub extra: Option<wgpu::BindGroupLayout>,
    pipelines: Vec<wgpu::ComputePipeline>,
}

impl Stage {
    fn new(ctx: &GpuContext, kernel: Kernel, src: String) -> Result<Stage> {
        let label = kernel.name();
        let entries = kernel.entries();
        let device = &ctx.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = buffers::compute_layout(ctx, label, kernel.bindings());
        let extra = entries
            .iter()
            .any(|e| e.has_group1())
            .then(|| buffers::compute_layout(ctx, label, "w"));
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pl_extra = extra.as_ref().map(|x| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(&layout), Some(x)],
                immediate_size: 0,
            })
        });
        let pipelines = entries
            .iter()
            .map(|e| {
                let name = e.name();
                let layout = if e.has_group1() {
                    pl_extra.as_ref().unwrap()
                } else {
                    &pl
                };
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(&format!("{label} {name}")),
                    layout: Some(layout),
                    module: &module,
                    entry_point: Some(name),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!(
                "gpu-raster-tiled {label}: pipeline creation failed on {}: {e}",
                ctx.info.name
            );
        }
        Ok(Stage {
            kernel,
            layout,
            extra,
            pipelines,
        })
    }

    /// The pipeline of entry point `e` (one of this kernel's).
    pub fn pipeline(&self, e: Entry) -> &wgpu::ComputePipeline {
        let i = self.kernel.entries().iter().position(|&x| x == e);
        match i {
            Some(i) => &self.pipelines[i],
            None => panic!(
                "gpu-raster-tiled: {e:?} is no entry point of {:?}",
                self.kernel
            ),
        }
    }
}

/// A pipeline set: bin and tile sizes, frustum variant of setup.
pub(crate) type PipeKey = (TiledParams, FrustumTest);

/// The five kernels' pipelines of one [`PipeKey`].
pub(crate) struct Pipelines {
    pub setup: Stage,
    pub scan: Stage,
    pub bin: Stage,
    pub coarse: Stage,
    pub fine: Stage,
}

impl Pipelines {
    pub fn new(ctx: &GpuContext, params: &TiledParams, frustum: FrustumTest) -> Result<Pipelines> {
        let setup_src = set_u32_const(
            &kernel_wgsl(params, Kernel::Setup)?,
            "FRUSTUM",
            frustum.wgsl_value(),
        )?;
        let stage = |k: Kernel| -> Result<Stage> { Stage::new(ctx, k, kernel_wgsl(params, k)?) };
        Ok(Pipelines {
            setup: Stage::new(ctx, Kernel::Setup, setup_src)?,
            scan: stage(Kernel::Scan)?,
            bin: stage(Kernel::Bin)?,
            coarse: stage(Kernel::Coarse)?,
            fine: stage(Kernel::Fine)?,
        })
    }

    /// The pipeline of entry point `e`.
    pub fn get(&self, e: Entry) -> &wgpu::ComputePipeline {
        self.stage_of(e).pipeline(e)
    }

    /// The kernel (module, layouts) entry point `e` belongs to.
    pub fn stage_of(&self, e: Entry) -> &Stage {
        match e {
            Entry::SetupCount | Entry::SetupWrite => &self.setup,
            Entry::ScanBlocks | Entry::ScanAdd => &self.scan,
            Entry::BinCount | Entry::BinStarts | Entry::BinFill => &self.bin,
            Entry::CoarseBatches
            | Entry::CoarseDispatch
            | Entry::CoarseCount
            | Entry::CoarseFill => &self.coarse,
            Entry::Fine => &self.fine,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_entry_point_is_in_its_kernels_wgsl() {
        let p = TiledParams::default();
        for k in Kernel::ALL {
            assert_eq!(Kernel::from_name(k.name()), Some(k));
            let src = stage_wgsl(&p, k.name()).unwrap();
            for e in k.entries() {
                assert!(
                    src.contains(&format!("fn {}(", e.name())),
                    "{:?} not in {}",
                    e,
                    k.name()
                );
            }
        }
        assert!(stage_wgsl(&p, "raster").is_err());
        assert_eq!(Pass::ALL.map(Pass::index), [0, 1, 2, 3]);
    }
}
