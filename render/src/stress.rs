//! Stress cases for numerical robustness: built-in, generated and seeded
//! scenes with their cameras, and the figures of every method on them (errors and ties
//! against the f64 oracle and against Embree, leaks, non-finite values, run time, and
//! failures, panics included). `bench stress` and the tests both run [`run_case`].

use crate::camera::Camera;
use crate::hitbuffer::{compare, Comparison, HitBuffer};
use crate::method::Method;
use crate::scene::Scene;
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};
use std::panic::AssertUnwindSafe;
use std::time::Instant;

/// One stress case: a scene and the cameras it is seen from.
pub struct StressCase {
    pub name: String,
    pub scene: Scene,
    pub cameras: Vec<Camera>,
    /// Every primary ray of every camera must hit (the camera is inside a closed mesh
    /// or the geometry covers the whole screen): a miss is a *leak*.
    pub closed_inside: bool,
    pub notes: String,
}

/// Above this many triangles the brute-force methods (other than the f64 reference)
/// are skipped.
pub const BRUTE_MAX_TRIANGLES: usize = 20_000;

/// Seed of every generated case (the cases are the same on every run).
pub const SEED: u64 = 0x5eed_0007;

/// Small deterministic generator (SplitMix64), so the cases need no extra crate.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[derive(Default)]
struct Mesh {
    p: Vec<[f32; 3]>,
    i: Vec<[u32; 3]>,
}

impl Mesh {
    fn vert(&mut self, v: DVec3) -> u32 {
        self.p.push([v.x as f32, v.y as f32, v.z as f32]);
        self.p.len() as u32 - 1
    }
    fn tri(&mut self, a: DVec3, b: DVec3, c: DVec3) {
        let ia = self.vert(a);
        let ib = self.vert(b);
        let ic = self.vert(c);
        self.i.push([ia, ib, ic]);
    }
    /// Quad a, b, c, d (in order around it) as two triangles.
    fn quad(&mut self, a: DVec3, b: DVec3, c: DVec3, d: DVec3) {
        let ia = self.vert(a);
        let ib = self.vert(b);
        let ic = self.vert(c);
        let id = self.vert(d);
        self.i.push([ia, ib, ic]);
        self.i.push([ia, ic, id]);
    }
    /// Axis-aligned box as 12 triangles.
    fn cuboid(&mut self, lo: DVec3, hi: DVec3) {
        let c = |x: bool, y: bool, z: bool| {
            DVec3::new(
                if x { hi.x } else { lo.x },
                if y { hi.y } else { lo.y },
                if z { hi.z } else { lo.z },
            )
        };
        let (f, t) = (false, true);
        self.quad(c(f, f, f), c(t, f, f), c(t, t, f), c(f, t, f));
        self.quad(c(f, f, t), c(f, t, t), c(t, t, t), c(t, f, t));
        self.quad(c(f, f, f), c(f, t, f), c(f, t, t), c(f, f, t));
        self.quad(c(t, f, f), c(t, f, t), c(t, t, t), c(t, t, f));
        self.quad(c(f, f, f), c(f, f, t), c(t, f, t), c(t, f, f));
        self.quad(c(f, t, f), c(t, t, f), c(t, t, t), c(f, t, t));
    }
    /// Builtin UV sphere of about `n` triangles, scaled and moved in f64 (then rounded
    /// to f32 once, so large offsets quantise the small sphere as the data would be).
    fn sphere(&mut self, n: usize, center: DVec3, radius: f64) {
        let s = crate::builtin::sphere(n);
        let base = self.p.len() as u32;
        for p in &s.positions {
            let v = Vec3::from_array(*p).as_dvec3() * radius + center;
            self.vert(v);
        }
        self.i.extend(s.indices.iter().map(|f| f.map(|k| k + base)));
    }
    fn scene(self, name: &str) -> Scene {
        let mut s = Scene::from_mesh(name, "built-in stress case", self.p, self.i)
            .expect("generated stress meshes are valid");
        s.two_sided = true;
        s
    }
}

fn look(eye: DVec3, target: DVec3, w: u32, h: u32, near: f32, far: f32) -> Camera {
    Camera::look_at(
        eye.as_vec3(),
        target.as_vec3(),
        crate::camera::DEFAULT_FOV_Y_DEG,
        w,
        h,
        near,
        far,
    )
}

