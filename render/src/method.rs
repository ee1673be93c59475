//! The one list of methods: the `Method` enum, its stable names and typed queries
//! ([`Method::family`], [`Method::is_reference`], [`Method::is_brute`],
//! [`Method::structure`], [`Method::isect`]). Code that needs to know what a method is
//! asks these, never its name. How each is prepared for a scene is the registry
//! ([`crate::registry`]).

use accel::intersect::Isect;
use accel::StructureKind;
use anyhow::Result;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Intel Embree 4, robust flag: the reference.
    Embree,
    /// CPU ray casting over an `accel` structure, f32, with the chosen triangle test
    /// (`cpu-cast:<structure>` or `cpu-cast:<structure>+watertight`).
    CpuCast(StructureKind, Isect),
    /// CPU brute force in f64 throughout: the independent oracle.
    CpuCastBruteF64,
    /// The same oracle over a BVH with a conservative f64 traversal
    /// (`accel::bvh_f64`): the same bits as `CpuCastBruteF64`, fast enough for
    /// full-size images of large meshes.
    CpuCastBvhF64,
    /// CPU software rasterizer (tiles over rayon), `raster::cpu`.
    CpuRaster,
    /// GPU rasterizer, one invocation per triangle, exact via atomics, `raster::gpu_triangle`.
    GpuRasterTriangle,
    /// GPU ray casting (WGSL compute, one thread per pixel) over a flat structure, with
    /// the chosen triangle test (`gpu-cast:<structure>[+watertight]`).
    GpuCast(StructureKind, Isect),
    /// `gpu-cast:bvh-gpubuild`: the `gpu-cast:bvh` kernel over an LBVH built on the GPU
    /// (`gpu::build`); build time is the GPU's.
    GpuCastBvhGpuBuild,
    /// The GPU's own rasterizer (wgpu render pipeline) plus a resolve pass, `raster::hw`.
    HwRaster,
    /// Laine–Karras style tiled rasterizer in WGSL compute (setup, bin, coarse, fine),
    /// `raster::tiled`.
    GpuRasterTiled,
    /// Picks the method predicted fastest for the scene and view (`auto`).
    Auto,
}

/// What kind of renderer a method is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// Embree, the reference every row is compared with.
    Embree,
    /// CPU ray casting (`cpu-cast:*`, the f64 oracle included).
    CpuCast,
    /// GPU ray casting (`gpu-cast:*`).
    GpuCast,
    /// The CPU software rasterizer.
    CpuRaster,
    /// The GPU rasterizers: per triangle, tiled, and the hardware's own.
    GpuRaster,
    /// `auto`, which delegates to another method.
    Auto,
}

impl Family {
    pub fn is_caster(&self) -> bool {
        matches!(self, Family::CpuCast | Family::GpuCast)
    }

    pub fn is_rasterizer(&self) -> bool {
        matches!(self, Family::CpuRaster | Family::GpuRaster)
    }

    /// The family's methods run on the GPU (`auto`'s family does not say: see
    /// [`Method::is_gpu`]).
    pub fn is_gpu(&self) -> bool {
        matches!(self, Family::GpuCast | Family::GpuRaster)
    }

    /// The report's family column: `reference`, `ray caster`, `rasterizer` or `auto`.
    pub fn report_name(&self) -> &'static str {
        match self {
            Family::Embree => "reference",
            Family::CpuCast | Family::GpuCast => "ray caster",
            Family::CpuRaster | Family::GpuRaster => "rasterizer",
            Family::Auto => "auto",
        }
    }
}

impl Method {
    /// Every registered method, in report order.
    pub fn all() -> Vec<Method> {
        let mut v = vec![
            Method::Embree,
            Method::CpuCastBruteF64,
            Method::CpuCastBvhF64,
        ];
        for isect in Isect::ALL {
            v.extend(
                StructureKind::ALL
                    .iter()
                    .map(|&k| Method::CpuCast(k, isect)),
            );
        }
        v.push(Method::CpuRaster);
        v.push(Method::GpuRasterTriangle);
        for isect in Isect::ALL {
            v.extend(
                crate::gpu::cast::STRUCTURES
                    .iter()
                    .map(|&k| Method::GpuCast(k, isect)),
            );
        }
        v.push(Method::GpuCastBvhGpuBuild);
        v.push(Method::HwRaster);
        v.push(Method::GpuRasterTiled);
        v.push(Method::Auto);
        v
    }

    pub fn name(&self) -> String {
        match self {
            Method::Embree => "embree".into(),
            Method::CpuCast(k, i) => format!("cpu-cast:{}{}", k.name(), i.suffix()),
            Method::CpuCastBruteF64 => "cpu-cast:brute-f64".into(),
            Method::CpuCastBvhF64 => "cpu-cast:bvh-f64".into(),
            Method::CpuRaster => "cpu-raster".into(),
            Method::GpuRasterTriangle => "gpu-raster-triangle".into(),
            Method::GpuCast(k, i) => format!("gpu-cast:{}{}", k.name(), i.suffix()),
            Method::GpuCastBvhGpuBuild => "gpu-cast:bvh-gpubuild".into(),
            Method::HwRaster => "hw-raster".into(),
            Method::GpuRasterTiled => "gpu-raster-tiled".into(),
            Method::Auto => "auto".into(),
        }
    }

