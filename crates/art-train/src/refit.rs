//! Refitting the articulation head on frozen tokens: a last training stage,
//! beyond the paper, for a small compute budget.
//!
//! Why: in the joint run the articulation head shares every step with the
//! rendering losses and sees each object a few times (≈ 8 passes over 5,600
//! samples in ≈ 12 CPU-hours), at a learning rate that the cosine has
//! already brought down; its box and joint losses were still falling when
//! the run had to stop. The transformer's articulation tokens carry more
//! than the head has learnt to read. Here the whole network is frozen, every
//! training sample goes through it once, and its articulation tokens are
//! cached (≈ 0.06 s a sample on two threads); the two-layer head is then
//! trained on the cache for many epochs (≈ 0.2 s an epoch), starting from
//! its jointly trained weights, with the articulation losses of Sec. 3.4.
//! The planes and the field decoder are untouched, but a part's field lives
//! in its box (`x̂ = (x − centre)/(size/2)`), so the refitted boxes also move
//! and rescale the part geometry: on the bundled run the box metrics gained
//! far more than the surface lost (docs/training.md has both).
//!
//! Two outputs beyond the paper are learnt here: the upper joint limit
//! (`ModelConfig::limit_output`, added to the head as a zero column so the
//! other outputs start unchanged), and a gIoU term on the rest boxes
//! ([`crate::losses::giou_loss`]) beside the box MSE.
//!
//! With `readout`, a cross-attention block is trained with the head
//! (`ModelConfig::articulation_readout`): each part's articulation token
//! queries the object's final image tokens once more, so the head is no
//! longer limited to what the joint run put in the token. It is added with
//! zeroed residual branches (an identity, so epoch 0 is still the starting
//! head) and otherwise as a copy of the network's last block, whose
//! attention already routes image tokens to part tokens. The image tokens
//! are cached with the articulation tokens, and the readout's key/value
//! projections are kept as copied, so that every object's keys and values
//! are computed once ([`KeysValues`]).
//!
//! With `per_state` as well (`ModelConfig::readout_per_state`), the readout
//! attends to each state's image tokens on their own and the head runs once
//! per state: a state's dynamics are read from that state's views alone
//! (the joint run's tokens gave the same values whichever state the images
//! showed). It starts as the same identity; keys and values are the same
//! cache, split by the state of their views.
//!
//! Held out: every `holdout_every`-th object (by sorted object name, a
//! sample folder's name without its `_sN` sequence suffix, so that no
//! sequence of a held-out object is trained on) scores each epoch; the
//! epoch with the lowest held-out loss is kept, and the starting head is
//! epoch 0 — so the refit never ships a head that does worse on held-out
//! objects than the one it started from. The test split is never read.
//!
//! Existence: as in the joint run, every `existence_every`-th sample is also
//! run with all slots, and those tokens train the existence logit (BCE).
//!
//! Losses are averaged over the rows (parts) of a minibatch rather than per
//! object first: with batches of hundreds of rows the difference is a
//! reweighting towards objects with more parts, which we accept.

use crate::data::{load_inputs, sample_dirs, Targets};
use crate::losses::{articulation_losses, binary_cross_entropy, LossWeights};
use crate::train::TrainError;
use art_core::formats::capture::Capture;
use art_model::heads::ArticulationHead;
use art_model::model::{decode_articulation, state_token_groups};
use art_model::transformer::Block;
use art_model::{ArtModel, ModelConfig};
use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How the head is refitted (saved in `OUT/refit.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitConfig {
    /// Passes over the cached training rows.
    pub epochs: usize,
    /// Rows (parts) per optimisation step.
    pub batch: usize,
    /// Peak learning rate of a cosine decay over all steps, to 5 %.
    pub lr: f64,
    pub weight_decay: f32,
    /// Every this-many-th object (sorted by name) is held out.
    pub holdout_every: usize,
    /// Every this-many-th sample is also run with all slots, for the
    /// existence logit.
    pub existence_every: usize,
    /// The articulation terms of these weights are used (the rendering
    /// terms do not apply).
    pub weights: LossWeights,
    pub seed: u64,
    /// Train a readout block with the head (`ModelConfig::articulation_readout`:
    /// the articulation tokens query the final image tokens once more),
    /// added as an identity so the refit starts from the same outputs.
    /// Weights that have one keep it (and it is trained again).
    #[serde(default)]
    pub readout: bool,
    /// With the readout: one readout per state, on that state's image
    /// tokens alone (`ModelConfig::readout_per_state`). Implies `readout`;
    /// weights that have it keep it.
    #[serde(default)]
    pub per_state: bool,
}

impl Default for RefitConfig {
    fn default() -> Self {
        RefitConfig {
            epochs: 60,
            batch: 256,
            lr: 1e-3,
            weight_decay: 0.05,
            holdout_every: 10,
            existence_every: 5,
            weights: LossWeights { bbox: 4.0, giou: 1.0, motion: 1.0, ..LossWeights::default() },
            seed: 0,
            readout: false,
            per_state: false,
        }
    }
}

/// The articulation losses of a set of rows, unweighted, and their weighted
/// total.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct HeadLosses {
    pub total: f32,
    pub bbox: f32,
    pub giou: f32,
    pub motion: f32,
    pub axis: f32,
    pub pivot: f32,
    pub dynamics: f32,
    pub existence: f32,
    pub limit: f32,
}

/// One line of `OUT/refit.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitEpoch {
    /// 0: the starting head, before any step.
    pub epoch: usize,
    /// Mean of the steps' weighted losses over the epoch (0 at epoch 0).
    pub train_loss: f32,
    pub holdout: HeadLosses,
    pub lr: f64,
    pub seconds: f64,
}

/// What the refit did (in `OUT/refit.json` beside the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitReport {
    pub config: RefitConfig,
    /// The weights folder the network and the starting head came from.
    pub source: PathBuf,
    pub train_samples: usize,
    pub holdout_samples: usize,
    pub train_rows: usize,
    pub holdout_rows: usize,
    pub extract_seconds: f64,
    /// The kept epoch (0: the starting head was not beaten).
    pub best_epoch: usize,
    pub start: HeadLosses,
    pub best: HeadLosses,
}

