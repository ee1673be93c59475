//! Fixtures shared by the integration tests: the test image size, the scenes (built-in
//! ones loaded once per test binary, the real models when present, one-off meshes), the
//! cameras of a scene's views, and Embree's reference HitBuffers, rendered once per
//! scene, camera and size and kept for the rest of the test binary.

use render::{camera_for, Camera, HitBuffer, Method, Scene, View};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Mutex, OnceLock};

/// Small image size for the tests (CI runs GPU kernels on lavapipe).
pub const W: u32 = 160;
pub const H: u32 = 120;

/// The built-in scenes every correctness test runs on (loaded once, cloned).
pub fn builtin_scenes() -> Vec<Scene> {
    static SCENES: OnceLock<Vec<Scene>> = OnceLock::new();
    SCENES
        .get_or_init(|| {
            ["cornell", "sphere:2000", "knot:3000"]
                .iter()
                .map(|s| render::load_scene(s, None).unwrap())
                .collect()
        })
        .clone()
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

/// A scene of the given triangles (source `test`).
pub fn single_scene(name: &str, positions: Vec<[f32; 3]>, indices: Vec<[u32; 3]>) -> Scene {
    Scene::from_mesh(name, "test", positions, indices).unwrap()
}

/// The camera of every view of `scene` at `w x h`.
pub fn cameras(scene: &Scene, w: u32, h: u32) -> Vec<(View, Camera)> {
    View::ALL
        .iter()
        .map(|&v| (v, camera_for(scene, v, w, h)))
        .collect()
}

/// [`cameras`] with the views by name.
pub fn named_cameras(scene: &Scene, w: u32, h: u32) -> Vec<(String, Camera)> {
    cameras(scene, w, h)
        .into_iter()
        .map(|(v, c)| (v.name().to_string(), c))
        .collect()
}

/// What identifies a scene's geometry: its name and the bits of every vertex and index.
fn scene_key(scene: &Scene) -> (String, usize, u64) {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for p in &scene.positions {
        p.map(f32::to_bits).hash(&mut h);
    }
    scene.indices.hash(&mut h);
    (scene.name.clone(), scene.indices.len(), h.finish())
}

/// What identifies a camera: every field's bits (its `Debug` text, which prints each
/// f32 in its shortest round-trip form), the image size included.
fn camera_key(cam: &Camera) -> String {
    format!("{cam:?}")
}

type RefKey = ((String, usize, u64), String);

/// Embree's HitBuffer of `scene` seen by `cam` (robust flag, the reference every test
/// compares with), rendered once per scene geometry and camera in a test binary.
pub fn embree_reference(scene: &Scene, cam: &Camera) -> HitBuffer {
    static CACHE: OnceLock<Mutex<HashMap<RefKey, HitBuffer>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    let key = (scene_key(scene), camera_key(cam));
    if let Some(hb) = cache.lock().unwrap().get(&key) {
        return hb.clone();
    }
    // Rendered outside the lock: two threads may both render it, with the same bits.
    let hb = Method::Embree.prepare(scene).unwrap().render(cam).unwrap();
    cache.lock().unwrap().insert(key, hb.clone());
    hb
}

/// Embree's HitBuffer of `scene` in `view` at `w x h` ([`embree_reference`]).
pub fn embree_view(scene: &Scene, view: View, w: u32, h: u32) -> HitBuffer {
    embree_reference(scene, &camera_for(scene, view, w, h))
}

/// Every view of `scene` at `w x h` with its camera and Embree's HitBuffer.
pub fn views_with_references(scene: &Scene, w: u32, h: u32) -> Vec<(View, Camera, HitBuffer)> {
    cameras(scene, w, h)
        .into_iter()
        .map(|(v, c)| {
            let r = embree_reference(scene, &c);
            (v, c, r)
        })
        .collect()
}
