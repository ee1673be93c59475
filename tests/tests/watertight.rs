//! The watertight ray/triangle test (Woop, Benthin and Wald 2013) in every CPU
//! and GPU ray caster (`+watertight`), with the conservative traversal of Ize (2013).
//!
//! - On rays aimed exactly at shared edges and vertices of a jittered fan, the
//!   watertight test never misses (no crack), where f32 Möller–Trumbore does.
//! - In the closed-mesh stress cases (camera inside), no `+watertight` caster leaks,
//!   at a size where the Möller–Trumbore casters do leak (so the check can fail).
//! - On the built-in scenes, every `+watertight` caster agrees with Embree (0 errors).

use accel::intersect::{Isect, Watertight};
use accel::{Ray, Triangles};
use render::stress;
use render::{compare, HitBuffer, Method};
use tests::*;

/// Every registered `+watertight` caster, CPU and GPU.
fn watertight_casters() -> Vec<Method> {
    Method::all()
        .into_iter()
        .filter(|m| {
            matches!(
                m,
                Method::CpuCast(_, Isect::Watertight) | Method::GpuCast(_, Isect::Watertight)
            )
        })
        .collect()
}

/// A fan of `n` triangles around a centre, outer vertices at jittered radii and
/// angles (so no coordinate is a round number), all on a tilted plane.
fn jittered_fan(n: usize, seed: u64) -> (Vec<glam::Vec3>, Vec<[u32; 3]>) {
    let mut s = seed;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f64) / ((1u64 << 24) as f64)
    };
    let tilt = |x: f64, y: f64| glam::DVec3::new(x, y, 0.3 * x - 0.2 * y + 0.1);
    let mut pos = vec![tilt(0.013, -0.021).as_vec3()];
    for i in 0..n {
        let a = (i as f64 + 0.3 * rnd()) / n as f64 * std::f64::consts::TAU;
        let r = 0.7 + 0.3 * rnd();
        pos.push(tilt(r * a.cos(), r * a.sin()).as_vec3());
    }
    let idx = (0..n as u32)
        .map(|i| [0, 1 + i, 1 + (i + 1) % n as u32])
        .collect();
    (pos, idx)
}

/// Rays from scattered origins through points on the fan's shared edges (and through
/// the shared centre vertex) must hit some triangle: with the watertight test they
/// always do; f32 Möller–Trumbore misses some of them (counted, not asserted).
#[test]
fn rays_through_shared_edges_never_slip_through() {
    let (pos, idx) = jittered_fan(48, 7);
    let arrays = pos.iter().map(|p| p.to_array()).collect();
    let scene = render::Scene::from_mesh("fan", "test", arrays, idx).unwrap();
    let tris: Triangles = scene.triangles();
    let brute = accel::registry::build(accel::StructureKind::Brute, &tris);
    let (mut rays, mut wt_miss, mut mt_miss) = (0, 0, 0);
    for k in 0..48usize {
        // the spoke between triangles k-1 and k: from the centre to outer vertex k+1
        let (a, b) = (pos[0], pos[1 + k]);
        // j = 64 would be the rim vertex, on the fan's open boundary: excluded
        for j in 0..64 {
            let p = a.lerp(b, j as f32 / 64.0);
            for o in [
                glam::Vec3::new(0.31, -0.17, 2.9),
                glam::Vec3::new(-1.7, 0.9, 1.3),
                glam::Vec3::new(0.05, 2.3, -1.9),
            ] {
                let ray = Ray::new(o, p - o);
                rays += 1;
                let wt = brute.intersect_with(&tris, &ray, Isect::Watertight);
                let mt = brute.intersect_with(&tris, &ray, Isect::MollerTrumbore);
                wt_miss += usize::from(!wt.is_hit());
                mt_miss += usize::from(!mt.is_hit());
                // the watertight hit is a real one: within the triangle's plane
                if wt.is_hit() {
                    let [v0, v1, v2] = tris.verts(wt.prim as usize);
                    let q = Watertight::new(&ray).intersect(&ray, v0, v1, v2).unwrap();
                    assert_eq!(q.0.to_bits(), wt.t.to_bits());
                    let at = ray.origin + ray.dir * wt.t;
                    assert!((at - p).length() < 1e-5, "hit {at} for target {p}");
                }
            }
        }
    }
    eprintln!("{rays} rays through shared edges: watertight misses {wt_miss}, Möller–Trumbore misses {mt_miss}");
    assert_eq!(wt_miss, 0);
    // the probe is sharp: f32 Möller–Trumbore does slip through here
    assert!(mt_miss > 0);
}

