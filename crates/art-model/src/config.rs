//! The model's configuration and its presets (`paper`, `small`, `tiny`),
//! saved as JSON beside every checkpoint.

use serde::{Deserialize, Serialize};

/// Which tokens query in a cross-attention block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CrossDirection {
    /// Part tokens are queries, image tokens keys and values: cross blocks
    /// update the **part tokens** and leave the image tokens as they are
    /// (the LRM family, and the paper's own "routing visual information to a
    /// compact set of part slots"). The default.
    PartQueries,
    /// Image tokens are queries, part tokens keys and values, as the paper's
    /// text reads literally: cross blocks update the **image tokens** and the
    /// part tokens change only in self-attention blocks.
    ImageQueries,
}

/// Beyond the paper: a way back to the images for the articulation head,
/// which the tokens of a small model trained briefly carry too little of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Readout {
    /// The head reads each part's articulation token as the transformer
    /// leaves it (the paper).
    #[default]
    None,
    /// One more cross-attention block after the final norm, in which each
    /// part's articulation token queries **each state's** image tokens on
    /// their own, and the head runs once per state
    /// ([`crate::model::combine_state_outputs`]): state `t`'s dynamics `S_t`
    /// come from the readout of state `t`'s views alone, every other output
    /// is the mean over the states ([`crate::ArtModel::read_out`]). A model
    /// whose tokens pool all views at once can (and the bundled joint run
    /// did) learn one value per state index whatever the images show; here
    /// the value of a state is a function of that state's images by
    /// construction. `art refit --per-state` adds the block as a copy of
    /// the last one with its residual outputs zeroed (an identity) and
    /// trains it with the head. (A readout over all states' tokens at once,
    /// session 5's first version, sharpened the boxes but not the motion
    /// types; it was superseded by this one and removed.)
    PerState,
}

/// One transformer block's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BlockKind {
    /// Attention between image and part tokens ([`CrossDirection`]).
    Cross,
    /// Self-attention over the concatenation of image and part tokens.
    SelfAttention,
}

/// The articulation head's first dynamics column (`S_0`): the 14 outputs
/// before it are one per part, whatever the state (centre 3, size 3, motion
/// logits 2, axis 3, pivot 3); `S_t` is column `DYNAMICS_COLUMN + t`.
pub const DYNAMICS_COLUMN: usize = 14;

/// Every size of the network. Defaults are the `tiny` preset.
///
/// Read through [`migrate_legacy_keys`], so that files written before
/// `readout` was one field still load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(remote = "Self")]
pub struct ModelConfig {
    /// Preset name this was made from (informational).
    pub preset: String,
    /// Input images are resized to `image_size²` (paper: 128).
    pub image_size: usize,
    /// Patch side in pixels (paper: 8).
    pub patch_size: usize,
    /// Number of articulation states T the head predicts dynamics for (paper: 2).
    pub states: usize,
    /// Token width (paper: 256).
    pub dim: usize,
    /// Attention heads (paper: 16).
    pub heads: usize,
    /// Number of transformer blocks (paper: 32).
    pub blocks: usize,
    /// The repeating group of block kinds (paper: 3 cross, then 1 self).
    pub block_pattern: Vec<BlockKind>,
    pub cross_direction: CrossDirection,
    /// MLP hidden width as a multiple of `dim`.
    pub mlp_ratio: usize,
    /// Part slots P0, the base included (paper: 8).
    pub slots: usize,
    /// Token grid side g per plane pair (paper: 24, i.e. 24² planes).
    pub plane_grid: usize,
    /// Upsampling of the token grid to the plane resolution (paper: 8,
    /// 24² → 192²).
    pub plane_upsample: usize,
    /// Feature channels per plane.
    pub plane_channels: usize,
    /// Beyond the paper: hidden channels of a residual 3×3 convolution over
    /// the unpatchified planes (`heads::PlaneRefine`); 0 (off, the linear
    /// unpatchify alone) in configurations written before it existed.
    #[serde(default)]
    pub plane_refine: usize,
    /// Radius r of the bounding sphere (FORMATS.md: 1).
    pub radius: f64,
    /// Width of the DINOv2 features concatenated to every patch token's raw
    /// features (paper: "High-level semantics"); 0 turns them off (every
    /// preset here: no DINOv2 weights can be downloaded). ViT-S/14 gives 384.
    /// The DINOv2 weights are not part of ART's checkpoint: they are attached
    /// at run time with [`crate::ArtModel::attach_dino`].
    #[serde(default)]
    pub dino_features: usize,
    /// Beyond the paper: the articulation head also predicts each joint's
    /// upper limit, in the normalised units of `S` ([`crate::heads::remap_limit`]).
    /// The paper predicts only the observed states' values, so a joint seen
    /// half open gets a range that ends there; a simulator needs the range
    /// the joint really has, and the evaluation poses boxes over it. Off in
    /// the presets; `art refit` adds it (the bundled weights learn it there).
    #[serde(default)]
    pub limit_output: bool,
    /// Beyond the paper: the articulation head's way back to the images
    /// ([`Readout`]). `Readout::None` in the presets; `art refit
    /// --per-state` adds it.
    #[serde(default)]
    pub readout: Readout,
}

