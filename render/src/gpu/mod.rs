//! Everything that runs on the GPU through wgpu: the context (adapter choice, features,
//! limits), buffers and read-back, timing, and the renderers built on them. WGSL lives in
//! `shaders/`, beside the Rust that dispatches it; shared pieces are written once and
//! prepended by `shader_source`.

pub mod buffers;
pub mod build;
pub mod calibrate;
pub mod cast;
pub mod clock;
pub mod context;
pub mod kernels;
pub mod shader;
pub mod status;
pub mod timer;
pub mod timing;

pub use context::GpuContext;
pub use shader::shader_source;
