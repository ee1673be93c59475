//! GPU kernels on adapters that end loops from outside. llvmpipe (lavapipe) stops every
//! loop of a shader invocation once the invocation has run 65535 iterations in all; each
//! `gpu-cast` kernel tests its loops' conditions afterwards and the renderer turns a cut
//! into an error (`render::gpu::status`), never an image. On such an adapter these tests
//! force the cut in every kernel family and assert the error; on a real GPU, where loops
//! are not cut, they assert the correct image instead.

use accel::intersect::Isect;
use glam::Vec3;
use render::accel::StructureKind;
use render::gpu::cast::{GpuCastRenderer, CUT_ID, STRUCTURES};
use render::gpu::status::{self, KernelStopped, Stop};
use render::gpu::GpuContext;
use render::{compare, Camera, HitBuffer, Method, Renderer, Scene};

/// `n` copies of one triangle: every ray that meets it ties at the same `t` with all
/// copies, so every caster must test all `n` (the lowest id wins), in one loop (brute
/// force, a leaf that no split can divide) or over many leaves that no box test prunes.
fn coincident(n: usize) -> Scene {
    Scene::from_mesh(
        &format!("coincident_{n}"),
        "test",
        vec![[-1.0, -0.8, 0.1], [1.1, -0.6, -0.2], [-0.2, 0.9, 0.05]],
        vec![[0, 1, 2]; n],
    )
    .unwrap()
}

/// A 6x6 image facing the triangle, most of its pixels on it.
fn camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.1, 0.05, 1.6),
        Vec3::new(0.0, -0.1, 0.0),
        45.0,
        6,
        6,
        0.01,
        10.0,
    )
}

/// Whether this adapter cuts loops short (lavapipe); real GPUs do not.
fn cuts_loops(ctx: &GpuContext) -> bool {
    ctx.is_cpu_emulated()
}

/// Renders `kind` on `scene`. Where the adapter cuts loops: `render` and `time` fail with
/// a [`Stop::LoopCut`] error naming the method, the adapter, the limit and `fix`, and every
/// pixel the CPU hits is marked cut while the unmarked pixels equal the CPU's. Elsewhere
/// the image equals the CPU's.
fn assert_cut_or_correct(scene: &Scene, kind: StructureKind, isect: Isect, fix: &str) {
    let ctx = GpuContext::shared().unwrap();
    let cam = camera();
    let method = format!("gpu-cast:{}{}", kind.name(), isect.suffix());
    let cpu = Method::CpuCast(kind, isect)
        .prepare(scene)
        .unwrap()
        .render(&cam)
        .unwrap();
    let hit = cpu.prim.iter().filter(|&&p| p != HitBuffer::NONE).count();
    assert!(
        hit >= 18,
        "{method}: the camera sees too little ({hit} pixels)"
    );
    // the lowest id wins every pixel
    assert!(cpu.prim.iter().all(|&p| p == 0 || p == HitBuffer::NONE));
    let mut g = GpuCastRenderer::new(scene, kind, isect).unwrap();
    if !cuts_loops(ctx) {
        let hb = g.render(&cam).unwrap();
        assert_eq!(
            compare(&hb, &cpu).errors,
            0,
            "{method} on {}",
            ctx.info.name
        );
        assert_eq!(g.last_cuts(), 0);
        g.time(&cam, 0, 2).unwrap();
        return;
    }
    let (raw, n) = g.render_raw(&cam).unwrap();
    let marked = raw.prim.iter().filter(|&&p| p == CUT_ID).count();
    eprintln!(
        "{method} over {} triangles: {n} of {} pixels cut ({hit} hit)",
        scene.triangle_count(),
        raw.len()
    );
    assert_eq!(marked, n as usize, "{method}: marked != counted");
    assert_eq!(g.last_cuts(), n);
    assert_eq!(g.last_overflows(), 0);
    for i in 0..raw.len() {
        if cpu.prim[i] != HitBuffer::NONE {
            assert_eq!(
                raw.prim[i], CUT_ID,
                "{method}: pixel {i} hits but was not cut"
            );
        } else if raw.prim[i] != CUT_ID {
            assert_eq!(raw.prim[i], cpu.prim[i], "{method}: pixel {i}");
        }
    }
    let e = g.render(&cam).expect_err("a cut frame must not render");
    let k = e
        .downcast_ref::<KernelStopped>()
        .unwrap_or_else(|| panic!("{method}: not a KernelStopped: {e:#}"));
    assert_eq!(k.stop, Stop::LoopCut);
    assert_eq!(k.method, method);
    assert_eq!(k.adapter, ctx.info.name);
    assert_eq!(k.count, n);
    let text = e.to_string();
    eprintln!("{text}");
    for part in [method.as_str(), ctx.info.name.as_str(), "cut short", fix] {
        assert!(text.contains(part), "'{part}' missing in: {text}");
    }
    if status::loop_limit(&ctx.info.name).is_some() {
        assert!(text.contains("65535"), "{text}");
    }
    assert_eq!(
        status::status_of(&e),
        format!("not run: {text}"),
        "the report's status"
    );
    let t = g
        .time(&cam, 0, 2)
        .expect_err("a cut frame must not be timed");
    assert!(t.downcast_ref::<KernelStopped>().is_some(), "{t:#}");
}

