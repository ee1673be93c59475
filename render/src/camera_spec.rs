//! Cameras a user places: `--eye/--target/--up/--fov`, and camera files (JSON lists of
//! named views), checked before anything renders. The built-in views `base` and
//! `zoom50` ([`View`], the seed's framings of the bounding sphere) stay exactly as
//! [`crate::camera_for`] makes them; a file may name them to include them.
//!
//! A camera file is either a list of views or an object with a `views` list (and
//! optional `scene` and `notes` strings):
//!
//! ```json
//! [ {"name": "base"},
//!   {"name": "courtyard", "eye": [0, 1.7, 0], "target": [30, 5, 30], "up": [0, 1, 0], "fov_deg": 70} ]
//! ```
//!
//! `up` defaults to +y and `fov_deg` (vertical) to 45. Refused, with the file (or flag)
//! and the view named: eye equal to target, `up` zero or parallel to the view
//! direction, `fov_deg` outside (0, 180), a non-finite number, a missing `eye` or
//! `target`, an unknown field, a duplicate name, malformed JSON.

use crate::camera::{Camera, View, DEFAULT_FOV_Y_DEG};
use crate::scene::Scene;
use glam::Vec3;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// An invalid camera: where it came from (file, flag) and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {msg}")]
pub struct CameraError {
    pub origin: String,
    pub msg: String,
}

fn bad(origin: &str, msg: impl Into<String>) -> CameraError {
    CameraError {
        origin: origin.into(),
        msg: msg.into(),
    }
}

/// A pinhole camera given by eye, target, up and vertical field of view (degrees),
/// checked by [`FreeCamera::new`]. Near and far planes come from the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeCamera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub fov_deg: f32,
}

impl FreeCamera {
    /// The camera, or why it cannot be one (`Err(message)`).
    pub fn new(eye: Vec3, target: Vec3, up: Vec3, fov_deg: f32) -> Result<FreeCamera, String> {
        for (what, v) in [("eye", eye), ("target", target), ("up", up)] {
            if !v.is_finite() {
                return Err(format!("{what} ({}, {}, {}) is not finite", v.x, v.y, v.z));
            }
        }
        if !fov_deg.is_finite() || fov_deg <= 0.0 || fov_deg >= 180.0 {
            return Err(format!(
                "fov {fov_deg} degrees is outside (0, 180) (vertical field of view)"
            ));
        }
        let d = target - eye;
        if d.length_squared() <= 0.0 {
            return Err(format!(
                "eye and target are the same point ({}, {}, {})",
                eye.x, eye.y, eye.z
            ));
        }
        let f = d.normalize();
        if up == Vec3::ZERO || f.cross(up.normalize()).length() < 1e-6 {
            return Err(format!(
                "up ({}, {}, {}) is zero or parallel to the view direction ({:.4}, {:.4}, {:.4})",
                up.x, up.y, up.z, f.x, f.y, f.z
            ));
        }
        Ok(FreeCamera {
            eye,
            target,
            up,
            fov_deg,
        })
    }

