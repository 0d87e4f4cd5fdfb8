//! DINOv2 image features (Oquab et al. 2023), the paper's third kind of token
//! side information: a burn port of Hugging Face's `Dinov2Model` (ViT with
//! 14×14 patches, a CLS token, learned position embeddings, pre-LN blocks
//! with layer scale, GELU MLP and a final layer norm), whose weights are read
//! from a safetensors file under the official Hugging Face names (the files
//! of `facebook/dinov2-small` and friends):
//!
//! ```text
//! embeddings.cls_token                          [1, 1, D]
//! embeddings.mask_token                         [1, D]      (ignored)
//! embeddings.position_embeddings                [1, 1 + g², D]
//! embeddings.patch_embeddings.projection.weight [D, C, P, P] (+ .bias [D])
//! encoder.layer.{i}.norm1.{weight,bias}
//! encoder.layer.{i}.attention.attention.{query,key,value}.{weight,bias}
//! encoder.layer.{i}.attention.output.dense.{weight,bias}
//! encoder.layer.{i}.layer_scale1.lambda1        [D]
//! encoder.layer.{i}.norm2.{weight,bias}
//! encoder.layer.{i}.mlp.fc1.{weight,bias}       [D·r, D], [D·r]
//! encoder.layer.{i}.mlp.fc2.{weight,bias}       [D, D·r], [D]
//! encoder.layer.{i}.layer_scale2.lambda1        [D]
//! layernorm.{weight,bias}
//! ```
//!
//! Also accepted: the names transformers ≥ 5 uses in memory
//! (`attention.{q,k,v,o}_proj`, as written by `save_pretrained` of a model
//! built in transformers 5), a `dinov2.` prefix (the base model inside
//! `Dinov2ForImageClassification`), and f16 / bf16 tensors (converted to
//! f32). Torch `Linear` weights are `[out, in]`; burn's are `[in, out]` and
//! are transposed on load.
//!
//! The forward pass matches transformers 5.27 (`tests/dino.rs`, fixture from
//! `scripts/make_dino_fixture.py`), including the position-embedding
//! interpolation for patch grids other than the pretraining one: bicubic
//! (`F.interpolate(size=(h, w), mode="bicubic", align_corners=False)`, no
//! antialias), as `Dinov2Embeddings.interpolate_pos_encoding` does there.
//! (transformers 4.x passed a `scale_factor` with a `+0.1` offset instead,
//! which gives slightly different embeddings at other grids.)
//!
//! Not supported (an error at load): the SwiGLU MLP (`use_swiglu_ffn`, the
//! giant model) and activations other than exact GELU.
//!
//! Typical use for ART: [`Dinov2::image_features`] on RGB in [0, 1] gives
//! `[N, p·p, hidden]` patch features on ART's own `p × p` patch grid.

use crate::ModelError;
use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{LayerNorm, Linear};
use burn::tensor::activation::{gelu, softmax};
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};
use std::path::Path;

mod weights;

use weights::Source;

/// ImageNet mean of the RGB channels (what DINOv2 was trained with).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation of the RGB channels.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// The model's hyper-parameters, with Hugging Face's `Dinov2Config` names
/// and defaults, so an HF `config.json` parses directly
/// ([`Dinov2Config::from_json_file`]; unknown fields are ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Dinov2Config {
    pub hidden_size: usize,
    pub num_hidden_layers: usize,
    pub num_attention_heads: usize,
    /// MLP hidden size = `int(hidden_size · mlp_ratio)`.
    pub mlp_ratio: f64,
    pub hidden_act: String,
    pub layer_norm_eps: f64,
    /// The pretraining image size: the position embeddings cover a
    /// `(image_size / patch_size)²` grid.
    pub image_size: usize,
    pub patch_size: usize,
    pub num_channels: usize,
    pub qkv_bias: bool,
    /// Initial layer-scale value (only used by HF's random init; the loaded
    /// `lambda1` tensors are what counts).
    pub layerscale_value: f64,
    pub use_swiglu_ffn: bool,
}

