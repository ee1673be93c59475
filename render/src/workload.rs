//! Ray workloads beyond primary visibility: shadow, ambient-occlusion, diffuse-bounce
//! and random rays, generated once per scene and view so that every caster traces the
//! same [`RayBuffer`].
//!
//! Secondary rays start at Embree's primary hits (robust flag), one per covered pixel in
//! row-major order (AO: 4 consecutive rays per pixel). The hit point is computed from
//! the barycentrics and offset with Wächter and Binder's method ([`crate::ray_offset`])
//! to the side of the surface the ray leaves into, so a ray that hits its own triangle
//! is a self-intersection, counted by the comparison ([`crate::ray_compare`]).
//!
//! Determinism: one ChaCha8 stream per workload, seeded with `seed` and the workload,
//! drawn in ray order; directions use no transcendental function (rejection sampling of
//! the unit disk, Malley's method for cosine weighting, Marsaglia's for the sphere, the
//! orthonormal basis of Duff et al. 2017), only `+ - * / sqrt`, which IEEE 754 rounds
//! the same on every machine. The same seed gives the same bits everywhere.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{RayBuffer, RayEntry};
use crate::scene::Scene;
use accel::intersect::Query;
use anyhow::{bail, Result};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The seed of the report and the CLI unless one is given.
pub const DEFAULT_SEED: u64 = 0x5eed_0013;
/// Rays per hit point of `ao`.
pub const AO_RAYS: usize = 4;
/// Length of the `ao` rays, in bounding-sphere radii.
pub const AO_LENGTH: f32 = 0.1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Workload {
    /// The camera's rays through pixel centres (closest hit).
    Primary,
    /// Per hit point, one any-hit ray toward a random point of the area light
    /// ([`AreaLight::of`]), range `(0, 1)` of the unnormalised direction.
    Shadow,
    /// Per hit point, [`AO_RAYS`] cosine-weighted any-hit rays of length
    /// `AO_LENGTH * radius` around the normal facing the viewer.
    Ao,
    /// Per hit point, one cosine-weighted closest-hit bounce, unbounded.
    Diffuse,
    /// `width * height` rays, origins uniform in the bounding box, directions uniform
    /// on the sphere, closest hit, unbounded: the incoherent extreme.
    Random,
}

impl Workload {
    pub const ALL: [Workload; 5] = [
        Workload::Primary,
        Workload::Shadow,
        Workload::Ao,
        Workload::Diffuse,
        Workload::Random,
    ];
    pub fn name(&self) -> &'static str {
        match self {
            Workload::Primary => "primary",
            Workload::Shadow => "shadow",
            Workload::Ao => "ao",
            Workload::Diffuse => "diffuse",
            Workload::Random => "random",
        }
    }
    pub fn parse(s: &str) -> Result<Workload> {
        Self::ALL
            .into_iter()
            .find(|w| w.name() == s)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown workload '{s}'; the workloads are: primary, shadow, ao, diffuse, random"
                )
            })
    }
    /// The query its rays ask.
    pub fn query(&self) -> Query {
        match self {
            Workload::Shadow | Workload::Ao => Query::Any,
            _ => Query::Closest,
        }
    }
    /// Whether its rays start at primary hits (all but `primary` and `random`).
    pub fn needs_primary_hits(&self) -> bool {
        matches!(self, Workload::Shadow | Workload::Ao | Workload::Diffuse)
    }
    fn stream(&self) -> u64 {
        *self as u64 + 1
    }
}

/// The rectangular light of `shadow`: horizontal (normal +y), centred over the centre of
/// the bounds, half their x and z extent in size, at 99% of their height (just below
/// the top: inside a closed room such as the Cornell box a light above the ceiling
/// would shadow everything, and over an open mesh almost every point lies below it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AreaLight {
    pub corner: [f32; 3],
    /// The two edges from `corner` (along x and z).
    pub edge_x: [f32; 3],
    pub edge_z: [f32; 3],
}

