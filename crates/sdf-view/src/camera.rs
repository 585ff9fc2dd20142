//! Pinhole perspective camera, framed from scene bounds or given explicitly.
//!
//! Conventions: right-handed, +Y up; `fov` is the *vertical* field of view in degrees; pixel
//! `(0, 0)` is the top-left corner of the image and pixel centres sit at `(x + 0.5, y + 0.5)`.

use glam::Vec3;

use crate::accel::Ray;
use crate::error::{Result, ViewError};
use crate::load::Bounds;

/// Unit direction for azimuth/elevation in degrees: azimuth 0 looks along -Z (from +Z),
/// positive azimuth turns towards +X; elevation lifts towards +Y.
pub fn direction_from_angles(azimuth_deg: f32, elevation_deg: f32) -> Vec3 {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
}

/// The largest camera coordinate (look-from, look-at) accepted: differences and their
/// squares stay finite in `f32` well beyond it.
pub const MAX_COORDINATE: f32 = 1e18;

/// A pinhole camera: where it stands, what it looks at, its vertical field of view and image size
/// (fixed at construction, with the derived basis).
#[derive(Clone, Debug)]
pub struct Camera {
    /// Eye position.
    pub look_from: Vec3,
    /// The point at the image centre.
    pub look_at: Vec3,
    /// Roughly up; made orthogonal to the view direction.
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    forward: Vec3,
    right: Vec3,
    true_up: Vec3,
    tan_half: f32,
    aspect: f32,
}

impl Camera {
    /// A camera at `look_from` aimed at `look_at`; refuses a zero image size, a field of view
    /// outside (0°, 180°) and coordinates beyond ±1e18.
    pub fn look_at(
        look_from: Vec3,
        look_at: Vec3,
        up: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if width == 0 || height == 0 {
            return Err(ViewError::Invalid(
                "image width and height must be > 0".into(),
            ));
        }
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(ViewError::Invalid(format!(
                "fov must be in (0, 180) degrees, got {fov_deg}"
            )));
        }
        for (name, v) in [("look-from", look_from), ("look-at", look_at)] {
            if !(v.is_finite() && v.abs().max_element() <= MAX_COORDINATE) {
                let c = |c: f32| {
                    if c.abs() >= 1e6 {
                        format!("{c:e}")
                    } else {
                        format!("{c}")
                    }
                };
                return Err(ViewError::Invalid(format!(
                    "camera {name} ({}, {}, {}) is too far out: camera coordinates must be within ±{MAX_COORDINATE:e} (squared distances beyond overflow 32-bit floats)",
                    c(v.x),
                    c(v.y),
                    c(v.z)
                )));
            }
        }
        let forward = (look_at - look_from).normalize_or_zero();
        if forward == Vec3::ZERO {
            return Err(ViewError::Invalid("look-from and look-at coincide".into()));
        }
        // `up` only gives a direction: scaled to its largest component first, a huge one
        // does not overflow in the cross product's length.
        let up_dir = if up.is_finite() && up != Vec3::ZERO {
            up / up.abs().max_element()
        } else {
            up
        };
        let mut right = forward.cross(up_dir).normalize_or_zero();
        if right == Vec3::ZERO {
            // Looking along `up`: any perpendicular will do.
            right = forward.any_orthonormal_vector();
        }
        let true_up = right.cross(forward);
        Ok(Camera {
            look_from,
            look_at,
            up,
            fov_deg,
            width,
            height,
            forward,
            right,
            true_up,
            tan_half: (0.5 * fov_deg.to_radians()).tan(),
            aspect: width as f32 / height as f32,
        })
    }

    /// Orbit camera around the bounds centre, far enough that the bounding sphere fits the
    /// narrower of the two fields of view.
    pub fn framed(
        bounds: &Bounds,
        azimuth_deg: f32,
        elevation_deg: f32,
        fov_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        let centre = bounds.centre();
        let radius = bounds.radius().max(1e-6);
        let half_v = 0.5 * fov_deg.to_radians();
        let aspect = width.max(1) as f32 / height.max(1) as f32;
        let half_h = (half_v.tan() * aspect).atan();
        let distance = radius / half_v.min(half_h).sin();
        let eye = centre + distance * direction_from_angles(azimuth_deg, elevation_deg);
        Camera::look_at(eye, centre, Vec3::Y, fov_deg, width, height)
    }

    /// Primary ray through film position `(x, y)` in pixels.
    #[inline]
    pub fn generate_ray(&self, x: f32, y: f32) -> Ray {
        let sx = (2.0 * x / self.width as f32 - 1.0) * self.tan_half * self.aspect;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.tan_half;
        let dir = (self.forward + sx * self.right + sy * self.true_up).normalize();
        Ray::new(self.look_from, dir)
    }

    /// `--look-from ... --look-at ... --up ... --fov ...` arguments reproducing this camera.
    pub fn describe(&self) -> String {
        let v = |v: Vec3| format!("{},{},{}", v.x, v.y, v.z);
        format!(
            "--look-from {} --look-at {} --up {} --fov {}",
            v(self.look_from),
            v(self.look_at),
            v(self.true_up),
            self.fov_deg
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_and_corners() {
        let cam = Camera::look_at(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::ZERO,
            Vec3::Y,
            90.0,
            200,
            100,
        )
        .unwrap();
        let c = cam.generate_ray(100.0, 50.0);
        assert!((c.dir - -Vec3::Z).length() < 1e-6);
        // Top edge centre: 45° up. Right edge centre: atan(2) to the right (aspect 2).
        let top = cam.generate_ray(100.0, 0.0);
        assert!((top.dir - Vec3::new(0.0, 1.0, -1.0).normalize()).length() < 1e-6);
        let right = cam.generate_ray(200.0, 50.0);
        assert!((right.dir - Vec3::new(2.0, 0.0, -1.0).normalize()).length() < 1e-6);
    }

    #[test]
    fn framing_fits_bounds() {
        let b = Bounds {
            min: Vec3::splat(-1.0),
            max: Vec3::splat(1.0),
        };
        let cam = Camera::framed(&b, 35.0, 20.0, 40.0, 64, 64).unwrap();
        let d = (cam.look_from - b.centre()).length();
        assert!((d - 3f32.sqrt() / 20f32.to_radians().sin()).abs() < 1e-4);
        assert!(cam.look_from.y > 0.0 && cam.look_from.x > 0.0 && cam.look_from.z > 0.0);
        assert!(Camera::look_at(Vec3::ONE, Vec3::ONE, Vec3::Y, 40.0, 8, 8).is_err());
        // Coordinates whose difference overflows say so, not that the points coincide.
        let far = Camera::look_at(Vec3::new(1e38, 0.0, 0.0), Vec3::ZERO, Vec3::Y, 40.0, 8, 8)
            .unwrap_err()
            .to_string();
        assert!(far.contains("too far out"), "{far}");
        // A huge but finite `up` is only a direction.
        let cam = Camera::look_at(Vec3::Z, Vec3::ZERO, Vec3::Y * 1e38, 40.0, 8, 8).unwrap();
        assert!((cam.generate_ray(4.0, 0.0).dir.y) > 0.0);
        // Straight down still gives a valid basis.
        assert!(Camera::framed(&b, 0.0, 90.0, 40.0, 8, 8).is_ok());
    }
}
