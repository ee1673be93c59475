//! The GPU LBVH builder (`render::gpu::build`) against its CPU twin (`accel::lbvh`):
//! Morton codes, sort result, bounds and every output node, bit for bit (signed zeros
//! equal); the structural invariants of the flat layout; and `gpu-cast:bvh-gpubuild`
//! against Embree and `cpu-cast:brute`.

use accel::lbvh;
use accel::Triangles;
use render::gpu::build::{kernel_sources, upload_triangles, GpuLbvh, Order};
use render::{compare, load_scene, Method};
use tests::*;

fn gpu_build(tris: &Triangles, order: Order) -> (GpuLbvh, accel::FlatTree) {
    let buf = upload_triangles(tris).expect("a GPU adapter (lavapipe in CI)");
    let b = GpuLbvh::new_with(&buf, tris.len() as u32, order).unwrap();
    b.build().unwrap();
    let tree = b.download().unwrap();
    (b, tree)
}

fn zero_canon(x: f32) -> u32 {
    if x == 0.0 {
        0
    } else {
        x.to_bits()
    }
}

/// Checks the GPU build of `tris` against the twin and the layout's invariants, in
/// both output orders.
fn check(name: &str, tris: &Triangles) {
    for order in Order::ALL {
        check_order(&format!("{name} ({})", order.name()), tris, order);
    }
}

fn check_order(name: &str, tris: &Triangles, order: Order) {
    let n = tris.len();
    let twin = lbvh::build_with(tris, order);
    let (b, tree) = gpu_build(tris, order);
    let (codes, bounds) = b.download_codes().unwrap();
    if n > 0 {
        for k in 0..6 {
            assert_eq!(
                zero_canon(bounds[k]),
                zero_canon(twin.c2_bounds[k]),
                "{name}: c2 bounds word {k}: gpu {bounds:?} twin {:?}",
                twin.c2_bounds
            );
        }
    }
    assert_eq!(codes, twin.codes, "{name}: sorted Morton codes");
    assert_eq!(tree.prims, twin.ids, "{name}: sorted ids (prims)");
    assert_eq!(
        tree.nodes.len(),
        (2 * n).saturating_sub(1),
        "{name}: 2n - 1 nodes"
    );
    assert_eq!(tree.nodes.len(), twin.tree.nodes.len(), "{name}");
    for (i, (g, c)) in tree.nodes.iter().zip(&twin.tree.nodes).enumerate() {
        assert!(
            lbvh::same_bits(g, c),
            "{name}: node {i}: gpu {g:?} twin {c:?}"
        );
    }
    assert_eq!(b.depth().unwrap(), twin.depth, "{name}: depth");
    assert!(twin.depth <= lbvh::MAX_DEPTH);
    // every triangle in exactly one leaf, children inside parents, leaves bound their
    // triangles, children after parents (FlatTree::validate), leaves of one triangle
    tree.validate(n, |i| tris.bounds_of(i), accel::bvh::PROMISES)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut seen = vec![0u32; n];
    for nd in &tree.nodes {
        match nd.kind() {
            accel::NodeKind::Leaf => {
                assert_eq!(nd.count(), 1, "{name}");
                seen[tree.prims[nd.first as usize] as usize] += 1;
                let tb = tris.bounds_of(tree.prims[nd.first as usize] as usize);
                assert_eq!(
                    nd.bounds().min,
                    tb.min,
                    "{name}: leaf box is its triangle's box"
                );
                assert_eq!(nd.bounds().max, tb.max, "{name}");
            }
            accel::NodeKind::Internal => {
                assert_eq!(nd.count(), 2, "{name}");
                let (a, c) = (
                    &tree.nodes[nd.first as usize],
                    &tree.nodes[nd.first as usize + 1],
                );
                // the parent box is exactly the union of its children
                assert_eq!(
                    nd.bounds().min,
                    a.bounds().min.min(c.bounds().min),
                    "{name}"
                );
                assert_eq!(
                    nd.bounds().max,
                    a.bounds().max.max(c.bounds().max),
                    "{name}"
                );
            }
            accel::NodeKind::Triangle => panic!("{name}: TRIANGLE node"),
        }
    }
    assert!(
        seen.iter().all(|&s| s == 1),
        "{name}: a triangle not in exactly one leaf"
    );
    eprintln!(
        "{name}: {n} triangles, {} nodes, depth {}: GPU = twin",
        tree.nodes.len(),
        twin.depth
    );
}

