//! The pinhole camera: pixels to rays and back.
use crate::geometry::Ray;
use crate::scene::Camera;
use glam::{Vec2, Vec3};

/// A camera with its frame precomputed, for one image size.
///
/// Conventions (the scene format's): the image x axis (to the right) is
/// `normalize(cross(forward, up))`, row 0 is the top row, `vfov` is the full vertical angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRig {
    /// Eye position.
    pub eye: Vec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit image-right direction.
    pub right: Vec3,
    /// Unit image-up direction.
    pub up: Vec3,
    /// `tan(vfov / 2)`.
    pub tan_half: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl CameraRig {
    /// The rig of `cam`, rendering `width x height` pixels. The scene loader has checked the
    /// frame is not degenerate.
    pub fn new(cam: &Camera, width: u32, height: u32) -> Self {
        let forward = (cam.target - cam.eye).normalize();
        let right = forward.cross(cam.up).normalize();
        let up = right.cross(forward);
        CameraRig {
            eye: cam.eye,
            forward,
            right,
            up,
            tan_half: (cam.vfov.to_radians() * 0.5).tan(),
            width,
            height,
        }
    }

    /// The ray through image position `p` in pixel units (`(0,0)` is the top-left corner of
    /// the top-left pixel, `(width, height)` the bottom-right corner of the image).
    #[inline]
    pub fn ray(&self, p: Vec2) -> Ray {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * p.x / self.width as f32 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * p.y / self.height as f32) * self.tan_half;
        Ray::new(
            self.eye,
            (self.forward + sx * self.right + sy * self.up).normalize(),
        )
    }

    /// The image position (pixel units) of a world point and its depth along the view axis;
    /// `None` when the point is behind the eye.
    #[inline]
    pub fn project(&self, x: Vec3) -> Option<(Vec2, f32)> {
        let d = x - self.eye;
        let z = d.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let aspect = self.width as f32 / self.height as f32;
        let sx = d.dot(self.right) / (z * self.tan_half * aspect);
        let sy = d.dot(self.up) / (z * self.tan_half);
        Some((
            Vec2::new(
                (sx + 1.0) * 0.5 * self.width as f32,
                (1.0 - sy) * 0.5 * self.height as f32,
            ),
            z,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            eye: Vec3::new(278.0, 273.0, -800.0),
            target: Vec3::new(278.0, 273.0, 0.0),
            up: Vec3::Y,
            vfov: 39.3,
            width: 64,
            height: 48,
            exposure: 1.0,
        }
    }

    #[test]
    fn centre_ray_looks_at_target_and_axes_follow_the_convention() {
        let rig = CameraRig::new(&cam(), 64, 48);
        let r = rig.ray(Vec2::new(32.0, 24.0));
        assert!((r.dir - Vec3::Z).length() < 1e-6);
        // forward +z, up +y: right = cross(z, y) = -x.
        assert!((rig.right - Vec3::NEG_X).length() < 1e-6);
        // Row 0 is the top: a ray through the top edge points up.
        assert!(rig.ray(Vec2::new(32.0, 0.0)).dir.y > 0.0);
        // The top edge is vfov/2 above the axis.
        let top = rig.ray(Vec2::new(32.0, 0.0)).dir;
        assert!((top.y.atan2(top.z).to_degrees() - 39.3 / 2.0).abs() < 1e-3);
    }

    #[test]
    fn project_inverts_ray() {
        let rig = CameraRig::new(&cam(), 64, 48);
        for &(x, y) in &[(0.5, 0.5), (10.25, 40.0), (63.0, 1.0), (32.0, 24.0)] {
            let r = rig.ray(Vec2::new(x, y));
            let (p, z) = rig.project(r.at(500.0)).unwrap();
            assert!((p - Vec2::new(x, y)).length() < 1e-3, "{p} vs {x},{y}");
            assert!((z - 500.0 * r.dir.dot(rig.forward)).abs() < 1e-2);
        }
        assert!(rig.project(rig.eye - rig.forward).is_none());
    }
}
