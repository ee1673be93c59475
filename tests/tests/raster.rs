//! `cpu-raster` and `gpu-raster-triangle`, and the shared clipping and
//! setup code in `render::raster`.

use glam::{Vec2, Vec3, Vec4};
use rand::{Rng, SeedableRng};
use render::raster::clip::{
    self, ClipPolygon, ClipVertex, MAX_CLIP_TRIANGLES, MAX_CLIP_VERTICES, PLANE_COUNT,
};
use render::raster::cpu::{rasterize, CpuRasterOptions};
use render::raster::gpu_triangle::{GpuTriangleOptions, GpuTriangleRenderer, KeyMode};
use render::raster::setup::{self, Cull, Viewport};
use render::{compare, Camera, HitBuffer, Method, Renderer, Scene};
use tests::*;

// ---------------------------------------------------------------- clipping

fn inside_volume(p: Vec4) -> bool {
    let tol = 1e-5 * p.w.abs().max(1.0);
    (0..PLANE_COUNT).all(|k| clip::plane_distance(p, k) >= -tol)
}

fn check_poly(poly: &ClipPolygon, a: Vec4, b: Vec4, c: Vec4) {
    assert!(
        poly.len == 0 || (3..=MAX_CLIP_VERTICES).contains(&poly.len),
        "{} vertices",
        poly.len
    );
    assert!(poly.triangle_count() <= MAX_CLIP_TRIANGLES);
    for v in poly.vertices() {
        assert!(inside_volume(v.pos), "vertex outside the volume: {v:?}");
        let back = a * v.bary.x + b * v.bary.y + c * v.bary.z;
        let scale = a.abs().max(b.abs()).max(c.abs()).max_element().max(1.0);
        assert!(
            (back - v.pos).abs().max_element() <= 1e-5 * scale,
            "barycentrics do not reproduce the vertex: {back:?} vs {v:?}"
        );
        assert!((v.bary.x + v.bary.y + v.bary.z - 1.0).abs() < 1e-5);
    }
}

/// A point `d` outside plane `k` only (the rest of the volume around (0, 0, 0.5, 1)).
fn outside_plane(k: usize, d: f32) -> Vec4 {
    let mut p = Vec4::new(0.0, 0.0, 0.5, 1.0);
    match k {
        0 => p.x = -1.0 - d,
        1 => p.x = 1.0 + d,
        2 => p.y = -1.0 - d,
        3 => p.y = 1.0 + d,
        4 => p.z = -d,
        _ => p.z = 1.0 + d,
    }
    p
}

#[test]
fn clip_triangle_crossing_each_plane() {
    let inside = [
        Vec4::new(0.1, 0.1, 0.4, 1.0),
        Vec4::new(-0.1, 0.05, 0.6, 1.0),
        Vec4::new(0.0, -0.1, 0.5, 1.0),
    ];
    for k in 0..PLANE_COUNT {
        let o = outside_plane(k, 0.5);
        assert_eq!(clip::outcode(o), 1 << k);
        // one vertex out: a quad, two triangles
        let (a, b, c) = (o, inside[1], inside[2]);
        let p = clip::clip_triangle(a, b, c);
        check_poly(&p, a, b, c);
        assert_eq!((p.len, p.triangle_count()), (4, 2), "plane {k}");
        let on_plane = p
            .vertices()
            .iter()
            .filter(|v| clip::plane_distance(v.pos, k) == 0.0)
            .count();
        assert_eq!(
            on_plane, 2,
            "plane {k}: the two new vertices lie exactly on it"
        );
        // two vertices out: one smaller triangle
        let o2 = outside_plane(k, 0.3) + Vec4::new(0.01, 0.02, 0.0, 0.0);
        let (a, b, c) = (o, o2, inside[0]);
        let p = clip::clip_triangle(a, b, c);
        check_poly(&p, a, b, c);
        assert_eq!((p.len, p.triangle_count()), (3, 1), "plane {k}");
        // all out: nothing
        let p = clip::clip_triangle(o, o2, outside_plane(k, 0.1));
        assert_eq!(p.triangle_count(), 0, "plane {k}");
    }
}

