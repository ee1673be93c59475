//! The two forms of the f64 oracle return the same bits: `cpu-cast:bvh-f64` (a
//! conservative f64 traversal of a BVH) against `cpu-cast:brute-f64` (every triangle),
//! on the built-in scenes in both views, every stress case, the real models at a
//! small size, and seeded random rays.

use accel::bvh_f64::BvhF64;
use accel::{Hit, Ray};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use render::cpu_cast::brute_f64;
use render::{Camera, HitBuffer, Method, Scene};
use tests::*;

fn render_both(scene: &Scene, cams: &[Camera]) -> Vec<(HitBuffer, HitBuffer)> {
    let mut brute = Method::CpuCastBruteF64.prepare(scene).unwrap();
    let mut bvh = Method::CpuCastBvhF64.prepare(scene).unwrap();
    cams.iter()
        .map(|c| (bvh.render(c).unwrap(), brute.render(c).unwrap()))
        .collect()
}

fn assert_same(what: &str, got: &HitBuffer, want: &HitBuffer) {
    let diff = got.bit_differences(want);
    assert_eq!(
        diff, 0,
        "{what}: bvh-f64 differs from brute-f64 in {diff} pixels"
    );
    assert!(
        want.coverage() > 0.0 || want.is_empty(),
        "{what}: nothing hit"
    );
}

#[test]
fn bvh_f64_equals_brute_f64_on_builtin_scenes() {
    for scene in builtin_scenes() {
        let cams: Vec<(render::View, Camera)> = cameras(&scene, W, H);
        let only: Vec<Camera> = cams.iter().map(|c| c.1).collect();
        for ((view, _), (got, want)) in cams.iter().zip(render_both(&scene, &only)) {
            assert_same(&format!("{} {}", scene.name, view.name()), &got, &want);
        }
    }
}

#[test]
fn bvh_f64_equals_brute_f64_on_stress_cases() {
    for case in render::stress::cases(96, 72) {
        for (k, (got, want)) in render_both(&case.scene, &case.cameras).iter().enumerate() {
            assert_same(&format!("{} camera {k}", case.name), got, want);
        }
    }
}

#[test]
fn bvh_f64_equals_brute_f64_on_real_models() {
    for scene in asset_scenes(&["dragon", "elephant"]) {
        let cams: Vec<(render::View, Camera)> = cameras(&scene, 64, 36);
        let only: Vec<Camera> = cams.iter().map(|c| c.1).collect();
        for ((view, _), (got, want)) in cams.iter().zip(render_both(&scene, &only)) {
            assert_same(&format!("{} {}", scene.name, view.name()), &got, &want);
        }
    }
}

/// Random origins in the scene's bounds (slightly enlarged) and random directions,
/// a fifth of them with a zero component; compared ray by ray.
#[test]
fn bvh_f64_equals_brute_f64_on_random_rays() {
    let mut scenes = builtin_scenes();
    scenes.extend(asset_scenes(&["dragon"]));
    for (s, scene) in scenes.iter().enumerate() {
        let tris = scene.triangles();
        let bvh = BvhF64::build(&tris);
        let b = tris.bounds();
        let (c, e) = (b.center(), b.extent() * 0.6);
        let mut rng = ChaCha8Rng::seed_from_u64(2000 + s as u64);
        let n = if tris.len() > 20_000 { 300 } else { 3000 };
        let mut hits = 0;
        for k in 0..n {
            let r = |rng: &mut ChaCha8Rng| {
                Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                )
            };
            let o = c + e * r(&mut rng);
            let mut d = r(&mut rng);
            if k % 5 == 0 {
                d[k % 3] = 0.0;
            }
            let ray = Ray::new(o, d);
            let want = brute_f64(&tris, &ray);
            let got = bvh.intersect(&tris, &ray);
            assert!(
                Hit::same_bits(&got, &want),
                "{} ray {k} {ray:?}: bvh-f64 {got:?} != brute-f64 {want:?}",
                scene.name
            );
            hits += want.is_hit() as usize;
        }
        assert!(hits * 10 > n, "{}: only {hits} of {n} rays hit", scene.name);
    }
}
