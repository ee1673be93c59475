//! Tests of the kd-tree: build invariants, traversal against brute force, degenerate
//! inputs, the parallel build, the event key.

use super::build::{build_tree, sanitize};
use super::clip::clip_triangle_bounds;
use super::events::{
    axis_events, ev_kind, ev_pos, ev_tri, event, from_ord, ord_bits, root_events, PLANAR,
};
use super::*;
use crate::brute::intersect_all;
use crate::geom::Aabb;
use crate::layout::NodeKind;
use crate::test_util::{uv_sphere, Quads};
use glam::{DVec3, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn soup(rng: &mut ChaCha8Rng, n: usize, extent: f32, size: f32) -> Triangles {
    let mut v = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let c = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * extent;
        for _ in 0..3 {
            let d = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ) * size;
            let p = c + d;
            v.push([p.x, p.y, p.z, 0.0]);
        }
    }
    Triangles { v }
}

/// Unit quads on the integer grid of the plane `axis = c`, two triangles each.
/// `tris` with 2,000 coincident copies of one triangle added (one position group of
/// 2,000 events per axis).
fn with_copies(mut tris: Triangles) -> Triangles {
    for _ in 0..2_000 {
        tris.v.extend_from_slice(&[
            [0.1, 0.2, 0.3, 0.0],
            [0.5, 0.25, 0.3, 0.0],
            [0.2, 0.6, 0.35, 0.0],
        ]);
    }
    tris
}

fn grid(v: &mut Vec<[f32; 4]>, axis: usize, c: f32, n: i32, flip: bool) {
    for i in 0..n {
        for j in 0..n {
            let q = |a: i32, b: i32| {
                let mut p = [0.0f32; 4];
                p[axis] = c;
                p[(axis + 1) % 3] = a as f32;
                p[(axis + 2) % 3] = b as f32;
                p
            };
            let (p00, p10, p01, p11) = (q(i, j), q(i + 1, j), q(i, j + 1), q(i + 1, j + 1));
            if flip ^ ((i + j) % 2 == 0) {
                v.extend_from_slice(&[p00, p10, p11, p00, p11, p01]);
            } else {
                v.extend_from_slice(&[p00, p10, p01, p10, p11, p01]);
            }
        }
    }
}

/// The builds every correctness test runs: the default (small nodes on bit sets), the
/// event sweep all the way down (`small_nodes: 0`, no binned levels), and binned levels
/// down to 256 references (the test scenes are smaller than the default's threshold).
fn params_to_test() -> [KdTreeParams; 3] {
    let d = KdTreeParams::default();
    assert!(
        d.small_nodes > 0,
        "the default no longer builds small nodes on bit sets"
    );
    [
        d.clone(),
        KdTreeParams {
            small_nodes: 0,
            binned_above: usize::MAX,
            ..d.clone()
        },
        KdTreeParams {
            binned_above: 256,
            ..d
        },
    ]
}

fn build_checked(tris: &Triangles, p: &KdTreeParams) -> KdTree {
    let kd = KdTree::build_with(tris, p);
    let r = kd
        .tree()
        .validate(tris.len(), |i| tris.bounds_of(i), PROMISES);
    assert!(r.is_ok(), "validate: {r:?}");
    assert!(kd.max_depth() <= MAX_DEPTH_LIMIT);
    assert_eq!(
        kd.stats().leaves + (kd.stats().nodes - kd.stats().leaves),
        kd.tree().nodes.len()
    );
    kd
}

fn bits(h: &Hit) -> (u32, u32, u32, u32) {
    (h.prim, h.t.to_bits(), h.u.to_bits(), h.v.to_bits())
}

/// Compares against brute force; returns the number of rays that hit something.
fn check(tris: &Triangles, kd: &KdTree, rays: &[Ray]) -> usize {
    let mut hits = 0;
    for (i, r) in rays.iter().enumerate() {
        let a = kd.intersect(tris, r);
        let b = intersect_all(tris, r);
        assert_eq!(bits(&a), bits(&b), "ray {i} {r:?}: kd {a:?} brute {b:?}");
        hits += b.is_hit() as usize;
    }
    hits
}

