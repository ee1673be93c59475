//! Headless wgpu context. Picks a discrete GPU when there is one, else any adapter
//! (Mesa's lavapipe in CI); `--adapter NAME` or `ACCEL_ADAPTER=NAME` chooses by a
//! case-insensitive substring of the adapter name (or `vulkan` / `gl` for a backend).

use anyhow::{anyhow, bail, Result};
use std::sync::OnceLock;

pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub features: wgpu::Features,
    pub limits: wgpu::Limits,
}

/// Adapter name filter set by the CLI (`--adapter`) before the first GPU use.
static ADAPTER_FILTER: OnceLock<Option<String>> = OnceLock::new();
static SHARED: OnceLock<Result<GpuContext, String>> = OnceLock::new();

/// Sets the adapter filter for the shared context (call before `GpuContext::shared`).
pub fn set_adapter_filter(name: Option<String>) {
    let _ = ADAPTER_FILTER.set(name);
}

fn rank(info: &wgpu::AdapterInfo) -> u32 {
    let ty = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 40,
        wgpu::DeviceType::IntegratedGpu => 30,
        wgpu::DeviceType::VirtualGpu => 20,
        wgpu::DeviceType::Cpu => 10,
        wgpu::DeviceType::Other => 0,
    };
    ty + if info.backend == wgpu::Backend::Vulkan {
        5
    } else {
        0
    }
}

impl GpuContext {
    /// The process-wide context, created on first use.
    pub fn shared() -> Result<&'static GpuContext> {
        let r = SHARED.get_or_init(|| {
            let filter = ADAPTER_FILTER.get().cloned().flatten().or_else(|| {
                std::env::var("ACCEL_ADAPTER")
                    .ok()
                    .filter(|s| !s.is_empty())
            });
            GpuContext::new(filter.as_deref()).map_err(|e| format!("{e:#}"))
        });
        r.as_ref().map_err(|e| anyhow!("{e}"))
    }

    pub fn new(filter: Option<&str>) -> Result<GpuContext> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
            flags: wgpu::InstanceFlags::empty(),
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapters = pollster::block_on(
            instance.enumerate_adapters(wgpu::Backends::VULKAN | wgpu::Backends::GL),
        );
        if adapters.is_empty() {
            bail!("no GPU adapter found (no Vulkan or GL driver; install mesa-vulkan-drivers for lavapipe). CPU methods still run.");
        }
        let names: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
            })
            .collect();
        let chosen = match filter {
            Some(f) => {
                let f = f.to_lowercase();
                adapters
                    .into_iter()
                    .filter(|a| {
                        let i = a.get_info();
                        i.name.to_lowercase().contains(&f)
                            || format!("{:?}", i.backend).to_lowercase() == f
                    })
                    .max_by_key(|a| rank(&a.get_info()))
                    .ok_or_else(|| {
                        anyhow!("no adapter matches '{f}'; adapters: {}", names.join("; "))
                    })?
            }
            None => adapters
                .into_iter()
                .max_by_key(|a| rank(&a.get_info()))
                .unwrap(),
        };
        let info = chosen.get_info();
        let wanted = wgpu::Features::TIMESTAMP_QUERY
            | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
            | wgpu::Features::SHADER_INT64
            | wgpu::Features::SHADER_INT64_ATOMIC_MIN_MAX
            | wgpu::Features::SUBGROUP
            | wgpu::Features::PRIMITIVE_INDEX;
        let features = chosen.features() & wanted;
        let limits = chosen.limits();
        let (device, queue) = pollster::block_on(chosen.request_device(&wgpu::DeviceDescriptor {
            label: Some("accel-vis"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| anyhow!("cannot open adapter {}: {e}", info.name))?;
        Ok(GpuContext {
            device,
            queue,
            info,
            features,
            limits,
        })
    }

    /// True for adapters that run on the CPU (lavapipe, llvmpipe).
    pub fn is_cpu_emulated(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// One line: adapter, backend, type, driver.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            self.info.driver,
            self.info.driver_info
        )
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| anyhow!("GPU wait failed: {e}"))?;
        Ok(())
    }
}

/// Whether the shared context opens a GPU that is not CPU-emulated (the methods on the
/// GPU then run on real hardware; `auto` picks among them).
pub fn real_gpu_available() -> bool {
    GpuContext::shared()
        .map(|c| !c.is_cpu_emulated())
        .unwrap_or(false)
}