#[test]
fn clip_near_plane_with_a_real_camera() {
    let cam = Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        W,
        H,
        0.1,
        100.0,
    );
    let vp = cam.clip_transform();
    // In the plane y = 0.2 (depth - 0.1), through the near window's centre: one vertex
    // behind the eye (w < 0), two far in front; the part between the eye and the near
    // plane lies inside the four side planes, so the near plane really cuts it.
    let on_plane = |x: f32, depth: f32| Vec3::new(x, 0.2 * (depth - 0.1), -depth);
    let world = [on_plane(0.0, -1.0), on_plane(-3.0, 3.0), on_plane(3.0, 3.0)];
    let c = world.map(|p| setup::to_clip(&vp, p));
    assert!(c[0].w < 0.0 && c[1].w > 0.0);
    assert_ne!(
        clip::outcode(c[0]) & (1 << 4),
        0,
        "vertex behind the eye is outside the near plane"
    );
    let p = clip::clip_triangle(c[0], c[1], c[2]);
    check_poly(&p, c[0], c[1], c[2]);
    assert!(p.len >= 3);
    for v in p.vertices() {
        assert!(v.pos.z >= 0.0 && v.pos.w >= 0.1 * (1.0 - 1e-5), "{v:?}");
    }
    // Two vertices on the near plane (z = 0 exactly), at eye depth = near.
    let new: Vec<&ClipVertex> = p.vertices().iter().filter(|v| v.pos.z == 0.0).collect();
    assert_eq!(new.len(), 2, "{:?}", p.vertices());
    for v in new {
        assert!((v.pos.w - 0.1).abs() < 1e-6, "{v:?}");
    }
    // Entirely behind the eye: nothing.
    let behind = [
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 2.0),
        Vec3::new(0.0, 1.0, 3.0),
    ]
    .map(|p| setup::to_clip(&vp, p));
    assert_eq!(
        clip::clip_triangle(behind[0], behind[1], behind[2]).triangle_count(),
        0
    );
}

#[test]
fn clip_huge_triangle_crossing_all_six_planes() {
    let (a, b, c) = (
        Vec4::new(-100.0, -100.0, -50.0, 1.0),
        Vec4::new(100.0, -100.0, 50.0, 1.0),
        Vec4::new(0.0, 100.0, 0.5, 1.0),
    );
    assert_eq!(
        clip::outcode(a) | clip::outcode(b) | clip::outcode(c),
        0b11_1111
    );
    let p = clip::clip_triangle(a, b, c);
    check_poly(&p, a, b, c);
    assert!(p.len >= 3, "the triangle passes through the volume");
    eprintln!(
        "huge triangle: {} vertices, {} triangles",
        p.len,
        p.triangle_count()
    );
}

/// The bound is tight: a triangle whose plane cuts the volume in a hexagon (here the
/// regular one, x + y + 2(z - 1/2) = 0 at w = 1) and whose edges cut off three
/// alternate corners of it leaves 9 vertices, 7 triangles.
#[test]
fn clip_bound_is_nine_vertices_seven_triangles_and_reached() {
    let to_clip = |x: f32, y: f32, zz: f32| Vec4::new(x, y, 0.5 + 0.5 * zz, 1.0);
    let (a, b, c) = (
        to_clip(1.5, 0.0, -1.5),
        to_clip(-1.5, 1.5, 0.0),
        to_clip(0.0, -1.5, 1.5),
    );
    let p = clip::clip_triangle(a, b, c);
    check_poly(&p, a, b, c);
    assert_eq!(
        (p.len, p.triangle_count()),
        (MAX_CLIP_VERTICES, MAX_CLIP_TRIANGLES)
    );

    // Random triangles never exceed it.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut hist = [0usize; MAX_CLIP_TRIANGLES + 1];
    for _ in 0..200_000 {
        let mut v = || {
            Vec4::new(
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-2.0..3.0),
                rng.gen_range(-0.5..2.0),
            )
        };
        let (a, b, c) = (v(), v(), v());
        let p = clip::clip_triangle(a, b, c);
        check_poly(&p, a, b, c);
        hist[p.triangle_count()] += 1;
    }
    eprintln!("random triangles by output triangle count 0..=7: {hist:?}");
    assert!(hist[0] > 0 && hist[1] > 0 && hist[4] > 0);
}

// ---------------------------------------------------------------- setup

