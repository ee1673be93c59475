//! The views a report renders for a scene: the seed's `base` and `zoom50`, then the
//! views of the scene's shipped camera file (`assets/cameras/<scene>.json`), then
//! every view of `--cameras FILE`, then the `--eye/--target` camera. A name already
//! taken is not repeated.

use anyhow::Result;
use render::camera_spec::{load_camera_file, shipped_camera_file, NamedView};
use render::{Camera, Scene, View};

/// `(view name, camera)` for every view of `scene` at `w x h`.
pub fn report_views(
    scene: &Scene,
    args: &super::ReportArgs,
    w: u32,
    h: u32,
) -> Result<Vec<(String, Camera)>> {
    let req = args.cam.request(None);
    let mut views: Vec<NamedView> = View::ALL.iter().map(|&v| NamedView::builtin(v)).collect();
    let mut more = Vec::new();
    if let Some(p) = shipped_camera_file(&scene.name) {
        more.extend(load_camera_file(&p)?);
    }
    more.extend(req.file_views()?);
    more.extend(req.free_view()?);
    for v in more {
        if !views.iter().any(|x| x.name == v.name) {
            views.push(v);
        }
    }
    Ok(views
        .into_iter()
        .map(|v| {
            let c = v.camera(scene, w, h);
            (v.name, c)
        })
        .collect())
}
