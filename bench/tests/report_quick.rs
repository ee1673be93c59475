//! The report's smoke test (issue 6): `bench report --quick` writes every file, the
//! files parse, and REPORT.md's figures are the ones in results.json; the stage-plan
//! section (issue 8) has each row's plan-on and plan-off times, the same bits both ways,
//! and auto's picks with their regret.

use std::process::Command;

#[test]
fn quick_report_writes_files_that_parse() {
    let out = std::env::temp_dir().join(format!("accel-report-quick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args([
            "report",
            "--quick",
            "--scenes",
            "cornell,sphere:2000",
            "--sweep-max",
            "1000",
            "--plan",
            "both",
            "--out",
        ])
        .arg(&out)
        .status()
        .expect("run bench");
    assert!(status.success(), "bench report --quick failed");
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let rows = v["rows"].as_array().unwrap();
    let methods = Command::new(env!("CARGO_BIN_EXE_bench"))
        .arg("methods")
        .output()
        .unwrap();
    let n_methods = String::from_utf8(methods.stdout).unwrap().lines().count();
    assert_eq!(
        rows.len(),
        2 * 2 * n_methods,
        "one row per scene x view x method"
    );
    for r in rows {
        let status = r["status"].as_str().unwrap();
        assert!(
            status == "ok"
                || status.starts_with("skipped")
                || status.starts_with("failed: no GPU adapter"),
            "{}: {status}",
            r["method"]
        );
        if status == "ok" {
            assert!(
                r["render_median_ms"].as_f64().unwrap() > 0.0,
                "{}",
                r["method"]
            );
            assert_eq!(r["non_finite"].as_u64().unwrap(), 0, "{}", r["method"]);
            // Interleaved rounds (--quick: 2): one median per round, the row's figure
            // the median of them, and their spread.
            let rounds: Vec<f64> = r["round_medians_ms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert_eq!(rounds.len(), 2, "{}: {rounds:?}", r["method"]);
            let med = r["render_median_ms"].as_f64().unwrap();
            assert!(
                (med - 0.5 * (rounds[0] + rounds[1])).abs() <= 1e-9 * med,
                "{}: {med} is not the median of {rounds:?}",
                r["method"]
            );
            let spread = r["round_spread"].as_f64().unwrap();
            let hi = rounds[0].max(rounds[1]);
            let lo = rounds[0].min(rounds[1]);
            assert!((spread - hi / lo).abs() < 1e-9, "{}", r["method"]);
            assert!(!r["clock_check"].as_str().unwrap().is_empty());
        }
    }
    assert!(!v["sweep"].as_array().unwrap().is_empty());
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    let cols = csv.lines().next().unwrap().split(',').count();
    assert!(cols > 30);
    // Every `ok` row's median appears in REPORT.md as printed there.
    let md = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(md.contains("Table II") && md.contains("Table III"));
    for r in rows.iter().filter(|r| r["status"] == "ok") {
        let ms = format!("| {:.3} |", r["render_median_ms"].as_f64().unwrap());
        assert!(md.contains(&ms), "REPORT.md lacks {ms} of {}", r["method"]);
    }
    for plot in [
        "time_per_method.svg",
        "error_vs_time.svg",
        "scaling.svg",
        "build_vs_render.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("plots").join(plot)).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"), "{plot}");
    }
    assert!(out.join("images").join("cornell_base_embree.png").exists());

    // Error figures against the f64 oracle on every ok row, Embree's included; the
    // oracle's BVH form agrees with its brute-force form exactly.
    assert!(md.contains("## Error against the f64 oracle"));
    let mut points = std::collections::HashSet::new();
    for r in rows.iter().filter(|r| r["status"] == "ok") {
        let m = r["method"].as_str().unwrap();
        let o = &r["oracle"];
        let which = o["oracle"]
            .as_str()
            .unwrap_or_else(|| panic!("{m}: no oracle figures"));
        assert!(
            which == "cpu-cast:brute-f64" || which == "cpu-cast:bvh-f64",
            "{m}: {which}"
        );
        assert_eq!(o["rays"].as_u64(), Some(320 * 180), "{m}");
        if m.ends_with("-f64") {
            assert_eq!(o["errors"].as_u64(), Some(0), "{m}: {o}");
            assert_eq!(o["depth_ties"].as_u64(), Some(0), "{m}: {o}");
            assert_eq!(o["max_rel_t_err"].as_f64(), Some(0.0), "{m}: {o}");
        }
        points.insert((r["scene"].as_str().unwrap(), m));
    }
    // Every ok secondary workload row also has its errors against the f64 oracle (the
    // BVH form, tracing the same rays), Embree's rows included; each workload with such
    // rows gets a panel of its own.
    let mut wl_points = std::collections::HashSet::new();
    let workloads = v["workloads"].as_array().unwrap();
    for r in workloads
        .iter()
        .filter(|r| r["status"] == "ok" && r["workload"] != "primary")
    {
        let (w, m) = (
            r["workload"].as_str().unwrap(),
            r["method"].as_str().unwrap(),
        );
        let o = &r["oracle"];
        assert_eq!(o["oracle"], "cpu-cast:bvh-f64", "{w} {m}: {o}");
        assert!(o["errors"].as_u64().is_some(), "{w} {m}: {o}");
        wl_points.insert((w, r["scene"].as_str().unwrap(), m));
    }
    assert!(
        wl_points.iter().any(|p| p.2 == "embree"),
        "Embree's workload rows"
    );
    // error_vs_time.svg draws one point per scene and method of each panel: each has a
    // radius-1 dot.
    let svg = std::fs::read_to_string(out.join("plots").join("error_vs_time.svg")).unwrap();
    assert_eq!(
        svg.matches("r=\"1\"").count(),
        points.len() + wl_points.len(),
        "points in error_vs_time.svg"
    );
    let panels: std::collections::HashSet<&str> = wl_points.iter().map(|p| p.0).collect();
    for w in &panels {
        assert!(
            svg.contains(&format!("{w} rays: errors against the f64 oracle")),
            "a panel for {w}"
        );
    }
    assert_eq!(panels.len(), 4, "shadow, ao, diffuse and random panels");
    assert!(
        !svg.contains("1000000.0") && !svg.contains(">0.001<"),
        "tick labels as 10^k"
    );

    // The stage plan: one entry per scene and view, with the plan the renderers read
    // and auto's pick among the GPU and among the CPU methods.
    assert!(md.contains("## Stage plan"));
    let plans = v["plans"].as_array().unwrap();
    assert_eq!(plans.len(), 4, "one plan per scene x view");
    for p in plans {
        assert!(p["stage_plan"]["clip_needed"]["value"].is_boolean(), "{p}");
        let head = format!(
            "### {} / {}",
            p["scene"].as_str().unwrap(),
            p["view"].as_str().unwrap()
        );
        assert!(md.contains(&head), "REPORT.md lacks {head}");
        let autos = p["auto"].as_array().unwrap();
        assert_eq!(autos.len(), 2, "{p}");
        for a in autos {
            assert!(!a["pick"].as_str().unwrap().is_empty());
            for key in ["pick_ms", "best_ms"] {
                if let Some(x) = a[key].as_f64() {
                    let s = format!("| {x:.3} |");
                    assert!(md.contains(&s), "REPORT.md lacks {key} {s}");
                }
            }
            if let Some(x) = a["regret_pct"].as_f64() {
                assert!(
                    x >= 0.0,
                    "regret against the fastest measured is never negative: {a}"
                );
                let s = format!("| {x:.1}% |");
                assert!(md.contains(&s), "REPORT.md lacks the regret {s}");
            }
        }
    }
    // Every ok row ran with the plan on, says what it left out, and ran again with the
    // plan off: the same HitBuffer bits, and its time printed in REPORT.md.
    let mut left_out = 0;
    for r in rows.iter().filter(|r| r["status"] == "ok") {
        let m = r["method"].as_str().unwrap();
        assert_eq!(r["plan"], "on", "{m}");
        let used = &r["plan_use"];
        assert_eq!(used["plan_on"], true, "{m}: {used}");
        left_out += used["skipped"].as_array().unwrap().len();
        let off = &r["plan_off"];
        if m == "embree" || m == "cpu-cast:brute-f64" || m == "cpu-cast:bvh-f64" {
            assert!(
                off.is_null(),
                "{m}: the references are not run again plan off"
            );
            continue;
        }
        assert_eq!(off["status"], "ok", "{m}: {off}");
        assert_eq!(
            off["differing_pixels"].as_u64(),
            Some(0),
            "{m} {} {}: plan on and off differ",
            r["scene"],
            r["view"]
        );
        let ms = format!("| {:.3} |", off["render_median_ms"].as_f64().unwrap());
        assert!(md.contains(&ms), "REPORT.md lacks the plan-off {ms} of {m}");
    }
    assert!(left_out > 0, "the plan left nothing out anywhere");
    let _ = std::fs::remove_dir_all(&out);
}
