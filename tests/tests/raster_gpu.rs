//! `hw-raster` (the GPU's own rasterizer) and `gpu-raster-tiled`
//! (Laine–Karras style compute pipeline), against Embree on lavapipe in CI.

use glam::Vec3;
use render::raster::cpu::{rasterize, CpuRasterOptions};
use render::raster::hw::HwRasterRenderer;
use render::raster::setup::Cull;
use render::raster::tiled::{Capacities, TiledParams, TiledRenderer};
use render::{compare, Camera, Comparison, HitBuffer, Method, Renderer, Scene};
use tests::*;

fn report(label: &str, c: &Comparison, extra: &str) {
    eprintln!(
        "{label}: errors {}, depth ties {}, edge ties {}, same {} of {}, same-prim t bits differ {}, max rel t {:.2e}; {extra}",
        c.errors, c.depth_ties, c.edge_ties, c.same, c.pixels, c.same_prim_t_differs, c.max_rel_t_err
    );
}

fn single_scene(name: &str, positions: Vec<[f32; 3]>, indices: Vec<[u32; 3]>) -> Scene {
    Scene::from_mesh(name, "test", positions, indices).unwrap()
}

fn test_camera() -> Camera {
    Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        W,
        H,
        0.1,
        100.0,
    )
}

// ---------------------------------------------------------------- hw-raster

fn min_bary(hb: &HitBuffer, i: usize) -> f32 {
    hb.u[i].min(hb.v[i]).min(1.0 - hb.u[i] - hb.v[i])
}

/// Sub-pixel distance within which the hardware's vertex snapping can move an edge
/// across a pixel centre: vertices are snapped to 1/256 px (8 sub-pixel bits, lavapipe
/// and NVIDIA), which moves an edge by at most ~0.003 px; twice that for margin.
const SNAP_PX: f64 = 1.0 / 128.0;

