//! Mesh formats. PLY (ASCII, binary little and big endian) and glTF (.gltf
//! with embedded or external buffers, .glb; node transforms and instancing) of the same
//! triangles give the same scene as the OBJ; every bad input is an error naming the
//! file and the problem; faces with fewer than 3 vertices are skipped and counted.

use base64::Engine as _;
use render::scene::SceneError;
use render::scene_load::load_file;
use render::Scene;
use std::path::PathBuf;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("accel-formats-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Each triangle's three vertices, bit for bit, in scene order.
fn tris(s: &Scene) -> Vec<[[u32; 3]; 3]> {
    s.indices
        .iter()
        .map(|f| f.map(|i| s.positions[i as usize].map(f32::to_bits)))
        .collect()
}

/// A unit cube as 8 vertices and 6 quads (outward, counter-clockwise).
fn cube() -> (Vec<[f32; 3]>, Vec<[u32; 4]>) {
    let v = (0..8)
        .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
        .collect();
    let q = vec![
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    (v, q)
}

fn obj_text(v: &[[f32; 3]], faces: &[Vec<u32>]) -> String {
    let mut s = String::new();
    for p in v {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for f in faces {
        s += "f";
        for i in f {
            s += &format!(" {}", i + 1);
        }
        s += "\n";
    }
    s
}

fn quads(q: &[[u32; 4]]) -> Vec<Vec<u32>> {
    q.iter().map(|f| f.to_vec()).collect()
}

// ---------------------------------------------------------------- PLY

fn ply_header(format: &str, nv: usize, nf: usize, index_type: &str) -> String {
    format!("ply\nformat {format} 1.0\ncomment test\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\nelement face {nf}\nproperty list uchar {index_type} vertex_indices\nend_header\n")
}

fn ply_ascii(v: &[[f32; 3]], faces: &[Vec<u32>]) -> String {
    let mut s = ply_header("ascii", v.len(), faces.len(), "int");
    for p in v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in faces {
        s += &f.len().to_string();
        for i in f {
            s += &format!(" {i}");
        }
        s += "\n";
    }
    s
}

fn ply_binary(v: &[[f32; 3]], faces: &[Vec<u32>], big: bool) -> Vec<u8> {
    let fmt = if big {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = ply_header(fmt, v.len(), faces.len(), "uint").into_bytes();
    let f32b = |x: f32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    let u32b = |x: u32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    for p in v {
        for c in p {
            b.extend(f32b(*c));
        }
    }
    for f in faces {
        b.push(f.len() as u8);
        for i in f {
            b.extend(u32b(*i));
        }
    }
    b
}

#[test]
fn ply_ascii_and_binary_give_the_obj_scene() {
    let (v, q) = cube();
    // A pentagon and a two-vertex face besides the quads: fanned and skipped.
    let mut faces = quads(&q);
    faces.push(vec![0, 1, 3, 7, 6]);
    faces.push(vec![0, 5]);
    let obj = load_file(&write("cube.obj", obj_text(&v, &faces).as_bytes()), "c").unwrap();
    assert_eq!(obj.triangle_count(), 6 * 2 + 3);
    assert_eq!(obj.skipped_faces, 1);
    let ascii = load_file(&write("cube_a.ply", ply_ascii(&v, &faces).as_bytes()), "c").unwrap();
    let le = load_file(&write("cube_le.ply", &ply_binary(&v, &faces, false)), "c").unwrap();
    let be = load_file(&write("cube_be.ply", &ply_binary(&v, &faces, true)), "c").unwrap();
    for s in [&ascii, &le, &be] {
        assert_eq!(tris(s), tris(&obj), "{}", s.source);
        assert_eq!(s.skipped_faces, 1);
        assert_eq!(s.bounds, obj.bounds);
        assert!(s.summary().contains("1 skipped faces"), "{}", s.summary());
    }
}

#[test]
fn ply_bad_inputs_are_errors_naming_the_file() {
    let (v, q) = cube();
    let faces = quads(&q);
    let good = ply_binary(&v, &faces, false);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        // Cut in the middle of the face list.
        (
            "trunc_bin.ply",
            good[..good.len() - 7].to_vec(),
            "truncated",
        ),
        (
            "trunc_ascii.ply",
            {
                let t = ply_ascii(&v, &faces);
                let cut = t.trim_end().rfind('\n').unwrap();
                t.as_bytes()[..cut].to_vec()
            },
            "truncated",
        ),
        (
            "index.ply",
            ply_ascii(&v, &[vec![0, 1, 8]]).into_bytes(),
            "vertex index 8",
        ),
        (
            "nan.ply",
            ply_binary(
                &[[0.0, 0.0, 0.0], [1.0, f32::NAN, 0.0], [0.0, 1.0, 0.0]],
                &[vec![0, 1, 2]],
                false,
            ),
            "non-finite",
        ),
        (
            "inf.ply",
            ply_binary(
                &[[0.0, 0.0, 0.0], [1.0, 0.0, f32::INFINITY], [0.0, 1.0, 0.0]],
                &[vec![0, 1, 2]],
                true,
            ),
            "non-finite",
        ),
        (
            "nofaces.ply",
            ply_ascii(&v, &[vec![0, 1], vec![2]]).into_bytes(),
            "no triangles",
        ),
        (
            "strips.ply",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement tristrips 1\nproperty list int int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec(),
            "triangle strips",
        ),
        ("garbage.ply", b"ply\nformat ascii 1.0\nelement vertex x\n".to_vec(), "PLY"),
    ];
    for (name, bytes, what) in cases {
        let e = load_file(&write(name, &bytes), "t")
            .unwrap_err()
            .to_string();
        eprintln!("{e}");
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
    let e = load_file(
        &write("nofaces2.ply", ply_ascii(&v, &[vec![0, 1]]).as_bytes()),
        "t",
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            SceneError::Empty {
                skipped_faces: 1,
                ..
            }
        ),
        "{e}"
    );
}

// ---------------------------------------------------------------- glTF

/// Little-endian bytes of positions followed by u32 indices.
fn gltf_bin(v: &[[f32; 3]], idx: &[u32]) -> Vec<u8> {
    let mut b = Vec::new();
    for p in v {
        for c in p {
            b.extend(c.to_le_bytes());
        }
    }
    for i in idx {
        b.extend(i.to_le_bytes());
    }
    b
}

/// The glTF JSON of one buffer (`uri`, or the GLB chunk when None) holding `nv`
/// positions then `ni` indices; `primitives` and `nodes` are JSON text.
fn gltf_json(
    uri: Option<&str>,
    len: usize,
    nv: usize,
    ni: usize,
    mode: u32,
    nodes: &str,
    roots: &str,
) -> String {
    let uri = uri.map_or(String::new(), |u| format!("\"uri\": \"{u}\", "));
    format!(
        r#"{{"asset": {{"version": "2.0"}},
 "buffers": [{{{uri}"byteLength": {len}}}],
 "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {pl}}}, {{"buffer": 0, "byteOffset": {pl}, "byteLength": {il}}}],
 "accessors": [{{"bufferView": 0, "componentType": 5126, "count": {nv}, "type": "VEC3"}},
               {{"bufferView": 1, "componentType": 5125, "count": {ni}, "type": "SCALAR"}}],
 "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "mode": {mode}}}]}}],
 "nodes": {nodes},
 "scenes": [{{"nodes": {roots}}}], "scene": 0}}"#,
        pl = nv * 12,
        il = ni * 4
    )
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

/// Fanned quads of the cube, as TRIANGLES indices.
fn cube_tri_indices(q: &[[u32; 4]]) -> Vec<u32> {
    q.iter()
        .flat_map(|f| [f[0], f[1], f[2], f[0], f[2], f[3]])
        .collect()
}

/// Node 0: the root, a matrix (scale 2); node 1: translation (1,0,0) and the cube;
/// node 2: translation (0,3,0), scale 0.5 and the same cube (instanced). World:
/// `2p + (2,0,0)` and `p + (0,6,0)`.
const NODES: &str = r#"[{"matrix": [2,0,0,0, 0,2,0,0, 0,0,2,0, 0,0,0,1], "children": [1, 2]},
  {"translation": [1, 0, 0], "mesh": 0},
  {"translation": [0, 3, 0], "scale": [0.5, 0.5, 0.5], "mesh": 0}]"#;

fn instanced_obj() -> Scene {
    let (v, q) = cube();
    let mut all: Vec<[f32; 3]> = v
        .iter()
        .map(|p| [2.0 * p[0] + 2.0, 2.0 * p[1], 2.0 * p[2]])
        .collect();
    all.extend(v.iter().map(|p| [p[0], p[1] + 6.0, p[2]]));
    let mut faces = quads(&q);
    faces.extend(
        q.iter()
            .map(|f| f.iter().map(|i| i + 8).collect::<Vec<_>>()),
    );
    load_file(&write("inst.obj", obj_text(&all, &faces).as_bytes()), "c").unwrap()
}

#[test]
fn gltf_embedded_external_and_glb_with_transforms_and_instancing_give_the_obj_scene() {
    let (v, q) = cube();
    let idx = cube_tri_indices(&q);
    let bin = gltf_bin(&v, &idx);
    let obj = instanced_obj();
    let data_uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let embedded = gltf_json(
        Some(&data_uri),
        bin.len(),
        v.len(),
        idx.len(),
        4,
        NODES,
        "[0]",
    );
    write("cube data.bin", &bin);
    let external = gltf_json(
        Some("cube%20data.bin"),
        bin.len(),
        v.len(),
        idx.len(),
        4,
        NODES,
        "[0]",
    );
    let binary = glb(
        &gltf_json(None, bin.len(), v.len(), idx.len(), 4, NODES, "[0]"),
        &bin,
    );
    for p in [
        write("embedded.gltf", embedded.as_bytes()),
        write("external.gltf", external.as_bytes()),
        write("binary.glb", &binary),
    ] {
        let s = load_file(&p, "c").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.triangle_count(), 24);
        assert_eq!(tris(&s), tris(&obj), "{}", p.display());
        assert_eq!(s.bounds, obj.bounds);
    }
}

