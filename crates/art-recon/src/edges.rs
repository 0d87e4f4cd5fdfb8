//! The heading of a capture's object from its images' edges, for the
//! estimated object frame (issue 28). Articulated furniture is built of
//! boxes: the edges of its doors, drawers, panels and handles run along
//! its own axes. Every image edge is the image of a 3D line in the plane
//! through the camera centre and that edge; if the line is horizontal, the
//! plane and "up" fix its direction. Votes of all edge pixels of all views,
//! taken modulo 90°, peak at the object's heading: a finer estimate than
//! the silhouettes' box ([`crate::frame::estimate_object_frame`]), which
//! sees only the outline through a few views, and one that round objects
//! (few straight edges) do not give, which is what the concentration of
//! the votes tells.
//!
//! Only the images' luminance votes, not the masks: a mask's outline is a
//! staircase whose gradients lean towards the pixel grid (on the 240
//! validation captures re-posed, the masks' votes took the mean heading
//! error from 7.7° to 8.3°, docs/experiments.md).

use crate::frame::{any_horizontal, nearest_face, object_axes, EstimatedFrame, MaskView};
use art_core::camera::Camera;
use art_core::Vec3;

/// The least Sobel gradient magnitude of the luminance (in `[0, 1]` per
/// pixel, a unit step gives 4) that votes.
const MIN_GRADIENT: f64 = 0.2;
/// An edge within this cosine of the image of "up" where it lies is taken
/// for a vertical line and does not vote (its plane holds "up", so it says
/// nothing of the heading). 0.9 (26°) rather than tighter: on the 240
/// re-posed validation captures, 0.97 left the mean error of the edges'
/// heading at 7.7°, 0.9 gave 5.3°, 0.8 5.0° and 0.7 5.8°; 0.9 and 0.8
/// tie once gated by [`MIN_CONCENTRATION`].
const VERTICAL_COS: f64 = 0.9;
/// The votes within this angle (degrees, modulo 90°) of the heading are the
/// ones averaged, in a few rounds from the mean of them all.
const BAND_DEG: f64 = 20.0;
/// The least concentration of the votes ([`EdgeHeading::concentration`])
/// for the edges to give the heading. The round categories' captures
/// (buckets, trash cans, toilets) score 0.06–0.11 on average, the box-like
/// ones 0.19–0.33; chosen on the 240 re-posed validation captures
/// (docs/experiments.md).
pub const MIN_CONCENTRATION: f64 = 0.25;

/// The heading that the edges give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeHeading {
    /// A horizontal unit vector along one of the object's axes (the other
    /// is `up × axis`): the heading modulo 90°.
    pub axis: Vec3,
    /// How strongly the votes agree: the length of their weighted mean
    /// of `exp(4iθ)`, 0 (any heading) to 1 (every vote on one).
    pub concentration: f64,
}

/// The direction of the 3D line imaged at pixel `(px, py)` of `camera`
/// along the image direction `(tx, ty)`, if that line is horizontal: the
/// line lies in the plane through the camera centre and both rays, so it
/// is perpendicular to the plane's normal `n` and to `up`, i.e. along
/// `n × up`. `None` where the plane is near horizontal (the camera at the
/// line's height), which leaves the direction free.
pub fn horizontal_line_direction(
    camera: &Camera,
    (px, py): (f64, f64),
    (tx, ty): (f64, f64),
    up: &Vec3,
) -> Option<Vec3> {
    let a = camera.ray_through(px, py).direction;
    let b = camera.ray_through(px + tx, py + ty).direction;
    let n = a.cross(&b).try_normalize(1e-12)?;
    let d = n.cross(up);
    (d.norm() > 0.2).then_some(d)
}

