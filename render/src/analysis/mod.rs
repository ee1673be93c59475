//! Scene analysis: what a scene and view need, measured in one pass over the
//! triangles, and the stage plan derived from it.
//!
//! [`SceneAnalysis::of`] costs O(n log n) for n triangles (a sort of the edges and one of
//! the vertex positions, for the topology; a sort of the projected sizes, for the
//! percentiles) plus the work of a coarse coverage grid (at most 128 x 128 cells, see
//! [`COVERAGE_GRID`]): each triangle tests the cell centres inside its screen bounding
//! box. [`StagePlan::from`] turns the analysis into per-stage decisions, each with its
//! reason; the renderers read it through `Method::prepare_with` and
//! `Renderer::set_plan` (see [`crate::plan`], which also says what each renderer leaves
//! out and why every decision keeps the result bit for bit).
//!
//! The decisions that change what a renderer computes are conservative where f32
//! rounding could matter: a triangle counts as inside (or outside) a frustum plane only
//! when each vertex is beyond it by more than [`CLIP_MARGIN`] times the magnitude of the
//! terms of its clip coordinates (so a GPU that rounds the transform differently, with
//! or without fused multiply-adds, classifies it the same way), and culling needs the
//! whole scene beyond the near plane as well as a closed, consistently wound mesh whose
//! every connected component has positive volume.
//!
//! The files: [`measures`] (the [`SceneAnalysis`] type and the constants it is measured
//! with), [`topology`] (the mesh's edge sharing, winding and volumes: once per scene),
//! [`view`] (the per-view pass, a pure per-triangle [`classify`] summed),
//! [`plan_rules`] (analysis to [`StagePlan`]) and [`cost_model`] (`auto`'s model).
//! Everything is re-exported here, so `render::analysis::StagePlan` and the like keep
//! their paths.

pub mod cost_model;
pub mod measures;
pub mod plan_rules;
pub mod topology;
pub mod view;

pub use cost_model::{CostModel, MethodCost, COST_MODEL_JSON};
pub use measures::{SceneAnalysis, SizeStats, BIN_SIZE, CLIP_MARGIN, COVERAGE_GRID, PLANES};
pub use plan_rules::{Choice, StagePlan, STRUCTURE_THRESHOLD};
pub use topology::MeshTopology;
pub use view::{classify, Footprint, RoundingClass, TriangleClass, ViewFrame};