    /// The camera for an image of `width x height` in `scene`: the far plane beyond
    /// the scene's bounding sphere, the near plane at a thousandth of its radius
    /// (closer for an eye inside the scene than `base`'s hundredth) or halfway to the
    /// sphere when the eye is outside it.
    pub fn camera(&self, scene: &Scene, width: u32, height: u32) -> Camera {
        let (c, r) = scene.bounding_sphere();
        let d = (self.eye - c).length();
        let near = (1e-3 * r).max(0.5 * (d - r)).max(f32::MIN_POSITIVE);
        let far = (d + r) * 1.01 + near;
        Camera::look_at_up(
            self.eye,
            self.target,
            self.up,
            self.fov_deg,
            width,
            height,
            near,
            far,
        )
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViewKind {
    /// `base` or `zoom50`, made by [`crate::camera_for`] (bit-identical to before).
    Builtin(View),
    Free(FreeCamera),
}

/// A view with its name (report rows and file names use the name).
#[derive(Clone, Debug, PartialEq)]
pub struct NamedView {
    pub name: String,
    pub kind: ViewKind,
}

impl NamedView {
    pub fn builtin(v: View) -> NamedView {
        NamedView {
            name: v.name().into(),
            kind: ViewKind::Builtin(v),
        }
    }

    pub fn camera(&self, scene: &Scene, width: u32, height: u32) -> Camera {
        match &self.kind {
            ViewKind::Builtin(v) => crate::camera_for(scene, *v, width, height),
            ViewKind::Free(f) => f.camera(scene, width, height),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ViewEntry {
    name: String,
    eye: Option<[f32; 3]>,
    target: Option<[f32; 3]>,
    up: Option<[f32; 3]>,
    fov_deg: Option<f32>,
    #[serde(default)]
    #[allow(dead_code)]
    notes: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum FileBody {
    List(Vec<ViewEntry>),
    Object {
        views: Vec<ViewEntry>,
        #[serde(default)]
        #[allow(dead_code)]
        scene: Option<String>,
        #[serde(default)]
        #[allow(dead_code)]
        notes: Option<String>,
    },
}

/// Parses a camera file's text; `origin` (the path) names it in errors.
pub fn parse_camera_json(text: &str, origin: &str) -> Result<Vec<NamedView>, CameraError> {
    // Parsed twice on failure: untagged enums hide serde's position and reason, so the
    // error comes from the shape the file most likely meant.
    let body: FileBody = match serde_json::from_str(text) {
        Ok(b) => b,
        Err(_) => {
            let e = if text.trim_start().starts_with('[') {
                serde_json::from_str::<Vec<ViewEntry>>(text).err()
            } else {
                #[derive(Deserialize)]
                #[allow(dead_code)]
                struct Obj {
                    views: Vec<ViewEntry>,
                    scene: Option<String>,
                    notes: Option<String>,
                }
                serde_json::from_str::<Obj>(text).err()
            };
            let why = e.map_or("not a list of views".to_string(), |e| e.to_string());
            return Err(bad(
                origin,
                format!(
                    "not a camera file (a JSON list of {{name, eye, target, up, fov_deg}}): {why}"
                ),
            ));
        }
    };
    let entries = match body {
        FileBody::List(v) => v,
        FileBody::Object { views, .. } => views,
    };
    if entries.is_empty() {
        return Err(bad(origin, "the file lists no views"));
    }
    let mut out: Vec<NamedView> = Vec::new();
    for (i, e) in entries.into_iter().enumerate() {
        let what = format!("view {i} ('{}')", e.name);
        if e.name.trim().is_empty()
            || !e
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                origin,
                format!("{what}: a view name is letters, digits, '_' and '-'"),
            ));
        }
        if out.iter().any(|v| v.name == e.name) {
            return Err(bad(origin, format!("{what}: the name is used twice")));
        }
        if let Some(v) = View::parse(&e.name) {
            if e.eye.is_some() || e.target.is_some() || e.up.is_some() || e.fov_deg.is_some() {
                return Err(bad(origin, format!("{what}: '{}' is the built-in view; list it by name only, or give this camera another name", e.name)));
            }
            out.push(NamedView::builtin(v));
            continue;
        }
        let (Some(eye), Some(target)) = (e.eye, e.target) else {
            return Err(bad(origin, format!("{what}: needs 'eye' and 'target'")));
        };
        let f = FreeCamera::new(
            Vec3::from_array(eye),
            Vec3::from_array(target),
            Vec3::from_array(e.up.unwrap_or([0.0, 1.0, 0.0])),
            e.fov_deg.unwrap_or(DEFAULT_FOV_Y_DEG),
        )
        .map_err(|m| bad(origin, format!("{what}: {m}")))?;
        out.push(NamedView {
            name: e.name,
            kind: ViewKind::Free(f),
        });
    }
    Ok(out)
}

/// Reads and parses a camera file.
pub fn load_camera_file(path: &Path) -> Result<Vec<NamedView>, CameraError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(&origin, format!("cannot read the camera file: {e}")))?;
    parse_camera_json(&text, &origin)
}

/// `x,y,z` of a flag (`--eye 0,1.7,0`).
pub fn parse_vec3(flag: &str, s: &str) -> Result<Vec3, CameraError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let v: Option<Vec<f32>> = (parts.len() == 3)
        .then(|| parts.iter().map(|p| p.parse::<f32>().ok()).collect())
        .flatten();
    match v {
        Some(v) if v.iter().all(|c| c.is_finite()) => Ok(Vec3::new(v[0], v[1], v[2])),
        Some(_) => Err(bad(flag, format!("'{s}' has a NaN or infinite coordinate"))),
        None => Err(bad(flag, format!("'{s}': expected three numbers x,y,z"))),
    }
}

