//! Scene analysis (topology, the per-view pass), the stage plan's rules, and the `auto`
//! method against Embree.

use glam::Vec3;
use render::analysis::{
    classify, MeshTopology, RoundingClass, SceneAnalysis, StagePlan, ViewFrame, BIN_SIZE,
    STRUCTURE_THRESHOLD,
};
use render::{compare, load_scene, Camera, Method, Scene};
use tests::*;

fn base_analysis(s: &Scene) -> SceneAnalysis {
    let (_, cam) = cameras(s, W, H).remove(0);
    SceneAnalysis::of(s, &cam)
}

#[test]
fn builtin_sphere_and_knot_are_closed_consistent_outward_and_not_two_sided() {
    for spec in ["sphere:2000", "knot:3000", "sphere:100", "knot:500"] {
        let s = load_scene(spec, None).unwrap();
        let a = base_analysis(&s);
        eprintln!("{}", a.summary());
        assert!(
            a.closed,
            "{spec}: {} boundary, {} non-manifold edges",
            a.boundary_edges, a.non_manifold_edges
        );
        assert!(
            a.consistent_winding,
            "{spec}: {} inconsistent edges",
            a.inconsistent_edges
        );
        assert!(
            a.signed_volume > 0.0,
            "{spec}: inward, volume {}",
            a.signed_volume
        );
        assert!(a.outward);
        assert_eq!(a.degenerate, 0, "{spec}");
        // builtin.rs marks them one-sided: the analysis must agree.
        assert!(!s.two_sided, "{spec}");
        let plan = StagePlan::from(&a);
        assert!(plan.cull_allowed.value, "{}", plan.explain());
        assert!(plan.structure_needed.value);
    }
}

#[test]
fn topology_once_per_scene_gives_the_analysis_of_each_view() {
    for s in builtin_scenes() {
        let topo = MeshTopology::of(&s);
        assert_eq!(topo.closed(), !s.name.starts_with("cornell"), "{}", s.name);
        for (v, cam) in cameras(&s, W, H) {
            let a = SceneAnalysis::of_view(&s, &topo, &cam);
            assert_eq!(a, SceneAnalysis::of(&s, &cam), "{} {}", s.name, v.name());
            assert_eq!(StagePlan::of_view(&s, &topo, &cam), StagePlan::from(&a));
            // The per-view pass is the sum of one pure classification per triangle.
            let frame = ViewFrame::of(&cam);
            let classes: Vec<_> = s
                .indices
                .iter()
                .map(|f| classify(&frame, f.map(|i| s.positions[i as usize]), topo.outward()))
                .collect();
            assert_eq!(classes.iter().filter(|c| c.outside).count(), a.outside);
            assert_eq!(
                classes.iter().filter(|c| c.near_touching).count(),
                a.near_touching
            );
            assert_eq!(
                classes
                    .iter()
                    .filter(|c| c.rounding == RoundingClass::Inside)
                    .count(),
                a.robust_inside
            );
            assert_eq!(
                classes.iter().filter(|c| c.footprint.is_some()).count(),
                a.sizes.count
            );
        }
    }
}

#[test]
fn cornell_box_is_open_and_never_culled() {
    let s = load_scene("cornell", None).unwrap();
    for (v, cam) in cameras(&s, W, H) {
        let a = SceneAnalysis::of(&s, &cam);
        eprintln!("{} {}", v.name(), a.summary());
        assert!(!a.closed);
        assert!(a.boundary_edges > 0);
        assert!(!a.outward);
        let plan = StagePlan::from(&a);
        assert!(!plan.cull_allowed.value, "{}", plan.explain());
        assert!(plan.cull_allowed.reason.contains("open"));
        assert_eq!(a.triangles, 32);
        // Measured: a structure already pays at 32 triangles (analysis::STRUCTURE_THRESHOLD).
        assert!(32 >= STRUCTURE_THRESHOLD && plan.structure_needed.value);
    }
    assert!(s.two_sided);
}

#[test]
fn reversed_winding_is_inward_and_flipping_one_triangle_is_inconsistent() {
    let mut s = load_scene("sphere:500", None).unwrap();
    for f in s.indices.iter_mut() {
        f.swap(1, 2);
    }
    let a = base_analysis(&s);
    assert!(
        a.closed && a.consistent_winding && !a.outward,
        "{}",
        a.summary()
    );
    assert!(!StagePlan::from(&a).cull_allowed.value);
    s.indices[7].swap(1, 2);
    let a = base_analysis(&s);
    assert!(!a.consistent_winding);
    assert_eq!(a.inconsistent_edges, 3);
}

