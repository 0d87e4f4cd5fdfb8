//! The whole network: image tokens and learnable part slots through the
//! transformer into the two heads (paper Sec. 3.2, Fig. 2).

use crate::config::{ModelConfig, Readout, DYNAMICS_COLUMN};
use crate::heads::{
    remap_axis, remap_center, remap_dynamics, remap_limit, remap_pivot, remap_size,
    ArticulationHead, PlaneHead,
};
use crate::tokens::{ImageEncoder, View};
use crate::transformer::Block;
use crate::ModelError;
use burn::module::{Module, Param};
use burn::nn::{Initializer, LayerNorm, LayerNormConfig};
use burn::tensor::{Device, Int, Tensor, TensorData};

/// The network's outputs for one object with `P` parts, in the rest-state
/// object frame; physical meaning as in the paper's `A_p = (B, C, D, O, S)`.
#[derive(Debug, Clone)]
pub struct ModelOutput {
    /// Hexa-planes `[P, 6, C, R, R]`, order `[xy+, xy−, yz+, yz−, xz+, xz−]`.
    pub planes: Tensor<5>,
    pub articulation: Articulation,
}

/// The articulation outputs of `P` parts (the articulation head after its
/// remaps).
#[derive(Debug, Clone)]
pub struct Articulation {
    /// Box centres `[P, 3]`, in `[-r, r]`.
    pub center: Tensor<2>,
    /// Box sizes `[P, 3]`, in `[0, 2r]`.
    pub size: Tensor<2>,
    /// Motion-type logits `[P, 2]` (prismatic, revolute); row 0 (the base,
    /// static by construction) is not used.
    pub motion_logits: Tensor<2>,
    /// Unit axes `[P, 3]`.
    pub axis: Tensor<2>,
    /// Pivots `[P, 3]`, in `[-r, r]`.
    pub pivot: Tensor<2>,
    /// Normalised dynamics `S` `[P, T]`, in `[-1, 1]`.
    pub dynamics: Tensor<2>,
    /// Existence logits `[P]` (beyond the paper: for `--parts auto`).
    pub existence: Tensor<1>,
    /// Normalised upper joint limits `[P, 1]` in `(0, 1)`, where the config
    /// has `limit_output` (beyond the paper).
    pub limit: Option<Tensor<2>>,
}

impl Articulation {
    /// The first `p` parts' rows.
    pub fn first(&self, p: usize) -> Articulation {
        let keep = |t: &Tensor<2>| t.clone().narrow(0, 0, p);
        Articulation {
            center: keep(&self.center),
            size: keep(&self.size),
            motion_logits: keep(&self.motion_logits),
            axis: keep(&self.axis),
            pivot: keep(&self.pivot),
            dynamics: keep(&self.dynamics),
            existence: self.existence.clone().narrow(0, 0, p),
            limit: self.limit.as_ref().map(keep),
        }
    }
}

/// ART.
#[derive(Module, Debug)]
pub struct ArtModel {
    pub encoder: ImageEncoder,
    /// The learnable part slots `[P0, 3g² + 1, dim]`: per slot `3g²` plane
    /// tokens then one articulation token. Slot 0 is the base.
    pub slots: Param<Tensor<3>>,
    pub blocks: Vec<Block>,
    pub norm: LayerNorm,
    pub plane_head: PlaneHead,
    pub articulation_head: ArticulationHead,
    /// With [`Readout::PerState`]: the articulation tokens' own
    /// cross-attention block on each state's final image tokens (beyond the
    /// paper).
    pub readout: Option<Block>,
    #[module(skip)]
    pub config: ModelConfig,
    /// The frozen DINOv2 encoder, when the config uses its features (not
    /// saved in ART's checkpoint; see [`ArtModel::attach_dino`]).
    #[module(skip)]
    pub dino: Option<crate::dino::Dinov2>,
}

