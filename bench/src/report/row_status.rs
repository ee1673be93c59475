//! A row's status ([`RowStatus`]): `ok`, or why the row has no figures: "skipped:
//! <why>" (a limit on brute force), "not run: <reason>" when a GPU kernel stopped
//! early (`render::gpu::status`: a loop cut short by the adapter, a stack or queue
//! overflow), "failed: <error>" for anything else. A row that did not run keeps what
//! describes it and its structure, and no time, error counts or notes
//! (`Row::set_failed`). In
//! `results.json`, the CSV and the report the status is its rendered string.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// The status of a result row (report rows, their plan-off runs, workload rows).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum RowStatus {
    /// Not set yet (rendered as the empty string).
    #[default]
    Pending,
    /// The row has its figures: `ok`.
    Ok,
    /// Left out on purpose: `skipped: <why>`.
    Skipped(String),
    /// A GPU kernel stopped early: `not run: <reason>`.
    NotRun(String),
    /// Any other error: `failed: <error>`.
    Failed(String),
    /// A string of none of these forms (read from an older results file), kept as is.
    Other(String),
}

impl RowStatus {
    /// The status of a row whose method gave the error `e`: "not run" for a kernel
    /// stop ([`render::gpu::status::not_run_reason`]), else "failed".
    pub fn of_error(e: &anyhow::Error) -> RowStatus {
        match render::gpu::status::not_run_reason(e) {
            Some(r) => RowStatus::NotRun(r),
            None => RowStatus::Failed(format!("{e:#}")),
        }
    }

    /// The status a rendered string stands for (the inverse of `Display`).
    pub fn parse(s: &str) -> RowStatus {
        if s.is_empty() {
            RowStatus::Pending
        } else if s == "ok" {
            RowStatus::Ok
        } else if let Some(r) = s.strip_prefix("skipped: ") {
            RowStatus::Skipped(r.into())
        } else if let Some(r) = s.strip_prefix("not run: ") {
            RowStatus::NotRun(r.into())
        } else if let Some(r) = s.strip_prefix("failed: ") {
            RowStatus::Failed(r.into())
        } else {
            RowStatus::Other(s.into())
        }
    }

    pub fn is_ok(&self) -> bool {
        *self == RowStatus::Ok
    }

    pub fn is_skipped(&self) -> bool {
        matches!(self, RowStatus::Skipped(_))
    }

    pub fn is_not_run(&self) -> bool {
        matches!(self, RowStatus::NotRun(_))
    }

    /// The word before the reason: `ok`, `skipped`, `not run`, `failed` (the whole
    /// string up to its first `:` for [`RowStatus::Other`]).
    pub fn kind(&self) -> &str {
        match self {
            RowStatus::Pending => "",
            RowStatus::Ok => "ok",
            RowStatus::Skipped(_) => "skipped",
            RowStatus::NotRun(_) => "not run",
            RowStatus::Failed(_) => "failed",
            RowStatus::Other(s) => s.split(':').next().unwrap_or(""),
        }
    }
}

impl fmt::Display for RowStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowStatus::Pending => Ok(()),
            RowStatus::Ok => f.write_str("ok"),
            RowStatus::Skipped(r) => write!(f, "skipped: {r}"),
            RowStatus::NotRun(r) => write!(f, "not run: {r}"),
            RowStatus::Failed(r) => write!(f, "failed: {r}"),
            RowStatus::Other(s) => f.write_str(s),
        }
    }
}

impl Serialize for RowStatus {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for RowStatus {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<RowStatus, D::Error> {
        Ok(RowStatus::parse(&String::deserialize(d)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::results::Row;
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
        r.set_failed(&e);
        assert!(
            r.status
                .to_string()
                .starts_with("not run: gpu-cast:brute: 3 pixels"),
            "{}",
            r.status
        );
        assert!(r.status.is_not_run());
        assert_eq!(r.status.to_string(), render::gpu::status::status_of(&e));
        assert_eq!((r.render_median_ms, r.errors, r.coverage), (0.0, 0, 0.0));
        assert_eq!(
            (r.method.as_str(), r.view.as_str(), r.build_ms),
            ("gpu-cast:brute", "base", 1.0)
        );

        let mut f = Row {
            errors: 4,
            ..Default::default()
        };
        f.set_failed(&anyhow::anyhow!("boom"));
        assert_eq!(f.status, RowStatus::Failed("boom".into()));
        assert_eq!(f.status.to_string(), "failed: boom");
        assert!(!f.status.is_not_run());
    }

    /// Every string reads back as a status that renders it unchanged, and through JSON.
    #[test]
    fn statuses_render_the_strings_they_were_read_from() {
        for s in [
            "",
            "ok",
            "skipped: brute force would test 1.0e12 ray/triangle pairs",
            "not run: gpu-cast:brute: 3 pixels had their loops cut short",
            "failed: boom: with: colons",
            "error: a stress row",
            "skipped",
            "not run",
        ] {
            let st = RowStatus::parse(s);
            assert_eq!(st.to_string(), s);
            let json = serde_json::to_string(&st).unwrap();
            assert_eq!(json, serde_json::to_string(s).unwrap());
            assert_eq!(serde_json::from_str::<RowStatus>(&json).unwrap(), st);
        }
        assert!(RowStatus::parse("ok").is_ok());
        assert!(RowStatus::parse("skipped: x").is_skipped());
        assert_eq!(RowStatus::parse("not run: x").kind(), "not run");
    }
}
