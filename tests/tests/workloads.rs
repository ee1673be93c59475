//! Ray workloads (shadow, ao, diffuse, random) through every caster: per-ray agreement
//! with Embree and brute force, any hit against closest hit, the camera path through a
//! ray buffer, invalid rays, buffers split over dispatches, deterministic generation.

use render::accel::intersect::Query;
use render::gpu::cast::{CastOptions, GpuCastRenderer};
use render::ray_compare::{compare_closest, validate};
use render::rays::{RayBuffer, RayEntry, Traced};
use render::workload::{generate, generate_from_hits, Workload, WorkloadRays};
use render::{camera_for, load_scene, HitBuffer, Method, Renderer, Scene, View};

const W: u32 = 48;
const H: u32 = 36;
const SEED: u64 = 7;

fn ray_casters() -> Vec<Method> {
    Method::all()
        .into_iter()
        .filter(|m| !m.serves_primary_only() && *m != Method::Embree)
        .collect()
}

fn workloads(scene: &Scene) -> Vec<WorkloadRays> {
    let cam = camera_for(scene, View::Base, W, H);
    let primary = render::embree::EmbreeScene::new(scene, true)
        .unwrap()
        .render(&cam);
    Workload::ALL
        .iter()
        .map(|&w| generate_from_hits(scene, &cam, &primary, w, SEED).unwrap())
        .collect()
}

fn same_bits(a: &HitBuffer, b: &HitBuffer) -> usize {
    a.bit_differences(b)
}

fn closest(t: Traced) -> HitBuffer {
    t.closest().unwrap()
}

#[test]
fn primary_ray_buffer_is_the_camera_path() {
    for scene in tests::builtin_scenes() {
        for (view, cam) in tests::cameras(&scene, W, H) {
            let rays = RayBuffer::primary(&cam);
            let methods = ray_casters()
                .into_iter()
                .chain([Method::Embree])
                .filter(|m| !m.is_gpu() || render::gpu::GpuContext::shared().is_ok());
            for m in methods {
                let mut r = m.prepare(&scene).unwrap();
                let img = r.render(&cam).unwrap();
                let hb = closest(r.trace(&rays, Query::Closest).unwrap());
                assert_eq!(hb.len(), img.len());
                assert_eq!(
                    (
                        hb.prim == img.prim,
                        hb.t == img.t,
                        hb.u == img.u,
                        hb.v == img.v
                    ),
                    (true, true, true, true),
                    "{} on {} {}: the primary ray buffer differs from the camera path",
                    m.name(),
                    scene.name,
                    view.name()
                );
            }
        }
    }
}

