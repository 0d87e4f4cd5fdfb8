//! Image tokens (paper Sec. 3.2, "Encoding image tokens"): each image is cut
//! into 8×8 patches of RGB plus per-pixel Plücker rays, projected by a small
//! MLP, and a learnable stage embedding `e_t` is added to every token of
//! stage `t`.

use crate::config::ModelConfig;
use art_core::camera::Camera;
use burn::module::{Module, Param};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::activation::gelu;
use burn::tensor::{Device, Tensor, TensorData};

/// The Plücker ray `(v, v × o)` of every pixel centre, as the paper writes it
/// (`v` the unit world direction, `o` the camera centre), channel-major:
/// `[6, height, width]`, flattened.
pub fn plucker_rays(camera: &Camera, width: usize, height: usize) -> Vec<f32> {
    let o = camera.origin();
    let mut out = vec![0.0f32; 6 * width * height];
    let plane = width * height;
    for y in 0..height {
        for x in 0..width {
            let r = camera.ray_through(x as f64 + 0.5, y as f64 + 0.5);
            let v = r.direction;
            let m = v.cross(&o);
            let i = y * width + x;
            for k in 0..3 {
                out[k * plane + i] = v[k] as f32;
                out[(3 + k) * plane + i] = m[k] as f32;
            }
        }
    }
    out
}

/// One input view ready for the network: RGB in [0, 1] (the object composited
/// on its background), channel-major `[3, s, s]`, its camera at the network's
/// resolution `s`, and the state it shows.
#[derive(Debug, Clone)]
pub struct View {
    pub rgb: Vec<f32>,
    pub camera: Camera,
    pub state: usize,
}

/// Raw patch features of every view: `[views · p², 8·8·9]` where `p` is the
/// number of patches per side; per patch the RGB (mapped to [-1, 1]) and the
/// Plücker channels of its pixels, channel-major inside the patch.
pub fn patch_features(views: &[View], cfg: &ModelConfig) -> Vec<f32> {
    let s = cfg.image_size;
    let ps = cfg.patch_size;
    let p = cfg.patches_per_side();
    let feat = cfg.patch_features() - cfg.dino_features;
    let mut out = vec![0.0f32; views.len() * p * p * feat];
    for (vi, view) in views.iter().enumerate() {
        let rays = plucker_rays(&view.camera, s, s);
        for py in 0..p {
            for px in 0..p {
                let base = ((vi * p + py) * p + px) * feat;
                for c in 0..9 {
                    for dy in 0..ps {
                        for dx in 0..ps {
                            let (x, y) = (px * ps + dx, py * ps + dy);
                            let value = if c < 3 {
                                view.rgb[(c * s + y) * s + x] * 2.0 - 1.0
                            } else {
                                rays[((c - 3) * s + y) * s + x]
                            };
                            out[base + (c * ps + dy) * ps + dx] = value;
                        }
                    }
                }
            }
        }
    }
    out
}

/// Patch MLP and stage embeddings.
#[derive(Module, Debug)]
pub struct ImageEncoder {
    pub fc1: Linear,
    pub fc2: Linear,
    /// `e_t`, one row per state: `[T, dim]`.
    pub stage_embedding: Param<Tensor<2>>,
}

impl ImageEncoder {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        ImageEncoder {
            fc1: LinearConfig::new(cfg.patch_features(), cfg.dim).init(device),
            fc2: LinearConfig::new(cfg.dim, cfg.dim).init(device),
            stage_embedding: Initializer::Normal { mean: 0.0, std: 0.02 }
                .init([cfg.states, cfg.dim], device),
        }
    }

    /// Image tokens `[1, views · p², dim]` for the given views, with the
    /// DINOv2 features `[views · p², dino_features]` concatenated to the raw
    /// patch features where the config has them.
    pub fn forward_with(
        &self,
        views: &[View],
        dino: Option<Tensor<2>>,
        cfg: &ModelConfig,
        device: &Device,
    ) -> Tensor<3> {
        let p2 = cfg.patches_per_side() * cfg.patches_per_side();
        let n = views.len() * p2;
        let raw = cfg.patch_features() - cfg.dino_features;
        let mut feats =
            Tensor::<2>::from_data(TensorData::new(patch_features(views, cfg), [n, raw]), device);
        if let Some(d) = dino {
            feats = Tensor::cat(vec![feats, d], 1);
        }
        let x = self.fc2.forward(gelu(self.fc1.forward(feats)));
        // One stage index per token.
        let stage_ids: Vec<i64> =
            views.iter().flat_map(|v| std::iter::repeat_n(v.state as i64, p2)).collect();
        let ids =
            Tensor::<1, burn::tensor::Int>::from_data(TensorData::new(stage_ids, [n]), device);
        let e = self.stage_embedding.val().select(0, ids);
        (x + e).unsqueeze_dim(0)
    }

    /// Image tokens without DINOv2 features (see [`Self::forward_with`]).
    pub fn forward(&self, views: &[View], cfg: &ModelConfig, device: &Device) -> Tensor<3> {
        self.forward_with(views, None, cfg, device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::Intrinsics;
    use art_core::{Isometry, Vec3};

    #[test]
    fn plucker_rays_of_a_hand_computed_camera() {
        // Camera at (0, 0, 2) looking down −Z (identity rotation), f = 2, 2×2 image.
        let k = Intrinsics { fl_x: 2.0, fl_y: 2.0, cx: 1.0, cy: 1.0, width: 2, height: 2 };
        let cam = Camera { intrinsics: k, world_from_camera: Isometry::translation(0.0, 0.0, 2.0) };
        let r = plucker_rays(&cam, 2, 2);
        // Pixel (0, 0): centre (0.5, 0.5) → direction (−0.25, +0.25, −1) normalised.
        let d = Vec3::new(-0.25, 0.25, -1.0).normalize();
        let m = d.cross(&Vec3::new(0.0, 0.0, 2.0));
        let got = |c: usize| r[c * 4] as f64;
        for k in 0..3 {
            assert!((got(k) - d[k]).abs() < 1e-6);
            assert!((got(3 + k) - m[k]).abs() < 1e-6);
        }
        // m = v × o = (0.25·2, 0.25·2, 0)/|·| : hand-computed
        let n = (0.25f64 * 0.25 * 2.0 + 1.0).sqrt();
        assert!(
            (got(3) - 0.5 / n).abs() < 1e-6
                && (got(4) - 0.5 / n).abs() < 1e-6
                && got(5).abs() < 1e-6
        );
    }
}