/// The clip-space facing test agrees with the world-space normal.
#[test]
fn facing_det_is_positive_for_front_faces() {
    let cam = Camera::look_at(Vec3::new(0.3, 0.2, 3.0), Vec3::ZERO, 45.0, W, H, 0.1, 100.0);
    let vp = cam.clip_transform();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut checked = 0;
    for _ in 0..10_000 {
        let mut p = || {
            Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            )
        };
        let (a, b, c) = (p(), p(), p());
        let n = (b - a).cross(c - a);
        let front = n.dot(cam.eye - a);
        if front.abs() < 1e-3 {
            continue;
        }
        let det = clip::facing_det(
            setup::to_clip(&vp, a),
            setup::to_clip(&vp, b),
            setup::to_clip(&vp, c),
        );
        assert_eq!(det > 0.0, front > 0.0, "det {det}, n.(eye - a) {front}");
        checked += 1;
    }
    assert!(checked > 9000);
}

/// Samples exactly on shared edges and vertices are covered exactly once (top-left rule
/// over canonical edge functions). The mesh's vertices are pixel centres themselves, in
/// NDC with w = 1, so many samples lie exactly on edges.
#[test]
fn top_left_rule_covers_shared_edges_exactly_once() {
    let (w, h) = (64u32, 48u32);
    let cam = Camera::look_at(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), 45.0, w, h, 0.1, 10.0);
    let vp = Viewport::for_camera(&cam);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    // A grid of pixel-centre vertices, 8 px apart, the outer ones beyond the image; each
    // cell split along a random diagonal, random winding (two-sided).
    let (gx, gy) = (11i32, 9i32);
    let node = |i: i32, j: i32| -> Vec2 {
        let (x, y) = (i * 8 - 12, j * 8 - 12);
        Vec2::new(
            (x as f32 + 0.5) * vp.sx_scale - 1.0,
            1.0 - (y as f32 + 0.5) * vp.sy_scale,
        )
    };
    let mut tris = Vec::new();
    for j in 0..gy - 1 {
        for i in 0..gx - 1 {
            let (a, b, c, d) = (
                node(i, j),
                node(i + 1, j),
                node(i + 1, j + 1),
                node(i, j + 1),
            );
            let (t1, t2) = if rng.gen_bool(0.5) {
                ([a, b, c], [a, c, d])
            } else {
                ([a, b, d], [b, c, d])
            };
            for mut t in [t1, t2] {
                if rng.gen_bool(0.5) {
                    t.swap(1, 2);
                }
                tris.push(t);
            }
        }
    }
    let mut count = vec![0u32; (w * h) as usize];
    let mut on_edge = 0;
    for (id, t) in tris.iter().enumerate() {
        let cv = t.map(|p| ClipVertex {
            pos: Vec4::new(p.x, p.y, 0.5, 1.0),
            bary: Vec3::X,
        });
        let area = (t[1] - t[0]).perp_dot(t[2] - t[0]);
        let Some(st) = setup::screen_triangle(id as u32, &cv, area.signum(), &vp) else {
            continue;
        };
        for y in st.rect.y0..=st.rect.y1 {
            for x in st.rect.x0..=st.rect.x1 {
                let (sx, sy) = (vp.sample_x(x), vp.sample_y(y));
                if st.edges.iter().any(|e| e.value(sx, sy) == 0.0) {
                    on_edge += 1;
                }
                if st.sample(sx, sy).is_some() {
                    count[(y * w + x) as usize] += 1;
                }
            }
        }
    }
    eprintln!("samples exactly on some edge: {on_edge}");
    assert!(on_edge > 500, "the test must put samples on edges");
    let wrong: Vec<(usize, u32)> = count
        .iter()
        .enumerate()
        .filter(|(_, &c)| c != 1)
        .map(|(i, &c)| (i, c))
        .take(8)
        .collect();
    assert!(
        wrong.is_empty(),
        "pixels covered 0 or 2+ times (index, count): {wrong:?}"
    );
}

/// The sphere and the knot are closed (every edge used once in each direction) and wind
/// outward (positive signed volume), which back-face culling assumes.
#[test]
fn builtin_closed_meshes_wind_outward() {
    for spec in ["sphere:2000", "knot:3000", "sphere:100", "knot:500"] {
        let s = render::load_scene(spec, None).unwrap();
        assert!(!s.two_sided, "{spec}");
        let mut edges = std::collections::HashMap::new();
        for f in &s.indices {
            for k in 0..3 {
                *edges.entry((f[k], f[(k + 1) % 3])).or_insert(0u32) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "{spec}: directed edge {a}->{b} used {n} times");
            assert_eq!(
                edges.get(&(b, a)),
                Some(&1),
                "{spec}: edge {a}->{b} has no opposite"
            );
        }
        let vol: f64 = s
            .indices
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| Vec3::from_array(s.positions[i as usize]).as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        eprintln!("{spec}: signed volume {vol:.4}");
        assert!(vol > 0.0, "{spec}: inward winding (signed volume {vol})");
    }
}