/// Progress of a refit, for a progress bar.
#[derive(Debug, Clone)]
pub enum RefitProgress {
    /// Tokens of `done` of `total` samples cached.
    Extract {
        done: usize,
        total: usize,
    },
    Epoch(RefitEpoch),
}

/// Cached token rows `[rows, dim]` (row-major), with each row's object where
/// the readout needs one.
#[derive(Debug, Default, Serialize, Deserialize)]
struct TokenRows {
    dim: usize,
    tokens: Vec<f32>,
    /// With the readout: each row's object, the index of its image tokens
    /// in [`Contexts`].
    #[serde(default)]
    context: Vec<usize>,
}

impl TokenRows {
    /// Appends the rows of one network run (of context `context`, with the readout).
    fn push(&mut self, tokens: &[f32], context: Option<usize>) {
        self.tokens.extend_from_slice(tokens);
        if let Some(c) = context {
            self.context.extend(std::iter::repeat_n(c, tokens.len() / self.dim));
        }
    }
}

/// Cached articulation tokens with their targets (one row per part).
#[derive(Debug, Default, Serialize, Deserialize)]
struct Rows {
    #[serde(flatten)]
    tokens: TokenRows,
    targets: Targets,
}

impl Rows {
    fn len(&self) -> usize {
        self.targets.center.len()
    }

    fn push(&mut self, tokens: &[f32], t: &Targets, context: Option<usize>) {
        self.tokens.push(tokens, context);
        self.targets.center.extend_from_slice(&t.center);
        self.targets.size.extend_from_slice(&t.size);
        self.targets.motion.extend_from_slice(&t.motion);
        self.targets.axis.extend_from_slice(&t.axis);
        self.targets.pivot.extend_from_slice(&t.pivot);
        self.targets.dynamics.extend(t.dynamics.iter().cloned());
        self.targets.limit.extend_from_slice(&t.limit);
    }
}

/// Cached all-slot tokens of the non-base slots with their existence targets.
#[derive(Debug, Default, Serialize, Deserialize)]
struct ExistenceRows {
    #[serde(flatten)]
    tokens: TokenRows,
    target: Vec<f32>,
}

/// The final image tokens that the readout reads, one `[n, dim]` block per
/// network run (kept only with the readout; in the token cache file they
/// are a raw little-endian `f32` sidecar, `FILE.images`, not JSON).
#[derive(Debug, Default)]
struct Contexts {
    n: usize,
    dim: usize,
    data: Vec<f32>,
}

impl Contexts {
    /// Appends one run's image tokens; returns their index.
    fn push(&mut self, image: &[f32]) -> usize {
        self.data.extend_from_slice(image);
        self.data.len() / (self.n * self.dim) - 1
    }

    /// Blocks `ids` as `[ids.len(), n, dim]`.
    fn gather(&self, ids: &[usize], device: &Device) -> Tensor<3> {
        let m = self.n * self.dim;
        let flat: Vec<f32> =
            ids.iter().flat_map(|&i| self.data[i * m..(i + 1) * m].iter().copied()).collect();
        Tensor::<3>::from_data(TensorData::new(flat, [ids.len(), self.n, self.dim]), device)
    }

    fn sidecar(tokens_file: &Path) -> PathBuf {
        let mut name = tokens_file.as_os_str().to_owned();
        name.push(".images");
        PathBuf::from(name)
    }

    fn write(&self, path: &Path) -> Result<(), TrainError> {
        let bytes: Vec<u8> = self.data.iter().flat_map(|v| v.to_le_bytes()).collect();
        art_core::atomic::write_file(path, &bytes)?;
        Ok(())
    }

    fn read(path: &Path, n: usize, dim: usize) -> Result<Self, TrainError> {
        let bytes = std::fs::read(path).map_err(|e| art_core::Error::io(path, e))?;
        if n * dim == 0 || !bytes.len().is_multiple_of(4 * n * dim) {
            return Err(io_err(path, format!("not whole blocks of {n}×{dim} f32 image tokens")));
        }
        let data =
            bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        Ok(Contexts { n, dim, data })
    }
}

