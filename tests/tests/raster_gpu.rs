//! Issue 5 (part): `hw-raster` (the GPU's own rasterizer) and `gpu-raster-tiled`
//! (Laine–Karras style compute pipeline), against Embree on lavapipe in CI.

use glam::Vec3;
use render::raster::cpu::{rasterize, CpuRasterOptions};
use render::raster::hw::HwRasterRenderer;
use render::raster::setup::Cull;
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

#[test]
fn hw_raster_matches_embree_on_builtin_scenes() {
    let ctx = render::gpu::GpuContext::shared().unwrap();
    eprintln!("adapter: {}", ctx.describe());
    let (mut ties, mut fallbacks) = (0, 0);
    for scene in builtin_scenes() {
        let mut e = Method::Embree.prepare(&scene).unwrap();
        let mut hw = HwRasterRenderer::new(&scene).unwrap();
        for (view, cam) in cameras(&scene, W, H) {
            let r = e.render(&cam).unwrap();
            let hb = hw.render(&cam).unwrap();
            let c = compare(&hb, &r);
            report(
                &format!("hw-raster {} {} vs embree", scene.name, view.name()),
                &c,
                &format!("{:?}", hw.last_stats),
            );
            assert_eq!(c.errors, 0, "{} {}: {c:?}", scene.name, view.name());
            assert_eq!(hb.non_finite(), 0);
            assert_eq!(
                hw.last_stats.covered as usize,
                hb.prim.iter().filter(|&&p| p != HitBuffer::NONE).count()
            );
            // The hardware's snapping may move a silhouette by a fraction of a pixel, not more.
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
        }
    }
    eprintln!("hw-raster, all built-in scenes and views: {ties} ties, {fallbacks} ray fallbacks");
}
