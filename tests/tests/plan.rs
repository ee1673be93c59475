//! The renderers read the stage plan (`render::plan`) and leave out what
//! a scene and view do not need, with the same HitBuffer bits as with the plan off.
//!
//! Plan off is `Method::prepare` / `set_plan(None)`: every frustum stage, no culling,
//! the structure built, default bin and tile sizes. What each renderer actually did is
//! read from its own counters and state (`Renderer::plan_use`), not from the plan.

use glam::Vec3;
use render::analysis::{SceneAnalysis, StagePlan, STRUCTURE_THRESHOLD};
use render::methods::Renderer;
use render::raster::tiled::{TiledParams, TiledRenderer};
use render::{load_scene, Camera, HitBuffer, Method, Scene};
use tests::*;

/// Every method but the two references (whose plan is "every stage" by definition).
fn planned_methods() -> Vec<Method> {
    Method::all()
        .into_iter()
        .filter(|m| !m.is_reference())
        .collect()
}

fn is_rasterizer(m: &Method) -> bool {
    matches!(
        m,
        Method::CpuRaster | Method::GpuRasterTriangle | Method::GpuRasterTiled | Method::HwRaster
    )
}

/// The rasterizers that count culled and clipped triangles themselves.
fn counting_rasterizers() -> [Method; 3] {
    [
        Method::CpuRaster,
        Method::GpuRasterTriangle,
        Method::GpuRasterTiled,
    ]
}

/// The built-in scenes: the three of the other tests, a closed mesh below the structure
/// threshold (sphere:8, 8 triangles) and the coarsest knot (48 triangles).
fn plan_scenes() -> Vec<Scene> {
    let mut v = builtin_scenes();
    let tiny = load_scene("sphere:8", None).unwrap();
    assert!(tiny.triangle_count() < STRUCTURE_THRESHOLD);
    v.push(tiny);
    v.push(load_scene("knot:48", None).unwrap());
    v
}

fn assert_same_bits(a: &HitBuffer, b: &HitBuffer, what: &str) {
    let d = a.bit_differences(b);
    assert_eq!(d, 0, "{what}: {d} pixels differ in id, t, u or v bits");
}

/// Renders `cam` with the plan on (the instance given the plan), then off on the same
/// instance, and checks both against a renderer prepared plain (plan off).
fn on_off(m: Method, scene: &Scene, cam: &Camera, plan: &StagePlan) -> (HitBuffer, String) {
    let label = format!("{} on {}", m.name(), scene.name);
    let mut on = m.prepare_with(scene, Some(plan)).unwrap();
    let hb_on = on.render(cam).unwrap();
    let used = on.plan_use();
    assert!(used.plan_on, "{label}: {used:?}");
    on.set_plan(None).unwrap();
    let hb_off_same = on.render(cam).unwrap();
    assert!(!on.plan_use().plan_on, "{label}");
    let hb_plain = m.prepare(scene).unwrap().render(cam).unwrap();
    assert_same_bits(&hb_on, &hb_plain, &format!("{label}: plan on vs plan off"));
    assert_same_bits(
        &hb_off_same,
        &hb_plain,
        &format!("{label}: set_plan(None) vs prepare"),
    );
    assert_eq!(hb_on.non_finite(), 0);
    (hb_on, used.summary())
}

#[test]
fn plan_on_and_off_give_the_same_bits_for_every_method_scene_and_view() {
    let methods = planned_methods();
    assert!(methods.len() >= 13, "{methods:?}");
    let mut skipped_something = 0;
    for scene in plan_scenes() {
        for (view, cam) in cameras(&scene, W, H) {
            let plan = StagePlan::of(&scene, &cam);
            eprintln!("{} {}:\n{}", scene.name, view.name(), plan.explain());
            for &m in &methods {
                let (_, summary) = on_off(m, &scene, &cam, &plan);
                eprintln!("  {}: {summary}", m.name());
                skipped_something += summary.contains("left out") as usize;
            }
        }
    }
    // The plan must actually leave something out somewhere, or the test proves nothing.
    assert!(skipped_something > 20, "{skipped_something}");
}