impl Default for Dinov2Config {
    fn default() -> Self {
        Dinov2Config {
            hidden_size: 768,
            num_hidden_layers: 12,
            num_attention_heads: 12,
            mlp_ratio: 4.0,
            hidden_act: "gelu".into(),
            layer_norm_eps: 1e-6,
            image_size: 224,
            patch_size: 14,
            num_channels: 3,
            qkv_bias: true,
            layerscale_value: 1.0,
            use_swiglu_ffn: false,
        }
    }
}

impl Dinov2Config {
    /// ViT-S/14 as in `facebook/dinov2-small` (384 wide, 12 layers, 6 heads,
    /// 518² pretraining images: a 37 × 37 position grid).
    pub fn vit_small_14() -> Self {
        Dinov2Config {
            hidden_size: 384,
            num_hidden_layers: 12,
            num_attention_heads: 6,
            image_size: 518,
            ..Default::default()
        }
    }

    /// Reads a Hugging Face `config.json`.
    pub fn from_json_file(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| err(path, e.to_string()))?;
        let cfg: Self =
            serde_json::from_str(&text).map_err(|e| err(path, format!("DINOv2 config: {e}")))?;
        cfg.validate().map_err(|m| err(path, m))?;
        Ok(cfg)
    }

    /// The MLP hidden size (`int(hidden_size · mlp_ratio)` as in HF).
    pub fn mlp_hidden(&self) -> usize {
        (self.hidden_size as f64 * self.mlp_ratio) as usize
    }

    /// Patches per side of the pretraining grid (of the position embeddings).
    pub fn position_grid(&self) -> usize {
        self.image_size / self.patch_size.max(1)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.hidden_size == 0 || self.num_attention_heads == 0 || self.patch_size == 0 {
            return Err(
                "DINOv2 config: hidden_size, num_attention_heads and patch_size must be positive"
                    .into(),
            );
        }
        if !self.hidden_size.is_multiple_of(self.num_attention_heads) {
            return Err(format!(
                "DINOv2 config: hidden_size {} is not a multiple of num_attention_heads {}",
                self.hidden_size, self.num_attention_heads
            ));
        }
        if self.position_grid() == 0 {
            return Err(format!(
                "DINOv2 config: image_size {} is smaller than patch_size {}",
                self.image_size, self.patch_size
            ));
        }
        if self.mlp_hidden() == 0 || self.num_channels == 0 {
            return Err("DINOv2 config: empty MLP or no input channels".into());
        }
        if self.use_swiglu_ffn {
            return Err("DINOv2 config: the SwiGLU MLP (use_swiglu_ffn) is not supported".into());
        }
        if self.hidden_act != "gelu" {
            return Err(format!(
                "DINOv2 config: hidden_act `{}` is not supported (only `gelu`)",
                self.hidden_act
            ));
        }
        Ok(())
    }
}

fn err(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Checkpoint { path: path.to_path_buf(), message: message.into() }
}

/// Multi-head self-attention (`attention.attention.{query,key,value}` and
/// `attention.output.dense`).
#[derive(Module, Debug)]
pub struct Dinov2Attention {
    pub query: Linear,
    pub key: Linear,
    pub value: Linear,
    pub dense: Linear,
    #[module(skip)]
    pub heads: usize,
}

impl Dinov2Attention {
    /// `[N, L, D] → [N, L, D]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [n, l, d] = x.dims();
        let h = self.heads;
        let dh = d / h;
        let split = |t: Tensor<3>| t.reshape([n, l, h, dh]).swap_dims(1, 2);
        let q = split(self.query.forward(x.clone())) * (1.0 / (dh as f64).sqrt());
        let k = split(self.key.forward(x.clone()));
        let v = split(self.value.forward(x));
        let y = softmax(q.matmul(k.swap_dims(2, 3)), 3).matmul(v);
        self.dense.forward(y.swap_dims(1, 2).reshape([n, l, d]))
    }
}

/// One encoder layer (`encoder.layer.{i}`): pre-LN attention and MLP, each
/// scaled by its layer scale before the residual add.
#[derive(Module, Debug)]
pub struct Dinov2Layer {
    pub norm1: LayerNorm,
    pub attention: Dinov2Attention,
    pub layer_scale1: Param<Tensor<1>>,
    pub norm2: LayerNorm,
    pub fc1: Linear,
    pub fc2: Linear,
    pub layer_scale2: Param<Tensor<1>>,
}

