//! Validation per ray: the ray-buffer twin of [`crate::hitbuffer::compare`].
//!
//! - *Closest hit*: the per-pixel comparison of `compare` over rays (same triangle,
//!   depth and edge ties, errors, cracks at edges), with self-intersections counted
//!   apart: a ray whose hit is the triangle its origin lies on is a self-intersection
//!   of the method (or of the reference), not in the other counts.
//! - *Any hit*: the same hit/miss as the reference. Where the two disagree, the closest
//!   hit of the side that hit (when given) says why: grazing an edge (`edge_ties`), at
//!   the end of the range within `TIE_REL_T` (`range_ties`), on the ray's own triangle
//!   (a self-intersection), or none of these (an error).

use crate::hitbuffer::{compare, min_bary, Comparison, HitBuffer, TIE_EDGE_BARY, TIE_REL_T};
use crate::rays::{Occlusion, Traced};
use crate::renderer::Renderer;
use crate::workload::WorkloadRays;
use accel::intersect::Query;
use anyhow::{bail, Result};
use serde::Serialize;

/// Any-hit agreement (see the module comment).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct OcclusionComparison {
    pub rays: usize,
    /// Same hit/miss.
    pub same: usize,
    pub reference_hits: usize,
    pub method_hits: usize,
    /// Disagreements where the hitting side's closest hit grazes its triangle's edge.
    pub edge_ties: usize,
    /// Disagreements where the hitting side's closest hit lies within `TIE_REL_T` of
    /// the ray's `t_max`.
    pub range_ties: usize,
    /// Every other disagreement (self-intersections excluded).
    pub errors: usize,
    /// The part of `errors` where the method hit and the reference did not.
    pub errors_hit_vs_miss: usize,
    /// Up to 8 ray indices of errors.
    pub first_errors: Vec<usize>,
}

/// The result of validating one workload's rays (Serialize, for the report).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct RayComparison {
    pub workload: String,
    pub query: String,
    /// Rays traced.
    pub rays: usize,
    /// Closest-hit workloads: `compare` over the rays without self-intersections
    /// (`first_errors` holds `(ray index, 0)`).
    pub closest: Option<Comparison>,
    /// Any-hit workloads.
    pub any: Option<OcclusionComparison>,
    /// Rays whose closest hit, by the method, is their own origin triangle (known for
    /// any-hit workloads only when the method's closest hits were given).
    pub self_intersections: usize,
    /// The same by the reference.
    pub reference_self_intersections: usize,
}

impl RayComparison {
    /// Errors, ties and self-intersections excluded.
    pub fn errors(&self) -> usize {
        self.closest.as_ref().map_or(0, |c| c.errors) + self.any.as_ref().map_or(0, |a| a.errors)
    }
    /// Errors that are not cracks at edges of a non-watertight test (`errors_at_edges`).
    pub fn errors_beyond_cracks(&self) -> usize {
        self.closest
            .as_ref()
            .map_or(0, |c| c.errors - c.errors_at_edges)
            + self.any.as_ref().map_or(0, |a| a.errors)
    }
    /// One line for the CLI.
    pub fn summary(&self) -> String {
        let mut s = format!("{} {} rays ({})", self.rays, self.workload, self.query);
        if let Some(c) = &self.closest {
            s += &format!(
                ": {} same, {} ties ({} depth, {} edge), {} errors ({} hit/miss, {} at edges), max rel t err {:.3e}",
                c.same, c.ties(), c.depth_ties, c.edge_ties, c.errors, c.errors_hit_vs_miss,
                c.errors_at_edges, c.max_rel_t_err
            );
        }
        if let Some(a) = &self.any {
            s += &format!(
                ": {} same ({} hit in the reference, {} by the method), {} edge ties, {} range ties, {} errors ({} hit vs miss)",
                a.same, a.reference_hits, a.method_hits, a.edge_ties, a.range_ties, a.errors,
                a.errors_hit_vs_miss
            );
        }
        s + &format!(
            "; self-intersections: {} (reference {})",
            self.self_intersections, self.reference_self_intersections
        )
    }
}

fn self_hit(hb: &HitBuffer, origin: &[u32], i: usize) -> bool {
    origin[i] != HitBuffer::NONE && hb.prim[i] == origin[i]
}

fn check_len(w: &WorkloadRays, n: usize, what: &str) -> Result<()> {
    if n != w.len() {
        bail!(
            "{} workload: {what} holds {n} rays, the workload {}",
            w.workload.name(),
            w.len()
        );
    }
    Ok(())
}

