//! `gpu-cast:<structure>` (WGSL compute on lavapipe in CI) against
//! `cpu-cast:<structure>` and Embree, pixel for pixel; the stack overflow path; timing.

use render::accel::StructureKind;
use render::gpu::cast::{CastOptions, GpuCastRenderer, OVERFLOW_ID, STRUCTURES};
use render::renderer::Clock;
use render::{camera_for, compare, load_scene, HitBuffer, Method, Renderer, Scene, View};
use tests::*;

/// Errors of `a` against `b` that are not cracks: pixels with different triangles at
/// distances beyond the depth tolerance, or a hit against a miss, where neither hit
/// grazes an edge of its triangle. At full size on the real models, f32 Möller–Trumbore
/// lets a few rays through the crack between two triangles; which rays, depends on the
/// last bits of the arithmetic (fused multiply-add on a GPU), so those pixels are
/// counted apart (`cracks`) rather than as errors. Returns (errors, cracks).
fn errors_and_cracks(a: &HitBuffer, b: &HitBuffer) -> (usize, usize) {
    use render::hitbuffer::{TIE_EDGE_BARY, TIE_REL_T};
    let grazes = |h: &HitBuffer, i: usize| {
        h.prim[i] != HitBuffer::NONE
            && h.u[i].min(h.v[i]).min(1.0 - h.u[i] - h.v[i]) <= TIE_EDGE_BARY
    };
    let (mut errors, mut cracks) = (0, 0);
    for i in 0..a.len() {
        if a.prim[i] == b.prim[i] {
            continue;
        }
        let both = a.prim[i] != HitBuffer::NONE && b.prim[i] != HitBuffer::NONE;
        if both && (a.t[i] - b.t[i]).abs() <= TIE_REL_T * b.t[i].abs() {
            continue;
        }
        if grazes(a, i) || grazes(b, i) {
            cracks += 1;
        } else {
            errors += 1;
        }
    }
    (errors, cracks)
}

/// Renders every GPU structure on `scene` in both views and checks it against the CPU
/// traversal of the same structure and against Embree. Returns the non-bit-identical
/// pixel count over all of them.
fn check_scene(scene: &Scene, structures: &[StructureKind]) -> usize {
    let cams = cameras(scene, W, H);
    let refs: Vec<HitBuffer> = cams
        .iter()
        .map(|(_, c)| embree_reference(scene, c))
        .collect();
    let mut total = 0;
    for &k in structures {
        let mut cpu = Method::CpuCast(k, accel::intersect::Isect::MollerTrumbore)
            .prepare(scene)
            .unwrap();
        let mut gpu = Method::GpuCast(k, accel::intersect::Isect::MollerTrumbore)
            .prepare(scene)
            .unwrap_or_else(|e| panic!("gpu-cast:{} on {}: {e:#}", k.name(), scene.name));
        for ((view, cam), r) in cams.iter().zip(&refs) {
            let g = gpu.render(cam).unwrap();
            let c = cpu.render(cam).unwrap();
            let vs_cpu = compare(&g, &c);
            let vs_embree = compare(&g, r);
            let differ = g.bit_differences(&c);
            total += differ;
            eprintln!(
                "{:<12} {:<6} gpu-cast:{:<12} coverage {:.3}  vs cpu-cast: {} not bit-identical ({} same prim with other t bits, {} depth ties, {} edge ties, {} errors, max rel t {:.1e})  vs embree: {} ties, {} errors",
                scene.name,
                view.name(),
                k.name(),
                g.coverage(),
                differ,
                vs_cpu.same_prim_t_differs,
                vs_cpu.depth_ties,
                vs_cpu.edge_ties,
                vs_cpu.errors,
                vs_cpu.max_rel_t_err,
                vs_embree.ties(),
                vs_embree.errors
            );
            let what = format!("gpu-cast:{} {} {}", k.name(), scene.name, view.name());
            assert!(
                c.coverage() > 0.05,
                "{what}: the view shows too little to test ({:.3})",
                c.coverage()
            );
            assert_eq!(g.non_finite(), 0, "{what}");
            assert_eq!(vs_cpu.errors, 0, "{what} vs cpu-cast: {vs_cpu:?}");
            // A difference the GPU's arithmetic may bring is a rounding of t, never more.
            assert!(
                vs_cpu.max_rel_t_err <= render::hitbuffer::TIE_REL_T as f64,
                "{what} vs cpu-cast: {vs_cpu:?}"
            );
            assert_eq!(vs_embree.errors, 0, "{what} vs embree: {vs_embree:?}");
        }
    }
    total
}

#[test]
fn gpu_cast_equals_cpu_cast_and_embree_on_builtin_scenes() {
    let mut total = 0;
    for scene in builtin_scenes() {
        total += check_scene(&scene, &STRUCTURES);
    }
    eprintln!("built-in scenes: {total} pixels not bit-identical to cpu-cast over all structures and views");
}