/// The smallest odd size `>= n` whose centre pixel has screen coordinate exactly 0 in
/// the f32 ray generator, so the centre ray has exact zero direction components.
fn odd_size_with_exact_centre(n: u32) -> u32 {
    let mut m = (n | 1).max(3);
    loop {
        let scale = 2.0f32 / m as f32;
        let c = ((m - 1) / 2) as f32 + 0.5;
        if c * scale - 1.0 == 0.0 && 1.0 - c * scale == 0.0 {
            return m;
        }
        m += 2;
    }
}

fn case(
    name: &str,
    scene: Scene,
    cameras: Vec<Camera>,
    closed_inside: bool,
    notes: &str,
) -> StressCase {
    StressCase {
        name: name.into(),
        scene,
        cameras,
        closed_inside,
        notes: notes.into(),
    }
}

/// Names of every case, in run order (without building them).
pub fn case_names() -> Vec<&'static str> {
    vec![
        "offset_1e3",
        "offset_1e6",
        "offset_1e7",
        "slivers",
        "degenerate_mix",
        "coincident_1000",
        "zfight",
        "inside_sphere",
        "inside_box_grid",
        "grid_headon",
        "axis_rays",
        "grazing",
        "near_crossing",
        "near_far_extreme",
        "fullscreen_triangle",
        "teapot_in_stadium",
    ]
}

