//! Pinhole camera: view and projection matrices, near/far planes, and the pixel-centre
//! ray generation that every ray caster (CPU, GPU, Embree) uses.
//!
//! Sampling convention (shared with the rasterizers): pixel (x, y), y = 0 the top row,
//! is sampled at its centre (x + 0.5, y + 0.5). In normalised device coordinates that is
//! `sx = (x + 0.5) * 2/W - 1`, `sy = 1 - (y + 0.5) * 2/H`. The ray direction is
//! `forward + sx * right_s + sy * up_s` with `right_s = right * tan(fov/2) * aspect` and
//! `up_s = up * tan(fov/2)`: it is not unit length, and its component along `forward` is
//! 1, so a hit's `t` is its eye-space depth. The rasterizers' `proj * view` maps the
//! same points to the same NDC.

use accel::Ray;
use glam::{Mat4, Vec3, Vec4};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Frames the bounding sphere of the model.
    Base,
    /// The seed's Table III: the camera 50% closer to the model's centre.
    Zoom50,
}

impl View {
    pub const ALL: [View; 2] = [View::Base, View::Zoom50];
    pub fn name(&self) -> &'static str {
        match self {
            View::Base => "base",
            View::Zoom50 => "zoom50",
        }
    }
    pub fn parse(s: &str) -> Option<View> {
        match s {
            "base" => Some(View::Base),
            "zoom50" => Some(View::Zoom50),
            _ => None,
        }
    }
}

/// Distance from the bounding-sphere centre to the eye in the base view, in radii.
pub const BASE_DISTANCE_RADII: f32 = 2.2;
pub const DEFAULT_FOV_Y_DEG: f32 = 45.0;

#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub eye: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub fov_y: f32,
    pub width: u32,
    pub height: u32,
    pub near: f32,
    pub far: f32,
}

/// The f32 values the ray generator reads (CPU here, GPU in a uniform buffer).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RayGen {
    pub origin: [f32; 3],
    pub width: u32,
    pub forward: [f32; 3],
    pub height: u32,
    pub right_s: [f32; 3],
    /// 2 / width
    pub sx_scale: f32,
    pub up_s: [f32; 3],
    /// 2 / height
    pub sy_scale: f32,
}

/// World to clip space for the rasterizers: vertices are first made eye-relative by
/// one subtraction (exact when a coordinate is within a factor 2 of the eye's, one
/// rounding otherwise), then rotated and projected. A translation column in the matrix
/// instead (`view_proj`) would add terms of the size of the coordinates and cancel them
/// again: 10^6 from the origin that loses every bit of a small triangle's shape. The
/// ray casters work the same way (`v - origin` first). The GPU kernels mirror it with
/// `RayGen::origin` as the eye.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipTransform {
    pub m: Mat4,
    pub eye: Vec3,
}

impl ClipTransform {
    #[inline(always)]
    pub fn apply(&self, p: Vec3) -> Vec4 {
        self.m * (p - self.eye).extend(1.0)
    }
}

impl Camera {
    /// A camera at `eye` looking at `target` with world up +y.
    pub fn look_at(
        eye: Vec3,
        target: Vec3,
        fov_y_deg: f32,
        width: u32,
        height: u32,
        near: f32,
        far: f32,
    ) -> Camera {
        let forward = (target - eye).normalize();
        let mut right = forward.cross(Vec3::Y);
        if right.length_squared() < 1e-12 {
            right = forward.cross(Vec3::Z);
        }
        let right = right.normalize();
        let up = right.cross(forward);
        Camera {
            eye,
            forward,
            right,
            up,
            fov_y: fov_y_deg.to_radians(),
            width,
            height,
            near,
            far,
        }
    }

    /// A camera at `eye` looking at `target` with `up` as the world's up direction
    /// (the caller checks that `up` is not parallel to the view direction:
    /// `camera_spec::FreeCamera::new`). With `up = +y` it is [`Camera::look_at`].
    #[allow(clippy::too_many_arguments)]
    pub fn look_at_up(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fov_y_deg: f32,
        width: u32,
        height: u32,
        near: f32,
        far: f32,
    ) -> Camera {
        let forward = (target - eye).normalize();
        let right = forward.cross(up).normalize();
        let up = right.cross(forward);
        Camera {
            eye,
            forward,
            right,
            up,
            fov_y: fov_y_deg.to_radians(),
            width,
            height,
            near,
            far,
        }
    }

    /// The view of a scene: looking at its bounding-sphere centre from `dir_to_eye`,
    /// `BASE_DISTANCE_RADII` radii away (base) or half of that (zoom 50%).
    pub fn for_bounds(
        center: Vec3,
        radius: f32,
        dir_to_eye: Vec3,
        view: View,
        width: u32,
        height: u32,
    ) -> Camera {
        let dist = match view {
            View::Base => BASE_DISTANCE_RADII * radius,
            View::Zoom50 => 0.5 * BASE_DISTANCE_RADII * radius,
        };
        let eye = center + dir_to_eye.normalize() * dist;
        // Near plane well in front of the model in both views; far plane behind it.
        let near = (0.01 * radius).max(f32::MIN_POSITIVE);
        let far = dist + 2.0 * radius;
        Camera::look_at(eye, center, DEFAULT_FOV_Y_DEG, width, height, near, far)
    }