#[test]
fn plan_skips_clipping_for_a_fully_visible_scene_and_clips_where_needed() {
    // sphere:2000, base view: wholly inside the frustum. zoom50: it crosses the top and
    // bottom planes (tests/tests/analysis.rs).
    let scene = load_scene("sphere:2000", None).unwrap();
    let cams = cameras(&scene, W, H);
    let base = StagePlan::of(&scene, &cams[0].1);
    assert!(!base.clip_needed.value, "{}", base.explain());
    assert!(!base.frustum_test_needed.value, "{}", base.explain());
    let zoom = StagePlan::of(&scene, &cams[1].1);
    assert!(zoom.clip_needed.value, "{}", zoom.explain());
    for m in counting_rasterizers() {
        let mut r = m.prepare_with(&scene, Some(&base)).unwrap();
        r.render(&cams[0].1).unwrap();
        let u = r.plan_use();
        eprintln!("{} base: {}", m.name(), u.summary());
        assert!(
            u.skipped.iter().any(|s| s.starts_with("clipping")),
            "{}: {u:?}",
            m.name()
        );
        assert!(u.skipped.iter().any(|s| s.starts_with("frustum test")));
        assert_eq!(u.triangles_clipped, Some(0));
        // zoom50 with its own plan: the renderer clips, and says so.
        r.set_plan(Some(&zoom)).unwrap();
        r.render(&cams[1].1).unwrap();
        let u = r.plan_use();
        eprintln!("{} zoom50: {}", m.name(), u.summary());
        assert!(
            !u.skipped.iter().any(|s| s.starts_with("clipping")),
            "{u:?}"
        );
        assert!(u.triangles_clipped.unwrap() > 0, "{}: {u:?}", m.name());
    }
}

#[test]
fn plan_never_skips_clipping_or_culls_when_the_near_plane_is_crossed() {
    for name in ["near_crossing", "inside_sphere", "inside_box_grid"] {
        let case = render::stress::build_case(name, W, H).unwrap();
        for (k, cam) in case.cameras.iter().enumerate() {
            let a = SceneAnalysis::of(&case.scene, cam);
            let plan = StagePlan::from(&a);
            eprintln!("{name} camera {k}: {}\n{}", a.summary(), plan.explain());
            assert!(a.near_touching > 0, "{name}");
            assert!(plan.clip_needed.value, "{name}: {}", plan.explain());
            assert!(!plan.cull_allowed.value, "{name}: {}", plan.explain());
            if name == "near_crossing" {
                assert!(a.planes_crossed[0] > 0);
            }
            for m in planned_methods().into_iter().filter(is_rasterizer) {
                let mut r = m.prepare_with(&case.scene, Some(&plan)).unwrap();
                let on = r.render(cam).unwrap();
                let u = r.plan_use();
                assert!(
                    !u.skipped.iter().any(|s| s.starts_with("clipping")),
                    "{name} {}: {u:?}",
                    m.name()
                );
                assert!(!u.culling, "{name} {}: {u:?}", m.name());
                if name == "near_crossing" && m != Method::HwRaster {
                    assert!(u.triangles_clipped.unwrap() > 0, "{}: {u:?}", m.name());
                }
                let off = m.prepare(&case.scene).unwrap().render(cam).unwrap();
                assert_same_bits(&on, &off, &format!("{name} camera {k} {}", m.name()));
            }
        }
    }
}

