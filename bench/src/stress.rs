//! `bench stress`: every stress case (`render::stress`) for every method, as a table on
//! stdout (or JSON), and `stress.json` + `STRESS.md` in the output folder. The tables
//! are `report::stress_tables` (the report shows the same ones).

use crate::report::row_status::RowStatus;
use crate::report::stress_tables::{breaks, table};
use anyhow::{bail, Context, Result};
use render::stress;
use render::Method;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Clone)]
pub struct StressArgs {
    /// Image size WxH (some cameras use the next odd size with an exact centre ray).
    #[arg(long, default_value = "160x120")]
    pub size: String,
    /// Comma-separated case names (default: all; see the table for the names).
    #[arg(long)]
    pub cases: Option<String>,
    /// Comma-separated method names (default: every registered method).
    #[arg(long)]
    pub methods: Option<String>,
    /// Print the rows as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Output folder for stress.json and STRESS.md.
    #[arg(long, default_value = "reports/stress-latest")]
    pub out: PathBuf,
    /// See every case from this one view instead of its own cameras: base, zoom50, or a view of --cameras.
    #[arg(long)]
    pub view: Option<String>,
    /// A camera placed by hand replaces every case's own cameras (leaks are then not counted: the view may see the background).
    #[command(flatten)]
    pub cam: crate::camera_flags::CameraFlags,
}

pub fn run(args: &StressArgs) -> Result<()> {
    let (w, h) = crate::args::parse_size(&args.size)?;
    let methods: Vec<Method> = match &args.methods {
        Some(list) => list
            .split(',')
            .map(|m| Method::parse(m.trim()))
            .collect::<Result<_>>()?,
        None => Method::all(),
    };
    let names: Vec<String> = match &args.cases {
        Some(list) => {
            let known = stress::case_names();
            let v: Vec<String> = list.split(',').map(|c| c.trim().to_string()).collect();
            for c in &v {
                if !known.contains(&c.as_str()) {
                    bail!(
                        "unknown stress case '{c}'; the cases are: {}",
                        known.join(", ")
                    );
                }
            }
            v
        }
        None => stress::case_names().into_iter().map(String::from).collect(),
    };
    let req = args.cam.request(args.view.clone());
    // The one camera that replaces each case's own, when one was asked for.
    let replace = if args.view.is_some() || req.free_view()?.is_some() {
        Some(req.select("stress")?)
    } else {
        None
    };
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for name in &names {
        let Some(mut case) = stress::build_case(name, w, h) else {
            eprintln!("{name}: not available here (assets folder not found), skipped");
            continue;
        };
        if let Some(v) = &replace {
            case.cameras = vec![v.camera(&case.scene, w, h)];
            case.closed_inside = false;
            case.notes = format!(
                "{} (seen from the view '{}' instead of its own cameras)",
                case.notes, v.name
            );
        }
        eprintln!(
            "{}: {} triangles, {} camera(s){}",
            case.name,
            case.scene.triangle_count(),
            case.cameras.len(),
            if case.closed_inside {
                ", every ray must hit"
            } else {
                ""
            }
        );
        notes.push((
            case.name.clone(),
            case.scene.triangle_count(),
            case.cameras.len(),
            case.closed_inside,
            case.notes.clone(),
        ));
        rows.extend(stress::run_case(&case, &methods));
    }
    let md_table = table(&rows);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{md_table}");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let json = serde_json::json!({
        "width": w, "height": h, "seed": stress::SEED,
        "tie_rel_t": render::hitbuffer::TIE_REL_T, "tie_edge_bary": render::hitbuffer::TIE_EDGE_BARY,
        "cases": notes.iter().map(|(n, t, c, ci, no)| serde_json::json!({
            "name": n, "triangles": t, "cameras": c, "closed_inside": ci, "notes": no})).collect::<Vec<_>>(),
        "rows": rows,
    });
    let jp = args.out.join("stress.json");
    std::fs::write(&jp, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("{}: cannot write", jp.display()))?;
    let mut md = String::new();
    let _ = writeln!(md, "# Stress cases\n\nImage {w}x{h} per camera; figures summed over each case's cameras. References: the f64 brute-force caster (`cpu-cast:brute-f64`) and Embree (robust flag). Ties and errors as in `render::hitbuffer::compare`; *leaks* are misses in cases where every ray must hit; *max rel err* is the largest `|t - t_f64| / t_f64` where both hit; *ms* is one render per camera, wall clock, after a cold prepare.\n");
    md.push_str("## Cases\n\n| case | triangles | cameras | every ray hits | what |\n|---|---:|---:|---|---|\n");
    for (n, t, c, ci, no) in &notes {
        let _ = writeln!(
            md,
            "| {n} | {t} | {c} | {} | {no} |",
            if *ci { "yes" } else { "no" }
        );
    }
    md.push_str("\n## What breaks\n\n");
    md.push_str(&breaks(&rows));
    md.push_str("\n## Results\n\n");
    md.push_str(&md_table);
    let mp = args.out.join("STRESS.md");
    std::fs::write(&mp, md).with_context(|| format!("{}: cannot write", mp.display()))?;
    let failed = rows
        .iter()
        .filter(|r| !r.ok() && !RowStatus::parse(&r.status).is_skipped())
        .count();
    eprintln!(
        "{} rows, {} failed; wrote {} and {}",
        rows.len(),
        failed,
        jp.display(),
        mp.display()
    );
    Ok(())
}