/// Rays from outside towards the box and from inside in random directions, with
/// some direction components set to +0 or -0 and lengths from 0.01 to 100.
/// Rays whose origin lies exactly on a split plane of the tree (or one ulp either
/// side), most with a zero direction component on that axis so they stay in it (none
/// for a tree without splits).
fn split_plane_rays(rng: &mut ChaCha8Rng, kd: &KdTree, count: usize) -> Vec<Ray> {
    let nodes = &kd.tree().nodes;
    let splits: Vec<(usize, f32)> = nodes
        .iter()
        .filter(|n| n.kind() == NodeKind::Internal)
        .map(|n| {
            (
                n.tag() as usize,
                nodes[n.first as usize].max[n.tag() as usize],
            )
        })
        .collect();
    if splits.is_empty() {
        return Vec::new();
    }
    let b = nodes[0].bounds();
    (0..count)
        .map(|i| {
            let (k, p) = splits[rng.gen_range(0..splits.len())];
            let mut o = b.min + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * b.extent();
            o[k] = match i % 8 {
                6 => p.next_down(),
                7 => p.next_up(),
                5 => p.next_down().next_down(),
                _ => p,
            };
            let mut d = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            if i % 4 != 3 {
                d[k] = if i % 2 == 0 { 0.0 } else { -0.0 };
            }
            if i % 5 == 0 {
                // Aim at a vertex lying in the plane, if the random origin allows.
                d[(k + 1) % 3] = 0.0;
            }
            Ray::new(o, d)
        })
        .collect()
}

fn random_rays(rng: &mut ChaCha8Rng, b: &Aabb, count: usize) -> Vec<Ray> {
    let c = b.center();
    let r = b.extent().length().max(1e-3);
    let in_box = |rng: &mut ChaCha8Rng| {
        b.min - 0.05 * b.extent() + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.1 * b.extent()
    };
    (0..count)
        .map(|i| {
            let (o, mut d) = if i % 2 == 0 {
                let u = Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                let o = c + u.normalize_or(Vec3::X) * 1.5 * r;
                (o, in_box(rng) - o)
            } else {
                let o = in_box(rng);
                (
                    o,
                    Vec3::new(
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                    ),
                )
            };
            if i % 5 == 0 {
                d[rng.gen_range(0..3)] = if rng.gen() { 0.0 } else { -0.0 };
            }
            if i % 17 == 0 {
                let k = rng.gen_range(0..3);
                d[k] = 0.0;
                d[(k + 1) % 3] = -0.0;
            }
            d *= 10f32.powf(rng.gen_range(-2.0..2.0));
            Ray::new(o, d)
        })
        .collect()
}

#[test]
fn sphere_and_soup_match_brute_force() {
    for p in &params_to_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sphere = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 32, 48, Quads::AbcNoPoles);
        let kd = build_checked(&sphere, p);
        let rays = random_rays(&mut rng, &sphere.bounds(), 4000);
        let hits = check(&sphere, &kd, &rays);
        assert!(hits > 1000, "only {hits} hits");
        check_coverage(&sphere, &kd);
        check(&sphere, &kd, &split_plane_rays(&mut rng, &kd, 2000));

        let s = soup(&mut rng, 3000, 10.0, 0.6);
        let kd = build_checked(&s, p);
        let rays = random_rays(&mut rng, &s.bounds(), 4000);
        let hits = check(&s, &kd, &rays);
        assert!(hits > 1000, "only {hits} hits");
        check_coverage(&s, &kd);
    }
}

