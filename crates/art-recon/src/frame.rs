//! Is a capture in the object frame that the network needs? FORMATS.md asks
//! for the object at the origin, inside a sphere of radius `r`, with +Z up;
//! the network was trained only on such captures and, given cameras moved
//! or scaled away from it, answers with a flat or distorted object without
//! any sign of trouble. Automatic normalisation (estimating the frame from
//! the masks) is not built yet, so a capture that is clearly not in the
//! frame is refused with an error that says what is wrong.
//!
//! Two checks, on what every capture has (cameras and masks):
//! - **where the object is**: most of each frame's mask must lie inside the
//!   image of the sphere of radius [`SPHERE_MARGIN`]` · r` about the origin
//!   (the margin leaves room for parts opened beyond the rest-state
//!   sphere), and no camera may stand inside the sphere of radius `r`. A
//!   capture translated away from the origin, or scaled up, puts its masks
//!   outside that image; one scaled down puts its cameras inside the sphere;
//! - **which way is up**: the cameras' image-up directions must lean on
//!   average towards +Z ([`MIN_MEAN_UP`]), as every capture of an object
//!   standing upright does; a capture rotated onto its side does not.

use art_core::camera::Camera;
use art_core::Vec3;

/// The sphere whose image must hold most of each mask, as a multiple of `r`.
pub const SPHERE_MARGIN: f64 = 1.5;
/// The share of each frame's mask that must fall inside that image.
pub const MIN_MASK_IN_SPHERE: f64 = 0.5;
/// The least mean `up · Z` of the cameras' image-up directions (cos 72°).
pub const MIN_MEAN_UP: f64 = 0.3;
/// At most this many mask pixels per frame are tested (evenly strided).
const MAX_TESTED_PIXELS: usize = 20_000;

/// The share of the mask pixels (`mask` row-major `width × height`, > 0.5
/// is object, at `camera`'s resolution) whose ray passes within `radius` of
/// the world origin in front of the camera; `None` for an empty mask.
pub fn mask_share_in_sphere(
    mask: &[f32],
    width: usize,
    height: usize,
    camera: &Camera,
    radius: f64,
) -> Option<f64> {
    let on: Vec<usize> = (0..width * height).filter(|&i| mask[i] > 0.5).collect();
    if on.is_empty() {
        return None;
    }
    let stride = on.len().div_ceil(MAX_TESTED_PIXELS);
    let o = camera.origin();
    let (mut inside, mut tested) = (0usize, 0usize);
    for &i in on.iter().step_by(stride) {
        let (px, py) = ((i % width) as f64 + 0.5, (i / width) as f64 + 0.5);
        let ray = camera.ray_through(px, py);
        // The ray's closest approach to the origin, in front of the camera.
        let t = (-o).dot(&ray.direction).max(0.0);
        let closest = o + ray.direction * t;
        if closest.norm() <= radius {
            inside += 1;
        }
        tested += 1;
    }
    Some(inside as f64 / tested as f64)
}

/// The mean `up · Z` of the cameras' image-up directions (camera +Y in the
/// world).
pub fn mean_up_z(cameras: &[Camera]) -> f64 {
    if cameras.is_empty() {
        return 1.0;
    }
    let sum: f64 =
        cameras.iter().map(|c| (c.world_from_camera.rotation * Vec3::y()).dot(&Vec3::z())).sum();
    sum / cameras.len() as f64
}

/// Why a capture is not in the object frame: the frame concerned (if one)
/// and what is wrong, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct OffFrame {
    pub frame: Option<usize>,
    pub message: String,
}