impl ArtModel {
    /// A freshly initialised model (seed the device for reproducibility:
    /// `device.seed(s)` before calling).
    pub fn new(config: &ModelConfig, device: &Device) -> Result<Self, ModelError> {
        config.validate().map_err(ModelError::Config)?;
        Ok(ArtModel {
            encoder: ImageEncoder::new(config, device),
            slots: Initializer::Normal { mean: 0.0, std: 0.02 }
                .init([config.slots, config.tokens_per_slot(), config.dim], device),
            blocks: (0..config.blocks)
                .map(|i| Block::new(config, config.block_kind(i), device))
                .collect(),
            norm: LayerNormConfig::new(config.dim).init(device),
            plane_head: PlaneHead::new(config, device),
            articulation_head: ArticulationHead::new(config, device),
            readout: (config.readout != Readout::None)
                .then(|| Block::new(config, crate::BlockKind::Cross, device).zero_residual()),
            config: config.clone(),
            dino: None,
        })
    }

    /// Attaches DINOv2 (e.g. `Dinov2::load` of the official ViT-S/14
    /// weights); its width must be the config's `dino_features`.
    pub fn attach_dino(&mut self, dino: crate::dino::Dinov2) -> Result<(), ModelError> {
        if dino.config.hidden_size != self.config.dino_features {
            return Err(ModelError::Config(format!(
                "DINOv2 gives {} features, the model expects dino_features = {}",
                dino.config.hidden_size, self.config.dino_features
            )));
        }
        self.dino = Some(dino);
        Ok(())
    }

    /// Parameter counts by component: image encoder, part slots, cross
    /// blocks, self blocks, final norm, plane head, articulation head.
    pub fn parameter_report(&self) -> Vec<(&'static str, usize)> {
        let by_kind = |k: crate::BlockKind| {
            self.blocks.iter().filter(|b| b.kind == k).map(|b| b.num_params()).sum()
        };
        vec![
            ("image encoder", self.encoder.num_params()),
            ("part slots", self.slots.num_params()),
            ("cross blocks", by_kind(crate::BlockKind::Cross)),
            ("self blocks", by_kind(crate::BlockKind::SelfAttention)),
            ("final norm", self.norm.num_params()),
            ("plane head", self.plane_head.num_params()),
            ("articulation head", self.articulation_head.num_params()),
            ("articulation readout", self.readout.as_ref().map_or(0, |b| b.num_params())),
        ]
    }

    /// Image tokens `[1, N, dim]` and part tokens `[1, P·(3g²+1), dim]` after
    /// the transformer (exposed for tests of the block directions).
    pub fn tokens(
        &self,
        views: &[View],
        parts: usize,
    ) -> Result<(Tensor<3>, Tensor<3>), ModelError> {
        let cfg = &self.config;
        if views.is_empty() {
            return Err(ModelError::Input("at least one view is needed".into()));
        }
        if parts == 0 || parts > cfg.slots {
            return Err(ModelError::Input(format!(
                "part count {parts} is outside 1..={} (the model's slots)",
                cfg.slots
            )));
        }
        if let Some(v) = views.iter().find(|v| v.state >= cfg.states) {
            return Err(ModelError::Input(format!(
                "a view shows state {}, but the model predicts {} states",
                v.state, cfg.states
            )));
        }
        let s = cfg.image_size;
        if let Some(v) = views
            .iter()
            .find(|v| v.rgb.len() != 3 * s * s || v.camera.intrinsics.width as usize != s)
        {
            return Err(ModelError::Input(format!(
                "views must be {s}×{s} RGB with matching intrinsics (got {} values, camera width {})",
                v.rgb.len(),
                v.camera.intrinsics.width
            )));
        }
        let device = self.slots.device();
        let dino = if cfg.dino_features > 0 {
            let dino = self.dino.as_ref().ok_or_else(|| {
                ModelError::Input("the config uses DINOv2 features, but no DINOv2 is attached (ArtModel::attach_dino)".into())
            })?;
            let flat: Vec<f32> = views.iter().flat_map(|v| v.rgb.iter().copied()).collect();
            let rgb = Tensor::<4>::from_data(
                burn::tensor::TensorData::new(flat, [views.len(), 3, s, s]),
                &device,
            );
            let p = cfg.patches_per_side();
            let f = dino.image_features(rgb, p)?;
            Some(f.reshape([views.len() * p * p, cfg.dino_features]).detach())
        } else {
            None
        };
        let mut image = self.encoder.forward_with(views, dino, cfg, &device);
        // Keep the first P slots (paper: "we simply keep the first P slots").
        let t = cfg.tokens_per_slot();
        let mut part_tokens = self.slots.val().narrow(0, 0, parts).reshape([1, parts * t, cfg.dim]);
        for block in &self.blocks {
            (image, part_tokens) = block.forward(image, part_tokens);
        }
        Ok((image, part_tokens))
    }

