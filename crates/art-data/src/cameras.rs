//! Cameras: V input views at random azimuth/elevation on a sphere in front of
//! the object, and K evenly spaced held-out views for PSNR/LPIPS, with the
//! distance and field of view chosen so the object fills most of the frame.

use art_core::camera::{Camera, Intrinsics};
use art_core::Vec3;
use rand::Rng;

/// Where cameras may stand (degrees; azimuth 0 is the front, −Y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRanges {
    pub azimuth_deg: (f64, f64),
    pub elevation_deg: (f64, f64),
    /// Vertical field of view.
    pub fov_deg: f64,
    /// Distance as a multiple of the one at which the bounding sphere just
    /// fits the frame (< 1 crops it; the object rarely fills its sphere).
    pub distance_factor: f64,
    /// Largest offset, per axis in object units, of the point an input
    /// camera looks at from the origin (0: the origin; random looks).
    pub look_at_jitter: f64,
}

impl Default for CameraRanges {
    fn default() -> Self {
        CameraRanges {
            azimuth_deg: (-70.0, 70.0),
            elevation_deg: (5.0, 45.0),
            fov_deg: 40.0,
            distance_factor: 1.05,
            look_at_jitter: 0.0,
        }
    }
}

/// Camera at `azimuth`/`elevation` (radians) looking at the origin from the
/// distance at which a sphere of `radius` fills the frame.
pub fn orbit_camera(
    res: u32,
    ranges: &CameraRanges,
    radius: f64,
    azimuth: f64,
    elevation: f64,
) -> Camera {
    orbit_camera_at(res, ranges, radius, azimuth, elevation, Vec3::zeros())
}

/// [`orbit_camera`] moved by `target`: it looks at `target` from the same
/// direction and distance.
pub fn orbit_camera_at(
    res: u32,
    ranges: &CameraRanges,
    radius: f64,
    azimuth: f64,
    elevation: f64,
    target: Vec3,
) -> Camera {
    let fov = ranges.fov_deg.to_radians();
    let distance = ranges.distance_factor * radius / (0.5 * fov).sin();
    // Azimuth 0 looks from −Y (the front); positive azimuth moves to +X.
    let dir = Vec3::new(
        azimuth.sin() * elevation.cos(),
        -azimuth.cos() * elevation.cos(),
        elevation.sin(),
    );
    Camera::look_at(Intrinsics::from_fov(res, res, fov), target + dir * distance, target)
}

/// `count` random input views.
pub fn input_cameras(
    rng: &mut impl Rng,
    count: usize,
    res: u32,
    ranges: &CameraRanges,
    radius: f64,
) -> Vec<Camera> {
    (0..count)
        .map(|_| {
            let az = rng.random_range(ranges.azimuth_deg.0..=ranges.azimuth_deg.1).to_radians();
            let el = rng.random_range(ranges.elevation_deg.0..=ranges.elevation_deg.1).to_radians();
            // Drawn only when asked for, so plain datasets keep their stream.
            let j = ranges.look_at_jitter;
            let target = if j > 0.0 {
                Vec3::from_fn(|_, _| rng.random_range(-j..=j))
            } else {
                Vec3::zeros()
            };
            orbit_camera_at(res, ranges, radius, az, el, target)
        })
        .collect()
}

/// `count` evenly spaced held-out views across the azimuth range, at the
/// middle of the elevation range.
pub fn novel_cameras(count: usize, res: u32, ranges: &CameraRanges, radius: f64) -> Vec<Camera> {
    let el = (0.5 * (ranges.elevation_deg.0 + ranges.elevation_deg.1)).to_radians();
    (0..count)
        .map(|i| {
            let f = if count == 1 { 0.5 } else { i as f64 / (count - 1) as f64 };
            let az = ranges.azimuth_deg.0 + f * (ranges.azimuth_deg.1 - ranges.azimuth_deg.0);
            orbit_camera(res, ranges, radius, az.to_radians(), el)
        })
        .collect()
}
