//! The transformer (paper Sec. 3.2, "Transformer layers"): pre-LN blocks of
//! two kinds, repeated in a configurable pattern (default: three
//! cross-attention blocks, then one self-attention block).
//!
//! - A **self-attention** block attends over the concatenation of image and
//!   part tokens and updates both.
//! - A **cross-attention** block with [`CrossDirection::PartQueries`] (the
//!   default) updates only the part tokens (queries) from the image tokens
//!   (keys/values); with [`CrossDirection::ImageQueries`] it updates only the
//!   image tokens from the part tokens.

use crate::config::{BlockKind, CrossDirection, ModelConfig};
use burn::module::Module;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::{gelu, softmax};
use burn::tensor::{Device, Tensor};

/// Largest attention score tensor computed at once (elements); longer query
/// sequences are processed in chunks so the paper preset fits in memory.
const MAX_SCORE_ELEMENTS: usize = 64 << 20;

/// Multi-head attention with separate query and key/value inputs.
#[derive(Module, Debug)]
pub struct Attention {
    pub q: Linear,
    pub k: Linear,
    pub v: Linear,
    pub out: Linear,
    #[module(skip)]
    pub heads: usize,
}

impl Attention {
    pub fn new(dim: usize, heads: usize, device: &Device) -> Self {
        Attention {
            q: LinearConfig::new(dim, dim).init(device),
            k: LinearConfig::new(dim, dim).init(device),
            v: LinearConfig::new(dim, dim).init(device),
            out: LinearConfig::new(dim, dim).init(device),
            heads,
        }
    }

    /// `softmax(q kᵀ / √d_h) v` per head, with `q` from `queries` and `k, v`
    /// from `context` (both `[1, n, dim]`). Written as matmul–softmax–matmul:
    /// under autodiff that was faster here than burn's fused attention.
    pub fn forward(&self, queries: Tensor<3>, context: Tensor<3>) -> Tensor<3> {
        let [b, nq, d] = queries.dims();
        let nk = context.dims()[1];
        let h = self.heads;
        let dh = d / h;
        let split = |x: Tensor<3>, n: usize| x.reshape([b, n, h, dh]).swap_dims(1, 2);
        let q = split(self.q.forward(queries), nq) * (1.0 / (dh as f64).sqrt());
        let k = split(self.k.forward(context.clone()), nk).swap_dims(2, 3);
        let v = split(self.v.forward(context), nk);
        let chunk = (MAX_SCORE_ELEMENTS / (b * h * nk).max(1)).max(1);
        let attend = |q: Tensor<4>| softmax(q.matmul(k.clone()), 3).matmul(v.clone());
        let y = if nq <= chunk {
            attend(q)
        } else {
            let parts: Vec<Tensor<4>> = (0..nq)
                .step_by(chunk)
                .map(|s| attend(q.clone().narrow(2, s, chunk.min(nq - s))))
                .collect();
            Tensor::cat(parts, 2)
        };
        self.out.forward(y.swap_dims(1, 2).reshape([b, nq, d]))
    }
}

/// The feed-forward part of a block.
#[derive(Module, Debug)]
pub struct Mlp {
    pub fc1: Linear,
    pub fc2: Linear,
}

impl Mlp {
    pub fn new(dim: usize, hidden: usize, device: &Device) -> Self {
        Mlp {
            fc1: LinearConfig::new(dim, hidden).init(device),
            fc2: LinearConfig::new(hidden, dim).init(device),
        }
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.fc2.forward(gelu(self.fc1.forward(x)))
    }
}

/// One pre-LN block (either kind; see the module docs).
#[derive(Module, Debug)]
pub struct Block {
    pub norm_q: LayerNorm,
    /// Normalises the keys/values of a cross block (`None` for self blocks).
    pub norm_kv: Option<LayerNorm>,
    pub attention: Attention,
    pub norm_mlp: LayerNorm,
    pub mlp: Mlp,
    #[module(skip)]
    pub kind: BlockKind,
    #[module(skip)]
    pub direction: CrossDirection,
}

impl Block {
    pub fn new(cfg: &ModelConfig, kind: BlockKind, device: &Device) -> Self {
        let ln = || LayerNormConfig::new(cfg.dim).init(device);
        Block {
            norm_q: ln(),
            norm_kv: (kind == BlockKind::Cross).then(ln),
            attention: Attention::new(cfg.dim, cfg.heads, device),
            norm_mlp: ln(),
            mlp: Mlp::new(cfg.dim, cfg.dim * cfg.mlp_ratio, device),
            kind,
            direction: cfg.cross_direction,
        }
    }

    fn residual(&self, x: Tensor<3>, context: Option<Tensor<3>>) -> Tensor<3> {
        let q = self.norm_q.forward(x.clone());
        let kv = match (&self.norm_kv, context) {
            (Some(n), Some(c)) => n.forward(c),
            _ => q.clone(),
        };
        let x = x + self.attention.forward(q, kv);
        x.clone() + self.mlp.forward(self.norm_mlp.forward(x))
    }

    /// Updates `(image tokens, part tokens)`.
    pub fn forward(&self, image: Tensor<3>, parts: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        match (self.kind, self.direction) {
            (BlockKind::SelfAttention, _) => {
                let ni = image.dims()[1];
                let np = parts.dims()[1];
                let all = self.residual(Tensor::cat(vec![image, parts], 1), None);
                (all.clone().narrow(1, 0, ni), all.narrow(1, ni, np))
            }
            (BlockKind::Cross, CrossDirection::PartQueries) => {
                let parts = self.residual(parts, Some(image.clone()));
                (image, parts)
            }
            (BlockKind::Cross, CrossDirection::ImageQueries) => {
                let image = self.residual(image, Some(parts.clone()));
                (image, parts)
            }
        }
    }
}
