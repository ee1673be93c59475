//! Built-in scenes, so the main job and the tests run without external files.

use crate::scene::Scene;
use glam::Vec3;

/// The Cornell box with its classic measured geometry (Cornell University Program of
/// Computer Graphics), 16 quads = 32 triangles: floor, ceiling, back wall, left (red)
/// and right (green) walls, the light (at y = 548.0, just below the ceiling as in the
/// Embree/tinyobjloader file), and the five visible faces of each block (their bottoms,
/// which lie in the floor, are left out).
pub fn cornell_box() -> Scene {
    #[rustfmt::skip]
    let quads: [[[f32; 3]; 4]; 16] = [
        // floor
        [[552.8, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 559.2], [549.6, 0.0, 559.2]],
        // light
        [[343.0, 548.0, 227.0], [343.0, 548.0, 332.0], [213.0, 548.0, 332.0], [213.0, 548.0, 227.0]],
        // ceiling
        [[556.0, 548.8, 0.0], [556.0, 548.8, 559.2], [0.0, 548.8, 559.2], [0.0, 548.8, 0.0]],
        // back wall
        [[549.6, 0.0, 559.2], [0.0, 0.0, 559.2], [0.0, 548.8, 559.2], [556.0, 548.8, 559.2]],
        // green (right) wall
        [[0.0, 0.0, 559.2], [0.0, 0.0, 0.0], [0.0, 548.8, 0.0], [0.0, 548.8, 559.2]],
        // red (left) wall
        [[552.8, 0.0, 0.0], [549.6, 0.0, 559.2], [556.0, 548.8, 559.2], [556.0, 548.8, 0.0]],
        // short block: top and four sides
        [[130.0, 165.0, 65.0], [82.0, 165.0, 225.0], [240.0, 165.0, 272.0], [290.0, 165.0, 114.0]],
        [[290.0, 0.0, 114.0], [290.0, 165.0, 114.0], [240.0, 165.0, 272.0], [240.0, 0.0, 272.0]],
        [[130.0, 0.0, 65.0], [130.0, 165.0, 65.0], [290.0, 165.0, 114.0], [290.0, 0.0, 114.0]],
        [[82.0, 0.0, 225.0], [82.0, 165.0, 225.0], [130.0, 165.0, 65.0], [130.0, 0.0, 65.0]],
        [[240.0, 0.0, 272.0], [240.0, 165.0, 272.0], [82.0, 165.0, 225.0], [82.0, 0.0, 225.0]],
        // tall block: top and four sides
        [[423.0, 330.0, 247.0], [265.0, 330.0, 296.0], [314.0, 330.0, 456.0], [472.0, 330.0, 406.0]],
        [[423.0, 0.0, 247.0], [423.0, 330.0, 247.0], [472.0, 330.0, 406.0], [472.0, 0.0, 406.0]],
        [[472.0, 0.0, 406.0], [472.0, 330.0, 406.0], [314.0, 330.0, 456.0], [314.0, 0.0, 456.0]],
        [[314.0, 0.0, 456.0], [314.0, 330.0, 456.0], [265.0, 330.0, 296.0], [265.0, 0.0, 296.0]],
        [[265.0, 0.0, 296.0], [265.0, 330.0, 296.0], [423.0, 330.0, 247.0], [423.0, 0.0, 247.0]],
    ];
    let mut positions = Vec::with_capacity(64);
    let mut indices = Vec::with_capacity(32);
    for q in &quads {
        let b = positions.len() as u32;
        positions.extend_from_slice(q);
        indices.push([b, b + 1, b + 2]);
        indices.push([b, b + 2, b + 3]);
    }
    let mut s = Scene::from_mesh("cornell", "built-in", positions, indices)
        .expect("built-in Cornell box is valid");
    s.two_sided = true;
    s
}

/// A UV sphere of radius 1 at the origin with about `n` triangles (the exact count is
/// `4 s (s - 1)` for `s` stacks and `2 s` slices, the smallest at or above `n`).
pub fn sphere(n: usize) -> Scene {
    let mut s = 2usize;
    while 4 * s * (s - 1) < n {
        s += 1;
    }
    let slices = 2 * s;
    let mut positions = vec![[0.0, 1.0, 0.0]];
    for i in 1..s {
        let theta = std::f64::consts::PI * i as f64 / s as f64;
        for j in 0..slices {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / slices as f64;
            positions.push([
                (theta.sin() * phi.cos()) as f32,
                theta.cos() as f32,
                (theta.sin() * phi.sin()) as f32,
            ]);
        }
    }
    positions.push([0.0, -1.0, 0.0]);
    let ring = |i: usize, j: usize| (1 + (i - 1) * slices + (j % slices)) as u32;
    let south = positions.len() as u32 - 1;
    let mut indices = Vec::new();
    for j in 0..slices {
        indices.push([0, ring(1, j + 1), ring(1, j)]);
    }
    for i in 1..s - 1 {
        for j in 0..slices {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            indices.push([a, b, d]);
            indices.push([a, d, c]);
        }
    }
    for j in 0..slices {
        indices.push([south, ring(s - 1, j), ring(s - 1, j + 1)]);
    }
    let name = format!("sphere:{n}");
    let mut sc =
        Scene::from_mesh(&name, "built-in", positions, indices).expect("built-in sphere is valid");
    sc.two_sided = false;
    sc
}

/// A (2,3) torus knot tube with about `n` triangles (`2 * segments * sides`).
pub fn torus_knot(n: usize) -> Scene {
    let sides = ((n as f64 / 32.0).sqrt().round() as usize).clamp(3, 256);
    let segments = (n / (2 * sides)).max(8);
    let (p, q) = (2.0f64, 3.0f64);
    let curve = |t: f64| {
        let r = 2.0 + (q * t).cos();
        Vec3::new(
            (r * (p * t).cos()) as f32,
            (r * (p * t).sin()) as f32,
            (-(q * t).sin()) as f32,
        )
    };
    let tube = 0.4f32;
    let mut positions = Vec::with_capacity(segments * sides);
    for i in 0..segments {
        let t = 2.0 * std::f64::consts::PI * i as f64 / segments as f64;
        let c = curve(t);
        let dt = 1e-4;
        let tangent = (curve(t + dt) - curve(t - dt)).normalize();
        let mut normal = tangent.cross(Vec3::Z);
        if normal.length_squared() < 1e-8 {
            normal = tangent.cross(Vec3::X);
        }
        let normal = normal.normalize();
        let binormal = tangent.cross(normal);
        for j in 0..sides {
            let a = 2.0 * std::f32::consts::PI * j as f32 / sides as f32;
            let pnt = c + tube * (a.cos() * normal + a.sin() * binormal);
            positions.push(pnt.to_array());
        }
    }
    let idx = |i: usize, j: usize| ((i % segments) * sides + (j % sides)) as u32;
    let mut indices = Vec::with_capacity(2 * segments * sides);
    for i in 0..segments {
        for j in 0..sides {
            // Counter-clockwise seen from outside (normals outward), which back-face
            // culling relies on (tests/tests/raster.rs checks the signed volume).
            indices.push([idx(i, j), idx(i + 1, j + 1), idx(i + 1, j)]);
            indices.push([idx(i, j), idx(i, j + 1), idx(i + 1, j + 1)]);
        }
    }
    let name = format!("knot:{n}");
    let mut sc =
        Scene::from_mesh(&name, "built-in", positions, indices).expect("built-in knot is valid");
    sc.two_sided = false;
    sc
}