/// Checks frames `(mask, width, height, camera)` against the object frame
/// of radius `radius` (module docs); the first problem found, if any.
pub fn check_object_frame(
    frames: &[(&[f32], usize, usize, &Camera)],
    radius: f64,
) -> Result<(), OffFrame> {
    let hint = "art reconstruct needs the object at the origin inside a sphere of radius 1 with \
                +Z up (FORMATS.md); move, scale or rotate the cameras so that it is (automatic \
                normalisation is not built yet)";
    for (i, &(mask, w, h, camera)) in frames.iter().enumerate() {
        let d = camera.origin().norm();
        if d <= radius {
            return Err(OffFrame {
                frame: Some(i),
                message: format!(
                    "the camera stands {d:.3} from the origin, inside the object's sphere of \
                     radius {radius}; {hint}"
                ),
            });
        }
        let r = SPHERE_MARGIN * radius;
        if let Some(share) = mask_share_in_sphere(mask, w, h, camera, r) {
            if share < MIN_MASK_IN_SPHERE {
                return Err(OffFrame {
                    frame: Some(i),
                    message: format!(
                        "only {:.0}% of its mask falls inside the image of the sphere of radius \
                         {r} around the origin (at least {:.0}% is needed); {hint}",
                        100.0 * share,
                        100.0 * MIN_MASK_IN_SPHERE
                    ),
                });
            }
        }
    }
    let cameras: Vec<Camera> = frames.iter().map(|f| *f.3).collect();
    let up = mean_up_z(&cameras);
    if up < MIN_MEAN_UP {
        return Err(OffFrame {
            frame: None,
            message: format!(
                "the cameras' image-up directions do not lean towards +Z (mean up·Z = {up:.2}, at \
                 least {MIN_MEAN_UP} is needed): the object is not upright; {hint}"
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::Intrinsics;
    use art_core::nalgebra::{Translation3, UnitQuaternion};
    use art_core::Isometry;

    /// The mask a camera sees of a ball of radius `ball` at `centre`.
    fn ball_mask(camera: &Camera, centre: Vec3, ball: f64) -> Vec<f32> {
        let (w, h) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
        (0..w * h)
            .map(|i| {
                let ray = camera.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let t = (centre - ray.origin).dot(&ray.direction).max(0.0);
                let hit = (ray.origin + ray.direction * t - centre).norm() <= ball;
                if hit {
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    fn cameras(shift: Vec3, scale: f64) -> Vec<Camera> {
        let k = Intrinsics::from_fov(48, 48, 0.7);
        [(0.3, -3.0, 1.0), (-2.0, -2.2, 0.8), (2.5, -1.5, 1.4)]
            .into_iter()
            .map(|(x, y, z)| Camera::look_at(k, Vec3::new(x, y, z) * scale + shift, shift))
            .collect()
    }

    fn check(cams: &[Camera], centre: Vec3, ball: f64) -> Result<(), OffFrame> {
        let masks: Vec<Vec<f32>> = cams.iter().map(|c| ball_mask(c, centre, ball)).collect();
        let frames: Vec<(&[f32], usize, usize, &Camera)> =
            masks.iter().zip(cams).map(|(m, c)| (m.as_slice(), 48, 48, c)).collect();
        check_object_frame(&frames, 1.0)
    }

    #[test]
    fn a_ball_in_the_unit_sphere_is_in_frame_and_moved_or_scaled_captures_are_not() {
        // The object (a ball of radius 0.8 at the origin) seen as FORMATS.md says.
        check(&cameras(Vec3::zeros(), 1.0), Vec3::zeros(), 0.8).expect("in frame");
        // A sphere's image is exactly the rays within its radius.
        let cam = &cameras(Vec3::zeros(), 1.0)[0];
        let m = ball_mask(cam, Vec3::zeros(), 1.5);
        assert_eq!(mask_share_in_sphere(&m, 48, 48, cam, 1.5), Some(1.0));
        // Every camera moved by +100 (the object with them): off frame.
        let shift = Vec3::repeat(100.0);
        let e = check(&cameras(shift, 1.0), shift, 0.8).expect_err("translated");
        assert_eq!(e.frame, Some(0));
        assert!(e.message.contains("inside the image of the sphere"), "{}", e.message);
        // Scaled ×100: the object is 100 times larger than the sphere.
        let e = check(&cameras(Vec3::zeros(), 100.0), Vec3::zeros(), 80.0).expect_err("scaled");
        assert!(e.message.contains("0% of its mask"), "{}", e.message);
        // Scaled ×0.01: the cameras stand inside the sphere.
        let e = check(&cameras(Vec3::zeros(), 0.01), Vec3::zeros(), 0.008).expect_err("small");
        assert!(e.message.contains("inside the object's sphere"), "{}", e.message);
    }

    #[test]
    fn a_capture_rotated_onto_its_side_is_not_upright() {
        let turn = Isometry::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vec3::y_axis(), 0.5 * std::f64::consts::PI),
        );
        let upright = cameras(Vec3::zeros(), 1.0);
        assert!(mean_up_z(&upright) > 0.9);
        let sideways: Vec<Camera> = upright
            .iter()
            .map(|c| Camera { world_from_camera: turn * c.world_from_camera, ..*c })
            .collect();
        let e = check(&sideways, Vec3::zeros(), 0.8).expect_err("sideways");
        assert!(e.frame.is_none() && e.message.contains("not upright"), "{}", e.message);
    }
}
