//! Leaf triangles four at a time, stored SoA per leaf, and the two ray/triangle tests
//! (Möller–Trumbore and watertight) on all four lanes at once.
//!
//! Each lane computes exactly the f32 operations of the scalar test in
//! `intersect.rs`, in the same order (products are commutative in IEEE arithmetic,
//! sums are kept left to right; Rust never contracts `a * b + c` into an FMA), so a lane
//! accepts exactly when the scalar test accepts and returns the same `t`, `u`, `v` bits.
//! The acceptance conditions are the scalar ones written as masks, NaN behaviour
//! included (e.g. `!(v < 0) & !(u + v > 1)`, not `v >= 0 & u + v <= 1`). The
//! watertight test's f64 recomputation of exactly-zero edge functions is not done in
//! lanes: a lane with a zero edge value takes the scalar test (on the same f32
//! vertices) instead.

use crate::geom::Triangles;
use crate::intersect::{Hit, Ray, Watertight};
use crate::watertight_error::{t_error, ErrorLanes};
use ::wide::f32x4;
use glam::Vec3;

/// Triangles per packet.
pub const PACKET: usize = 4;

/// Up to four triangles of one leaf. Lanes past `count` repeat the last triangle (same
/// id), so they can never change a result; the tests mask them off anyway.
///
/// Layout: cache-line aligned, with what every test reads (ids, count, `more`) first and
/// the Möller–Trumbore data (`v0`, `e1`, `e2`) next: 192 bytes, 3 cache lines. The
/// watertight test's `v1`, `v2` live apart in [`TriVerts`] (same index), so the
/// Möller–Trumbore traversal neither loads nor caches them (a first layout held all
/// five vectors and the ids last: 272 bytes over 5 lines, all touched).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct TriPacket {
    pub ids: [u32; PACKET],
    /// Valid lanes, 1 to 4.
    pub count: u32,
    /// 1 when the next packet belongs to the same leaf, else 0.
    pub more: u32,
    /// Vertex 0 and the edges `v1 - v0`, `v2 - v0` (Möller–Trumbore), per axis.
    pub v0: [f32x4; 3],
    pub e1: [f32x4; 3],
    pub e2: [f32x4; 3],
}

/// Vertices 1 and 2 of a packet's lanes (the watertight test), per axis.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct TriVerts {
    pub v1: [f32x4; 3],
    pub v2: [f32x4; 3],
}

/// Every packet of a tree: [`TriPacket`]s and their [`TriVerts`], index for index.
#[derive(Clone, Debug, Default)]
pub struct Packets {
    main: Vec<TriPacket>,
    verts: Vec<TriVerts>,
}

impl Packets {
    /// Appends the packet of triangles `ids` (1 to 4 of them); `more`: the next packet
    /// belongs to the same leaf.
    pub fn push(&mut self, tris: &Triangles, ids: &[u32], more: bool) {
        assert!(!ids.is_empty() && ids.len() <= PACKET);
        let lane = |i: usize| ids[i.min(ids.len() - 1)];
        let col = |f: &dyn Fn(u32) -> Vec3| -> [f32x4; 3] {
            let p: [Vec3; PACKET] = std::array::from_fn(|i| f(lane(i)));
            [
                f32x4::from_array(p.map(|v| v.x)),
                f32x4::from_array(p.map(|v| v.y)),
                f32x4::from_array(p.map(|v| v.z)),
            ]
        };
        let vtx = |k: usize| move |id: u32| tris.vertex(id as usize, k);
        self.main.push(TriPacket {
            ids: std::array::from_fn(lane),
            count: ids.len() as u32,
            more: more as u32,
            v0: col(&vtx(0)),
            // the same subtraction the scalar test does per call
            e1: col(&|id| tris.vertex(id as usize, 1) - tris.vertex(id as usize, 0)),
            e2: col(&|id| tris.vertex(id as usize, 2) - tris.vertex(id as usize, 0)),
        });
        self.verts.push(TriVerts {
            v1: col(&vtx(1)),
            v2: col(&vtx(2)),
        });
    }

    pub fn len(&self) -> usize {
        self.main.len()
    }

    pub fn is_empty(&self) -> bool {
        self.main.is_empty()
    }

    #[inline(always)]
    pub fn get(&self, i: usize) -> &TriPacket {
        &self.main[i]
    }

    /// Bytes held (both arrays).
    pub fn bytes(&self) -> usize {
        self.main.len() * std::mem::size_of::<TriPacket>()
            + self.verts.len() * std::mem::size_of::<TriVerts>()
    }

    /// Vertices of lane `lane` of packet `i` (the f32 values the packets hold).
    pub fn lane_verts(&self, i: usize, lane: usize) -> [Vec3; 3] {
        let get = |v: &[f32x4; 3]| {
            Vec3::new(
                v[0].as_array()[lane],
                v[1].as_array()[lane],
                v[2].as_array()[lane],
            )
        };
        let w = &self.verts[i];
        [get(&self.main[i].v0), get(&w.v1), get(&w.v2)]
    }
}