    pub fn aspect(&self) -> f32 {
        self.width as f32 / self.height as f32
    }

    pub fn view_matrix(&self) -> Mat4 {
        // The rotation, then the translation column -R * eye.
        let (r, u, f) = (self.right, self.up, self.forward);
        let mut m = self.view_rotation();
        m.w_axis = Vec4::new(-r.dot(self.eye), -u.dot(self.eye), f.dot(self.eye), 1.0);
        m
    }

    /// Right-handed perspective, depth in [0, 1] (wgpu/Vulkan convention).
    pub fn proj_matrix(&self) -> Mat4 {
        let f = 1.0 / (self.fov_y * 0.5).tan();
        let (n, fa) = (self.near, self.far);
        Mat4::from_cols(
            Vec4::new(f / self.aspect(), 0.0, 0.0, 0.0),
            Vec4::new(0.0, f, 0.0, 0.0),
            Vec4::new(0.0, 0.0, fa / (n - fa), -1.0),
            Vec4::new(0.0, 0.0, n * fa / (n - fa), 0.0),
        )
    }

    pub fn view_proj(&self) -> Mat4 {
        self.proj_matrix() * self.view_matrix()
    }

    /// The transform every rasterizer uses: `clip = m * (p - eye, 1)`, with `m` the
    /// projection times the view *rotation* (no translation column).
    pub fn clip_transform(&self) -> ClipTransform {
        ClipTransform {
            m: self.proj_matrix() * self.view_rotation(),
            eye: self.eye,
        }
    }

    /// The view matrix without its translation: rows right, up, -forward
    /// (right-handed, looking down -z in eye space).
    pub fn view_rotation(&self) -> Mat4 {
        let (r, u, f) = (self.right, self.up, self.forward);
        Mat4::from_cols(
            Vec4::new(r.x, u.x, -f.x, 0.0),
            Vec4::new(r.y, u.y, -f.y, 0.0),
            Vec4::new(r.z, u.z, -f.z, 0.0),
            Vec4::new(0.0, 0.0, 0.0, 1.0),
        )
    }

    /// Reversed-Z coefficients `(c1, c2)`: depth `z = c1 + c2 / w`, 0 at the far plane
    /// and 1 at the near one (`1 -` the depth of [`Camera::proj_matrix`]), computed in
    /// f64. With the float depth buffer's precision concentrated near 0, this keeps
    /// distant surfaces apart even for near 1e-6 / far 1e6, where the forward depth
    /// rounds to 1.0 beyond w ~ 10 (`hw-raster` uses it).
    pub fn reversed_depth(&self) -> (f64, f64) {
        let (n, f) = (self.near as f64, self.far as f64);
        (-n / (f - n), n * f / (f - n))
    }

    /// [`Camera::clip_transform`] with reversed-Z depth ([`Camera::reversed_depth`]):
    /// the clip z row is built from the f64 coefficients, not as `w - z` in f32 (which
    /// would cancel to 0 when near/far is tiny).
    pub fn clip_transform_reversed(&self) -> ClipTransform {
        let mut p = self.proj_matrix();
        let (c1, c2) = self.reversed_depth();
        // z_clip = c1 * w + c2 with w = -z_eye
        p.z_axis.z = (-c1) as f32;
        p.w_axis.z = c2 as f32;
        ClipTransform {
            m: p * self.view_rotation(),
            eye: self.eye,
        }
    }

    pub fn raygen(&self) -> RayGen {
        let th = (self.fov_y * 0.5).tan();
        RayGen {
            origin: self.eye.to_array(),
            width: self.width,
            forward: self.forward.to_array(),
            height: self.height,
            right_s: (self.right * (th * self.aspect())).to_array(),
            sx_scale: 2.0 / self.width as f32,
            up_s: (self.up * th).to_array(),
            sy_scale: 2.0 / self.height as f32,
        }
    }
}

impl RayGen {
    /// The ray through the centre of pixel (x, y). The WGSL `primary_ray` mirrors this
    /// operation for operation.
    #[inline(always)]
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        let sx = (x as f32 + 0.5) * self.sx_scale - 1.0;
        let sy = 1.0 - (y as f32 + 0.5) * self.sy_scale;
        let f = Vec3::from_array(self.forward);
        let r = Vec3::from_array(self.right_s);
        let u = Vec3::from_array(self.up_s);
        let dir = Vec3::new(
            f.x + sx * r.x + sy * u.x,
            f.y + sx * r.y + sy * u.y,
            f.z + sx * r.z + sy * u.z,
        );
        Ray::new(Vec3::from_array(self.origin), dir)
    }
}

/// Direction from a scene's centre towards the eye: the Cornell box is seen through its
/// open front (z = 0 side), the models from the front, slightly above.
pub fn default_eye_direction(scene_name: &str) -> Vec3 {
    if scene_name.starts_with("cornell") {
        Vec3::new(0.0, 0.0, -1.0)
    } else {
        Vec3::new(0.35, 0.3, 1.0)
    }
}