/// Builds one case by name for an image of `w x h` (some cameras use an odd size just
/// above it, see `axis_rays`). `None` for an unknown name or a missing asset.
pub fn build_case(name: &str, w: u32, h: u32) -> Option<StressCase> {
    let d = DVec3::new;
    Some(match name {
        "offset_1e3" | "offset_1e6" | "offset_1e7" => {
            let off: f64 = match name {
                "offset_1e3" => 1e3,
                "offset_1e6" => 1e6,
                _ => 1e7,
            };
            let c = d(off, off * 0.5, -off);
            let mut m = Mesh::default();
            m.sphere(2000, c, 1.0);
            // the eye is at the same offset: origins and vertices both lose low bits
            let cams = vec![
                look(c + d(0.35, 0.3, 1.0) * 2.2, c, w, h, 0.01, 10.0),
                look(c + d(0.0, 0.0, 1.6), c, w, h, 0.01, 10.0),
            ];
            case(
                name,
                m.scene(name),
                cams,
                false,
                "a radius-1 sphere of 2000 triangles and the camera moved by the offset; coordinates rounded to f32 once",
            )
        }
        "slivers" => {
            // a tilted plane of 20 x 20 cells; each cell is a normal triangle below its
            // diagonal, and above it a sliver of aspect 1e-6 along the diagonal plus two
            // triangles closing the cell (a conforming, crack-free tiling)
            let n = 20;
            let mut m = Mesh::default();
            let frame = |x: f64, y: f64| d(x, y * 0.8, -0.6 * y);
            for j in 0..n {
                for i in 0..n {
                    let (x0, y0) = (
                        -1.0 + 2.0 * i as f64 / n as f64,
                        -1.0 + 2.0 * j as f64 / n as f64,
                    );
                    let (x1, y1) = (x0 + 2.0 / n as f64, y0 + 2.0 / n as f64);
                    let (a, b, c, dd) = ((x0, y0), (x1, y0), (x1, y1), (x0, y1));
                    let len = (2.0f64).sqrt() * 2.0 / n as f64;
                    // midpoint of the diagonal moved towards d by 1e-6 of its length
                    let off = 1e-6 * len / 2.0f64.sqrt();
                    let mx = 0.5 * (x0 + x1) - off;
                    let my = 0.5 * (y0 + y1) + off;
                    let p = |q: (f64, f64)| frame(q.0, q.1);
                    let mm = frame(mx, my);
                    m.tri(p(a), p(b), p(c));
                    m.tri(p(a), p(c), mm);
                    m.tri(p(a), mm, p(dd));
                    m.tri(mm, p(c), p(dd));
                }
            }
            let cams = vec![look(d(0.3, 0.2, 2.2), d(0.0, 0.0, 0.0), w, h, 0.01, 10.0)];
            case(name, m.scene(name), cams, false, "20x20 cells of a tilted plane, each with a sliver (aspect 1e-6) along its diagonal")
        }
        "degenerate_mix" => {
            // a sphere with zero-area triangles inserted between its faces: collinear
            // points, a repeated vertex, and all three vertices equal, on its surface
            let s = crate::builtin::sphere(2000);
            let mut m = Mesh::default();
            let mut rng = Rng(SEED);
            for f in &s.indices {
                let [a, b, c] = f.map(|k| Vec3::from_array(s.positions[k as usize]).as_dvec3());
                m.tri(a, b, c);
                match rng.next_u64() % 4 {
                    0 => m.tri(a, (a + b) * 0.5, b),
                    1 => m.tri(a, a, c),
                    2 => m.tri(b, b, b),
                    _ => {}
                }
            }
            let cams = vec![
                look(d(0.35, 0.3, 1.0) * 2.2, DVec3::ZERO, w, h, 0.01, 10.0),
                look(d(0.0, 0.0, 1.5), DVec3::ZERO, w, h, 0.01, 10.0),
            ];
            case(name, m.scene(name), cams, false, "sphere of 2000 triangles with ~1500 zero-area triangles (collinear, repeated vertex, single point) mixed in")
        }
        "coincident_1000" => {
            let mut m = Mesh::default();
            let (a, b, c) = (d(-1.0, -0.8, 0.1), d(1.1, -0.6, -0.2), d(-0.2, 0.9, 0.05));
            for _ in 0..1000 {
                m.tri(a, b, c);
            }
            let cams = vec![look(d(0.2, 0.1, 2.5), DVec3::ZERO, w, h, 0.01, 10.0)];
            case(
                name,
                m.scene(name),
                cams,
                false,
                "1000 copies of one triangle (the lowest id must win every pixel)",
            )
        }
        "zfight" => {
            // two coplanar 10 x 10 grids, the second rotated by 30 degrees in the plane
            let mut m = Mesh::default();
            let (ex, ey) = (d(1.0, 0.0, -0.3).normalize(), d(0.0, 1.0, 0.2).normalize());
            for (rot, k) in [(0.0f64, 10usize), (30f64.to_radians(), 10)] {
                let (cs, sn) = (rot.cos(), rot.sin());
                let at = |x: f64, y: f64| ex * (cs * x - sn * y) + ey * (sn * x + cs * y);
                for j in 0..k {
                    for i in 0..k {
                        let x0 = -1.0 + 2.0 * i as f64 / k as f64;
                        let y0 = -1.0 + 2.0 * j as f64 / k as f64;
                        let s = 2.0 / k as f64;
                        m.quad(
                            at(x0, y0),
                            at(x0 + s, y0),
                            at(x0 + s, y0 + s),
                            at(x0, y0 + s),
                        );
                    }
                }
            }
            let cams = vec![look(d(0.4, 0.3, 2.4), DVec3::ZERO, w, h, 0.01, 10.0)];
            case(
                name,
                m.scene(name),
                cams,
                false,
                "two overlapping coplanar grids of 200 triangles each (z-fighting)",
            )
        }
        "inside_sphere" => {
            let mut m = Mesh::default();
            m.sphere(2000, DVec3::ZERO, 1.0);
            let cams = vec![
                look(DVec3::ZERO, d(0.0, 0.0, -1.0), w, h, 0.001, 10.0),
                look(d(0.1, -0.2, 0.05), d(1.0, 1.0, 1.0), w, h, 0.001, 10.0),
                look(d(0.0, 0.3, 0.0), d(0.0, 1.0, 0.0), w, h, 0.001, 10.0),
            ];
            case(
                name,
                m.scene(name),
                cams,
                true,
                "camera inside a closed UV sphere of 2000 triangles (one looking at the pole fan)",
            )
        }
        "inside_box_grid" => {
            // a closed cube of 6 faces x 8 x 8 quads, vertices on exact binary fractions
            let k = 8;
            let mut m = Mesh::default();
            for axis in 0..3 {
                for side in [-1.0f64, 1.0] {
                    let at = |u: f64, v: f64| {
                        let mut p = [0.0; 3];
                        p[axis] = side;
                        p[(axis + 1) % 3] = u;
                        p[(axis + 2) % 3] = v;
                        DVec3::from_array(p)
                    };
                    for j in 0..k {
                        for i in 0..k {
                            let u0 = -1.0 + 2.0 * i as f64 / k as f64;
                            let v0 = -1.0 + 2.0 * j as f64 / k as f64;
                            let s = 2.0 / k as f64;
                            m.quad(
                                at(u0, v0),
                                at(u0 + s, v0),
                                at(u0 + s, v0 + s),
                                at(u0, v0 + s),
                            );
                        }
                    }
                }
            }
            let (cw, chh) = (odd_size_with_exact_centre(w), odd_size_with_exact_centre(h));
            let cams = vec![
                look(DVec3::ZERO, d(0.0, 0.0, -1.0), cw, chh, 0.001, 10.0),
                look(DVec3::ZERO, d(1.0, 1.0, 1.0), w, h, 0.001, 10.0),
                look(
                    d(0.25, 0.5, -0.125),
                    d(-1.0, 0.5, -0.125),
                    cw,
                    chh,
                    0.001,
                    10.0,
                ),
            ];
            case(name, m.scene(name), cams, true, "camera inside a closed cube of 768 triangles: looking at a face centre (centre ray through a grid vertex), at a corner, and along a grid line")
        }
        "grid_headon" => {
            // an axis-aligned grid in z = 0 seen from z = 1 looking down -z: the vertices
            // are placed at the exact f32 hit points of every 4th pixel-centre ray, so
            // rays pass exactly through vertices and along grid lines and diagonals
            let cam = look(d(0.0, 0.0, 1.0), DVec3::ZERO, w, h, 0.01, 10.0);
            let rg = cam.raygen();
            let xs: Vec<f64> = (0..w)
                .step_by(4)
                .map(|x| rg.ray(x, 0).dir.x as f64)
                .collect();
            let ys: Vec<f64> = (0..h)
                .step_by(4)
                .map(|y| rg.ray(0, y).dir.y as f64)
                .collect();
            let mut m = Mesh::default();
            for j in 0..ys.len() - 1 {
                for i in 0..xs.len() - 1 {
                    m.quad(
                        d(xs[i], ys[j], 0.0),
                        d(xs[i + 1], ys[j], 0.0),
                        d(xs[i + 1], ys[j + 1], 0.0),
                        d(xs[i], ys[j + 1], 0.0),
                    );
                }
            }
            case(name, m.scene(name), vec![cam], false, "axis-aligned grid of quads with a vertex on every 4th pixel-centre ray, seen head-on")
        }
        "axis_rays" | "grazing" => {
            // four unit boxes around the z axis at different depths: the edges they share
            // lie on the axis and on the planes x = 0 and y = 0
            let mut m = Mesh::default();
            for (k, (qx, qy)) in [(0.0, 0.0), (-1.0, 0.0), (-1.0, -1.0), (0.0, -1.0)]
                .into_iter()
                .enumerate()
            {
                let z = -0.25 * k as f64;
                m.cuboid(d(qx, qy, z - 1.0), d(qx + 1.0, qy + 1.0, z));
            }
            let (cw, chh) = (odd_size_with_exact_centre(w), odd_size_with_exact_centre(h));
            if name == "axis_rays" {
                let cams = vec![
                    look(d(0.0, 0.0, 5.0), DVec3::ZERO, cw, chh, 0.01, 20.0),
                    look(d(0.0, 0.0, -8.0), d(0.0, 0.0, -1.0), cw, chh, 0.01, 20.0),
                ];
                case(name, m.scene(name), cams, false, "camera on the z axis looking down it at four boxes: the centre ray has zero x and y components and runs along their shared edge; the centre row and column have origins on slab planes with zero components")
            } else {
                let cams = vec![
                    look(d(-4.0, 1.0, -0.5), d(0.0, 1.0, -0.5), cw, chh, 0.01, 20.0),
                    look(d(0.5, 3.0, 0.0), d(0.5, 0.0, 0.0), cw, chh, 0.01, 20.0),
                ];
                case(name, m.scene(name), cams, false, "rays in the plane of the boxes' top faces (y = 1) and of their front faces (z = 0): grazing along faces")
            }
        }
        "near_crossing" => {
            let mut m = Mesh::default();
            // floor running from behind the eye to far in front, and walls through the eye
            m.quad(
                d(-3.0, -0.5, 4.0),
                d(3.0, -0.5, 4.0),
                d(3.0, -0.5, -8.0),
                d(-3.0, -0.5, -8.0),
            );
            m.tri(d(-0.3, -0.4, 1.0), d(0.2, -0.3, -1.5), d(-0.1, 0.4, -0.6));
            m.tri(d(0.35, 0.3, 0.5), d(0.05, -0.2, -0.9), d(0.5, -0.1, -2.0));
            m.sphere(500, d(0.0, 0.0, -3.0), 0.8);
            let cams = vec![
                look(DVec3::ZERO, d(0.0, -0.1, -1.0), w, h, 0.1, 20.0),
                look(DVec3::ZERO, d(0.0, -0.1, -1.0), w, h, 0.5, 20.0),
            ];
            case(name, m.scene(name), cams, false, "triangles crossing the near plane (0.1 and 0.5); ray casters start at t = 0, rasterizers clip at near, so the part in front of near differs by design")
        }
        "near_far_extreme" => {
            let mut m = Mesh::default();
            // spheres at depths from 1e-4 to 5e5, each a little off axis so they overlap
            // on screen
            let mut rng = Rng(SEED ^ 0xfa);
            for (i, z) in [1e-4f64, 1e-2, 1.0, 1e2, 1e4, 5e5].into_iter().enumerate() {
                let a = 2.0 * std::f64::consts::PI * (i as f64 / 6.0 + 0.1 * rng.unit());
                let c = d(a.cos() * 0.15 * z, a.sin() * 0.1 * z, -z);
                m.sphere(300, c, 0.12 * z);
            }
            m.quad(
                d(-1e6, -1e6, -9e5),
                d(1e6, -1e6, -9e5),
                d(1e6, 1e6, -9e5),
                d(-1e6, 1e6, -9e5),
            );
            let cams = vec![look(DVec3::ZERO, d(0.0, 0.0, -1.0), w, h, 1e-6, 1e6)];
            case(name, m.scene(name), cams, true, "near 1e-6, far 1e6: spheres at depths 1e-4 .. 5e5 and a backdrop at 9e5 covering the screen")
        }
        "fullscreen_triangle" => {
            let mut m = Mesh::default();
            m.tri(d(-1e3, -1e3, -2.0), d(3e3, -1e3, -2.0), d(-1e3, 3e3, -2.0));
            let cams = vec![look(DVec3::ZERO, d(0.05, 0.02, -1.0), w, h, 0.01, 10.0)];
            case(
                name,
                m.scene(name),
                cams,
                true,
                "one triangle reaching 1000x past the screen edges (guard band, clipping)",
            )
        }
        "teapot_in_stadium" => {
            crate::scene_load::find_assets(None)?;
            let s = crate::scene_load::load_scene("teapot_in_stadium", None).ok()?;
            let cams = crate::camera::View::ALL
                .iter()
                .map(|&v| crate::camera_for(&s, v, w, h))
                .collect();
            case(
                name,
                s,
                cams,
                false,
                "asset model: a teapot in a stadium (triangle areas spanning ~1e9)",
            )
        }
        _ => return None,
    })
}

