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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Args {
        #[command(flatten)]
        r: crate::report::ReportArgs,
    }

    fn args(flags: &[&str]) -> crate::report::ReportArgs {
        Args::parse_from(std::iter::once("report").chain(flags.iter().copied())).r
    }

    /// A tetrahedron named like the monastery: its shipped camera file applies.
    fn scene(name: &str) -> Scene {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let i = vec![[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
        Scene::from_mesh(name, "test", p, i).unwrap()
    }

    fn names(v: &[(String, Camera)]) -> Vec<&str> {
        v.iter().map(|x| x.0.as_str()).collect()
    }

    #[test]
    fn base_and_zoom50_first_then_the_shipped_file_then_the_flags() {
        let plain = report_views(&scene("tet"), &args(&[]), 32, 24).unwrap();
        assert_eq!(names(&plain), ["base", "zoom50"]);
        let s = scene("samurai_monastry");
        let v = report_views(
            &s,
            &args(&["--eye", "0,1.7,0", "--target", "30,5,30"]),
            32,
            24,
        )
        .unwrap();
        assert_eq!(
            names(&v),
            [
                "base",
                "zoom50",
                "aerial",
                "courtyard_ne",
                "courtyard_nw",
                "custom"
            ]
        );
        // The built-in views are the ones camera_for makes.
        let b = render::camera_for(&s, View::Base, 32, 24);
        assert_eq!(v[0].1.eye, b.eye);
        assert_eq!(v[5].1.eye, glam::Vec3::new(0.0, 1.7, 0.0));
    }
}
