//! The refit's token cache: every training sample run once through the
//! frozen network, its articulation tokens (and, with the readout, its
//! final image tokens) kept as rows with their targets, and the file that
//! keeps them between refits of the same weights on the same data (JSON,
//! with the image tokens in a raw `f32` sidecar).

use super::{RefitConfig, RefitProgress};
use crate::data::{load_inputs, Targets};
use crate::error::TrainError;
use art_model::ArtModel;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Cached token rows `[rows, dim]` (row-major), with each row's object where
/// the readout needs one.
#[derive(Debug, Default, Serialize, Deserialize)]
pub(super) struct TokenRows {
    pub(super) dim: usize,
    pub(super) tokens: Vec<f32>,
    /// With the readout: each row's object, the index of its image tokens
    /// in [`Contexts`].
    #[serde(default)]
    pub(super) context: Vec<usize>,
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
pub(super) struct Rows {
    #[serde(flatten)]
    pub(super) tokens: TokenRows,
    pub(super) targets: Targets,
}

impl Rows {
    pub(super) fn len(&self) -> usize {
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
pub(super) struct ExistenceRows {
    #[serde(flatten)]
    pub(super) tokens: TokenRows,
    pub(super) target: Vec<f32>,
}

/// The final image tokens that the readout reads, one `[n, dim]` block per
/// network run (kept only with the readout; in the token cache file they
/// are a raw little-endian `f32` sidecar, `FILE.images`, not JSON).
#[derive(Debug, Default)]
pub(super) struct Contexts {
    pub(super) n: usize,
    pub(super) dim: usize,
    pub(super) data: Vec<f32>,
}

impl Contexts {
    /// Appends one run's image tokens; returns their index.
    fn push(&mut self, image: &[f32]) -> usize {
        self.data.extend_from_slice(image);
        self.data.len() / (self.n * self.dim) - 1
    }

    /// Blocks `ids` as `[ids.len(), n, dim]`.
    pub(super) fn gather(&self, ids: &[usize], device: &Device) -> Tensor<3> {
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
            return Err(TrainError::Cache {
                path: path.to_path_buf(),
                message: format!("not whole blocks of {n}×{dim} f32 image tokens"),
            });
        }
        let data =
            bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        Ok(Contexts { n, dim, data })
    }
}

/// Every cached row of a refit, and what they were computed from.
#[derive(Debug, Serialize, Deserialize)]
pub(super) struct TokenCache {
    /// FNV-1a of the network's weights and config, the sample names and the
    /// split settings.
    pub(super) fingerprint: String,
    pub(super) train: Rows,
    pub(super) holdout: Rows,
    pub(super) train_e: ExistenceRows,
    pub(super) holdout_e: ExistenceRows,
    pub(super) extract_seconds: f64,
    /// Image tokens per context (0 without the readout).
    #[serde(default)]
    pub(super) context_tokens: usize,
    #[serde(skip)]
    pub(super) contexts: Contexts,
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
    let readout = if cfg.with_readout() { " readout" } else { "" };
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
        Ok((tensor_values(art), cfg.with_readout().then(|| tensor_values(image))))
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

/// The tokens of a refit of the weights folder `weights` on samples `dirs`
/// (`held`: which are held out): from `tokens_file` when it holds those of
/// this network, data and split, else computed (and written there).
pub(super) fn load_or_extract(
    weights: &Path,
    dirs: &[PathBuf],
    held: &[bool],
    cfg: &RefitConfig,
    tokens_file: Option<&Path>,
    device: &Device,
    progress: &mut dyn FnMut(&RefitProgress),
) -> Result<TokenCache, TrainError> {
    let fingerprint = fingerprint(weights, dirs, cfg)?;
    let cached = match tokens_file {
        Some(f) if f.is_file() => {
            let text = std::fs::read_to_string(f).map_err(|e| art_core::Error::io(f, e))?;
            let mut c: TokenCache =
                serde_json::from_str(&text).map_err(|e| TrainError::json(f, e))?;
            if c.fingerprint == fingerprint && cfg.with_readout() {
                c.contexts =
                    Contexts::read(&Contexts::sidecar(f), c.context_tokens, c.train.tokens.dim)?;
            }
            (c.fingerprint == fingerprint).then_some(c)
        }
        _ => None,
    };
    if let Some(c) = cached {
        return Ok(c);
    }
    let model_path = weights.join("model.safetensors");
    let c = extract_tokens(&model_path, device, dirs, held, cfg, fingerprint, progress)?;
    if let Some(f) = tokens_file {
        if cfg.with_readout() {
            c.contexts.write(&Contexts::sidecar(f))?;
        }
        let text = serde_json::to_string(&c).map_err(|e| TrainError::json(f, e))?;
        art_core::atomic::write_file(f, text.as_bytes())?;
    }
    Ok(c)
}

pub(super) fn tensor_values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}