/// Closest hits `a` of the workload's rays against the reference's.
pub fn compare_closest(
    w: &WorkloadRays,
    a: &HitBuffer,
    reference: &HitBuffer,
) -> Result<RayComparison> {
    check_len(w, a.len(), "the method's result")?;
    check_len(w, reference.len(), "the reference's result")?;
    let mut out = RayComparison {
        workload: w.workload.name().into(),
        query: Query::Closest.name().into(),
        rays: w.len(),
        ..Default::default()
    };
    let mut keep = Vec::with_capacity(w.len());
    for i in 0..w.len() {
        let (sa, sr) = (
            self_hit(a, &w.origin_prim, i),
            self_hit(reference, &w.origin_prim, i),
        );
        out.self_intersections += sa as usize;
        out.reference_self_intersections += sr as usize;
        if !(sa || sr) {
            keep.push(i);
        }
    }
    let pick = |hb: &HitBuffer| {
        let mut s = HitBuffer::new(keep.len() as u32, 1);
        for (j, &i) in keep.iter().enumerate() {
            s.prim[j] = hb.prim[i];
            s.t[j] = hb.t[i];
            s.u[j] = hb.u[i];
            s.v[j] = hb.v[i];
        }
        s
    };
    let mut c = compare(&pick(a), &pick(reference));
    for e in &mut c.first_errors {
        *e = (keep[e.0 as usize] as u32, 0);
    }
    out.closest = Some(c);
    Ok(out)
}

/// Any-hit bits `a` against the reference's; `a_closest` and `ref_closest` (closest
/// hits of the same rays by the method and the reference, optional) classify the
/// disagreements and count self-intersections.
pub fn compare_any(
    w: &WorkloadRays,
    a: &Occlusion,
    reference: &Occlusion,
    a_closest: Option<&HitBuffer>,
    ref_closest: Option<&HitBuffer>,
) -> Result<RayComparison> {
    check_len(w, a.len(), "the method's result")?;
    check_len(w, reference.len(), "the reference's result")?;
    for hb in [a_closest, ref_closest].into_iter().flatten() {
        check_len(w, hb.len(), "a closest-hit result")?;
    }
    let mut out = RayComparison {
        workload: w.workload.name().into(),
        query: Query::Any.name().into(),
        rays: w.len(),
        ..Default::default()
    };
    let mut c = OcclusionComparison {
        rays: w.len(),
        ..Default::default()
    };
    for i in 0..w.len() {
        let (ha, hr) = (a.get(i), reference.get(i));
        c.method_hits += ha as usize;
        c.reference_hits += hr as usize;
        let sa = a_closest.is_some_and(|hb| self_hit(hb, &w.origin_prim, i));
        let sr = ref_closest.is_some_and(|hb| self_hit(hb, &w.origin_prim, i));
        out.self_intersections += sa as usize;
        out.reference_self_intersections += sr as usize;
        if ha == hr {
            c.same += 1;
            continue;
        }
        if sa || sr {
            continue;
        }
        let hitting = if ha { a_closest } else { ref_closest };
        let t_max = w.rays.rays[i].t_max;
        match hitting.filter(|hb| hb.prim[i] != HitBuffer::NONE) {
            Some(hb) if min_bary(hb.u[i], hb.v[i]) <= TIE_EDGE_BARY => c.edge_ties += 1,
            Some(hb) if (hb.t[i] - t_max).abs() <= TIE_REL_T * t_max => c.range_ties += 1,
            _ => {
                c.errors += 1;
                c.errors_hit_vs_miss += ha as usize;
                if c.first_errors.len() < 8 {
                    c.first_errors.push(i);
                }
            }
        }
    }
    out.any = Some(c);
    Ok(out)
}

/// A reference's answer for one workload, traced once and compared against many
/// methods: its result for the workload's query and, for any-hit workloads, its
/// closest hits of the same rays.
pub struct Reference {
    pub traced: Traced,
    pub closest: Option<HitBuffer>,
}

impl Reference {
    pub fn trace(reference: &mut dyn Renderer, w: &WorkloadRays) -> Result<Reference> {
        let traced = reference.trace(&w.rays, w.query)?;
        let closest = match w.query {
            Query::Any => Some(reference.trace(&w.rays, Query::Closest)?.closest()?),
            Query::Closest => None,
        };
        Ok(Reference { traced, closest })
    }
}

/// A method's answer (traced as a [`Reference`] is) against a reference's: the
/// comparison of [`validate_with`], for a method compared with several references
/// (Embree and the f64 oracle) from one trace.
pub fn compare_answers(
    w: &WorkloadRays,
    method: &Reference,
    reference: &Reference,
) -> Result<RayComparison> {
    Ok(match (&method.traced, &reference.traced) {
        (Traced::Closest(a), Traced::Closest(r)) => compare_closest(w, a, r)?,
        (Traced::Any(a), Traced::Any(r)) => {
            compare_any(w, a, r, method.closest.as_ref(), reference.closest.as_ref())?
        }
        _ => bail!("the method and the reference answered different queries"),
    })
}

/// Traces the workload with `method` and compares it with the reference's answer. For
/// any-hit workloads the method also traces the rays' closest hits (to classify
/// disagreements and count self-intersections). Returns the method's own answer too.
pub fn validate_with(
    method: &mut dyn Renderer,
    reference: &Reference,
    w: &WorkloadRays,
) -> Result<(RayComparison, Reference)> {
    let got = Reference::trace(method, w)?;
    let c = compare_answers(w, &got, reference)?;
    Ok((c, got))
}

/// [`validate_with`] with the reference traced here.
pub fn validate(
    method: &mut dyn Renderer,
    reference: &mut dyn Renderer,
    w: &WorkloadRays,
) -> Result<(RayComparison, Reference)> {
    validate_with(method, &Reference::trace(reference, w)?, w)
}