#[test]
fn gltf_strips_fans_and_rotations() {
    // One quad 0-1-2-3 as a fan (0,1,2)(0,2,3) and as the strip 0,1,3,2:
    // (0,1,3), then (3,1,2) with the odd triangle's first two swapped.
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let one = r#"[{"mesh": 0}]"#;
    let fan = gltf_bin(&v, &[0, 1, 2, 3]);
    let s = load_file(
        &write(
            "fan.glb",
            &glb(&gltf_json(None, fan.len(), 4, 4, 6, one, "[0]"), &fan),
        ),
        "f",
    )
    .unwrap();
    let obj = load_file(
        &write(
            "fan.obj",
            obj_text(&v, &[vec![0, 1, 2], vec![0, 2, 3]]).as_bytes(),
        ),
        "f",
    )
    .unwrap();
    assert_eq!(tris(&s), tris(&obj));
    let strip = gltf_bin(&v, &[0, 1, 3, 2]);
    let s = load_file(
        &write(
            "strip.glb",
            &glb(&gltf_json(None, strip.len(), 4, 4, 5, one, "[0]"), &strip),
        ),
        "s",
    )
    .unwrap();
    let obj = load_file(
        &write(
            "strip.obj",
            obj_text(&v, &[vec![0, 1, 3], vec![3, 1, 2]]).as_bytes(),
        ),
        "s",
    )
    .unwrap();
    assert_eq!(tris(&s), tris(&obj));
    // A quarter turn about +y (quaternion) under a parent translation: (x, y, z) -> (z, y, -x) + (0, 0, 5).
    let rot = r#"[{"translation": [0, 0, 5], "children": [1]}, {"rotation": [0, 0.70710678, 0, 0.70710678], "mesh": 0}]"#;
    let s = load_file(
        &write(
            "rot.glb",
            &glb(&gltf_json(None, fan.len(), 4, 4, 6, rot, "[0]"), &fan),
        ),
        "r",
    )
    .unwrap();
    for (k, p) in v.iter().enumerate() {
        let want = [p[2], p[1], 5.0 - p[0]];
        let got = s.positions[k];
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() < 1e-6,
                "vertex {k}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn gltf_bad_inputs_are_errors_naming_the_file() {
    let (v, q) = cube();
    let idx = cube_tri_indices(&q);
    let bin = gltf_bin(&v, &idx);
    let one = r#"[{"mesh": 0}]"#;
    let good_json = gltf_json(None, bin.len(), v.len(), idx.len(), 4, one, "[0]");
    let mut bad_index = idx.clone();
    bad_index[4] = 8;
    let nan_v: Vec<[f32; 3]> = v
        .iter()
        .enumerate()
        .map(|(i, p)| if i == 3 { [p[0], f32::NAN, p[2]] } else { *p })
        .collect();
    let inf_v: Vec<[f32; 3]> = v
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i == 5 {
                [f32::INFINITY, p[1], p[2]]
            } else {
                *p
            }
        })
        .collect();
    let full = glb(&good_json, &bin);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("trunc.glb", full[..full.len() - 40].to_vec(), "glTF"),
        (
            "past.glb",
            // The index accessor claims more indices than its buffer view holds.
            glb(
                &good_json.replace(
                    "\"count\": 36, \"type\": \"SCALAR\"",
                    "\"count\": 46, \"type\": \"SCALAR\"",
                ),
                &bin,
            ),
            "reads past the end",
        ),
        (
            "index.glb",
            glb(&good_json, &gltf_bin(&v, &bad_index)),
            "index 4 is 8",
        ),
        (
            "nan.glb",
            glb(&good_json, &gltf_bin(&nan_v, &idx)),
            "non-finite",
        ),
        (
            "inf.glb",
            glb(&good_json, &gltf_bin(&inf_v, &idx)),
            "non-finite",
        ),
        (
            "points.glb",
            glb(
                &gltf_json(None, bin.len(), v.len(), idx.len(), 0, one, "[0]"),
                &bin,
            ),
            "no triangles",
        ),
        (
            "malformed.gltf",
            b"{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [".to_vec(),
            "glTF",
        ),
        (
            "shortbin.gltf",
            {
                write("short.bin", &bin[..bin.len() - 8]);
                gltf_json(
                    Some("short.bin"),
                    bin.len(),
                    v.len(),
                    idx.len(),
                    4,
                    one,
                    "[0]",
                )
                .into_bytes()
            },
            "holds",
        ),
        (
            "cycle.glb",
            glb(
                &gltf_json(
                    None,
                    bin.len(),
                    v.len(),
                    idx.len(),
                    4,
                    r#"[{"children": [1]}, {"children": [0], "mesh": 0}]"#,
                    "[0]",
                ),
                &bin,
            ),
            "glTF",
        ),
    ];
    for (name, bytes, what) in cases {
        let e = load_file(&write(name, &bytes), "t")
            .unwrap_err()
            .to_string();
        eprintln!("{e}");
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
}

#[test]
fn unknown_extension_and_load_scene_dispatch() {
    let e = load_file(&write("mesh.stl", b"solid"), "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("mesh.stl") && e.contains(".ply"), "{e}");
    let (v, q) = cube();
    let p = write("dispatch.ply", ply_ascii(&v, &quads(&q)).as_bytes());
    let s = render::load_scene(p.to_str().unwrap(), None).unwrap();
    assert_eq!((s.triangle_count(), s.name.as_str()), (12, "dispatch"));
}

#[test]
fn the_monastery_counts_its_two_vertex_faces_when_present() {
    for s in tests::asset_scenes(&["samurai_monastry"]) {
        assert_eq!(s.triangle_count(), 124_789);
        assert_eq!(s.skipped_faces, 201);
        let info = s.info();
        assert_eq!((info.triangles, info.skipped_faces), (124_789, 201));
    }
}
