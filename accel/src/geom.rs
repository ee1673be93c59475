//! Triangle storage and axis-aligned boxes.

use glam::Vec3;

/// Axis-aligned bounding box. An empty box has `min = +inf`, `max = -inf`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn new(min: Vec3, max: Vec3) -> Self {
        Aabb { min, max }
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }
    /// The box of a triangle's three vertices.
    pub fn of_triangle([a, b, c]: [Vec3; 3]) -> Aabb {
        Aabb {
            min: a.min(b).min(c),
            max: a.max(b).max(c),
        }
    }
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    pub fn intersection(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        }
    }
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
    /// Surface area (0 for an empty box).
    pub fn area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
    /// True when `inner` lies inside `self` (inclusive).
    pub fn contains_box(&self, inner: &Aabb) -> bool {
        inner.is_empty() || (inner.min.cmpge(self.min).all() && inner.max.cmple(self.max).all())
    }
    pub fn largest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }
}

/// Triangles stored once, pre-gathered in the order the traversals read them:
/// `v[3*i]`, `v[3*i+1]`, `v[3*i+2]` are the vertices of triangle `i` as `[x, y, z, 0]`
/// (16 bytes each, so the same array uploads to the GPU as `array<vec4f>`).
/// Triangle ids are the scene's face indices; acceleration structures store ids.
#[derive(Clone, Debug, Default)]
pub struct Triangles {
    pub v: Vec<[f32; 4]>,
}

impl Triangles {
    /// Gathers the triangles of an indexed mesh. Indices must be in range (the scene
    /// loader checks that and reports the file and face otherwise).
    pub fn from_indexed(positions: &[[f32; 3]], indices: &[[u32; 3]]) -> Self {
        let mut v = Vec::with_capacity(indices.len() * 3);
        for f in indices {
            for &i in f {
                let p = positions[i as usize];
                v.push([p[0], p[1], p[2], 0.0]);
            }
        }
        Triangles { v }
    }
    pub fn len(&self) -> usize {
        self.v.len() / 3
    }
    pub fn is_empty(&self) -> bool {
        self.v.is_empty()
    }
    #[inline(always)]
    pub fn vertex(&self, tri: usize, k: usize) -> Vec3 {
        let p = self.v[3 * tri + k];
        Vec3::new(p[0], p[1], p[2])
    }
    #[inline(always)]
    pub fn verts(&self, tri: usize) -> [Vec3; 3] {
        [
            self.vertex(tri, 0),
            self.vertex(tri, 1),
            self.vertex(tri, 2),
        ]
    }
    pub fn bounds_of(&self, tri: usize) -> Aabb {
        Aabb::of_triangle(self.verts(tri))
    }
    /// Every triangle's box, in triangle order (computed in parallel).
    pub fn boxes(&self) -> Vec<Aabb> {
        use rayon::prelude::*;
        (0..self.len())
            .into_par_iter()
            .map(|i| self.bounds_of(i))
            .collect()
    }
    pub fn centroid(&self, tri: usize) -> Vec3 {
        let [a, b, c] = self.verts(tri);
        (a + b + c) / 3.0
    }
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in &self.v {
            b.grow(Vec3::new(p[0], p[1], p[2]));
        }
        b
    }
}