#[test]
fn gpu_cast_equals_cpu_cast_and_embree_on_real_models() {
    // brute force left out: it adds nothing the built-in scenes do not check, at a
    // large cost on lavapipe
    for scene in asset_scenes(&["bunny"]) {
        let total = check_scene(&scene, &STRUCTURES[1..]);
        eprintln!(
            "{}: {total} pixels not bit-identical to cpu-cast",
            scene.name
        );
    }
}

/// One-pixel-wide and one-pixel-high images from an eye on the scene's centre lines,
/// looking down -z: the middle column (row) of rays has an exactly zero x (y)
/// direction component and the origin on the planes where the octrees split their
/// root. That is the slab test's `0 * inf` case, which must give the CPU's answer.
#[test]
fn zero_direction_components_on_split_planes() {
    for scene in [load_scene("sphere:2000", None).unwrap()] {
        let (c, r) = scene.bounding_sphere();
        let tris = scene.triangles();
        for &k in STRUCTURES.iter() {
            let mut cpu = Method::CpuCast(k, accel::intersect::Isect::MollerTrumbore)
                .prepare(&scene)
                .unwrap();
            let mut gpu = Method::GpuCast(k, accel::intersect::Isect::MollerTrumbore)
                .prepare(&scene)
                .unwrap();
            let built = render::accel::registry::build(k, &tris);
            let nodes = built.flat().map(|f| f.nodes.clone()).unwrap_or_default();
            let mut on_plane = 0;
            for dist in [2.2, 1.1] {
                for (w, h) in [(1, H), (W, 1)] {
                    let eye = c + glam::Vec3::new(0.0, 0.0, dist * r);
                    // the same 45 degrees across the long side of the strip
                    let fov = if h == 1 {
                        2.0 * (22.5f32.to_radians().tan() / w as f32).atan().to_degrees()
                    } else {
                        45.0
                    };
                    let cam = render::Camera::look_at(eye, c, fov, w, h, 0.01 * r, 4.0 * r);
                    let rg = cam.raygen();
                    let rays: Vec<_> = (0..w)
                        .flat_map(|x| (0..h).map(move |y| (x, y)))
                        .map(|(x, y)| rg.ray(x, y))
                        .collect();
                    assert!(
                        rays.iter().all(|r| r.dir.cmpeq(glam::Vec3::ZERO).any()),
                        "{w}x{h}: a ray without a zero direction component"
                    );
                    // (ray, node) pairs that meet the 0 * inf case of the slab test
                    on_plane += rays
                        .iter()
                        .map(|r| {
                            let z = r.dir.cmpeq(glam::Vec3::ZERO);
                            nodes
                                .iter()
                                .filter(|n| {
                                    (z & (r.origin.cmpeq(n.bmin()) | r.origin.cmpeq(n.bmax())))
                                        .any()
                                })
                                .count()
                        })
                        .sum::<usize>();
                    let g = gpu.render(&cam).unwrap();
                    let cc = cpu.render(&cam).unwrap();
                    let what = format!("gpu-cast:{} {} {dist} {w}x{h}", k.name(), scene.name);
                    assert!(
                        cc.prim.iter().filter(|&&p| p != HitBuffer::NONE).count() >= 5,
                        "{what}: too few hits to test"
                    );
                    assert_eq!(g.bit_differences(&cc), 0, "{what}: {:?}", compare(&g, &cc));
                    assert_eq!(
                        compare(&g, &embree_reference(&scene, &cam)).errors,
                        0,
                        "{what} vs embree"
                    );
                }
            }
            eprintln!("{} gpu-cast:{}: {on_plane} (ray, node) pairs with the origin on a plane of a zero direction axis", scene.name, k.name());
            if matches!(k, StructureKind::OctreeSeed | StructureKind::Octree) {
                assert!(
                    on_plane > 0,
                    "gpu-cast:{} {}: the case is not exercised",
                    k.name(),
                    scene.name
                );
            }
        }
    }
}

#[test]
fn method_list_has_every_gpu_cast() {
    let names: Vec<String> = Method::all().iter().map(|m| m.name()).collect();
    for k in ["brute", "octree-seed", "octree", "kdtree", "bvh"] {
        let n = format!("gpu-cast:{k}");
        assert!(names.contains(&n), "{n} missing from {names:?}");
        let m = Method::parse(&n).unwrap();
        assert!(m.is_gpu());
        assert_eq!(m.name(), n);
    }
    assert!(Method::parse("gpu-cast:bvh-obvhs").is_err());
    assert!(!Method::CpuCast(StructureKind::Bvh, accel::intersect::Isect::MollerTrumbore).is_gpu());
}

