//! Storage buffers with a clear error when they pass the adapter's limits, uniform
//! buffers, compute bind group layouts and bind groups, and read-back.

use super::GpuContext;
use anyhow::{bail, Result};
use wgpu::util::DeviceExt;

/// Creates a storage buffer holding `data`; errors (naming the buffer and the limit)
/// when it is larger than the adapter's storage binding or buffer size limit.
pub fn storage_init(
    ctx: &GpuContext,
    label: &str,
    data: &[u8],
    extra: wgpu::BufferUsages,
) -> Result<wgpu::Buffer> {
    check_size(ctx, label, data.len() as u64)?;
    // wgpu rejects zero-sized bindings: keep at least 16 bytes.
    let padded;
    let contents = if data.len() < 16 {
        padded = {
            let mut v = data.to_vec();
            v.resize(16, 0);
            v
        };
        &padded[..]
    } else {
        data
    };
    Ok(ctx
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | extra,
        }))
}

/// The scene's triangles in a storage buffer (3 `vec4f` each), the copy submitted and
/// waited for (so a caller timing it times the upload).
pub fn upload_triangles(
    ctx: &GpuContext,
    label: &str,
    tris: &accel::Triangles,
) -> Result<wgpu::Buffer> {
    let b = storage_init(
        ctx,
        label,
        bytemuck::cast_slice(&tris.v),
        wgpu::BufferUsages::empty(),
    )?;
    ctx.queue.submit([]);
    ctx.wait()?;
    Ok(b)
}

/// An uninitialised storage buffer of `size` bytes (at least 16).
pub fn storage(
    ctx: &GpuContext,
    label: &str,
    size: u64,
    extra: wgpu::BufferUsages,
) -> Result<wgpu::Buffer> {
    check_size(ctx, label, size)?;
    Ok(ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16).next_multiple_of(4),
        usage: wgpu::BufferUsages::STORAGE | extra,
        mapped_at_creation: false,
    }))
}

pub fn check_size(ctx: &GpuContext, label: &str, size: u64) -> Result<()> {
    let bind = ctx.limits.max_storage_buffer_binding_size;
    let buf = ctx.limits.max_buffer_size;
    if size > bind {
        bail!(
            "GPU buffer '{label}' needs {size} bytes ({:.1} MiB), over the adapter's max_storage_buffer_binding_size of {bind} bytes ({:.1} MiB) on {}",
            size as f64 / 1048576.0,
            bind as f64 / 1048576.0,
            ctx.info.name
        );
    }
    if size > buf {
        bail!("GPU buffer '{label}' needs {size} bytes, over the adapter's max_buffer_size of {buf} bytes on {}", ctx.info.name);
    }
    Ok(())
}

/// Copies `src` (needs COPY_SRC) into a mappable buffer and returns its bytes.
pub fn read_back(ctx: &GpuContext, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("read-back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()??;
    let out = slice
        .get_mapped_range()
        .map_err(|e| anyhow::anyhow!("cannot map the read-back buffer: {e:?}"))?
        .to_vec();
    staging.unmap();
    Ok(out)
}

/// A uniform buffer sized for `T`, written per frame (`COPY_DST`).
pub fn uniform<T>(ctx: &GpuContext, label: &str) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: std::mem::size_of::<T>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A bind group of whole buffers at bindings 0, 1, ... in order (the layouts of
/// [`compute_layout`]).
pub fn bind_group(
    ctx: &GpuContext,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    bufs: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let entries: Vec<_> = bufs
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// A compute bind group layout from binding kinds in order, bindings 0, 1, ...:
/// `u` uniform, `r` read-only storage, `w` read-write storage.
pub fn compute_layout(ctx: &GpuContext, label: &str, kinds: &str) -> wgpu::BindGroupLayout {
    let entries: Vec<_> = kinds
        .chars()
        .enumerate()
        .map(|(i, k)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match k {
                    'u' => wgpu::BufferBindingType::Uniform,
                    'r' => wgpu::BufferBindingType::Storage { read_only: true },
                    'w' => wgpu::BufferBindingType::Storage { read_only: false },
                    _ => panic!("compute_layout {label}: binding kind '{k}' (expected u, r or w)"),
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    ctx.device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &entries,
        })
}