/// Scenes of at most 64 triangles, so the default build makes the whole tree on bit
/// sets from the root (`small`): flat triangles on a few shared levels of each axis
/// (where planar references go to either side of a split in their plane), coincident
/// copies and random triangles, checked against brute force on random rays and on rays
/// through every flat triangle along its normal, from both sides.
#[test]
fn small_scenes_with_flat_triangles_match_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut flat_hits = 0;
    for _ in 0..300 {
        let n = rng.gen_range(4..=64);
        let mut v = Vec::new();
        let mut flats = Vec::new();
        while v.len() < 3 * n {
            let c = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 4.0;
            match rng.gen_range(0..4) {
                0 | 1 => {
                    // flat on axis k at one of three levels
                    let k = rng.gen_range(0..3);
                    let level = rng.gen_range(0..3) as f32 * 1.5;
                    let mut p = [c; 3];
                    for q in &mut p[1..] {
                        *q += Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.5;
                    }
                    for q in &mut p {
                        q[k] = level;
                        v.push([q.x, q.y, q.z, 0.0]);
                    }
                    flats.push((k, (p[0] + p[1] + p[2]) / 3.0));
                }
                2 if !v.is_empty() => {
                    let t = rng.gen_range(0..v.len() / 3);
                    let copy = v[3 * t..3 * t + 3].to_vec();
                    v.extend(copy);
                }
                _ => {
                    for _ in 0..3 {
                        let q = c + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.5;
                        v.push([q.x, q.y, q.z, 0.0]);
                    }
                }
            }
        }
        let tris = Triangles { v };
        let mut rays = random_rays(&mut rng, &tris.bounds(), 200);
        for &(k, at) in &flats {
            for dir in [1.0f32, -1.0] {
                let mut d = Vec3::ZERO;
                d[k] = dir;
                rays.push(Ray::new(at - d * 10.0, d));
            }
        }
        for p in &params_to_test() {
            let kd = build_checked(&tris, p);
            check(&tris, &kd, &rays);
            check(&tris, &kd, &split_plane_rays(&mut rng, &kd, 50));
        }
        flat_hits += flats.len();
    }
    assert!(flat_hits > 1000, "only {flat_hits} flat triangles");
}

/// Every triangle part strictly inside a leaf cell (by an f64 clip of the cell shrunk
/// by a hair) must be referenced by that leaf: checks the event bookkeeping.
fn check_coverage(tris: &Triangles, kd: &KdTree) {
    let t = kd.tree();
    let scale = tris.bounds().extent().max_element() as f64;
    for node in t.nodes.iter().filter(|n| n.kind() == NodeKind::Leaf) {
        let refs = &t.prims[node.first as usize..(node.first + node.count()) as usize];
        let lo = node.bmin().as_dvec3() + DVec3::splat(1e-6 * scale);
        let hi = node.bmax().as_dvec3() - DVec3::splat(1e-6 * scale);
        if lo.cmpgt(hi).any() {
            continue;
        }
        for i in 0..tris.len() {
            let tb = tris.bounds_of(i);
            if tb.min.as_dvec3().cmpgt(hi).any() || tb.max.as_dvec3().cmplt(lo).any() {
                continue;
            }
            let [a, b, c] = tris.verts(i);
            if clip_triangle_bounds([a.as_dvec3(), b.as_dvec3(), c.as_dvec3()], lo, hi).is_some() {
                assert!(
                    refs.contains(&(i as u32)),
                    "triangle {i} inside leaf {node:?} not referenced"
                );
            }
        }
    }
}

#[test]
fn grid_lines_and_split_planes_match_brute_force() {
    for p in &params_to_test() {
        // Axis-aligned grids: two floors with opposite diagonals and walls on integer
        // planes, so split planes coincide with triangle edges and faces.
        let tris = grid_mesh();
        let kd = build_checked(&tris, p);
        let mut rays = Vec::new();
        for i in -1..=13 {
            for j in -1..=13 {
                for (di, dj) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)] {
                    let (x, y) = (i as f32 + di, j as f32 + dj);
                    for z in [5.0f32, 1.5, 3.0, 0.0] {
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(0.0, 0.0, -1.0)));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(-0.0, 0.0, -1.0)));
                        rays.push(Ray::new(
                            Vec3::new(x, y, z - 6.0),
                            Vec3::new(0.0, -0.0, 1.0),
                        ));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(1.0, 1.0, -1.0)));
                        rays.push(Ray::new(Vec3::new(x, y, z), Vec3::new(-1.0, 0.0, -2.0)));
                        rays.push(Ray::new(Vec3::new(x, z, y), Vec3::new(0.0, 1.0, 0.0)));
                        rays.push(Ray::new(Vec3::new(x, z, y), Vec3::new(0.0, -1.0, -0.0)));
                        rays.push(Ray::new(Vec3::new(z, x, y), Vec3::new(1.0, 0.0, 0.0)));
                        rays.push(Ray::new(Vec3::new(z, x, y), Vec3::new(1.0, 0.5, 0.25)));
                    }
                }
            }
        }
        let hits = check(&tris, &kd, &rays);
        assert!(hits > rays.len() / 4, "only {hits} of {} hit", rays.len());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        check(&tris, &kd, &random_rays(&mut rng, &tris.bounds(), 3000));
        check_coverage(&tris, &kd);
        check(&tris, &kd, &split_plane_rays(&mut rng, &kd, 3000));
    }
}

