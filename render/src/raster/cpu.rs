//! `cpu-raster`: the seed's software pipeline, one triangle at a time through
//! model-view-projection, back-face culling, clipping in clip space, perspective divide
//! and edge-function fill of pixel centres (top-left rule), with a z-buffer on `1/w`
//! ordered by `(nearer, then lower triangle id)` (see `setup`).
//!
//! Threads work on screen tiles: setup runs in parallel over chunks of triangles, the
//! screen triangles are binned into tiles (a counting sort, so each tile's list is in
//! triangle order), and each tile rasterizes its own list into its own z-buffer. No
//! pixel is written by two threads, and the z-buffer order is total, so the result is the
//! same bits for any thread count or schedule. Each tile then resolves `t`, `u`, `v` of
//! its pixels from their rays (`resolve`).
//!
//! With a stage plan ([`crate::plan`]) setup leaves out the clipper, or the whole
//! frustum test, where the plan found no triangle that needs it, and culls back faces
//! where the plan allows it ([`RasterStages`]); plan off it clips and culls nothing.

use super::resolve::resolve_hit;
use super::setup::{
    fragment_wins, setup_triangle_with, Cull, FrustumTest, RasterStages, ScreenTri, SetupOutcome,
    Viewport,
};
use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use accel::Triangles;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug)]
pub struct CpuRasterOptions {
    /// Tile edge in pixels.
    pub tile: u32,
    /// Triangles per setup task.
    pub setup_chunk: usize,
}

impl Default for CpuRasterOptions {
    fn default() -> Self {
        CpuRasterOptions {
            tile: 32,
            setup_chunk: 2048,
        }
    }
}

/// Counters of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RasterStats {
    pub triangles: usize,
    /// Back-facing (culling on) or edge-on.
    pub culled: usize,
    /// Of those, back-facing ones (0 with culling off).
    pub back_faces_culled: usize,
    /// Outside the view volume or clipped away entirely.
    pub clipped_away: usize,
    /// Triangles that needed clipping against at least one plane and survived.
    pub clipped_partly: usize,
    /// Screen triangles after clipping (fan pieces).
    pub screen_triangles: usize,
    /// (screen triangle, tile) pairs after binning.
    pub bin_entries: usize,
    /// Samples covered by some screen triangle (before the depth test).
    pub fragments: u64,
    /// Pixels whose ray missed the triangle the rasterizer chose there (the sample lies
    /// within rounding of an edge): their t, u, v come from the plane fallback.
    pub ray_fallbacks: usize,
}

/// Setup output of one chunk of triangles.
#[derive(Default)]
struct Chunk {
    tris: Vec<ScreenTri>,
    culled: usize,
    back: usize,
    clipped_away: usize,
    clipped_partly: usize,
}

/// Rasterizes `tris` seen by `cam`, with every frustum stage.
pub fn rasterize(
    tris: &Triangles,
    cam: &Camera,
    cull: Cull,
    opts: &CpuRasterOptions,
) -> (HitBuffer, RasterStats) {
    let stages = RasterStages {
        cull,
        frustum: FrustumTest::Clip,
    };
    rasterize_with(tris, cam, &stages, opts)
}