    /// The articulation tokens `[parts, dim]` after the final norm, and the
    /// final image tokens `[N, dim]`: what [`ArtModel::read_out`] turns into
    /// the articulation head's input (exposed so the head can be refitted
    /// on cached tokens, see `art_train::refit`).
    pub fn articulation_tokens(
        &self,
        views: &[View],
        parts: usize,
    ) -> Result<(Tensor<2>, Tensor<2>), ModelError> {
        let (image, planes_and_art) = self.normed_tokens(views, parts)?;
        let t = self.config.tokens_per_slot();
        let art = planes_and_art.narrow(1, t - 1, 1).reshape([parts, self.config.dim]);
        let [_, n, d] = image.dims();
        Ok((art, image.reshape([n, d])))
    }

    /// The image tokens `[1, N, dim]` and the part tokens after the final
    /// norm `[P, 3g²+1, dim]`.
    fn normed_tokens(
        &self,
        views: &[View],
        parts: usize,
    ) -> Result<(Tensor<3>, Tensor<3>), ModelError> {
        let cfg = &self.config;
        let (image, part_tokens) = self.tokens(views, parts)?;
        let t = cfg.tokens_per_slot();
        Ok((image, self.norm.forward(part_tokens).reshape([parts, t, cfg.dim])))
    }

    /// The articulation head's inputs: the articulation tokens `[P, dim]` as
    /// they are (one input), or with [`Readout::PerState`] one input per
    /// state, each updated by the readout block from that state's image
    /// tokens alone (`image`: `[1, N, dim]`, all of the object's; `groups[t]`:
    /// the indices of state `t`'s, [`state_token_groups`]; a state without
    /// views keeps the tokens as they are).
    pub fn read_out(
        &self,
        art_tokens: Tensor<2>,
        image: Tensor<3>,
        groups: &[Vec<i64>],
    ) -> Vec<Tensor<2>> {
        let Some(block) = &self.readout else { return vec![art_tokens] };
        let [p, d] = art_tokens.dims();
        let queries = art_tokens.clone().reshape([1, p, d]);
        let device = art_tokens.device();
        groups
            .iter()
            .map(|ids| {
                if ids.is_empty() {
                    return art_tokens.clone();
                }
                let ids =
                    Tensor::<1, Int>::from_data(TensorData::new(ids.clone(), [ids.len()]), &device);
                block.attend(queries.clone(), image.clone().select(1, ids)).reshape([p, d])
            })
            .collect()
    }

    /// The articulation head and its remaps on its inputs (paper Sec. 3.2,
    /// "Decoding part properties"): one `[P, dim]` input, or one per state
    /// with [`Readout::PerState`] ([`combine_state_outputs`]).
    pub fn decode_articulation(&self, inputs: Vec<Tensor<2>>) -> Articulation {
        decode_articulation(&self.articulation_head, inputs, &self.config)
    }

