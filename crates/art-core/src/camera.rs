//! Pinhole cameras in the NeRF/Blender convention (FORMATS.md, "Frames and
//! units"): `world_from_camera` is camera-to-world, the camera looks down its
//! local −Z with +Y up in the image and +X right; pixel (0, 0) is the top-left
//! corner and pixel centres are at +0.5.

use crate::{Isometry, Ray, Vec3};
use nalgebra::Point3;

/// Focal lengths and principal point in pixels, and the image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fl_x: f64,
    pub fl_y: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, from a vertical
    /// field of view in radians.
    pub fn from_fov(width: u32, height: u32, fov_y: f64) -> Self {
        let f = 0.5 * height as f64 / (0.5 * fov_y).tan();
        Intrinsics {
            fl_x: f,
            fl_y: f,
            cx: width as f64 * 0.5,
            cy: height as f64 * 0.5,
            width,
            height,
        }
    }

    /// The same camera for an image resized by `scale` after cropping the
    /// window whose top-left corner is `(x0, y0)` (pixel units of the
    /// original): `f' = s·f`, `c' = s·(c − x0)`.
    pub fn cropped_resized(&self, x0: f64, y0: f64, scale: f64, width: u32, height: u32) -> Self {
        Intrinsics {
            fl_x: self.fl_x * scale,
            fl_y: self.fl_y * scale,
            cx: (self.cx - x0) * scale,
            cy: (self.cy - y0) * scale,
            width,
            height,
        }
    }
}

/// A posed camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub intrinsics: Intrinsics,
    pub world_from_camera: Isometry,
}

impl Camera {
    /// Camera centre `o` in the world.
    pub fn origin(&self) -> Vec3 {
        self.world_from_camera.translation.vector
    }

    /// Direction (not normalised, camera-z component −1) through the
    /// continuous pixel position `(px, py)`, in the camera frame.
    pub fn direction_in_camera(&self, px: f64, py: f64) -> Vec3 {
        let k = &self.intrinsics;
        Vec3::new((px - k.cx) / k.fl_x, -(py - k.cy) / k.fl_y, -1.0)
    }

    /// The world ray through the continuous pixel position `(px, py)` with a
    /// unit direction (the centre of pixel (i, j) is `(i + 0.5, j + 0.5)`).
    pub fn ray_through(&self, px: f64, py: f64) -> Ray {
        let d = self.world_from_camera.rotation * self.direction_in_camera(px, py);
        Ray::new(self.origin(), d.normalize())
    }

    /// Projects a world point: `(px, py, depth)` with depth the distance along
    /// the viewing axis (−Z of the camera); `None` behind the camera.
    pub fn project(&self, p_world: &Vec3) -> Option<(f64, f64, f64)> {
        let p = self.world_from_camera.inverse_transform_point(&Point3::from(*p_world));
        let depth = -p.z;
        if depth <= 1e-12 {
            return None;
        }
        let k = &self.intrinsics;
        Some((k.cx + k.fl_x * p.x / depth, k.cy - k.fl_y * p.y / depth, depth))
    }

    /// A camera at `eye` looking at `target`, with world +Z as up.
    pub fn look_at(intrinsics: Intrinsics, eye: Vec3, target: Vec3) -> Camera {
        let back = (eye - target).normalize(); // camera +Z
        let up_hint = if back.cross(&Vec3::z()).norm() < 1e-6 { Vec3::y() } else { Vec3::z() };
        let right = up_hint.cross(&back).normalize(); // camera +X
        let up = back.cross(&right); // camera +Y
        let m = nalgebra::Matrix3::from_columns(&[right, up, back]);
        let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(m),
        );
        Camera { intrinsics, world_from_camera: Isometry::from_parts(eye.into(), rot) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_looks_at_target_and_projection_inverts_rays() {
        let k = Intrinsics::from_fov(64, 48, 0.8);
        let cam = Camera::look_at(k, Vec3::new(0.0, -3.0, 1.0), Vec3::zeros());
        let r = cam.ray_through(32.0, 24.0);
        let to_target = (Vec3::zeros() - cam.origin()).normalize();
        assert!((r.direction - to_target).norm() < 1e-12);
        let p = r.at(2.5);
        let (px, py, _) = cam.project(&p).expect("in front");
        assert!((px - 32.0).abs() < 1e-9 && (py - 24.0).abs() < 1e-9);
        // +Z world is up in the image: a point above the target projects higher (smaller y).
        let (_, py_up, _) = cam.project(&Vec3::new(0.0, 0.0, 0.3)).expect("in front");
        assert!(py_up < 24.0);
        // World +X is to the right when looking from −Y.
        let (px_right, _, _) = cam.project(&Vec3::new(0.3, 0.0, 0.0)).expect("in front");
        assert!(px_right > 32.0);
    }
}
