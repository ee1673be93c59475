//! Values of the command line shared by several subcommands (`--size WxH`), in a file of
//! their own so that the subcommands' modules need not import the CLI that calls them.

use anyhow::{bail, Context, Result};

pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size '{s}': expected WxH, e.g. 1920x1080"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("--size '{s}': bad width"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("--size '{s}': bad height"))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        bail!("--size '{s}': width and height must be 1..16384");
    }
    Ok((w, h))
}
