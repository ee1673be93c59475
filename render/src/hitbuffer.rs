//! The one result type of every renderer, its comparison against a reference, and
//! images made from it.

use accel::Triangles;
use glam::Vec3;
use serde::Serialize;
use std::path::Path;

/// Per pixel (row-major, y = 0 the top row): triangle id (`NONE` for background), the
/// ray distance `t` (eye-space depth, see `camera`), barycentrics `u`, `v` of vertices 1
/// and 2. Background pixels hold `t = u = v = 0`: a HitBuffer never holds NaN or inf.
#[derive(Clone, Debug, PartialEq)]
pub struct HitBuffer {
    pub width: u32,
    pub height: u32,
    pub prim: Vec<u32>,
    pub t: Vec<f32>,
    pub u: Vec<f32>,
    pub v: Vec<f32>,
}

impl HitBuffer {
    pub const NONE: u32 = u32::MAX;

    pub fn new(width: u32, height: u32) -> Self {
        let n = (width * height) as usize;
        HitBuffer {
            width,
            height,
            prim: vec![Self::NONE; n],
            t: vec![0.0; n],
            u: vec![0.0; n],
            v: vec![0.0; n],
        }
    }
    pub fn len(&self) -> usize {
        self.prim.len()
    }
    pub fn is_empty(&self) -> bool {
        self.prim.is_empty()
    }
    pub fn set(&mut self, i: usize, hit: &accel::Hit) {
        if hit.is_hit() {
            self.prim[i] = hit.prim;
            self.t[i] = hit.t;
            self.u[i] = hit.u;
            self.v[i] = hit.v;
        }
    }
    /// Fraction of pixels that hit a triangle.
    pub fn coverage(&self) -> f64 {
        self.prim.iter().filter(|&&p| p != Self::NONE).count() as f64 / self.len().max(1) as f64
    }
    /// Pixels whose id, `t`, `u` or `v` differ from `other`'s in any bit (every pixel
    /// when the sizes differ). Zero means the same bits.
    pub fn bit_differences(&self, other: &HitBuffer) -> usize {
        if (self.width, self.height) != (other.width, other.height) {
            return self.len().max(other.len());
        }
        (0..self.len())
            .filter(|&i| {
                self.prim[i] != other.prim[i]
                    || self.t[i].to_bits() != other.t[i].to_bits()
                    || self.u[i].to_bits() != other.u[i].to_bits()
                    || self.v[i].to_bits() != other.v[i].to_bits()
            })
            .count()
    }
    /// Count of NaN or infinite values (must be 0 for every renderer).
    pub fn non_finite(&self) -> usize {
        self.t
            .iter()
            .chain(&self.u)
            .chain(&self.v)
            .filter(|x| !x.is_finite())
            .count()
    }
}

/// Relative distance tolerance for a *depth tie*: two different triangles hit at
/// distances `|t_a - t_ref| <= TIE_REL_T * t_ref` (a shared edge or vertex, coplanar
/// faces) count as a tie, not an error.
pub const TIE_REL_T: f32 = 1e-4;
/// Barycentric tolerance for an *edge tie*: one side hits and the other misses, and the
/// hit lies within this barycentric distance of its triangle's boundary (a ray grazing a
/// silhouette edge, where two exact-in-their-own-arithmetic tests may differ).
pub const TIE_EDGE_BARY: f32 = 1e-4;

