//! The camera flags shared by `render`, `validate`, `stress` and `report`; what they
//! mean and how they are checked is `render::camera_spec`.

use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct CameraFlags {
    /// Eye position x,y,z of a free camera (with --target).
    #[arg(long, allow_hyphen_values = true)]
    pub eye: Option<String>,
    /// Point the free camera looks at, x,y,z.
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// World up direction of the free camera, x,y,z (default 0,1,0).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Vertical field of view of the free camera, degrees in (0, 180) (default 45).
    #[arg(long)]
    pub fov: Option<f32>,
    /// Camera file: a JSON list of named views {name, eye, target, up, fov_deg}; pick one with --view NAME.
    #[arg(long)]
    pub cameras: Option<PathBuf>,
}

impl CameraFlags {
    pub fn request(&self, view: Option<String>) -> render::camera_spec::CameraRequest {
        render::camera_spec::CameraRequest {
            view,
            eye: self.eye.clone(),
            target: self.target.clone(),
            up: self.up.clone(),
            fov: self.fov,
            cameras: self.cameras.clone(),
        }
    }
}