#[test]
fn degenerate_inputs() {
    for p in &params_to_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);

        // Empty scene.
        let empty = Triangles::default();
        let kd = build_checked(&empty, p);
        assert!(kd.tree().nodes.len() <= 1);
        assert_eq!(
            kd.intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::X)),
            Hit::NONE
        );

        // Single triangle.
        let one = crate::test_util::one_triangle();
        let kd = build_checked(&one, p);
        let h = kd.intersect(&one, &Ray::new(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z));
        assert_eq!(h.prim, 0);
        check(&one, &kd, &random_rays(&mut rng, &one.bounds(), 500));

        // 1000 copies of one triangle: the lowest id wins.
        let mut v = Vec::new();
        for _ in 0..1000 {
            v.extend_from_slice(&[
                [0.0, 0.0, 0.0, 0.0],
                [1.0, 0.2, 0.1, 0.0],
                [0.3, 1.0, -0.2, 0.0],
            ]);
        }
        let copies = Triangles { v };
        let kd = build_checked(&copies, p);
        let h = kd.intersect(&copies, &Ray::new(Vec3::new(0.4, 0.4, 2.0), Vec3::NEG_Z));
        assert_eq!(h.prim, 0);
        check(&copies, &kd, &random_rays(&mut rng, &copies.bounds(), 500));

        // All triangles at one point (zero area), plus a few real ones.
        let mut v = vec![[1.0, 2.0, 3.0, 0.0]; 3 * 500];
        v.extend_from_slice(soup(&mut rng, 50, 4.0, 0.5).v.as_slice());
        let point = Triangles { v };
        let kd = build_checked(&point, p);
        check(&point, &kd, &random_rays(&mut rng, &point.bounds(), 1000));
        let only_point = Triangles {
            v: vec![[1.0, 2.0, 3.0, 0.0]; 3 * 500],
        };
        let kd = build_checked(&only_point, p);
        check(
            &only_point,
            &kd,
            &random_rays(&mut rng, &point.bounds(), 200),
        );

        // Far from the origin.
        let far = uv_sphere(Vec3::splat(1.0e6), 10.0, 24, 32, Quads::AbcNoPoles);
        let kd = build_checked(&far, p);
        let hits = check(&far, &kd, &random_rays(&mut rng, &far.bounds(), 2000));
        assert!(hits > 300);

        // A NaN triangle among good ones: never hit, never a panic.
        let mut s = soup(&mut rng, 200, 3.0, 0.5);
        s.v[30] = [f32::NAN, 0.0, 0.0, 0.0];
        let kd = build_checked(&s, p);
        check(&s, &kd, &random_rays(&mut rng, &s.bounds(), 500));

        // Depth limits and leaf sizes from the parameters are respected.
        let limited = KdTreeParams {
            max_depth: Some(3),
            leaf_size: 4,
            ..p.clone()
        };
        let kd = KdTree::build_with(&s, &limited);
        assert!(kd.max_depth() <= 3);
        assert!(kd
            .tree()
            .validate(s.len(), |i| s.bounds_of(i), PROMISES)
            .is_ok());
        check(&s, &kd, &random_rays(&mut rng, &s.bounds(), 300));
    }
}