/// The readout's keys and values of every context. Its key/value norm and
/// projections are not trained (they keep the values they start from, the
/// network's last block's, which the trained query and output projections
/// adapt to), so each context is projected once rather than at every step
/// (on the bundled run an epoch takes ≈ 11 s this way; with the projections
/// trained, the first epoch had not ended after 5 minutes).
struct KeysValues {
    keys: Contexts,
    values: Contexts,
}

impl KeysValues {
    fn new(block: &Block, contexts: &Contexts, device: &Device) -> Self {
        let count = contexts.data.len() / (contexts.n * contexts.dim).max(1);
        let empty = || Contexts { n: contexts.n, dim: contexts.dim, data: vec![] };
        let (mut keys, mut values) = (empty(), empty());
        for ids in (0..count).collect::<Vec<_>>().chunks(64) {
            let (k, v) = block.project_context(contexts.gather(ids, device));
            keys.data.extend(k.into_data().iter::<f32>());
            values.data.extend(v.into_data().iter::<f32>());
        }
        KeysValues { keys, values }
    }
}

/// What the refit trains: the head, and the readout block where there is one.
#[derive(Module, Debug)]
struct Reader {
    head: ArticulationHead,
    readout: Option<Block>,
}

/// The readout with its cached keys and values, and the image tokens each
/// of its inputs attends to: all of them (`groups` empty), or with
/// `readout_per_state` one group per state (indices into every context,
/// which all have the same views in the same order).
struct Readout<'a> {
    block: &'a Block,
    kv: &'a KeysValues,
    groups: &'a [Vec<i64>],
}

/// The head's inputs for rows `idx` of `rows`: the cached tokens
/// themselves, or with the readout the tokens updated from their objects'
/// image tokens (one input, or one per state group). The rows of one object
/// query one context together, padded to the largest count of rows per
/// object in `idx` (a query row attends to the image tokens only, so the
/// padding changes nothing and is dropped after).
fn head_inputs(
    readout: Option<&Readout>,
    rows: &TokenRows,
    idx: &[usize],
    device: &Device,
) -> Vec<Tensor<2>> {
    let TokenRows { dim, tokens, context } = rows;
    let dim = *dim;
    let Some(Readout { block, kv, groups }) = readout else {
        return vec![gather_rows(tokens, dim, idx, device)];
    };
    let mut objects: Vec<usize> = vec![];
    let mut counts: Vec<usize> = vec![];
    let mut slot_of: Vec<(usize, usize)> = Vec::with_capacity(idx.len());
    let mut group = std::collections::HashMap::new();
    for &i in idx {
        let g = *group.entry(context[i]).or_insert_with(|| {
            objects.push(context[i]);
            counts.push(0);
            objects.len() - 1
        });
        slot_of.push((g, counts[g]));
        counts[g] += 1;
    }
    let width = counts.iter().copied().max().unwrap_or(1);
    let mut queries = vec![0f32; objects.len() * width * dim];
    for (&i, &(g, k)) in idx.iter().zip(&slot_of) {
        queries[(g * width + k) * dim..][..dim].copy_from_slice(&tokens[i * dim..(i + 1) * dim]);
    }
    let queries =
        Tensor::<3>::from_data(TensorData::new(queries, [objects.len(), width, dim]), device);
    let (keys, values) = (kv.keys.gather(&objects, device), kv.values.gather(&objects, device));
    let flat: Vec<i64> = slot_of.iter().map(|&(g, k)| (g * width + k) as i64).collect();
    let rows_of = Tensor::<1, Int>::from_data(TensorData::new(flat, [idx.len()]), device);
    let attend = |keys: Tensor<3>, values: Tensor<3>| {
        let out = block.attend_projected(queries.clone(), keys, values);
        out.reshape([objects.len() * width, dim]).select(0, rows_of.clone())
    };
    if groups.is_empty() {
        return vec![attend(keys, values)];
    }
    groups
        .iter()
        .map(|g| {
            if g.is_empty() {
                // No views of this state: its input is the token itself (as
                // in `ArtModel::read_out`).
                return gather_rows(tokens, dim, idx, device);
            }
            let ids = Tensor::<1, Int>::from_data(TensorData::new(g.clone(), [g.len()]), device);
            attend(keys.clone().select(1, ids.clone()), values.clone().select(1, ids))
        })
        .collect()
}

/// Rows `idx` of a row-major `[n, dim]` token buffer as a `[idx.len(), dim]` tensor.
fn gather_rows(tokens: &[f32], dim: usize, idx: &[usize], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> =
        idx.iter().flat_map(|&i| tokens[i * dim..(i + 1) * dim].iter().copied()).collect();
    Tensor::<2>::from_data(TensorData::new(flat, [idx.len(), dim]), device)
}

