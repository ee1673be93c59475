//! The Vulkan loader's window-system code (Mesa's Wayland WSI) prints
//! `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on stderr when
//! that variable is unset or names no directory, which a newcomer reads as a failure
//! although nothing failed. Before any wgpu call, point it at a private directory.

/// Sets `XDG_RUNTIME_DIR` to a private folder in the temp directory (mode 0700) when
/// it is unset or not a directory. Call at program start, before any thread exists.
pub fn ensure_xdg_runtime_dir() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR")
        .map(|p| !p.is_empty() && std::path::Path::new(&p).is_dir())
        .unwrap_or(false);
    if valid {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("accel-vis-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
    }
    // Single-threaded here (called first thing in main), so setting it is sound.
    std::env::set_var("XDG_RUNTIME_DIR", &dir);
}
