use render::raster::cpu::{rasterize, CpuRasterOptions};
use render::{camera_for, load_scene, View};
use std::time::Instant;
fn main() {
    for name in ["cornell", "dragon"] {
        let scene = load_scene(name, None).unwrap();
        let tris = scene.triangles();
        for view in View::ALL {
            let cam = camera_for(&scene, view, 1920, 1080);
            let mut best = f64::MAX;
            for _ in 0..5 {
                let t0 = Instant::now();
                rasterize(
                    &tris,
                    &cam,
                    render::raster::Cull::for_scene(&scene),
                    &CpuRasterOptions::default(),
                );
                best = best.min(t0.elapsed().as_secs_f64() * 1e3);
            }
            println!("{name} {}: best {best:.1} ms", view.name());
        }
    }
}