fn far_camera() -> Camera {
    Camera::look_at(Vec3::new(0.3, 0.2, 6.0), Vec3::ZERO, 45.0, W, H, 0.1, 100.0)
}

#[test]
fn scene_fully_in_front_crosses_no_plane_and_skips_clipping() {
    let s = load_scene("sphere:2000", None).unwrap();
    let a = SceneAnalysis::of(&s, &far_camera());
    eprintln!("{}", a.summary());
    assert_eq!(a.planes_crossed, [0; 6]);
    assert_eq!(a.outside, 0);
    assert_eq!(a.inside, a.triangles);
    assert_eq!(a.sizes.count, a.triangles);
    let plan = StagePlan::from(&a);
    assert!(!plan.clip_needed.value, "{}", plan.explain());
    assert!(plan.explain().contains("clip: no"));
}

#[test]
fn sphere_base_view_needs_no_clip_and_zoom50_crosses_top_and_bottom() {
    // The camera frames the bounding sphere of the bounding box (radius sqrt(3) for the
    // unit sphere): 2.2 of those radii away the sphere is wholly inside the frustum;
    // at half that distance it is taller than the 45 degree vertical field of view.
    let s = load_scene("sphere:2000", None).unwrap();
    let cams = cameras(&s, W, H);
    let base = SceneAnalysis::of(&s, &cams[0].1);
    eprintln!("{}", base.summary());
    assert_eq!(base.planes_crossed, [0; 6]);
    assert!(!StagePlan::from(&base).clip_needed.value);
    let zoom = SceneAnalysis::of(&s, &cams[1].1);
    eprintln!("{}", zoom.summary());
    assert_eq!(zoom.planes_crossed[0], 0, "near");
    assert!(
        zoom.planes_crossed[4] > 0 && zoom.planes_crossed[5] > 0,
        "{}",
        zoom.summary()
    );
    assert!(StagePlan::from(&zoom).clip_needed.value);
}

