//! Scenes: triangles (positions and index triples), bounds and name, from mesh files
//! (OBJ, PLY, glTF: `crate::formats`), from the shared assets folder by name, or built
//! in (Cornell box, sphere, torus knot).

use accel::{Aabb, Triangles};
use glam::Vec3;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read the file: {msg}")]
    Missing { file: String, msg: String },
    #[error("{file}: not a parsable {format} file: {msg}")]
    Parse {
        file: String,
        format: &'static str,
        msg: String,
    },
    #[error("{file}: {msg}")]
    Unsupported { file: String, msg: String },
    #[error("{file}: face {face} uses vertex index {index}, but the file has {vertices} vertices")]
    IndexOutOfRange {
        file: String,
        face: usize,
        index: u64,
        vertices: usize,
    },
    #[error("{file}: vertex {vertex} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFinite {
        file: String,
        vertex: usize,
        x: f32,
        y: f32,
        z: f32,
    },
    #[error("{file}: the mesh has no triangles{}", skipped_note(.skipped_faces))]
    Empty { file: String, skipped_faces: usize },
    #[error("unknown scene '{0}': {1}")]
    Unknown(String, String),
}

/// A triangle scene. Triangle ids everywhere (HitBuffer, structures) are indices into
/// `indices`.
#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    /// Where it came from: a file path or `built-in`.
    pub source: String,
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
    pub bounds: Aabb,
    /// Triangles of zero area (kept; they can never be hit by a ray).
    pub zero_area: usize,
    /// Faces of the file with fewer than 3 vertices (edges, points), left out.
    pub skipped_faces: usize,
    /// Whether the viewer is meant to see both sides of faces (true for all our
    /// scenes unless an analysis proves the mesh closed with consistent winding).
    pub two_sided: bool,
}

impl Scene {
    /// Builds a scene from raw data, checking indices and coordinates. `file` names the
    /// origin in error messages.
    pub fn from_mesh(
        name: &str,
        file: &str,
        positions: Vec<[f32; 3]>,
        indices: Vec<[u32; 3]>,
    ) -> Result<Scene, SceneError> {
        if indices.is_empty() {
            return Err(SceneError::Empty {
                file: file.into(),
                skipped_faces: 0,
            });
        }
        for (vi, p) in positions.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(SceneError::NonFinite {
                    file: file.into(),
                    vertex: vi,
                    x: p[0],
                    y: p[1],
                    z: p[2],
                });
            }
        }
        for (fi, f) in indices.iter().enumerate() {
            for &i in f {
                if i as usize >= positions.len() {
                    return Err(SceneError::IndexOutOfRange {
                        file: file.into(),
                        face: fi,
                        index: i as u64,
                        vertices: positions.len(),
                    });
                }
            }
        }
        let mut bounds = Aabb::EMPTY;
        let mut zero_area = 0;
        for f in &indices {
            let [a, b, c] = f.map(|i| Vec3::from_array(positions[i as usize]));
            bounds.grow(a);
            bounds.grow(b);
            bounds.grow(c);
            if (b - a).cross(c - a).length_squared() == 0.0 {
                zero_area += 1;
            }
        }
        Ok(Scene {
            name: name.into(),
            source: file.into(),
            positions,
            indices,
            bounds,
            zero_area,
            skipped_faces: 0,
            two_sided: true,
        })
    }

    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// The pre-gathered triangle array every structure and kernel reads.
    pub fn triangles(&self) -> Triangles {
        Triangles::from_indexed(&self.positions, &self.indices)
    }

    /// Centre and radius of the bounding sphere of the bounding box.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let c = self.bounds.center();
        (
            c,
            ((self.bounds.max - self.bounds.min) * 0.5)
                .length()
                .max(1e-30),
        )
    }

    /// One line: name, triangles, vertices, zero-area triangles, skipped faces, bounds
    /// (the same figures as [`Scene::info`]).
    pub fn summary(&self) -> String {
        format!(
            "{}: {} triangles, {} vertices, {} zero-area, {} skipped faces (< 3 vertices), bounds ({:.4}, {:.4}, {:.4}) - ({:.4}, {:.4}, {:.4}), from {}",
            self.name,
            self.indices.len(),
            self.positions.len(),
            self.zero_area,
            self.skipped_faces,
            self.bounds.min.x,
            self.bounds.min.y,
            self.bounds.min.z,
            self.bounds.max.x,
            self.bounds.max.y,
            self.bounds.max.z,
            self.source
        )
    }

    /// The figures of [`Scene::summary`] as a record (`bench scenes --json`).
    pub fn info(&self) -> SceneInfo {
        SceneInfo {
            name: self.name.clone(),
            source: self.source.clone(),
            triangles: self.indices.len(),
            vertices: self.positions.len(),
            bounds_min: self.bounds.min.to_array(),
            bounds_max: self.bounds.max.to_array(),
            zero_area: self.zero_area,
            skipped_faces: self.skipped_faces,
        }
    }
}

/// What a scene holds, in figures (see [`Scene::info`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneInfo {
    pub name: String,
    pub source: String,
    pub triangles: usize,
    pub vertices: usize,
    pub bounds_min: [f32; 3],
    pub bounds_max: [f32; 3],
    pub zero_area: usize,
    pub skipped_faces: usize,
}

fn skipped_note(n: &usize) -> String {
    if *n == 0 {
        String::new()
    } else {
        format!(" ({n} faces with fewer than 3 vertices were skipped)")
    }
}