/// Distance in pixels from the centre of pixel `(x, y)` to the boundary of triangle
/// `id` as projected by `cam` (f64); infinite when the triangle reaches behind the eye.
fn edge_distance_px(tris: &accel::Triangles, id: u32, cam: &Camera, x: u32, y: u32) -> f64 {
    let m = cam.view_proj().as_dmat4();
    let (w, h) = (cam.width as f64, cam.height as f64);
    let mut p = [glam::DVec2::ZERO; 3];
    for (k, v) in tris.verts(id as usize).iter().enumerate() {
        let c = m * v.as_dvec3().extend(1.0);
        if c.w <= 0.0 {
            return f64::INFINITY;
        }
        p[k] = glam::DVec2::new((c.x / c.w + 1.0) * 0.5 * w, (1.0 - c.y / c.w) * 0.5 * h);
    }
    let c = glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
    (0..3)
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            let d = b - a;
            let s = if d.length_squared() > 0.0 {
                ((c - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a + d * s - c).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The errors of `compare(a, r)` (same classification) that are silhouette decisions
/// of the hardware rasterizer: the pixel centre lies within `SNAP_PX` of an edge of the
/// triangle the hardware chose or of the one the reference hit, where the hardware's
/// snapped edges and the exact ray test may disagree about coverage. Returns their count
/// and a line for each.
fn silhouette_errors(
    a: &HitBuffer,
    r: &HitBuffer,
    tris: &accel::Triangles,
    cam: &Camera,
) -> (usize, Vec<String>) {
    use render::hitbuffer::{TIE_EDGE_BARY, TIE_REL_T};
    let mut lines = Vec::new();
    for i in 0..a.len() {
        let (pa, pr) = (a.prim[i], r.prim[i]);
        let error = if pa == pr {
            false
        } else if pa != HitBuffer::NONE && pr != HitBuffer::NONE {
            (a.t[i] - r.t[i]).abs() / r.t[i].abs() > TIE_REL_T
        } else {
            let hit = if pa != HitBuffer::NONE { a } else { r };
            min_bary(hit, i) > TIE_EDGE_BARY
        };
        if !error {
            continue;
        }
        let (x, y) = (i as u32 % a.width, i as u32 / a.width);
        let dist = |p: u32| {
            if p == HitBuffer::NONE {
                f64::INFINITY
            } else {
                edge_distance_px(tris, p, cam, x, y)
            }
        };
        let (da, dr) = (dist(pa), dist(pr));
        if da.min(dr) <= SNAP_PX {
            lines.push(format!(
                "pixel ({x}, {y}): method {pa} t {} ({da:.1e} px from its edge), reference {pr} t {} ({dr:.1e} px from its edge)",
                a.t[i], r.t[i]
            ));
        }
    }
    (lines.len(), lines)
}

#[test]
fn hw_raster_matches_embree_on_builtin_scenes() {
    let ctx = render::gpu::GpuContext::shared().unwrap();
    eprintln!("adapter: {}", ctx.describe());
    let (mut ties, mut fallbacks, mut silhouettes) = (0, 0, 0);
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let mut hw = HwRasterRenderer::new(&scene).unwrap();
        for (view, cam) in cameras(&scene, W, H) {
            let r = e.render(&cam).unwrap();
            let hb = hw.render(&cam).unwrap();
            let c = compare(&hb, &r);
            let (sil, lines) = silhouette_errors(&hb, &r, &scene.triangles(), &cam);
            report(
                &format!("hw-raster {} {} vs embree", scene.name, view.name()),
                &c,
                &format!("silhouette errors {sil}, {:?}", hw.last_stats),
            );
            for l in &lines {
                eprintln!("  silhouette: {l}");
            }
            // Every error is a silhouette decision of the hardware's snapped edges...
            assert_eq!(c.errors, sil, "{} {}: {c:?}", scene.name, view.name());
            // ...and those are rare: a silhouette within ~1/500 px of a pixel centre.
            assert!(
                sil * 1000 <= c.reference_hits + 2000,
                "{} {}: {sil} silhouette errors",
                scene.name,
                view.name()
            );
            assert_eq!(hb.non_finite(), 0);
            assert_eq!(
                hw.last_stats.covered as usize,
                hb.prim.iter().filter(|&&p| p != HitBuffer::NONE).count()
            );
            // The snapping moves a silhouette by a fraction of a pixel, not more.
            assert!(
                c.ties() * 50 <= c.reference_hits.max(50),
                "{} {}: {} ties of {} hits",
                scene.name,
                view.name(),
                c.ties(),
                c.reference_hits
            );
            ties += c.ties();
            fallbacks += hw.last_stats.ray_fallbacks;
            silhouettes += sil;
        }
    }
    eprintln!("hw-raster, all built-in scenes and views: {ties} ties, {silhouettes} silhouette errors, {fallbacks} ray fallbacks");
}

// ---------------------------------------------------------------- gpu-raster-tiled

fn tiled(scene: &Scene, bin_size: u32, tile_size: u32) -> TiledRenderer {
    TiledRenderer::with_params(
        &scene.triangles(),
        Cull::for_scene(scene),
        TiledParams {
            bin_size,
            tile_size,
        },
    )
    .unwrap()
}

#[test]
fn tiled_matches_embree_on_builtin_scenes() {
    let (mut ties, mut fallbacks) = (0, 0);
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let mut g = TiledRenderer::new(&scene).unwrap();
        let tris = scene.triangles();
        for (view, cam) in cameras(&scene, W, H) {
            let r = e.render(&cam).unwrap();
            let hb = g.render(&cam).unwrap();
            let c = compare(&hb, &r);
            report(
                &format!("gpu-raster-tiled {} {} vs embree", scene.name, view.name()),
                &c,
                &format!("{:?}", g.last_stats),
            );
            assert_eq!(c.errors, 0, "{} {}: {c:?}", scene.name, view.name());
            assert_eq!(hb.non_finite(), 0);
            let s = g.last_stats;
            assert_eq!(
                s.covered as usize,
                hb.prim.iter().filter(|&&p| p != HitBuffer::NONE).count()
            );
            ties += c.ties();
            fallbacks += s.ray_fallbacks;
            // Same setup code as cpu-raster: the same screen triangles and counts
            // (`TiledRenderer::new` is plan off: no culling).
            let (cpu, cs) = rasterize(&tris, &cam, Cull::None, &CpuRasterOptions::default());
            let cc = compare(&hb, &cpu);
            eprintln!(
                "  vs cpu-raster: same {} of {}, ties {}, errors {}, same-prim t bits differ {}",
                cc.same,
                cc.pixels,
                cc.ties(),
                cc.errors,
                cc.same_prim_t_differs
            );
            assert_eq!(cc.errors, 0);
            assert_eq!(
                s.screen_triangles as usize,
                cs.screen_triangles,
                "{} {}",
                scene.name,
                view.name()
            );
            assert_eq!(
                (
                    s.culled as usize,
                    s.clipped_away as usize,
                    s.clipped_partly as usize
                ),
                (cs.culled, cs.clipped_away, cs.clipped_partly)
            );
            assert_eq!(
                s.fragments as u64,
                cs.fragments,
                "{} {}: covered samples",
                scene.name,
                view.name()
            );
        }
    }
    eprintln!(
        "gpu-raster-tiled, all built-in scenes and views: {ties} ties, {fallbacks} ray fallbacks"
    );
}

#[test]
fn tiled_gives_the_same_bits_over_runs_and_bin_and_tile_sizes() {
    for spec in ["cornell", "knot:3000"] {
        let scene = render::load_scene(spec, None).unwrap();
        let mut base = tiled(&scene, 128, 8);
        for (view, cam) in cameras(&scene, W, H) {
            let first = base.render(&cam).unwrap();
            for run in 1..3 {
                assert!(
                    base.render(&cam).unwrap() == first,
                    "{spec} {}: run {run} differs",
                    view.name()
                );
            }
            for (b, t) in [(64, 8), (128, 16), (32, 4), (16, 16)] {
                let mut g = tiled(&scene, b, t);
                let hb = g.render(&cam).unwrap();
                assert!(
                    hb == first,
                    "{spec} {}: bins {b} / tiles {t} change the image",
                    view.name()
                );
                eprintln!(
                    "{spec} {} bins {b} tiles {t}: {:?}",
                    view.name(),
                    g.last_stats
                );
            }
        }
    }
}

#[test]
fn tiled_queue_overflow_grows_and_reruns_without_dropping() {
    let scene = render::load_scene("knot:3000", None).unwrap();
    let cam = &cameras(&scene, W, H)[1].1;
    let mut reference = TiledRenderer::new(&scene).unwrap();
    let want = reference.render(cam).unwrap();
    assert_eq!(
        reference.last_stats.reruns, 0,
        "the first guess fits a plain mesh"
    );
    for caps in [
        Capacities {
            screen: 1,
            bin: 1,
            tile: 1,
        },
        Capacities {
            screen: 1 << 20,
            bin: 3,
            tile: 1 << 20,
        },
        Capacities {
            screen: 1 << 20,
            bin: 1 << 20,
            tile: 5,
        },
    ] {
        let mut g = TiledRenderer::new(&scene).unwrap();
        g.set_capacities(caps);
        let hb = g.render(cam).unwrap();
        eprintln!(
            "capacities {caps:?}: {} re-runs, now {:?}",
            g.last_stats.reruns,
            g.capacities()
        );
        assert!(g.last_stats.reruns >= 1, "{caps:?}: no re-run");
        assert!(hb == want, "{caps:?}: the re-run image differs");
        let c = g.capacities();
        assert!(
            c.screen >= g.last_stats.screen_triangles
                && c.bin >= g.last_stats.bin_entries
                && c.tile >= g.last_stats.tile_entries
        );
        // A second frame of the same view fits at once.
        g.render(cam).unwrap();
        assert_eq!(g.last_stats.reruns, 0);
    }
}

#[test]
fn tiled_params_are_checked() {
    let scene = render::load_scene("cornell", None).unwrap();
    let tris = scene.triangles();
    for (b, t) in [(128, 0), (100, 8), (1024, 8)] {
        let e = TiledRenderer::with_params(
            &tris,
            Cull::None,
            TiledParams {
                bin_size: b,
                tile_size: t,
            },
        )
        .err()
        .unwrap_or_else(|| panic!("bins {b} tiles {t} accepted"));
        eprintln!("bins {b} tiles {t}: {e}");
    }
}

/// A bin raster batch of the Cornell box's large triangles with 2 px bins walks more
/// than 65535 (triangle, bin) pairs in one invocation: llvmpipe stops such loops, and the
/// renderer must say so instead of returning an incomplete image; a GPU renders it.
#[test]
fn tiled_reports_loops_cut_short_by_the_adapter() {
    let scene = render::load_scene("cornell", None).unwrap();
    let cam = &cameras(&scene, 640, 480)[1].1;
    let mut g = tiled(&scene, 2, 2);
    let ctx = render::gpu::GpuContext::shared().unwrap();
    match g.render(cam) {
        Err(e) => {
            eprintln!("{e}");
            assert!(ctx.is_cpu_emulated(), "only llvmpipe cuts loops short: {e}");
            assert!(e.to_string().contains("cut short"), "{e}");
        }
        Ok(hb) => {
            let r = Method::Embree.prepare(&scene).unwrap().render(cam).unwrap();
            eprintln!("{:?} {:?}", g.last_stats, compare(&hb, &r));
            assert!(
                !ctx.is_cpu_emulated(),
                "llvmpipe must have cut this frame short"
            );
            assert_eq!(compare(&hb, &r).errors, 0);
        }
    }
}

// ---------------------------------------------------------------- both

/// Renders with both GPU rasterizers.
fn both(scene: &Scene, cam: &Camera) -> [(&'static str, HitBuffer); 2] {
    let hw = HwRasterRenderer::new(scene).unwrap().render(cam).unwrap();
    let ti = TiledRenderer::new(scene).unwrap().render(cam).unwrap();
    [("hw-raster", hw), ("gpu-raster-tiled", ti)]
}

#[test]
fn screen_covering_triangle_renders_in_both() {
    let cam = test_camera();
    // Fronto-parallel with every vertex far off screen; and tilted, crossing the near
    // plane with one vertex behind the eye.
    let cases: [(&str, [[f32; 3]; 3]); 2] = [
        (
            "facing",
            [[-50.0, -40.0, -2.0], [50.0, -40.0, -2.0], [0.0, 60.0, -2.0]],
        ),
        (
            "tilted",
            [
                [-50.0, -40.0, -1.0],
                [50.0, -40.0, -1.0],
                [0.0, 60.0, -20.0],
            ],
        ),
    ];
    for (name, verts) in cases {
        for flip in [false, true] {
            let idx = if flip { [0, 2, 1] } else { [0, 1, 2] };
            let scene = single_scene(name, verts.to_vec(), vec![idx]);
            let r = Method::Embree
                .prepare(&scene)
                .unwrap()
                .render(&cam)
                .unwrap();
            assert_eq!(
                r.coverage(),
                1.0,
                "{name}: the reference covers the whole screen"
            );
            for (label, hb) in both(&scene, &cam) {
                let c = compare(&hb, &r);
                report(
                    &format!("{label} screen-covering {name} flip={flip}"),
                    &c,
                    "",
                );
                assert_eq!(hb.coverage(), 1.0, "{label} {name}");
                assert_eq!(c.errors, 0, "{label} {name}: {c:?}");
                assert_eq!(c.same, c.pixels, "{label} {name}");
                assert_eq!(hb.non_finite(), 0);
            }
        }
    }
}

#[test]
fn equal_depth_goes_to_the_lower_id_in_both() {
    let cam = test_camera();
    let mut p = vec![[-1.0, -1.0, -3.0], [1.0, -0.9, -3.5], [0.1, 1.0, -2.5]];
    p.extend_from_slice(&p.clone());
    // The same triangle three times, vertex for vertex (ids 0, 1, 2; id 1 from its own
    // copy of the vertices): equal depth bits at every pixel. (A copy with its vertices
    // permuted is not an exact tie: the interpolation rounds in another order.)
    let scene = single_scene("coincident", p, vec![[0, 1, 2], [3, 4, 5], [0, 1, 2]]);
    for (label, hb) in both(&scene, &cam) {
        let hits: Vec<u32> = hb
            .prim
            .iter()
            .copied()
            .filter(|&p| p != HitBuffer::NONE)
            .collect();
        assert!(hits.len() > 1000, "{label}");
        assert!(
            hits.iter().all(|&p| p == 0),
            "{label}: a higher id won an equal-depth pixel"
        );
    }
}

#[test]
fn back_face_culling_agrees_with_cpu_raster() {
    for spec in ["sphere:2000", "knot:3000"] {
        let mut scene = render::load_scene(spec, None).unwrap();
        scene.two_sided = false;
        let tris = scene.triangles();
        // Culling on explicitly: the methods' plain `new` is plan off (no culling).
        let mut hw = HwRasterRenderer::with_cull(&scene, Cull::Back).unwrap();
        let mut ti = TiledRenderer::with_params(&tris, Cull::Back, Default::default()).unwrap();
        for (view, cam) in cameras(&scene, W, H) {
            let (cpu, cs) = rasterize(&tris, &cam, Cull::Back, &CpuRasterOptions::default());
            let a = hw.render(&cam).unwrap();
            let b = ti.render(&cam).unwrap();
            let (ca, cb) = (compare(&a, &cpu), compare(&b, &cpu));
            eprintln!("{spec} {} culled: hw-raster vs cpu-raster ties {} errors {}; tiled ties {} errors {}, culled {} (cpu {})", view.name(), ca.ties(), ca.errors, cb.ties(), cb.errors, ti.last_stats.culled, cs.culled);
            // hw-raster's own snapped edges may decide a silhouette pixel differently.
            assert_eq!(ca.errors, silhouette_errors(&a, &cpu, &tris, &cam).0);
            assert_eq!(cb.errors, 0);
            assert_eq!(ti.last_stats.culled as usize, cs.culled);
            assert_eq!(
                ti.last_stats.back_faces_culled as usize,
                cs.back_faces_culled
            );
            assert!(cs.culled > cs.triangles / 3);
        }
    }
}

#[test]
fn methods_are_registered_and_timed_with_timestamps() {
    let scene = render::load_scene("cornell", None).unwrap();
    let cam = &cameras(&scene, W, H)[0].1;
    for name in ["hw-raster", "gpu-raster-tiled"] {
        let m = Method::parse(name).unwrap();
        assert!(m.is_gpu() && m.name() == name);
        let mut r = m.prepare(&scene).unwrap();
        let t = r.time(cam, 1, 3).unwrap();
        assert_eq!(t.render_ms.len(), 3);
        assert!(
            t.render_ms
                .iter()
                .chain(&t.wall_ms)
                .all(|&x| x > 0.0 && x.is_finite()),
            "{name}: {t:?}"
        );
        let info = r.build_info();
        eprintln!(
            "{name}: {:?} render ms {:?} wall ms {:?}; {}",
            t.clock, t.render_ms, t.wall_ms, info.notes
        );
        let ctx = render::gpu::GpuContext::shared().unwrap();
        if ctx.has_timestamps() && !ctx.is_cpu_emulated() {
            assert_eq!(t.clock, render::methods::Clock::GpuTimestamp);
            assert!(info.notes.contains("medians"), "{name}: {}", info.notes);
        }
    }
}

/// A jittered grid mesh over the whole screen (shared edges everywhere, random
/// diagonals, a curved surface): no pixel may fall through a crack.
#[test]
fn jittered_grid_has_no_cracks_in_either() {
    use rand::{Rng, SeedableRng};
    let cam = test_camera();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (n, m) = (37usize, 29usize);
    let mut positions = Vec::new();
    for j in 0..m {
        for i in 0..n {
            let jx = if i == 0 || i == n - 1 {
                0.0
            } else {
                rng.gen_range(-0.35..0.35)
            };
            let jy = if j == 0 || j == m - 1 {
                0.0
            } else {
                rng.gen_range(-0.35..0.35)
            };
            let x = ((i as f32 + jx) / (n - 1) as f32 * 2.0 - 1.0) * 2.0;
            let y = ((j as f32 + jy) / (m - 1) as f32 * 2.0 - 1.0) * 1.5;
            positions.push([x, y, -2.0 - 0.2 * (x * x + y * y)]);
        }
    }
    let mut indices = Vec::new();
    for j in 0..m - 1 {
        for i in 0..n - 1 {
            let (a, b, c, d) = (
                (j * n + i) as u32,
                (j * n + i + 1) as u32,
                ((j + 1) * n + i) as u32,
                ((j + 1) * n + i + 1) as u32,
            );
            if rng.gen_bool(0.5) {
                indices.push([a, b, d]);
                indices.push([a, d, c]);
            } else {
                indices.push([a, b, c]);
                indices.push([b, d, c]);
            }
        }
    }
    let scene = single_scene("grid", positions, indices);
    let r = Method::Embree
        .prepare(&scene)
        .unwrap()
        .render(&cam)
        .unwrap();
    assert_eq!(r.coverage(), 1.0);
    for (label, hb) in both(&scene, &cam) {
        let c = compare(&hb, &r);
        report(&format!("{label} jittered grid"), &c, "");
        assert_eq!(hb.coverage(), 1.0, "{label}: a crack");
        assert_eq!(c.errors, 0, "{label}: {c:?}");
    }
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Timing and validation at full size on the real models, for the GPU machine:
/// `cargo test --release -p tests --test raster_gpu -- --ignored --nocapture`
/// (size from `ACCEL_SIZE`, default 1920x1080). Prints one line per scene, view and
/// method: median GPU and wall milliseconds and the comparison with Embree; fails on
/// an error that is not a hardware silhouette decision.
#[test]
#[ignore]
fn full_size_timing_and_validation() {
    let (w, h) = std::env::var("ACCEL_SIZE")
        .ok()
        .and_then(|s| {
            s.split_once('x')
                .map(|(a, b)| (a.parse().unwrap(), b.parse().unwrap()))
        })
        .unwrap_or((1920, 1080));
    let ctx = render::gpu::GpuContext::shared().unwrap();
    eprintln!("adapter: {}; {w}x{h}", ctx.describe());
    let mut scenes = vec![render::load_scene("cornell", None).unwrap()];
    scenes.extend(asset_scenes(&["dragon", "elephant"]));
    for scene in &scenes {
        let mut e = Method::Embree.prepare(scene).unwrap();
        let tris = scene.triangles();
        let mut rs: Vec<(String, Box<dyn Renderer>)> = Vec::new();
        for m in [
            Method::HwRaster,
            Method::GpuRasterTiled,
            Method::GpuRasterTriangle,
            Method::CpuRaster,
        ] {
            rs.push((m.name(), m.prepare(scene).unwrap()));
        }
        for (b, t) in [(64, 8), (128, 16), (256, 16)] {
            rs.push((
                format!("gpu-raster-tiled[{b}/{t}]"),
                Box::new(tiled(scene, b, t)),
            ));
        }
        for (view, cam) in cameras(scene, w, h) {
            let r = e.render(&cam).unwrap();
            for (name, m) in rs.iter_mut() {
                let hb = m.render(&cam).unwrap();
                let c = compare(&hb, &r);
                let sil = if name == "hw-raster" {
                    silhouette_errors(&hb, &r, &tris, &cam).0
                } else {
                    0
                };
                let t = m.time(&cam, 3, 10).unwrap();
                eprintln!(
                    "{:>9} {:>6} {:<26} gpu {:>8.4} ms  wall {:>8.4} ms  errors {} (silhouette {sil}) ties {} ({} depth, {} edge) of {} hits; {}",
                    scene.name,
                    view.name(),
                    name,
                    median(&t.render_ms),
                    median(&t.wall_ms),
                    c.errors,
                    c.ties(),
                    c.depth_ties,
                    c.edge_ties,
                    c.reference_hits,
                    m.build_info().notes
                );
                assert_eq!(
                    c.errors,
                    sil,
                    "{} {} {name}: {c:?}",
                    scene.name,
                    view.name()
                );
            }
            // Where timestamps are missing (lavapipe): the stages' wall times, each stage
            // submitted on its own.
            let mut g = TiledRenderer::new(scene).unwrap();
            let ms = g.profile_stages_wall(&cam).unwrap();
            eprintln!("{:>9} {:>6} gpu-raster-tiled stages setup/bin/coarse/fine, wall ms each submitted alone: {ms:.3?}; {:?}", scene.name, view.name(), g.last_stats);
        }
    }
}
