//! PLY through `ply-rs-bw` (the maintained fork of `ply-rs`): ASCII and binary, little
//! and big endian. Vertices from the `vertex` element's `x`, `y`, `z` (any scalar type);
//! faces from the `face` element's `vertex_indices` (or `vertex_index`) list, of any
//! length and any integer type, fanned into triangles. Triangle strips (a `tristrips`
//! element) are refused: they are rare and their restart convention varies.

use super::MeshBuilder;
use crate::scene::{Scene, SceneError};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use std::path::Path;

pub fn load_ply(path: &Path, name: &str) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let bytes = super::read(path)?;
    let parse_err = |msg: String| SceneError::Parse {
        file: file.clone(),
        format: "PLY",
        msg,
    };
    let parser = Parser::<DefaultElement>::new();
    let header = parser
        .read_ply_header(&mut &bytes[..])
        .map_err(|e| parse_err(format!("header: {e}")))?;
    if let Some(strips) = header
        .elements
        .keys()
        .find(|k| k.to_ascii_lowercase().contains("strip"))
    {
        return Err(SceneError::Unsupported {
            file,
            msg: format!("triangle strips (element '{strips}') are not supported; write the mesh with a 'face' element (lists of vertex indices) instead"),
        });
    }
    // A bad payload must be an error, not a crash, whatever the parser does with it.
    let ply = std::panic::catch_unwind(|| parser.read_ply(&mut &bytes[..]))
        .map_err(|_| parse_err("the PLY reader failed on this input".into()))?
        .map_err(|e| parse_err(format!("truncated or malformed data: {e}")))?;

    let mut mesh = MeshBuilder::default();
    let vertices = ply.payload.get("vertex").map(|v| &v[..]).unwrap_or(&[]);
    for (vi, v) in vertices.iter().enumerate() {
        let mut p = [0f32; 3];
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            p[k] =
                v.get(*axis).and_then(scalar).ok_or_else(|| {
                    parse_err(format!("vertex {vi} has no scalar property '{axis}'"))
                })? as f32;
        }
        mesh.positions.push(p);
    }
    let faces = ply.payload.get("face").map(|v| &v[..]).unwrap_or(&[]);
    let mut f = Vec::new();
    for (fi, face) in faces.iter().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"))
            .ok_or_else(|| parse_err(format!("face {fi} has no 'vertex_indices' list")))?;
        let idx = int_list(list).ok_or_else(|| {
            parse_err(format!(
                "face {fi}: 'vertex_indices' is not a list of integers"
            ))
        })?;
        f.clear();
        for i in idx {
            if i < 0 || i as usize >= mesh.positions.len() {
                return Err(SceneError::IndexOutOfRange {
                    file,
                    face: fi,
                    index: i.unsigned_abs(),
                    vertices: mesh.positions.len(),
                });
            }
            f.push(i as u32);
        }
        mesh.face(&f);
    }
    mesh.finish(name, &file)
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn int_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}