// ---------------------------------------------------------------- against Embree

fn gpu_raster(scene: &Scene, mode: Option<KeyMode>) -> GpuTriangleRenderer {
    GpuTriangleRenderer::with_options(
        &scene.triangles(),
        Cull::for_scene(scene),
        GpuTriangleOptions {
            key_mode: mode,
            ..Default::default()
        },
    )
    .unwrap()
}

fn report(label: &str, c: &render::Comparison, fallbacks: usize) {
    eprintln!(
        "{label}: errors {}, depth ties {}, edge ties {}, same {} of {}, same-prim t bits differ {}, ray fallbacks {fallbacks}, max rel t {:.2e}",
        c.errors, c.depth_ties, c.edge_ties, c.same, c.pixels, c.same_prim_t_differs, c.max_rel_t_err
    );
}

#[test]
fn cpu_raster_matches_embree_on_builtin_scenes() {
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let mut b = Method::CpuCast(
            accel::StructureKind::Brute,
            accel::intersect::Isect::MollerTrumbore,
        )
        .prepare(&scene)
        .unwrap();
        let tris = scene.triangles();
        for (view, cam) in cameras(&scene, W, H) {
            let r = e.render(&cam).unwrap();
            let (hb, stats) = rasterize(
                &tris,
                &cam,
                Cull::for_scene(&scene),
                &CpuRasterOptions::default(),
            );
            let c = compare(&hb, &r);
            report(
                &format!("cpu-raster {} {} vs embree", scene.name, view.name()),
                &c,
                stats.ray_fallbacks,
            );
            eprintln!("  stats {stats:?}");
            assert_eq!(c.errors, 0, "{} {}: {c:?}", scene.name, view.name());
            assert_eq!(hb.non_finite(), 0);
            assert!(hb.coverage() > 0.05);
            // Against the f32 caster with the same ray/triangle code: where the triangle
            // agrees, t, u, v are the same bits.
            let cast = b.render(&cam).unwrap();
            let cb = compare(&hb, &cast);
            report(
                &format!(
                    "cpu-raster {} {} vs cpu-cast:brute",
                    scene.name,
                    view.name()
                ),
                &cb,
                stats.ray_fallbacks,
            );
            assert_eq!(cb.errors, 0);
            assert_eq!(cb.same_prim_t_differs, 0, "same triangle, different t bits");
        }
    }
}

#[test]
fn cpu_raster_is_the_same_for_any_tile_size() {
    let scene = render::load_scene("knot:3000", None).unwrap();
    let tris = scene.triangles();
    for (_, cam) in cameras(&scene, W, H) {
        let (a, _) = rasterize(&tris, &cam, Cull::Back, &CpuRasterOptions::default());
        for tile in [1, 7, 64, 1000] {
            let (b, _) = rasterize(
                &tris,
                &cam,
                Cull::Back,
                &CpuRasterOptions {
                    tile,
                    setup_chunk: 97,
                },
            );
            assert!(a == b, "tile {tile} changes the image");
        }
    }
}

#[test]
fn culling_closed_meshes_changes_nothing_but_ties() {
    for spec in ["sphere:2000", "knot:3000"] {
        let scene = render::load_scene(spec, None).unwrap();
        let tris = scene.triangles();
        for (view, cam) in cameras(&scene, W, H) {
            let (culled, s1) = rasterize(&tris, &cam, Cull::Back, &CpuRasterOptions::default());
            let (all, s2) = rasterize(&tris, &cam, Cull::None, &CpuRasterOptions::default());
            let c = compare(&culled, &all);
            eprintln!(
                "{spec} {}: culled {} of {}, ties {}",
                view.name(),
                s1.culled,
                s1.triangles,
                c.ties()
            );
            assert_eq!(c.errors, 0);
            assert!(s1.culled > s1.triangles / 3 && s2.culled < s1.culled);
        }
    }
}

