//! The per-view pass of the analysis: each triangle classified against the view's
//! frustum by a pure function ([`classify`]), the classes summed into a
//! [`SceneAnalysis`] with the scene's [`MeshTopology`] (computed once per scene).

use super::measures::{SceneAnalysis, SizeStats, BIN_SIZE, CLIP_MARGIN, COVERAGE_GRID};
use super::topology::MeshTopology;
use crate::camera::Camera;
use crate::scene::Scene;
use glam::{Mat4, Vec3, Vec4};

/// What [`classify`] needs of a view: the rasterizers' own transform
/// (`camera::ClipTransform`, eye-relative vertices), its magnitudes for the rounding
/// margin, the eye and the image size.
#[derive(Clone, Copy, Debug)]
pub struct ViewFrame {
    /// The clip transform's origin (vertices are taken relative to it).
    origin: Vec3,
    vp: Mat4,
    /// `vp` with every entry's magnitude.
    vp_abs: Mat4,
    /// The camera's eye (the facing test).
    eye: Vec3,
    width: u32,
    height: u32,
}

impl ViewFrame {
    pub fn of(camera: &Camera) -> ViewFrame {
        let ct = camera.clip_transform();
        let vp = ct.m;
        ViewFrame {
            origin: ct.eye,
            vp,
            vp_abs: Mat4::from_cols(
                vp.x_axis.abs(),
                vp.y_axis.abs(),
                vp.z_axis.abs(),
                vp.w_axis.abs(),
            ),
            eye: camera.eye,
            width: camera.width,
            height: camera.height,
        }
    }
}

/// A triangle against the frustum with the rounding margin ([`CLIP_MARGIN`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoundingClass {
    /// Every vertex beyond one plane by more than the margin.
    Outside,
    /// Every vertex inside all six planes by more than the margin.
    Inside,
    /// Neither: a renderer might have to clip it.
    ClipRisk,
}

/// The triangle's screen footprint, for triangles wholly in front of the near plane and
/// not wholly outside the frustum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    /// Vertices in pixel coordinates (x right, y down, as the rasterizers use them).
    pub screen: [[f64; 2]; 3],
    /// Bounding box `[x0, x1, y0, y1]` clamped to the image.
    pub bbox: [f64; 4],
    /// Width and height of the clamped box (0 when empty).
    pub extent: [f64; 2],
    /// Whether it faces the eye where only front faces are seen (an outward mesh);
    /// always true otherwise.
    pub visible: bool,
}

/// One triangle in one view: everything the per-view analysis counts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleClass {
    /// A vertex in front of the near plane, behind the eye or within rounding of the
    /// near plane.
    pub near_touching: bool,
    pub rounding: RoundingClass,
    /// Wholly outside at least one plane (exact signs).
    pub outside: bool,
    /// Inside every plane (exact signs).
    pub inside: bool,
    /// Per plane of [`super::PLANES`]: vertices on both sides of it.
    pub crossed: [bool; 6],
    /// `None` when wholly outside a plane or not wholly in front of the near plane.
    pub footprint: Option<Footprint>,
}

