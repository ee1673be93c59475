//! A row's status when its method did not give figures: "not run: <reason>" when a GPU
//! kernel stopped early (`render::gpu::status`: a loop cut short by the adapter, a stack
//! or queue overflow), "failed: <error>" for anything else. A row that did not run keeps
//! what describes it and its structure, and no time, error counts or notes.

use super::results::Row;

/// Sets `r`'s status from `e`; a "not run" row loses every measured figure.
pub fn set_failed(r: &mut Row, e: &anyhow::Error) {
    let status = render::gpu::status::status_of(e);
    if is_not_run(&status) {
        let r0 = std::mem::take(r);
        *r = Row {
            scene: r0.scene,
            scene_label: r0.scene_label,
            triangles: r0.triangles,
            view: r0.view,
            width: r0.width,
            height: r0.height,
            method: r0.method,
            family: r0.family,
            gpu: r0.gpu,
            reps: r0.reps,
            plan: r0.plan,
            build_ms: r0.build_ms,
            upload_ms: r0.upload_ms,
            structure_bytes: r0.structure_bytes,
            nodes: r0.nodes,
            max_leaf_depth: r0.max_leaf_depth,
            sah_cost: r0.sah_cost,
            // (no notes: they were taken before the render, with the counts of the run before)
            ..Default::default()
        };
    }
    r.status = status;
}

/// True for the status of a row that did not run (see [`set_failed`]).
pub fn is_not_run(status: &str) -> bool {
    status.starts_with("not run")
}

#[cfg(test)]
mod tests {
    use super::*;
    use render::gpu::status::{KernelStopped, Stop};

    #[test]
    fn kernel_stops_are_not_run_and_keep_no_figures() {
        let mut r = Row {
            method: "gpu-cast:brute".into(),
            view: "base".into(),
            render_median_ms: 5.0,
            errors: 2509,
            coverage: 0.2,
            build_ms: 1.0,
            ..Default::default()
        };
        let e = anyhow::Error::new(KernelStopped {
            method: "gpu-cast:brute".into(),
            adapter: "llvmpipe (LLVM 15.0.6, 256 bits)".into(),
            stop: Stop::LoopCut,
            count: 3,
            unit: "pixels",
            what: "brute force needed more".into(),
            fix: "use a structure".into(),
        });
        set_failed(&mut r, &e);
        assert!(
            r.status.starts_with("not run: gpu-cast:brute: 3 pixels"),
            "{}",
            r.status
        );
        assert!(is_not_run(&r.status));
        assert_eq!((r.render_median_ms, r.errors, r.coverage), (0.0, 0, 0.0));
        assert_eq!(
            (r.method.as_str(), r.view.as_str(), r.build_ms),
            ("gpu-cast:brute", "base", 1.0)
        );

        let mut f = Row {
            errors: 4,
            ..Default::default()
        };
        set_failed(&mut f, &anyhow::anyhow!("boom"));
        assert_eq!(f.status, "failed: boom");
        assert!(!is_not_run(&f.status));
    }
}
