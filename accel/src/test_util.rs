//! Meshes and rays shared by the unit tests of accel: the UV sphere (in the three
//! triangulations the structures' tests were written with), one triangle, random triangles, a grid
//! of coincident squares, and rays checked against brute force.
use crate::brute::intersect_all;
use crate::geom::Triangles;
use crate::intersect::{Hit, Ray};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How [`uv_sphere`] cuts each quad into two triangles. Vertices `a`, `b` lie on ring
/// `i` (`b` one segment after `a`), `c`, `d` below them on ring `i + 1`. The rings are
/// the same in all three; the triangles (and so the meshes' ids, vertex order and
/// barycentrics) are not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quads {
    /// `[a, c, b]`, `[b, c, d]` in every ring: `2 * rings * segs` triangles, the zero-area
    /// ones at the poles included (the octree tests' sphere).
    Acb,
    /// `[a, b, d]`, `[a, d, c]` in every ring, pole slivers included (the BVH tests').
    Abd,
    /// `[a, b, c]` except in the first ring and `[b, d, c]` except in the last: no
    /// zero-area triangles at the poles (the kd-tree tests').
    AbcNoPoles,
}

/// A UV sphere of `rings` rings (`rings + 1` circles of `segs` vertices, from the
/// `+y` pole to the `-y` pole), quads cut as `quads` says.
pub fn uv_sphere(center: Vec3, r: f32, rings: u32, segs: u32, quads: Quads) -> Triangles {
    let mut pos = Vec::new();
    for i in 0..=rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let ph = 2.0 * std::f32::consts::PI * j as f32 / segs as f32;
            let p = center + r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            pos.push(p.to_array());
        }
    }
    let mut idx = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            let a = i * segs + j;
            let b = i * segs + (j + 1) % segs;
            let c = a + segs;
            let d = b + segs;
            match quads {
                Quads::Acb => {
                    idx.push([a, c, b]);
                    idx.push([b, c, d]);
                }
                Quads::Abd => {
                    idx.push([a, b, d]);
                    idx.push([a, d, c]);
                }
                Quads::AbcNoPoles => {
                    if i > 0 {
                        idx.push([a, b, c]);
                    }
                    if i + 1 < rings {
                        idx.push([b, d, c]);
                    }
                }
            }
        }
    }
    Triangles::from_indexed(&pos, &idx)
}

/// `n` random triangles of size about `size` in the unit cube.
pub fn random_tris(n: usize, size: f32, seed: u64) -> Triangles {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut v = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let c = Vec3::new(rng.gen(), rng.gen(), rng.gen());
        for _ in 0..3 {
            let p = c + size
                * Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
            v.push([p.x, p.y, p.z, 0.0]);
        }
    }
    Triangles { v }
}

/// An 8x8 grid of squares in the plane z = 0.5, each square twice (as two
/// triangles, then the same two again with higher ids): axis-aligned rays meet
/// coincident triangles at equal t, so the lower id must win.
pub fn tie_grid() -> Triangles {
    let mut v = Vec::new();
    for i in 0..64 {
        let x = (i % 8) as f32 * 0.125;
        let y = (i / 8) as f32 * 0.125;
        for _ in 0..2 {
            v.extend([
                [x, y, 0.5, 0.0],
                [x + 0.125, y, 0.5, 0.0],
                [x, y + 0.125, 0.5, 0.0],
            ]);
            v.extend([
                [x + 0.125, y, 0.5, 0.0],
                [x + 0.125, y + 0.125, 0.5, 0.0],
                [x, y + 0.125, 0.5, 0.0],
            ]);
        }
    }
    Triangles { v }
}

pub fn concat(a: &Triangles, b: &Triangles) -> Triangles {
    Triangles {
        v: a.v.iter().chain(b.v.iter()).copied().collect(),
    }
}

/// Rays from outside the bounds aimed inside, from inside in random directions, and
/// with zero direction components (axis-aligned and in coordinate planes).
pub fn test_rays(tris: &Triangles, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b = tris.bounds();
    let (c, e) = if b.is_empty() {
        (Vec3::ZERO, Vec3::ONE)
    } else {
        (b.center(), b.extent().max(Vec3::splat(1e-3)))
    };
    let r = e.length();
    let inside = |rng: &mut ChaCha8Rng| {
        c + e * Vec3::new(
            rng.gen_range(-0.5..0.5),
            rng.gen_range(-0.5..0.5),
            rng.gen_range(-0.5..0.5),
        )
    };
    let unit = |rng: &mut ChaCha8Rng| loop {
        let d = Vec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
            break d.normalize();
        }
    };
    let mut rays = Vec::new();
    for i in 0..n {
        let ray = match i % 4 {
            0 => {
                let o = c + 2.0 * r * unit(&mut rng);
                Ray::new(o, inside(&mut rng) - o)
            }
            1 => Ray::new(inside(&mut rng), unit(&mut rng)),
            2 => {
                // axis-aligned, both signs, from outside and inside
                let mut d = Vec3::ZERO;
                let a = rng.gen_range(0..3);
                d[a] = if rng.gen() { 1.0 } else { -1.0 };
                let mut o = inside(&mut rng);
                if rng.gen() {
                    o[a] = c[a] - d[a] * 2.0 * r;
                }
                Ray::new(o, d)
            }
            _ => {
                // one zero component
                let mut d = unit(&mut rng);
                d[rng.gen_range(0..3)] = 0.0;
                if d == Vec3::ZERO {
                    d = Vec3::X;
                }
                Ray::new(inside(&mut rng), d)
            }
        };
        rays.push(ray);
    }
    rays
}

/// Asserts bit-identical hits against brute force; returns the number of hits.
pub fn assert_matches_brute(tris: &Triangles, rays: &[Ray], f: impl Fn(&Ray) -> Hit) -> usize {
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        let want = intersect_all(tris, ray);
        let got = f(ray);
        let same = want.prim == got.prim
            && want.t.to_bits() == got.t.to_bits()
            && want.u.to_bits() == got.u.to_bits()
            && want.v.to_bits() == got.v.to_bits();
        assert!(same, "ray {i} {ray:?}: got {got:?}, brute force {want:?}");
        hits += want.is_hit() as usize;
    }
    hits
}

/// One triangle: (0,0,0), (1,0,0), (0,1,0).
pub fn one_triangle() -> Triangles {
    Triangles {
        v: vec![
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ],
    }
}