/// Every caster on every workload of every built-in scene: no errors against Embree
/// other than counted cracks; the CPU structures equal `cpu-cast:brute` (same test) in
/// every bit, any hit included; any hit agrees with closest hit's hit/miss; Embree's
/// own rays never hit their origin triangle (Wächter–Binder offsets).
#[test]
fn every_caster_on_every_workload() {
    let gpu = render::gpu::GpuContext::shared().is_ok();
    for scene in tests::builtin_scenes() {
        let ws = workloads(&scene);
        let mut embree = Method::Embree.prepare(&scene).unwrap();
        let mut brutes: Vec<_> = render::accel::intersect::Isect::ALL
            .iter()
            .map(|&i| {
                Method::CpuCast(render::accel::StructureKind::Brute, i)
                    .prepare(&scene)
                    .unwrap()
            })
            .collect();
        let brute_results: Vec<Vec<(Traced, Traced)>> = brutes
            .iter_mut()
            .map(|b| {
                ws.iter()
                    .map(|w| {
                        (
                            b.trace(&w.rays, Query::Closest).unwrap(),
                            b.trace(&w.rays, Query::Any).unwrap(),
                        )
                    })
                    .collect()
            })
            .collect();
        for m in ray_casters() {
            if m.is_gpu() && !gpu {
                continue;
            }
            let mut r = m.prepare(&scene).unwrap();
            for (k, w) in ws.iter().enumerate() {
                let what = format!("{} on {} / {}", m.name(), scene.name, w.workload.name());
                let (c, _) = validate(r.as_mut(), embree.as_mut(), w).unwrap();
                assert_eq!(c.rays, w.len(), "{what}");
                assert_eq!(c.errors_beyond_cracks(), 0, "{what}: {}", c.summary());
                let cl = r.trace(&w.rays, Query::Closest).unwrap();
                let any = r.trace(&w.rays, Query::Any).unwrap();
                let mismatched = (0..w.len())
                    .filter(|&i| cl.is_hit(i) != any.is_hit(i))
                    .count();
                assert_eq!(mismatched, 0, "{what}: any hit disagrees with closest hit");
                if let Method::CpuCast(_, isect) = m {
                    let (bc, ba) = &brute_results[isect as usize][k];
                    assert_eq!(
                        same_bits(
                            &cl.clone().closest().unwrap(),
                            &bc.clone().closest().unwrap()
                        ),
                        0,
                        "{what}: closest hits differ from cpu-cast:brute"
                    );
                    assert_eq!(&any, ba, "{what}: any hits differ from cpu-cast:brute");
                }
            }
        }
        for w in ws.iter().filter(|w| w.workload.needs_primary_hits()) {
            let hb = closest(embree.trace(&w.rays, Query::Closest).unwrap());
            let c = compare_closest(w, &hb, &hb).unwrap();
            assert_eq!(
                c.self_intersections,
                0,
                "embree: {} {} rays hit their own triangle",
                scene.name,
                w.workload.name()
            );
        }
    }
}

/// The f64 oracle on every workload of the built-in scenes: no errors other than
/// cracks for any caster, Embree included.
#[test]
fn casters_against_brute_f64() {
    let gpu = render::gpu::GpuContext::shared().is_ok();
    for scene in tests::builtin_scenes() {
        let ws = workloads(&scene);
        let mut oracle = Method::CpuCastBruteF64.prepare(&scene).unwrap();
        let methods = ray_casters()
            .into_iter()
            .chain([Method::Embree])
            .filter(|m| *m != Method::CpuCastBruteF64 && (gpu || !m.is_gpu()));
        for m in methods {
            let mut r = m.prepare(&scene).unwrap();
            for w in &ws {
                let (c, _) = validate(r.as_mut(), oracle.as_mut(), w).unwrap();
                assert_eq!(
                    c.errors_beyond_cracks(),
                    0,
                    "{} vs brute-f64 on {} / {}: {}",
                    m.name(),
                    scene.name,
                    w.workload.name(),
                    c.summary()
                );
            }
        }
    }
}

