//! Scenes: triangles (positions and index triples), bounds and name, from OBJ files,
//! from the shared assets folder by name, or built in (Cornell box, sphere, torus knot).

use accel::{Aabb, Triangles};
use glam::Vec3;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read the file: {msg}")]
    Missing { file: String, msg: String },
    #[error("{file}: not a parsable OBJ file: {msg}")]
    Parse { file: String, msg: String },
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
    #[error("{file}: the mesh has no triangles")]
    Empty { file: String },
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
            return Err(SceneError::Empty { file: file.into() });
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

    /// One line: name, triangles, vertices, zero-area triangles, bounds.
    pub fn summary(&self) -> String {
        format!(
            "{}: {} triangles, {} vertices, {} zero-area, bounds ({:.4}, {:.4}, {:.4}) - ({:.4}, {:.4}, {:.4}), from {}",
            self.name,
            self.indices.len(),
            self.positions.len(),
            self.zero_area,
            self.bounds.min.x,
            self.bounds.min.y,
            self.bounds.min.z,
            self.bounds.max.x,
            self.bounds.max.y,
            self.bounds.max.z,
            self.source
        )
    }
}

/// Loads an OBJ file: faces triangulated, positions in one index space, all models of
/// the file merged.
pub fn load_obj(path: &Path, name: &str) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let text = std::fs::read(path).map_err(|e| SceneError::Missing {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    check_obj_indices(&text, &file)?;
    let mut reader = std::io::BufReader::new(&text[..]);
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj can panic on some malformed inputs; a bad file must be an error, not a crash.
    let loaded = std::panic::catch_unwind(move || {
        tobj::load_obj_buf(&mut reader, &opts, |_| Ok((Vec::new(), Default::default())))
    })
    .map_err(|_| SceneError::Parse {
        file: file.clone(),
        msg: "the OBJ reader failed on this input".into(),
    })?;
    let (models, _) = loaded.map_err(|e| SceneError::Parse {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for m in &models {
        let base = positions.len() as u32;
        let mesh = &m.mesh;
        for p in mesh.positions.chunks_exact(3) {
            positions.push([p[0], p[1], p[2]]);
        }
        for f in mesh.indices.chunks_exact(3) {
            indices.push([base + f[0], base + f[1], base + f[2]]);
        }
    }
    Scene::from_mesh(name, &file, positions, indices)
}

/// tobj silently accepts some out-of-range face indices; check `f` lines ourselves so
/// the error names the face and the index.
fn check_obj_indices(text: &[u8], file: &str) -> Result<(), SceneError> {
    let s = String::from_utf8_lossy(text);
    let mut vertices = 0usize;
    let mut face = 0usize;
    for line in s.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<&str> = it.collect();
                if c.len() < 3 {
                    return Err(SceneError::Parse {
                        file: file.into(),
                        msg: format!("vertex {vertices} has fewer than 3 coordinates: '{line}'"),
                    });
                }
                let xyz: Vec<f32> = c[..3]
                    .iter()
                    .map(|t| t.parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| SceneError::Parse {
                        file: file.into(),
                        msg: format!("vertex {vertices}: cannot parse '{line}'"),
                    })?;
                if !xyz.iter().all(|v| v.is_finite()) {
                    return Err(SceneError::NonFinite {
                        file: file.into(),
                        vertex: vertices,
                        x: xyz[0],
                        y: xyz[1],
                        z: xyz[2],
                    });
                }
                vertices += 1;
            }
            Some("f") => {
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let idx: i64 = first.parse().map_err(|_| SceneError::Parse {
                        file: file.into(),
                        msg: format!("face {face}: cannot parse index '{tok}'"),
                    })?;
                    let resolved = if idx < 0 {
                        vertices as i64 + idx
                    } else {
                        idx - 1
                    };
                    if idx == 0 || resolved < 0 || resolved as usize >= vertices {
                        return Err(SceneError::IndexOutOfRange {
                            file: file.into(),
                            face,
                            index: idx.unsigned_abs(),
                            vertices,
                        });
                    }
                }
                face += 1;
            }
            _ => {}
        }
    }
    Ok(())
}

/// The real models of the shared assets folder, by the names users type.
pub const ASSET_MODELS: [(&str, &str); 7] = [
    ("dragon", "dragon_100k.obj"),
    ("elephant", "elephant.obj"),
    ("bunny", "bunny.obj"),
    ("bunny_70k", "bunny_70k.obj"),
    ("teapot", "teapot.obj"),
    ("teapot_in_stadium", "teapot_in_stadium.obj"),
    ("cornell_box_32tri", "cornell_box_32tri.obj"),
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
/// name (`dragon`, ...), or a path to an OBJ file (`obj:PATH` or anything with `.obj`).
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
    if spec.ends_with(".obj") {
        let path = Path::new(spec);
        return load_obj(path, &stem(path));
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
            "expected cornell, sphere:N, knot:N, an asset name ({}), or a path to an .obj file",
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