    pub fn parse(s: &str) -> Result<Method> {
        Method::all()
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown method '{s}'; the methods are: {}",
                    Method::all()
                        .iter()
                        .map(|m| m.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    }

    pub fn family(&self) -> Family {
        match self {
            Method::Embree => Family::Embree,
            Method::CpuCast(..) | Method::CpuCastBruteF64 | Method::CpuCastBvhF64 => {
                Family::CpuCast
            }
            Method::GpuCast(..) | Method::GpuCastBvhGpuBuild => Family::GpuCast,
            Method::CpuRaster => Family::CpuRaster,
            Method::GpuRasterTriangle | Method::HwRaster | Method::GpuRasterTiled => {
                Family::GpuRaster
            }
            Method::Auto => Family::Auto,
        }
    }

    /// The `accel` structure a ray caster traverses (`StructureKind::Brute` for f32
    /// brute force); `None` for the f64 oracle (its own f64 code) and every other
    /// method.
    pub fn structure(&self) -> Option<StructureKind> {
        match self {
            Method::CpuCast(k, _) | Method::GpuCast(k, _) => Some(*k),
            _ => None,
        }
    }

    /// The ray/triangle test of an f32 ray caster; `None` for every other method.
    pub fn isect(&self) -> Option<Isect> {
        match self {
            Method::CpuCast(_, i) | Method::GpuCast(_, i) => Some(*i),
            _ => None,
        }
    }

    /// The same f32 ray caster with the triangle test `isect`; `None` for every other
    /// method.
    pub fn with_isect(&self, isect: Isect) -> Option<Method> {
        match *self {
            Method::CpuCast(k, _) => Some(Method::CpuCast(k, isect)),
            Method::GpuCast(k, _) => Some(Method::GpuCast(k, isect)),
            _ => None,
        }
    }

    /// Brute force: every triangle tested per ray, no structure (`cpu-cast:brute`,
    /// `gpu-cast:brute`, either triangle test, and the f64 oracle
    /// `cpu-cast:brute-f64`). Its work per frame is triangles x pixels, which is what
    /// the report's and the stress table's limits on brute force bound.
    pub fn is_brute(&self) -> bool {
        matches!(
            self,
            Method::CpuCast(StructureKind::Brute, _)
                | Method::GpuCast(StructureKind::Brute, _)
                | Method::CpuCastBruteF64
        )
    }

    /// The brute-force method of the same family and triangle test as a ray caster over
    /// a structure (`cpu-cast:kdtree` -> `cpu-cast:brute`, `gpu-cast:bvh+watertight` ->
    /// `gpu-cast:brute+watertight`, where that method is registered): the same
    /// ray/triangle test and hit order, so the same bits. `None` for brute force, the
    /// references and every other method.
    pub fn brute_fallback(&self) -> Option<Method> {
        let m = match *self {
            Method::CpuCast(k, i) if k != StructureKind::Brute => {
                Method::CpuCast(StructureKind::Brute, i)
            }
            Method::GpuCast(k, i) if k != StructureKind::Brute => {
                Method::GpuCast(StructureKind::Brute, i)
            }
            // the LBVH is traced with the Möller–Trumbore bvh kernel
            Method::GpuCastBvhGpuBuild => {
                Method::GpuCast(StructureKind::Brute, Isect::MollerTrumbore)
            }
            _ => return None,
        };
        Method::all().contains(&m).then_some(m)
    }

    /// The references: Embree and the two forms of the f64 oracle. They run every
    /// stage (no plan), and `auto` never picks them.
    pub fn is_reference(&self) -> bool {
        matches!(
            self,
            Method::Embree | Method::CpuCastBruteF64 | Method::CpuCastBvhF64
        )
    }

    /// Whether the method runs on the GPU (and so needs an adapter). `auto` runs on
    /// the GPU exactly when it picks among GPU methods: when a non-CPU-emulated adapter
    /// exists (`auto::uses_gpu`, which opens the shared GPU context).
    pub fn is_gpu(&self) -> bool {
        match self {
            Method::Auto => crate::gpu::context::real_gpu_available(),
            _ => self.family().is_gpu(),
        }
    }

    /// Whether the method draws the camera's view only and cannot trace a ray buffer:
    /// the rasterizers, and `auto` (which picks among them by a primary-ray cost model).
    /// [`Renderer::trace`] of such a method is an error.
    pub fn serves_primary_only(&self) -> bool {
        matches!(
            self,
            Method::CpuRaster
                | Method::GpuRasterTriangle
                | Method::HwRaster
                | Method::GpuRasterTiled
                | Method::Auto
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The typed queries say what the name tests they replaced said, on every method.
    #[test]
    fn typed_queries_agree_with_the_names() {
        for m in Method::all() {
            let n = m.name();
            assert_eq!(m.is_brute(), n.contains(":brute"), "{n}");
            let family = if n == "embree" {
                "reference"
            } else if n == "auto" {
                "auto"
            } else if n.contains("raster") {
                "rasterizer"
            } else {
                "ray caster"
            };
            assert_eq!(m.family().report_name(), family, "{n}");
            assert_eq!(m.family().is_caster(), n.contains("-cast:"), "{n}");
            if m != Method::Auto {
                assert_eq!(m.is_gpu(), n.starts_with("gpu-") || n == "hw-raster", "{n}");
            }
            if let Some(k) = m.structure() {
                let rest = n.split_once(':').unwrap().1;
                assert_eq!(k.name(), rest.split('+').next().unwrap(), "{n}");
            }
            assert_eq!(
                m.isect() == Some(Isect::Watertight),
                n.ends_with("+watertight"),
                "{n}"
            );
            let fallback = m.brute_fallback().map(|f| f.name());
            let by_name = (|| {
                if m.is_reference() {
                    return None;
                }
                let (family, rest) = n.split_once(':')?;
                let (structure, variant) = rest.split_at(rest.find('+').unwrap_or(rest.len()));
                if !family.ends_with("-cast") || structure.starts_with("brute") {
                    return None;
                }
                Method::parse(&format!("{family}:brute{variant}"))
                    .ok()
                    .map(|f| f.name())
            })();
            assert_eq!(fallback, by_name, "{n}");
        }
    }
}