#[test]
fn gpu_raster_triangle_matches_embree_on_builtin_scenes() {
    let ctx = render::gpu::GpuContext::shared().unwrap();
    eprintln!(
        "adapter: {}, best key mode: {:?}",
        ctx.describe(),
        KeyMode::for_context(ctx)
    );
    let mut modes = vec![KeyMode::TwoPass32];
    if KeyMode::for_context(ctx) == KeyMode::Atomic64 {
        modes.insert(0, KeyMode::Atomic64);
    }
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let tris = scene.triangles();
        for &mode in &modes {
            let mut g = gpu_raster(&scene, Some(mode));
            for (view, cam) in cameras(&scene, W, H) {
                let r = e.render(&cam).unwrap();
                let hb = g.render(&cam).unwrap();
                let c = compare(&hb, &r);
                report(
                    &format!(
                        "gpu-raster-triangle[{mode:?}] {} {} vs embree",
                        scene.name,
                        view.name()
                    ),
                    &c,
                    g.last_fallbacks as usize,
                );
                assert_eq!(
                    c.errors,
                    0,
                    "{} {} {mode:?}: {c:?}",
                    scene.name,
                    view.name()
                );
                assert_eq!(hb.non_finite(), 0);
                let (cpu, _) = rasterize(
                    &tris,
                    &cam,
                    Cull::for_scene(&scene),
                    &CpuRasterOptions::default(),
                );
                let cc = compare(&hb, &cpu);
                eprintln!("  vs cpu-raster: same {} of {}, ties {}, errors {}, same-prim t bits differ {}", cc.same, cc.pixels, cc.ties(), cc.errors, cc.same_prim_t_differs);
                assert_eq!(cc.errors, 0);
            }
        }
    }
}

#[test]
fn gpu_raster_triangle_gives_the_same_bits_over_five_runs() {
    for spec in ["cornell", "knot:3000"] {
        let scene = render::load_scene(spec, None).unwrap();
        let mut g = gpu_raster(&scene, None);
        for (view, cam) in cameras(&scene, W, H) {
            let first = g.render(&cam).unwrap();
            let keys = g.read_keys().unwrap();
            for run in 1..5 {
                let again = g.render(&cam).unwrap();
                assert!(again == first, "{spec} {}: run {run} differs", view.name());
                assert!(
                    g.read_keys().unwrap() == keys,
                    "{spec} {}: run {run} keys differ",
                    view.name()
                );
            }
        }
    }
}

