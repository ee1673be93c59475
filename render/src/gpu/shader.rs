//! WGSL assembly: the shared `shaders/common.wgsl` is prepended to each kernel, and
//! sizes known only at pipeline creation (stack depths) are written into `const`
//! declarations of the source.

use anyhow::{bail, Result};

/// Structs, ray generation, ray/box and ray/triangle tests, node decoding and hit
/// order shared by every kernel.
pub const COMMON: &str = include_str!("shaders/common.wgsl");

/// One WGSL module from its parts, in order (put [`COMMON`] first).
pub fn shader_source(parts: &[&str]) -> String {
    let mut s = String::with_capacity(parts.iter().map(|p| p.len() + 1).sum());
    for p in parts {
        s.push_str(p);
        s.push('\n');
    }
    s
}

/// Replaces the value of the module-scope declaration `const NAME: u32 = ...;` (which
/// must appear exactly once) by `value`.
pub fn set_u32_const(src: &str, name: &str, value: u32) -> Result<String> {
    set_const(src, name, "u32", &format!("{value}u"))
}

/// Replaces the value of `const NAME: f32 = ...;` (exactly once) by `value`, written
/// in Rust's shortest round-trip form, so the WGSL constant has the same bits.
pub fn set_f32_const(src: &str, name: &str, value: f32) -> Result<String> {
    if !value.is_finite() {
        bail!("WGSL constant `{name}` cannot be {value}");
    }
    set_const(src, name, "f32", &format!("{value:?}f"))
}

fn set_const(src: &str, name: &str, ty: &str, literal: &str) -> Result<String> {
    let decl = format!("const {name}: {ty} = ");
    let mut found = src.match_indices(&decl);
    let Some((at, _)) = found.next() else {
        bail!("WGSL source has no `{decl}...;` to set")
    };
    if found.next().is_some() {
        bail!("WGSL source declares `{name}` more than once");
    }
    let start = at + decl.len();
    let Some(len) = src[start..].find(';') else {
        bail!("WGSL declaration of `{name}` has no `;`")
    };
    Ok(format!(
        "{}{}{}",
        &src[..start],
        literal,
        &src[start + len..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_a_const_once() {
        let s = "const A: u32 = 64u;\nconst AB: u32 = 1u;\n";
        assert_eq!(
            set_u32_const(s, "A", 7).unwrap(),
            "const A: u32 = 7u;\nconst AB: u32 = 1u;\n"
        );
        assert!(set_u32_const(s, "C", 7).is_err());
        assert!(set_u32_const("const A: u32 = 1u; const A: u32 = 2u;", "A", 3).is_err());
        assert_eq!(
            set_f32_const("const F: f32 = 1.0;", "F", 1.0 + 1.0 / 131072.0).unwrap(),
            "const F: f32 = 1.0000076f;"
        );
        assert!(set_f32_const("const F: f32 = 1.0;", "F", f32::INFINITY).is_err());
        assert!(set_f32_const(s, "A", 1.0).is_err());
    }
}