/// Rays with `t_max = 0`, NaN or infinite components, a negative `t_min`, an empty or
/// a NaN range, a zero direction: a miss everywhere, both queries, no panic. And a
/// `t_min` past the first hit finds the far side, the same for every caster.
#[test]
fn invalid_and_clipped_rays() {
    let scene = load_scene("sphere:2000", None).unwrap();
    let (o, d) = (
        glam::Vec3::new(0.1, 0.2, 5.0),
        glam::Vec3::new(0.0, 0.0, -1.0),
    );
    let nan = f32::NAN;
    let bad = [
        RayEntry::new(o, d, 0.0, 0.0),
        RayEntry::new(o, glam::Vec3::new(nan, 0.0, -1.0), 0.0, f32::INFINITY),
        RayEntry::new(
            glam::Vec3::new(0.0, f32::INFINITY, 5.0),
            d,
            0.0,
            f32::INFINITY,
        ),
        RayEntry::new(o, d, -1.0, f32::INFINITY),
        RayEntry::new(o, d, nan, f32::INFINITY),
        RayEntry::new(o, d, 0.0, nan),
        RayEntry::new(o, d, 10.0, 2.0),
        RayEntry::new(o, glam::Vec3::ZERO, 0.0, f32::INFINITY),
    ];
    let clipped = [
        // through both sides of the unit sphere: near side at t ~ 4, far side at t ~ 6
        RayEntry::new(o, d, 0.0, f32::INFINITY),
        RayEntry::new(o, d, 5.0, f32::INFINITY),
        RayEntry::new(o, d, 0.0, 4.5),
        RayEntry::new(o, d, 4.5, 5.5),
    ];
    let rays = RayBuffer {
        rays: bad.iter().chain(&clipped).copied().collect(),
    };
    let mut oracle = Method::CpuCastBruteF64.prepare(&scene).unwrap();
    let want = closest(oracle.trace(&rays, Query::Closest).unwrap());
    assert!(want.prim[..bad.len()].iter().all(|&p| p == HitBuffer::NONE));
    let hit = |i: usize| want.prim[bad.len() + i] != HitBuffer::NONE;
    assert!(hit(0) && hit(1) && hit(2) && !hit(3));
    let (near, far) = (want.t[bad.len()], want.t[bad.len() + 1]);
    assert!(near < 4.5 && far > 5.5, "near {near}, far {far}");
    let gpu = render::gpu::GpuContext::shared().is_ok();
    for m in ray_casters()
        .into_iter()
        .chain([Method::Embree])
        .filter(|m| gpu || !m.is_gpu())
    {
        let mut r = m.prepare(&scene).unwrap();
        let cl = closest(r.trace(&rays, Query::Closest).unwrap());
        let any = r.trace(&rays, Query::Any).unwrap().any().unwrap();
        for i in 0..rays.len() {
            assert_eq!(
                (cl.prim[i] != HitBuffer::NONE, any.get(i)),
                (
                    want.prim[i] != HitBuffer::NONE,
                    want.prim[i] != HitBuffer::NONE
                ),
                "{} ray {i} ({:?})",
                m.name(),
                rays.rays[i]
            );
            assert!(cl.t[i].is_finite() && cl.u[i].is_finite() && cl.v[i].is_finite());
            if want.prim[i] != HitBuffer::NONE {
                assert!(
                    (cl.t[i] - want.t[i]).abs() <= 1e-4 * want.t[i],
                    "{} ray {i}: t {} against {}",
                    m.name(),
                    cl.t[i],
                    want.t[i]
                );
            }
        }
    }
}

#[test]
fn rasterizers_serve_primary_rays_only() {
    let scene = load_scene("cornell", None).unwrap();
    let cam = camera_for(&scene, View::Base, 16, 12);
    let rays = RayBuffer::primary(&cam);
    for m in Method::all() {
        let primary_only = matches!(
            m,
            Method::CpuRaster
                | Method::GpuRasterTriangle
                | Method::HwRaster
                | Method::GpuRasterTiled
                | Method::Auto
        );
        assert_eq!(m.serves_primary_only(), primary_only, "{}", m.name());
    }
    let mut r = Method::CpuRaster.prepare(&scene).unwrap();
    let e = r.trace(&rays, Query::Closest).unwrap_err();
    assert!(format!("{e}").contains("primary rays only"), "{e}");
}