#[test]
fn parallel_build_is_the_serial_one() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let sphere = uv_sphere(Vec3::new(0.1, 0.2, -0.3), 1.0, 150, 200, Quads::AbcNoPoles);
    let s = soup(&mut rng, 40_000, 2.0, 0.05);
    let serial = KdParallel {
        tasks_above: usize::MAX,
        chunks_above: usize::MAX,
        chunk_len: 1,
    };
    // tasks only; tasks and chunks of 64 events (chunk bounds inside the sphere's long
    // runs of equal coordinates); tasks from 20 references down (below the small nodes'
    // 64) and chunks of one event from 100
    let settings = [(2_000, usize::MAX, 1), (2_000, 4_000, 64), (20, 100, 1)].map(
        |(tasks_above, chunks_above, chunk_len)| KdParallel {
            tasks_above,
            chunks_above,
            chunk_len,
        },
    );
    // 2,000 coincident copies among the soup (one position group of 2,000 events per
    // axis), and a fan of 5,000 thin triangles sharing one vertex
    let copies = with_copies(soup(&mut rng, 3_000, 2.0, 0.05));
    let mut fan = Triangles::default();
    for i in 0..5_000 {
        let a = i as f32 * (std::f32::consts::TAU / 5_000.0);
        let b = a + 0.9 * (std::f32::consts::TAU / 5_000.0);
        fan.v.extend_from_slice(&[
            [0.0, 0.0, 0.0, 0.0],
            [a.cos(), a.sin(), 0.01 * a, 0.0],
            [b.cos(), b.sin(), 0.01 * b, 0.0],
        ]);
    }
    for (tris, p) in [sphere, s, copies, fan]
        .iter()
        .flat_map(|t| params_to_test().map(|p| (t, p)))
    {
        let (a, da) = build_tree(tris, &p, &serial);
        assert!(a.nodes.len() > 200, "{} nodes", a.nodes.len());
        // on one thread (the binned levels' chunks and joins then run in another order)
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (c, dc) = one.install(|| build_tree(tris, &p, &KdParallel::default()));
        assert_eq!((da, &a.prims), (dc, &c.prims), "one thread");
        assert!(bytemuck::cast_slice::<_, u8>(&a.nodes) == bytemuck::cast_slice::<_, u8>(&c.nodes));
        for par in &settings {
            let (b, db) = build_tree(tris, &p, par);
            assert_eq!(da, db, "{par:?}");
            assert_eq!(a.prims, b.prims, "{par:?}");
            assert!(
                bytemuck::cast_slice::<_, u8>(&a.nodes) == bytemuck::cast_slice::<_, u8>(&b.nodes),
                "{par:?}"
            );
        }
    }
}

#[test]
fn events_keep_float_order() {
    let xs = [-1.0e30f32, -2.5, -1.0e-40, -0.0, 0.0, 1.0e-40, 1.0, 3.5e20];
    for w in xs.windows(2) {
        assert!(ord_bits(w[0]) <= ord_bits(w[1]));
        assert_eq!(from_ord(ord_bits(w[1])), w[1]);
    }
    assert_eq!(ord_bits(-0.0), ord_bits(0.0));
    let e = event(-2.5, PLANAR, 12345);
    assert_eq!((ev_pos(e), ev_kind(e), ev_tri(e)), (-2.5, PLANAR, 12345));
}

/// The root's lists, written by chunks in parallel, are the serial lists sorted: many
/// chunks, flat boxes (one planar event) and repeated coordinates included.
#[test]
fn root_events_are_every_box_event_sorted() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for n in [0usize, 1, 5, 100_000] {
        let boxes: Vec<Aabb> = (0..n)
            .map(|_| {
                let q = |rng: &mut ChaCha8Rng| rng.gen_range(-8i32..8) as f32 * 0.125;
                let a = Vec3::new(q(&mut rng), q(&mut rng), q(&mut rng));
                let b = if rng.gen_bool(0.25) {
                    a
                } else {
                    Vec3::new(q(&mut rng), q(&mut rng), q(&mut rng))
                };
                Aabb::new(a.min(b), a.max(b))
            })
            .collect();
        assert_root_events_sorted(&boxes, &format!("{n} boxes"));
    }
}

