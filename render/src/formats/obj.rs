//! OBJ through `tobj`: faces triangulated, positions in one index space, every model
//! of the file merged; our own pass over the `v` and `f` lines checks indices and
//! coordinates first (tobj accepts some bad ones) and counts the short faces.

use super::MeshBuilder;
use crate::scene::{Scene, SceneError};
use std::path::Path;

/// Loads an OBJ file: faces triangulated, positions in one index space, all models of
/// the file merged.
pub fn load_obj(path: &Path, name: &str) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let text = super::read(path)?;
    let skipped_faces = check_obj_indices(&text, &file)?;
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
        format: "OBJ",
        msg: "the OBJ reader failed on this input".into(),
    })?;
    let (models, _) = loaded.map_err(|e| SceneError::Parse {
        file: file.clone(),
        format: "OBJ",
        msg: e.to_string(),
    })?;
    let mut mesh = MeshBuilder {
        skipped_faces,
        ..Default::default()
    };
    for m in &models {
        let base = mesh.positions.len() as u32;
        for p in m.mesh.positions.chunks_exact(3) {
            mesh.positions.push([p[0], p[1], p[2]]);
        }
        for f in m.mesh.indices.chunks_exact(3) {
            mesh.indices.push([base + f[0], base + f[1], base + f[2]]);
        }
    }
    mesh.finish(name, &file)
}

/// tobj silently accepts some out-of-range face indices; check `f` lines ourselves so
/// the error names the face and the index. Returns the number of `f` lines with fewer
/// than 3 vertices (tobj drops them as lines and points; we count them).
fn check_obj_indices(text: &[u8], file: &str) -> Result<usize, SceneError> {
    let s = String::from_utf8_lossy(text);
    let mut vertices = 0usize;
    let mut face = 0usize;
    let mut short = 0usize;
    for line in s.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<&str> = it.collect();
                if c.len() < 3 {
                    return Err(SceneError::Parse {
                        file: file.into(),
                        format: "OBJ",
                        msg: format!("vertex {vertices} has fewer than 3 coordinates: '{line}'"),
                    });
                }
                let xyz: Vec<f32> = c[..3]
                    .iter()
                    .map(|t| t.parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| SceneError::Parse {
                        file: file.into(),
                        format: "OBJ",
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
                let mut n = 0usize;
                for tok in it {
                    n += 1;
                    let first = tok.split('/').next().unwrap_or("");
                    let idx: i64 = first.parse().map_err(|_| SceneError::Parse {
                        file: file.into(),
                        format: "OBJ",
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
                if n < 3 {
                    short += 1;
                }
                face += 1;
            }
            _ => {}
        }
    }
    Ok(short)
}
