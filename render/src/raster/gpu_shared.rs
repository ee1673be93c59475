//! Pieces every GPU rasterizer shares: the WGSL of the resolve (`raster_resolve.wgsl`,
//! mirror of [`super::resolve`]) and the read-back of the per-pixel
//! `(prim, t bits, u bits, v bits)` layout (the one `gpu-cast` writes too).

use crate::hitbuffer::HitBuffer;

/// `resolve_hit` and its helpers; append after `gpu::shader::COMMON`.
pub const RESOLVE_WGSL: &str = include_str!("../gpu/shaders/raster_resolve.wgsl");

/// A HitBuffer from per-pixel `[prim, t bits, u bits, v bits]` (background pixels keep
/// `t = u = v = 0` whatever the GPU wrote there).
pub fn hits_to_buffer(width: u32, height: u32, raw: &[[u32; 4]]) -> HitBuffer {
    let mut hb = HitBuffer::new(width, height);
    for (i, h) in raw.iter().enumerate().take(hb.len()) {
        if h[0] != HitBuffer::NONE {
            hb.prim[i] = h[0];
            hb.t[i] = f32::from_bits(h[1]);
            hb.u[i] = f32::from_bits(h[2]);
            hb.v[i] = f32::from_bits(h[3]);
        }
    }
    hb
}
