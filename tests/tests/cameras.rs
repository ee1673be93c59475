//! Cameras placed by hand and camera files (`render::camera_spec`): parsing,
//! every refusal naming its file or flag, the built-in views unchanged, and a free
//! camera rendering the same pixels in a ray caster, a rasterizer and Embree.

use glam::Vec3;
use render::camera_spec::{
    load_camera_file, parse_camera_json, shipped_camera_file, CameraRequest, FreeCamera, NamedView,
    ViewKind,
};
use render::{camera_for, compare, load_scene, Camera, Method, View};

fn same(a: &Camera, b: &Camera) {
    let bits = |v: Vec3| v.to_array().map(f32::to_bits);
    assert_eq!(bits(a.eye), bits(b.eye));
    assert_eq!(bits(a.forward), bits(b.forward));
    assert_eq!(bits(a.right), bits(b.right));
    assert_eq!(bits(a.up), bits(b.up));
    assert_eq!(
        [a.fov_y, a.near, a.far].map(f32::to_bits),
        [b.fov_y, b.near, b.far].map(f32::to_bits)
    );
    assert_eq!((a.width, a.height), (b.width, b.height));
}

#[test]
fn a_camera_file_parses_as_a_list_or_an_object() {
    let list = r#"[{"name": "base"}, {"name": "in", "eye": [1, 2, 3], "target": [4, 2, 3]},
                   {"name": "tilted", "eye": [0, 0, 0], "target": [0, 0, -1], "up": [1, 1, 0], "fov_deg": 70}]"#;
    let v = parse_camera_json(list, "list.json").unwrap();
    assert_eq!(
        v.iter().map(|x| x.name.as_str()).collect::<Vec<_>>(),
        ["base", "in", "tilted"]
    );
    assert_eq!(v[0].kind, ViewKind::Builtin(View::Base));
    match v[1].kind {
        ViewKind::Free(f) => {
            assert_eq!((f.up, f.fov_deg), (Vec3::Y, 45.0));
            assert_eq!(f.eye, Vec3::new(1.0, 2.0, 3.0));
        }
        _ => panic!("not free"),
    }
    let obj = format!(r#"{{"scene": "x", "notes": "n", "views": {list}}}"#);
    assert_eq!(parse_camera_json(&obj, "obj.json").unwrap(), v);
}

#[test]
fn bad_camera_files_are_refused_naming_the_file_and_the_view() {
    let cases = [
        (
            r#"[{"name": "a", "eye": [1, 2, 3], "target": [1, 2, 3]}]"#,
            "same point",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [0, 5, 0]}]"#,
            "parallel",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0], "up": [0, 0, 0]}]"#,
            "zero or parallel",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0], "fov_deg": 180}]"#,
            "outside (0, 180)",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0], "fov_deg": 0}]"#,
            "outside (0, 180)",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0], "fov_deg": -10}]"#,
            "outside (0, 180)",
        ),
        (
            r#"[{"name": "a", "eye": [0, 1e39, 0], "target": [1, 0, 0]}]"#,
            "not finite",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0]}]"#,
            "needs 'eye' and 'target'",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0], "fov": 50}]"#,
            "unknown field",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0]}, {"name": "a", "eye": [0, 0, 0], "target": [0, 0, 1]}]"#,
            "used twice",
        ),
        (
            r#"[{"name": "base", "eye": [0, 0, 0], "target": [1, 0, 0]}]"#,
            "built-in view",
        ),
        (
            r#"[{"name": "a b", "eye": [0, 0, 0], "target": [1, 0, 0]}]"#,
            "view name",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0], "target": [1, 0, 0]}]"#,
            "not a camera file",
        ),
        (
            r#"[{"name": "a", "eye": [0, 0, 0], "target": [1, 0, 0]"#,
            "not a camera file",
        ),
        ("[]", "no views"),
        ("{}", "not a camera file"),
    ];
    for (text, what) in cases {
        let e = parse_camera_json(text, "cams.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cams.json: ") && e.contains(what),
            "{text}: {e}"
        );
    }
    let e = load_camera_file(std::path::Path::new("/no/such/cams.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/no/such/cams.json") && e.contains("cannot read"),
        "{e}"
    );
}

fn req(eye: Option<&str>, target: Option<&str>) -> CameraRequest {
    CameraRequest {
        eye: eye.map(String::from),
        target: target.map(String::from),
        ..Default::default()
    }
}