/// Each axis' root list is every event of `boxes` sorted by its whole key.
fn assert_root_events_sorted(boxes: &[Aabb], what: &str) {
    for k in 0..3 {
        let mut want: Vec<u64> = boxes
            .iter()
            .enumerate()
            .flat_map(|(i, b)| axis_events(b, k, i as u32))
            .collect();
        want.sort_unstable();
        assert!(root_events(boxes, k) == want, "{what}, axis {k}");
    }
}

#[test]
fn mesh_100k_build_and_rays() {
    let sphere = uv_sphere(Vec3::ZERO, 1.0, 224, 224, Quads::AbcNoPoles);
    let kd = build_checked(&sphere, &KdTreeParams::default());
    let s = kd.stats();
    println!(
        "kdtree on {} triangles: {:.1} ms, {} nodes, {} leaves, depth {} (limit {}), {:.2} refs/tri, {:.2} prims/leaf, SAH {:.1}",
        sphere.len(),
        s.build_ms,
        s.nodes,
        s.leaves,
        kd.max_depth(),
        KdTreeParams::default().depth_limit(sphere.len()),
        s.references as f64 / sphere.len() as f64,
        s.mean_prims_per_leaf,
        s.sah_cost
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let hits = check(&sphere, &kd, &random_rays(&mut rng, &sphere.bounds(), 400));
    assert!(hits > 100);
}

/// Builds at 10^6 triangles (a UV sphere and a soup) stay within the bounds
/// `build_checked` asserts and agree with brute force on random rays (about 14 s in
/// release on 2 cores); `--nocapture` prints the build statistics.
#[test]
fn mesh_1m_build_and_rays() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for tris in [
        uv_sphere(Vec3::ZERO, 1.0, 708, 708, Quads::AbcNoPoles),
        soup(&mut rng, 1_000_000, 100.0, 0.8),
    ] {
        let kd = build_checked(&tris, &KdTreeParams::default());
        let s = kd.stats();
        println!(
            "kdtree on {} triangles: {:.0} ms, {} nodes, {} leaves, depth {}, {:.2} refs/tri",
            tris.len(),
            s.build_ms,
            s.nodes,
            s.leaves,
            kd.max_depth(),
            s.references as f64 / tris.len() as f64
        );
        check(&tris, &kd, &random_rays(&mut rng, &tris.bounds(), 200));
    }
}

fn grid_mesh() -> Triangles {
    let mut v = Vec::new();
    grid(&mut v, 2, 0.0, 12, false);
    grid(&mut v, 2, 3.0, 12, true);
    grid(&mut v, 0, 4.0, 12, false);
    grid(&mut v, 1, 7.0, 12, true);
    Triangles { v }
}

/// Rays that once disagreed with brute force (see `BOX_MIN_ULPS`, `T_MAX_SLACK`).
#[test]
fn regressions() {
    for p in &params_to_test() {
        // In the plane one ulp below a ring of the sphere, with a zero y component: the
        // triangle test accepts a triangle whose box starts one ulp above the ray.
        let s = uv_sphere(Vec3::new(0.1, 0.2, -0.3), 1.0, 40, 60, Quads::AbcNoPoles);
        let kd = build_checked(&s, p);
        let r = Ray::new(
            Vec3::new(0.7827371, -0.10901704, 0.15281379),
            Vec3::new(0.88166714, 0.0, -0.28438425),
        );
        assert_eq!(check(&s, &kd, &[r]), 1);
        // Through a vertex 10^6 from the origin: the triangle's `t` lies 5.4e-7 before
        // the slab distance of the cell face through that vertex.
        let s = uv_sphere(Vec3::splat(1.0e6), 10.0, 30, 40, Quads::AbcNoPoles);
        let kd = build_checked(&s, p);
        let r = Ray::new(
            Vec3::new(1000005.75, 1000009.94, 999999.0),
            Vec3::new(-0.86553526, 0.0, 0.0),
        );
        assert_eq!(check(&s, &kd, &[r]), 1);
        // The slab test of the triangle's own box, with t_max = its Möller–Trumbore t,
        // rejects it: 2*gamma(3) does not cover that t's error, `T_MAX_SLACK` does.
        let h = intersect_all(&s, &r);
        let tb = s.bounds_of(h.prim as usize);
        assert_eq!(crate::intersect::ray_aabb(&r, &tb, h.t), None);
        assert!(crate::intersect::ray_aabb(&r, &tb, h.t * T_MAX_SLACK).is_some());
    }
}