/// The heading from the edges of `frames`' images (`rgbs[i]` the row-major
/// interleaved RGB in `[0, 1]` of `frames[i]`, its mask used only to keep
/// to the pixels on or next to the object), with `up` a unit vector and
/// `centre` the object's centre. `None` without any edge that votes.
pub fn edge_heading(
    frames: &[MaskView],
    rgbs: &[&[f32]],
    up: &Vec3,
    centre: &Vec3,
) -> Option<EdgeHeading> {
    let e1 = any_horizontal(up);
    let e2 = up.cross(&e1);
    // (azimuth of the line about `up`, weight).
    let mut votes: Vec<(f64, f64)> = vec![];
    for (&(mask, w, h, camera), rgb) in frames.iter().zip(rgbs) {
        if w < 3 || h < 3 || rgb.len() < 3 * w * h || mask.len() < w * h {
            continue;
        }
        let lum: Vec<f64> = rgb
            .chunks_exact(3)
            .take(w * h)
            .map(|c| 0.3 * c[0] as f64 + 0.59 * c[1] as f64 + 0.11 * c[2] as f64)
            .collect();
        let range = (camera.origin() - centre).norm();
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let at = |dx: usize, dy: usize| lum[(y + dy - 1) * w + x + dx - 1];
                if !(0..9).any(|k| mask[(y + k / 3 - 1) * w + x + k % 3 - 1] > 0.5) {
                    continue;
                }
                let gx =
                    at(2, 0) + 2.0 * at(2, 1) + at(2, 2) - at(0, 0) - 2.0 * at(0, 1) - at(0, 2);
                let gy =
                    at(0, 2) + 2.0 * at(1, 2) + at(2, 2) - at(0, 0) - 2.0 * at(1, 0) - at(2, 0);
                let g = gx.hypot(gy);
                if g < MIN_GRADIENT {
                    continue;
                }
                // The edge runs across the gradient.
                let (tx, ty) = (-gy / g, gx / g);
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                // The image of "up" at the object's range through this pixel.
                let ray = camera.ray_through(px, py);
                let foot = ray.origin + ray.direction * range;
                let (Some(a), Some(b)) =
                    (camera.project(&foot), camera.project(&(foot + up * 0.05 * range)))
                else {
                    continue;
                };
                let (vx, vy) = (b.0 - a.0, b.1 - a.1);
                let v = vx.hypot(vy);
                if v < 1e-9 || ((tx * vx + ty * vy) / v).abs() > VERTICAL_COS {
                    continue;
                }
                let Some(d) = horizontal_line_direction(camera, (px, py), (tx, ty), up) else {
                    continue;
                };
                // A well-conditioned plane (far from horizontal) weighs more.
                votes.push((d.dot(&e2).atan2(d.dot(&e1)), g * d.norm_squared()));
            }
        }
    }
    let (theta, concentration) = heading_of_votes(&votes)?;
    Some(EdgeHeading { axis: e1 * theta.cos() + e2 * theta.sin(), concentration })
}

/// The heading modulo 90° of weighted azimuth votes `(θ, w)`: the
/// direction of their weighted mean of `exp(4iθ)`, refined over the votes
/// within [`BAND_DEG`] of it; with the concentration of them all (the
/// mean's length). `None` without weight.
fn heading_of_votes(votes: &[(f64, f64)]) -> Option<(f64, f64)> {
    let mean = |near: &dyn Fn(f64) -> bool| {
        let (mut c, mut s, mut total) = (0.0, 0.0, 0.0);
        for &(t, w) in votes.iter().filter(|v| near(v.0)) {
            c += w * (4.0 * t).cos();
            s += w * (4.0 * t).sin();
            total += w;
        }
        (total > 0.0).then(|| (s.atan2(c) / 4.0, c.hypot(s) / total))
    };
    let (mut theta, concentration) = mean(&|_| true)?;
    let band = (4.0 * BAND_DEG.to_radians()).cos();
    for _ in 0..5 {
        let t0 = theta;
        theta = mean(&|t| (4.0 * (t - t0)).cos() > band).map_or(t0, |m| m.0);
    }
    Some((theta, concentration))
}