/// Every cached row of a refit, and what they were computed from.
#[derive(Debug, Serialize, Deserialize)]
struct TokenCache {
    /// FNV-1a of the network's weights and config, the sample names and the
    /// split settings.
    fingerprint: String,
    train: Rows,
    holdout: Rows,
    train_e: ExistenceRows,
    holdout_e: ExistenceRows,
    extract_seconds: f64,
    /// Image tokens per context (0 without the readout).
    #[serde(default)]
    context_tokens: usize,
    #[serde(skip)]
    contexts: Contexts,
}

fn fingerprint(weights: &Path, dirs: &[PathBuf], cfg: &RefitConfig) -> Result<String, TrainError> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for name in ["model.safetensors", "model.json"] {
        let p = weights.join(name);
        eat(&std::fs::read(&p).map_err(|e| art_core::Error::io(&p, e))?);
    }
    for d in dirs {
        eat(d.file_name().map(|n| n.as_encoded_bytes()).unwrap_or_default());
        eat(b"/");
    }
    let readout = if cfg.readout { " readout" } else { "" };
    eat(format!("{} {}{readout}", cfg.holdout_every, cfg.existence_every).as_bytes());
    Ok(format!("{h:016x}"))
}

/// One sample's cached rows.
struct SampleTokens {
    tokens: Vec<f32>,
    targets: Targets,
    /// The final image tokens (with the readout).
    image: Option<Vec<f32>>,
    /// The all-slot run, for every `existence_every`-th sample.
    existence: Option<AllSlotRun>,
}

/// A sample's run with all slots, which trains the existence logit.
struct AllSlotRun {
    /// Tokens of the non-base slots.
    tokens: Vec<f32>,
    /// Their existence targets (1 for a slot with a part).
    target: Vec<f32>,
    /// That run's final image tokens (with the readout).
    image: Option<Vec<f32>>,
}

/// Sample `i`'s articulation tokens (and, for every `existence_every`-th
/// sample, its all-slot tokens).
fn sample_tokens(
    frozen: &ArtModel,
    dir: &Path,
    i: usize,
    cfg: &RefitConfig,
) -> Result<SampleTokens, TrainError> {
    let mcfg = &frozen.config;
    let dim = mcfg.dim;
    let s = load_inputs(dir, mcfg)?;
    let run = |parts: usize| -> Result<(Vec<f32>, Option<Vec<f32>>), TrainError> {
        let (art, image) = frozen.articulation_tokens(&s.views, parts)?;
        Ok((tensor_values(art), cfg.readout.then(|| tensor_values(image))))
    };
    let (tokens, image) = run(s.parts)?;
    let existence =
        if cfg.existence_every > 0 && i.is_multiple_of(cfg.existence_every) && s.parts < mcfg.slots
        {
            let (all, image) = run(mcfg.slots)?;
            let target = (1..mcfg.slots).map(|k| if k < s.parts { 1.0 } else { 0.0 }).collect();
            Some(AllSlotRun { tokens: all[dim..].to_vec(), target, image })
        } else {
            None
        };
    Ok(SampleTokens { tokens, targets: s.targets, image, existence })
}

/// Runs the frozen network of `model_path` over every sample and keeps its
/// articulation tokens, on up to two threads (the flex backend runs these
/// small matrices on one core), each with its own copy of the network and
/// a contiguous half of the samples. The rows are merged in sample order,
/// so the cache does not depend on the thread count.
fn extract_tokens(
    model_path: &Path,
    device: &Device,
    dirs: &[PathBuf],
    held: &[bool],
    cfg: &RefitConfig,
    fingerprint: String,
    progress: &mut dyn FnMut(&RefitProgress),
) -> Result<TokenCache, TrainError> {
    let clock = std::time::Instant::now();
    let frozen = art_model::checkpoint::load(model_path, None, device)?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(2);
    let split = if threads > 1 { dirs.len().div_ceil(2) } else { dirs.len() };
    let done = std::sync::atomic::AtomicUsize::new(0);
    let count = || done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    let samples: Vec<SampleTokens> = std::thread::scope(|scope| {
        let second = (split < dirs.len()).then(|| {
            let count = &count;
            scope.spawn(move || -> Result<Vec<SampleTokens>, TrainError> {
                let model = art_model::checkpoint::load(model_path, None, device)?;
                (split..dirs.len())
                    .map(|i| {
                        let t = sample_tokens(&model, &dirs[i], i, cfg);
                        count();
                        t
                    })
                    .collect()
            })
        });
        let mut first = Vec::with_capacity(dirs.len());
        for (i, dir) in dirs.iter().enumerate().take(split) {
            first.push(sample_tokens(&frozen, dir, i, cfg)?);
            progress(&RefitProgress::Extract { done: count(), total: dirs.len() });
        }
        if let Some(h) = second {
            let rest = h
                .join()
                .map_err(|_| TrainError::Invalid("refit: the token thread panicked".into()))??;
            first.extend(rest);
        }
        progress(&RefitProgress::Extract { done: dirs.len(), total: dirs.len() });
        Ok::<_, TrainError>(first)
    })?;
    let dim = frozen.config.dim;
    let rows = || Rows { tokens: TokenRows { dim, ..Default::default() }, ..Default::default() };
    let erows =
        || ExistenceRows { tokens: TokenRows { dim, ..Default::default() }, target: vec![] };
    let (mut train, mut holdout, mut train_e, mut holdout_e) = (rows(), rows(), erows(), erows());
    // The readout batches objects' image tokens, so every sample needs the
    // same number of them (the same number of views).
    let images = samples
        .iter()
        .flat_map(|s| s.image.iter().chain(s.existence.as_ref().and_then(|e| e.image.as_ref())));
    let n = images.clone().next().map_or(0, |x| x.len() / dim);
    if images.clone().any(|x| x.len() != n * dim) {
        return Err(TrainError::Invalid(
            "refit --readout: the samples have different numbers of views".into(),
        ));
    }
    let mut contexts = Contexts { n, dim, data: vec![] };
    for (s, &h) in samples.iter().zip(held) {
        let (rows, erows) =
            if h { (&mut holdout, &mut holdout_e) } else { (&mut train, &mut train_e) };
        let context = s.image.as_deref().map(|x| contexts.push(x));
        rows.push(&s.tokens, &s.targets, context);
        if let Some(AllSlotRun { tokens, target, image }) = &s.existence {
            erows.tokens.push(tokens, image.as_deref().map(|x| contexts.push(x)));
            erows.target.extend_from_slice(target);
        }
    }
    Ok(TokenCache {
        fingerprint,
        train,
        holdout,
        train_e,
        holdout_e,
        extract_seconds: clock.elapsed().as_secs_f64(),
        context_tokens: contexts.n,
        contexts,
    })
}