/// Every stress case and camera: each rasterizer gives the same bits with the plan on
/// and off (offsets of 10^6 and more, slivers, z-fighting, near/far extremes, ...).
#[test]
fn stress_cases_give_the_same_bits_with_the_plan_on_and_off() {
    let methods: Vec<Method> = planned_methods()
        .into_iter()
        .filter(is_rasterizer)
        .collect();
    for case in render::stress::cases(W, H) {
        if case.scene.triangle_count() > 20_000 {
            continue; // teapot_in_stadium, when the assets exist: covered by the report
        }
        for (k, cam) in case.cameras.iter().enumerate() {
            let plan = StagePlan::of(&case.scene, cam);
            for &m in &methods {
                let mut r = m.prepare_with(&case.scene, Some(&plan)).unwrap();
                let on = match r.render(cam) {
                    Ok(hb) => hb,
                    // llvmpipe's loop cap on huge triangles is reported, not hidden, by
                    // the GPU rasterizers; it is the same with the plan off.
                    Err(e) => {
                        eprintln!("{} {k} {}: {e:#}", case.name, m.name());
                        assert!(m.prepare(&case.scene).unwrap().render(cam).is_err());
                        continue;
                    }
                };
                let u = r.plan_use();
                let off = m.prepare(&case.scene).unwrap().render(cam).unwrap();
                eprintln!("{} camera {k} {}: {}", case.name, m.name(), u.summary());
                assert_same_bits(&on, &off, &format!("{} camera {k} {}", case.name, m.name()));
            }
        }
    }
}

/// A sphere with the cap facing the camera removed: open, and the inside of the far
/// half, its back faces, is what the camera sees.
fn open_bowl(cam_dir: Vec3) -> Scene {
    let s = load_scene("sphere:2000", None).unwrap();
    let indices: Vec<[u32; 3]> = s
        .indices
        .iter()
        .copied()
        .filter(|f| {
            let c = f
                .iter()
                .map(|&i| Vec3::from_array(s.positions[i as usize]))
                .sum::<Vec3>()
                / 3.0;
            c.normalize().dot(cam_dir) < 0.5
        })
        .collect();
    Scene::from_mesh("open_bowl", "test", s.positions.clone(), indices).unwrap()
}

/// Pixels whose triangle faces away from the eye.
fn back_face_pixels(hb: &HitBuffer, scene: &Scene, eye: Vec3) -> usize {
    let tris = scene.triangles();
    hb.prim
        .iter()
        .filter(|&&p| p != HitBuffer::NONE)
        .filter(|&&p| {
            let [a, b, c] = tris.verts(p as usize);
            (b - a).cross(c - a).dot(eye - a) < 0.0
        })
        .count()
}

#[test]
fn culling_is_never_applied_to_open_meshes_and_is_applied_to_closed_ones() {
    let sphere = load_scene("sphere:2000", None).unwrap();
    let (_, cam) = cameras(&sphere, W, H).remove(0);
    let bowl = open_bowl((cam.eye - Vec3::ZERO).normalize());
    let cornell = load_scene("cornell", None).unwrap();
    for scene in [&bowl, &cornell] {
        for (view, cam) in cameras(scene, W, H) {
            let a = SceneAnalysis::of(scene, &cam);
            let plan = StagePlan::from(&a);
            assert!(!a.closed, "{}", scene.name);
            assert!(!plan.cull_allowed.value);
            for m in planned_methods().into_iter().filter(is_rasterizer) {
                let mut r = m.prepare_with(scene, Some(&plan)).unwrap();
                let on = r.render(&cam).unwrap();
                let u = r.plan_use();
                let label = format!("{} {} {}", scene.name, view.name(), m.name());
                assert!(!u.culling, "{label}: {u:?}");
                if m != Method::HwRaster {
                    assert_eq!(u.back_faces_culled, Some(0), "{label}: {u:?}");
                }
                let off = m.prepare(scene).unwrap().render(&cam).unwrap();
                assert_same_bits(&on, &off, &label);
                if scene.name == "open_bowl" {
                    let n = back_face_pixels(&on, scene, cam.eye);
                    eprintln!("{label}: {n} pixels show a back face");
                    assert!(n > 500, "{label}: the bowl's inside is missing ({n} px)");
                }
            }
        }
    }
    // The closed sphere: the plan allows culling and the software rasterizers do cull
    // (so the counters above could have caught a wrong cull); hw-raster does not (its
    // snapped silhouettes would change a pixel), and says so.
    let plan = StagePlan::of(&sphere, &cam);
    assert!(plan.cull_allowed.value, "{}", plan.explain());
    for m in planned_methods().into_iter().filter(is_rasterizer) {
        let mut r = m.prepare_with(&sphere, Some(&plan)).unwrap();
        let hb = r.render(&cam).unwrap();
        let u = r.plan_use();
        if m == Method::HwRaster {
            assert!(!u.culling && u.note.contains("not applied"), "{u:?}");
            continue;
        }
        assert!(u.culling, "{}: {u:?}", m.name());
        assert!(
            u.back_faces_culled.unwrap() as usize > sphere.triangle_count() / 3,
            "{}: {u:?}",
            m.name()
        );
        assert_eq!(back_face_pixels(&hb, &sphere, cam.eye), 0, "{}", m.name());
    }
}

