//! `bench build --structures`: Embree's row then exactly the rows asked for, in JSON,
//! timed after a warm-up build unless `--cold`; an unknown name is refused with the list
//! of known ones.

use std::process::Command;

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .expect("run bench")
}

#[test]
fn build_rows_are_embree_then_the_ones_asked_for() {
    let out = bench(&[
        "build",
        "--scene",
        "sphere:2000",
        "--structures",
        "kdtree,bvh:fast,",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["structure"].as_str().unwrap())
        .collect();
    // the table's own order (the structure list), not the order asked in; the empty
    // name of the trailing comma ignored
    assert_eq!(names, ["embree", "kdtree", "bvh:fast"]);
    for r in &v["rows"].as_array().unwrap()[1..] {
        assert_eq!(r["validate"], "ok", "{}", r["structure"]);
        assert!(r["build_ms"].as_f64().unwrap() > 0.0);
    }
    // timed after a warm-up build by default; `--cold` times the first, of the same trees
    assert_eq!(v["warm_up_build"], true);
    let cold = bench(&[
        "build",
        "--scene",
        "sphere:2000",
        "--structures",
        "kdtree,bvh:fast",
        "--json",
        "--cold",
    ]);
    assert!(cold.status.success());
    let c: serde_json::Value = serde_json::from_slice(&cold.stdout).unwrap();
    assert_eq!(c["warm_up_build"], false);
    let trees = |v: &serde_json::Value| -> Vec<(serde_json::Value, serde_json::Value)> {
        let rows = v["rows"].as_array().unwrap();
        rows.iter()
            .map(|r| (r["nodes"].clone(), r["sah"].clone()))
            .collect()
    };
    assert_eq!(trees(&v), trees(&c));
}

#[test]
fn unknown_structure_is_refused_with_the_known_names() {
    let out = bench(&[
        "build",
        "--scene",
        "sphere:2000",
        "--structures",
        "bvh:fastest",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown structure 'bvh:fastest'"), "{err}");
    assert!(err.contains("bvh:fast") && err.contains("kdtree"), "{err}");
    let help = bench(&["build", "--structures", "help"]);
    assert!(help.status.success());
    let list = String::from_utf8(help.stdout).unwrap();
    assert!(list.lines().any(|l| l == "bvh-gpubuild"), "{list}");
}