impl TriPacket {
    #[inline(always)]
    fn valid_mask(&self) -> u32 {
        (1u32 << self.count) - 1
    }
}

/// A ray/triangle test on whole packets.
pub trait PacketTest {
    fn for_ray(ray: &Ray) -> Self;
    /// Tests every triangle of packet `i` and keeps the best in `best` by the hit order.
    fn test(&self, packets: &Packets, i: usize, ray: &Ray, best: &mut Hit);
}

#[inline(always)]
fn splat3(v: Vec3) -> [f32x4; 3] {
    [f32x4::splat(v.x), f32x4::splat(v.y), f32x4::splat(v.z)]
}

/// `|x| < inf`: `x.is_finite()` per lane.
#[inline(always)]
fn finite(x: f32x4) -> f32x4 {
    x.abs().simd_lt(f32x4::INFINITY)
}

/// Keeps the lanes of `mask` in `best` by the hit order (any order of lanes gives the
/// same result: the order is total).
#[inline(always)]
fn keep(mut mask: u32, p: &TriPacket, t: f32x4, u: f32x4, v: f32x4, best: &mut Hit) {
    let (t, u, v) = (t.as_array(), u.as_array(), v.as_array());
    while mask != 0 {
        let i = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        if best.better_than(t[i], p.ids[i]) {
            *best = Hit {
                t: t[i],
                u: u[i],
                v: v[i],
                prim: p.ids[i],
            };
        }
    }
}

/// [`crate::intersect::ray_triangle`] on four lanes.
pub struct MollerTrumbore4 {
    o: [f32x4; 3],
    d: [f32x4; 3],
    t_min: f32x4,
}

impl PacketTest for MollerTrumbore4 {
    #[inline(always)]
    fn for_ray(ray: &Ray) -> Self {
        MollerTrumbore4 {
            o: splat3(ray.origin),
            d: splat3(ray.dir),
            t_min: f32x4::splat(ray.t_min),
        }
    }

    #[inline(always)]
    fn test(&self, packets: &Packets, i: usize, _ray: &Ray, best: &mut Hit) {
        let p = packets.get(i);
        let [dx, dy, dz] = self.d;
        let [e1x, e1y, e1z] = p.e1;
        let [e2x, e2y, e2z] = p.e2;
        // p = cross(dir, e2)
        let px = dy * e2z - dz * e2y;
        let py = dz * e2x - dx * e2z;
        let pz = dx * e2y - dy * e2x;
        let det = e1x * px + e1y * py + e1z * pz;
        let ok_det = det.simd_ne(f32x4::ZERO) & finite(det);
        let inv = f32x4::ONE / det;
        let sx = self.o[0] - p.v0[0];
        let sy = self.o[1] - p.v0[1];
        let sz = self.o[2] - p.v0[2];
        let u = (sx * px + sy * py + sz * pz) * inv;
        let ok = ok_det & u.simd_ge(f32x4::ZERO) & u.simd_le(f32x4::ONE);
        if ok.to_bitmask() & p.valid_mask() == 0 {
            return;
        }
        // q = cross(s, e1)
        let qx = sy * e1z - sz * e1y;
        let qy = sz * e1x - sx * e1z;
        let qz = sx * e1y - sy * e1x;
        let v = (dx * qx + dy * qy + dz * qz) * inv;
        let ok = ok & !v.simd_lt(f32x4::ZERO) & !(u + v).simd_gt(f32x4::ONE);
        let t = (e2x * qx + e2y * qy + e2z * qz) * inv;
        // the scalar `t > 0.0 && t > ray.t_min && t.is_finite()` (NaN `t_min`: no lane)
        let ok = ok & t.simd_gt(f32x4::ZERO) & t.simd_gt(self.t_min) & finite(t);
        keep(ok.to_bitmask() & p.valid_mask(), p, t, u, v, best);
    }
}

impl ErrorLanes for f32x4 {
    #[inline(always)]
    fn splat(x: f32) -> f32x4 {
        f32x4::splat(x)
    }
    #[inline(always)]
    fn abs(self) -> f32x4 {
        f32x4::abs(self)
    }
    #[inline(always)]
    fn max_ps(self, b: f32x4) -> f32x4 {
        self.fast_max(b)
    }
}

/// [`Watertight`] on four lanes.
pub struct Watertight4 {
    scalar: Watertight,
    o: [f32x4; 3],
    k: [usize; 3],
    shear: [f32x4; 3],
    t_min: f32x4,
}

impl PacketTest for Watertight4 {
    #[inline(always)]
    fn for_ray(ray: &Ray) -> Self {
        let scalar = Watertight::new(ray);
        Watertight4 {
            o: splat3(ray.origin),
            k: scalar.axes(),
            shear: splat3(scalar.shear()),
            t_min: f32x4::splat(ray.t_min),
            scalar,
        }
    }

