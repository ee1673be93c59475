//! The stress cases build, every method survives them (no panic,
//! no error, no NaN/inf in a HitBuffer), and the leak figure means what it says.

use render::stress::{self, StressCase, StressRow};
use render::{HitBuffer, Method};

const SW: u32 = 80;
const SH: u32 = 60;

fn methods() -> Vec<Method> {
    [
        "embree",
        "cpu-cast:bvh",
        "cpu-cast:kdtree",
        "cpu-raster",
        "gpu-cast:bvh",
    ]
    .iter()
    .map(|m| Method::parse(m).unwrap())
    .collect()
}

#[test]
fn every_case_builds_with_cameras_of_at_least_the_size() {
    let names = stress::case_names();
    let cases = stress::cases(SW, SH);
    let assets = render::scene_load::find_assets(None).is_some();
    assert_eq!(cases.len(), names.len() - usize::from(!assets));
    for c in &cases {
        assert!(c.scene.triangle_count() > 0, "{}", c.name);
        assert!(!c.cameras.is_empty(), "{}", c.name);
        for cam in &c.cameras {
            assert!(cam.width >= SW && cam.height >= SH, "{}", c.name);
            assert!(cam.near > 0.0 && cam.far > cam.near, "{}", c.name);
        }
    }
    for name in ["inside_sphere", "inside_box_grid"] {
        assert!(
            cases.iter().any(|c| c.name == name && c.closed_inside),
            "{name}"
        );
    }
    assert!(stress::build_case("no-such-case", SW, SH).is_none());
}

#[test]
fn axis_case_has_exact_zero_direction_components_at_the_centre() {
    let c = stress::build_case("axis_rays", SW, SH).unwrap();
    let cam = &c.cameras[0];
    let r = cam.raygen().ray((cam.width - 1) / 2, (cam.height - 1) / 2);
    assert_eq!((r.dir.x, r.dir.y), (0.0, 0.0));
    assert!(r.dir.z < 0.0);
}

#[test]
fn near_far_case_uses_extreme_planes() {
    let c = stress::build_case("near_far_extreme", SW, SH).unwrap();
    assert_eq!((c.cameras[0].near, c.cameras[0].far), (1e-6, 1e6));
}

#[test]
fn stress_run_has_no_failures_and_no_non_finite_values() {
    let mut with_f64: Vec<Method> = vec![Method::CpuCastBruteF64];
    with_f64.extend(methods());
    let mut rows: Vec<StressRow> = Vec::new();
    for case in stress::cases(SW, SH) {
        let r = stress::run_case(&case, &with_f64);
        assert_eq!(r.len(), with_f64.len());
        rows.extend(r);
    }
    for r in &rows {
        assert!(r.ok(), "{} / {}: {}", r.case, r.method, r.status);
        assert_eq!(r.non_finite, 0, "{} / {} wrote NaN/inf", r.case, r.method);
        assert!(r.errors_vs_f64.is_some() && r.errors_vs_embree.is_some());
        assert!(r.max_rel_err.is_finite());
    }
    // the f64 oracle never leaks where every ray must hit
    for r in rows.iter().filter(|r| r.method == "cpu-cast:brute-f64") {
        let case_closed = stress::build_case(&r.case, SW, SH).unwrap().closed_inside;
        if case_closed {
            assert_eq!(r.leaks, Some(0), "f64 reference leaks in {}", r.case);
            assert_eq!(r.errors_vs_f64, Some(0));
        } else {
            assert_eq!(r.leaks, None);
        }
    }
    let summary: Vec<String> = rows
        .iter()
        .filter(|r| r.errors_vs_f64 != Some(0) || r.leaks.unwrap_or(0) > 0)
        .map(|r| {
            format!(
                "{}/{}: {:?} errors, {:?} leaks",
                r.case, r.method, r.errors_vs_f64, r.leaks
            )
        })
        .collect();
    eprintln!(
        "rows with errors vs f64 or leaks at {SW}x{SH}:\n{}",
        summary.join("\n")
    );
}

/// The leak figure counts real misses: the closed sphere with one face removed leaks
/// through the hole, in the f64 oracle as in every method.
#[test]
fn a_hole_in_the_closed_mesh_shows_up_as_leaks() {
    let c = stress::build_case("inside_sphere", SW, SH).unwrap();
    // the first camera looks down -z from the centre: remove the face its centre ray hits
    let cam = c.cameras[0];
    let hb = Method::CpuCastBruteF64
        .prepare(&c.scene)
        .unwrap()
        .render(&cam)
        .unwrap();
    let centre = ((SH / 2) * SW + SW / 2) as usize;
    let hit = hb.prim[centre];
    assert_ne!(hit, HitBuffer::NONE);
    let mut idx = c.scene.indices.clone();
    idx.remove(hit as usize);
    let scene = render::Scene::from_mesh("holed", "test", c.scene.positions.clone(), idx).unwrap();
    let holed = StressCase {
        name: "holed".into(),
        scene,
        cameras: vec![cam],
        closed_inside: true,
        notes: String::new(),
    };
    let rows = stress::run_case(&holed, &[Method::CpuCastBruteF64, Method::Embree]);
    for r in &rows {
        assert!(r.leaks.unwrap() > 0, "{}: hole not seen", r.method);
    }
}