/// The class of triangle `tri` (world positions) in the view `frame`; `outward` is the
/// scene's [`MeshTopology::outward`] (only then does the facing test hide a triangle).
/// Pure: the same triangle and view give the same class wherever it is computed.
pub fn classify(frame: &ViewFrame, tri: [[f32; 3]; 3], outward: bool) -> TriangleClass {
    let (vp, vp_abs) = (frame.vp, frame.vp_abs);
    let (w, h) = (frame.width, frame.height);
    let p = tri.map(|v| Vec3::from_array(v) - frame.origin);
    let clip = p.map(|v| vp * v.extend(1.0));
    let d = clip.map(plane_distances);
    // The rounding-aware classification (see CLIP_MARGIN).
    let m = p.map(|v| plane_margins(vp_abs * v.abs().extend(1.0)));
    let vin = |i: usize, k: usize| d[i][k] > m[i][k];
    let vout = |i: usize, k: usize| d[i][k] < -m[i][k];
    let near_touching = !(0..3).all(|i| vin(i, 0));
    let rounding = if (0..6).any(|k| (0..3).all(|i| vout(i, k))) {
        RoundingClass::Outside
    } else if (0..6).all(|k| (0..3).all(|i| vin(i, k))) {
        RoundingClass::Inside
    } else {
        RoundingClass::ClipRisk
    };
    let mut outside = false;
    let mut crossed = [false; 6];
    let mut inside = true;
    for k in 0..6 {
        let neg = d.iter().filter(|dd| dd[k] < 0.0).count();
        let pos = d.iter().filter(|dd| dd[k] > 0.0).count();
        if neg == 3 {
            outside = true;
        }
        if neg > 0 {
            inside = false;
        }
        crossed[k] = neg > 0 && pos > 0;
    }
    let mut class = TriangleClass {
        near_touching,
        rounding,
        outside,
        inside,
        crossed,
        footprint: None,
    };
    // Only triangles wholly in front of the near plane project without clipping.
    if outside || d.iter().any(|dd| dd[0] < 0.0) || clip.iter().any(|c| c.w <= 0.0) {
        return class;
    }
    // Pixel coordinates: x right, y down, as the rasterizers use them.
    let s = clip.map(|c| {
        [
            ((c.x / c.w) as f64 + 1.0) * 0.5 * w as f64,
            (1.0 - (c.y / c.w) as f64) * 0.5 * h as f64,
        ]
    });
    let x0 = s
        .iter()
        .map(|q| q[0])
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    let x1 = s
        .iter()
        .map(|q| q[0])
        .fold(f64::NEG_INFINITY, f64::max)
        .min(w as f64);
    let y0 = s
        .iter()
        .map(|q| q[1])
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    let y1 = s
        .iter()
        .map(|q| q[1])
        .fold(f64::NEG_INFINITY, f64::max)
        .min(h as f64);
    let visible = if outward {
        (p[1] - p[0]).cross(p[2] - p[0]).dot(frame.eye - p[0]) > 0.0
    } else {
        true
    };
    class.footprint = Some(Footprint {
        screen: s,
        bbox: [x0, x1, y0, y1],
        extent: [(x1 - x0).max(0.0), (y1 - y0).max(0.0)],
        visible,
    });
    class
}

impl SceneAnalysis {
    /// The analysis of `scene` seen by `camera`: [`MeshTopology::of`] and then
    /// [`SceneAnalysis::of_view`]. Callers with several views of one scene compute the
    /// topology once and call `of_view`.
    pub fn of(scene: &Scene, camera: &Camera) -> SceneAnalysis {
        SceneAnalysis::of_view(scene, &MeshTopology::of(scene), camera)
    }

    /// The analysis of `scene` seen by `camera`, with the scene's topology `topo`
    /// (`MeshTopology::of(scene)`): one [`classify`] per triangle, summed.
    pub fn of_view(scene: &Scene, topo: &MeshTopology, camera: &Camera) -> SceneAnalysis {
        let closed = topo.closed();
        let consistent = topo.consistent();
        let outward = topo.outward();
        let frame = ViewFrame::of(camera);
        let (mut clip_risk, mut robust_inside, mut near_touching) = (0usize, 0usize, 0usize);
        let (w, h) = (camera.width, camera.height);
        let (gw, gh) = grid_dims(w, h);
        let mut cell_count = vec![0u32; (gw * gh) as usize];
        let mut planes_crossed = [0usize; 6];
        let (mut outside, mut inside) = (0usize, 0usize);
        let mut sizes: Vec<f64> = Vec::with_capacity(scene.indices.len());
        let mut larger_than_bin = 0usize;
        for f in &scene.indices {
            let c = classify(&frame, f.map(|i| scene.positions[i as usize]), outward);
            near_touching += c.near_touching as usize;
            match c.rounding {
                RoundingClass::Outside => {}
                RoundingClass::Inside => robust_inside += 1,
                RoundingClass::ClipRisk => clip_risk += 1,
            }
            if c.outside {
                outside += 1;
                continue;
            }
            inside += c.inside as usize;
            for (n, &crossed) in planes_crossed.iter_mut().zip(&c.crossed) {
                *n += crossed as usize;
            }
            let Some(fp) = c.footprint else {
                continue;
            };
            let [bw, bh] = fp.extent;
            sizes.push(bw * bh);
            if bw > BIN_SIZE as f64 || bh > BIN_SIZE as f64 {
                larger_than_bin += 1;
            }
            if fp.visible {
                mark_cells(&fp.screen, fp.bbox, w, h, gw, gh, &mut cell_count);
            }
        }
        sizes.sort_by(|a, b| a.total_cmp(b));
        let pct = |q: f64| -> f64 {
            if sizes.is_empty() {
                0.0
            } else {
                sizes[((sizes.len() - 1) as f64 * q).round() as usize]
            }
        };
        let size_stats = SizeStats {
            count: sizes.len(),
            min: pct(0.0),
            median: pct(0.5),
            p90: pct(0.9),
            max: pct(1.0),
            larger_than_bin,
        };
        let covered = cell_count.iter().filter(|&&c| c > 0).count();
        let layers: u64 = cell_count.iter().map(|&c| c as u64).sum();
        let coverage = covered as f64 / cell_count.len() as f64;
        SceneAnalysis {
            scene: scene.name.clone(),
            width: w,
            height: h,
            triangles: scene.indices.len(),
            degenerate: topo.degenerate,
            closed,
            boundary_edges: topo.boundary,
            non_manifold_edges: topo.non_manifold,
            consistent_winding: consistent,
            inconsistent_edges: topo.inconsistent,
            signed_volume: topo.volume,
            outward,
            planes_crossed,
            outside,
            inside,
            clip_risk,
            robust_inside,
            near_touching,
            components: topo.components,
            inward_components: topo.inward_components,
            sizes: size_stats,
            coverage,
            covered_pixels: coverage * w as f64 * h as f64,
            depth_complexity: if covered > 0 {
                layers as f64 / covered as f64
            } else {
                0.0
            },
        }
    }
}