/// A buffer over several dispatches (forced small, then over the adapter's binding
/// size, which also needs a 2D dispatch on lavapipe) gives the bits of one dispatch.
#[test]
fn ray_buffers_split_over_dispatches() {
    let Ok(ctx) = render::gpu::GpuContext::shared() else {
        eprintln!("no GPU adapter: skipped");
        return;
    };
    let scene = load_scene("sphere:2000", None).unwrap();
    let tris = scene.triangles();
    let cam = camera_for(&scene, View::Base, W, H);
    let w = generate(&scene, &cam, Workload::Random, SEED).unwrap();
    let kind = render::accel::StructureKind::Bvh;
    let mut one = GpuCastRenderer::with_options(&tris, kind, CastOptions::default()).unwrap();
    let small = CastOptions {
        max_rays_per_dispatch: Some(200),
        ..Default::default()
    };
    let mut split = GpuCastRenderer::with_options(&tris, kind, small).unwrap();
    assert_eq!(split.rays_per_dispatch(), 192);
    for q in [Query::Closest, Query::Any] {
        let a = one.trace(&w.rays, q).unwrap();
        assert_eq!(one.ray_dispatches(), 1);
        let b = split.trace(&w.rays, q).unwrap();
        assert_eq!(split.ray_dispatches(), w.len().div_ceil(192));
        assert_eq!(a, b, "{q:?}: split dispatches differ");
    }
    // Past one binding: the adapter's own limit splits the buffer.
    let per = one.rays_per_dispatch() as usize;
    let bind = ctx.limits.max_storage_buffer_binding_size as usize;
    assert!(per * 32 <= bind);
    if per > 5_000_000 {
        eprintln!("binding holds {per} rays: the over-the-limit case is too large here");
        return;
    }
    let cornell = load_scene("cornell", None).unwrap();
    let big = {
        let mut b = generate(
            &cornell,
            &camera_for(&cornell, View::Base, 1024, 1024),
            Workload::Random,
            SEED,
        )
        .unwrap()
        .rays;
        b.rays.truncate(per + 1000);
        while b.rays.len() < per + 1000 {
            let e = b.rays[b.rays.len() % 1000];
            b.rays.push(e);
        }
        b
    };
    let mut g =
        GpuCastRenderer::with_options(&cornell.triangles(), kind, CastOptions::default()).unwrap();
    let got = g.trace(&big, Query::Any).unwrap();
    assert_eq!(g.ray_dispatches(), 2);
    let mut cpu = Method::CpuCast(kind, Default::default())
        .prepare(&cornell)
        .unwrap();
    assert_eq!(got, cpu.trace(&big, Query::Any).unwrap());
}

#[test]
fn generation_is_deterministic() {
    let scene = load_scene("knot:3000", None).unwrap();
    let cam = camera_for(&scene, View::Base, W, H);
    for wl in Workload::ALL {
        let a = generate(&scene, &cam, wl, SEED).unwrap();
        let b = generate(&scene, &cam, wl, SEED).unwrap();
        assert_eq!(a.rays.bytes(), b.rays.bytes(), "{}", wl.name());
        assert_eq!((&a.pixel, &a.origin_prim), (&b.pixel, &b.origin_prim));
        assert!(!a.is_empty(), "{}", wl.name());
        if wl != Workload::Primary {
            let c = generate(&scene, &cam, wl, SEED + 1).unwrap();
            assert_ne!(
                a.rays.bytes(),
                c.rays.bytes(),
                "{}: the seed changes nothing",
                wl.name()
            );
        }
        let per_point = match wl {
            Workload::Ao => render::workload::AO_RAYS,
            _ => 1,
        };
        if wl.needs_primary_hits() {
            assert_eq!(a.len(), a.hit_points * per_point);
        } else {
            assert_eq!(a.len(), (W * H) as usize);
        }
    }
    // `random` needs no Embree: its bits depend only on ChaCha8 and IEEE arithmetic,
    // so they are pinned (FNV-1a of the bytes), the same on every machine.
    let r = generate(&scene, &cam, Workload::Random, SEED).unwrap();
    let fnv = r.rays.bytes().iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    });
    assert_eq!(
        fnv, RANDOM_FNV,
        "random rays of knot:3000 at {W}x{H}, seed {SEED}: {fnv:#x}"
    );
}

const RANDOM_FNV: u64 = 0x4bf6_e788_c9a7_cf20;