impl AreaLight {
    pub fn of(bounds: &accel::Aabb) -> AreaLight {
        let (lo, hi) = (bounds.min, bounds.max);
        let ext = hi - lo;
        let c = (lo + hi) * 0.5;
        AreaLight {
            corner: [c.x - 0.25 * ext.x, lo.y + 0.99 * ext.y, c.z - 0.25 * ext.z],
            edge_x: [0.5 * ext.x, 0.0, 0.0],
            edge_z: [0.0, 0.0, 0.5 * ext.z],
        }
    }
    /// The point at `(a, b)` in `[0, 1)^2`.
    pub fn point(&self, a: f32, b: f32) -> Vec3 {
        Vec3::from_array(self.corner)
            + Vec3::from_array(self.edge_x) * a
            + Vec3::from_array(self.edge_z) * b
    }
}

/// One generated workload: its rays and what they mean.
#[derive(Clone, Debug)]
pub struct WorkloadRays {
    pub workload: Workload,
    pub query: Query,
    pub seed: u64,
    /// The image the rays belong to (`random`: `width * height` rays, ray i at pixel i).
    pub width: u32,
    pub height: u32,
    pub rays: RayBuffer,
    /// Per ray, the pixel (row-major index) it belongs to.
    pub pixel: Vec<u32>,
    /// Per ray, the triangle its origin lies on ([`HitBuffer::NONE`] for camera and
    /// random rays): a closest hit on it is a self-intersection.
    pub origin_prim: Vec<u32>,
    /// Primary hits the rays start from (0 for `primary` and `random`).
    pub hit_points: usize,
    /// The light of `shadow`.
    pub light: Option<AreaLight>,
    /// Bounding-sphere radius of the scene (the scale of `ao` and of the images).
    pub radius: f32,
}

impl WorkloadRays {
    /// Rays traced (what Mrays/s counts).
    pub fn len(&self) -> usize {
        self.rays.len()
    }
    pub fn is_empty(&self) -> bool {
        self.rays.is_empty()
    }
}

/// Generates `workload` for the scene and camera. Secondary workloads first cast the
/// primary rays with Embree (robust flag); use [`generate_from_hits`] to reuse them.
pub fn generate(
    scene: &Scene,
    cam: &Camera,
    workload: Workload,
    seed: u64,
) -> Result<WorkloadRays> {
    if workload.needs_primary_hits() {
        let primary = crate::embree::EmbreeScene::new(scene, true)?.render(cam);
        generate_from_hits(scene, cam, &primary, workload, seed)
    } else {
        generate_from_hits(
            scene,
            cam,
            &HitBuffer::new(cam.width, cam.height),
            workload,
            seed,
        )
    }
}

