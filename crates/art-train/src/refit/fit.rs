//! The refit's fit: the weighted articulation losses of a set of cached
//! rows, the epochs' minibatches, and the epoch loop that trains the
//! [`Reader`] on the cache, scores it on the held-out rows after every
//! epoch and keeps the best epoch (epoch 0 being the starting head).

use super::cache::{ExistenceRows, Rows, TokenCache};
use super::readout::{head_inputs, KeysValues, Reader, Readout};
use super::{HeadLosses, RefitConfig, RefitEpoch, RefitProgress};
use crate::config::{adamw, CosineForm, WarmupCosine};
use crate::error::TrainError;
use crate::losses::{articulation_losses, binary_cross_entropy, LossWeights};
use art_model::model::decode_articulation;
use art_model::ModelConfig;
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The share of the peak learning rate that the refit's cosine ends at.
const MIN_LR_FRACTION: f64 = 0.05;

/// The refit's gradient-norm clipping.
const CLIP_NORM: f32 = 1.0;

/// What the epoch loop found.
pub(super) struct Fitted {
    /// The held-out losses of the starting head (epoch 0).
    pub(super) start: HeadLosses,
    /// The lowest held-out losses, of epoch `best_epoch`, whose reader is
    /// `best_reader`.
    pub(super) best: HeadLosses,
    pub(super) best_epoch: usize,
    pub(super) best_reader: Reader,
    /// One line per epoch, epoch 0 first.
    pub(super) lines: Vec<RefitEpoch>,
}

/// Trains `reader` (on the autodiff device `ad`) on the training rows of
/// `tokens` for `cfg.epochs` epochs of AdamW with a cosine learning rate,
/// scoring it on the held-out rows before the first epoch and after each.
/// `kv_groups`: the readout's keys and values and state groups, with the
/// readout.
pub(super) fn fit(
    mut reader: Reader,
    tokens: &TokenCache,
    kv_groups: Option<(&KeysValues, &[Vec<i64>])>,
    mcfg: &ModelConfig,
    cfg: &RefitConfig,
    ad: &Device,
    progress: &mut dyn FnMut(&RefitProgress),
) -> Result<Fitted, TrainError> {
    let TokenCache { train, holdout, train_e, holdout_e, .. } = tokens;
    let mut optim = adamw(cfg.weight_decay, CLIP_NORM);
    let all_holdout: Vec<usize> = (0..holdout.len()).collect();
    let all_holdout_e: Vec<usize> = (0..holdout_e.target.len()).collect();
    let score = |r: &Reader| {
        head_losses(
            r,
            mcfg,
            &cfg.weights,
            (holdout, &all_holdout),
            (holdout_e, &all_holdout_e),
            kv_groups,
            ad,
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
    let schedule = WarmupCosine {
        peak: cfg.lr,
        floor: MIN_LR_FRACTION,
        warmup: 0,
        steps: total_steps,
        form: CosineForm::Scale,
    };
    // Existence rows per step, so one epoch also passes over them once.
    let e_batch = train_e.target.len().div_ceil(steps_per_epoch.max(1));
    let mut step = 0usize;
    for epoch in 1..=cfg.epochs {
        let clock = std::time::Instant::now();
        let batches = epoch_batches(train, cfg.batch, cfg.with_readout(), &mut rng);
        let mut e_order: Vec<usize> = (0..train_e.target.len()).collect();
        e_order.shuffle(&mut rng);
        let mut sum = 0.0f64;
        let mut lr = cfg.lr;
        for (b, idx) in batches.iter().enumerate() {
            let e_idx: Vec<usize> =
                e_order.iter().skip(b * e_batch).take(e_batch).copied().collect();
            let (loss, parts) = head_losses(
                &reader,
                mcfg,
                &cfg.weights,
                (train, idx),
                (train_e, &e_idx),
                kv_groups,
                ad,
            );
            if !parts.total.is_finite() {
                return Err(TrainError::NonFinite { step, value: parts.total });
            }
            sum += parts.total as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &reader);
            lr = schedule.at(step);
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
    Ok(Fitted { start, best, best_epoch, best_reader, lines })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_runs_split_rows_by_object() {
        let runs = object_runs(&[7, 7, 7, 7, 2, 2, 5, 5, 5]);
        assert_eq!(runs, vec![0..4, 4..6, 6..9]);
    }
}