#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Comparison {
    pub pixels: usize,
    /// Same triangle (or both background).
    pub same: usize,
    /// Different triangles at distances within `TIE_REL_T`.
    pub depth_ties: usize,
    /// Hit against miss where the hit grazes its triangle's edge (`TIE_EDGE_BARY`).
    pub edge_ties: usize,
    /// Everything else: a different triangle at a different distance, or a hit against
    /// a miss away from any edge.
    pub errors: usize,
    /// The part of `errors` that is hit against miss.
    pub errors_hit_vs_miss: usize,
    /// The part of `errors` where the reference hit grazes an edge of its triangle
    /// (within `TIE_EDGE_BARY`) and the method went past it to a farther triangle: a
    /// crack of a non-watertight ray/triangle test (f32 Möller–Trumbore), not a tie.
    pub errors_at_edges: usize,
    /// Pixels that hit in the reference.
    pub reference_hits: usize,
    /// Pixels with the same triangle where the `t` bits differ too.
    pub same_prim_t_differs: usize,
    /// Over pixels where both hit: max and RMS of `|t - t_ref| / t_ref`.
    pub max_rel_t_err: f64,
    pub rms_rel_t_err: f64,
    /// Up to 8 error pixels `(x, y)`, for debugging.
    pub first_errors: Vec<(u32, u32)>,
}

impl Comparison {
    pub fn ties(&self) -> usize {
        self.depth_ties + self.edge_ties
    }
}

pub(crate) fn min_bary(u: f32, v: f32) -> f32 {
    u.min(v).min(1.0 - u - v)
}

/// Compares `a` against `reference` pixel by pixel (see `Comparison`).
pub fn compare(a: &HitBuffer, reference: &HitBuffer) -> Comparison {
    assert_eq!(
        (a.width, a.height),
        (reference.width, reference.height),
        "compare: HitBuffers of different sizes"
    );
    let mut c = Comparison {
        pixels: a.len(),
        ..Default::default()
    };
    let mut sq = 0.0f64;
    let mut both = 0usize;
    for i in 0..a.len() {
        let (pa, pr) = (a.prim[i], reference.prim[i]);
        if pr != HitBuffer::NONE {
            c.reference_hits += 1;
        }
        if pa != HitBuffer::NONE && pr != HitBuffer::NONE {
            let rel = ((a.t[i] - reference.t[i]).abs()
                / reference.t[i].abs().max(f32::MIN_POSITIVE)) as f64;
            sq += rel * rel;
            both += 1;
            c.max_rel_t_err = c.max_rel_t_err.max(rel);
            if pa == pr {
                c.same += 1;
                if a.t[i].to_bits() != reference.t[i].to_bits() {
                    c.same_prim_t_differs += 1;
                }
            } else if rel <= TIE_REL_T as f64 {
                c.depth_ties += 1;
            } else {
                c.errors += 1;
                if min_bary(reference.u[i], reference.v[i]) <= TIE_EDGE_BARY {
                    c.errors_at_edges += 1;
                }
                note(&mut c, a.width, i);
            }
        } else if pa == pr {
            c.same += 1;
        } else {
            let (u, v) = if pa != HitBuffer::NONE {
                (a.u[i], a.v[i])
            } else {
                (reference.u[i], reference.v[i])
            };
            if min_bary(u, v) <= TIE_EDGE_BARY {
                c.edge_ties += 1;
            } else {
                c.errors += 1;
                c.errors_hit_vs_miss += 1;
                note(&mut c, a.width, i);
            }
        }
    }
    if both > 0 {
        c.rms_rel_t_err = (sq / both as f64).sqrt();
    }
    c
}

fn note(c: &mut Comparison, w: u32, i: usize) {
    if c.first_errors.len() < 8 {
        c.first_errors.push((i as u32 % w, i as u32 / w));
    }
}

/// Shade a HitBuffer: Lambert with a headlight (`|n . view|`) on the geometric normal,
/// tinted by triangle id so neighbouring triangles are told apart faintly.
pub fn shade(hb: &HitBuffer, tris: &Triangles, view_dir: Vec3) -> image::RgbImage {
    let vd = view_dir.normalize();
    image::RgbImage::from_fn(hb.width, hb.height, |x, y| {
        let i = (y * hb.width + x) as usize;
        let p = hb.prim[i];
        if p == HitBuffer::NONE || p as usize >= tris.len() {
            return image::Rgb([24, 24, 32]);
        }
        let [a, b, c] = tris.verts(p as usize);
        let n = (b - a).cross(c - a).normalize_or_zero();
        let l = 0.15 + 0.85 * n.dot(vd).abs();
        let tint = 0.92 + 0.08 * ((p.wrapping_mul(2654435761) >> 24) as f32 / 255.0);
        let g = (l * tint * 255.0).clamp(0.0, 255.0) as u8;
        image::Rgb([g, g, ((l * 255.0).min(255.0)) as u8])
    })
}