/// A sample folder's object: its name without a trailing `_sN`.
fn object_name(dir: &Path) -> String {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    match name.rsplit_once("_s") {
        Some((obj, seq)) if !seq.is_empty() && seq.bytes().all(|b| b.is_ascii_digit()) => {
            obj.to_string()
        }
        _ => name,
    }
}

/// Which samples are held out: those of every `every`-th object by name.
fn holdout_mask(dirs: &[PathBuf], every: usize) -> Vec<bool> {
    let objects: BTreeSet<String> = dirs.iter().map(|d| object_name(d)).collect();
    let held: BTreeSet<&String> = objects
        .iter()
        .enumerate()
        .filter(|(i, _)| every > 0 && i % every == 0)
        .map(|e| e.1)
        .collect();
    dirs.iter().map(|d| held.contains(&object_name(d))).collect()
}

/// The image-token indices of each state (`readout_per_state`), the same
/// for every cached context: the readout's cache keeps one block of image
/// tokens per network run, in the order of the sample's views, so every
/// sample must show the same states in the same view order (as `art
/// generate` writes them); a sample that does not is named in the error.
fn state_groups(dirs: &[PathBuf], cfg: &ModelConfig) -> Result<Vec<Vec<i64>>, TrainError> {
    let mut layout: Option<(Vec<usize>, &Path)> = None;
    for dir in dirs {
        let cap = Capture::read(dir)?;
        let states: Vec<usize> = cap.frames.iter().map(|f| f.state).collect();
        match &layout {
            None => layout = Some((states, dir)),
            Some((first, first_dir)) if *first != states => {
                return Err(TrainError::Invalid(format!(
                    "refit --per-state: {} has views of states {states:?}, {} of {first:?}; \
                     every sample needs the same states in the same view order",
                    dir.join("transforms.json").display(),
                    first_dir.join("transforms.json").display(),
                )))
            }
            Some(_) => {}
        }
    }
    Ok(state_token_groups(&layout.map(|l| l.0).unwrap_or_default(), cfg))
}

fn tensor_values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

/// The weighted articulation losses of `reader` on rows `idx` (and
/// existence rows `eidx`), as a scalar tensor and its parts.
fn head_losses(
    reader: &Reader,
    cfg: &ModelConfig,
    weights: &LossWeights,
    (rows, idx): (&Rows, &[usize]),
    (erows, eidx): (&ExistenceRows, &[usize]),
    kv: Option<(&KeysValues, &[Vec<i64>])>,
    device: &Device,
) -> (Tensor<1>, HeadLosses) {
    let readout =
        reader.readout.as_ref().zip(kv).map(|(block, (kv, groups))| Readout { block, kv, groups });
    let readout = readout.as_ref();
    let decode = |x| decode_articulation(&reader.head, x, cfg);
    let x = head_inputs(readout, &rows.tokens, idx, device);
    let targets = rows.targets.pick(idx);
    let a = articulation_losses(&decode(x), &targets, true, device);
    let e = if eidx.is_empty() {
        Tensor::<1>::zeros([1], device)
    } else {
        let x = head_inputs(readout, &erows.tokens, eidx, device);
        let y: Vec<f32> = eidx.iter().map(|&i| erows.target[i]).collect();
        binary_cross_entropy(decode(x).existence, &y, device)
    };
    let total = a.weighted(weights) + e.clone() * weights.existence;
    let s = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
    let parts = HeadLosses {
        total: s(&total),
        bbox: s(&a.bbox),
        giou: s(&a.giou),
        motion: s(&a.motion),
        axis: s(&a.axis),
        pivot: s(&a.pivot),
        dynamics: s(&a.dynamics),
        existence: s(&e),
        limit: s(&a.limit),
    };
    (total, parts)
}

