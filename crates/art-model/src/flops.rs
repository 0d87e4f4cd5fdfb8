//! Parameter counts and forward FLOPs per component, counted analytically
//! (a multiply–add is 2 FLOPs; softmax, norms and activations are ignored).

use crate::config::{BlockKind, CrossDirection, ModelConfig};

/// FLOPs of one forward pass by component.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Flops {
    pub image_encoder: f64,
    pub cross_blocks: f64,
    pub self_blocks: f64,
    pub plane_head: f64,
    pub articulation_head: f64,
}

impl Flops {
    pub fn total(&self) -> f64 {
        self.image_encoder
            + self.cross_blocks
            + self.self_blocks
            + self.plane_head
            + self.articulation_head
    }
}

/// Forward FLOPs for `views` input images and `parts` parts.
pub fn forward_flops(cfg: &ModelConfig, views: usize, parts: usize) -> Flops {
    let d = cfg.dim as f64;
    let ni = (views * cfg.patches_per_side() * cfg.patches_per_side()) as f64;
    let np = (parts * cfg.tokens_per_slot()) as f64;
    let mlp = |n: f64| 2.0 * n * d * d * cfg.mlp_ratio as f64 * 2.0;
    // q from nq tokens, k/v from nk tokens, scores and weighted sum, output.
    let attn = |nq: f64, nk: f64| {
        2.0 * nq * d * d * 2.0 + 2.0 * nk * d * d * 2.0 + 2.0 * nq * nk * d * 2.0
    };
    let mut f = Flops {
        image_encoder: 2.0 * ni * (cfg.patch_features() as f64 * d + d * d),
        ..Default::default()
    };
    for i in 0..cfg.blocks {
        match (cfg.block_kind(i), cfg.cross_direction) {
            (BlockKind::SelfAttention, _) => f.self_blocks += attn(ni + np, ni + np) + mlp(ni + np),
            (BlockKind::Cross, CrossDirection::PartQueries) => {
                f.cross_blocks += attn(np, ni) + mlp(np)
            }
            (BlockKind::Cross, CrossDirection::ImageQueries) => {
                f.cross_blocks += attn(ni, np) + mlp(ni)
            }
        }
    }
    let u = cfg.plane_upsample as f64;
    f.plane_head = 2.0 * (np - parts as f64) * d * 2.0 * cfg.plane_channels as f64 * u * u;
    // the refinement: two 3×3 convolutions C → hidden → C over 6 planes of
    // R² texels per part
    let texels = 6.0 * parts as f64 * (cfg.plane_resolution() as f64).powi(2);
    f.plane_head += 2.0 * texels * 9.0 * 2.0 * (cfg.plane_channels * cfg.plane_refine) as f64;
    f.articulation_head = 2.0 * parts as f64 * (d * d + d * cfg.articulation_outputs() as f64);
    f
}
