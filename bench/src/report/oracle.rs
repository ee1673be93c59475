//! The report's error figures against the truth: per scene, the f64 oracle renders each
//! view once (`cpu-cast:brute-f64` where triangles x pixels is within
//! `--max-brute-work`, else `cpu-cast:bvh-f64`, which returns the same bits), and every
//! row's HitBuffer is compared with it (`Row::oracle`). Embree's own row gets the same
//! figures: how far the usual reference is from the truth.

use super::results::{OracleFigures, Results, Row};
use crate::progress::Progress;
use anyhow::Result;
use render::{compare, Camera, HitBuffer, Method, Scene};
use std::fmt::Write;

/// The oracle's HitBuffer of each view of one scene.
pub struct OracleRefs {
    pub method: Method,
    pub views: Vec<HitBuffer>,
    /// The scene is a closed mesh: a miss where the oracle hits is a leak.
    pub closed: bool,
}

/// Which oracle a scene gets: brute force where its work is within `max_brute_work`
/// ray/triangle pairs per frame (0: always brute force), else the BVH form.
pub fn choose(triangles: usize, pixels: usize, max_brute_work: f64) -> Method {
    let work = triangles as f64 * pixels as f64;
    if max_brute_work <= 0.0 || work <= max_brute_work {
        Method::CpuCastBruteF64
    } else {
        Method::CpuCastBvhF64
    }
}

/// Renders the oracle for every view of `scene`, printing progress (at full size on a
/// small CPU this takes a while).
pub fn render_views(
    scene: &Scene,
    cams: &[(String, Camera)],
    closed: bool,
    max_brute_work: f64,
    pb: &Progress,
) -> Result<OracleRefs> {
    let pixels = cams
        .first()
        .map_or(0, |(_, c)| (c.width * c.height) as usize);
    let method = choose(scene.triangle_count(), pixels, max_brute_work);
    let t0 = std::time::Instant::now();
    let mut r = method.prepare(scene)?;
    let mut views = Vec::new();
    for (v, c) in cams {
        pb.set_message(format!("{} / oracle {} ({})", scene.name, method.name(), v));
        views.push(r.render(c)?);
    }
    let line = format!(
        "oracle {} on {}: {} views in {:.1} s",
        method.name(),
        scene.name,
        views.len(),
        t0.elapsed().as_secs_f64()
    );
    // Says why a scene takes a while (Progress prints it on a terminal and in a log).
    pb.println(line);
    Ok(OracleRefs {
        method,
        views,
        closed,
    })
}

impl OracleRefs {
    /// The figures of `hb` (view `i`) against the oracle.
    pub fn figures(&self, i: usize, hb: &HitBuffer) -> OracleFigures {
        let o = &self.views[i];
        let c = compare(hb, o);
        let leaks = self.closed.then(|| {
            (0..hb.len())
                .filter(|&k| hb.prim[k] == HitBuffer::NONE && o.prim[k] != HitBuffer::NONE)
                .count()
        });
        OracleFigures {
            oracle: self.method.name(),
            rays: c.pixels,
            errors: c.errors,
            errors_at_edges: c.errors_at_edges,
            errors_hit_vs_miss: c.errors_hit_vs_miss,
            depth_ties: c.depth_ties,
            edge_ties: c.edge_ties,
            max_rel_t_err: c.max_rel_t_err,
            rms_rel_t_err: c.rms_rel_t_err,
            leaks,
        }
    }
}

/// REPORT.md's section of the oracle figures, one table per scene (empty when no row
/// has them).
pub fn section(res: &Results) -> String {
    let mut o = String::new();
    let rows: Vec<&Row> = res.rows.iter().filter(|r| r.oracle.is_some()).collect();
    if rows.is_empty() {
        return o;
    }
    let _ = writeln!(
        o,
        "## Error against the f64 oracle\n\n\
Every row's HitBuffer compared with the truth: the f64 oracle (`cpu-cast:brute-f64`, or where triangles x pixels \
exceeds `--max-brute-work` the same oracle over a BVH, `cpu-cast:bvh-f64`, which returns the same bits; the *oracle* \
column says which). *Errors* as in the tables above (a different triangle at a different distance, or a hit against \
a miss); *cracks* are the errors where the oracle's hit grazes an edge of its triangle and the method went through to \
a farther triangle or to the background; *ties* are counted apart and are not errors. *Leaks* (closed meshes only): \
rays that miss where the oracle hits. Embree's row is how far the usual reference is from the truth.\n"
    );
    let mut scenes: Vec<&str> = Vec::new();
    for r in &rows {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    for s in scenes {
        let _ = writeln!(o, "### `{s}`\n");
        let _ = writeln!(
            o,
            "| method | view | oracle | errors | cracks | hit vs miss | errors per 10^6 rays | ties depth/edge | max rel t err | RMS rel t err | leaks |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for r in rows.iter().filter(|r| r.scene == s) {
            let f = r.oracle.as_ref().unwrap();
            let _ = writeln!(
                o,
                "| `{}` | {} | `{}` | {} | {} | {} | {:.2} | {}/{} | {:.2e} | {:.2e} | {} |",
                r.method,
                r.view,
                f.oracle,
                f.errors,
                f.errors_at_edges,
                f.errors_hit_vs_miss,
                f.errors_per_million(),
                f.depth_ties,
                f.edge_ties,
                f.max_rel_t_err,
                f.rms_rel_t_err,
                f.leaks.map_or("-".to_string(), |l| l.to_string())
            );
        }
        let _ = writeln!(o);
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brute_force_only_within_the_work_limit() {
        assert_eq!(choose(32, 1000, 3e8), Method::CpuCastBruteF64);
        assert_eq!(choose(100_000, 2_073_600, 3e8), Method::CpuCastBvhF64);
        assert_eq!(choose(100_000, 2_073_600, 0.0), Method::CpuCastBruteF64);
    }
}
