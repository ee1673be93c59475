//! What the timing examples share: reading `--name value` pairs and flags from the
//! command line, and `--size WxH` through the `bench` program's own parser.

// each example uses its own subset
#![allow(dead_code)]

/// The `bench` program's allocator; each example's `main` calls
/// `common::allocator::keep_freed_memory()` first, as `bench` does.
#[path = "../../src/allocator.rs"]
pub mod allocator;

#[path = "../../src/args.rs"]
mod size_arg;

use anyhow::{Context, Result};
use std::str::FromStr;

/// The seed of the timing examples' workload rays: the same rays in every run and in
/// every example (`cpu_trace_ab`, `kd_build_time --trace`).
pub const TRACE_SEED: u64 = 1592590355;

/// Times each method of `methods` (ids) over `rays` in interleaved chunks of `chunk`
/// rays: every method traces a chunk `passes` times before any method traces the next,
/// so a load change on a shared machine hits them alike. A method's figure is the sum
/// over chunks of its median pass, in seconds, returned indexed by method id (0 for ids
/// not listed); `keep(id, output)` receives the last pass's output of every chunk, in
/// order.
pub fn interleaved_chunks<R, T>(
    rays: &[R],
    chunk: usize,
    passes: usize,
    methods: &[usize],
    mut trace: impl FnMut(usize, &[R]) -> T,
    mut keep: impl FnMut(usize, T),
) -> Vec<f64> {
    let mut secs = vec![0.0f64; methods.iter().max().map_or(0, |&m| m + 1)];
    let mut samples = vec![0.0f64; passes];
    for c in rays.chunks(chunk.max(1)) {
        for &m in methods {
            let mut out = None;
            for s in samples.iter_mut() {
                let t0 = std::time::Instant::now();
                let o = trace(m, c);
                *s = t0.elapsed().as_secs_f64();
                out = Some(std::hint::black_box(o));
            }
            secs[m] += median(&samples);
            if let Some(o) = out {
                keep(m, o);
            }
        }
    }
    secs
}

/// The middle value of `v` (the upper one of an even count; NaN for none).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The process's CPU time (user and system, seconds) and minor page faults so far,
/// from `/proc/self/stat` (Linux; `None` elsewhere). The difference over a build says
/// how busy its threads were (CPU time over wall time; an upper bound, since rayon's idle
/// workers spin a little before they sleep) and how much of it the kernel took (page
/// faults, memory mapping), which a 16-thread slowdown needs told apart.
#[derive(Clone, Copy, Debug)]
pub struct ProcTimes {
    pub user_s: f64,
    pub sys_s: f64,
    pub minor_faults: u64,
}

impl ProcTimes {
    pub fn now() -> Option<ProcTimes> {
        let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
        // fields after the command name, which is in parentheses and may hold spaces:
        // state is field 3, minflt 10, utime 14, stime 15 (clock ticks)
        let rest = &stat[stat.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        let num = |i: usize| f.get(i - 3)?.parse::<u64>().ok();
        // the kernel's USER_HZ, 100 on every Linux target Rust supports
        let tick = 0.01;
        Some(ProcTimes {
            user_s: num(14)? as f64 * tick,
            sys_s: num(15)? as f64 * tick,
            minor_faults: num(10)?,
        })
    }

    /// What `self` adds to `earlier`.
    pub fn since(&self, earlier: &ProcTimes) -> ProcTimes {
        ProcTimes {
            user_s: self.user_s - earlier.user_s,
            sys_s: self.sys_s - earlier.sys_s,
            minor_faults: self.minor_faults.saturating_sub(earlier.minor_faults),
        }
    }
}

/// The command line of an example.
pub struct Args(Vec<String>);

impl Args {
    pub fn from_env() -> Args {
        Args(std::env::args().collect())
    }
    /// The value after `name`, if `name` is given.
    pub fn value(&self, name: &str) -> Option<String> {
        self.0
            .iter()
            .position(|a| a == name)
            .and_then(|i| self.0.get(i + 1))
            .cloned()
    }
    /// Whether the flag `name` is given.
    pub fn flag(&self, name: &str) -> bool {
        self.0.iter().any(|a| a == name)
    }
    /// The value after `name` parsed as `T`, else `default`; an error names the flag.
    pub fn parsed<T: FromStr>(&self, name: &str, default: T) -> Result<T>
    where
        T::Err: std::error::Error + Send + Sync + 'static,
    {
        match self.value(name) {
            Some(s) => s.parse().with_context(|| format!("{name} {s}")),
            None => Ok(default),
        }
    }
    /// The comma-separated values after `name` parsed as `T`, else those of `default`; an
    /// error names the flag and the value.
    pub fn list<T: FromStr>(&self, name: &str, default: &str) -> Result<Vec<T>>
    where
        T::Err: std::error::Error + Send + Sync + 'static,
    {
        self.value(name)
            .unwrap_or_else(|| default.into())
            .split(',')
            .map(|s| s.parse().with_context(|| format!("{name}: {s:?}")))
            .collect()
    }
    /// `--workloads a,b,...` (`render::workload::Workload` names), else `default`.
    pub fn workloads(&self, default: &str) -> Result<Vec<render::workload::Workload>> {
        self.value("--workloads")
            .unwrap_or_else(|| default.into())
            .split(',')
            .map(render::workload::Workload::parse)
            .collect()
    }
    /// `--size WxH`, else `default` (the same checks as `bench --size`).
    pub fn size(&self, default: &str) -> Result<(u32, u32)> {
        self.size_of("--size", default)
    }
    /// An image size `WxH` given as `name`, else `default`.
    pub fn size_of(&self, name: &str, default: &str) -> Result<(u32, u32)> {
        size_arg::parse_size(&self.value(name).unwrap_or_else(|| default.into()))
            .with_context(|| name.to_string())
    }
}