#[test]
fn triangle_through_the_camera_crosses_the_near_plane() {
    // Eye at z = 6 looking down -z: one vertex in front, two behind the eye.
    let s = Scene::from_mesh(
        "near",
        "test",
        vec![[0.0, 0.0, 0.0], [0.5, 0.0, 8.0], [-0.5, 0.2, 8.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let a = SceneAnalysis::of(&s, &far_camera());
    eprintln!("{}", a.summary());
    assert_eq!(a.planes_crossed[0], 1, "{}", a.summary());
    assert_eq!(a.inside, 0);
    // Not wholly in front of the near plane: no projected size.
    assert_eq!(a.sizes.count, 0);
    let plan = StagePlan::from(&a);
    assert!(plan.clip_needed.value && plan.clip_needed.reason.contains("near"));

    // The Cornell box in the zoom50 view: whatever it crosses, the plan must clip
    // exactly when the analysis reports a crossing.
    let c = load_scene("cornell", None).unwrap();
    for (v, cam) in cameras(&c, W, H) {
        let a = SceneAnalysis::of(&c, &cam);
        eprintln!("cornell {}: {}", v.name(), a.summary());
        assert_eq!(StagePlan::from(&a).clip_needed.value, a.crosses_any_plane());
    }
}

#[test]
fn triangle_behind_the_camera_is_outside_not_crossing() {
    let s = Scene::from_mesh(
        "behind",
        "test",
        vec![[0.0, 0.0, 8.0], [0.5, 0.0, 8.0], [-0.5, 0.2, 9.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let a = SceneAnalysis::of(&s, &far_camera());
    assert_eq!(a.outside, 1);
    assert_eq!(a.planes_crossed, [0; 6]);
    assert_eq!(a.coverage, 0.0);
}

#[test]
fn huge_triangle_is_larger_than_a_bin_and_covers_the_image() {
    // Far larger than the view at z = 0 (the view is about 5 x 3.7 units there).
    let s = Scene::from_mesh(
        "huge",
        "test",
        vec![
            [-100.0, -100.0, 0.0],
            [100.0, -100.0, 0.0],
            [0.0, 100.0, 0.0],
        ],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let a = SceneAnalysis::of(&s, &far_camera());
    eprintln!("{}", a.summary());
    const { assert!(W > BIN_SIZE) };
    assert_eq!(a.sizes.larger_than_bin, 1);
    assert_eq!(a.sizes.max, (W * H) as f64);
    assert!(a.coverage > 0.999, "{}", a.coverage);
    assert!((a.depth_complexity - 1.0).abs() < 1e-9);
    // It crosses the four side planes (but not near or far).
    assert_eq!(a.planes_crossed, [0, 0, 1, 1, 1, 1]);
    // A small one at the centre fits a bin.
    let s = Scene::from_mesh(
        "small",
        "test",
        vec![[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.0, 0.1, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let a = SceneAnalysis::of(&s, &far_camera());
    assert_eq!(a.sizes.larger_than_bin, 0);
    assert!(a.sizes.max > 1.0 && a.sizes.max < 400.0, "{}", a.sizes.max);
}

#[test]
fn coverage_estimate_matches_embree_and_depth_complexity_is_sane() {
    for s in builtin_scenes() {
        for (v, cam, hb) in views_with_references(&s, W, H) {
            let a = SceneAnalysis::of(&s, &cam);
            eprintln!(
                "{} {}: coverage est {:.4} embree {:.4}, depth complexity {:.2}",
                s.name,
                v.name(),
                a.coverage,
                hb.coverage(),
                a.depth_complexity
            );
            assert!(
                (a.coverage - hb.coverage()).abs() < 0.03,
                "{} {}: {} vs {}",
                s.name,
                v.name(),
                a.coverage,
                hb.coverage()
            );
            assert!(a.depth_complexity >= 1.0);
            if a.outward {
                // Front faces of a convex sphere overlap only along shared edges; the
                // knot folds over itself a few times.
                let max = if s.name.starts_with("sphere") {
                    1.2
                } else {
                    4.0
                };
                assert!(a.depth_complexity < max, "{}", a.summary());
            }
            let j = a.to_json();
            assert!(j.contains("\"planes_crossed\""));
        }
    }
}

#[test]
fn auto_is_registered_and_matches_embree_on_every_builtin_scene_and_view() {
    assert_eq!(Method::parse("auto").unwrap(), Method::Auto);
    assert!(Method::all().contains(&Method::Auto));
    let model = render::analysis::CostModel::shipped();
    assert!(
        !model.methods.is_empty(),
        "assets/cost_model.json has no methods"
    );
    // CPU brute force is measured on the Cornell box only (skipped above
    // --max-brute-work elsewhere): no triangle term, so it is no candidate. GPU brute
    // force (both intersection variants) runs on every scene.
    assert!(
        model.methods.iter().all(|m| {
            let k = Method::parse(&m.method).unwrap();
            m.rows >= 3 && (!k.is_brute() || k.family() == render::method::Family::GpuCast)
        }),
        "{:?}",
        model.methods.iter().map(|m| &m.method).collect::<Vec<_>>()
    );
    assert!(model
        .methods
        .iter()
        .all(|m| m.a >= 0.0 && m.b >= 0.0 && m.c >= 0.0));
    for s in builtin_scenes() {
        let mut auto = Method::Auto.prepare(&s).unwrap();
        for (v, cam, r) in views_with_references(&s, W, H) {
            let hb = auto.render(&cam).unwrap();
            let c = compare(&hb, &r);
            let notes = auto.build_info().notes;
            eprintln!(
                "{} {}: {} errors, {} ties; {}",
                s.name,
                v.name(),
                c.errors,
                c.ties(),
                notes
            );
            assert_eq!(c.errors, 0, "{} {}: {notes}", s.name, v.name());
            assert_eq!(hb.non_finite(), 0);
            let picked = notes
                .strip_prefix("auto picked ")
                .and_then(|r| r.split_whitespace().next())
                .unwrap_or_else(|| panic!("notes do not name the pick: {notes}"));
            let m = Method::parse(picked).unwrap();
            assert!(m != Method::Auto && !m.is_reference());
            assert_eq!(m.is_gpu(), render::auto::uses_gpu(), "{notes}");
            assert!(notes.contains("predicted ms"));
        }
    }
}
