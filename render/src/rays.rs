//! The one ray buffer every caster traces (DESIGN.md, "One ray buffer for every
//! caster"), and the any-hit result: a bit per ray.
//!
//! A [`RayBuffer`] is a `Vec` of 32-byte Pod [`RayEntry`]s, uploaded to the GPU byte for
//! byte (the WGSL `RayIn` of `gpu/shaders/cast_rays.wgsl`). Closest-hit queries return a
//! [`HitBuffer`](crate::HitBuffer) of `len x 1` (index = ray); any-hit queries an
//! [`Occlusion`].

use accel::Ray;
use glam::Vec3;

/// One ray: origin, direction (any length; `t` is in its units), and the range
/// `(t_min, t_max]` in which hits count. 32 bytes, `vec3f, f32, vec3f, f32` in WGSL.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RayEntry {
    pub origin: [f32; 3],
    pub t_min: f32,
    pub dir: [f32; 3],
    pub t_max: f32,
}

impl RayEntry {
    pub fn new(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> RayEntry {
        RayEntry {
            origin: origin.to_array(),
            t_min,
            dir: dir.to_array(),
            t_max,
        }
    }

    /// The same ray as `accel` traces it (for a camera ray: the bits of `RayGen::ray`).
    #[inline(always)]
    pub fn ray(&self) -> Ray {
        Ray::segment(
            Vec3::from_array(self.origin),
            Vec3::from_array(self.dir),
            self.t_min,
            self.t_max,
        )
    }

    /// Whether a caster traces the ray at all. Every caster (CPU, GPU, Embree) answers
    /// *miss* for an invalid ray without tracing it, so the result is defined and the
    /// same everywhere: origin and direction finite, `t_min` finite and `>= 0`, `t_max`
    /// not NaN (it may be `+inf`). An empty range (`t_max <= t_min`, e.g. `t_max = 0`)
    /// or a zero direction is valid and hits nothing.
    #[inline(always)]
    pub fn is_valid(&self) -> bool {
        self.origin.iter().chain(&self.dir).all(|x| x.is_finite())
            && self.t_min.is_finite()
            && self.t_min >= 0.0
            && !self.t_max.is_nan()
    }
}

/// The rays of one workload, in the order they are traced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RayBuffer {
    pub rays: Vec<RayEntry>,
}

impl RayBuffer {
    pub fn len(&self) -> usize {
        self.rays.len()
    }
    pub fn is_empty(&self) -> bool {
        self.rays.is_empty()
    }
    /// The camera's rays, one per pixel centre in row-major order (`RayGen::ray`, range
    /// `(0, inf)`): tracing this buffer gives the bits of the camera path.
    pub fn primary(cam: &crate::Camera) -> RayBuffer {
        let rg = cam.raygen();
        let mut rays = Vec::with_capacity(cam.width as usize * cam.height as usize);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let r = rg.ray(x, y);
                rays.push(RayEntry::new(r.origin, r.dir, r.t_min, r.t_max));
            }
        }
        RayBuffer { rays }
    }
    /// The bytes uploaded to the GPU.
    pub fn bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.rays)
    }
}

/// Any-hit results: one bit per ray (set: the ray hit something in its range).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Occlusion {
    len: usize,
    words: Vec<u64>,
}