/// The watertight test returns no NaN or inf, and rejects rays it cannot shear.
#[test]
fn watertight_test_is_finite_on_degenerate_input() {
    let z = glam::Vec3::ZERO;
    let tri = [
        glam::Vec3::new(-1.0, -1.0, -1.0),
        glam::Vec3::new(1.0, -1.0, -1.0),
        glam::Vec3::new(0.0, 1.0, -1.0),
    ];
    // zero direction: no hit
    let r = Ray::new(z, z);
    assert!(Watertight::new(&r)
        .intersect(&r, tri[0], tri[1], tri[2])
        .is_none());
    // axis-parallel ray with zero components: a hit at t = 1
    let r = Ray::new(z, glam::Vec3::new(0.0, 0.0, -1.0));
    let h = Watertight::new(&r)
        .intersect(&r, tri[0], tri[1], tri[2])
        .unwrap();
    assert_eq!(h.0, 1.0);
    // degenerate triangles: none
    for t in [
        [tri[0], tri[0], tri[2]],
        [tri[0], tri[1], tri[0].lerp(tri[1], 0.5)],
    ] {
        assert!(Watertight::new(&r)
            .intersect(&r, t[0], t[1], t[2])
            .is_none());
    }
    // huge coordinates: a finite result or none, never NaN/inf
    let big = 3.0e38f32;
    let r = Ray::new(
        glam::Vec3::new(0.0, 0.0, big),
        glam::Vec3::new(0.0, 0.0, -big),
    );
    if let Some((t, u, v)) =
        Watertight::new(&r).intersect(&r, tri[0] * big, tri[1] * big, tri[2] * big)
    {
        assert!(t.is_finite() && u.is_finite() && v.is_finite());
    }
}

/// Watertight mode: 0 leaks in every closed-mesh stress case for every ray caster, CPU
/// and GPU. At this size the Möller–Trumbore BVH casters leak in the closed cube (rays
/// through grid vertices), so a broken watertight test would show.
#[test]
fn watertight_casters_never_leak_in_closed_meshes() {
    let (w, h) = (320, 240);
    let casters = watertight_casters();
    assert_eq!(casters.len(), 16, "10 CPU and 6 GPU casters");
    let probes = [
        Method::parse("cpu-cast:bvh").unwrap(),
        Method::parse("gpu-cast:bvh").unwrap(),
    ];
    let mut methods = casters.clone();
    methods.extend(probes);
    let mut closed = 0;
    let mut probe_leaks = [0usize; 2];
    for case in stress::cases(w, h).into_iter().filter(|c| c.closed_inside) {
        closed += 1;
        for r in stress::run_case(&case, &methods) {
            assert!(r.ok(), "{} / {}: {}", r.case, r.method, r.status);
            assert_eq!(r.non_finite, 0, "{} / {} wrote NaN/inf", r.case, r.method);
            let leaks = r.leaks.expect("closed case counts leaks");
            if let Some(p) = probes.iter().position(|m| m.name() == r.method) {
                probe_leaks[p] += leaks;
                continue;
            }
            eprintln!(
                "{} / {}: {leaks} leaks, {:?} errors vs f64, {:?} ties",
                r.case, r.method, r.errors_vs_f64, r.ties_vs_f64
            );
            assert_eq!(leaks, 0, "{} leaks in {}", r.method, r.case);
            assert_eq!(r.errors_vs_f64, Some(0), "{} in {}", r.method, r.case);
        }
    }
    assert!(closed >= 2, "the closed-mesh cases");
    eprintln!(
        "Möller–Trumbore leaks at {w}x{h}: cpu-cast:bvh {}, gpu-cast:bvh {}",
        probe_leaks[0], probe_leaks[1]
    );
    assert!(
        probe_leaks.iter().all(|&l| l > 0),
        "the probe size no longer shows Möller–Trumbore leaks: {probe_leaks:?}"
    );
}

/// Every `+watertight` caster agrees with Embree on the built-in scenes, both views.
#[test]
fn watertight_casters_agree_with_embree_on_builtin_scenes() {
    for scene in builtin_scenes() {
        let cams = cameras(&scene, W, H);
        let refs: Vec<HitBuffer> = cams
            .iter()
            .map(|(_, c)| embree_reference(&scene, c))
            .collect();
        for m in watertight_casters() {
            let mut r = m
                .prepare(&scene)
                .unwrap_or_else(|e| panic!("{} on {}: {e:#}", m.name(), scene.name));
            for ((view, cam), reference) in cams.iter().zip(&refs) {
                let hb = r.render(cam).unwrap();
                let c = compare(&hb, reference);
                eprintln!(
                    "{} {} {}: {} errors, {} ties",
                    scene.name,
                    view.name(),
                    m.name(),
                    c.errors,
                    c.ties()
                );
                assert_eq!(hb.non_finite(), 0);
                assert_eq!(
                    c.errors,
                    0,
                    "{} on {} {}",
                    m.name(),
                    scene.name,
                    view.name()
                );
            }
        }
    }
}
