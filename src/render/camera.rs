//! From image-plane positions to world rays (contract section 3).

use glam::DVec3;

use crate::geometry::Ray;
use crate::lanes::Vector;
use crate::scene::Camera;

/// Maps image-plane positions of a `width x height` image to rays.
#[derive(Clone, Copy, Debug)]
pub struct RayGenerator {
    origin: DVec3,
    forward: DVec3,
    /// `w * r`, the right vector scaled to the half-width of the image plane.
    right: DVec3,
    /// `h * u`, the up vector scaled to the half-height.
    up: DVec3,
    inv_width: f64,
    inv_height: f64,
}

impl RayGenerator {
    /// Precomputes the scaled basis of the image plane.
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let h = camera.tan_half_fov;
        let w = h * f64::from(width) / f64::from(height);
        RayGenerator {
            origin: camera.position,
            forward: camera.forward,
            right: camera.right * w,
            up: camera.up * h,
            inv_width: 1.0 / f64::from(width),
            inv_height: 1.0 / f64::from(height),
        }
    }

    /// The ray through image-plane position `(px, py)`, `px` in [0, width) from the
    /// left, `py` in [0, height) from the top; pixel (i, j)'s centre is (i + 0.5, j + 0.5).
    pub fn ray(&self, px: f64, py: f64) -> Ray {
        let sx = 2.0 * px * self.inv_width - 1.0;
        let sy = 1.0 - 2.0 * py * self.inv_height;
        let dir = self.forward + sx * self.right + sy * self.up;
        Ray {
            origin: self.origin,
            direction: dir.normalize(),
        }
    }

    /// The eye: every ray's origin.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// The unit directions of the rays through `N` image-plane positions, per
    /// axis: [`RayGenerator::ray`]'s arithmetic lane by lane, bit for bit
    /// (glam's `normalize` is `v * (1 / sqrt(v . v))`).
    #[inline(always)]
    pub fn directions<V: Vector>(&self, px: V, py: V) -> [V; 3] {
        let s = V::splat;
        let sx = s(2.0) * px * s(self.inv_width) - s(1.0);
        let sy = s(1.0) - s(2.0) * py * s(self.inv_height);
        let (f, r, u) = (self.forward, self.right, self.up);
        let dir = [
            s(f.x) + sx * s(r.x) + sy * s(u.x),
            s(f.y) + sx * s(r.y) + sy * s(u.y),
            s(f.z) + sx * s(r.z) + sy * s(u.z),
        ];
        let inv_length = s(1.0) / V::dot(dir, dir).sqrt();
        V::scale3(dir, inv_length)
    }
}