impl Occlusion {
    /// `len` rays, none occluded.
    pub fn new(len: usize) -> Occlusion {
        Occlusion {
            len,
            words: vec![0; len.div_ceil(64)],
        }
    }
    pub fn from_bools(b: impl IntoIterator<Item = bool>) -> Occlusion {
        let mut o = Occlusion::default();
        for (i, x) in b.into_iter().enumerate() {
            if i / 64 >= o.words.len() {
                o.words.push(0);
            }
            o.words[i / 64] |= (x as u64) << (i % 64);
            o.len = i + 1;
        }
        o
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    #[inline]
    pub fn get(&self, i: usize) -> bool {
        assert!(i < self.len, "Occlusion::get({i}) of {} rays", self.len);
        self.words[i / 64] >> (i % 64) & 1 == 1
    }
    pub fn set(&mut self, i: usize, hit: bool) {
        assert!(i < self.len, "Occlusion::set({i}) of {} rays", self.len);
        let m = 1u64 << (i % 64);
        if hit {
            self.words[i / 64] |= m;
        } else {
            self.words[i / 64] &= !m;
        }
    }
    /// Rays that hit.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }
}

/// What a trace returns: per query, its result type.
#[derive(Clone, Debug, PartialEq)]
pub enum Traced {
    /// Closest hit: a HitBuffer of `rays x 1`.
    Closest(crate::HitBuffer),
    /// Any hit: a bit per ray.
    Any(Occlusion),
}

impl Traced {
    /// Hit or miss of ray `i`, whichever the query.
    pub fn is_hit(&self, i: usize) -> bool {
        match self {
            Traced::Closest(hb) => hb.prim[i] != crate::HitBuffer::NONE,
            Traced::Any(o) => o.get(i),
        }
    }
    pub fn len(&self) -> usize {
        match self {
            Traced::Closest(hb) => hb.len(),
            Traced::Any(o) => o.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The HitBuffer of a closest-hit trace; an error for an any-hit one.
    pub fn closest(self) -> anyhow::Result<crate::HitBuffer> {
        match self {
            Traced::Closest(hb) => Ok(hb),
            Traced::Any(_) => anyhow::bail!("expected a closest-hit result, got an any-hit one"),
        }
    }
    /// The bits of an any-hit trace; an error for a closest-hit one.
    pub fn any(self) -> anyhow::Result<Occlusion> {
        match self {
            Traced::Any(o) => Ok(o),
            Traced::Closest(_) => {
                anyhow::bail!("expected an any-hit result, got a closest-hit one")
            }
        }
    }
}

/// Traces every ray of `rays` on the CPU with `f` (rayon, in chunks), invalid rays
/// ([`RayEntry::is_valid`]) answered *miss* without a call.
pub fn trace_cpu(
    rays: &RayBuffer,
    query: accel::intersect::Query,
    f: impl Fn(&Ray) -> accel::Hit + Sync,
) -> Traced {
    use rayon::prelude::*;
    let hits: Vec<accel::Hit> = rays
        .rays
        .par_iter()
        .with_min_len(256)
        .map(|e| {
            if e.is_valid() {
                f(&e.ray())
            } else {
                accel::Hit::NONE
            }
        })
        .collect();
    traced(query, hits)
}

/// [`trace_cpu`] with a function that traces up to `group` consecutive valid rays of the
/// buffer together (a structure's packets, [`accel::Accel::trace_many`]).
pub fn trace_cpu_grouped(
    rays: &RayBuffer,
    query: accel::intersect::Query,
    group: usize,
    f: impl Fn(&[Ray], &mut [accel::Hit]) + Sync,
) -> Traced {
    use rayon::prelude::*;
    let mut hits = vec![accel::Hit::NONE; rays.rays.len()];
    hits.par_chunks_mut(group.max(1))
        .zip(rays.rays.par_chunks(group.max(1)))
        .with_min_len(4)
        .for_each(|(out, entries)| {
            let (idx, batch): (Vec<usize>, Vec<Ray>) = entries
                .iter()
                .enumerate()
                .filter(|(_, e)| e.is_valid())
                .map(|(i, e)| (i, e.ray()))
                .unzip();
            let mut got = vec![accel::Hit::NONE; batch.len()];
            f(&batch, &mut got);
            for (i, h) in idx.into_iter().zip(got) {
                out[i] = h;
            }
        });
    traced(query, hits)
}

fn traced(query: accel::intersect::Query, hits: Vec<accel::Hit>) -> Traced {
    match query {
        accel::intersect::Query::Closest => {
            let mut hb = crate::HitBuffer::new(hits.len() as u32, 1);
            for (i, h) in hits.iter().enumerate() {
                hb.set(i, h);
            }
            Traced::Closest(hb)
        }
        accel::intersect::Query::Any => {
            Traced::Any(Occlusion::from_bools(hits.iter().map(|h| h.is_hit())))
        }
    }
}
