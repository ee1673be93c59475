//! What the timing examples share: reading `--name value` pairs and flags from the
//! command line, and `--size WxH` through the `bench` program's own parser.

// each example uses its own subset
#![allow(dead_code)]

#[path = "../../src/args.rs"]
mod size_arg;

use anyhow::{Context, Result};
use std::str::FromStr;

/// The middle value of `v` (the upper one of an even count; NaN for none).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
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