/// Signed distances to the six planes (inside when >= 0), depth in [0, w] (wgpu).
fn plane_distances(c: Vec4) -> [f32; 6] {
    [c.z, c.w - c.z, c.x + c.w, c.w - c.x, c.y + c.w, c.w - c.y]
}

/// Per plane of [`plane_distances`], the rounding margin of a vertex whose products
/// `|M| * |(p, 1)|` are `s` (x, y, z, w rows).
fn plane_margins(s: Vec4) -> [f32; 6] {
    let e = CLIP_MARGIN;
    [
        e * s.z,
        e * (s.w + s.z),
        e * (s.x + s.w),
        e * (s.x + s.w),
        e * (s.y + s.w),
        e * (s.y + s.w),
    ]
}

fn grid_dims(w: u32, h: u32) -> (u32, u32) {
    let m = w.max(h) as f64;
    let scale = (COVERAGE_GRID as f64 / m).min(1.0);
    (
        ((w as f64 * scale).round() as u32).max(1),
        ((h as f64 * scale).round() as u32).max(1),
    )
}

/// Increments the grid cells whose centres lie inside the projected triangle `s`
/// (either winding; points on an edge count).
fn mark_cells(
    s: &[[f64; 2]; 3],
    bbox: [f64; 4],
    w: u32,
    h: u32,
    gw: u32,
    gh: u32,
    cells: &mut [u32],
) {
    let (cw, ch) = (w as f64 / gw as f64, h as f64 / gh as f64);
    let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
        (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
    };
    let area = edge(s[0], s[1], s[2][0], s[2][1]);
    if area == 0.0 {
        return;
    }
    // Cell i's centre is at (i + 0.5) * cw.
    let first = |lo: f64, c: f64| ((lo / c - 0.5).ceil().max(0.0)) as u32;
    let last = |hi: f64, c: f64, n: u32| ((hi / c - 0.5).floor().min(n as f64 - 1.0)) as i64;
    let (gx0, gx1) = (first(bbox[0], cw), last(bbox[1], cw, gw));
    let (gy0, gy1) = (first(bbox[2], ch), last(bbox[3], ch, gh));
    for gy in gy0 as i64..=gy1 {
        let y = (gy as f64 + 0.5) * ch;
        for gx in gx0 as i64..=gx1 {
            let x = (gx as f64 + 0.5) * cw;
            let e = [
                edge(s[1], s[2], x, y),
                edge(s[2], s[0], x, y),
                edge(s[0], s[1], x, y),
            ];
            let inside = if area > 0.0 {
                e.iter().all(|&v| v >= 0.0)
            } else {
                e.iter().all(|&v| v <= 0.0)
            };
            if inside {
                cells[(gy as u32 * gw + gx as u32) as usize] += 1;
            }
        }
    }
}
