//! The orbit camera a stroke is drawn under, and the projections that lifting needs.
//!
//! Conventions: world space is metres with Y up. The camera orbits `target` at
//! `distance`; `yaw = 0, pitch = 0` puts the eye on +Z looking along −Z (the default
//! front view). Clip space is wgpu's (x, y in [−1, 1], depth in [0, 1]); canvas pixels
//! have x right and y down: `px = ((ndc.x + 1)/2 · w, (1 − ndc.y)/2 · h)`.
//!
//! Trigonometry goes through `libm` (the same code on native and wasm32), so lifting
//! gives the same bits on both.

use glam::{Mat4, Vec2, Vec3, Vec4Swizzles};
use serde::{Deserialize, Serialize};

/// Near clip plane distance, metres.
pub const NEAR: f32 = 0.05;
/// Far clip plane distance, metres.
pub const FAR: f32 = 1000.0;

/// An orbit camera with a perspective projection and the viewport it was used in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Camera {
    /// Rotation about world Y, degrees; 0 looks along −Z.
    pub yaw: f32,
    /// Elevation of the eye above the target's horizontal plane, degrees (−89..89).
    pub pitch: f32,
    /// Eye-to-target distance, metres.
    pub distance: f32,
    /// The point orbited, world space.
    pub target: [f32; 3],
    /// Vertical field of view, degrees.
    pub fov_y: f32,
    /// Viewport size in canvas pixels `[width, height]`.
    pub viewport: [f32; 2],
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            yaw: 0.0,
            pitch: 0.0,
            distance: 9.0,
            target: [0.0, 2.6, 0.0],
            fov_y: 40.0,
            viewport: [800.0, 600.0],
        }
    }
}

/// A ray from the eye through a canvas pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// The eye position.
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

impl Camera {
    /// The same camera with another viewport size.
    pub fn with_viewport(mut self, width: f32, height: f32) -> Self {
        self.viewport = [width, height];
        self
    }

    /// Eye position in world space.
    pub fn eye(&self) -> Vec3 {
        let (yaw, pitch) = (self.yaw.to_radians(), self.pitch.to_radians());
        let (sy, cy, sp, cp) = (libm::sinf(yaw), libm::cosf(yaw), libm::sinf(pitch), libm::cosf(pitch));
        let offset = Vec3::new(sy * cp, sp, cy * cp);
        Vec3::from(self.target) + offset * self.distance
    }

    /// Unit vector the camera looks along.
    pub fn forward(&self) -> Vec3 {
        (Vec3::from(self.target) - self.eye()).normalize_or(Vec3::NEG_Z)
    }

    /// World → view matrix (right-handed, looking along −Z in view space).
    pub fn view(&self) -> Mat4 {
        look_at_rh(self.eye(), Vec3::from(self.target), Vec3::Y)
    }

    /// View → clip matrix (wgpu depth range 0..1).
    pub fn projection(&self) -> Mat4 {
        let aspect = (self.viewport[0] / self.viewport[1].max(1.0)).max(1e-3);
        perspective_rh(self.fov_y.to_radians(), aspect, NEAR, FAR)
    }

    /// World → clip matrix.
    pub fn view_proj(&self) -> Mat4 {
        self.projection() * self.view()
    }

