//! The two heads (paper Sec. 3.2, "Decoding part properties") and the remaps
//! of the articulation outputs, each equation in one function.

use crate::config::ModelConfig;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::{gelu, sigmoid};
use burn::tensor::{Device, Tensor};

/// Box centre `B_center = 2r·ψ(B̂_center) − r` (paper Eq. for `B_p`).
pub fn remap_center(raw: Tensor<2>, r: f64) -> Tensor<2> {
    sigmoid(raw) * (2.0 * r) - r
}

/// Box size `B_size = 2r·ψ(B̂_size)` (paper Eq. for `B_p`).
pub fn remap_size(raw: Tensor<2>, r: f64) -> Tensor<2> {
    sigmoid(raw) * (2.0 * r)
}

/// Axis `D = D̂ / ‖D̂‖₂` (paper Eq. for `D_p`); a tiny epsilon keeps a zero
/// output finite.
pub fn remap_axis(raw: Tensor<2>) -> Tensor<2> {
    let norm = raw.clone().powf_scalar(2.0).sum_dim(1).sqrt() + 1e-8;
    raw / norm
}

/// Pivot `O = 2r·ψ(Ô) − r` (paper Eq. for `O_p`).
pub fn remap_pivot(raw: Tensor<2>, r: f64) -> Tensor<2> {
    sigmoid(raw) * (2.0 * r) - r
}

/// Dynamics `S = 2·ψ(Ŝ) − 1 ∈ [-1, 1]` (paper Eq. for `S_p`).
pub fn remap_dynamics(raw: Tensor<2>) -> Tensor<2> {
    sigmoid(raw) * 2.0 - 1.0
}

/// Upper joint limit `U = ψ(Û) ∈ (0, 1)`, in the normalised units of `S`
/// (physical limit `2π·U` revolute, `2r·U` prismatic). Beyond the paper (see
/// `ModelConfig::limit_output`); the sigmoid keeps it in the range that `S`
/// can express for an opening motion (`S ≥ 0`).
pub fn remap_limit(raw: Tensor<2>) -> Tensor<2> {
    sigmoid(raw)
}

/// Standard deviation of the plane head's initial weights. burn's default
/// (Kaiming-uniform, std ≈ 0.05 at `dim` 128) starts every part's field as
/// texel-level noise of amplitude ≈ 1 around the SDF prior, which the
/// network must first unlearn; ten times smaller, the field starts as the
/// prior sphere and grows smooth structure from the rendering gradients
/// (on the overfit benchmark, docs/experiments.md: per-part PSNR +2.7 dB and
/// field-render PSNR +1.5 dB after 300 steps).
pub const PLANE_INIT_STD: f64 = 0.005;

/// Part tokens → hexa-planes. Each of a slot's `3g²` plane tokens fills its
/// cell of the ± planes of its pair with an `u × u` patch of `C` channels
/// (a linear map per token, i.e. a transposed convolution with kernel and
/// stride `u`, as LRM-style triplane decoders do).
#[derive(Module, Debug)]
pub struct PlaneHead {
    pub proj: Linear,
    /// With `ModelConfig::plane_refine > 0`: a residual convolution over
    /// each unpatchified plane (beyond the paper; see [`PlaneRefine`]).
    pub refine: Option<PlaneRefine>,
}

/// A residual refinement of the unpatchified planes: `x + conv₃ₓ₃(gelu(
/// conv₃ₓ₃(x)))`, per plane, `C → hidden → C` channels. The linear
/// unpatchify makes every token's `u × u` block on its own, so the planes
/// are blocky and not continuous across blocks, and every block lies in the
/// `dim`-wide span of one shared matrix; the convolution mixes neighbouring
/// texels across block borders (the LRM family's convolutional upsamplers do
/// the same). Its last layer starts at zero: an identity at init.
#[derive(Module, Debug)]
pub struct PlaneRefine {
    pub conv1: Conv2d,
    pub conv2: Conv2d,
}

impl PlaneRefine {
    fn new(channels: usize, hidden: usize, device: &Device) -> Self {
        let conv = |i: usize, o: usize| {
            Conv2dConfig::new([i, o], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        };
        PlaneRefine {
            conv1: conv(channels, hidden).init(device),
            conv2: conv(hidden, channels).with_initializer(Initializer::Zeros).init(device),
        }
    }

    /// `[B, C, R, R]` → `[B, C, R, R]`.
    pub fn forward(&self, planes: Tensor<4>) -> Tensor<4> {
        planes.clone() + self.conv2.forward(gelu(self.conv1.forward(planes)))
    }
}

impl PlaneHead {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        let u = cfg.plane_upsample;
        PlaneHead {
            proj: LinearConfig::new(cfg.dim, 2 * cfg.plane_channels * u * u)
                .with_initializer(Initializer::Normal { mean: 0.0, std: PLANE_INIT_STD })
                .init(device),
            refine: (cfg.plane_refine > 0)
                .then(|| PlaneRefine::new(cfg.plane_channels, cfg.plane_refine, device)),
        }
    }

    /// `plane_tokens`: `[P, 3g², dim]` (pair-major: xy, yz, xz; then row-major
    /// over the g×g grid). Returns `[P, 6, C, R, R]` with `R = g·u`, planes in
    /// the order `[xy+, xy−, yz+, yz−, xz+, xz−]` (DESIGN.md). Token `(i, j)`
    /// of a pair covers plane rows `i·u..` (the pair's second axis) and columns
    /// `j·u..` (its first axis).
    pub fn forward(&self, plane_tokens: Tensor<3>, cfg: &ModelConfig) -> Tensor<5> {
        let [p, _, _] = plane_tokens.dims();
        let (g, u, c) = (cfg.plane_grid, cfg.plane_upsample, cfg.plane_channels);
        let x = self.proj.forward(plane_tokens); // [P, 3g², 2·C·u·u]
                                                 // [P, pair, i, j, sign, C, di, dj] → [P, pair, sign, C, i, di, j, dj]
        let x = x.reshape([p * 3, g, g, 2, c, u, u]);
        let x = x.permute([0, 3, 4, 1, 5, 2, 6]);
        let r = g * u;
        match &self.refine {
            Some(refine) => refine.forward(x.reshape([p * 6, c, r, r])).reshape([p, 6, c, r, r]),
            None => x.reshape([p, 6, c, r, r]),
        }
    }
}

/// Articulation token → the `14 + T` articulation outputs plus the existence
/// logit (and the upper limit, with `limit_output`), by a two-layer MLP.
#[derive(Module, Debug)]
pub struct ArticulationHead {
    pub fc1: Linear,
    pub fc2: Linear,
}

impl ArticulationHead {
    pub fn new(cfg: &ModelConfig, device: &Device) -> Self {
        ArticulationHead {
            fc1: LinearConfig::new(cfg.dim, cfg.dim).init(device),
            fc2: LinearConfig::new(cfg.dim, cfg.articulation_outputs()).init(device),
        }
    }

    /// `[P, dim]` → raw outputs `[P, ModelConfig::articulation_outputs]`.
    pub fn forward(&self, tokens: Tensor<2>) -> Tensor<2> {
        self.fc2.forward(gelu(self.fc1.forward(tokens)))
    }
}
