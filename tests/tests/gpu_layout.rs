//! The WGSL structs read by the GPU kernels have the size and member offsets
//! of their Rust twins (read from the WGSL source with naga), and every kernel, with
//! its stack size written in, is valid WGSL.

use render::accel::intersect::Isect;
use render::accel::{Node, StructureKind};
use render::camera::RayGen;
use render::gpu::cast::{kernel_wgsl, CastParams, STRUCTURES};
use render::gpu::shader::COMMON;
use std::mem::{offset_of, size_of};

/// Size and (member, offset) list of the WGSL struct `name`.
fn wgsl_struct(module: &naga::Module, name: &str) -> (usize, Vec<(String, usize)>) {
    let ty = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("common.wgsl declares no struct {name}"))
        .1;
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            *span as usize,
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                .collect(),
        ),
        other => panic!("{name} is not a struct: {other:?}"),
    }
}

fn common() -> naga::Module {
    naga::front::wgsl::parse_str(COMMON)
        .unwrap_or_else(|e| panic!("common.wgsl: {}", e.emit_to_string(COMMON)))
}

fn expect(members: &[(&str, usize)]) -> Vec<(String, usize)> {
    members.iter().map(|(n, o)| (n.to_string(), *o)).collect()
}

#[test]
fn wgsl_node_matches_accel_node() {
    let (size, members) = wgsl_struct(&common(), "Node");
    assert_eq!(size, size_of::<Node>());
    assert_eq!(size, 32);
    // Rust's `meta` is `packed` in WGSL, where `meta` is a reserved word.
    assert_eq!(
        members,
        expect(&[
            ("min", offset_of!(Node, min)),
            ("first", offset_of!(Node, first)),
            ("max", offset_of!(Node, max)),
            ("packed", offset_of!(Node, meta))
        ])
    );
}

/// The second layout: `cwbvh`'s 80-byte wide node, declared in cast_cwbvh.wgsl with
/// the byte fields packed into words (e and imask in one u32, each [u8; 8] a vec2u).
#[test]
fn wgsl_wide_node_matches_accel_cwnode() {
    use render::accel::cwbvh::CwNode;
    let src = kernel_wgsl(StructureKind::Cwbvh, 4, Isect::MollerTrumbore).unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let (size, members) = wgsl_struct(&module, "CwNode");
    assert_eq!(size, size_of::<CwNode>());
    assert_eq!(size, 80);
    assert_eq!(offset_of!(CwNode, imask), offset_of!(CwNode, e) + 3);
    assert_eq!(
        members,
        expect(&[
            ("p", offset_of!(CwNode, p)),
            ("e_imask", offset_of!(CwNode, e)),
            ("child_base", offset_of!(CwNode, child_base)),
            ("prim_base", offset_of!(CwNode, prim_base)),
            ("child_meta", offset_of!(CwNode, child_meta)),
            ("qlo_x", offset_of!(CwNode, qlo_x)),
            ("qhi_x", offset_of!(CwNode, qhi_x)),
            ("qlo_y", offset_of!(CwNode, qlo_y)),
            ("qhi_y", offset_of!(CwNode, qhi_y)),
            ("qlo_z", offset_of!(CwNode, qlo_z)),
            ("qhi_z", offset_of!(CwNode, qhi_z)),
        ])
    );
    // the nodes binding reads this struct in the cwbvh kernel, the flat Node elsewhere
    assert!(src.contains("alias TreeNode = CwNode;"));
    let bvh = kernel_wgsl(StructureKind::Bvh, 4, Isect::MollerTrumbore).unwrap();
    assert!(bvh.contains("alias TreeNode = Node;"));
}

/// The debug-counter mode compiles in every kernel that offers it.
#[test]
fn counting_kernels_are_valid_wgsl() {
    for k in [StructureKind::Bvh, StructureKind::Cwbvh] {
        let src = render::gpu::cast::kernel_wgsl_with(
            k,
            8,
            Isect::Watertight,
            true,
            render::gpu::cast::PixelOrder::Morton,
        )
        .unwrap();
        assert!(src.contains("const COUNT_VISITS: u32 = 1u;"));
        assert!(src.contains("const PIXEL_ORDER: u32 = 1u;"));
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("gpu-cast:{} counting: {e:?}", k.name()));
    }
}

#[test]
fn wgsl_raygen_matches_camera_raygen() {
    let (size, members) = wgsl_struct(&common(), "RayGen");
    assert_eq!(size, size_of::<RayGen>());
    assert_eq!(
        members,
        expect(&[
            ("origin", offset_of!(RayGen, origin)),
            ("width", offset_of!(RayGen, width)),
            ("forward", offset_of!(RayGen, forward)),
            ("height", offset_of!(RayGen, height)),
            ("right_s", offset_of!(RayGen, right_s)),
            ("sx_scale", offset_of!(RayGen, sx_scale)),
            ("up_s", offset_of!(RayGen, up_s)),
            ("sy_scale", offset_of!(RayGen, sy_scale)),
        ])
    );
}

#[test]
fn wgsl_cast_params_match_the_uniform() {
    let (size, members) = wgsl_struct(&common(), "CastParams");
    assert_eq!(size, size_of::<CastParams>());
    assert_eq!(
        members,
        expect(&[
            ("rg", offset_of!(CastParams, rg)),
            ("slab_pad", offset_of!(CastParams, slab_pad)),
            ("inf", offset_of!(CastParams, inf)),
            ("n_tris", offset_of!(CastParams, n_tris)),
            ("n_nodes", offset_of!(CastParams, n_nodes)),
        ])
    );
}

#[test]
fn every_kernel_is_valid_wgsl_with_its_stack_size() {
    for &k in STRUCTURES.iter() {
        for (stack, isect) in [
            (1, Isect::MollerTrumbore),
            (7, Isect::Watertight),
            (65, Isect::MollerTrumbore),
        ] {
            let src = kernel_wgsl(k, stack, isect).unwrap();
            assert!(src.contains(&format!(
                "const WATERTIGHT: u32 = {}u;",
                (isect == Isect::Watertight) as u32
            )));
            if k != StructureKind::Brute {
                assert!(
                    src.contains(&format!("const STACK_SIZE: u32 = {stack}u;")),
                    "{}",
                    k.name()
                );
            }
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("gpu-cast:{}: {}", k.name(), e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("gpu-cast:{}: {e:?}", k.name()));
        }
    }
    assert!(kernel_wgsl(StructureKind::BvhObvhs, 8, Isect::MollerTrumbore).is_err());
}

/// The traversals' t_max slack reaches every kernel with the CPU's exact bits.
#[test]
fn t_max_slack_constant_has_the_cpu_bits() {
    for &k in STRUCTURES.iter() {
        let src = kernel_wgsl(k, 9, Isect::MollerTrumbore).unwrap();
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some("T_MAX_SLACK"))
            .expect("T_MAX_SLACK");
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::F32(v)) => {
                assert_eq!(v.to_bits(), render::accel::intersect::T_MAX_SLACK.to_bits())
            }
            ref e => panic!("T_MAX_SLACK is {e:?}"),
        }
    }
    assert_ne!(render::accel::intersect::T_MAX_SLACK, 1.0);
}