impl Serialize for ModelConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        // The derived (remote = "Self") form.
        ModelConfig::serialize(self, serializer)
    }
}

impl<'de> Deserialize<'de> for ModelConfig {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut value = serde_json::Value::deserialize(deserializer)?;
        migrate_legacy_keys(&mut value).map_err(D::Error::custom)?;
        ModelConfig::deserialize(value).map_err(D::Error::custom)
    }
}

/// Configs written before `readout` was one field (sessions 5–18) say
/// `articulation_readout` and `readout_per_state` (two booleans): both true
/// is [`Readout::PerState`], neither is [`Readout::None`]; the readout over
/// all states at once (`articulation_readout` alone) was removed, and says
/// so. The old keys are taken out, so an old file reads as the new one.
pub fn migrate_legacy_keys(value: &mut serde_json::Value) -> Result<(), String> {
    let Some(map) = value.as_object_mut() else { return Ok(()) };
    let mut flag = |key: &str| -> Result<Option<bool>, String> {
        match map.remove(key) {
            None => Ok(None),
            Some(serde_json::Value::Bool(b)) => Ok(Some(b)),
            Some(other) => Err(format!("{key}: expected true or false, found {other}")),
        }
    };
    let (shared, per_state) = (flag("articulation_readout")?, flag("readout_per_state")?);
    let legacy = match (shared.unwrap_or(false), per_state.unwrap_or(false)) {
        _ if shared.is_none() && per_state.is_none() => return Ok(()),
        (true, true) => Readout::PerState,
        (false, false) => Readout::None,
        (true, false) => {
            return Err("articulation_readout without readout_per_state: the readout over all \
                        states at once was removed; refit these weights with `art refit \
                        --per-state`"
                .into());
        }
        (false, true) => return Err("readout_per_state needs articulation_readout".into()),
    };
    if map.contains_key("readout") {
        return Err("both readout and the older articulation_readout / readout_per_state".into());
    }
    let legacy = serde_json::to_value(legacy).map_err(|e| e.to_string())?;
    map.insert("readout".into(), legacy);
    Ok(())
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig::tiny()
    }
}

impl ModelConfig {
    /// The paper's model: 128² inputs, 8×8 patches, T = 2, embedding 256,
    /// 16 heads, 32 blocks (3:1 cross/self), P0 = 8 slots, 24² hexa-plane
    /// tokens upsampled to 192². Channels per plane are not given in the
    /// paper; 32 as in LIRM-style hexa-planes.
    pub fn paper() -> Self {
        ModelConfig {
            preset: "paper".into(),
            image_size: 128,
            patch_size: 8,
            states: 2,
            dim: 256,
            heads: 16,
            blocks: 32,
            block_pattern: vec![
                BlockKind::Cross,
                BlockKind::Cross,
                BlockKind::Cross,
                BlockKind::SelfAttention,
            ],
            cross_direction: CrossDirection::PartQueries,
            mlp_ratio: 4,
            slots: 8,
            plane_grid: 24,
            plane_upsample: 8,
            plane_channels: 32,
            plane_refine: 0,
            radius: 1.0,
            dino_features: 0,
            limit_output: false,
            readout: Readout::None,
        }
    }

    /// Between the two: 128² inputs, embedding 192, 12 blocks, 8² tokens per
    /// plane pair upsampled 8× to 64² planes.
    pub fn small() -> Self {
        ModelConfig {
            preset: "small".into(),
            dim: 192,
            heads: 6,
            blocks: 12,
            plane_grid: 8,
            plane_channels: 16,
            ..ModelConfig::paper()
        }
    }

    /// Small enough to train on 2 CPU cores: 64² inputs, embedding 128,
    /// 8 blocks, 4² tokens per plane pair upsampled 8× to 32² planes with 16
    /// channels, refined by a residual convolution of 32 hidden channels
    /// (docs/experiments.md).
    pub fn tiny() -> Self {
        ModelConfig {
            preset: "tiny".into(),
            image_size: 64,
            dim: 128,
            heads: 4,
            blocks: 8,
            plane_grid: 4,
            plane_channels: 16,
            plane_refine: 32,
            ..ModelConfig::paper()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(ModelConfig::paper()),
            "small" => Some(ModelConfig::small()),
            "tiny" => Some(ModelConfig::tiny()),
            _ => None,
        }
    }

