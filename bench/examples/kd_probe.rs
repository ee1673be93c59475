// temp: kd build time + tree hash
use std::hash::{Hash, Hasher};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = args.get(1).cloned().unwrap_or("sphere:1000000".into());
    let reps: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(3);
    let assets = std::env::var("ACCEL_ASSETS")
        .ok()
        .map(std::path::PathBuf::from);
    let scene = render::scene_load::load_scene(&spec, assets.as_deref()).unwrap();
    let tris = scene.triangles();
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let kd = accel::kdtree::KdTree::build(&tris);
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let t = kd.tree();
        let mut h = std::collections::hash_map::DefaultHasher::new();
        bytemuck::cast_slice::<_, u8>(&t.nodes).hash(&mut h);
        t.prims.hash(&mut h);
        println!(
            "{spec} {ms:.0} ms nodes {} prims {} hash {:016x}",
            t.nodes.len(),
            t.prims.len(),
            h.finish()
        );
    }
}
