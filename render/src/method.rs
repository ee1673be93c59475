//! The one list of methods: the `Method` enum, its stable names and typed queries. How
//! each is prepared for a scene (the registry) is `impl Method` in `methods.rs`.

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
            _ => matches!(
                self,
                Method::GpuCast(..)
                    | Method::GpuCastBvhGpuBuild
                    | Method::HwRaster
                    | Method::GpuRasterTriangle
                    | Method::GpuRasterTiled
            ),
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