/// One epoch's batches of training rows, about `batch` rows each: rows in
/// a shuffled order, or with the readout whole objects in a shuffled order
/// (an object's rows share their image tokens, which are the cost).
fn epoch_batches(
    rows: &Rows,
    batch: usize,
    readout: bool,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<usize>> {
    if !readout {
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.shuffle(rng);
        return order.chunks(batch).map(<[usize]>::to_vec).collect();
    }
    let mut objects = object_runs(&rows.tokens.context);
    objects.shuffle(rng);
    let mut batches: Vec<Vec<usize>> = vec![vec![]];
    for r in objects {
        if batches.last().is_some_and(|b| b.len() >= batch) {
            batches.push(vec![]);
        }
        if let Some(b) = batches.last_mut() {
            b.extend(r);
        }
    }
    batches
}

/// Each object's rows, from the rows' contexts (with the readout): rows are
/// pushed object by object, slot 0 (the base) first, so an object's rows
/// are a run of equal contexts.
fn object_runs(context: &[usize]) -> Vec<std::ops::Range<usize>> {
    let mut objects: Vec<std::ops::Range<usize>> = vec![];
    for (i, c) in context.iter().enumerate() {
        match objects.last_mut() {
            Some(r) if context[r.start] == *c => r.end = i + 1,
            _ => objects.push(i..i + 1),
        }
    }
    objects
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint { path: path.to_path_buf(), message: e.to_string() }
}

/// Refits the articulation head of the weights folder `weights` (as
/// `art train` writes `RUN/checkpoint/`: `model.safetensors` + `.json`,
/// `decoder.safetensors` + `.json`) on the samples of `data`, and writes a
/// weights folder to `out` (atomically): the same network and decoder with
/// the refitted head, plus `refit.json` (config and report),
/// `refit.jsonl` (one line per epoch) and `refit.png` (the held-out loss).
/// `tokens_file`: where to keep the cached tokens between refits of the
/// same weights on the same data (JSON; recomputed when it is of other
/// weights, data or split). `device` is a plain (non-autodiff) device.
pub fn refit_articulation_head(
    weights: &Path,
    data: &Path,
    out: &Path,
    cfg: &RefitConfig,
    tokens_file: Option<&Path>,
    device: &Device,
    progress: &mut dyn FnMut(&RefitProgress),
) -> Result<RefitReport, TrainError> {
    if cfg.epochs == 0 || cfg.batch == 0 {
        return Err(TrainError::Invalid("refit: epochs and batch must be at least 1".into()));
    }
    let model_path = weights.join("model.safetensors");
    let mcfg = art_model::checkpoint::load_config(&model_path)?;
    let dirs = sample_dirs(data)?;
    if dirs.is_empty() {
        return Err(TrainError::Invalid(format!(
            "{}: no dataset samples (folders with transforms.json and gt/parts.json)",
            data.display()
        )));
    }
    let held = holdout_mask(&dirs, cfg.holdout_every);
    if held.iter().all(|h| *h) || !held.iter().any(|h| *h) {
        return Err(TrainError::Invalid(format!(
            "{}: refit needs objects both to train on and to hold out ({} samples, every {}-th object held out)",
            data.display(),
            dirs.len(),
            cfg.holdout_every
        )));
    }
    // Weights with a readout keep it.
    let per_state = cfg.per_state || mcfg.readout_per_state;
    let cfg = &RefitConfig {
        readout: cfg.readout || per_state || mcfg.articulation_readout,
        per_state,
        ..cfg.clone()
    };
    // 1. The tokens: from the cache file when it is of this network, data
    // and split, else computed (and written there).
    let fingerprint = fingerprint(weights, &dirs, cfg)?;
    let cached = match tokens_file {
        Some(f) if f.is_file() => {
            let text = std::fs::read_to_string(f).map_err(|e| art_core::Error::io(f, e))?;
            let mut c: TokenCache = serde_json::from_str(&text).map_err(|e| io_err(f, e))?;
            if c.fingerprint == fingerprint && cfg.readout {
                c.contexts =
                    Contexts::read(&Contexts::sidecar(f), c.context_tokens, c.train.tokens.dim)?;
            }
            (c.fingerprint == fingerprint).then_some(c)
        }
        _ => None,
    };
    let tokens = match cached {
        Some(c) => c,
        None => {
            let c = extract_tokens(&model_path, device, &dirs, &held, cfg, fingerprint, progress)?;
            if let Some(f) = tokens_file {
                if cfg.readout {
                    c.contexts.write(&Contexts::sidecar(f))?;
                }
                let text = serde_json::to_string(&c).map_err(|e| io_err(f, e))?;
                art_core::atomic::write_file(f, text.as_bytes())?;
            }
            c
        }
    };
    let TokenCache { train, holdout, train_e, holdout_e, extract_seconds, contexts, .. } = tokens;

    // 2. Train the head (and the readout) on the cache, from the jointly
    // trained weights.
    let ad = device.clone().autodiff();
    let mut model = art_model::checkpoint::load(&model_path, None, &ad)?;
    let mut head = model.articulation_head.clone();
    if !mcfg.limit_output {
        head = with_limit_output(head, &ad);
        model.config.limit_output = true;
    }
    model.config.articulation_readout = cfg.readout;
    model.config.readout_per_state = cfg.per_state;
    let mcfg = model.config.clone();
    let groups = if cfg.per_state { state_groups(&dirs, &mcfg)? } else { vec![] };
    let readout = match (&model.readout, model.blocks.last()) {
        (Some(block), _) => Some(block.clone()),
        (None, Some(last)) if cfg.readout => Some(Block::readout_from(last)),
        _ => None,
    };
    let kv = readout.as_ref().map(|b| KeysValues::new(b, &contexts, &ad));
    drop(contexts);
    let mut reader = Reader { head, readout };
    let mut optim = AdamWConfig::new()
        .with_beta_1(0.9)
        .with_beta_2(0.95)
        .with_weight_decay(cfg.weight_decay)
        .with_grad_clipping(Some(GradientClippingConfig::Norm(1.0)))
        .init();
    let all_holdout: Vec<usize> = (0..holdout.len()).collect();
    let all_holdout_e: Vec<usize> = (0..holdout_e.target.len()).collect();
    let kv_groups = kv.as_ref().map(|kv| (kv, groups.as_slice()));
    let score = |r: &Reader| {
        head_losses(
            r,
            &mcfg,
            &cfg.weights,
            (&holdout, &all_holdout),
            (&holdout_e, &all_holdout_e),
            kv_groups,
            &ad,
        )
        .1
    };
    let start = score(&reader);
    let mut lines = Vec::with_capacity(cfg.epochs + 1);
    let first = RefitEpoch { epoch: 0, train_loss: 0.0, holdout: start, lr: 0.0, seconds: 0.0 };
    progress(&RefitProgress::Epoch(first.clone()));
    lines.push(first);
    let (mut best, mut best_epoch, mut best_reader) = (start, 0, reader.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    // With the readout, batches are whole objects of about `batch` rows,
    // so the step count is approximate (the cosine stops at its last step).
    let steps_per_epoch = train.len().div_ceil(cfg.batch);
    let total_steps = (steps_per_epoch * cfg.epochs).max(1);
    // Existence rows per step, so one epoch also passes over them once.
    let e_batch = train_e.target.len().div_ceil(steps_per_epoch.max(1));
    let mut step = 0usize;
    for epoch in 1..=cfg.epochs {
        let clock = std::time::Instant::now();
        let batches = epoch_batches(&train, cfg.batch, cfg.readout, &mut rng);
        let mut e_order: Vec<usize> = (0..train_e.target.len()).collect();
        e_order.shuffle(&mut rng);
        let mut sum = 0.0f64;
        let mut lr = cfg.lr;
        for (b, idx) in batches.iter().enumerate() {
            let e_idx: Vec<usize> =
                e_order.iter().skip(b * e_batch).take(e_batch).copied().collect();
            let (loss, parts) = head_losses(
                &reader,
                &mcfg,
                &cfg.weights,
                (&train, idx),
                (&train_e, &e_idx),
                kv_groups,
                &ad,
            );
            if !parts.total.is_finite() {
                return Err(TrainError::NonFinite { step, value: parts.total });
            }
            sum += parts.total as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &reader);
            let progress_frac = (step as f64 / total_steps as f64).min(1.0);
            lr =
                cfg.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * progress_frac).cos()));
            reader = optim.step(lr, reader, grads);
            step += 1;
        }
        let holdout_losses = score(&reader);
        let line = RefitEpoch {
            epoch,
            train_loss: (sum / batches.len().max(1) as f64) as f32,
            holdout: holdout_losses,
            lr,
            seconds: clock.elapsed().as_secs_f64(),
        };
        if holdout_losses.total < best.total {
            (best, best_epoch, best_reader) = (holdout_losses, epoch, reader.clone());
        }
        progress(&RefitProgress::Epoch(line.clone()));
        lines.push(line);
    }

    // 3. Write the weights folder.
    model.articulation_head = best_reader.head;
    model.readout = best_reader.readout;
    let report = RefitReport {
        config: cfg.clone(),
        source: weights.to_path_buf(),
        train_samples: held.iter().filter(|h| !**h).count(),
        holdout_samples: held.iter().filter(|h| **h).count(),
        train_rows: train.len(),
        holdout_rows: holdout.len(),
        extract_seconds,
        best_epoch,
        start,
        best,
    };
    write_refit(&model, weights, out, &report, &lines)?;
    Ok(report)
}

