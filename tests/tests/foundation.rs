//! Scenes, OBJ errors, cameras, HitBuffer comparison, the two oracles.

use render::scene::SceneError;
use render::{compare, load_scene, Method};
use std::io::Write;
use tests::*;

fn write_obj(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("accel-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::File::create(&p)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    p
}

fn load(p: &std::path::Path) -> Result<render::Scene, SceneError> {
    render::scene_load::load_obj(p, "t")
}

#[test]
fn obj_missing_file_is_an_error_naming_the_file() {
    let e = load(std::path::Path::new("/nonexistent/dir/model.obj")).unwrap_err();
    assert!(matches!(e, SceneError::Missing { .. }));
    assert!(e.to_string().contains("/nonexistent/dir/model.obj"), "{e}");
}

#[test]
fn obj_unparsable_is_an_error() {
    let p = write_obj("bad.obj", "v 1.0 2.0 zz\nv 0 0 0\nv 1 0 0\nf 1 2 3\n");
    let e = load(&p).unwrap_err();
    assert!(matches!(e, SceneError::Parse { .. }), "{e}");
    assert!(e.to_string().contains("bad.obj"));
}

#[test]
fn obj_face_index_out_of_range_is_an_error() {
    let p = write_obj("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n");
    let e = load(&p).unwrap_err();
    match &e {
        SceneError::IndexOutOfRange {
            face,
            index,
            vertices,
            ..
        } => assert_eq!((*face, *index, *vertices), (1, 7, 3)),
        other => panic!("wrong error {other}"),
    }
    assert!(
        e.to_string().contains("range.obj") && e.to_string().contains("face 1"),
        "{e}"
    );
}

#[test]
fn obj_nan_and_inf_coordinates_are_errors() {
    for (name, bad) in [("nan.obj", "nan"), ("inf.obj", "inf")] {
        let p = write_obj(name, &format!("v 0 0 0\nv 1 {bad} 0\nv 0 1 0\nf 1 2 3\n"));
        let e = load(&p).unwrap_err();
        assert!(matches!(e, SceneError::NonFinite { vertex: 1, .. }), "{e}");
        assert!(e.to_string().contains(name));
    }
}

#[test]
fn obj_without_triangles_is_an_error() {
    let p = write_obj("empty.obj", "# nothing\nv 0 0 0\nv 1 0 0\n");
    assert!(matches!(load(&p).unwrap_err(), SceneError::Empty { .. }));
}

#[test]
fn obj_quads_are_triangulated_and_zero_area_counted() {
    let p = write_obj(
        "quad.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 2 2\nf 1 2 3 4\nf 5 5 5\n",
    );
    let s = load(&p).unwrap();
    assert_eq!(s.triangle_count(), 3);
    assert_eq!(s.zero_area, 1);
    assert!(s.summary().contains("1 zero-area"));
}

#[test]
fn unknown_scene_names_the_choices() {
    let e = load_scene("no-such-scene", None).unwrap_err().to_string();
    assert!(e.contains("cornell") && e.contains("dragon"), "{e}");
}

#[test]
fn cornell_box_has_32_triangles_and_sane_bounds() {
    let s = load_scene("cornell", None).unwrap();
    assert_eq!(s.triangle_count(), 32);
    assert_eq!(s.zero_area, 0);
    assert_eq!(s.bounds.min.to_array(), [0.0, 0.0, 0.0]);
    assert_eq!(s.bounds.max.to_array(), [556.0, 548.8, 559.2]);
}

#[test]
fn cornell_box_matches_the_asset_file_when_present() {
    for s in asset_scenes(&["cornell_box_32tri"]) {
        let b = load_scene("cornell", None).unwrap();
        assert_eq!(s.triangle_count(), 32);
        assert_eq!(s.bounds, b.bounds);
        let mut a: Vec<[u32; 3]> = s
            .triangles()
            .v
            .chunks(3)
            .map(|t| [t[0][0].to_bits(), t[1][1].to_bits(), t[2][2].to_bits()])
            .collect();
        let mut c: Vec<[u32; 3]> = b
            .triangles()
            .v
            .chunks(3)
            .map(|t| [t[0][0].to_bits(), t[1][1].to_bits(), t[2][2].to_bits()])
            .collect();
        a.sort();
        c.sort();
        assert_eq!(
            a, c,
            "built-in Cornell box differs from cornell_box_32tri.obj"
        );
    }
}

#[test]
fn procedural_scenes_have_the_asked_size() {
    for (spec, n) in [
        ("sphere:1000", 1000),
        ("sphere:100000", 100_000),
        ("knot:5000", 5000),
        ("knot:1000000", 1_000_000),
    ] {
        let s = load_scene(spec, None).unwrap();
        let got = s.triangle_count();
        assert!(
            got >= n * 9 / 10 && got <= n * 12 / 10,
            "{spec}: {got} triangles"
        );
        assert_eq!(s.zero_area, 0, "{spec}");
    }
}

#[test]
fn embree_and_brute_f64_agree_on_builtin_scenes() {
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let mut f = Method::CpuCastBruteF64.prepare(&scene).unwrap();
        for (view, cam) in cameras(&scene, W, H) {
            let a = f.render(&cam).unwrap();
            let r = e.render(&cam).unwrap();
            let c = compare(&a, &r);
            eprintln!(
                "{} {}: coverage {:.3}, ties {} ({} depth, {} edge), max rel t {:.2e}",
                scene.name,
                view.name(),
                r.coverage(),
                c.ties(),
                c.depth_ties,
                c.edge_ties,
                c.max_rel_t_err
            );
            assert_eq!(c.errors, 0, "{} {}: {:?}", scene.name, view.name(), c);
            assert!(
                r.coverage() > 0.05,
                "{} {}: coverage {}",
                scene.name,
                view.name(),
                r.coverage()
            );
            assert!(
                c.max_rel_t_err < 1e-5,
                "{} {}: {:?}",
                scene.name,
                view.name(),
                c
            );
            assert_eq!(a.non_finite() + r.non_finite(), 0);
        }
    }
}

#[test]
fn embree_on_dragon_has_plausible_coverage() {
    for scene in asset_scenes(&["dragon"]) {
        assert_eq!(scene.triangle_count(), 100_000);
        let mut e = Method::Embree.prepare(&scene).unwrap();
        for (view, cam) in cameras(&scene, 320, 180) {
            let cov = e.render(&cam).unwrap().coverage();
            eprintln!("dragon {}: coverage {cov:.3}", view.name());
            assert!(
                cov > 0.05 && cov < 0.9,
                "dragon {}: coverage {cov}",
                view.name()
            );
        }
    }
}

#[test]
fn zoom50_covers_more_pixels_than_base() {
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let cams = cameras(&scene, W, H);
        let base = e.render(&cams[0].1).unwrap().coverage();
        let zoom = e.render(&cams[1].1).unwrap().coverage();
        assert!(zoom >= base, "{}: zoom {zoom} < base {base}", scene.name);
    }
}

#[test]
fn every_method_name_parses_back() {
    for m in Method::all() {
        assert_eq!(Method::parse(&m.name()).unwrap(), m);
    }
    assert!(Method::parse("nope").is_err());
}