#[test]
fn ray_casters_skip_the_structure_below_the_threshold() {
    let small = load_scene("sphere:8", None).unwrap();
    let big = load_scene("sphere:2000", None).unwrap();
    for m in planned_methods() {
        let (Method::CpuCast(k, _) | Method::GpuCast(k, _)) = m else {
            continue;
        };
        if k == accel::StructureKind::Brute {
            continue;
        }
        for (scene, skip) in [(&small, true), (&big, false)] {
            let (_, cam) = cameras(scene, W, H).remove(0);
            let plan = StagePlan::of(scene, &cam);
            assert_eq!(plan.structure_needed.value, !skip);
            let r = m.prepare_with(scene, Some(&plan)).unwrap();
            let u = r.plan_use();
            let info = r.build_info();
            eprintln!(
                "{} on {}: {}; build {} ms, {} bytes",
                m.name(),
                scene.name,
                u.summary(),
                info.build_ms,
                info.structure_bytes
            );
            assert_eq!(u.skipped.len(), skip as usize, "{u:?}");
            if skip {
                assert_eq!(
                    info.structure_bytes,
                    0,
                    "{}: a structure was built",
                    m.name()
                );
                assert_eq!(info.build_ms, 0.0);
                assert!(u.skipped[0].contains(k.name()));
            } else {
                assert!(info.structure_bytes > 0);
            }
        }
    }
}

#[test]
fn tiled_rasterizer_takes_its_bin_and_tile_sizes_from_the_plan() {
    // The Cornell box's few large triangles: 16 px tiles in the zoom50 view.
    let scene = load_scene("cornell", None).unwrap();
    let mut sixteen = 0;
    for (view, cam) in cameras(&scene, W, H) {
        let plan = StagePlan::of(&scene, &cam);
        let mut t = TiledRenderer::new(&scene).unwrap();
        let off = t.render(&cam).unwrap();
        assert_eq!(t.params, TiledParams::default());
        t.set_plan(Some(&plan)).unwrap();
        let on = t.render(&cam).unwrap();
        eprintln!(
            "cornell {}: {:?}; {}",
            view.name(),
            t.params,
            t.plan_use().summary()
        );
        assert_eq!(t.params, TiledParams::from_plan(&plan));
        sixteen += (t.params.tile_size == 16) as usize;
        assert_same_bits(&on, &off, view.name());
        // Bins of 64 px (the plan's choice for many small triangles, which needs a
        // large scene): forced here, the same bits.
        let mut p64 = plan.clone();
        p64.bin_size.value = 64;
        p64.tile_size.value = 8;
        t.set_plan(Some(&p64)).unwrap();
        let b = t.render(&cam).unwrap();
        assert_eq!(t.params.bin_size, 64);
        assert!(t
            .plan_use()
            .settings
            .iter()
            .any(|s| s.starts_with("bins 64")));
        assert_same_bits(&b, &off, "64 px bins");
        // Back to plan off: the default sizes again.
        t.set_plan(None).unwrap();
        assert_eq!(t.params, TiledParams::default());
    }
    assert!(sixteen > 0, "no view of the Cornell box got 16 px tiles");
}

