//! What one analysis of a scene and view measured ([`SceneAnalysis`]) and the constants
//! the measurement uses. The pass that computes it is [`super::view`]; the decisions
//! drawn from it are [`super::plan_rules`].

use serde::{Deserialize, Serialize};

/// The frustum planes in the order of [`SceneAnalysis::planes_crossed`].
pub const PLANES: [&str; 6] = ["near", "far", "left", "right", "bottom", "top"];

/// Side of the square bins of the tiled rasterizer, in pixels (the size the size
/// distribution compares against).
pub const BIN_SIZE: u32 = 128;

/// Largest side of the coarse coverage grid, in cells. The grid has the image's aspect
/// ratio; each cell is sampled at its centre.
pub const COVERAGE_GRID: u32 = 128;

/// Relative rounding bound of the frustum classification: a vertex is inside (outside)
/// plane `k` only when its signed distance exceeds (is below minus) `CLIP_MARGIN` times
/// the sum of the magnitudes of the products that make up that distance
/// (`|M| * |(p, 1)|`, the bound of any f32 evaluation order is about 5e-7 of it; this is
/// twenty times that).
pub const CLIP_MARGIN: f32 = 1e-5;

/// Distribution of the screen-space bounding-box areas (pixels, clamped to the image)
/// of the triangles wholly in front of the near plane and not wholly outside the
/// frustum.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SizeStats {
    /// How many triangles the distribution covers.
    pub count: usize,
    pub min: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
    /// Triangles whose bounding box is wider or taller than a `BIN_SIZE` bin, so they
    /// cannot fit one bin whatever its alignment.
    pub larger_than_bin: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneAnalysis {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub triangles: usize,
    /// Triangles with two vertices at the same position (after welding): no edges.
    pub degenerate: usize,
    /// Every undirected edge (vertices welded by exact position) is shared by exactly two
    /// triangles.
    pub closed: bool,
    /// Edges used by one triangle only.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Every edge shared by two triangles is used in opposite directions by them.
    pub consistent_winding: bool,
    /// Shared edges used twice in the same direction.
    pub inconsistent_edges: usize,
    /// Signed volume (f64, about the bounds' centre), positive when the right-handed
    /// normals `(b - a) x (c - a)` point outwards. Meaningful for closed meshes only.
    pub signed_volume: f64,
    /// closed && consistent_winding && every component's signed volume > 0 (a single
    /// inward-wound component, e.g. an inverted box beside a larger outward one, would
    /// show its back faces to an outside eye).
    pub outward: bool,
    /// Per plane of [`PLANES`]: triangles with vertices on both sides of it (in clip
    /// space of `camera.clip_transform()`), not counting triangles wholly outside some plane
    /// (those are rejected before any clipping).
    pub planes_crossed: [usize; 6],
    /// Triangles wholly outside at least one frustum plane.
    pub outside: usize,
    /// Triangles inside every plane (no clipping, no rejection needed).
    pub inside: usize,
    /// Triangles a renderer might have to clip: not beyond one frustum plane with every
    /// vertex by more than the rounding bound ([`CLIP_MARGIN`]), and not inside all six
    /// by more than it (they cross a plane, or a vertex lies within rounding of one).
    /// Zero exactly when the clipper can be left out on any device.
    #[serde(default)]
    pub clip_risk: usize,
    /// Triangles inside all six planes by more than the rounding bound: they need no
    /// frustum test at all.
    #[serde(default)]
    pub robust_inside: usize,
    /// Triangles with a vertex in front of the near plane, behind the eye or within
    /// rounding of the near plane. Zero means every point of the scene lies beyond the
    /// near plane: nothing is clipped there and the eye is outside every closed
    /// component (a closed surface around the eye would reach behind it).
    #[serde(default)]
    pub near_touching: usize,
    /// Connected components (triangles joined by shared edges, vertices welded).
    #[serde(default)]
    pub components: usize,
    /// Components whose signed volume is not positive (wound inward, or open).
    #[serde(default)]
    pub inward_components: usize,
    pub sizes: SizeStats,
    /// Fraction of the image covered by at least one triangle, estimated on the coarse
    /// grid from the triangles wholly in front of the near plane (those crossing it are
    /// left out, so it is a lower bound when `planes_crossed[0] > 0`).
    pub coverage: f64,
    /// `coverage * width * height`.
    pub covered_pixels: f64,
    /// Mean number of visible-side triangles over each covered grid cell centre: all
    /// triangles for open or two-sided meshes, front-facing ones for outward closed
    /// meshes (what a rasterizer without early-z would shade per pixel).
    pub depth_complexity: f64,
}

impl SceneAnalysis {
    /// The analysis as one JSON object.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("an analysis serialises")
    }

    /// Whether any triangle crosses any frustum plane.
    pub fn crosses_any_plane(&self) -> bool {
        self.planes_crossed.iter().any(|&c| c > 0)
    }

    /// Names of the planes crossed, e.g. `near,left`.
    pub fn crossed_plane_names(&self) -> String {
        let v: Vec<&str> = PLANES
            .iter()
            .zip(self.planes_crossed)
            .filter(|(_, c)| *c > 0)
            .map(|(n, _)| *n)
            .collect();
        if v.is_empty() {
            "none".into()
        } else {
            v.join(",")
        }
    }

    /// One line for logs and the report.
    pub fn summary(&self) -> String {
        format!(
            "{} {}x{}: {} tris, {}{}{}, crosses {} ({} outside, {} inside, {} to clip with rounding, {} at the near plane), bbox px min/med/p90/max {:.1}/{:.1}/{:.1}/{:.0}, {} > {}px bin, coverage {:.1}%, depth complexity {:.2}",
            self.scene,
            self.width,
            self.height,
            self.triangles,
            if self.closed { "closed" } else { "open" },
            if self.consistent_winding { ", consistent" } else { ", inconsistent" },
            if self.outward { ", outward" } else { "" },
            self.crossed_plane_names(),
            self.outside,
            self.inside,
            self.clip_risk,
            self.near_touching,
            self.sizes.min,
            self.sizes.median,
            self.sizes.p90,
            self.sizes.max,
            self.sizes.larger_than_bin,
            BIN_SIZE,
            self.coverage * 100.0,
            self.depth_complexity,
        )
    }
}