    /// Projects a world point to canvas pixels; `None` behind the eye.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let clip = self.view_proj() * p.extend(1.0);
        if clip.w <= 1e-6 {
            return None;
        }
        let ndc = clip.xy() / clip.w;
        Some(self.ndc_to_px(ndc))
    }

    /// Converts normalised device coordinates to canvas pixels.
    pub fn ndc_to_px(&self, ndc: Vec2) -> Vec2 {
        Vec2::new((ndc.x + 1.0) * 0.5 * self.viewport[0], (1.0 - ndc.y) * 0.5 * self.viewport[1])
    }

    /// Converts canvas pixels to normalised device coordinates.
    pub fn px_to_ndc(&self, px: Vec2) -> Vec2 {
        Vec2::new(px.x / self.viewport[0] * 2.0 - 1.0, 1.0 - px.y / self.viewport[1] * 2.0)
    }

    /// The view ray through a canvas pixel, built from the camera basis (exact, no
    /// matrix inverse).
    pub fn ray(&self, px: Vec2) -> Ray {
        let ndc = self.px_to_ndc(px);
        let f = self.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(f);
        let half_h = libm::tanf(self.fov_y.to_radians() * 0.5);
        let half_w = half_h * self.viewport[0] / self.viewport[1].max(1.0);
        let dir = (f + right * (ndc.x * half_w) + up * (ndc.y * half_h)).normalize_or(f);
        Ray { origin: self.eye(), dir }
    }

    /// Depth of a world point: its distance in front of the eye along [`Camera::forward`].
    pub fn depth_of(&self, p: Vec3) -> f32 {
        (p - self.eye()).dot(self.forward())
    }

    /// The point on the ray through `px` whose [`Camera::depth_of`] is `depth`.
    pub fn point_at_depth(&self, px: Vec2, depth: f32) -> Vec3 {
        let ray = self.ray(px);
        let along = ray.dir.dot(self.forward()).max(1e-6);
        ray.origin + ray.dir * (depth / along)
    }

    /// World units per canvas pixel at a given depth (vertical, at the view centre).
    pub fn world_per_px(&self, depth: f32) -> f32 {
        2.0 * depth * libm::tanf(self.fov_y.to_radians() * 0.5) / self.viewport[1].max(1.0)
    }

    /// Whether every field is finite and in range.
    pub fn is_valid(&self) -> bool {
        let finite = [self.yaw, self.pitch, self.distance, self.fov_y]
            .iter()
            .chain(self.target.iter())
            .chain(self.viewport.iter())
            .all(|v| v.is_finite());
        finite
            && self.distance > NEAR
            && self.distance < FAR
            && self.fov_y > 1.0
            && self.fov_y < 179.0
            && self.pitch.abs() <= 90.0
            && self.viewport[0] >= 1.0
            && self.viewport[1] >= 1.0
    }
}

/// Right-handed look-at view matrix (eye looks along −Z in view space).
pub fn look_at_rh(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize_or(Vec3::NEG_Z);
    let s = f.cross(up).normalize_or(Vec3::X);
    let u = s.cross(f);
    Mat4::from_cols(
        glam::Vec4::new(s.x, u.x, -f.x, 0.0),
        glam::Vec4::new(s.y, u.y, -f.y, 0.0),
        glam::Vec4::new(s.z, u.z, -f.z, 0.0),
        glam::Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// Right-handed perspective projection with wgpu's depth range `[0, 1]`.
pub fn perspective_rh(fov_y: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let h = 1.0 / libm::tanf(0.5 * fov_y);
    let w = h / aspect;
    let r = far / (near - far);
    Mat4::from_cols(
        glam::Vec4::new(w, 0.0, 0.0, 0.0),
        glam::Vec4::new(0.0, h, 0.0, 0.0),
        glam::Vec4::new(0.0, 0.0, r, -1.0),
        glam::Vec4::new(0.0, 0.0, r * near, 0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_looks_down_negative_z() {
        let c = Camera::default();
        assert!(c.forward().distance(Vec3::NEG_Z) < 1e-6);
        let centre = c.project(Vec3::from(c.target)).unwrap();
        assert!(centre.distance(Vec2::new(400.0, 300.0)) < 1e-3);
        // world up is screen up (y down in pixels)
        let up = c.project(Vec3::from(c.target) + Vec3::Y).unwrap();
        assert!(up.y < centre.y);
    }

    #[test]
    fn point_at_depth_stays_on_ray_and_reprojects() {
        let c = Camera { yaw: 37.0, pitch: 20.0, ..Camera::default() };
        for px in [Vec2::new(10.0, 20.0), Vec2::new(400.0, 300.0), Vec2::new(790.0, 590.0)] {
            for depth in [1.0, 5.0, 40.0] {
                let p = c.point_at_depth(px, depth);
                assert!((c.depth_of(p) - depth).abs() < 1e-3 * depth);
                let back = c.project(p).unwrap();
                assert!(back.distance(px) < 0.01, "{back} vs {px}");
            }
        }
    }
}
