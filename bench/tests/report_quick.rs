//! The report's smoke test (issue 6): `bench report --quick` writes every file, the
//! files parse, and REPORT.md's figures are the ones in results.json.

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
    let _ = std::fs::remove_dir_all(&out);
}