/// Every case that can be built here (the asset case only when the assets are found).
pub fn cases(w: u32, h: u32) -> Vec<StressCase> {
    case_names()
        .into_iter()
        .filter_map(|n| build_case(n, w, h))
        .collect()
}

/// The figures of one method on one case, summed over the case's cameras.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct StressRow {
    pub case: String,
    pub method: String,
    pub triangles: usize,
    pub cameras: usize,
    pub pixels: usize,
    /// Against the f64 brute-force oracle (`None` when the oracle itself failed).
    pub errors_vs_f64: Option<usize>,
    pub ties_vs_f64: Option<usize>,
    /// The part of `errors_vs_f64` that is hit against miss.
    pub hit_miss_vs_f64: Option<usize>,
    pub errors_vs_embree: Option<usize>,
    pub ties_vs_embree: Option<usize>,
    /// Misses of a case where every ray must hit (`None` for other cases).
    pub leaks: Option<usize>,
    /// NaN or infinite values in the method's HitBuffers.
    pub non_finite: usize,
    /// Max `|t - t_f64| / t_f64` over pixels where both hit.
    pub max_rel_err: f64,
    /// Wall time of one render per camera, summed.
    pub ms: f64,
    /// `ok`, `skipped: ...`, `error: ...` or `panic: ...`.
    pub status: String,
}

