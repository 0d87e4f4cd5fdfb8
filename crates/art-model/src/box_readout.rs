//! Beyond the paper: where a part's box-guided readout looks
//! (`ModelConfig::box_readout`).
//!
//! The readout block lets each part's articulation token query every image
//! token, and nothing tells it which of them show its part: a slot of a
//! storage unit with seven cells has to find "its" cell by attention alone,
//! and on the bundled run it mostly did not (docs/training.md, session 9:
//! its box hedges between cells, and its motion type with it). The
//! box-guided readout is a second readout and head that run after the first
//! and attend with a bias that keeps each part near where the first one put
//! its box: a token's score is lowered by the square of its distance, in
//! patches, outside the image rectangle of the part's predicted rest box.
//! So the second readout reads the type, joint and box from the part of the
//! images that the first one's box points at.
//!
//! The rest box (not the box posed at each state) is used on purpose:
//! posing needs the motion type, which is what the second pass is for.

use crate::config::ModelConfig;
use art_core::camera::Camera;
use art_core::Vec3;

/// The lowest bias (a token this many squared patches away is as good as
/// masked: `e^-30`), so that the scores stay finite.
pub const BIAS_FLOOR: f32 = -30.0;

/// The attention bias of the box-guided readout: `[P, V·p²]`, row-major,
/// for the `P` boxes (centre, size, in the rest-state object frame, the
/// frame of the cameras) and the `V` views, `p` patches per side. For
/// part `k` and the patch in row `i`, column `j` of view `v` (token
/// `v·p² + i·p + j`, the image encoder's order), the bias is
/// `max(−(d/s)², BIAS_FLOOR)`, where `s` is the patch size in pixels and
/// `d` the pixel distance from the patch centre to the rectangle that bounds
/// the projections of the box's 8 corners in view `v` (0 inside it). A view
/// with a corner behind (or at) its camera gets no bias for that box.
pub fn box_attention_bias(
    center: &[[f32; 3]],
    size: &[[f32; 3]],
    cameras: &[Camera],
    cfg: &ModelConfig,
) -> Vec<f32> {
    let p = cfg.patches_per_side();
    let s = cfg.patch_size as f64;
    let per_view = p * p;
    let mut out = vec![0.0f32; center.len() * cameras.len() * per_view];
    for (k, (c, e)) in center.iter().zip(size).enumerate() {
        for (v, camera) in cameras.iter().enumerate() {
            let Some([x0, x1, y0, y1]) = projected_rectangle(c, e, camera) else { continue };
            let row = &mut out[(k * cameras.len() + v) * per_view..][..per_view];
            for i in 0..p {
                for j in 0..p {
                    let (px, py) = ((j as f64 + 0.5) * s, (i as f64 + 0.5) * s);
                    let dx = (x0 - px).max(px - x1).max(0.0);
                    let dy = (y0 - py).max(py - y1).max(0.0);
                    let d2 = (dx * dx + dy * dy) / (s * s);
                    row[i * p + j] = (-d2 as f32).max(BIAS_FLOOR);
                }
            }
        }
    }
    out
}

/// `[x_min, x_max, y_min, y_max]` in pixels of the projected corners of the
/// box, or `None` if one of them is behind the camera.
fn projected_rectangle(center: &[f32; 3], size: &[f32; 3], camera: &Camera) -> Option<[f64; 4]> {
    let mut r = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    for corner in 0..8 {
        let sign = |axis: usize| if corner >> axis & 1 == 1 { 0.5 } else { -0.5 };
        let p = Vec3::new(
            center[0] as f64 + sign(0) * size[0] as f64,
            center[1] as f64 + sign(1) * size[1] as f64,
            center[2] as f64 + sign(2) * size[2] as f64,
        );
        let (x, y, _) = camera.project(&p)?;
        r = [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)];
    }
    r.iter().all(|v| v.is_finite()).then_some(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::Intrinsics;

    /// A camera on the −y axis looking at the origin, 64² pixels.
    fn front_camera() -> Camera {
        let k = Intrinsics::from_fov(64, 64, 0.8);
        Camera::look_at(k, Vec3::new(0.0, -4.0, 0.0), Vec3::zeros())
    }

    #[test]
    fn the_bias_is_zero_inside_the_projected_box_and_the_squared_patch_distance_outside() {
        let cfg = ModelConfig::tiny();
        let (p, s) = (cfg.patches_per_side(), cfg.patch_size as f64);
        let cam = front_camera();
        // A thin panel in the plane y = 0, facing the camera: its rectangle
        // is the projection of its face.
        let (c, e) = ([0.2f32, 0.0, -0.1], [0.4f32, 0.0, 0.3]);
        let bias = box_attention_bias(&[c], &[e], &[cam], &cfg);
        assert_eq!(bias.len(), p * p);
        let (a, b) = (
            cam.project(&Vec3::new(0.0, 0.0, 0.05)).unwrap(),
            cam.project(&Vec3::new(0.4, 0.0, -0.25)).unwrap(),
        );
        let (x0, x1, y0, y1) = (a.0.min(b.0), a.0.max(b.0), a.1.min(b.1), a.1.max(b.1));
        for i in 0..p {
            for j in 0..p {
                let (px, py) = ((j as f64 + 0.5) * s, (i as f64 + 0.5) * s);
                let dx = if px < x0 {
                    x0 - px
                } else if px > x1 {
                    px - x1
                } else {
                    0.0
                };
                let dy = if py < y0 {
                    y0 - py
                } else if py > y1 {
                    py - y1
                } else {
                    0.0
                };
                let want = (-(dx * dx + dy * dy) / (s * s)).max(BIAS_FLOOR as f64);
                let got = bias[i * p + j] as f64;
                assert!((got - want).abs() < 1e-4, "patch ({i}, {j}): {got} vs {want}");
            }
        }
        // Some patches are inside, some far outside.
        assert!(bias.iter().any(|&v| v == 0.0));
        assert!(bias.iter().any(|&v| v < -4.0));
        // Right of the object centre and below it, as the camera sees it
        // (+x to the right, +z up).
        let inside: Vec<usize> = (0..p * p).filter(|&t| bias[t] == 0.0).collect();
        assert!(inside.iter().all(|t| t % p >= p / 2));
        assert!(inside.iter().any(|t| t / p >= p / 2));
    }

    #[test]
    fn a_box_behind_a_camera_gets_no_bias_in_that_view_and_views_come_in_order() {
        let cfg = ModelConfig::tiny();
        let p2 = cfg.patches_per_side().pow(2);
        let cam = front_camera();
        let behind = ([0.0f32, -5.0, 0.0], [0.2f32, 0.2, 0.2]);
        let small = ([0.0f32, 0.0, 0.0], [0.1f32, 0.1, 0.1]);
        let bias =
            box_attention_bias(&[behind.0, small.0], &[behind.1, small.1], &[cam, cam], &cfg);
        assert_eq!(bias.len(), 2 * 2 * p2);
        assert!(bias[..2 * p2].iter().all(|&v| v == 0.0));
        // The small box in the image centre: the corner patches are far.
        let second = &bias[2 * p2..3 * p2];
        assert!(second[0] < -10.0 && second[p2 - 1] < -10.0);
        assert_eq!(second, &bias[3 * p2..]);
    }
}