    #[inline(always)]
    fn test(&self, packets: &Packets, i: usize, ray: &Ray, best: &mut Hit) {
        if !self.scalar.is_valid() {
            return;
        }
        let (p, w) = (&packets.main[i], &packets.verts[i]);
        let [kx, ky, kz] = self.k;
        let [sx, sy, sz] = self.shear;
        let rel = |v: &[f32x4; 3]| [v[0] - self.o[0], v[1] - self.o[1], v[2] - self.o[2]];
        let (a, b, c) = (rel(&p.v0), rel(&w.v1), rel(&w.v2));
        let ax = a[kx] - sx * a[kz];
        let ay = a[ky] - sy * a[kz];
        let bx = b[kx] - sx * b[kz];
        let by = b[ky] - sy * b[kz];
        let cx = c[kx] - sx * c[kz];
        let cy = c[ky] - sy * c[kz];
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let z = f32x4::ZERO;
        let valid = p.valid_mask();
        // Lanes with an exactly-zero edge value: the scalar test (f64 recomputation).
        let zero = (u.simd_eq(z) | v.simd_eq(z) | w.simd_eq(z)).to_bitmask() & valid;
        let neg = u.simd_lt(z) | v.simd_lt(z) | w.simd_lt(z);
        let pos = u.simd_gt(z) | v.simd_gt(z) | w.simd_gt(z);
        let det = u + v + w;
        let ok = !(neg & pos) & det.simd_ne(z) & finite(det);
        let lanes = ok.to_bitmask() & valid & !zero;
        if lanes != 0 {
            let (az, bz, cz) = (sz * a[kz], sz * b[kz], sz * c[kz]);
            let t_scaled = u * az + v * bz + w * cz;
            let rcp = f32x4::ONE / det;
            let t = t_scaled * rcp;
            let (bu, bv) = (v * rcp, w * rcp);
            let h = [a[kz], b[kz], c[kz]];
            let dt = t_error([ax, bx, cx], [ay, by, cy], h, [az, bz, cz], [u, v, w], rcp);
            // the scalar `t > dt && t > ray.t_min && t.is_finite()`, then finite weights
            let ok = t.simd_gt(dt) & t.simd_gt(self.t_min) & finite(t) & finite(bu) & finite(bv);
            keep(ok.to_bitmask() & lanes, p, t, bu, bv, best);
        }
        let mut zero = zero;
        while zero != 0 {
            let lane = zero.trailing_zeros() as usize;
            zero &= zero - 1;
            let [v0, v1, v2] = packets.lane_verts(i, lane);
            if let Some((t, u, v)) = self.scalar.intersect(ray, v0, v1, v2) {
                if best.better_than(t, p.ids[lane]) {
                    *best = Hit {
                        t,
                        u,
                        v,
                        prim: p.ids[lane],
                    };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The four-lane watertight test against the scalar one on packets of grazing
    /// slivers along rays of length 1 to 1e5 (where the `t` bound decides most often,
    /// `watertight_error`): the same hit, bit for bit.
    #[test]
    fn watertight_lanes_equal_scalar_on_grazing_slivers() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let unit =
            |rng: &mut ChaCha8Rng| Vec3::from_array([(); 3].map(|_| rng.gen_range(-1.0..1.0)));
        let (mut hits, mut cases) = (0, 0);
        for _ in 0..20_000 {
            let du = unit(&mut rng).normalize_or(Vec3::X);
            let o = unit(&mut rng) * 100.0;
            let len = [1.0f32, 1e2, 1e3, 1e5][rng.gen_range(0..4)];
            let width = [1e-4f32, 1e-2, 1.0][rng.gen_range(0..3)];
            let v = (0..12)
                .map(|_| {
                    let p = o + du * rng.gen_range(-1000.0..1000.0) + unit(&mut rng) * width;
                    [p.x, p.y, p.z, 0.0]
                })
                .collect();
            let tris = Triangles { v };
            let mut packets = Packets::default();
            packets.push(&tris, &[0, 1, 2, 3], false);
            let ray = Ray::new(o, du * len);
            let mut lanes = Hit::start(&ray);
            Watertight4::for_ray(&ray).test(&packets, 0, &ray, &mut lanes);
            let (scalar_test, mut scalar) = (Watertight::new(&ray), Hit::start(&ray));
            for id in 0..4u32 {
                let [a, b, c] = tris.verts(id as usize);
                if let Some((t, u, v)) = scalar_test.intersect(&ray, a, b, c) {
                    if scalar.better_than(t, id) {
                        scalar = Hit { t, u, v, prim: id };
                    }
                }
            }
            assert!(
                lanes.same_bits(&scalar),
                "{lanes:?} {scalar:?} {ray:?} {tris:?}"
            );
            hits += scalar.is_hit() as usize;
            cases += 1;
        }
        assert!(hits > cases / 20, "only {hits} of {cases} packets hit");
    }
}
