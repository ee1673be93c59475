//! The effect of the bin and tile sizes of `gpu-raster-tiled`: every
//! (bin, tile) pair on each scene and view, timed (GPU timestamps where the adapter has
//! trustworthy ones), its per-stage split, and a check that the HitBuffer is the same in
//! every bit as with the default sizes (128 / 8) and has no errors against Embree.
//!
//! ```text
//! cargo run --release -p bench --example tiled_sizes -- [--size 1920x1080] [--reps 5]
//!     [--scenes cornell,dragon,elephant] [--sizes 64/8,128/8,256/8,128/16,256/16]
//! ```
//! A Markdown table goes to stdout, progress to stderr.

use anyhow::{bail, Context, Result};
use render::raster::tiled::{TiledParams, TiledRenderer};
use render::raster::Cull;
use render::{camera_for, compare, load_scene, HitBuffer, Method, Renderer, View};

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        f64::NAN
    } else {
        s[s.len() / 2]
    }
}

fn same_bits(a: &HitBuffer, b: &HitBuffer) -> bool {
    a.prim == b.prim
        && a.t
            .iter()
            .zip(&b.t)
            .all(|(x, y)| x.to_bits() == y.to_bits())
        && a.u
            .iter()
            .zip(&b.u)
            .all(|(x, y)| x.to_bits() == y.to_bits())
        && a.v
            .iter()
            .zip(&b.v)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

fn main() -> Result<()> {
    let mut size = "1920x1080".to_string();
    let mut reps = 5usize;
    let mut scenes = "cornell,dragon,elephant".to_string();
    let mut sizes = "64/8,128/8,256/8,128/16,256/16".to_string();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--size" => size = val()?,
            "--reps" => reps = val()?.parse()?,
            "--scenes" => scenes = val()?,
            "--sizes" => sizes = val()?,
            _ => bail!("unknown argument {a} (see the file's header for the usage)"),
        }
    }
    let (w, h) = size
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)))
        .with_context(|| format!("--size {size}: expected WxH"))?;
    let pairs: Vec<TiledParams> = sizes
        .split(',')
        .map(|p| {
            let (b, t) = p
                .split_once('/')
                .with_context(|| format!("--sizes {p}: expected BIN/TILE"))?;
            Ok(TiledParams {
                bin_size: b.parse()?,
                tile_size: t.parse()?,
            })
        })
        .collect::<Result<_>>()?;
    let ctx = render::gpu::GpuContext::shared()?;
    eprintln!(
        "adapter: {}; {w}x{h}, {reps} timed runs after 2 warm-up",
        ctx.describe()
    );
    println!("| scene | view | bin | tile | render ms (median) | setup / bin / coarse / fine ms | same bits as 128/8 | errors vs embree |");
    println!("|---|---|---:|---:|---:|---|---|---:|");
    for name in scenes.split(',') {
        let scene = load_scene(name, None)?;
        let tris = scene.triangles();
        let mut embree = Method::Embree.prepare(&scene)?;
        let mut default =
            TiledRenderer::with_params(&tris, Cull::for_scene(&scene), TiledParams::default())?;
        for view in View::ALL {
            let cam = camera_for(&scene, view, w, h);
            let reference = embree.render(&cam)?;
            let base = default.render(&cam)?;
            for &p in &pairs {
                let mut r = match TiledRenderer::with_params(&tris, Cull::for_scene(&scene), p) {
                    Ok(r) => r,
                    Err(e) => {
                        println!(
                            "| {} | {} | {} | {} | - | - | - | {e:#} |",
                            scene.name,
                            view.name(),
                            p.bin_size,
                            p.tile_size
                        );
                        continue;
                    }
                };
                let hb = r.render(&cam)?;
                let t = r.time(&cam, 2, reps)?;
                let stages = r
                    .median_stage_ms()
                    .map(|s| format!("{:.3} / {:.3} / {:.3} / {:.3}", s[0], s[1], s[2], s[3]))
                    .unwrap_or_else(|| "-".into());
                let c = compare(&hb, &reference);
                println!(
                    "| {} | {} | {} | {} | {:.3} | {} | {} | {} |",
                    scene.name,
                    view.name(),
                    p.bin_size,
                    p.tile_size,
                    median(&t.render_ms),
                    stages,
                    if same_bits(&hb, &base) { "yes" } else { "NO" },
                    c.errors
                );
            }
        }
    }
    Ok(())
}