impl StressRow {
    pub fn ok(&self) -> bool {
        self.status == "ok"
    }
}

fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-text panic payload".into()
    }
}

/// Prepares `m` for the scene and renders every camera once; a failure or a panic
/// becomes an `Err` with its text, never unwinds out.
fn render_all(m: Method, scene: &Scene, cams: &[Camera]) -> Result<(Vec<HitBuffer>, f64), String> {
    let r = std::panic::catch_unwind(AssertUnwindSafe(
        || -> anyhow::Result<(Vec<HitBuffer>, f64)> {
            let mut r = m.prepare(scene)?;
            let mut out = Vec::with_capacity(cams.len());
            let mut ms = 0.0;
            for c in cams {
                let t0 = Instant::now();
                let hb = r.render(c)?;
                ms += t0.elapsed().as_secs_f64() * 1e3;
                if (hb.width, hb.height) != (c.width, c.height) {
                    anyhow::bail!(
                        "HitBuffer is {}x{}, the camera {}x{}",
                        hb.width,
                        hb.height,
                        c.width,
                        c.height
                    );
                }
                out.push(hb);
            }
            Ok((out, ms))
        },
    ));
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(match crate::gpu::status::not_run_reason(&e) {
            Some(r) => format!("not run: {r}"),
            None => format!("error: {e:#}"),
        }),
        Err(p) => Err(format!("panic: {}", panic_text(p))),
    }
}