/// Millions of rays against brute force, on the three builds (about 420 s in release on
/// the 2-core machine, more in the test profile, so CI skips it):
/// `cargo test --release -p accel kdtree::tests::soak -- --ignored --nocapture`
#[test]
#[ignore]
fn soak() {
    for p in &params_to_test() {
        for seed in 0..12u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let meshes = vec![
                uv_sphere(
                    Vec3::new(0.1, 0.2, -0.3),
                    1.0 + seed as f32,
                    40,
                    60,
                    Quads::AbcNoPoles,
                ),
                uv_sphere(Vec3::splat(1.0e6), 10.0, 30, 40, Quads::AbcNoPoles),
                grid_mesh(),
                soup(&mut rng, 3000, 10.0, 0.6),
                soup(&mut rng, 2000, 1.0e5, 40.0),
            ];
            for tris in meshes {
                let kd = build_checked(&tris, p);
                let mut rays = random_rays(&mut rng, &tris.bounds(), 30000);
                rays.extend(split_plane_rays(&mut rng, &kd, 30000));
                check(&tris, &kd, &rays);
                println!(
                    "seed {seed}: {} triangles, {} rays agree",
                    tris.len(),
                    rays.len()
                );
            }
        }
    }
}

/// The build's stages are reported in order and add up to no more than the build.
#[test]
fn stages_are_timed() {
    let tris = uv_sphere(Vec3::ZERO, 1.0, 60, 80, Quads::Abd);
    let kd = KdTree::build(&tris);
    let s = kd.stats();
    let names: Vec<_> = s.stages.iter().map(|x| x.0).collect();
    assert_eq!(names, ["root events", "splits", "assemble"]);
    let sum: f64 = s.stages.iter().map(|x| x.1).sum();
    assert!(sum <= s.build_ms * 1.001 + 1e-3, "{sum} > {}", s.build_ms);
    // with binned levels the root has reference lists, not events
    let p = KdTreeParams {
        binned_above: 1000,
        ..Default::default()
    };
    let kd = KdTree::build_with(&tris, &p);
    let names: Vec<_> = kd.stats().stages.iter().map(|x| x.0).collect();
    assert_eq!(names, ["root refs", "splits", "assemble"]);
}

/// The bucket sort gives the whole keys' order: positions spread over the range,
/// clustered on a few values (many keys a bucket), all equal (a range of zero width),
/// outside the range it is given, one ulp apart, and lists of every size it takes
/// (below its insertion-sort buckets' use, its buckets, above them: the radix path).
#[test]
fn bucket_sort_gives_the_whole_keys_order() {
    use super::events::{bucket_sort, END, START};
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let spread = |rng: &mut ChaCha8Rng| rng.gen_range(-3.0f32..5.0);
    let few = |rng: &mut ChaCha8Rng| [-3.0f32, 0.0, 0.5, 5.0][rng.gen_range(0..4)];
    let ulps = |rng: &mut ChaCha8Rng| {
        let mut x = 1.0f32;
        for _ in 0..rng.gen_range(0..3000) {
            x = x.next_up();
        }
        x
    };
    type Gen = fn(&mut ChaCha8Rng) -> f32;
    let cases: [(&str, usize, Gen, (f32, f32)); 8] = [
        ("spread", 900, spread, (-3.0, 5.0)),
        ("spread", 20_000, spread, (-3.0, 5.0)),
        ("spread", 300_000, spread, (-3.0, 5.0)),
        ("clustered", 20_000, few, (-3.0, 5.0)),
        ("equal", 5_000, |_| 2.0, (2.0, 2.0)),
        ("outside", 20_000, spread, (-1.0, 0.5)),
        ("ulps", 20_000, ulps, (1.0, 1.0001)),
        (
            "huge",
            20_000,
            |r| (r.gen_range(-3e38f64..3e38)) as f32,
            (-3e38, 3e38),
        ),
    ];
    for (what, n, pos, (lo, hi)) in cases {
        // distinct keys, in triangle order (the radix path's precondition)
        let list: Vec<u64> = (0..n as u32)
            .map(|t| event(pos(&mut rng), [END, PLANAR, START][t as usize % 3], t))
            .collect();
        let mut want = list.clone();
        want.sort_unstable();
        let mut got = list;
        bucket_sort(&mut got, lo, hi);
        assert!(got == want, "{what}, {n} keys");
    }
}