#[test]
fn stack_overflow_is_counted_marked_and_reported() {
    let scene = load_scene("knot:3000", None).unwrap();
    let tris = scene.triangles();
    let cam = camera_for(&scene, View::Base, W, H);
    for k in [
        StructureKind::OctreeSeed,
        StructureKind::Octree,
        StructureKind::KdTree,
        StructureKind::Bvh,
        StructureKind::Cwbvh,
    ] {
        let cpu = Method::CpuCast(k, accel::intersect::Isect::MollerTrumbore)
            .prepare(&scene)
            .unwrap()
            .render(&cam)
            .unwrap();
        let mut g = GpuCastRenderer::with_options(
            &tris,
            k,
            CastOptions {
                stack_size: Some(1),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(g.stack_size(), 1);
        let (hb, n) = g.render_raw(&cam).unwrap();
        let marked = hb.prim.iter().filter(|&&p| p == OVERFLOW_ID).count();
        eprintln!(
            "gpu-cast:{} with a 1-entry stack: {n} pixels overflowed",
            k.name()
        );
        assert!(
            n > 0,
            "gpu-cast:{}: a 1-entry stack did not overflow",
            k.name()
        );
        assert_eq!(
            marked,
            n as usize,
            "gpu-cast:{}: marked pixels != counted overflows",
            k.name()
        );
        assert_eq!(g.last_overflows(), n);
        // Pixels that did not overflow finished their traversal: they equal the CPU.
        let mut rest = hb.clone();
        for i in 0..rest.len() {
            if rest.prim[i] == OVERFLOW_ID {
                rest.prim[i] = cpu.prim[i];
                rest.t[i] = cpu.t[i];
                rest.u[i] = cpu.u[i];
                rest.v[i] = cpu.v[i];
            }
        }
        assert_eq!(compare(&rest, &cpu).errors, 0, "gpu-cast:{}", k.name());
        let e = g.render(&cam).unwrap_err().to_string();
        assert!(
            e.contains("overflowed") && e.contains(&format!("{n} pixels")),
            "{e}"
        );
        assert!(
            g.time(&cam, 0, 2).is_err(),
            "gpu-cast:{}: time() hid the overflow",
            k.name()
        );
        assert!(g
            .build_info()
            .notes
            .contains(&format!("overflowed pixels in the last run: {n}")));

        // The stack the tree asks for never overflows.
        let mut ok = GpuCastRenderer::with_options(&tris, k, CastOptions::default()).unwrap();
        assert!(ok.stack_size() > 1);
        ok.render(&cam).unwrap();
        assert_eq!(ok.last_overflows(), 0);
    }
}

#[test]
fn timing_uses_timestamps_and_reports_build_and_upload() {
    let scene = load_scene("sphere:2000", None).unwrap();
    let cam = camera_for(&scene, View::Zoom50, W, H);
    let mut g = Method::GpuCast(StructureKind::Bvh, accel::intersect::Isect::MollerTrumbore)
        .prepare(&scene)
        .unwrap();
    let t = g.time(&cam, 1, 3).unwrap();
    assert_eq!(t.render_ms.len(), 3);
    assert_eq!(t.wall_ms.len(), 3);
    assert!(
        t.render_ms.iter().all(|&m| m > 0.0 && m.is_finite()),
        "{t:?}"
    );
    let ctx = render::gpu::GpuContext::shared().unwrap();
    // timestamps where the timer uses them (not on CPU-emulated adapters), else wall
    let stamps = render::gpu::timing::GpuTimer::new(ctx, 1).available();
    assert_eq!(
        t.clock,
        if stamps {
            Clock::GpuTimestamp
        } else {
            Clock::WallSubmitWait
        }
    );
    if !stamps {
        assert_eq!(t.render_ms, t.wall_ms);
    }
    let b = g.build_info();
    assert!(
        b.build_ms > 0.0 && b.upload_ms > 0.0 && b.structure_bytes > 0,
        "{b:?}"
    );
    assert!(b.stats.is_some());
    eprintln!(
        "gpu-cast:bvh sphere:2000 zoom50 {W}x{H}: render {:?} ms ({:?}), wall {:?} ms; {}",
        t.render_ms, t.clock, t.wall_ms, b.notes
    );
    // a render after timing still gives the right image
    let hb = g.render(&cam).unwrap();
    let cpu = Method::CpuCast(StructureKind::Bvh, accel::intersect::Isect::MollerTrumbore)
        .prepare(&scene)
        .unwrap()
        .render(&cam)
        .unwrap();
    assert_eq!(compare(&hb, &cpu).errors, 0);
}

#[test]
fn resolution_changes_and_oversized_buffers() {
    let scene = load_scene("cornell", None).unwrap();
    let mut g = Method::GpuCast(
        StructureKind::KdTree,
        accel::intersect::Isect::MollerTrumbore,
    )
    .prepare(&scene)
    .unwrap();
    let mut cpu = Method::CpuCast(
        StructureKind::KdTree,
        accel::intersect::Isect::MollerTrumbore,
    )
    .prepare(&scene)
    .unwrap();
    // odd sizes leave partial workgroups at the borders
    for (w, h) in [(37, 23), (W, H), (1, 1)] {
        let cam = camera_for(&scene, View::Base, w, h);
        let a = g.render(&cam).unwrap();
        let b = cpu.render(&cam).unwrap();
        assert_eq!((a.width, a.height), (w, h));
        assert_eq!(compare(&a, &b).errors, 0, "{w}x{h}");
    }
    // 16384 x 16384 x 16 bytes of hits is 4 GiB: over lavapipe's 128 MiB binding limit
    let ctx = render::gpu::GpuContext::shared().unwrap();
    let cam = camera_for(&scene, View::Base, 16384, 16384);
    if 16384u64 * 16384 * 16 > ctx.limits.max_storage_buffer_binding_size {
        let e = g.render(&cam).unwrap_err().to_string();
        assert!(e.contains("max_storage_buffer_binding_size"), "{e}");
    }
}

/// Full-size check and timing on the real models (for the GPU machine):
/// `ACCEL_ASSETS=DIR cargo test --release -p tests --test gpu_cast -- --ignored --nocapture`.
/// Every gpu-cast method on dragon and elephant, both views, 1920x1080: errors against
/// cpu-cast and Embree, cracks apart ([`errors_and_cracks`]), must be 0; prints them
/// and the median GPU time and Mrays/s.
#[test]
#[ignore]
fn full_size_on_models_checked_and_timed() {
    let (w, h) = (1920, 1080);
    let ctx = render::gpu::GpuContext::shared().unwrap();
    eprintln!("adapter: {}", ctx.describe());
    for scene in asset_scenes(&["dragon", "elephant"]) {
        let cams = cameras(&scene, w, h);
        let refs: Vec<HitBuffer> = cams
            .iter()
            .map(|(_, c)| embree_reference(&scene, c))
            .collect();
        for &k in STRUCTURES.iter() {
            let mut cpu = Method::CpuCast(k, accel::intersect::Isect::MollerTrumbore)
                .prepare(&scene)
                .unwrap();
            let mut gpu = Method::GpuCast(k, accel::intersect::Isect::MollerTrumbore)
                .prepare(&scene)
                .unwrap();
            let b = gpu.build_info();
            for ((view, cam), r) in cams.iter().zip(&refs) {
                let g = gpu.render(cam).unwrap();
                // brute force on the CPU at this size takes minutes: compare with Embree only
                let vs_cpu = (k != StructureKind::Brute).then(|| {
                    let c = cpu.render(cam).unwrap();
                    (
                        compare(&g, &c),
                        g.bit_differences(&c),
                        errors_and_cracks(&g, &c),
                    )
                });
                let vs_embree = compare(&g, r);
                let (e_errors, e_cracks) = errors_and_cracks(&g, r);
                let reps = if k == StructureKind::Brute { 2 } else { 10 };
                let t = gpu.time(cam, 2, reps).unwrap();
                let mut ms = t.render_ms.clone();
                ms.sort_by(f64::total_cmp);
                let med = ms[ms.len() / 2];
                eprintln!(
                    "{:<9} {:<6} gpu-cast:{:<12} {:>9.3} ms ({:?}, min {:.3}, max {:.3}) {:>8.0} Mrays/s  build {:.1} ms upload {:.2} ms  vs cpu-cast: {}  vs embree: {} ties, {} cracks, {} errors",
                    scene.name,
                    view.name(),
                    k.name(),
                    med,
                    t.clock,
                    ms[0],
                    ms[ms.len() - 1],
                    (w * h) as f64 / med / 1e3,
                    b.build_ms,
                    b.upload_ms,
                    match &vs_cpu {
                        Some((c, n, (errs, cracks))) => format!("{n} not bit-identical ({} t-bits, {} depth ties, {} edge ties, {cracks} cracks, {errs} errors, max rel t {:.1e})", c.same_prim_t_differs, c.depth_ties, c.edge_ties, c.max_rel_t_err),
                        None => "skipped".into(),
                    },
                    vs_embree.ties(),
                    e_cracks,
                    e_errors
                );
                if let Some((c, _, (errors, _))) = &vs_cpu {
                    assert_eq!(
                        *errors,
                        0,
                        "gpu-cast:{} {} {} vs cpu-cast: {c:?}",
                        k.name(),
                        scene.name,
                        view.name()
                    );
                }
                assert_eq!(
                    e_errors,
                    0,
                    "gpu-cast:{} {} {} vs embree: {vs_embree:?}",
                    k.name(),
                    scene.name,
                    view.name()
                );
            }
        }
    }
}