#[test]
fn every_stage_is_the_plan_off_baseline() {
    let p = StagePlan::every_stage();
    assert!(p.clip_needed.value && p.frustum_test_needed.value && p.structure_needed.value);
    assert!(!p.cull_allowed.value);
    // Giving the baseline as a plan runs what plan off runs.
    let scene = load_scene("knot:3000", None).unwrap();
    let (_, cam) = cameras(&scene, W, H).remove(1);
    for m in counting_rasterizers() {
        let mut r = m.prepare_with(&scene, Some(&p)).unwrap();
        let a = r.render(&cam).unwrap();
        let u = r.plan_use();
        assert!(u.skipped.is_empty() && !u.culling, "{u:?}");
        let b = m.prepare(&scene).unwrap().render(&cam).unwrap();
        assert_same_bits(&a, &b, &m.name());
    }
}

/// A sphere in view, a copy wholly left of the view and a small one between the eye and
/// the near plane: no triangle crosses a plane, so the clipper is left out, but the
/// frustum test must stay to reject the copies (the one before the near plane would
/// otherwise cover the middle of the image, nearer than anything).
#[test]
fn triangles_wholly_outside_keep_the_rejection_when_the_clipper_is_left_out() {
    let s = load_scene("sphere:2000", None).unwrap();
    let cam = Camera::look_at(Vec3::new(0.0, 0.0, 6.0), Vec3::ZERO, 45.0, W, H, 2.0, 100.0);
    let mut positions = s.positions.clone();
    let mut indices = s.indices.clone();
    for (offset, scale) in [
        (Vec3::new(-40.0, 0.0, 0.0), 1.0),
        (Vec3::new(0.0, 0.0, 5.0), 0.3),
    ] {
        let base = positions.len() as u32;
        positions.extend(
            s.positions
                .iter()
                .map(|p| (Vec3::from_array(*p) * scale + offset).to_array()),
        );
        indices.extend(s.indices.iter().map(|f| f.map(|i| i + base)));
    }
    let scene = Scene::from_mesh("three_spheres", "test", positions, indices).unwrap();
    let a = SceneAnalysis::of(&scene, &cam);
    let plan = StagePlan::from(&a);
    eprintln!("{}\n{}", a.summary(), plan.explain());
    assert_eq!(a.planes_crossed, [0; 6]);
    assert_eq!(a.outside, 2 * s.triangle_count());
    assert!(!plan.clip_needed.value && plan.frustum_test_needed.value);
    // The copy before the near plane: no culling either.
    assert!(!plan.cull_allowed.value);
    for m in counting_rasterizers() {
        let mut r = m.prepare_with(&scene, Some(&plan)).unwrap();
        let on = r.render(&cam).unwrap();
        let u = r.plan_use();
        eprintln!("{}: {}", m.name(), u.summary());
        assert!(u.skipped.iter().any(|x| x.starts_with("clipping")), "{u:?}");
        assert!(
            !u.skipped.iter().any(|x| x.starts_with("frustum test")),
            "{u:?}"
        );
        let off = m.prepare(&scene).unwrap().render(&cam).unwrap();
        assert_same_bits(&on, &off, &m.name());
        // Only the sphere in view is seen.
        assert!(on
            .prim
            .iter()
            .all(|&p| p == HitBuffer::NONE || (p as usize) < s.triangle_count()));
        assert!(on.coverage() > 0.05);
    }
}

/// The real models, where the assets folder exists (dragon, elephant and bunny are
/// closed and outward, so the plan culls them): the rasterizers and a ray caster give
/// the same bits with the plan on and off in both views.
#[test]
fn real_models_give_the_same_bits_with_the_plan_on_and_off() {
    let mut methods: Vec<Method> = planned_methods()
        .into_iter()
        .filter(is_rasterizer)
        .collect();
    methods.push(Method::CpuCast(
        accel::StructureKind::Bvh,
        accel::intersect::Isect::MollerTrumbore,
    ));
    for scene in asset_scenes(&["dragon", "elephant", "bunny_70k", "teapot_in_stadium"]) {
        for (view, cam) in cameras(&scene, W, H) {
            let plan = StagePlan::of(&scene, &cam);
            for &m in &methods {
                let (_, summary) = on_off(m, &scene, &cam, &plan);
                eprintln!("{} {} {}: {summary}", scene.name, view.name(), m.name());
            }
        }
    }
}
