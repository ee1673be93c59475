//! Memory and depth bounds of the kd-tree and both octrees on adversarial inputs:
//! a fan of thin triangles sharing one vertex, coincident copies of one triangle,
//! long slivers, one huge triangle among many tiny ones. Each structure must stay
//! within its documented bound and still return brute force's bits on every ray.

use accel::brute::intersect_all;
use accel::kdtree::{KdTree, KdTreeParams};
use accel::octree::Octree;
use accel::octree_build::{OCTREE_DEPTH_LIMIT, REFERENCE_BUDGET_PER_TRIANGLE};
use accel::octree_seed::OctreeSeed;
use accel::{Aabb, Accel, Hit, Ray, Triangles};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn from_points(v: Vec<[f32; 3]>) -> Triangles {
    Triangles {
        v: v.into_iter().map(|p| [p[0], p[1], p[2], 0.0]).collect(),
    }
}

/// `n` thin triangles sharing the vertex at the origin, fanning out over a quarter
/// circle (the case that made 7.0 M kd-tree references from 5,000 triangles).
fn fan(n: usize) -> Triangles {
    let mut v = Vec::new();
    for i in 0..n {
        let a0 = std::f32::consts::FRAC_PI_2 * i as f32 / n as f32;
        let a1 = std::f32::consts::FRAC_PI_2 * (i + 1) as f32 / n as f32;
        v.push([0.0, 0.0, 0.0]);
        v.push([a0.cos(), a0.sin(), 0.1 * a0]);
        v.push([a1.cos(), a1.sin(), 0.1 * a1]);
    }
    from_points(v)
}

fn coincident(n: usize) -> Triangles {
    let mut v = Vec::new();
    for _ in 0..n {
        v.extend([[0.0, 0.0, 0.0], [1.0, 0.0, 0.2], [0.0, 1.0, 0.5]]);
    }
    from_points(v)
}

/// Long thin triangles across the whole box in random directions.
fn slivers(rng: &mut ChaCha8Rng, n: usize) -> Triangles {
    let mut v = Vec::new();
    for _ in 0..n {
        let a = Vec3::new(rng.gen(), rng.gen(), rng.gen());
        let b = Vec3::new(rng.gen(), rng.gen(), rng.gen());
        let c = a + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 1e-3;
        v.extend([a.to_array(), b.to_array(), c.to_array()]);
    }
    from_points(v)
}

/// One triangle across the whole scene among `n` tiny ones.
fn huge_among_tiny(rng: &mut ChaCha8Rng, n: usize) -> Triangles {
    let mut v = vec![[-10.0, -10.0, 0.5], [30.0, -10.0, 0.5], [-10.0, 30.0, 0.5]];
    for _ in 0..n {
        let c = Vec3::new(rng.gen(), rng.gen(), rng.gen());
        for _ in 0..3 {
            let d = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 2e-3;
            v.push((c + d).to_array());
        }
    }
    from_points(v)
}

fn cases() -> Vec<(&'static str, Triangles)> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    vec![
        ("fan 5000", fan(5000)),
        ("coincident 2000", coincident(2000)),
        ("slivers 3000", slivers(&mut rng, 3000)),
        ("huge among 5000 tiny", huge_among_tiny(&mut rng, 5000)),
    ]
}

/// Rays from outside the scene's box towards random points in it, and rays along
/// the axes through the fan's shared vertex.
fn rays(rng: &mut ChaCha8Rng, b: &Aabb, n: usize) -> Vec<Ray> {
    let c = (b.min + b.max) * 0.5;
    let r = (b.max - b.min).length().max(1e-3);
    let mut out: Vec<Ray> = (0..n)
        .map(|_| {
            let target = b.min + (b.max - b.min) * Vec3::new(rng.gen(), rng.gen(), rng.gen());
            let dir = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            )
            .normalize_or(Vec3::Z);
            let o = c - dir * 2.0 * r + (target - c);
            Ray::new(o, target - o)
        })
        .collect();
    for k in 0..3 {
        let mut d = Vec3::ZERO;
        d[k] = 1.0;
        out.push(Ray::new(Vec3::splat(1e-4) - d * 5.0, d));
    }
    out
}