/// `head` with one more output, the upper limit (`ModelConfig::limit_output`),
/// appended after the existing ones: a zero column and bias, so every other
/// output is unchanged and the limit starts at `ψ(0) = ½`. The new
/// parameters are rebuilt from values, so they are leaves of their own.
fn with_limit_output(head: ArticulationHead, device: &Device) -> ArticulationHead {
    let [h, n] = head.fc2.weight.dims();
    let w: Vec<f32> = head.fc2.weight.val().into_data().iter::<f32>().collect();
    let wide: Vec<f32> = w.chunks(n).flat_map(|row| row.iter().copied().chain([0.0])).collect();
    let weight = Tensor::<2>::from_data(TensorData::new(wide, [h, n + 1]), device);
    let bias = head.fc2.bias.map(|b| {
        let mut v: Vec<f32> = b.val().into_data().iter::<f32>().collect();
        v.push(0.0);
        Param::from_tensor(Tensor::<1>::from_data(TensorData::new(v, [n + 1]), device))
    });
    ArticulationHead { fc1: head.fc1, fc2: Linear { weight: Param::from_tensor(weight), bias } }
}

fn write_refit(
    model: &ArtModel,
    weights: &Path,
    out: &Path,
    report: &RefitReport,
    lines: &[RefitEpoch],
) -> Result<(), TrainError> {
    let dir = art_core::atomic::AtomicDir::create(out)?;
    let p = dir.path();
    art_model::checkpoint::save(model, &p.join("model.safetensors"))?;
    for name in ["decoder.safetensors", "decoder.json"] {
        let from = weights.join(name);
        std::fs::copy(&from, p.join(name)).map_err(|e| art_core::Error::io(&from, e))?;
    }
    let text = serde_json::to_string_pretty(report).map_err(|e| io_err(p, e))?;
    std::fs::write(p.join("refit.json"), text).map_err(|e| art_core::Error::io(p, e))?;
    let log = p.join("refit.jsonl");
    let mut f = std::fs::File::create(&log).map_err(|e| art_core::Error::io(&log, e))?;
    for l in lines {
        let s = serde_json::to_string(l).map_err(|e| io_err(&log, e))?;
        writeln!(f, "{s}").map_err(|e| art_core::Error::io(&log, e))?;
    }
    // Epoch 0 (the starting head) has a held-out score but no training loss.
    let series = |name: &str, from: usize, v: fn(&RefitEpoch) -> f32| {
        let points = lines.iter().filter(|l| l.epoch >= from);
        art_plot::Series::new(name, points.map(|l| (l.epoch as f64, v(l) as f64)).collect())
    };
    let png = p.join("refit.png");
    art_plot::line_chart(
        &png,
        "Articulation-head refit",
        "epoch",
        "weighted articulation loss",
        &[
            series("train (mean over the epoch)", 1, |l| l.train_loss),
            series("held-out objects", 0, |l| l.holdout.total),
            series("held-out box", 0, |l| l.holdout.bbox),
        ],
        true,
    )
    .map_err(|e| io_err(&png, e))?;
    dir.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_runs_split_rows_by_object() {
        let runs = object_runs(&[7, 7, 7, 7, 2, 2, 5, 5, 5]);
        assert_eq!(runs, vec![0..4, 4..6, 6..9]);
    }

    #[test]
    fn object_names_drop_the_sequence_suffix_only() {
        assert_eq!(object_name(Path::new("d/storage_2000000_s0")), "storage_2000000");
        assert_eq!(object_name(Path::new("d/storage_2000000_s12")), "storage_2000000");
        assert_eq!(object_name(Path::new("d/my_sample")), "my_sample");
        assert_eq!(object_name(Path::new("d/oven_s")), "oven_s");
    }

    #[test]
    fn growing_the_head_keeps_its_outputs() {
        let device = Device::flex();
        let cfg = ModelConfig { dim: 16, ..ModelConfig::tiny() };
        device.seed(3);
        let head = ArticulationHead::new(&cfg, &device);
        let x = Tensor::<2>::random([5, 16], burn::tensor::Distribution::Default, &device);
        let before = tensor_values(head.forward(x.clone()));
        let n = cfg.articulation_outputs();
        let grown = with_limit_output(head, &device);
        assert_eq!(grown.fc2.weight.dims(), [16, n + 1]);
        let after = tensor_values(grown.forward(x));
        for (r, row) in after.chunks(n + 1).enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if j < n { before[r * n + j] } else { 0.0 };
                assert!((v - want).abs() < 1e-5, "row {r} output {j}: {v} vs {want}");
            }
        }
    }

    #[test]
    fn holdout_keeps_every_sequence_of_an_object_together() {
        let dirs: Vec<PathBuf> = (0..6)
            .flat_map(|o| (0..3).map(move |s| PathBuf::from(format!("d/obj{o}_s{s}"))))
            .collect();
        let held = holdout_mask(&dirs, 3);
        for chunk in held.chunks(3) {
            assert!(chunk.iter().all(|h| *h == chunk[0]));
        }
        // Objects 0 and 3 of 6 (sorted) are held out.
        assert_eq!(held.iter().filter(|h| **h).count(), 6);
        assert!(held[0] && held[9] && !held[3]);
    }
}