    /// Tokens per part slot: `3g²` plane tokens plus one articulation token.
    pub fn tokens_per_slot(&self) -> usize {
        3 * self.plane_grid * self.plane_grid + 1
    }

    /// Plane resolution `g · upsample`.
    pub fn plane_resolution(&self) -> usize {
        self.plane_grid * self.plane_upsample
    }

    /// Patches per image side.
    pub fn patches_per_side(&self) -> usize {
        self.image_size / self.patch_size
    }

    /// Width of one patch's raw features: RGB + 6 Plücker channels per
    /// pixel, plus the DINOv2 features where they are on.
    pub fn patch_features(&self) -> usize {
        self.patch_size * self.patch_size * (3 + 6) + self.dino_features
    }

    /// Articulation head outputs: the paper's `14 + T` (centre 3, size 3,
    /// motion logits 2, axis 3, pivot 3, dynamics T) plus one existence logit
    /// (beyond the paper, for `--parts auto`), and with `limit_output` one
    /// upper-limit output (beyond the paper).
    pub fn articulation_outputs(&self) -> usize {
        DYNAMICS_COLUMN + self.states + 1 + usize::from(self.limit_output)
    }

    /// The kind of block `i`.
    pub fn block_kind(&self, i: usize) -> BlockKind {
        self.block_pattern[i % self.block_pattern.len()]
    }

    /// Checks that the sizes fit together.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("image_size", self.image_size),
            ("patch_size", self.patch_size),
            ("states", self.states),
            ("dim", self.dim),
            ("heads", self.heads),
            ("blocks", self.blocks),
            ("mlp_ratio", self.mlp_ratio),
            ("slots", self.slots),
            ("plane_grid", self.plane_grid),
            ("plane_upsample", self.plane_upsample),
            ("plane_channels", self.plane_channels),
        ];
        if let Some((name, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("{name} must be positive"));
        }
        if !self.image_size.is_multiple_of(self.patch_size) {
            return Err(format!(
                "image_size {} is not a multiple of patch_size {}",
                self.image_size, self.patch_size
            ));
        }
        if !self.dim.is_multiple_of(self.heads) {
            return Err(format!("dim {} is not a multiple of heads {}", self.dim, self.heads));
        }
        if self.block_pattern.is_empty() {
            return Err("block_pattern must not be empty".into());
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err("radius must be positive".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_keys(keys: &str) -> String {
        let mut json = serde_json::to_value(ModelConfig::tiny()).expect("json");
        json.as_object_mut().expect("object").remove("readout");
        let body = json.to_string();
        format!("{}{keys}}}", &body[..body.len() - 1])
    }

    #[test]
    fn configs_round_trip_and_older_readout_flags_still_load() {
        let cfg = ModelConfig { readout: Readout::PerState, ..ModelConfig::tiny() };
        let json = serde_json::to_string(&cfg).expect("json");
        assert!(json.contains(r#""readout":"per_state""#), "{json}");
        assert_eq!(serde_json::from_str::<ModelConfig>(&json).expect("read"), cfg);

        // No readout key at all: none (configs older than the readout).
        let plain: ModelConfig = serde_json::from_str(&with_keys("")).expect("read");
        assert_eq!(plain, ModelConfig::tiny());
        // The two booleans of sessions 5–18.
        let both = with_keys(r#","articulation_readout":true,"readout_per_state":true"#);
        assert_eq!(serde_json::from_str::<ModelConfig>(&both).expect("read"), cfg);
        let neither = with_keys(r#","articulation_readout":false,"readout_per_state":false"#);
        assert_eq!(
            serde_json::from_str::<ModelConfig>(&neither).expect("read").readout,
            Readout::None
        );
        // The removed shared readout, and contradictions, say what is wrong.
        let shared = with_keys(r#","articulation_readout":true,"readout_per_state":false"#);
        let e = serde_json::from_str::<ModelConfig>(&shared).expect_err("shared").to_string();
        assert!(e.contains("was removed") && e.contains("--per-state"), "{e}");
        let twice =
            with_keys(r#","articulation_readout":true,"readout_per_state":true,"readout":"none""#);
        assert!(serde_json::from_str::<ModelConfig>(&twice).is_err());
        let odd = with_keys(r#","articulation_readout":1"#);
        let e = serde_json::from_str::<ModelConfig>(&odd).expect_err("number").to_string();
        assert!(e.contains("articulation_readout"), "{e}");
    }
}
