//! Where scenes come from: a mesh file by path (`crate::formats`, dispatched by
//! extension), an asset model by name from the shared assets folder, or a built-in
//! scene (`crate::builtin`). Its own file so that `scene.rs` (the `Scene` type every
//! loader returns) imports none of the loaders.

use crate::scene::{Scene, SceneError};
use std::path::{Path, PathBuf};

pub use crate::formats::obj::load_obj;

/// Loads a mesh file by its extension: `.obj`, `.ply`, `.gltf` or `.glb`.
pub fn load_file(path: &Path, name: &str) -> Result<Scene, SceneError> {
    crate::formats::load(path, name)
}

/// The real models of the shared assets folder, by the names users type.
pub const ASSET_MODELS: [(&str, &str); 8] = [
    ("dragon", "dragon_100k.obj"),
    ("elephant", "elephant.obj"),
    ("bunny", "bunny.obj"),
    ("bunny_70k", "bunny_70k.obj"),
    ("teapot", "teapot.obj"),
    ("teapot_in_stadium", "teapot_in_stadium.obj"),
    ("cornell_box_32tri", "cornell_box_32tri.obj"),
    ("samurai_monastry", "samurai_monastry.obj"),
];

/// The assets folder: `explicit` (from `--assets`), else `$ACCEL_ASSETS`, else
/// `../shared/assets` beside the workspace (or the current directory) if it exists.
pub fn find_assets(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(p) = explicit {
        return Some(p.to_path_buf());
    }
    if let Ok(p) = std::env::var("ACCEL_ASSETS") {
        if !p.is_empty() {
            return Some(PathBuf::from(p));
        }
    }
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/assets");
    for cand in [PathBuf::from("../shared/assets"), ws] {
        if cand.is_dir() {
            return Some(cand.canonicalize().unwrap_or(cand));
        }
    }
    None
}

/// Built-in scene names (with their size argument where they take one).
pub const BUILTIN_SCENES: [&str; 3] = ["cornell", "sphere:N", "knot:N"];

/// Resolves a scene spec: a built-in (`cornell`, `sphere:N`, `knot:N`), an asset model
/// name (`dragon`, ...), or a path to a mesh file (`obj:PATH`, or anything ending in
/// `.obj`, `.ply`, `.gltf` or `.glb`).
pub fn load_scene(spec: &str, assets: Option<&Path>) -> Result<Scene, SceneError> {
    if spec == "cornell" {
        return Ok(crate::builtin::cornell_box());
    }
    if let Some(n) = spec.strip_prefix("sphere:") {
        let n = parse_count(spec, n)?;
        return Ok(crate::builtin::sphere(n));
    }
    if let Some(n) = spec.strip_prefix("knot:") {
        let n = parse_count(spec, n)?;
        return Ok(crate::builtin::torus_knot(n));
    }
    if let Some(p) = spec.strip_prefix("obj:") {
        let path = Path::new(p);
        return load_obj(path, &stem(path));
    }
    if crate::formats::Format::of(Path::new(spec)).is_some() {
        let path = Path::new(spec);
        return load_file(path, &stem(path));
    }
    if let Some((_, file)) = ASSET_MODELS.iter().find(|(n, _)| *n == spec) {
        let dir = find_assets(assets).ok_or_else(|| {
            SceneError::Unknown(spec.into(), "it is an asset model, but no assets folder was found (give --assets DIR or set ACCEL_ASSETS)".into())
        })?;
        return load_obj(&dir.join(file), spec);
    }
    Err(SceneError::Unknown(
        spec.into(),
        format!(
            "expected cornell, sphere:N, knot:N, an asset name ({}), or a path to an .obj, .ply, .gltf or .glb file",
            ASSET_MODELS
                .iter()
                .map(|m| m.0)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ))
}

fn parse_count(spec: &str, n: &str) -> Result<usize, SceneError> {
    match n.parse::<usize>() {
        Ok(v) if (4..=10_000_000).contains(&v) => Ok(v),
        _ => Err(SceneError::Unknown(
            spec.into(),
            "the triangle count must be an integer from 4 to 10000000".into(),
        )),
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "obj".into())
}
