//! The image of what a traced workload means, per pixel over that pixel's rays: the
//! shadow mask (`shadow`: white lit, dark shadowed), the ambient-occlusion term (`ao`:
//! the fraction of unoccluded rays, white open), and the hit distance (`primary`,
//! `diffuse`, `random`: bright near, dark at two bounding radii and beyond, light blue
//! where every ray escaped). Pixels without rays have the background colour of
//! [`crate::hitbuffer::shade`].

use crate::rays::Traced;
use crate::workload::WorkloadRays;
use glam::Vec3;

const BACKGROUND: [u8; 3] = [24, 24, 32];
const ESCAPED: [u8; 3] = [170, 200, 240];

pub fn workload_image(w: &WorkloadRays, traced: &Traced) -> image::RgbImage {
    let n_px = w.width as usize * w.height as usize;
    // per pixel: sum of values, rays, rays that hit
    let mut sum = vec![0.0f64; n_px];
    let mut rays = vec![0u32; n_px];
    let mut hits = vec![0u32; n_px];
    for (i, e) in w.rays.rays.iter().enumerate() {
        let p = w.pixel[i] as usize;
        if p >= n_px {
            continue;
        }
        rays[p] += 1;
        let hit = traced.is_hit(i);
        hits[p] += hit as u32;
        if let (Traced::Closest(hb), true) = (traced, hit) {
            sum[p] += (hb.t[i] * Vec3::from_array(e.dir).length()) as f64;
        }
    }
    let grey = |x: f64| {
        let g = (x.clamp(0.0, 1.0) * 255.0) as u8;
        image::Rgb([g, g, g])
    };
    let scale = 2.0 * w.radius.max(f32::MIN_POSITIVE) as f64;
    image::RgbImage::from_fn(w.width, w.height, |x, y| {
        let p = (y * w.width + x) as usize;
        if rays[p] == 0 {
            return image::Rgb(BACKGROUND);
        }
        let open = 1.0 - hits[p] as f64 / rays[p] as f64;
        match traced {
            // shadow: one ray (lit or not); ao: the unoccluded fraction
            Traced::Any(_) => grey(0.12 + 0.82 * open),
            Traced::Closest(_) if hits[p] == 0 => image::Rgb(ESCAPED),
            Traced::Closest(_) => grey(1.0 - sum[p] / hits[p] as f64 / scale),
        }
    })
}
