//! Software rasterizers and the pieces they share.
//!
//! - [`clip`]: homogeneous clip-space clipping (Sutherland–Hodgman, up to 9 vertices /
//!   7 triangles per input triangle) and the clip-space facing test.
//! - [`setup`]: transform, cull, clip, project; edge functions with the top-left rule,
//!   the conservative pixel rectangle, coverage, `1/w` depth and perspective-correct
//!   barycentrics of a sample; the fragment order `(nearer, then lower id)`.
//! - [`resolve`]: a covered pixel's `t`, `u`, `v` from its ray against the original
//!   triangle (the ray casters' own test), with a finite fallback on edges.
//! - [`cpu`]: `cpu-raster`, tiles over rayon.
//! - [`gpu_triangle`]: `gpu-raster-triangle`, one invocation per triangle, exact through
//!   64-bit (or two-pass 32-bit) atomics, then a per-pixel resolve pass.
//!
//! The WGSL mirrors, in `gpu/shaders/`, are meant for every GPU rasterizer:
//! `raster_setup.wgsl` (clip, setup, sample; `RasterParams`), `raster_resolve.wgsl`
//! (`resolve_hit`, mirror of [`resolve`]), `raster_resolve_pass.wgsl` (the per-pixel
//! resolve pass over pixel keys `vec2u(!id, bits(1/w))`, zero = empty, see
//! [`gpu_triangle::ResolvePass`]).

pub mod clip;
pub mod cpu;
pub mod gpu_shared;
pub mod gpu_triangle;
pub mod hw;
pub mod resolve;
pub mod setup;
pub mod tiled;

pub use setup::Cull;
