//! The one list of GPU kernels: for each, the WGSL files of `shaders/` it is
//! concatenated from (in order), the kinds of its bindings, the `const` declarations
//! written in from Rust at pipeline creation (fixed values the registry knows, and
//! parameters the caller gives), its pipeline-overridable constants and its entry
//! points. `tests/tests/gpu_kernels.rs` validates every kernel with naga and checks its
//! binding kinds against the `@binding`s of the parsed module.
//!
//! The ray casters and the clock calibration are built from here ([`cast`],
//! [`cast_rays`], [`calibrate`]). The rasterizers (`raster/`) still assemble their own
//! sources from the same files; the test checks that this list reproduces what
//! `raster::hw::wgsl` and `raster::tiled::stage_wgsl` build, so the two cannot drift.
//!
//! Binding kinds, one letter per binding number of a group: `u` uniform buffer, `r`
//! read-only storage buffer, `w` read-write storage buffer (the letters of
//! [`super::buffers::compute_layout`]), `t` sampled texture, `d` depth texture.

use super::shader::{set_f32_const, set_u32_const, shader_source};
use super::status;
use accel::StructureKind;
use anyhow::{bail, Result};

/// One piece of a kernel's source: a file of `shaders/`, or a line written by Rust.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Part {
    /// The file name in `shaders/` (or what the generated line is).
    pub file: &'static str,
    pub wgsl: &'static str,
}

macro_rules! part {
    ($file:literal) => {
        Part {
            file: $file,
            wgsl: include_str!(concat!("shaders/", $file)),
        }
    };
}

pub const COMMON: Part = part!("common.wgsl");
pub const CAST: Part = part!("cast.wgsl");
pub const CAST_RAYS: Part = part!("cast_rays.wgsl");
pub const CALIBRATE: Part = part!("calibrate.wgsl");
pub const HW_RASTER: Part = part!("hw_raster.wgsl");
pub const RASTER_SETUP: Part = part!("raster_setup.wgsl");
pub const RASTER_TRIANGLE: Part = part!("raster_triangle.wgsl");
pub const RASTER_KEY64: Part = part!("raster_key64.wgsl");
pub const RASTER_KEY32: Part = part!("raster_key32.wgsl");
pub const RASTER_RESOLVE: Part = part!("raster_resolve.wgsl");
pub const RASTER_RESOLVE_PASS: Part = part!("raster_resolve_pass.wgsl");
pub const TILED_COMMON: Part = part!("tiled_common.wgsl");
pub const TILED_SETUP: Part = part!("tiled_setup.wgsl");
pub const TILED_SCAN: Part = part!("tiled_scan.wgsl");
pub const TILED_BIN: Part = part!("tiled_bin.wgsl");
pub const TILED_COARSE: Part = part!("tiled_coarse.wgsl");
pub const TILED_FINE: Part = part!("tiled_fine.wgsl");

/// The traversal kernel of a structure, `None` where there is no GPU kernel.
pub fn cast_part(kind: StructureKind) -> Option<Part> {
    Some(match kind {
        StructureKind::Brute => part!("cast_brute.wgsl"),
        StructureKind::OctreeSeed => part!("cast_octree_seed.wgsl"),
        StructureKind::Octree => part!("cast_octree.wgsl"),
        StructureKind::KdTree => part!("cast_kdtree.wgsl"),
        StructureKind::Bvh => part!("cast_bvh.wgsl"),
        StructureKind::Cwbvh => part!("cast_cwbvh.wgsl"),
        StructureKind::BvhObvhs
        | StructureKind::Bvh4
        | StructureKind::Bvh8
        | StructureKind::Bvh8Packet => return None,
    })
}

/// The value of a `const` written into a kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    U32(u32),
    /// Written in Rust's shortest round-trip form: the WGSL constant has the same bits.
    F32(f32),
}