impl Dinov2Layer {
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let d = x.dims()[2];
        let ls1 = self.layer_scale1.val().reshape([1, 1, d]);
        let ls2 = self.layer_scale2.val().reshape([1, 1, d]);
        let x = x.clone() + self.attention.forward(self.norm1.forward(x)) * ls1;
        let m = self.fc2.forward(gelu(self.fc1.forward(self.norm2.forward(x.clone()))));
        x + m * ls2
    }
}

/// Hugging Face's `Dinov2Model` (without the pooler, which is only
/// `last_hidden_state[:, 0]`). Built by [`Dinov2::load`]; frozen (its
/// parameters require no gradient).
#[derive(Module, Debug)]
pub struct Dinov2 {
    pub patch_embed: Conv2d,
    pub cls_token: Param<Tensor<3>>,
    pub position_embeddings: Param<Tensor<3>>,
    pub layers: Vec<Dinov2Layer>,
    pub layernorm: LayerNorm,
    #[module(skip)]
    pub config: Dinov2Config,
}

impl Dinov2 {
    /// Reads the weights from the safetensors file `path` (official HF
    /// names; see the module docs). A missing tensor, a wrong shape or an
    /// unsupported dtype is an error naming the tensor and the file.
    pub fn load(path: &Path, cfg: &Dinov2Config, device: &Device) -> Result<Self, ModelError> {
        cfg.validate().map_err(|m| err(path, m))?;
        let bytes =
            std::fs::read(path).map_err(|e| err(path, format!("reading DINOv2 weights: {e}")))?;
        let st = SafeTensors::deserialize(&bytes)
            .map_err(|e| err(path, format!("not a safetensors file: {e}")))?;
        let prefix = if st.tensor("embeddings.cls_token").is_err()
            && st.tensor("dinov2.embeddings.cls_token").is_ok()
        {
            "dinov2."
        } else {
            ""
        };
        let src = Source { st, path: path.to_path_buf(), prefix, device: device.clone() };
        let d = cfg.hidden_size;
        let c = cfg.num_channels;
        let p = cfg.patch_size;
        let g = cfg.position_grid();
        let r = cfg.mlp_hidden();

        let mut patch_embed = Conv2dConfig::new([c, d], [p, p]).with_stride([p, p]).init(device);
        patch_embed.weight = Param::from_tensor(
            src.tensor(&["embeddings.patch_embeddings.projection.weight"], [d, c, p, p])?,
        );
        patch_embed.bias = Some(Param::from_tensor(
            src.tensor(&["embeddings.patch_embeddings.projection.bias"], [d])?,
        ));
        let cls_token = Param::from_tensor(src.tensor(&["embeddings.cls_token"], [1, 1, d])?);
        let position_embeddings =
            Param::from_tensor(src.tensor(&["embeddings.position_embeddings"], [1, 1 + g * g, d])?);

        let mut layers = Vec::with_capacity(cfg.num_hidden_layers);
        for i in 0..cfg.num_hidden_layers {
            let l = format!("encoder.layer.{i}.");
            let attn = |old: &str, new: &str, d_in: usize, d_out: usize, bias: bool| {
                src.linear(
                    &[format!("{l}attention.{old}"), format!("{l}attention.{new}")],
                    d_in,
                    d_out,
                    bias,
                )
            };
            let attention = Dinov2Attention {
                query: attn("attention.query", "q_proj", d, d, cfg.qkv_bias)?,
                key: attn("attention.key", "k_proj", d, d, cfg.qkv_bias)?,
                value: attn("attention.value", "v_proj", d, d, cfg.qkv_bias)?,
                dense: attn("output.dense", "o_proj", d, d, true)?,
                heads: cfg.num_attention_heads,
            };
            layers.push(Dinov2Layer {
                norm1: src.layer_norm(&format!("{l}norm1"), d, cfg.layer_norm_eps)?,
                attention,
                layer_scale1: Param::from_tensor(
                    src.tensor(&[format!("{l}layer_scale1.lambda1")], [d])?,
                ),
                norm2: src.layer_norm(&format!("{l}norm2"), d, cfg.layer_norm_eps)?,
                fc1: src.linear(&[format!("{l}mlp.fc1")], d, r, true)?,
                fc2: src.linear(&[format!("{l}mlp.fc2")], r, d, true)?,
                layer_scale2: Param::from_tensor(
                    src.tensor(&[format!("{l}layer_scale2.lambda1")], [d])?,
                ),
            });
        }
        let layernorm = src.layer_norm("layernorm", d, cfg.layer_norm_eps)?;
        let model = Dinov2 {
            patch_embed,
            cls_token,
            position_embeddings,
            layers,
            layernorm,
            config: cfg.clone(),
        };
        Ok(model.no_grad())
    }