fn random_tris(n: usize, seed: u64, spread: f32) -> Triangles {
    let mut s = seed;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32 - 0.5
    };
    let mut v = Vec::new();
    for _ in 0..n {
        let c = [r() * spread, r() * spread, r() * spread];
        for _ in 0..3 {
            v.push([c[0] + r(), c[1] + r(), c[2] + r(), 0.0]);
        }
    }
    Triangles { v }
}

#[test]
fn build_kernels_validate_with_naga() {
    for (name, src) in kernel_sources() {
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("gpu_build_{name}: {}", e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("gpu_build_{name}: {e:?}"));
    }
}

#[test]
fn gpu_lbvh_equals_twin_on_builtin_scenes() {
    for s in ["cornell", "sphere:2000", "knot:3000"] {
        let scene = load_scene(s, None).unwrap();
        check(s, &scene.triangles());
    }
}

#[test]
fn gpu_lbvh_equals_twin_on_edge_cases() {
    check("empty", &Triangles { v: Vec::new() });
    for n in [1usize, 2, 3, 5, 17] {
        check(&format!("random:{n}"), &random_tris(n, n as u64, 10.0));
    }
    // several radix tiles (2048 items each), and prefix-sort tiles
    check("random:20000", &random_tris(20_000, 7, 100.0));
    // all codes equal: the index tie-break alone shapes the tree
    let mut v = Vec::new();
    for _ in 0..3000 {
        v.extend([
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ]);
    }
    check("coincident:3000", &Triangles { v });
    // a flat scene (zero extent on y) at a large offset, negative coordinates
    let mut t = random_tris(1000, 3, 50.0);
    for p in &mut t.v {
        p[0] -= 1e6;
        p[1] = -3.0;
    }
    check("flat-offset:1000", &t);
}

#[test]
fn gpu_cast_over_gpu_build_equals_embree_and_brute() {
    for scene in builtin_scenes() {
        let mut embree = Method::Embree.prepare(&scene).unwrap();
        let mut brute = Method::CpuCast(
            accel::StructureKind::Brute,
            accel::intersect::Isect::MollerTrumbore,
        )
        .prepare(&scene)
        .unwrap();
        let mut gpu = Method::GpuCastBvhGpuBuild.prepare(&scene).unwrap();
        let info = gpu.build_info();
        assert!(info.build_ms >= 0.0);
        assert_eq!(
            info.stats.as_ref().map(|s| s.nodes),
            Some(2 * scene.triangles().len() - 1)
        );
        for (view, cam) in cameras(&scene, W, H) {
            let g = gpu.render(&cam).unwrap();
            let e = embree.render(&cam).unwrap();
            let c = brute.render(&cam).unwrap();
            let vs_e = compare(&g, &e);
            let vs_c = compare(&g, &c);
            let what = format!("gpu-cast:bvh-gpubuild {} {}", scene.name, view.name());
            eprintln!(
                "{what}: vs embree {} ties {} errors; vs cpu-cast:brute {} errors",
                vs_e.ties(),
                vs_e.errors,
                vs_c.errors
            );
            assert!(c.coverage() > 0.05, "{what}: too little to test");
            assert_eq!(g.non_finite(), 0, "{what}");
            assert_eq!(vs_e.errors, 0, "{what} vs embree: {vs_e:?}");
            assert_eq!(vs_c.errors, 0, "{what} vs cpu-cast:brute: {vs_c:?}");
            assert!(
                vs_c.max_rel_t_err <= render::hitbuffer::TIE_REL_T as f64,
                "{what}: {vs_c:?}"
            );
        }
    }
}
