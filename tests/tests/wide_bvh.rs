//! The wide BVHs (`cpu-cast:bvh4`, `cpu-cast:bvh8`, the packet traversal
//! `cpu-cast:bvh8-packet`, and their `+watertight` variants)
//! return exactly the bits of brute force with the same triangle test (triangle id, t,
//! u, v per ray): on the built-in scenes and the real models in both views, on seeded
//! random rays, and on the stress cases, where the watertight variants also never leak
//! in the closed meshes. (`cpu_cast.rs` checks the Möller–Trumbore rows along with
//! every other structure.)

use accel::intersect::Isect;
use accel::{Accel, Hit, Ray, StructureKind, Triangles};
use render::{stress, HitBuffer, Method};
use tests::*;

const WIDE: [StructureKind; 3] = [
    StructureKind::Bvh4,
    StructureKind::Bvh8,
    StructureKind::Bvh8Packet,
];

/// Every wide row against `cpu-cast:brute` with the same test, every camera. Returns
/// the rendered HitBuffers of the wide rows (for leak counts).
fn check_cams(
    scene: &render::Scene,
    cams: &[(String, render::Camera)],
    reference: StructureKind,
) -> Vec<(Method, Vec<HitBuffer>)> {
    let mut out = Vec::new();
    for isect in Isect::ALL {
        let mut brute = Method::CpuCast(reference, isect).prepare(scene).unwrap();
        let refs: Vec<HitBuffer> = cams.iter().map(|(_, c)| brute.render(c).unwrap()).collect();
        for kind in WIDE {
            let m = Method::CpuCast(kind, isect);
            let mut r = m.prepare(scene).unwrap();
            let mut hbs = Vec::new();
            for ((view, cam), reference) in cams.iter().zip(&refs) {
                let hb = r.render(cam).unwrap();
                let d = hb.bit_differences(reference);
                assert_eq!(
                    d,
                    0,
                    "{} {view} {}: {d} pixels differ",
                    scene.name,
                    m.name()
                );
                assert_eq!(hb.non_finite(), 0);
                hbs.push(hb);
            }
            out.push((m, hbs));
        }
    }
    out
}

#[test]
fn wide_bvhs_equal_brute_force_on_builtin_scenes() {
    for scene in builtin_scenes() {
        check_cams(&scene, &named_cameras(&scene, W, H), StructureKind::Brute);
    }
}

#[test]
fn wide_bvhs_equal_brute_force_on_real_models() {
    for scene in asset_scenes(&["dragon", "elephant", "bunny", "teapot_in_stadium"]) {
        check_cams(&scene, &named_cameras(&scene, 64, 36), StructureKind::Brute);
    }
}

/// Seeded rays from everywhere in and around the knot, in every direction, some with
/// zero direction components.
#[test]
fn wide_bvhs_equal_brute_force_on_random_rays() {
    let scene = render::load_scene("knot:3000", None).unwrap();
    let tris: Triangles = scene.triangles();
    let b = tris.bounds();
    let brute = accel::registry::build(StructureKind::Brute, &tris);
    let wide: Vec<Box<dyn Accel>> = WIDE
        .iter()
        .map(|&k| accel::registry::build(k, &tris))
        .collect();
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let rays: Vec<Ray> = (0..20_000)
        .map(|k| {
            let mut p = || b.min + (b.max - b.min) * glam::Vec3::new(rnd(), rnd(), rnd());
            let o = (p() - b.center()) * 1.6 + b.center();
            let mut d = p() - o;
            if k % 5 == 0 {
                d[k % 3] = 0.0;
            }
            Ray::new(o, d)
        })
        .collect();
    let mut hits = 0;
    for isect in Isect::ALL {
        let want: Vec<Hit> = rays
            .iter()
            .map(|r| brute.intersect_with(&tris, r, isect))
            .collect();
        hits += want.iter().filter(|h| h.is_hit()).count();
        for w in &wide {
            // one by one, and as the renderers hand them over: 64 at a time
            let mut many = vec![Hit::NONE; rays.len()];
            for (r, o) in rays.chunks(64).zip(many.chunks_mut(64)) {
                w.trace_many(&tris, r, isect, accel::intersect::Query::Closest, o);
            }
            for (k, ray) in rays.iter().enumerate() {
                let got = w.intersect_with(&tris, ray, isect);
                for (how, got) in [("single", got), ("trace_many", many[k])] {
                    assert!(
                        Hit::same_bits(&got, &want[k]),
                        "{}{} {how} ray {k} {ray:?}: {got:?} != brute {:?}",
                        w.kind().name(),
                        isect.suffix(),
                        want[k]
                    );
                }
            }
        }
    }
    assert!(hits > 5_000, "only {hits} hits");
}

/// The stress cases (huge offsets, extreme depth ranges, axis rays, closed meshes seen
/// from inside...): the same bits as brute force (as `cpu-cast:bvh` where a case is too
/// large for brute force; `cpu_cast.rs` shows that one equal to brute), and no leak of a
/// `+watertight` wide row in a closed mesh.
#[test]
fn wide_bvhs_equal_brute_force_on_stress_cases() {
    let mut closed = 0;
    for case in stress::cases(80, 60) {
        let reference = if case.scene.triangle_count() <= stress::BRUTE_MAX_TRIANGLES {
            StructureKind::Brute
        } else {
            StructureKind::Bvh
        };
        let cams: Vec<(String, render::Camera)> = case
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| (format!("{} camera {i}", case.name), *c))
            .collect();
        let rows = check_cams(&case.scene, &cams, reference);
        if case.closed_inside {
            closed += 1;
            for (m, hbs) in rows
                .iter()
                .filter(|(m, _)| m.isect() == Some(Isect::Watertight))
            {
                let leaks: usize = hbs
                    .iter()
                    .map(|h| h.prim.iter().filter(|&&p| p == HitBuffer::NONE).count())
                    .sum();
                assert_eq!(leaks, 0, "{} leaks in {}", m.name(), case.name);
            }
        }
    }
    assert!(closed >= 2);
}