/// Row bands (several invocations per triangle) change who writes which pixel, never
/// the result: the same keys and HitBuffer bits for 1, 3 and 64 bands, in both key
/// modes where the adapter has both.
#[test]
fn gpu_raster_triangle_gives_the_same_bits_for_every_band_count() {
    assert_eq!(render::raster::gpu_triangle::default_bands(32), 64);
    assert_eq!(render::raster::gpu_triangle::default_bands(100_000), 1);
    for spec in ["cornell", "sphere:2000"] {
        let scene = render::load_scene(spec, None).unwrap();
        for (view, cam) in cameras(&scene, W, H) {
            let mut image: Option<HitBuffer> = None;
            for mode in [None, Some(KeyMode::TwoPass32)] {
                let mut keys0: Option<Vec<[u32; 2]>> = None;
                for bands in [1, 3, 64] {
                    let mut g = GpuTriangleRenderer::with_options(
                        &scene.triangles(),
                        Cull::for_scene(&scene),
                        GpuTriangleOptions {
                            key_mode: mode,
                            bands: Some(bands),
                            ..Default::default()
                        },
                    )
                    .unwrap();
                    assert_eq!(g.bands(), bands);
                    let hb = g.render(&cam).unwrap();
                    let keys = g.read_keys().unwrap();
                    let v = view.name();
                    match &image {
                        None => image = Some(hb),
                        Some(h0) => assert!(hb == *h0, "{spec} {v}: {bands} bands {mode:?} differ"),
                    }
                    match &keys0 {
                        None => keys0 = Some(keys),
                        Some(k0) => assert!(
                            keys == *k0,
                            "{spec} {v}: {bands} bands {mode:?} keys differ"
                        ),
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------- special cases

fn single_scene(name: &str, positions: Vec<[f32; 3]>, indices: Vec<[u32; 3]>) -> Scene {
    Scene::from_mesh(name, "test", positions, indices).unwrap()
}

/// Runs both rasterizers (CPU, GPU with its best key mode) and Embree.
fn all_three(scene: &Scene, cam: &Camera) -> (HitBuffer, HitBuffer, HitBuffer) {
    let (cpu, _) = rasterize(
        &scene.triangles(),
        cam,
        Cull::for_scene(scene),
        &CpuRasterOptions::default(),
    );
    let gpu = gpu_raster(scene, None).render(cam).unwrap();
    let reference = Method::Embree.prepare(scene).unwrap().render(cam).unwrap();
    (cpu, gpu, reference)
}

#[test]
fn screen_covering_triangle_renders_in_both() {
    let cam = Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        W,
        H,
        0.1,
        100.0,
    );
    // Fronto-parallel and tilted (crossing the near plane, one vertex behind the eye).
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
            let (cpu, gpu, r) = all_three(&scene, &cam);
            assert_eq!(
                r.coverage(),
                1.0,
                "{name}: the reference covers the whole screen"
            );
            for (label, hb) in [("cpu-raster", &cpu), ("gpu-raster-triangle", &gpu)] {
                let c = compare(hb, &r);
                report(
                    &format!("{label} screen-covering {name} flip={flip}"),
                    &c,
                    0,
                );
                assert_eq!(hb.coverage(), 1.0, "{label} {name}");
                assert_eq!(c.errors, 0, "{label} {name}: {c:?}");
                assert_eq!(c.same, c.pixels, "{label} {name}");
            }
        }
    }
}

#[test]
fn equal_depth_goes_to_the_lower_id() {
    let cam = Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        W,
        H,
        0.1,
        100.0,
    );
    let mut p = vec![[-1.0, -1.0, -3.0], [1.0, -0.9, -3.5], [0.1, 1.0, -2.5]];
    p.extend_from_slice(&p.clone());
    // The same triangle three times, vertex for vertex (ids 0, 1, 2; id 1 from its own
    // copy of the vertices): equal depth bits at every pixel. (A copy with its vertices
    // permuted is not an exact tie: the interpolation rounds in another order.)
    let scene = single_scene("coincident", p, vec![[0, 1, 2], [3, 4, 5], [0, 1, 2]]);
    let (cpu, gpu, r) = all_three(&scene, &cam);
    for (label, hb) in [("cpu-raster", &cpu), ("gpu-raster-triangle", &gpu)] {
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
        assert_eq!(compare(hb, &r).errors, 0, "{label}");
    }
}

/// A jittered grid mesh over the whole screen (shared edges everywhere, random
/// diagonals): no pixel may fall through a crack.
#[test]
fn jittered_grid_has_no_cracks_in_either() {
    let cam = Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        W,
        H,
        0.1,
        100.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (n, m) = (41usize, 31usize);
    let mut positions = Vec::new();
    for j in 0..m {
        for i in 0..n {
            let jit = |r: &mut rand_chacha::ChaCha8Rng, k: usize, last: usize| {
                if k == 0 || k == last {
                    0.0
                } else {
                    r.gen_range(-0.35..0.35)
                }
            };
            let x = (i as f32 + jit(&mut rng, i, n - 1)) / (n - 1) as f32 * 2.0 - 1.0;
            let y = (j as f32 + jit(&mut rng, j, m - 1)) / (m - 1) as f32 * 2.0 - 1.0;
            // a gently curved surface so depths differ
            positions.push([x * 1.4, y * 1.1, -1.5 - 0.3 * x * x - 0.2 * y]);
        }
    }
    let mut indices = Vec::new();
    for j in 0..m - 1 {
        for i in 0..n - 1 {
            let v = |a: usize, b: usize| ((j + b) * n + i + a) as u32;
            if rng.gen_bool(0.5) {
                indices.push([v(0, 0), v(1, 0), v(1, 1)]);
                indices.push([v(0, 0), v(1, 1), v(0, 1)]);
            } else {
                indices.push([v(0, 0), v(1, 0), v(0, 1)]);
                indices.push([v(1, 0), v(1, 1), v(0, 1)]);
            }
        }
    }
    let scene = single_scene("grid", positions, indices);
    let (cpu, gpu, r) = all_three(&scene, &cam);
    assert_eq!(r.coverage(), 1.0);
    for (label, hb) in [("cpu-raster", &cpu), ("gpu-raster-triangle", &gpu)] {
        let c = compare(hb, &r);
        report(&format!("{label} jittered grid"), &c, 0);
        let holes = hb.prim.iter().filter(|&&p| p == HitBuffer::NONE).count();
        assert_eq!(holes, 0, "{label}: {holes} pixels fell through cracks");
        assert_eq!(c.errors, 0, "{label}: {c:?}");
    }
}

/// Scanning row spans instead of the whole pixel rectangle changes no coverage.
#[test]
fn row_spans_never_drop_a_covered_sample() {
    let (w, h) = (96u32, 64u32);
    let cam = Camera::look_at(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), 45.0, w, h, 0.1, 10.0);
    let vp = Viewport::for_camera(&cam);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut covered, mut skipped) = (0u64, 0u64);
    for id in 0..3000u32 {
        // Mostly small and thin triangles, some large, some nearly horizontal edges.
        let c = Vec2::new(rng.gen_range(-1.2..1.2), rng.gen_range(-1.2..1.2));
        let s = if rng.gen_bool(0.4) { 1.5 } else { 0.15 };
        let mut p = || {
            c + Vec2::new(
                rng.gen_range(-s..s),
                rng.gen_range(-s..s) * if rng.gen_bool(0.2) { 0.01 } else { 1.0 },
            )
        };
        let t = [p(), p(), p()];
        let area = (t[1] - t[0]).perp_dot(t[2] - t[0]);
        if area == 0.0 {
            continue;
        }
        let cv = t.map(|q| ClipVertex {
            pos: Vec4::new(q.x, q.y, 0.5, 1.0),
            bary: Vec3::X,
        });
        let Some(st) = setup::screen_triangle(id, &cv, area.signum(), &vp) else {
            continue;
        };
        for y in st.rect.y0..=st.rect.y1 {
            let sy = vp.sample_y(y);
            let span = st.row_span(sy, &vp);
            for x in st.rect.x0..=st.rect.x1 {
                let inside_span = span.is_some_and(|(a, b)| a <= x && x <= b);
                if st.sample(vp.sample_x(x), sy).is_some() {
                    covered += 1;
                    assert!(inside_span, "triangle {id} {t:?}: covered sample ({x}, {y}) outside its row span {span:?}");
                } else if !inside_span {
                    skipped += 1;
                }
            }
        }
    }
    eprintln!("covered samples {covered}, rectangle samples skipped by spans {skipped}");
    assert!(covered > 10_000 && skipped > covered / 4);
}

