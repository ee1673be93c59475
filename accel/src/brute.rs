//! Brute force over every triangle, with the same f32 test as the structures: the
//! exact f32 baseline every structure must equal bit for bit.

use crate::geom::Triangles;
use crate::intersect::{Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};

pub struct Brute {
    stats: BuildStats,
}

impl Brute {
    pub fn build(tris: &Triangles) -> Brute {
        Brute {
            stats: BuildStats {
                references: tris.len(),
                ..Default::default()
            },
        }
    }
}

pub fn intersect_all(tris: &Triangles, ray: &Ray) -> Hit {
    intersect_all_with::<MollerTrumbore>(tris, ray)
}

pub fn intersect_all_with<T: TriangleTest>(tris: &Triangles, ray: &Ray) -> Hit {
    trace_all::<T, false>(tris, ray)
}

/// Every triangle in order; with `ANY`, stops at the first hit in the ray's range.
pub fn trace_all<T: TriangleTest, const ANY: bool>(tris: &Triangles, ray: &Ray) -> Hit {
    let test = T::for_ray(ray);
    let mut best = Hit::start(ray);
    for i in 0..tris.len() as u32 {
        test.test(tris, i, ray, &mut best);
        if ANY && best.is_hit() {
            break;
        }
    }
    best.or_none()
}

impl Accel for Brute {
    fn kind(&self) -> StructureKind {
        StructureKind::Brute
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => intersect_all_with::<MollerTrumbore>(tris, ray),
            Isect::Watertight => intersect_all_with::<Watertight>(tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => trace_all::<MollerTrumbore, true>(tris, ray),
            Isect::Watertight => trace_all::<Watertight, true>(tris, ray),
        }
    }
    fn flat(&self) -> Option<&crate::layout::FlatTree> {
        None
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}
