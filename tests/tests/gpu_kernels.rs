//! The GPU kernel list (`render::gpu::kernels`): every kernel is valid WGSL (naga), its
//! binding kinds are the `@binding`s of its parsed module, its constants are declared
//! once, its entry points exist, the values written in are Rust's, and the list builds
//! what the renderers build.

use render::accel::intersect::Isect;
use render::accel::StructureKind;
use render::gpu::kernels::{self, Kernel, Value};
use std::collections::BTreeMap;

/// Sample values for a kernel's parameters: small valid sizes, 1 for the switches.
fn sample_params(k: &Kernel) -> Vec<(&'static str, Value)> {
    k.params
        .iter()
        .map(|&p| {
            let v = match p {
                "STACK_SIZE" => 7,
                "ITERS" => 16,
                "BIN_SIZE" => 128,
                "TILE_SIZE" => 8,
                "COARSE_WG" => 256,
                "COARSE_BATCH" => 64,
                "FINE_CHUNK" => 64,
                "FRUSTUM" => 2,
                _ => 1,
            };
            (p, Value::U32(v))
        })
        .collect()
}

fn parse(k: &Kernel, src: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{}: {}", k.name, e.emit_to_string(src)))
}

/// The binding kinds of a module, per group, in the letters of `Kernel::bindings`.
fn binding_kinds(module: &naga::Module) -> Vec<String> {
    let mut groups: BTreeMap<u32, BTreeMap<u32, char>> = BTreeMap::new();
    for (_, g) in module.global_variables.iter() {
        let Some(b) = &g.binding else { continue };
        let kind = match g.space {
            naga::AddressSpace::Uniform => 'u',
            naga::AddressSpace::Storage { access } => {
                if access.contains(naga::StorageAccess::STORE) {
                    'w'
                } else {
                    'r'
                }
            }
            naga::AddressSpace::Handle => match &module.types[g.ty].inner {
                naga::TypeInner::Image {
                    class: naga::ImageClass::Depth { .. },
                    ..
                } => 'd',
                naga::TypeInner::Image { .. } => 't',
                other => panic!("binding {b:?}: {other:?}"),
            },
            other => panic!("binding {b:?} in {other:?}"),
        };
        let prev = groups.entry(b.group).or_default().insert(b.binding, kind);
        assert!(prev.is_none(), "binding {b:?} declared twice");
    }
    let n = groups.keys().max().map_or(0, |g| g + 1);
    (0..n)
        .map(|g| {
            let group = groups.get(&g).cloned().unwrap_or_default();
            let len = group.keys().max().map_or(0, |b| b + 1);
            (0..len).map(|b| *group.get(&b).unwrap_or(&'?')).collect()
        })
        .collect()
}

#[test]
fn every_kernel_is_valid_wgsl_with_the_bindings_it_declares() {
    let all = kernels::all();
    assert!(all.len() >= 20, "{} kernels", all.len());
    for k in &all {
        let src = k.wgsl(&sample_params(k)).unwrap();
        let module = parse(k, &src);
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {e:?}", k.name));
        assert_eq!(binding_kinds(&module), k.bindings, "{}", k.name);
        for e in &k.entry_points {
            assert!(
                module.entry_points.iter().any(|p| p.name == *e),
                "{}: no entry point {e}",
                k.name
            );
        }
        assert_eq!(
            module.entry_points.len(),
            k.entry_points.len(),
            "{}",
            k.name
        );
        for o in &k.overrides {
            assert!(
                module
                    .overrides
                    .iter()
                    .any(|(_, v)| v.name.as_deref() == Some(*o)),
                "{}: no override {o}",
                k.name
            );
        }
        // The fixed constants have Rust's values in the parsed module.
        for &(name, v) in &k.fixed {
            let (_, c) = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("{}: no const {name}", k.name));
            match (&module.global_expressions[c.init], v) {
                (naga::Expression::Literal(naga::Literal::U32(x)), Value::U32(y)) => {
                    assert_eq!(*x, y, "{} {name}", k.name)
                }
                (naga::Expression::Literal(naga::Literal::F32(x)), Value::F32(y)) => {
                    assert_eq!(x.to_bits(), y.to_bits(), "{} {name}", k.name)
                }
                (e, v) => panic!("{} {name}: {e:?} for {v:?}", k.name),
            }
        }
        // Every parameter is needed, and no other name is taken.
        assert!(k.wgsl(&[]).is_err() || k.params.is_empty(), "{}", k.name);
        let mut extra = sample_params(k);
        extra.push(("NOT_A_PARAMETER", Value::U32(0)));
        assert!(k.wgsl(&extra).is_err(), "{}", k.name);
    }
}

/// common.wgsl's own values of the node layout equal accel's, so a kernel that does not
/// have them written in (the rasterizers, which read no nodes) decodes the same bits.
#[test]
fn common_wgsl_declares_the_node_layout_of_accel() {
    let src = kernels::COMMON.wgsl;
    for (name, v) in kernels::node_layout_consts() {
        let Value::U32(v) = v else { unreachable!() };
        assert!(
            src.contains(&format!("const {name}: u32 = {v}u;")),
            "common.wgsl: {name} is not {v}"
        );
    }
}

/// The cast kernels the renderer compiles are the list's.
#[test]
fn the_cast_kernels_are_built_from_the_list() {
    for k in kernels::STRUCTURES {
        let src = render::gpu::cast::kernel_wgsl(k, 9, Isect::Watertight).unwrap();
        let kernel = kernels::cast(k).unwrap();
        for part in &kernel.parts {
            assert!(
                src.contains(part.wgsl.lines().next().unwrap()),
                "{}",
                part.file
            );
        }
        assert!(src.contains("const WATERTIGHT: u32 = 1u;"));
        let rays = render::gpu::cast::rays::kernel_wgsl_rays(
            k,
            9,
            Isect::MollerTrumbore,
            render::accel::intersect::Query::Any,
        )
        .unwrap();
        assert!(rays.contains("const ANY_HIT: u32 = 1u;"));
        assert!(rays.contains("fn main_rays("));
    }
    assert!(kernels::cast(StructureKind::BvhObvhs).is_err());
}

/// The rasterizers still assemble their own sources: the list must build the same text.
#[test]
fn the_list_builds_what_the_rasterizers_build() {
    assert_eq!(kernels::hw_raster().source(), render::raster::hw::wgsl());
    let params = render::raster::tiled::TiledParams::default();
    for stage in ["setup", "scan", "bin"] {
        let mut ours = vec![
            ("BIN_SIZE", Value::U32(params.bin_size)),
            ("TILE_SIZE", Value::U32(params.tile_size)),
            ("FRUSTUM", Value::U32(2)),
        ];
        let k = kernels::tiled(stage).unwrap();
        ours.retain(|(n, _)| k.params.contains(n));
        let mut theirs = render::raster::tiled::stage_wgsl(&params, stage).unwrap();
        if stage == "setup" {
            theirs = render::gpu::shader::set_u32_const(&theirs, "FRUSTUM", 2).unwrap();
        }
        let ours = k.wgsl(&ours).unwrap();
        // the same text up to the newline shader_source puts after the last part
        assert_eq!(ours.trim_end(), theirs.trim_end(), "tiled {stage}");
    }
}