/// The project's camera file for a scene, `assets/cameras/<scene>.json`, if it ships one.
/// Looked for in `./assets/cameras/` (a binary run from a copy of the project root, as on
/// the device machine), then in the project the binary was built from.
pub fn shipped_camera_file(scene_name: &str) -> Option<PathBuf> {
    let file = format!("{scene_name}.json");
    [
        Path::new("assets/cameras").join(&file),
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../assets/cameras")
            .join(&file),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .map(|p| p.canonicalize().unwrap_or(p))
}

/// What the command line asked for: `--view`, `--eye/--target/--up/--fov`, `--cameras`.
#[derive(Clone, Debug, Default)]
pub struct CameraRequest {
    pub view: Option<String>,
    pub eye: Option<String>,
    pub target: Option<String>,
    pub up: Option<String>,
    pub fov: Option<f32>,
    pub cameras: Option<PathBuf>,
}

/// The name of the view `--eye` gives.
pub const FREE_VIEW_NAME: &str = "custom";

impl CameraRequest {
    /// The `--eye/--target` camera, if given (named [`FREE_VIEW_NAME`]).
    pub fn free_view(&self) -> Result<Option<NamedView>, CameraError> {
        let (eye, target) = match (&self.eye, &self.target) {
            (None, None) => {
                if self.up.is_some() || self.fov.is_some() {
                    return Err(bad(
                        "--up/--fov",
                        "they shape the --eye/--target camera; give --eye and --target too",
                    ));
                }
                return Ok(None);
            }
            (Some(e), Some(t)) => (parse_vec3("--eye", e)?, parse_vec3("--target", t)?),
            (Some(_), None) => return Err(bad("--eye", "needs --target too")),
            (None, Some(_)) => return Err(bad("--target", "needs --eye too")),
        };
        let up = match &self.up {
            Some(u) => parse_vec3("--up", u)?,
            None => Vec3::Y,
        };
        let f = FreeCamera::new(eye, target, up, self.fov.unwrap_or(DEFAULT_FOV_Y_DEG))
            .map_err(|m| bad("--eye/--target/--up/--fov", m))?;
        Ok(Some(NamedView {
            name: FREE_VIEW_NAME.into(),
            kind: ViewKind::Free(f),
        }))
    }

    /// The views of `--cameras FILE` (none without it).
    pub fn file_views(&self) -> Result<Vec<NamedView>, CameraError> {
        match &self.cameras {
            Some(p) => load_camera_file(p),
            None => Ok(Vec::new()),
        }
    }

    /// The one view of `render` and `validate`: the `--eye` camera, else `--view`
    /// (default `base`) looked up among the built-in views, the `--cameras` file and
    /// the scene's shipped camera file.
    pub fn select(&self, scene_name: &str) -> Result<NamedView, CameraError> {
        if let Some(free) = self.free_view()? {
            if let Some(v) = &self.view {
                return Err(bad(
                    "--view",
                    format!("'{v}' and --eye/--target both place the camera; give one"),
                ));
            }
            return Ok(free);
        }
        let name = self.view.as_deref().unwrap_or("base");
        if let Some(v) = View::parse(name) {
            return Ok(NamedView::builtin(v));
        }
        let mut known = vec!["base".to_string(), "zoom50".to_string()];
        let mut sources = Vec::new();
        if let Some(p) = &self.cameras {
            sources.push(p.clone());
        }
        if let Some(p) = shipped_camera_file(scene_name) {
            sources.push(p);
        }
        for p in &sources {
            let views = load_camera_file(p)?;
            if let Some(v) = views.iter().find(|v| v.name == name) {
                return Ok(v.clone());
            }
            for v in views {
                if !known.contains(&v.name) {
                    known.push(v.name);
                }
            }
        }
        Err(bad(
            "--view",
            format!(
                "unknown view '{name}' for {scene_name}; the views are: {}{}",
                known.join(", "),
                if sources.is_empty() {
                    " (give --cameras FILE for more)".to_string()
                } else {
                    format!(
                        " (from the built-in views and {})",
                        sources
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                }
            ),
        ))
    }
}
