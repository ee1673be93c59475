//! `render`: scenes, cameras, the HitBuffer and every renderer, reached through the
//! method list: [`method`] (the `Method` enum) and [`registry`] (how each is prepared).

pub use accel;

pub mod analysis;
pub mod builtin;
pub mod camera;
pub mod camera_spec;
pub mod cpu_cast;
pub mod embree;
pub mod formats;
pub mod gpu;
pub mod hitbuffer;
pub mod method;
pub mod plan;
pub mod raster;
pub mod ray_compare;
pub mod ray_offset;
pub mod rays;
pub mod registry;
pub mod renderer;
pub mod scene;
pub mod scene_load;
pub mod stress;
pub mod workload;
pub mod workload_image;

/// The former path of the method list's re-exports (`render::methods::Timings` and the
/// like), kept so code written against it still builds; the items live in
/// [`crate::method`] and [`crate::renderer`], the registry in [`crate::registry`].
pub mod methods {
    pub use crate::method::Method;
    pub use crate::renderer::{BuildInfo, BuildStatsJson, Clock, PlanUse, Renderer, Timings};
}

pub use camera::{Camera, View};
pub use hitbuffer::{compare, Comparison, HitBuffer};
pub use method::Method;
pub use registry::auto;
pub use renderer::Renderer;
pub use scene::Scene;
pub use scene_load::load_scene;

/// The camera of a scene for a view and size (one place, so every method uses the same).
pub fn camera_for(scene: &Scene, view: View, width: u32, height: u32) -> Camera {
    let (c, r) = scene.bounding_sphere();
    Camera::for_bounds(
        c,
        r,
        camera::default_eye_direction(&scene.name),
        view,
        width,
        height,
    )
}