/// Turns `frame`'s heading onto the edges' when they agree enough
/// ([`MIN_CONCENTRATION`]): its front becomes the face of `heading` nearest
/// the middle of the cameras' arc ([`EstimatedFrame::seen_from`]), as the
/// silhouettes' faces are chosen, its up and the rest unchanged. Whether
/// it was turned.
pub fn turn_to_edges(frame: &mut EstimatedFrame, heading: &EdgeHeading) -> bool {
    if heading.concentration < MIN_CONCENTRATION {
        return false;
    }
    let up = frame.capture_from_object.rotation * Vec3::z();
    let axis = (heading.axis - up * heading.axis.dot(&up)).normalize();
    let front = nearest_face(&axis, &up, &frame.seen_from);
    frame.capture_from_object.rotation = object_axes(&up, &front);
    frame.front_from = "images' edges";
    true
}

/// [`edge_heading`] of `frames` and `rgbs` (as there) about `frame`'s up
/// and centre, and [`turn_to_edges`] with it: the step that `art
/// reconstruct` takes after [`crate::frame::estimate_object_frame`].
/// Whether the frame was turned.
pub fn turn_frame_to_edges(
    frame: &mut EstimatedFrame,
    frames: &[MaskView],
    rgbs: &[&[f32]],
) -> bool {
    let s = &frame.capture_from_object;
    let up = s.rotation * Vec3::z();
    edge_heading(frames, rgbs, &up, &s.translation).is_some_and(|h| turn_to_edges(frame, &h))
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::Intrinsics;

    /// 128² views of an upright box (centre at the origin, first axis at
    /// `yaw`, half-extents `half`) on white, each face a grey of its own:
    /// (masks, RGB images, cameras).
    fn shaded_box(yaw: f64, half: Vec3) -> (Vec<Vec<f32>>, Vec<Vec<f32>>, Vec<Camera>) {
        let axes = [
            Vec3::new(yaw.cos(), yaw.sin(), 0.0),
            Vec3::new(-yaw.sin(), yaw.cos(), 0.0),
            Vec3::z(),
        ];
        let k = Intrinsics::from_fov(128, 128, 0.7);
        let cams: Vec<Camera> = [(-50.0f64, 25.0f64), (-15.0, 35.0), (20.0, 15.0), (55.0, 30.0)]
            .iter()
            .map(|&(az, el)| {
                let (az, el) = (az.to_radians(), el.to_radians());
                let eye = Vec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin()) * 3.5;
                Camera::look_at(k, eye, Vec3::zeros())
            })
            .collect();
        let (mut masks, mut rgbs) = (vec![], vec![]);
        for cam in &cams {
            let (mut mask, mut rgb) = (vec![0.0f32; 128 * 128], vec![1.0f32; 3 * 128 * 128]);
            // 4×4 samples a pixel, as a renderer's anti-aliasing would.
            for i in 0..128 * 128 {
                let (mut cover, mut grey) = (0.0f32, 0.0f32);
                for sub in 0..16 {
                    let (sx, sy) =
                        ((sub % 4) as f64 * 0.25 + 0.125, (sub / 4) as f64 * 0.25 + 0.125);
                    let ray = cam.ray_through((i % 128) as f64 + sx, (i / 128) as f64 + sy);
                    // Slab test; the face entered is the slab entered last.
                    let (mut near, mut far, mut face) = (0.0f64, f64::INFINITY, 0);
                    for k in 0..3 {
                        let (o, d) = (ray.origin.dot(&axes[k]), ray.direction.dot(&axes[k]));
                        let (t0, t1) = ((-half[k] - o) / d, (half[k] - o) / d);
                        if t0.min(t1) > near {
                            near = t0.min(t1);
                            face = 2 * k + usize::from(t0 > t1);
                        }
                        far = far.min(t0.max(t1));
                    }
                    if near <= far {
                        cover += 1.0 / 16.0;
                        grey += [0.2, 0.35, 0.5, 0.65, 0.8, 0.45][face] / 16.0;
                    } else {
                        grey += 1.0 / 16.0;
                    }
                }
                mask[i] = if cover > 0.5 { 1.0 } else { 0.0 };
                rgb[3 * i..3 * i + 3].fill(grey);
            }
            masks.push(mask);
            rgbs.push(rgb);
        }
        (masks, rgbs, cams)
    }

    /// The angle between two horizontal directions modulo 90°, in degrees.
    fn off_mod_90(a: &Vec3, b: &Vec3) -> f64 {
        let off = a.dot(b).abs().min(1.0).acos().to_degrees();
        off.min(90.0 - off)
    }

    #[test]
    fn a_horizontal_line_is_found_from_its_image() {
        let cam = Camera::look_at(
            Intrinsics::from_fov(64, 64, 0.8),
            Vec3::new(1.0, -3.0, 1.5),
            Vec3::zeros(),
        );
        let dir = Vec3::new(0.6, 0.8, 0.0);
        let (p, q) = (Vec3::new(-0.1, 0.05, 0.2), Vec3::new(-0.1, 0.05, 0.2) + dir * 0.3);
        let (a, b) = (cam.project(&p).expect("in front"), cam.project(&q).expect("in front"));
        let (tx, ty) = ((b.0 - a.0), (b.1 - a.1));
        let n = tx.hypot(ty);
        let d = horizontal_line_direction(&cam, (a.0, a.1), (tx / n, ty / n), &Vec3::z())
            .expect("a plane far from horizontal");
        assert!(d.normalize().dot(&dir).abs() > 1.0 - 1e-9, "{d:?}");
    }

    #[test]
    fn a_shaded_boxs_edges_give_its_heading_and_a_round_spread_does_not() {
        for yaw_deg in [0.0f64, 17.0, 38.0, 71.0] {
            let yaw = yaw_deg.to_radians();
            let (masks, rgbs, cams) = shaded_box(yaw, Vec3::new(0.5, 0.3, 0.6));
            let frames: Vec<MaskView> =
                masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 128, 128, c)).collect();
            let rgb: Vec<&[f32]> = rgbs.iter().map(|r| r.as_slice()).collect();
            let heading = edge_heading(&frames, &rgb, &Vec3::z(), &Vec3::zeros()).expect("edges");
            let off = off_mod_90(&heading.axis, &Vec3::new(yaw.cos(), yaw.sin(), 0.0));
            assert!(off < 0.5, "yaw {yaw_deg}°: off by {off:.2}°");
            assert!(heading.concentration > MIN_CONCENTRATION, "{heading:?}");
        }
        // Votes spread evenly over the azimuths agree on nothing.
        let spread: Vec<(f64, f64)> = (0..360).map(|i| ((i as f64).to_radians(), 1.0)).collect();
        let (_, concentration) = heading_of_votes(&spread).expect("weight");
        assert!(concentration < 1e-9, "{concentration}");
    }

    #[test]
    fn turning_to_the_edges_keeps_up_and_the_side_seen_from() {
        let mut frame = EstimatedFrame {
            capture_from_object: art_core::Similarity::identity(),
            up_from: "given",
            centre_from: "masks' centroids",
            front_from: "cameras' arc",
            size_from: "widest silhouette",
            seen_from: Vec3::new(0.1, -1.0, 0.0).normalize(),
        };
        let yaw = 8f64.to_radians();
        // One of the heading's four faces is 8° from the front (−Y).
        let heading =
            EdgeHeading { axis: Vec3::new(-yaw.sin(), yaw.cos(), 0.0), concentration: 0.5 };
        assert!(turn_to_edges(&mut frame, &heading));
        let r = frame.capture_from_object.rotation;
        assert!((r * Vec3::z() - Vec3::z()).norm() < 1e-12);
        let front = r * -Vec3::y();
        assert!((front - Vec3::new(yaw.sin(), -yaw.cos(), 0.0)).norm() < 1e-12, "{front:?}");
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        assert_eq!(frame.front_from, "images' edges");
        let weak = EdgeHeading { concentration: 0.1, ..heading };
        assert!(!turn_to_edges(&mut frame, &weak));
    }
}