/// One GPU kernel (one WGSL module).
#[derive(Clone, Debug)]
pub struct Kernel {
    pub name: String,
    /// The pieces, concatenated in order ([`shader_source`]).
    pub parts: Vec<Part>,
    /// Binding kinds per bind group (index = group, letter = binding number).
    pub bindings: Vec<&'static str>,
    /// `const`s whose values the registry writes in (status slots, marker ids, the
    /// node layout's bit fields, the traversal slack): Rust's values, never copies.
    pub fixed: Vec<(&'static str, Value)>,
    /// `const`s the caller writes in per pipeline ([`Kernel::wgsl`]'s `params`).
    pub params: Vec<&'static str>,
    /// `override`s set through the pipeline's constants.
    pub overrides: Vec<&'static str>,
    pub entry_points: Vec<&'static str>,
}

impl Kernel {
    /// The parts concatenated, nothing written in (the constants keep the values the
    /// files declare).
    pub fn source(&self) -> String {
        let parts: Vec<&str> = self.parts.iter().map(|p| p.wgsl).collect();
        shader_source(&parts)
    }

    /// The full WGSL: the parts, the fixed constants and `params` (exactly the names of
    /// [`Kernel::params`]) written in.
    pub fn wgsl(&self, params: &[(&str, Value)]) -> Result<String> {
        for (name, _) in params {
            if !self.params.contains(name) {
                bail!(
                    "kernel {}: `{name}` is not one of its parameters {:?}",
                    self.name,
                    self.params
                );
            }
        }
        for name in &self.params {
            if !params.iter().any(|(n, _)| n == name) {
                bail!("kernel {}: no value for its parameter `{name}`", self.name);
            }
        }
        let mut src = self.source();
        for &(name, v) in self.fixed.iter().chain(params) {
            src = match v {
                Value::U32(x) => set_u32_const(&src, name, x)?,
                Value::F32(x) => set_f32_const(&src, name, x)?,
            };
        }
        Ok(src)
    }
}

/// `accel::layout`'s bit fields of the flat node's `packed` word and its kinds, as the
/// WGSL `const`s of `common.wgsl` that decode them.
pub fn node_layout_consts() -> Vec<(&'static str, Value)> {
    use accel::layout::{NodeKind, COUNT_SHIFT, KIND_BITS, TAG_BITS, TAG_SHIFT};
    vec![
        ("NODE_KIND_MASK", Value::U32((1 << KIND_BITS) - 1)),
        ("NODE_TAG_SHIFT", Value::U32(TAG_SHIFT)),
        ("NODE_TAG_MASK", Value::U32((1 << TAG_BITS) - 1)),
        ("NODE_COUNT_SHIFT", Value::U32(COUNT_SHIFT)),
        ("KIND_INTERNAL", Value::U32(NodeKind::Internal as u32)),
        ("KIND_LEAF", Value::U32(NodeKind::Leaf as u32)),
        ("KIND_TRIANGLE", Value::U32(NodeKind::Triangle as u32)),
    ]
}

/// The counter slots of the visit counts (`gpu::cast::CastOptions::count_visits`):
/// node loads and triangle tests, each a 64-bit total (low word at the slot, high word
/// after it), after the [`status::CAST_SLOTS`].
pub const VISIT_SLOTS: [(&str, u32); 2] = [("SLOT_VISIT_NODES", 2), ("SLOT_VISIT_TRIS", 4)];

/// `gpu-cast:<kind>`, one thread per pixel. Parameters: `WATERTIGHT`, `COUNT_VISITS`,
/// `PIXEL_ORDER`, and `STACK_SIZE` for every structure but brute force.
pub fn cast(kind: StructureKind) -> Result<Kernel> {
    let Some(k) = cast_part(kind) else {
        bail!("{} has no GPU kernel (no layout of ours)", kind.name())
    };
    let alias = match kind {
        StructureKind::Cwbvh => Part {
            file: "(generated) the node struct",
            wgsl: "alias TreeNode = CwNode;",
        },
        _ => Part {
            file: "(generated) the node struct",
            wgsl: "alias TreeNode = Node;",
        },
    };
    let mut fixed = vec![("T_MAX_SLACK", Value::F32(accel::intersect::T_MAX_SLACK))];
    fixed.extend(
        status::CAST_SLOTS
            .iter()
            .map(|s| (s.wgsl, Value::U32(s.index))),
    );
    fixed.extend(status::CAST_IDS.iter().map(|&(n, id)| (n, Value::U32(id))));
    fixed.extend(VISIT_SLOTS.iter().map(|&(n, s)| (n, Value::U32(s))));
    fixed.extend(node_layout_consts());
    let mut params = vec!["WATERTIGHT", "COUNT_VISITS", "PIXEL_ORDER"];
    if kind != StructureKind::Brute {
        params.push("STACK_SIZE");
    }
    Ok(Kernel {
        name: format!("gpu-cast:{}", kind.name()),
        parts: vec![COMMON, CAST, alias, k],
        bindings: vec!["urrrww"],
        fixed,
        params,
        overrides: vec!["WG_X", "WG_Y"],
        entry_points: vec!["main"],
    })
}

/// `gpu-cast:<kind>` over a ray buffer: [`cast`] with `cast_rays.wgsl` appended (one
/// more binding, the rays) and the parameter `ANY_HIT`.
pub fn cast_rays(kind: StructureKind) -> Result<Kernel> {
    let mut k = cast(kind)?;
    k.name.push_str(" rays");
    k.parts.push(CAST_RAYS);
    k.bindings = vec!["urrrwwr"];
    k.params.push("ANY_HIT");
    k.overrides.push("WG_RAYS");
    k.entry_points.push("main_rays");
    Ok(k)
}

/// The clock calibration's fixed-work kernel. Parameter: `ITERS`.
pub fn calibrate() -> Kernel {
    Kernel {
        name: "calibrate".into(),
        parts: vec![CALIBRATE],
        bindings: vec!["w"],
        fixed: Vec::new(),
        params: vec!["ITERS"],
        overrides: Vec::new(),
        entry_points: vec!["main"],
    }
}

/// `gpu-raster-triangle`, with 64-bit atomics (`key64`) or in two 32-bit passes.
/// Parameter: `FRUSTUM`.
pub fn raster_triangle(key64: bool) -> Kernel {
    let mut overrides = vec!["WG", "BANDS"];
    if !key64 {
        overrides.push("PASS");
    }
    Kernel {
        name: format!(
            "gpu-raster-triangle ({})",
            if key64 { "64-bit" } else { "32-bit" }
        ),
        parts: vec![
            COMMON,
            RASTER_SETUP,
            if key64 { RASTER_KEY64 } else { RASTER_KEY32 },
            RASTER_TRIANGLE,
        ],
        bindings: vec!["urww"],
        fixed: vec![(
            status::TRIANGLE_LOOP_CUT.wgsl,
            Value::U32(status::TRIANGLE_LOOP_CUT.index),
        )],
        params: vec!["FRUSTUM"],
        overrides,
        entry_points: vec!["main"],
    }
}

/// The resolve pass of `gpu-raster-triangle` (pixel keys to hits).
pub fn raster_resolve() -> Kernel {
    Kernel {
        name: "raster resolve".into(),
        parts: vec![COMMON, RASTER_SETUP, RASTER_RESOLVE, RASTER_RESOLVE_PASS],
        bindings: vec!["urrww"],
        fixed: Vec::new(),
        params: Vec::new(),
        overrides: Vec::new(),
        entry_points: vec!["resolve"],
    }
}

/// `hw-raster`: the render pipeline's stages and the resolve, one module.
pub fn hw_raster() -> Kernel {
    Kernel {
        name: "hw-raster".into(),
        parts: vec![COMMON, RASTER_RESOLVE, HW_RASTER],
        bindings: vec!["urtdww"],
        fixed: Vec::new(),
        params: Vec::new(),
        overrides: Vec::new(),
        entry_points: vec!["vs_main", "fs_main", "resolve_main"],
    }
}

/// The stages of `gpu-raster-tiled`, in pipeline order.
pub const TILED_STAGES: [&str; 5] = ["setup", "scan", "bin", "coarse", "fine"];

/// One stage of `gpu-raster-tiled`. Parameters: `BIN_SIZE` and `TILE_SIZE` (every
/// stage but the scan), `FRUSTUM` (setup), `COARSE_WG` and `COARSE_BATCH` (coarse),
/// `FINE_CHUNK` (fine).
pub fn tiled(stage: &str) -> Result<Kernel> {
    let cut = || {
        vec![(
            status::TILED_LOOP_CUT.wgsl,
            Value::U32(status::TILED_LOOP_CUT.index),
        )]
    };
    let raster = |body: Part| vec![COMMON, RASTER_SETUP, TILED_COMMON, body];
    let sizes = vec!["BIN_SIZE", "TILE_SIZE"];
    let (parts, bindings, fixed, params, entry_points): (_, _, _, Vec<&str>, _) = match stage {
        "setup" => (
            raster(TILED_SETUP),
            vec!["urwww"],
            cut(),
            [sizes, vec!["FRUSTUM"]].concat(),
            vec!["setup_count", "setup_write"],
        ),
        "scan" => (
            vec![TILED_SCAN],
            vec!["uwww"],
            Vec::new(),
            Vec::new(),
            vec!["scan_blocks", "scan_add"],
        ),
        "bin" => (
            raster(TILED_BIN),
            vec!["urwwww"],
            cut(),
            sizes,
            vec!["bin_count", "bin_starts", "bin_fill"],
        ),
        "coarse" => (
            raster(TILED_COARSE),
            vec!["urrrwwww", "w"],
            cut(),
            [sizes, vec!["COARSE_WG", "COARSE_BATCH"]].concat(),
            vec![
                "coarse_batches",
                "coarse_dispatch",
                "coarse_count",
                "coarse_fill",
            ],
        ),
        "fine" => (
            vec![
                COMMON,
                RASTER_SETUP,
                RASTER_RESOLVE,
                TILED_COMMON,
                TILED_FINE,
            ],
            vec!["urrrrwwr"],
            cut(),
            [sizes, vec!["FINE_CHUNK"]].concat(),
            vec!["fine"],
        ),
        _ => bail!("gpu-raster-tiled: no stage '{stage}'"),
    };
    Ok(Kernel {
        name: format!("gpu-raster-tiled {stage}"),
        parts,
        bindings,
        fixed,
        params,
        overrides: Vec::new(),
        entry_points,
    })
}

/// The structures with a GPU kernel, in report order (`bvh-obvhs` has no layout of
/// ours; `bvh4` and `bvh8` are CPU only).
pub const STRUCTURES: [StructureKind; 6] = [
    StructureKind::Brute,
    StructureKind::OctreeSeed,
    StructureKind::Octree,
    StructureKind::KdTree,
    StructureKind::Bvh,
    StructureKind::Cwbvh,
];

/// Every kernel of the list.
pub fn all() -> Vec<Kernel> {
    let mut v = Vec::new();
    for kind in STRUCTURES {
        v.push(cast(kind).expect("a structure of STRUCTURES has a kernel"));
        v.push(cast_rays(kind).expect("a structure of STRUCTURES has a kernel"));
    }
    v.push(calibrate());
    v.push(raster_triangle(true));
    v.push(raster_triangle(false));
    v.push(raster_resolve());
    v.push(hw_raster());
    for stage in TILED_STAGES {
        v.push(tiled(stage).expect("a stage of TILED_STAGES"));
    }
    v
}