/// The brute force the stress table skips above [`BRUTE_MAX_TRIANGLES`]: the CPU's f32
/// brute force. The f64 oracle is the reference every row is checked against, and the
/// GPU's brute force reports its own loop limit.
fn skipped_over_limit(m: Method) -> bool {
    m.is_brute() && !m.is_reference() && !m.family().is_gpu()
}

fn sum_cmp(hbs: &[HitBuffer], refs: &[HitBuffer]) -> Comparison {
    let mut t = Comparison::default();
    for (a, r) in hbs.iter().zip(refs) {
        let c = compare(a, r);
        t.pixels += c.pixels;
        t.same += c.same;
        t.depth_ties += c.depth_ties;
        t.edge_ties += c.edge_ties;
        t.errors += c.errors;
        t.errors_hit_vs_miss += c.errors_hit_vs_miss;
        t.errors_at_edges += c.errors_at_edges;
        t.reference_hits += c.reference_hits;
        t.max_rel_t_err = t.max_rel_t_err.max(c.max_rel_t_err);
    }
    t
}

/// Runs `methods` on `case` (the f64 oracle and Embree are rendered once as the
/// references, and get their own rows when listed). Rows in the order of `methods`.
pub fn run_case(case: &StressCase, methods: &[Method]) -> Vec<StressRow> {
    let f64_ref = render_all(Method::CpuCastBruteF64, &case.scene, &case.cameras);
    let embree_ref = render_all(Method::Embree, &case.scene, &case.cameras);
    let pixels: usize = case
        .cameras
        .iter()
        .map(|c| (c.width * c.height) as usize)
        .sum();
    methods
        .iter()
        .map(|&m| {
            let mut row = StressRow {
                case: case.name.clone(),
                method: m.name(),
                triangles: case.scene.triangle_count(),
                cameras: case.cameras.len(),
                pixels,
                status: "ok".into(),
                ..Default::default()
            };
            if skipped_over_limit(m) && case.scene.triangle_count() > BRUTE_MAX_TRIANGLES {
                row.status = format!("skipped: brute force over {BRUTE_MAX_TRIANGLES} triangles");
                return row;
            }
            let res = match m {
                Method::CpuCastBruteF64 => f64_ref.clone(),
                Method::Embree => embree_ref.clone(),
                _ => render_all(m, &case.scene, &case.cameras),
            };
            let (hbs, ms) = match res {
                Ok(v) => v,
                Err(e) => {
                    row.status = e;
                    return row;
                }
            };
            row.ms = ms;
            row.non_finite = hbs.iter().map(|h| h.non_finite()).sum();
            if case.closed_inside {
                row.leaks = Some(
                    hbs.iter()
                        .map(|h| h.prim.iter().filter(|&&p| p == HitBuffer::NONE).count())
                        .sum(),
                );
            }
            if let Ok((refs, _)) = &f64_ref {
                let c = sum_cmp(&hbs, refs);
                row.errors_vs_f64 = Some(c.errors);
                row.ties_vs_f64 = Some(c.ties());
                row.hit_miss_vs_f64 = Some(c.errors_hit_vs_miss);
                row.max_rel_err = c.max_rel_t_err;
            }
            if let Ok((refs, _)) = &embree_ref {
                let c = sum_cmp(&hbs, refs);
                row.errors_vs_embree = Some(c.errors);
                row.ties_vs_embree = Some(c.ties());
            }
            row
        })
        .collect()
}
