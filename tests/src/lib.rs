//! Helpers shared by the integration tests.

use render::{camera_for, Camera, Scene, View};

/// Small image size for the tests (CI runs GPU kernels on lavapipe).
pub const W: u32 = 160;
pub const H: u32 = 120;

/// The built-in scenes every correctness test runs on.
pub fn builtin_scenes() -> Vec<Scene> {
    ["cornell", "sphere:2000", "knot:3000"]
        .iter()
        .map(|s| render::load_scene(s, None).unwrap())
        .collect()
}

/// The real models when the assets folder exists (else empty).
pub fn asset_scenes(names: &[&str]) -> Vec<Scene> {
    if render::scene_load::find_assets(None).is_none() {
        eprintln!("assets folder not found: real-model checks skipped");
        return Vec::new();
    }
    names
        .iter()
        .map(|n| render::load_scene(n, None).unwrap())
        .collect()
}

pub fn cameras(scene: &Scene, w: u32, h: u32) -> Vec<(View, Camera)> {
    View::ALL
        .iter()
        .map(|&v| (v, camera_for(scene, v, w, h)))
        .collect()
}