/// Diff image: grey where the same (dark grey both background), yellow depth ties,
/// cyan edge ties, red errors.
pub fn diff_image(a: &HitBuffer, reference: &HitBuffer) -> image::RgbImage {
    image::RgbImage::from_fn(a.width, a.height, |x, y| {
        let i = (y * a.width + x) as usize;
        let (pa, pr) = (a.prim[i], reference.prim[i]);
        if pa == pr {
            return if pa == HitBuffer::NONE {
                image::Rgb([20, 20, 20])
            } else {
                image::Rgb([110, 110, 110])
            };
        }
        if pa != HitBuffer::NONE && pr != HitBuffer::NONE {
            let rel = (a.t[i] - reference.t[i]).abs() / reference.t[i].abs().max(f32::MIN_POSITIVE);
            return if rel <= TIE_REL_T {
                image::Rgb([255, 220, 0])
            } else {
                image::Rgb([255, 0, 0])
            };
        }
        let (u, v) = if pa != HitBuffer::NONE {
            (a.u[i], a.v[i])
        } else {
            (reference.u[i], reference.v[i])
        };
        if min_bary(u, v) <= TIE_EDGE_BARY {
            image::Rgb([0, 220, 255])
        } else {
            image::Rgb([255, 0, 255])
        }
    })
}

pub fn save_png(img: &image::RgbImage, path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    img.save(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot write PNG: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hb(prims: &[u32], ts: &[f32], us: &[f32]) -> HitBuffer {
        let mut h = HitBuffer::new(prims.len() as u32, 1);
        h.prim.copy_from_slice(prims);
        h.t.copy_from_slice(ts);
        h.u.copy_from_slice(us);
        h.v.copy_from_slice(&vec![0.3; prims.len()]);
        h
    }

    #[test]
    fn compare_counts_same_ties_and_errors() {
        let n = HitBuffer::NONE;
        // same, depth tie, depth error, edge tie (u ~ 0), hit-vs-miss error, both miss
        let a = hb(
            &[1, 2, 3, 4, 5, n],
            &[1.0, 2.0, 3.0, 4.0, 5.0, 0.0],
            &[0.3, 0.3, 0.3, 0.00001, 0.3, 0.0],
        );
        let r = hb(
            &[1, 7, 8, n, n, n],
            &[1.0, 2.00001, 3.3, 0.0, 0.0, 0.0],
            &[0.3; 6],
        );
        let c = compare(&a, &r);
        assert_eq!(c.same, 2);
        assert_eq!(c.depth_ties, 1);
        assert_eq!(c.edge_ties, 1);
        assert_eq!(c.errors, 2);
        assert_eq!(c.errors_hit_vs_miss, 1);
        assert_eq!(c.reference_hits, 3);
        assert!((c.max_rel_t_err - 0.3 / 3.3).abs() < 1e-6);
        assert_eq!(c.first_errors, vec![(2, 0), (4, 0)]);
    }

    #[test]
    fn identical_buffers_compare_equal() {
        let a = hb(&[1, 2, HitBuffer::NONE], &[1.0, 2.0, 0.0], &[0.1, 0.2, 0.0]);
        let c = compare(&a, &a);
        assert_eq!((c.same, c.errors, c.ties()), (3, 0, 0));
        assert_eq!(c.max_rel_t_err, 0.0);
    }

    #[test]
    fn diff_image_colours_errors_red() {
        let a = hb(&[1, 2], &[1.0, 2.0], &[0.3, 0.3]);
        let r = hb(&[1, 3], &[1.0, 3.0], &[0.3, 0.3]);
        let img = diff_image(&a, &r);
        assert_eq!(img.get_pixel(1, 0).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(0, 0).0, [110, 110, 110]);
    }
}
