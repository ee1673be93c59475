//! The compressed wide BVH (`cwbvh`). Its quantized boxes are conservative (a
//! decoded box contains every vertex of every triangle below it), every triangle sits
//! in exactly one leaf slot, and the GPU kernel's debug counters equal the CPU twin's
//! node and triangle visits ray for ray (summed over the image). Bit-identity with
//! brute force is checked with the other structures (cpu_cast.rs, gpu_cast.rs).

use accel::cwbvh::{CwTree, Cwbvh, WIDTH};
use accel::intersect::{Isect, MollerTrumbore};
use accel::{StructureKind, Triangles};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use render::gpu::cast::{CastOptions, GpuCastRenderer, PixelOrder};
use tests::*;

/// Checks the subtree of node `i`: returns its triangle ids; every decoded slot box
/// holds its triangles' vertices.
fn check_node(t: &CwTree, tris: &Triangles, i: usize, seen: &mut [u32]) -> Vec<u32> {
    let n = &t.nodes[i];
    let mut all = Vec::new();
    for slot in 0..WIDTH {
        if n.child_meta[slot] == 0 {
            assert!(
                !n.is_internal(slot),
                "node {i} slot {slot}: empty but internal"
            );
            continue;
        }
        let ids: Vec<u32> = if n.is_internal(slot) {
            let c = n.child_index(slot) as usize;
            assert!(
                c > i && c < t.nodes.len(),
                "node {i} slot {slot}: child {c}"
            );
            check_node(t, tris, c, seen)
        } else {
            let r = n.leaf_range(slot);
            assert!(!r.is_empty() && r.len() <= 3 && r.end <= t.prims.len());
            assert!(r.end - n.prim_base as usize <= 24);
            t.prims[r].to_vec()
        };
        let (lo, hi) = n.child_box(slot);
        for &id in &ids {
            if !n.is_internal(slot) {
                seen[id as usize] += 1;
            }
            for v in tris.verts(id as usize) {
                assert!(
                    v.cmpge(lo).all() && v.cmple(hi).all(),
                    "node {i} slot {slot}: vertex {v} of triangle {id} outside the decoded box {lo}..{hi}"
                );
            }
        }
        all.extend(ids);
    }
    all
}

fn check_tree(tris: &Triangles, what: &str) -> Cwbvh {
    let cw = Cwbvh::build(tris);
    let t = cw.tree();
    let mut seen = vec![0u32; tris.len()];
    if !t.nodes.is_empty() {
        check_node(t, tris, 0, &mut seen);
    }
    assert!(
        seen.iter().all(|&s| s == 1),
        "{what}: a triangle is in no leaf or in two"
    );
    eprintln!(
        "{what}: {} triangles, {} wide nodes, depth {}, {} bytes",
        tris.len(),
        t.nodes.len(),
        cw.max_depth(),
        t.bytes()
    );
    cw
}

#[test]
fn quantized_boxes_hold_their_triangles_on_builtin_scenes() {
    for scene in builtin_scenes() {
        check_tree(&scene.triangles(), &scene.name);
    }
    for name in ["knot:20000", "sphere:50000"] {
        let scene = render::load_scene(name, None).unwrap();
        check_tree(&scene.triangles(), name);
    }
}

#[test]
fn quantized_boxes_hold_their_triangles_on_random_triangles() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
    for case in 0..12 {
        // scales from 1e-5 to 1e5, offsets up to 1e7, slivers and coincident copies
        let scale = 10f32.powi(case % 11 - 5);
        let offset = if case % 3 == 0 {
            Vec3::ZERO
        } else {
            Vec3::splat(10f32.powi(case % 8))
        };
        let n = 1 + (case as usize * 977) % 5000;
        let mut v = Vec::with_capacity(3 * n);
        for k in 0..n {
            let c = offset + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * scale * 100.0;
            let size = if k % 7 == 0 { 1e-3 } else { 1.0 };
            for _ in 0..3 {
                let d = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * scale * size;
                let p = c + d;
                v.push([p.x, p.y, p.z, 0.0]);
            }
            if k % 50 == 0 {
                let l = v.len();
                let last: Vec<[f32; 4]> = v[l - 3..].to_vec();
                for _ in 0..5 {
                    v.extend_from_slice(&last);
                }
            }
        }
        let tris = Triangles { v };
        check_tree(&tris, &format!("random case {case}"));
    }
    // empty and one-triangle scenes
    check_tree(&Triangles { v: vec![] }, "empty");
    check_tree(
        &Triangles {
            v: vec![[0.0; 4], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
        },
        "one triangle",
    );
}

/// The kernel's counters (node loads, triangle tests) are the CPU twin's exactly: the
/// GPU runs the same traversal on the same bits (lavapipe: no contraction differences
/// that could move a box test).
#[test]
fn gpu_visit_counters_equal_the_cpu_twin() {
    for scene in builtin_scenes() {
        let tris = scene.triangles();
        let cw = Cwbvh::build(&tris);
        let mut gpu = GpuCastRenderer::with_options(
            &tris,
            StructureKind::Cwbvh,
            CastOptions {
                count_visits: true,
                ..Default::default()
            },
        )
        .unwrap();
        for (view, cam) in cameras(&scene, 64, 48) {
            let rg = cam.raygen();
            let (mut nodes, mut tests) = (0u64, 0u64);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let (_, v) = cw.intersect_counted::<MollerTrumbore>(&tris, &rg.ray(x, y));
                    nodes += v.nodes as u64;
                    tests += v.tris as u64;
                }
            }
            let (_, stopped) = gpu.render_raw(&cam).unwrap();
            assert_eq!(stopped, 0);
            let g = gpu.last_visits().expect("counting mode");
            eprintln!(
                "{} {}: cpu {nodes} nodes {tests} triangles, gpu {} / {}, {:.0} bytes per ray",
                scene.name,
                view.name(),
                g.node_loads,
                g.tri_tests,
                g.bytes_per_ray((cam.width * cam.height) as u64)
            );
            assert!(
                nodes > 0 && tests > 0,
                "{}: the view tests nothing",
                scene.name
            );
            assert_eq!(
                (g.node_loads, g.tri_tests),
                (nodes, tests),
                "{}",
                scene.name
            );
            assert_eq!(g.node_bytes, 80);
        }
    }
}

