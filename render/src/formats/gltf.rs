//! glTF 2.0 through the `gltf` crate (JSON `.gltf` with embedded `data:` or external
//! buffers, and binary `.glb`), without its image decoding: the document and the
//! node hierarchy come from the crate, the bytes of the accessors are read here with
//! every offset checked against its buffer view and buffer.
//!
//! The default scene (else the first, else every root node) is walked from its roots;
//! each node's transform (TRS or matrix) is composed with its parents', and each node
//! that references a mesh adds that mesh's triangles transformed into world space, so
//! a mesh used by several nodes is instanced (flattened) once per node. Primitives of
//! mode TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN give triangles; points and lines are
//! faces of fewer than 3 vertices and are counted as skipped.

use super::MeshBuilder;
use crate::scene::{Scene, SceneError};
use base64::Engine as _;
use glam::{Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use std::path::Path;

pub fn load_gltf(path: &Path, name: &str) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let bytes = super::read(path)?;
    let err = |msg: String| SceneError::Parse {
        file: file.clone(),
        format: "glTF",
        msg,
    };
    let doc = std::panic::catch_unwind(|| parse(&bytes))
        .map_err(|_| err("the glTF reader failed on this input".into()))?
        .map_err(|e| err(e.to_string()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for b in doc.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => doc.blob.clone().ok_or_else(|| {
                err(format!(
                    "buffer {} refers to the GLB binary chunk, which the file does not have",
                    b.index()
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                buffer_from_uri(uri, dir).map_err(|m| err(format!("buffer {}: {m}", b.index())))?
            }
        };
        if data.len() < b.length() {
            return Err(err(format!(
                "buffer {} declares {} bytes but holds {} (truncated?)",
                b.index(),
                b.length(),
                data.len()
            )));
        }
        buffers.push(data);
    }
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let mut child = vec![false; doc.nodes().len()];
            for n in doc.nodes() {
                for c in n.children() {
                    child[c.index()] = true;
                }
            }
            doc.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut mesh = MeshBuilder::default();
    let mut path_nodes = Vec::new();
    for root in roots {
        walk(&root, Mat4::IDENTITY, &buffers, &mut mesh, &mut path_nodes).map_err(&err)?;
    }
    mesh.finish(name, &file)
}

/// The document, validated by the crate. Only a missing POSITION `min`/`max` (required
/// by the specification, left out by some exporters, and not needed here: the bounds
/// are computed) is let through.
fn parse(bytes: &[u8]) -> Result<gltf::Gltf, gltf::Error> {
    match gltf::Gltf::from_slice(bytes) {
        Err(gltf::Error::Validation(errs))
            if errs.iter().all(|(path, e)| {
                let p = path.to_string();
                *e == gltf::json::validation::Error::Missing
                    && (p.ends_with(".min") || p.ends_with(".max"))
            }) =>
        {
            gltf::Gltf::from_slice_without_validation(bytes)
        }
        r => r,
    }
}

/// Adds `node`'s mesh (if any) under `parent * node.transform`, then its children.
/// `path_nodes` holds the ancestors, to refuse a cyclic hierarchy.
fn walk(
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[Vec<u8>],
    mesh: &mut MeshBuilder,
    path_nodes: &mut Vec<usize>,
) -> Result<(), String> {
    if path_nodes.contains(&node.index()) {
        return Err(format!(
            "node {} is its own ancestor (the node hierarchy has a cycle)",
            node.index()
        ));
    }
    let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if !m.is_finite() {
        return Err(format!(
            "node {}: its transform has a NaN or infinite entry",
            node.index()
        ));
    }
    if let Some(me) = node.mesh() {
        for prim in me.primitives() {
            add_primitive(&prim, m, buffers, mesh)
                .map_err(|e| format!("mesh {} primitive {}: {e}", me.index(), prim.index()))?;
        }
    }
    path_nodes.push(node.index());
    for c in node.children() {
        walk(&c, m, buffers, mesh, path_nodes)?;
    }
    path_nodes.pop();
    Ok(())
}

fn add_primitive(
    prim: &gltf::Primitive,
    m: Mat4,
    buffers: &[Vec<u8>],
    mesh: &mut MeshBuilder,
) -> Result<(), String> {
    let pos = prim
        .get(&gltf::Semantic::Positions)
        .ok_or("it has no POSITION attribute")?;
    if pos.data_type() != DataType::F32 || pos.dimensions() != Dimensions::Vec3 {
        return Err(format!(
            "POSITION accessor {} is {:?} {:?}; only float VEC3 positions are read",
            pos.index(),
            pos.data_type(),
            pos.dimensions()
        ));
    }
    let raw = read_accessor(&pos, buffers)?;
    let base = mesh.positions.len();
    for (vi, p) in raw.chunks_exact(12).enumerate() {
        let c = |k: usize| f32::from_le_bytes(p[4 * k..4 * k + 4].try_into().unwrap());
        let local = Vec3::new(c(0), c(1), c(2));
        if !local.is_finite() {
            return Err(format!(
                "POSITION accessor {}: vertex {vi} has a non-finite coordinate ({}, {}, {})",
                pos.index(),
                local.x,
                local.y,
                local.z
            ));
        }
        mesh.positions.push(m.transform_point3(local).to_array());
    }
    let n = pos.count();
    let idx: Vec<u32> = match prim.indices() {
        Some(a) => {
            let size = match (a.data_type(), a.dimensions()) {
                (DataType::U8, Dimensions::Scalar) => 1,
                (DataType::U16, Dimensions::Scalar) => 2,
                (DataType::U32, Dimensions::Scalar) => 4,
                (t, d) => {
                    return Err(format!(
                        "index accessor {} is {t:?} {d:?}; expected an unsigned integer scalar",
                        a.index()
                    ))
                }
            };
            let raw = read_accessor(&a, buffers)?;
            let v: Vec<u32> = raw
                .chunks_exact(size)
                .map(|b| match size {
                    1 => b[0] as u32,
                    2 => u16::from_le_bytes([b[0], b[1]]) as u32,
                    _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                })
                .collect();
            if let Some((k, &i)) = v.iter().enumerate().find(|(_, &i)| i as usize >= n) {
                return Err(format!(
                    "index accessor {}: index {k} is {i}, but the POSITION accessor has {n} vertices",
                    a.index()
                ));
            }
            v
        }
        None => (0..n as u32).collect(),
    };
    let k = idx.len();
    let b0 = base as u32;
    let b = |i: usize| b0 + idx[i];
    match prim.mode() {
        Mode::Triangles => {
            for t in idx.chunks(3) {
                match *t {
                    [i0, i1, i2] => mesh.face(&[b0 + i0, b0 + i1, b0 + i2]),
                    _ => mesh.skipped_faces += 1,
                }
            }
        }
        // Strip triangle i is (i, i+1, i+2), every odd one with its first two swapped
        // so that all keep the winding of the first.
        Mode::TriangleStrip => {
            if k < 3 {
                mesh.skipped_faces += 1;
            }
            for i in 0..k.saturating_sub(2) {
                let t = if i % 2 == 0 {
                    [b(i), b(i + 1), b(i + 2)]
                } else {
                    [b(i + 1), b(i), b(i + 2)]
                };
                mesh.face(&t);
            }
        }
        Mode::TriangleFan => {
            if k < 3 {
                mesh.skipped_faces += 1;
            }
            for i in 1..k.saturating_sub(1) {
                mesh.face(&[b(0), b(i), b(i + 1)]);
            }
        }
        Mode::Points => mesh.skipped_faces += k,
        Mode::Lines => mesh.skipped_faces += k / 2,
        Mode::LineStrip => mesh.skipped_faces += k.saturating_sub(1),
        Mode::LineLoop => mesh.skipped_faces += k,
    }
    Ok(())
}

/// The tightly packed bytes of an accessor's elements, every read checked against its
/// buffer view and buffer. Sparse accessors are refused.
fn read_accessor(a: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<u8>, String> {
    if a.sparse().is_some() {
        return Err(format!(
            "accessor {}: sparse accessors are not supported",
            a.index()
        ));
    }
    let elem = a.size();
    let Some(view) = a.view() else {
        // No buffer view and not sparse: the glTF rule is all zeros (bounded, since
        // nothing in the file backs the count).
        if a.count() > 1 << 24 {
            return Err(format!(
                "accessor {} has no buffer view and {} elements",
                a.index(),
                a.count()
            ));
        }
        return Ok(vec![0; elem * a.count()]);
    };
    let data = buffers.get(view.buffer().index()).ok_or_else(|| {
        format!(
            "accessor {}: buffer {} does not exist",
            a.index(),
            view.buffer().index()
        )
    })?;
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|e| e > data.len()) {
        return Err(format!(
            "buffer view {} (bytes {}..{}) lies past the end of buffer {} ({} bytes)",
            view.index(),
            view.offset(),
            view.offset() as u128 + view.length() as u128,
            view.buffer().index(),
            data.len()
        ));
    }
    let stride = view.stride().unwrap_or(elem);
    let bytes = &data[view.offset()..view.offset() + view.length()];
    let need = if a.count() == 0 {
        Some(0)
    } else {
        (a.count() - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(a.offset()))
            .and_then(|x| x.checked_add(elem))
    };
    match need {
        Some(need) if need <= bytes.len() => {}
        _ => {
            return Err(format!(
                "accessor {} ({} elements of {elem} bytes, stride {stride}, offset {}) reads past the end of its buffer view {} ({} bytes)",
                a.index(),
                a.count(),
                a.offset(),
                view.index(),
                bytes.len()
            ))
        }
    }
    let mut out = Vec::with_capacity(elem * a.count());
    for i in 0..a.count() {
        let s = a.offset() + i * stride;
        out.extend_from_slice(&bytes[s..s + elem]);
    }
    Ok(out)
}

/// A buffer's bytes from a `data:` URI (base64) or a file beside the glTF file.
fn buffer_from_uri(uri: &str, dir: &Path) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or("a data: URI without ';base64,' is not supported")?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| format!("bad base64 in its data: URI: {e}"));
    }
    if uri.contains("://") {
        return Err(format!(
            "'{uri}': only data: URIs and relative file paths are read"
        ));
    }
    let p = dir.join(percent_decode(uri));
    std::fs::read(&p).map_err(|e| format!("cannot read '{}': {e}", p.display()))
}

/// URIs in glTF are percent-encoded (`my%20mesh.bin`).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}