    /// The patch grid `[h, w]` of an input of `height × width` pixels (the
    /// patch convolution drops a remainder, as HF's does).
    pub fn patch_grid(&self, height: usize, width: usize) -> [usize; 2] {
        [height / self.config.patch_size, width / self.config.patch_size]
    }

    /// The position embeddings for an `h × w` patch grid, `[1, 1 + h·w, D]`:
    /// the stored ones for the pretraining grid, else their patch part
    /// resampled bicubically (as HF's `interpolate_pos_encoding`).
    pub fn position_embeddings_for(&self, h: usize, w: usize) -> Tensor<3> {
        let pos = self.position_embeddings.val();
        let g = self.config.position_grid();
        if h == g && w == g {
            return pos;
        }
        let d = self.config.hidden_size;
        let cls = pos.clone().narrow(1, 0, 1);
        let grid = pos.narrow(1, 1, g * g).reshape([1, g, g, d]).permute([0, 3, 1, 2]);
        let opts = InterpolateOptions::new(InterpolateMode::Bicubic)
            .with_align_corners(false)
            .with_output_size([h, w]);
        let patches = interpolate(grid, opts).permute([0, 2, 3, 1]).reshape([1, h * w, d]);
        Tensor::cat(vec![cls, patches], 1)
    }

    /// `pixel_values` `[N, C, H, W]` (ImageNet-normalised, see
    /// [`imagenet_normalize`]; `H, W ≥ patch_size`, ideally multiples of it,
    /// see [`resize_to_patch_multiple`]) → `last_hidden_state`
    /// `[N, 1 + h·w, D]`: the CLS token, then the patch tokens row by row.
    pub fn forward(&self, pixel_values: Tensor<4>) -> Result<Tensor<3>, ModelError> {
        let [n, c, height, width] = pixel_values.dims();
        let cfg = &self.config;
        if c != cfg.num_channels {
            return Err(ModelError::Input(format!(
                "DINOv2: images have {c} channels, the model expects {}",
                cfg.num_channels
            )));
        }
        let [h, w] = self.patch_grid(height, width);
        if h == 0 || w == 0 {
            return Err(ModelError::Input(format!(
                "DINOv2: images of {height}×{width} are smaller than one {0}×{0} patch",
                cfg.patch_size
            )));
        }
        let d = cfg.hidden_size;
        let patches = self.patch_embed.forward(pixel_values).reshape([n, d, h * w]).swap_dims(1, 2);
        let cls = self.cls_token.val().repeat_dim(0, n);
        let mut x = Tensor::cat(vec![cls, patches], 1) + self.position_embeddings_for(h, w);
        for layer in &self.layers {
            x = layer.forward(x);
        }
        Ok(self.layernorm.forward(x))
    }

    /// Patch features of `pixel_values` (as for [`Dinov2::forward`]) on a
    /// `grid × grid` patch grid: `[N, grid², D]`, row-major.
    pub fn patch_features(
        &self,
        pixel_values: Tensor<4>,
        grid: usize,
    ) -> Result<Tensor<3>, ModelError> {
        let [_, _, height, width] = pixel_values.dims();
        let hw = self.patch_grid(height, width);
        let tokens = self.forward(pixel_values)?;
        resample_patch_tokens(tokens, hw, grid)
    }

