//! criterion benches of the CPU kernels: structure build, and single-threaded traversal
//! of one frame of primary rays per structure with Embree on the same rays (`rtcIntersect1`,
//! and the packet API `rtcIntersect8` as a second reference), so rays/s read as a ratio to
//! Embree from one run. Scene: the dragon when the assets folder is
//! found, else the built-in sphere:100000.
//!
//!   cargo bench -p bench --bench cpu -- --warm-up-time 1 --measurement-time 3

use accel::intersect::Isect;
use accel::registry::build;
use accel::structure::StructureKind;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use render::{camera_for, View};
use std::hint::black_box;

fn scene() -> render::Scene {
    match render::load_scene("dragon", None) {
        Ok(s) => s,
        Err(_) => render::load_scene("sphere:100000", None).expect("built-in sphere"),
    }
}

/// One frame of primary rays at 320x180 (base view), in 8x8 tiles (row-major within a
/// tile: the order `cpu-cast` renders packet structures in): the same rays for every
/// kernel.
fn rays(scene: &render::Scene) -> Vec<accel::Ray> {
    let cam = camera_for(scene, View::Base, 320, 180);
    let rg = cam.raygen();
    let tile = render::cpu_cast::TILE;
    (0..180u32.div_ceil(tile))
        .flat_map(|ty| (0..320u32.div_ceil(tile)).map(move |tx| (tx, ty)))
        .flat_map(|(tx, ty)| {
            (ty * tile..(ty * tile + tile).min(180))
                .flat_map(move |y| (tx * tile..(tx * tile + tile).min(320)).map(move |x| (x, y)))
        })
        .map(|(x, y)| rg.ray(x, y))
        .collect()
}

fn builds(c: &mut Criterion) {
    let s = scene();
    let tris = s.triangles();
    let mut g = c.benchmark_group(format!("build/{}", s.name));
    g.sample_size(10);
    for kind in StructureKind::ALL
        .into_iter()
        .filter(|k| *k != StructureKind::Brute)
    {
        g.bench_function(kind.name(), |b| b.iter(|| black_box(build(kind, &tris))));
    }
    g.bench_function("embree", |b| {
        b.iter(|| black_box(render::embree::EmbreeScene::new(&s, true).unwrap()))
    });
    g.finish();
}

fn traversal(c: &mut Criterion) {
    let s = scene();
    let tris = s.triangles();
    let rays = rays(&s);
    let mut g = c.benchmark_group(format!("trace/{}", s.name));
    g.sample_size(10);
    g.throughput(Throughput::Elements(rays.len() as u64));
    for kind in StructureKind::ALL
        .into_iter()
        .filter(|k| *k != StructureKind::Brute)
    {
        let a = build(kind, &tris);
        for isect in Isect::ALL {
            g.bench_with_input(
                BenchmarkId::from_parameter(format!("{}{}", kind.name(), isect.suffix())),
                &rays,
                |b, rays| {
                    let group = a.packet_rays();
                    let mut out = vec![accel::Hit::NONE; group];
                    let q = accel::intersect::Query::Closest;
                    b.iter(|| {
                        let mut hits = 0u32;
                        if group > 1 {
                            // packets of consecutive rays (one 8x8 tile each)
                            for c in rays.chunks(group) {
                                a.trace_many(&tris, c, isect, q, &mut out[..c.len()]);
                                hits += out[..c.len()].iter().filter(|h| h.is_hit()).count() as u32;
                            }
                        } else {
                            for r in rays {
                                hits += a.intersect_with(&tris, r, isect).is_hit() as u32;
                            }
                        }
                        black_box(hits)
                    })
                },
            );
        }
    }
    for robust in [true, false] {
        let e = render::embree::EmbreeScene::new(&s, robust).unwrap();
        let name = if robust {
            "embree-robust"
        } else {
            "embree-default"
        };
        g.bench_with_input(BenchmarkId::from_parameter(name), &rays, |b, rays| {
            b.iter(|| {
                let mut hits = 0u32;
                for r in rays {
                    hits += e.intersect(r).is_hit() as u32;
                }
                black_box(hits)
            })
        });
    }
    // Embree's packet API on the same rays, 8 consecutive rays (a tile's row of 8 pixels) a call
    let e = render::embree::EmbreeScene::new(&s, true).unwrap();
    g.bench_with_input(
        BenchmarkId::from_parameter("embree-robust-packet8"),
        &rays,
        |b, rays| {
            let mut out = [accel::Hit::NONE; 8];
            b.iter(|| {
                let mut hits = 0u32;
                for c in rays.chunks(8) {
                    e.intersect8(c, &mut out);
                    hits += out[..c.len()].iter().filter(|h| h.is_hit()).count() as u32;
                }
                black_box(hits)
            })
        },
    );
    g.finish();
}

// No criterion plots: its plotters backend would need a system font.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = builds, traversal
}
criterion_main!(benches);