    /// One forward pass for an object with `parts` parts (the base included).
    pub fn forward(&self, views: &[View], parts: usize) -> Result<ModelOutput, ModelError> {
        let cfg = &self.config;
        let (image, x) = self.normed_tokens(views, parts)?;
        let t = cfg.tokens_per_slot();
        let plane_tokens = x.clone().narrow(1, 0, t - 1);
        let art_tokens = x.narrow(1, t - 1, 1).reshape([parts, cfg.dim]);
        let planes = self.plane_head.forward(plane_tokens, cfg);
        let view_states: Vec<usize> = views.iter().map(|v| v.state).collect();
        let inputs = self.read_out(art_tokens, image, &state_token_groups(&view_states, cfg));
        let articulation = self.decode_articulation(inputs);
        Ok(ModelOutput { planes, articulation })
    }
}

/// The indices of each state's image tokens, one list per state
/// `0..cfg.states` (empty for a state without views): the encoder makes
/// `p²` tokens per view, in the order of the views, whose states are
/// `view_states`.
pub fn state_token_groups(view_states: &[usize], cfg: &ModelConfig) -> Vec<Vec<i64>> {
    let p2 = cfg.patches_per_side() * cfg.patches_per_side();
    (0..cfg.states)
        .map(|t| {
            let views = view_states.iter().enumerate().filter(|&(_, &s)| s == t);
            views.flat_map(|(v, _)| (v * p2..(v + 1) * p2).map(|i| i as i64)).collect()
        })
        .collect()
}

/// Beyond the paper ([`Readout::PerState`]): the head's raw
/// outputs `[P, DYNAMICS_COLUMN + T + …]` on each state's input, one per state, as one
/// raw output: state `t`'s dynamics column (`DYNAMICS_COLUMN + t`) from state `t`'s run,
/// every other column the mean over the runs (the box, type, axis and pivot
/// are one per part whatever the state; each state's views are evidence for
/// them, and averaging logits adds that evidence up). One output is
/// returned as it is; otherwise there is one per state.
pub fn combine_state_outputs(raws: Vec<Tensor<2>>, t_states: usize) -> Tensor<2> {
    let n = raws.len();
    if n == 1 {
        return raws.into_iter().next().expect("one output");
    }
    assert_eq!(n, t_states, "one head output per state");
    let width = raws[0].dims()[1];
    let mean = raws.iter().cloned().reduce(|a, b| a + b).expect("outputs") / n as f64;
    let s0 = DYNAMICS_COLUMN;
    let mut cols = vec![mean.clone().narrow(1, 0, s0)];
    cols.extend((0..t_states).map(|t| raws[t].clone().narrow(1, s0 + t, 1)));
    cols.push(mean.narrow(1, s0 + t_states, width - s0 - t_states));
    Tensor::cat(cols, 1)
}

/// The articulation head and its remaps (those of [`crate::heads`]) on its
/// inputs: one `[P, dim]` input, or one per state, combined by
/// [`combine_state_outputs`]; the raw `[P, DYNAMICS_COLUMN + T + 1 (+1)]` outputs split and
/// remapped.
pub fn decode_articulation(
    head: &ArticulationHead,
    inputs: Vec<Tensor<2>>,
    cfg: &ModelConfig,
) -> Articulation {
    let raws: Vec<Tensor<2>> = inputs.into_iter().map(|x| head.forward(x)).collect();
    let raw = combine_state_outputs(raws, cfg.states);
    let parts = raw.dims()[0];
    let r = cfg.radius;
    let col = |start: usize, len: usize| raw.clone().narrow(1, start, len);
    let t_states = cfg.states;
    Articulation {
        center: remap_center(col(0, 3), r),
        size: remap_size(col(3, 3), r),
        motion_logits: col(6, 2),
        axis: remap_axis(col(8, 3)),
        pivot: remap_pivot(col(11, 3), r),
        dynamics: remap_dynamics(col(DYNAMICS_COLUMN, t_states)),
        existence: col(DYNAMICS_COLUMN + t_states, 1).reshape([parts]),
        limit: cfg.limit_output.then(|| remap_limit(col(DYNAMICS_COLUMN + t_states + 1, 1))),
    }
}
