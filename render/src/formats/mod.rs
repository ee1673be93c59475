//! Mesh file loaders, one module per format, chosen by the file's extension. Each
//! returns a [`Scene`] or a [`SceneError`] naming the file and the problem (never a
//! panic). Polygons are fanned into triangles; faces with fewer than 3 vertices are
//! left out and counted in `Scene::skipped_faces`.

pub mod gltf;
pub mod obj;
pub mod ply;

use crate::scene::{Scene, SceneError};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Obj,
    Ply,
    Gltf,
}

impl Format {
    /// The format of a path, by its extension (case-insensitive).
    pub fn of(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Some(Format::Obj),
            "ply" => Some(Format::Ply),
            "gltf" | "glb" => Some(Format::Gltf),
            _ => None,
        }
    }
}

/// Loads `path` with the loader of its extension.
pub fn load(path: &Path, name: &str) -> Result<Scene, SceneError> {
    match Format::of(path) {
        Some(Format::Obj) => obj::load_obj(path, name),
        Some(Format::Ply) => ply::load_ply(path, name),
        Some(Format::Gltf) => gltf::load_gltf(path, name),
        None => Err(SceneError::Unsupported {
            file: path.display().to_string(),
            msg: "unknown mesh format: expected a file ending in .obj, .ply, .gltf or .glb".into(),
        }),
    }
}

/// Reads the whole file, or says why not.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>, SceneError> {
    std::fs::read(path).map_err(|e| SceneError::Missing {
        file: path.display().to_string(),
        msg: e.to_string(),
    })
}

/// Triangles gathered from a file's faces: polygons fanned, short faces counted.
#[derive(Default)]
pub(crate) struct MeshBuilder {
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
    pub skipped_faces: usize,
}

impl MeshBuilder {
    /// One face of `n >= 0` vertex indices: fanned from its first vertex when it has 3
    /// or more, counted as skipped otherwise.
    pub fn face(&mut self, f: &[u32]) {
        if f.len() < 3 {
            self.skipped_faces += 1;
            return;
        }
        for k in 1..f.len() - 1 {
            self.indices.push([f[0], f[k], f[k + 1]]);
        }
    }

    /// The scene, checked by [`Scene::from_mesh`] (indices, finite coordinates).
    pub fn finish(self, name: &str, file: &str) -> Result<Scene, SceneError> {
        if self.indices.is_empty() {
            return Err(SceneError::Empty {
                file: file.into(),
                skipped_faces: self.skipped_faces,
            });
        }
        let mut s = Scene::from_mesh(name, file, self.positions, self.indices)?;
        s.skipped_faces = self.skipped_faces;
        Ok(s)
    }
}