/// The WGSL `RayIn` is `rays::RayEntry` byte for byte, and every ray kernel (each
/// structure, test and query) is valid WGSL.
#[test]
fn ray_kernels_are_valid_and_ray_in_matches_ray_entry() {
    use render::accel::intersect::Isect;
    use render::gpu::cast::rays::kernel_wgsl_rays;
    for &k in render::gpu::cast::STRUCTURES.iter() {
        for isect in Isect::ALL {
            for q in [Query::Closest, Query::Any] {
                let src = kernel_wgsl_rays(k, 5, isect, q).unwrap();
                assert!(src.contains(&format!(
                    "const ANY_HIT: u32 = {}u;",
                    (q == Query::Any) as u32
                )));
                let module = naga::front::wgsl::parse_str(&src)
                    .unwrap_or_else(|e| panic!("{}: {}", k.name(), e.emit_to_string(&src)));
                naga::valid::Validator::new(
                    naga::valid::ValidationFlags::all(),
                    naga::valid::Capabilities::all(),
                )
                .validate(&module)
                .unwrap_or_else(|e| panic!("{} {q:?}: {e:?}", k.name()));
                let (_, ty) = module
                    .types
                    .iter()
                    .find(|(_, t)| t.name.as_deref() == Some("RayIn"))
                    .expect("cast_rays.wgsl declares RayIn");
                let naga::TypeInner::Struct { members, span } = &ty.inner else {
                    panic!("RayIn is not a struct")
                };
                let got: Vec<(String, u32)> = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap(), m.offset))
                    .collect();
                assert_eq!(*span as usize, std::mem::size_of::<RayEntry>());
                assert_eq!(
                    got,
                    vec![
                        (
                            "origin".into(),
                            std::mem::offset_of!(RayEntry, origin) as u32
                        ),
                        ("t_min".into(), std::mem::offset_of!(RayEntry, t_min) as u32),
                        ("dir".into(), std::mem::offset_of!(RayEntry, dir) as u32),
                        ("t_max".into(), std::mem::offset_of!(RayEntry, t_max) as u32),
                    ]
                );
            }
        }
    }
}

/// Any hit stops at the first hit it finds: brute force tests in index order, so with
/// the farther triangle first it returns that one, where closest hit returns the nearer.
#[test]
fn any_hit_stops_at_the_first_hit() {
    use render::accel::intersect::{Isect, Ray};
    use render::accel::StructureKind;
    let quad = |z: f32| [[-1.0, -1.0, z], [1.0, -1.0, z], [0.0, 1.0, z]];
    let mut positions = quad(-5.0).to_vec();
    positions.extend(quad(-2.0));
    let scene = Scene::from_mesh("two", "test", positions, vec![[0, 1, 2], [3, 4, 5]]).unwrap();
    let tris = scene.triangles();
    let ray = Ray::new(glam::Vec3::ZERO, glam::Vec3::new(0.0, 0.0, -1.0));
    for isect in Isect::ALL {
        let b = render::accel::registry::build(StructureKind::Brute, &tris);
        assert_eq!(b.intersect_with(&tris, &ray, isect).prim, 1);
        assert_eq!(b.any_hit_with(&tris, &ray, isect).prim, 0);
        // a range that ends before both: no hit; one that starts past the near one
        let short = Ray::segment(ray.origin, ray.dir, 0.0, 1.5);
        assert!(!b.any_hit_with(&tris, &short, isect).is_hit());
        let far = Ray::segment(ray.origin, ray.dir, 3.0, f32::INFINITY);
        assert_eq!(b.intersect_with(&tris, &far, isect).prim, 0);
        for k in StructureKind::ALL {
            let s = render::accel::registry::build(k, &tris);
            assert_eq!(s.intersect_with(&tris, &ray, isect).prim, 1, "{}", k.name());
            assert_eq!(s.intersect_with(&tris, &far, isect).prim, 0, "{}", k.name());
            assert!(s.any_hit_with(&tris, &ray, isect).is_hit(), "{}", k.name());
            assert!(
                !s.any_hit_with(&tris, &short, isect).is_hit(),
                "{}",
                k.name()
            );
        }
    }
}