/// The radix sort is stable on the bits it sorts by, with every digit width it takes
/// (keys that share digits, whole passes skipped), in one chunk or many, and the root's
/// event lists are the events sorted by their whole key.
#[test]
fn radix_sort_is_stable_and_root_events_sorted() {
    use super::events::{radix_sort_from_bit, TRI_BITS};
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    // (a middle digit shared by every key; only the lowest sorted digit varying, so the
    // upper passes are skipped and most keys tie; the small-list path)
    for (n, lo, spread) in [
        (100_000usize, TRI_BITS, u64::MAX),
        (70_000, 20, 0xffff_0000_0000_0000),
        (70_000, TRI_BITS, 0),
        (1_000, TRI_BITS, 0xff << 40),
        // one chunk
        (30_000, TRI_BITS, u64::MAX),
        (5_000, TRI_BITS, 0xfff << 40),
    ] {
        let list: Vec<u64> = (0..n)
            .map(|_| rng.gen::<u64>() & (spread | 0x3_ffff_ffff))
            .collect();
        let mut want = list.clone();
        want.sort_by_key(|&e| e >> lo);
        let mut got = list;
        radix_sort_from_bit(&mut got, lo);
        assert!(got == want, "n {n}, lo {lo}");
    }
    let sphere = uv_sphere(Vec3::ZERO, 1.0, 150, 200, Quads::Abd);
    let copies = with_copies(soup(&mut rng, 40_000, 2.0, 0.05));
    for (tris, what) in [(sphere, "sphere"), (copies, "copies")] {
        // over 2^16 events an axis: the radix path
        assert!(2 * tris.len() > 1 << 16);
        assert_root_events_sorted(&tris.boxes(), what);
    }
}

/// The root cell is the union of the finite boxes, and each box with a non-finite bound
/// becomes the point at the root's minimum (the others unchanged); with none finite, the
/// root is the origin's point.
#[test]
fn sanitize_puts_bad_boxes_at_the_root_minimum() {
    let b = |lo: [f32; 3], hi: [f32; 3]| Aabb::new(Vec3::from(lo), Vec3::from(hi));
    let good = [
        b([0.0, 1.0, 2.0], [1.0, 2.0, 3.0]),
        b([-1.0, 0.5, 2.5], [0.5, 4.0, 2.5]),
    ];
    let bad = [
        b([f32::NAN, 0.0, 0.0], [1.0, 1.0, 1.0]),
        b([0.0, 0.0, 0.0], [f32::INFINITY, 1.0, 1.0]),
        b([0.0, f32::NEG_INFINITY, 0.0], [1.0, 1.0, 1.0]),
    ];
    let mut boxes: Vec<Aabb> = (0..4000)
        .map(|i| {
            if i % 997 == 5 {
                bad[i % 3]
            } else {
                good[i % 2]
            }
        })
        .collect();
    let before = boxes.clone();
    let root = sanitize(&mut boxes, |x| *x, |x, p| *x = p);
    assert_eq!(root, good[0].union(&good[1]));
    for (i, (a, was)) in boxes.iter().zip(&before).enumerate() {
        if i % 997 == 5 {
            assert_eq!(*a, Aabb::new(root.min, root.min), "box {i}");
        } else {
            assert_eq!(a, was, "box {i}");
        }
    }
    let mut none_finite = vec![bad[0]; 3];
    let root = sanitize(&mut none_finite, |x| *x, |x, p| *x = p);
    assert_eq!(root, Aabb::new(Vec3::ZERO, Vec3::ZERO));
    assert!(none_finite.iter().all(|x| *x == root));
}
