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
use burn::module::{Module, ModuleMapper, Param};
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
        let (keys, values) = self.project_context(context);
        self.forward_projected(queries, keys, values)
    }

    /// The keys and values of `context` (`[b, n, dim]` each).
    pub fn project_context(&self, context: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        (self.k.forward(context.clone()), self.v.forward(context))
    }

    /// [`Attention::forward`] on keys and values already projected
    /// ([`Attention::project_context`]).
    pub fn forward_projected(
        &self,
        queries: Tensor<3>,
        keys: Tensor<3>,
        values: Tensor<3>,
    ) -> Tensor<3> {
        let [b, nq, d] = queries.dims();
        let nk = keys.dims()[1];
        let h = self.heads;
        let dh = d / h;
        let split = |x: Tensor<3>, n: usize| x.reshape([b, n, h, dh]).swap_dims(1, 2);
        let q = split(self.q.forward(queries), nq) * (1.0 / (dh as f64).sqrt());
        let k = split(keys, nk).swap_dims(2, 3);
        let v = split(values, nk);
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

    /// The block with its two residual branches zeroed (the attention's and
    /// the MLP's output projections): an identity until it is trained, so a
    /// block added to a trained network leaves its outputs as they were.
    pub fn zero_residual(mut self) -> Self {
        let zero = |l: Linear| Linear {
            weight: Param::from_tensor(l.weight.val().zeros_like()),
            bias: l.bias.map(|b| Param::from_tensor(b.val().zeros_like())),
        };
        self.attention.out = zero(self.attention.out);
        self.mlp.fc2 = zero(self.mlp.fc2);
        self
    }

    /// A readout block (`ModelConfig::readout`) started from a
    /// trained block: its norms, query/key/value maps and MLP input copied
    /// as new parameters (the context normed as the block normed its keys: a
    /// self block's one norm), its two residual outputs zeroed. An identity
    /// whose attention starts as the trained block's.
    pub fn readout_from(block: &Block) -> Block {
        /// Every parameter rebuilt from its value (a new leaf, a new id).
        struct Fresh;
        impl ModuleMapper for Fresh {
            fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
                Param::from_tensor(p.val().detach())
            }
        }
        let b = block.clone().map(&mut Fresh);
        let norm_kv = b.norm_kv.clone().unwrap_or_else(|| b.norm_q.clone().map(&mut Fresh));
        Block {
            norm_kv: Some(norm_kv),
            kind: BlockKind::Cross,
            direction: CrossDirection::PartQueries,
            ..b
        }
        .zero_residual()
    }

    /// `queries` `[b, nq, dim]` updated from `context` `[b, nk, dim]` (a
    /// cross block's residual step, whatever the block's direction).
    pub fn attend(&self, queries: Tensor<3>, context: Tensor<3>) -> Tensor<3> {
        self.residual(queries, Some(context))
    }

    /// The attention's keys and values of `context` in a cross block (after
    /// its key/value norm): what [`Block::attend_projected`] takes, so that a
    /// context can be projected once and attended to many times.
    pub fn project_context(&self, context: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let c = match &self.norm_kv {
            Some(n) => n.forward(context),
            None => context,
        };
        self.attention.project_context(c)
    }

    /// [`Block::attend`] on a context projected by [`Block::project_context`].
    pub fn attend_projected(
        &self,
        queries: Tensor<3>,
        keys: Tensor<3>,
        values: Tensor<3>,
    ) -> Tensor<3> {
        let x = queries.clone()
            + self.attention.forward_projected(self.norm_q.forward(queries), keys, values);
        x.clone() + self.mlp.forward(self.norm_mlp.forward(x))
    }

    /// The pre-LN residual step of `x`, attending to `context` (a cross
    /// block) or to itself (a self block).
    fn residual(&self, x: Tensor<3>, context: Option<Tensor<3>>) -> Tensor<3> {
        let (keys, values) = match context {
            Some(c) => self.project_context(c),
            None => self.attention.project_context(self.norm_q.forward(x.clone())),
        };
        self.attend_projected(x, keys, values)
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

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn a_block_with_zeroed_residuals_is_the_identity() {
        let device = Device::flex();
        let cfg = ModelConfig { dim: 16, heads: 2, ..ModelConfig::tiny() };
        device.seed(5);
        let block = Block::new(&cfg, BlockKind::Cross, &device);
        let q = Tensor::<3>::random([3, 4, 16], Distribution::Default, &device);
        let c = Tensor::<3>::random([3, 10, 16], Distribution::Default, &device);
        let values = |t: Tensor<3>| t.into_data().iter::<f32>().collect::<Vec<_>>();
        let (k, v) = block.project_context(c.clone());
        let direct = values(block.attend(q.clone(), c.clone()));
        for (a, b) in direct.iter().zip(values(block.attend_projected(q.clone(), k, v))) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
        assert_ne!(direct, values(q.clone()));
        let zero = block.zero_residual();
        assert_eq!(values(zero.attend(q.clone(), c.clone())), values(q.clone()));
        // A readout from a self block: an identity too, with its queries,
        // keys and values.
        let trained = Block::new(&cfg, BlockKind::SelfAttention, &device);
        let readout = Block::readout_from(&trained);
        assert_eq!(readout.kind, BlockKind::Cross);
        assert_eq!(values(readout.attend(q.clone(), c)), values(q));
        let w = |l: &Linear| l.weight.val().into_data().iter::<f32>().collect::<Vec<_>>();
        assert_eq!(w(&readout.attention.k), w(&trained.attention.k));
        assert_ne!(readout.attention.k.weight.id, trained.attention.k.weight.id);
    }
}