fn same(a: &Hit, b: &Hit) -> bool {
    a.prim == b.prim
        && a.t.to_bits() == b.t.to_bits()
        && a.u.to_bits() == b.u.to_bits()
        && a.v.to_bits() == b.v.to_bits()
}

fn matches_brute(name: &str, what: &str, a: &dyn Accel, tris: &Triangles, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut hits = 0;
    for ray in rays(&mut rng, &tris.bounds(), 400) {
        let want = intersect_all(tris, &ray);
        let got = a.intersect(tris, &ray);
        assert!(
            same(&got, &want),
            "{what} on {name}: {ray:?}: {got:?} != {want:?}"
        );
        hits += want.is_hit() as usize;
    }
    assert!(hits > 20, "{name}: only {hits} hits, not a test");
}

#[test]
fn kdtree_bounds_on_adversarial_inputs() {
    // the default, and binned levels down to 256 references (the cases are smaller than
    // the default's threshold)
    let binned = KdTreeParams {
        binned_above: 256,
        ..Default::default()
    };
    let builds = [KdTreeParams::default(), binned];
    let all = cases().into_iter().enumerate();
    for ((i, (name, tris)), p) in all.flat_map(|c| builds.clone().map(|p| (c.clone(), p))) {
        let n = tris.len();
        let t0 = Instant::now();
        let kd = KdTree::build_with(&tris, &p);
        let secs = t0.elapsed().as_secs_f64();
        let s = kd.stats();
        let depth_bound = 8.0 + 1.3 * (n as f64).log2();
        let name = format!("{name} (binned above {})", p.binned_above);
        let name = name.as_str();
        let ref_bound = ((1.0 + p.dup_budget as f64) * n as f64) as usize;
        println!(
            "kdtree {name}: {n} tris, {} nodes, {} refs (bound {ref_bound}), depth {} (bound {depth_bound:.1}), {secs:.3} s",
            s.nodes, s.references, kd.max_depth()
        );
        assert!(s.references <= ref_bound, "{name}: {} refs", s.references);
        assert!(
            kd.max_depth() as f64 <= depth_bound,
            "{name}: depth {}",
            kd.max_depth()
        );
        // Nodes follow from the two: at most two per reference per level.
        assert!(s.nodes <= 2 * ref_bound * (kd.max_depth() as usize + 1));
        kd.tree()
            .validate(n, |i| tris.bounds_of(i), accel::kdtree::PROMISES)
            .unwrap();
        matches_brute(name, "kdtree", &kd, &tris, 40 + i as u64);
    }
}

/// Without the budget the fan is what it was: references far beyond `4 n` (so the
/// bound above is the budget's doing, not the input's).
#[test]
fn kdtree_fan_without_budget_duplicates() {
    let tris = fan(1000);
    let p = KdTreeParams {
        dup_budget: 1e6,
        ..Default::default()
    };
    let kd = KdTree::build_with(&tris, &p);
    let refs = kd.stats().references;
    println!(
        "kdtree fan 1000 without budget: {refs} refs, {} nodes",
        kd.stats().nodes
    );
    assert!(refs > 8 * tris.len(), "{refs} refs");
}

#[test]
fn octree_bounds_on_adversarial_inputs() {
    for (i, (name, tris)) in cases().into_iter().enumerate() {
        let n = tris.len();
        let ref_bound = n * REFERENCE_BUDGET_PER_TRIANGLE + (1 << 16);
        let o = Octree::build(&tris);
        let seed = OctreeSeed::build(&tris);
        for (what, a, depth) in [
            ("octree", &o as &dyn Accel, o.max_depth()),
            ("octree-seed", &seed as &dyn Accel, seed.max_depth()),
        ] {
            let s = a.stats();
            println!(
                "{what} {name}: {n} tris, {} nodes, {} refs (bound {ref_bound}), depth {depth}",
                s.nodes, s.references
            );
            assert!(
                s.references <= ref_bound,
                "{what} {name}: {} refs",
                s.references
            );
            assert!(depth <= OCTREE_DEPTH_LIMIT, "{what} {name}: depth {depth}");
            matches_brute(name, what, a, &tris, 60 + i as u64);
        }
    }
}