/// Rasterizes `tris` seen by `cam` with the setup stages of a plan.
pub fn rasterize_with(
    tris: &Triangles,
    cam: &Camera,
    stages: &RasterStages,
    opts: &CpuRasterOptions,
) -> (HitBuffer, RasterStats) {
    let vp = Viewport::for_camera(cam);
    let rg = cam.raygen();
    let clip_tf = cam.clip_transform();
    let n = tris.len();
    let chunk = opts.setup_chunk.max(1);

    // 1. Setup, in parallel over chunks of triangle ids; chunks come back in order.
    let chunks: Vec<Chunk> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let mut out = Chunk::default();
            for id in c * chunk..((c + 1) * chunk).min(n) {
                match setup_triangle_with(id as u32, tris.verts(id), &clip_tf, stages, &vp, |t| {
                    out.tris.push(t)
                }) {
                    SetupOutcome::Culled => out.culled += 1,
                    SetupOutcome::BackFace => {
                        out.culled += 1;
                        out.back += 1;
                    }
                    SetupOutcome::Clipped => out.clipped_away += 1,
                    SetupOutcome::Emitted { clipped, .. } => out.clipped_partly += clipped as usize,
                }
            }
            out
        })
        .collect();
    let mut stats = RasterStats {
        triangles: n,
        ..Default::default()
    };
    for c in &chunks {
        stats.culled += c.culled;
        stats.back_faces_culled += c.back;
        stats.clipped_away += c.clipped_away;
        stats.clipped_partly += c.clipped_partly;
    }
    let screen: Vec<ScreenTri> = chunks.into_iter().flat_map(|c| c.tris).collect();
    stats.screen_triangles = screen.len();

    // 2. Binning by counting sort: tile lists in screen-triangle (= triangle id) order.
    let ts = opts.tile.max(1);
    let (tx, ty) = (cam.width.div_ceil(ts), cam.height.div_ceil(ts));
    let tile_range = |t: &ScreenTri| {
        (
            t.rect.x0 / ts,
            t.rect.y0 / ts,
            t.rect.x1 / ts,
            t.rect.y1 / ts,
        )
    };
    let mut start = vec![0u32; (tx * ty + 1) as usize];
    for t in &screen {
        let (x0, y0, x1, y1) = tile_range(t);
        for j in y0..=y1 {
            for i in x0..=x1 {
                start[(j * tx + i) as usize + 1] += 1;
            }
        }
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut fill = start.clone();
    let mut bins = vec![0u32; *start.last().unwrap() as usize];
    for (si, t) in screen.iter().enumerate() {
        let (x0, y0, x1, y1) = tile_range(t);
        for j in y0..=y1 {
            for i in x0..=x1 {
                let slot = &mut fill[(j * tx + i) as usize];
                bins[*slot as usize] = si as u32;
                *slot += 1;
            }
        }
    }
    stats.bin_entries = bins.len();

    // 3. Each tile: z-buffer its list, then resolve t, u, v of its pixels.
    struct TileOut {
        x0: u32,
        y0: u32,
        w: u32,
        hits: Vec<accel::Hit>,
        fragments: u64,
        fallbacks: usize,
    }
    let tiles: Vec<TileOut> = (0..tx * ty)
        .into_par_iter()
        .map(|tile| {
            let (x0, y0) = ((tile % tx) * ts, (tile / tx) * ts);
            let (x1, y1) = ((x0 + ts).min(cam.width) - 1, (y0 + ts).min(cam.height) - 1);
            let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
            let mut depth = vec![0.0f32; (w * h) as usize];
            let mut ids = vec![HitBuffer::NONE; (w * h) as usize];
            let mut fragments = 0u64;
            for &si in &bins[start[tile as usize] as usize..start[tile as usize + 1] as usize] {
                let t = &screen[si as usize];
                let (rx0, ry0, rx1, ry1) = (
                    t.rect.x0.max(x0),
                    t.rect.y0.max(y0),
                    t.rect.x1.min(x1),
                    t.rect.y1.min(y1),
                );
                for y in ry0..=ry1 {
                    let sy = vp.sample_y(y);
                    let Some((sx0, sx1)) = t.row_span(sy, &vp) else {
                        continue;
                    };
                    let row = ((y - y0) * w) as usize;
                    for x in rx0.max(sx0)..=rx1.min(sx1) {
                        if let Some(inv_w) = t.sample_depth(vp.sample_x(x), sy) {
                            fragments += 1;
                            let k = row + (x - x0) as usize;
                            if fragment_wins(inv_w, t.id, depth[k], ids[k]) {
                                depth[k] = inv_w;
                                ids[k] = t.id;
                            }
                        }
                    }
                }
            }
            let mut fallbacks = 0;
            let mut hits = vec![accel::Hit::NONE; (w * h) as usize];
            for y in 0..h {
                for x in 0..w {
                    let k = (y * w + x) as usize;
                    if ids[k] != HitBuffer::NONE {
                        let (hit, exact) =
                            resolve_hit(&rg.ray(x0 + x, y0 + y), tris, ids[k], depth[k]);
                        hits[k] = hit;
                        fallbacks += (!exact) as usize;
                    }
                }
            }
            TileOut {
                x0,
                y0,
                w,
                hits,
                fragments,
                fallbacks,
            }
        })
        .collect();

    let mut hb = HitBuffer::new(cam.width, cam.height);
    for t in &tiles {
        stats.fragments += t.fragments;
        stats.ray_fallbacks += t.fallbacks;
        for (k, hit) in t.hits.iter().enumerate() {
            let (x, y) = (t.x0 + k as u32 % t.w, t.y0 + k as u32 / t.w);
            hb.set((y * cam.width + x) as usize, hit);
        }
    }
    (hb, stats)
}

/// The `cpu-raster` method prepared for a scene.
pub struct CpuRasterRenderer {
    tris: Triangles,
    /// The setup stages of the current plan ([`RasterStages::EVERY`] plan off).
    pub stages: RasterStages,
    plan: Option<crate::analysis::StagePlan>,
    pub opts: CpuRasterOptions,
    /// Counters of the last `render`.
    pub last_stats: RasterStats,
}

impl CpuRasterRenderer {
    /// Plan off: every stage, no culling.
    pub fn new(scene: &crate::Scene) -> Self {
        CpuRasterRenderer {
            tris: scene.triangles(),
            stages: RasterStages::EVERY,
            plan: None,
            opts: CpuRasterOptions::default(),
            last_stats: RasterStats::default(),
        }
    }
}

impl crate::renderer::Renderer for CpuRasterRenderer {
    fn render(&mut self, cam: &Camera) -> anyhow::Result<HitBuffer> {
        let (hb, stats) = rasterize_with(&self.tris, cam, &self.stages, &self.opts);
        self.last_stats = stats;
        Ok(hb)
    }
    fn set_plan(&mut self, plan: Option<&crate::analysis::StagePlan>) -> anyhow::Result<()> {
        self.stages = RasterStages::from_plan(plan);
        self.plan = plan.cloned();
        Ok(())
    }
    fn plan_use(&self) -> crate::plan::PlanUse {
        crate::plan::PlanUse {
            plan_on: self.plan.is_some(),
            applies: true,
            skipped: self.stages.skipped(self.plan.as_ref()),
            culling: self.stages.cull == Cull::Back,
            back_faces_culled: Some(self.last_stats.back_faces_culled as u64),
            triangles_clipped: Some(self.last_stats.clipped_partly as u64),
            ..Default::default()
        }
    }
    fn build_info(&self) -> crate::renderer::BuildInfo {
        crate::renderer::BuildInfo {
            notes: format!(
                "software rasterizer, {}x{} px tiles over rayon, frustum {:?}, back-face culling {}, z-buffer on 1/w (ties: lower id), t/u/v from the pixel ray; {}",
                self.opts.tile,
                self.opts.tile,
                self.stages.frustum,
                if self.stages.cull == Cull::Back { "on" } else { "off" },
                crate::renderer::Renderer::plan_use(self).summary(),
            ),
            ..Default::default()
        }
    }
}