/// The counting mode changes no result, and the bvh kernel counts too; other kernels
/// refuse it (they do not count their node loads).
#[test]
fn counting_mode_gives_the_same_image() {
    let scene = render::load_scene("sphere:2000", None).unwrap();
    let tris = scene.triangles();
    let (_, cam) = cameras(&scene, 48, 36).remove(0);
    for kind in [StructureKind::Bvh, StructureKind::Cwbvh] {
        let mut plain = GpuCastRenderer::with_options(&tris, kind, CastOptions::default()).unwrap();
        let mut counted = GpuCastRenderer::with_options(
            &tris,
            kind,
            CastOptions {
                count_visits: true,
                isect: Isect::MollerTrumbore,
                ..Default::default()
            },
        )
        .unwrap();
        let mut morton = GpuCastRenderer::with_options(
            &tris,
            kind,
            CastOptions {
                workgroup: (16, 16),
                pixel_order: PixelOrder::Morton,
                ..Default::default()
            },
        )
        .unwrap();
        let a = plain.render_raw(&cam).unwrap().0;
        let b = counted.render_raw(&cam).unwrap().0;
        let m = morton.render_raw(&cam).unwrap().0;
        assert_eq!(a.prim, b.prim);
        assert_eq!(a.t, b.t);
        assert_eq!((&a.prim, &a.t, &a.u), (&m.prim, &m.t, &m.u), "Morton order");
        assert_eq!(plain.last_visits(), None);
        let v = counted.last_visits().unwrap();
        let hits = b.prim.iter().filter(|&&p| p != u32::MAX).count() as u64;
        assert!(
            v.tri_tests >= hits && v.node_loads > 0,
            "{}: {v:?}",
            kind.name()
        );
    }
    let not_square = CastOptions {
        workgroup: (16, 8),
        pixel_order: PixelOrder::Morton,
        ..Default::default()
    };
    assert!(GpuCastRenderer::with_options(&tris, StructureKind::Bvh, not_square).is_err());
    assert!(GpuCastRenderer::with_options(
        &tris,
        StructureKind::KdTree,
        CastOptions {
            count_visits: true,
            ..Default::default()
        }
    )
    .is_err());
}

/// Every stress case (offsets to 10^7, slivers, degenerate and coincident triangles,
/// camera inside closed meshes, axis rays, extreme near/far): `gpu-cast:cwbvh` returns
/// the bits of `gpu-cast:bvh` (both conservative, same hit order, same triangle test),
/// in both triangle tests; and the watertight variants have 0 errors against the f64
/// oracle and 0 leaks.
#[test]
fn stress_cases_cwbvh_equals_bvh_and_watertight_has_no_errors_vs_f64() {
    use render::stress;
    let (w, h) = (80, 60);
    let pairs = [
        ("gpu-cast:bvh", "gpu-cast:cwbvh"),
        ("gpu-cast:bvh+watertight", "gpu-cast:cwbvh+watertight"),
    ];
    let oracle = [
        render::Method::CpuCastBruteF64,
        render::Method::parse("cpu-cast:cwbvh+watertight").unwrap(),
        render::Method::parse("gpu-cast:cwbvh+watertight").unwrap(),
    ];
    for case in stress::cases(w, h) {
        for (a, b) in pairs {
            let mut ra = render::Method::parse(a)
                .unwrap()
                .prepare(&case.scene)
                .unwrap();
            let mut rb = render::Method::parse(b)
                .unwrap()
                .prepare(&case.scene)
                .unwrap();
            for cam in &case.cameras {
                let (ha, hb) = (ra.render(cam).unwrap(), rb.render(cam).unwrap());
                let differ = (0..ha.len())
                    .filter(|&i| {
                        ha.prim[i] != hb.prim[i]
                            || ha.t[i].to_bits() != hb.t[i].to_bits()
                            || ha.u[i].to_bits() != hb.u[i].to_bits()
                            || ha.v[i].to_bits() != hb.v[i].to_bits()
                    })
                    .count();
                assert_eq!(
                    differ, 0,
                    "{}: {b} differs from {a} in {differ} pixels",
                    case.name
                );
            }
        }
        for r in stress::run_case(&case, &oracle) {
            eprintln!(
                "{} / {}: {:?} errors vs f64, {:?} leaks",
                r.case, r.method, r.errors_vs_f64, r.leaks
            );
            assert!(r.ok(), "{} / {}: {}", r.case, r.method, r.status);
            assert_eq!(r.non_finite, 0);
            assert_eq!(r.errors_vs_f64, Some(0), "{} / {}", r.case, r.method);
            assert!(r.leaks.unwrap_or(0) == 0, "{} / {} leaks", r.case, r.method);
        }
    }
}
