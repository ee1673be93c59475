//! Every `cpu-cast:<structure>` returns exactly the bits of `cpu-cast:brute`
//! (triangle id, t, u, v per pixel) on the built-in scenes and, when the assets folder
//! exists, on the real models, both views; and agrees with Embree up to ties (and the
//! documented crack pixels of f32 Möller–Trumbore at shared edges).

use accel::StructureKind;
use render::{compare, Method};
use tests::*;

fn check(scene: &render::Scene, w: u32, h: u32) {
    let mut brute = Method::CpuCast(
        StructureKind::Brute,
        accel::intersect::Isect::MollerTrumbore,
    )
    .prepare(scene)
    .unwrap();
    let mut embree = Method::Embree.prepare(scene).unwrap();
    for (view, cam) in cameras(scene, w, h) {
        let reference = brute.render(&cam).unwrap();
        let e = embree.render(&cam).unwrap();
        let ce = compare(&reference, &e);
        assert_eq!(
            ce.errors,
            ce.errors_at_edges,
            "{} {}: brute vs embree {:?}",
            scene.name,
            view.name(),
            ce
        );
        for kind in StructureKind::ALL
            .into_iter()
            .filter(|k| *k != StructureKind::Brute)
        {
            let hb = Method::CpuCast(kind, accel::intersect::Isect::MollerTrumbore)
                .prepare(scene)
                .unwrap()
                .render(&cam)
                .unwrap();
            let differing = (0..hb.len())
                .filter(|&i| {
                    hb.prim[i] != reference.prim[i]
                        || hb.t[i].to_bits() != reference.t[i].to_bits()
                        || hb.u[i].to_bits() != reference.u[i].to_bits()
                        || hb.v[i].to_bits() != reference.v[i].to_bits()
                })
                .count();
            assert_eq!(
                differing,
                0,
                "{} {} {}: {differing} pixels differ from cpu-cast:brute",
                scene.name,
                view.name(),
                kind.name()
            );
            assert_eq!(hb.non_finite(), 0);
        }
        eprintln!(
            "{} {}: all structures equal brute; vs embree {} ties, {} crack errors",
            scene.name,
            view.name(),
            ce.ties(),
            ce.errors_at_edges
        );
    }
}

#[test]
fn every_structure_equals_brute_force_on_builtin_scenes() {
    for scene in builtin_scenes() {
        check(&scene, W, H);
    }
}

#[test]
fn every_structure_equals_brute_force_on_real_models() {
    for scene in asset_scenes(&["dragon", "elephant", "bunny", "teapot_in_stadium"]) {
        check(&scene, 64, 36);
    }
}