#[test]
fn brute_force_over_the_loop_limit_is_an_error() {
    let scene = coincident(70_000);
    for isect in [Isect::MollerTrumbore, Isect::Watertight] {
        assert_cut_or_correct(
            &scene,
            StructureKind::Brute,
            isect,
            "instead of brute force",
        );
    }
}

/// 70,000 coincident triangles: a ray through them makes at least 70,000 leaf tests
/// in every structure, whatever the tree (none can separate or prune equal-`t` hits).
#[test]
fn traversals_over_the_loop_limit_are_errors() {
    let scene = coincident(70_000);
    for &k in &STRUCTURES[1..] {
        assert_cut_or_correct(&scene, k, Isect::MollerTrumbore, "a real GPU");
    }
}

/// Under the limit nothing is cut, also close to it: brute force over 65,000 triangles
/// (65,000 iterations of one loop), and every structure over 5,000 coincident ones.
#[test]
fn under_the_loop_limit_the_image_is_correct() {
    let cam = camera();
    for (scene, kinds) in [
        (coincident(65_000), &STRUCTURES[..1]),
        (coincident(5_000), &STRUCTURES[..]),
    ] {
        for &k in kinds {
            let cpu = Method::CpuCast(k, Isect::MollerTrumbore)
                .prepare(&scene)
                .unwrap()
                .render(&cam)
                .unwrap();
            let mut g = GpuCastRenderer::new(&scene, k, Isect::MollerTrumbore).unwrap();
            let hb = g
                .render(&cam)
                .unwrap_or_else(|e| panic!("gpu-cast:{} on {}: {e:#}", k.name(), scene.name));
            assert_eq!(g.last_cuts(), 0);
            assert_eq!(
                hb.bit_differences(&cpu),
                0,
                "gpu-cast:{} on {}",
                k.name(),
                scene.name
            );
        }
    }
}

/// llvmpipe's limit, exactly: one loop of 65535 iterations runs to its end, one of 65536
/// is cut (brute force is one loop per pixel and nothing else).
#[test]
fn the_limit_is_65535_iterations_on_llvmpipe() {
    let ctx = GpuContext::shared().unwrap();
    if status::loop_limit(&ctx.info.name).is_none() {
        eprintln!("{}: no known loop limit, nothing to check", ctx.info.name);
        return;
    }
    let cam = camera();
    for (n, cut) in [(65_535, false), (65_536, true)] {
        let scene = coincident(n);
        let mut g =
            GpuCastRenderer::new(&scene, StructureKind::Brute, Isect::MollerTrumbore).unwrap();
        let (_, stopped) = g.render_raw(&cam).unwrap();
        assert_eq!(stopped > 0, cut, "{n} iterations: {stopped} pixels cut");
    }
}
