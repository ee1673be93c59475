//! Measures where a ray caster's acceleration structure starts to pay: render time of
//! brute force against each structure on small scenes (spheres of n triangles and the
//! Cornell box), both views, the CPU casters and the GPU casters. The stage plan's
//! `STRUCTURE_THRESHOLD` (render::analysis) is set from these figures.
//!
//! `cargo run --release -p bench --example structure_threshold -- [WxH] [reps]`

use render::{camera_for, load_scene, Method, View};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let (w, h) = args
        .get(1)
        .and_then(|s| s.split_once('x'))
        .map(|(a, b)| (a.parse().unwrap(), b.parse().unwrap()))
        .unwrap_or((320u32, 180u32));
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(15);
    let families: [(&str, Vec<&str>); 2] = [
        (
            "cpu-cast",
            vec!["brute", "octree-seed", "octree", "kdtree", "bvh"],
        ),
        (
            "gpu-cast",
            vec!["brute", "octree-seed", "octree", "kdtree", "bvh"],
        ),
    ];
    let specs = [
        "sphere:4",
        "sphere:8",
        "sphere:12",
        "sphere:16",
        "sphere:24",
        "cornell",
        "sphere:40",
        "sphere:60",
        "sphere:84",
        "sphere:112",
    ];
    println!("{w}x{h}, median of {reps} renders (wall clock around submit and wait on the GPU)");
    println!("family | scene | tris | view | brute ms | best structure | its ms | brute / best");
    for (family, structures) in &families {
        for spec in specs {
            let scene = load_scene(spec, None)?;
            for view in View::ALL {
                let cam = camera_for(&scene, view, w, h);
                let mut times = Vec::new();
                for s in structures {
                    let m = Method::parse(&format!("{family}:{s}"))?;
                    let mut r = match m.prepare(&scene) {
                        Ok(r) => r,
                        Err(e) => {
                            eprintln!("{}: {e:#}", m.name());
                            continue;
                        }
                    };
                    let t = r.time(&cam, 2, reps)?;
                    times.push((s.to_string(), median(t.render_ms)));
                }
                let Some(brute) = times.iter().find(|t| t.0 == "brute").map(|t| t.1) else {
                    continue;
                };
                let best = times
                    .iter()
                    .filter(|t| t.0 != "brute")
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                println!(
                    "{family} | {spec} | {} | {} | {brute:.3} | {} | {:.3} | {:.2}",
                    scene.triangle_count(),
                    view.name(),
                    best.0,
                    best.1,
                    brute / best.1
                );
            }
        }
    }
    Ok(())
}