    /// The features ART uses: RGB images `[N, 3, H, W]` in [0, 1] are
    /// resized (bilinearly) to the nearest multiples of the patch size,
    /// ImageNet-normalised and encoded; the patch tokens are resampled
    /// (bilinearly) to a `grid × grid` grid: `[N, grid², D]`, row-major, to
    /// concatenate with ART's own patch tokens of the same grid.
    pub fn image_features(&self, rgb: Tensor<4>, grid: usize) -> Result<Tensor<3>, ModelError> {
        let x = imagenet_normalize(resize_to_patch_multiple(rgb, self.config.patch_size)?)?;
        self.patch_features(x, grid)
    }
}

/// The patch tokens of a `last_hidden_state` `[N, 1 + h·w, D]` (CLS first,
/// then an `h × w` grid row by row) bilinearly resampled
/// (`F.interpolate(mode="bilinear", align_corners=False)`, no antialias) to
/// `grid × grid`: `[N, grid², D]`, row-major.
pub fn resample_patch_tokens(
    last_hidden_state: Tensor<3>,
    [h, w]: [usize; 2],
    grid: usize,
) -> Result<Tensor<3>, ModelError> {
    let [n, l, d] = last_hidden_state.dims();
    if l != 1 + h * w || grid == 0 {
        return Err(ModelError::Input(format!(
            "DINOv2: cannot resample {l} tokens as 1 + {h}×{w} to a {grid}×{grid} grid"
        )));
    }
    let tokens = last_hidden_state.narrow(1, 1, h * w);
    if h == grid && w == grid {
        return Ok(tokens);
    }
    let map = tokens.swap_dims(1, 2).reshape([n, d, h, w]);
    let opts = InterpolateOptions::new(InterpolateMode::Bilinear)
        .with_align_corners(false)
        .with_output_size([grid, grid]);
    Ok(interpolate(map, opts).reshape([n, d, grid * grid]).swap_dims(1, 2))
}

/// The size, per side, nearest to `size` that is a positive multiple of
/// `patch` (halves round up).
pub fn patch_multiple(size: usize, patch: usize) -> usize {
    let patch = patch.max(1);
    ((size + patch / 2) / patch).max(1) * patch
}

/// Resizes images `[N, C, H, W]` bilinearly
/// (`F.interpolate(mode="bilinear", align_corners=False)`, no antialias) to
/// the nearest multiples of `patch` per side (e.g. 14; a side already a
/// multiple is kept; each side at least one patch).
pub fn resize_to_patch_multiple(images: Tensor<4>, patch: usize) -> Result<Tensor<4>, ModelError> {
    let [_, _, h, w] = images.dims();
    if patch == 0 || h == 0 || w == 0 {
        return Err(ModelError::Input(format!(
            "DINOv2: cannot resize {h}×{w} images to multiples of {patch}"
        )));
    }
    let size = [patch_multiple(h, patch), patch_multiple(w, patch)];
    if size == [h, w] {
        return Ok(images);
    }
    let opts = InterpolateOptions::new(InterpolateMode::Bilinear)
        .with_align_corners(false)
        .with_output_size(size);
    Ok(interpolate(images, opts))
}

/// `(rgb − mean) / std` per channel with the ImageNet statistics, for RGB
/// images `[N, 3, H, W]` in [0, 1].
pub fn imagenet_normalize(rgb: Tensor<4>) -> Result<Tensor<4>, ModelError> {
    let c = rgb.dims()[1];
    if c != 3 {
        return Err(ModelError::Input(format!("DINOv2: expected RGB images, got {c} channels")));
    }
    let device = rgb.device();
    let mean = Tensor::<1>::from_data(TensorData::new(IMAGENET_MEAN.to_vec(), [3]), &device)
        .reshape([1, 3, 1, 1]);
    let std = Tensor::<1>::from_data(TensorData::new(IMAGENET_STD.to_vec(), [3]), &device)
        .reshape([1, 3, 1, 1]);
    Ok((rgb - mean) / std)
}

#[cfg(test)]
mod tests;