/// [`generate`] from the primary hits of `cam` (a `cam.width x cam.height` HitBuffer,
/// Embree's for the report; read only by the secondary workloads).
pub fn generate_from_hits(
    scene: &Scene,
    cam: &Camera,
    primary: &HitBuffer,
    workload: Workload,
    seed: u64,
) -> Result<WorkloadRays> {
    if (primary.width, primary.height) != (cam.width, cam.height) {
        bail!(
            "workload {}: primary hits of {}x{} for a {}x{} camera",
            workload.name(),
            primary.width,
            primary.height,
            cam.width,
            cam.height
        );
    }
    let (_, radius) = scene.bounding_sphere();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(workload.stream());
    let mut w = WorkloadRays {
        workload,
        query: workload.query(),
        seed,
        width: cam.width,
        height: cam.height,
        rays: RayBuffer::default(),
        pixel: Vec::new(),
        origin_prim: Vec::new(),
        hit_points: 0,
        light: (workload == Workload::Shadow).then(|| AreaLight::of(&scene.bounds)),
        radius,
    };
    match workload {
        Workload::Primary => {
            w.rays = RayBuffer::primary(cam);
            w.pixel = (0..w.rays.len() as u32).collect();
            w.origin_prim = vec![HitBuffer::NONE; w.rays.len()];
        }
        Workload::Random => {
            let n = cam.width as usize * cam.height as usize;
            let (lo, ext) = (scene.bounds.min, scene.bounds.max - scene.bounds.min);
            w.rays.rays.reserve(n);
            for _ in 0..n {
                let o = lo + ext * Vec3::new(rng.gen(), rng.gen(), rng.gen());
                let d = uniform_sphere(&mut rng);
                w.rays.rays.push(RayEntry::new(o, d, 0.0, f32::INFINITY));
            }
            w.pixel = (0..n as u32).collect();
            w.origin_prim = vec![HitBuffer::NONE; n];
        }
        Workload::Shadow | Workload::Ao | Workload::Diffuse => {
            let tris = scene.triangles();
            let rg = cam.raygen();
            for i in 0..primary.len() {
                let prim = primary.prim[i];
                if prim == HitBuffer::NONE {
                    continue;
                }
                w.hit_points += 1;
                let [a, b, c] = tris.verts(prim as usize);
                let (u, v) = (primary.u[i], primary.v[i]);
                let p = a * (1.0 - u - v) + b * u + c * v;
                let ng = (b - a).cross(c - a).normalize_or_zero();
                let view = rg.ray(i as u32 % cam.width, i as u32 / cam.width).dir;
                // the normal on the side the camera sees
                let facing = if ng.dot(view) > 0.0 { -ng } else { ng };
                let mut push = |o: Vec3, d: Vec3, t_max: f32| {
                    w.rays.rays.push(RayEntry::new(o, d, 0.0, t_max));
                    w.pixel.push(i as u32);
                    w.origin_prim.push(prim);
                };
                match workload {
                    Workload::Shadow => {
                        let target = w.light.unwrap().point(rng.gen(), rng.gen());
                        let side = if ng.dot(target - p) >= 0.0 { ng } else { -ng };
                        let o = crate::ray_offset::offset_ray(p, side);
                        push(o, target - o, 1.0);
                    }
                    Workload::Ao => {
                        let o = crate::ray_offset::offset_ray(p, facing);
                        for _ in 0..AO_RAYS {
                            push(o, cosine_hemisphere(&mut rng, facing), AO_LENGTH * radius);
                        }
                    }
                    _ => {
                        let o = crate::ray_offset::offset_ray(p, facing);
                        push(o, cosine_hemisphere(&mut rng, facing), f32::INFINITY);
                    }
                }
            }
        }
    }
    Ok(w)
}

/// A point uniform in the open unit disk, by rejection from the square.
fn unit_disk(rng: &mut ChaCha8Rng) -> (f32, f32) {
    loop {
        let x = 2.0 * rng.gen::<f32>() - 1.0;
        let y = 2.0 * rng.gen::<f32>() - 1.0;
        if x * x + y * y < 1.0 {
            return (x, y);
        }
    }
}

/// A unit direction uniform on the sphere (Marsaglia 1972).
fn uniform_sphere(rng: &mut ChaCha8Rng) -> Vec3 {
    let (x, y) = unit_disk(rng);
    let s = x * x + y * y;
    let r = 2.0 * (1.0 - s).sqrt();
    Vec3::new(x * r, y * r, 1.0 - 2.0 * s)
}

/// A unit direction around `n` (unit), cosine-weighted (Malley's method: a uniform
/// disk point lifted to the hemisphere), never below the surface.
fn cosine_hemisphere(rng: &mut ChaCha8Rng, n: Vec3) -> Vec3 {
    let (x, y) = unit_disk(rng);
    let z = (1.0 - x * x - y * y).max(0.0).sqrt();
    let (t, b) = basis(n);
    (t * x + b * y + n * z).normalize_or(n)
}

/// An orthonormal basis `(t, b)` completing unit `n` (Duff et al., "Building an
/// Orthonormal Basis, Revisited", JCGT 2017).
fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal() {
        for n in [
            Vec3::X,
            Vec3::NEG_Z,
            Vec3::new(0.3, -0.4, 0.866).normalize(),
        ] {
            let (t, b) = basis(n);
            assert!(t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6 && t.dot(b).abs() < 1e-6);
            assert!((t.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn samples_are_unit_and_on_the_right_side() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = Vec3::new(0.0, 0.6, -0.8);
        for _ in 0..1000 {
            let d = cosine_hemisphere(&mut rng, n);
            assert!(d.dot(n) >= 0.0 && (d.length() - 1.0).abs() < 1e-5);
            let s = uniform_sphere(&mut rng);
            assert!((s.length() - 1.0).abs() < 1e-5);
        }
    }
}
