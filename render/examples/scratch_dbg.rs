use render::{camera_for, load_scene, View};
fn main() {
    let scene = load_scene("elephant", None).unwrap();
    let tris = scene.triangles();
    for view in [View::Base, View::Zoom50] {
        let cam = camera_for(&scene, view, 1920, 1080);
        let rg = cam.raygen();
        let m = cam.view_proj().as_dmat4();
        println!(
            "{} eye {:?} near {} far {}",
            view.name(),
            cam.eye,
            cam.near,
            cam.far
        );
        let mut worst: f64 = 0.0;
        for &(x, y) in &[
            (1423u32, 143u32),
            (0, 0),
            (1919, 1079),
            (960, 540),
            (100, 900),
        ] {
            let ray = rg.ray(x, y);
            for t in [0.3f64, 0.5, 1.0, 2.0] {
                let p = ray.origin.as_dvec3() + ray.dir.as_dvec3() * t;
                let c = m * p.extend(1.0);
                let (nx, ny) = (c.x / c.w, c.y / c.w);
                let sx = (x as f32 + 0.5) * rg.sx_scale - 1.0;
                let sy = 1.0 - (y as f32 + 0.5) * rg.sy_scale;
                let d = ((nx - sx as f64).abs()).max((ny - sy as f64).abs());
                worst = worst.max(d);
                if t == 0.5 {
                    println!(
                        "  px ({x},{y}) t {t}: ndc err ({:.3e}, {:.3e}) = {:.4} px; w {} vs t",
                        nx - sx as f64,
                        ny - sy as f64,
                        d / rg.sx_scale as f64,
                        c.w
                    );
                }
            }
        }
        println!("  worst {worst:.3e} NDC");
    }
    let _ = tris;
}