/// llvmpipe (lavapipe) stops every loop of a shader invocation after 65535 iterations
/// in all; a triangle covering a 640x480 image needs more. The renderer must say so, not
/// return an image with holes. On a GPU the same frame renders fully.
#[test]
fn gpu_raster_triangle_reports_an_adapter_loop_cap_instead_of_holes() {
    let ctx = render::gpu::GpuContext::shared().unwrap();
    let (w, h) = (640, 480);
    let cam = Camera::look_at(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, -1.0),
        45.0,
        w,
        h,
        0.1,
        100.0,
    );
    let scene = single_scene(
        "cover",
        vec![[-50.0, -40.0, -2.0], [50.0, -40.0, -2.0], [0.0, 60.0, -2.0]],
        vec![[0, 1, 2]],
    );
    // One invocation per triangle (no row bands), the seed's scheme.
    let mut g = GpuTriangleRenderer::with_options(
        &scene.triangles(),
        Cull::for_scene(&scene),
        GpuTriangleOptions {
            bands: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    // With the default row bands (64 for one triangle) each invocation stays under the
    // cap: the frame renders fully on every adapter.
    let full = gpu_raster(&scene, None).render(&cam).unwrap();
    assert_eq!(full.coverage(), 1.0);
    let r = g.render(&cam);
    if ctx.info.name.to_lowercase().contains("llvmpipe") {
        let e = r
            .expect_err("llvmpipe cannot run 307200 loop iterations in one invocation")
            .to_string();
        eprintln!("{e}");
        assert!(e.contains("cut short") && e.contains("65535"), "{e}");
        assert_eq!(g.last_cut_short, 1);
    } else {
        let hb = r.unwrap();
        assert_eq!(hb.coverage(), 1.0);
        assert_eq!(g.last_cut_short, 0);
    }
}