#[test]
fn camera_flags_are_checked() {
    let free = req(Some("0,1.7,0"), Some("30,5,30"))
        .select("cornell")
        .unwrap();
    assert_eq!(free.name, "custom");
    let cases: Vec<(CameraRequest, &str)> = vec![
        (req(Some("1,2,3"), None), "--eye: needs --target"),
        (req(None, Some("1,2,3")), "--target: needs --eye"),
        (
            req(Some("1,2"), Some("1,2,3")),
            "--eye: '1,2': expected three numbers",
        ),
        (
            req(Some("1,nan,3"), Some("1,2,3")),
            "--eye: '1,nan,3' has a NaN",
        ),
        (
            req(Some("1,2,3"), Some("1,inf,3")),
            "--target: '1,inf,3' has a NaN",
        ),
        (req(Some("1,2,3"), Some("1,2,3")), "same point"),
        (
            CameraRequest {
                fov: Some(60.0),
                ..Default::default()
            },
            "--up/--fov",
        ),
        (
            CameraRequest {
                fov: Some(200.0),
                ..req(Some("0,0,0"), Some("1,0,0"))
            },
            "outside (0, 180)",
        ),
        (
            CameraRequest {
                up: Some("1,0,0".into()),
                ..req(Some("0,0,0"), Some("1,0,0"))
            },
            "parallel",
        ),
        (
            CameraRequest {
                view: Some("base".into()),
                ..req(Some("0,0,0"), Some("1,0,0"))
            },
            "--view: 'base' and --eye",
        ),
        (
            CameraRequest {
                view: Some("nowhere".into()),
                ..Default::default()
            },
            "unknown view 'nowhere' for cornell; the views are: base, zoom50",
        ),
    ];
    for (r, what) in cases {
        let e = r.select("cornell").unwrap_err().to_string();
        assert!(e.contains(what), "{r:?}: {e}");
    }
}

#[test]
fn the_builtin_views_are_unchanged_and_up_y_is_look_at() {
    let s = load_scene("knot:2000", None).unwrap();
    for v in View::ALL {
        same(
            &NamedView::builtin(v).camera(&s, 64, 48),
            &camera_for(&s, v, 64, 48),
        );
        let r = CameraRequest {
            view: Some(v.name().into()),
            ..Default::default()
        };
        same(
            &r.select(&s.name).unwrap().camera(&s, 64, 48),
            &camera_for(&s, v, 64, 48),
        );
    }
    let (e, t) = (Vec3::new(0.3, 0.2, 5.0), Vec3::new(0.0, 0.1, 0.0));
    let f = FreeCamera::new(e, t, Vec3::Y, 60.0).unwrap();
    let c = f.camera(&s, 64, 48);
    same(&c, &Camera::look_at(e, t, 60.0, 64, 48, c.near, c.far));
}

#[test]
fn the_shipped_monastery_cameras_have_courtyard_views_at_eye_height() {
    let p = shipped_camera_file("samurai_monastry").expect("assets/cameras/samurai_monastry.json");
    let views = load_camera_file(&p).unwrap();
    assert!(views
        .iter()
        .any(|v| v.kind == ViewKind::Builtin(View::Base)));
    let inside: Vec<_> = views
        .iter()
        .filter_map(|v| match v.kind {
            ViewKind::Free(f) if f.eye.y == 1.7 => Some(f),
            _ => None,
        })
        .collect();
    assert!(inside.len() >= 2, "{views:?}");
    // --view finds them without --cameras.
    let r = CameraRequest {
        view: Some("courtyard_ne".into()),
        ..Default::default()
    };
    assert_eq!(r.select("samurai_monastry").unwrap().name, "courtyard_ne");
}

#[test]
fn a_free_camera_inside_the_cornell_box_renders_the_same_pixels_everywhere() {
    let s = load_scene("cornell", None).unwrap();
    let up = "0,0,1".to_string();
    let r = CameraRequest {
        up: Some(up),
        fov: Some(80.0),
        ..req(Some("278,100,280"), Some("100,500,500"))
    };
    let cam = r.select(&s.name).unwrap().camera(&s, 64, 48);
    let reference = Method::Embree.prepare(&s).unwrap().render(&cam).unwrap();
    assert!(reference.coverage() > 0.99);
    for m in ["cpu-cast:bvh", "cpu-raster"] {
        let hb = Method::parse(m)
            .unwrap()
            .prepare(&s)
            .unwrap()
            .render(&cam)
            .unwrap();
        let c = compare(&hb, &reference);
        assert_eq!(c.errors, 0, "{m}: {c:?}");
    }
}
