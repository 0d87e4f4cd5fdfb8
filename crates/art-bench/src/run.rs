//! Reconstruct and evaluate every sample of a split, in parallel (one
//! sample per worker thread), and score the mean-prior baseline on the
//! same samples.

use crate::baseline::{BaselineError, MeanPrior};
use art_core::formats::capture::Capture;
use art_core::formats::parts_json::read_parts_json;
use art_eval::{evaluate_objects, evaluate_reconstruction, EvalError, EvalOptions, Metrics};
use art_recon::{reconstruct, write_reconstruction, ReconError, ReconOptions, Weights};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Errors of a benchmark; each names the sample or file at fault.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error(transparent)]
    Baseline(#[from] BaselineError),
    #[error("{sample}: reconstruct: {source}")]
    Recon {
        sample: PathBuf,
        #[source]
        source: ReconError,
    },
    #[error("{sample}: eval: {source}")]
    Eval {
        sample: PathBuf,
        #[source]
        source: EvalError,
    },
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
}

/// One sample's line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The sample folder's name.
    pub sample: String,
    pub category: String,
    pub parts: usize,
    /// The model's reconstruction.
    pub model: Metrics,
    /// The mean-prior baseline; `None` without a prior or for a category
    /// the prior has not seen.
    pub baseline: Option<Metrics>,
    /// The model's reconstruction refined on the capture (`--refine`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<Metrics>,
}

/// A sample the benchmark could not reconstruct or score: its line of
/// `metrics.jsonl` (`{"sample": …, "failed": "the error"}`). The run goes on
/// with the other samples, and the report counts and lists the failures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The sample folder's name.
    pub sample: String,
    /// The error, as the command line would print it.
    pub failed: String,
}

/// Benchmark settings.
#[derive(Debug, Clone, Default)]
pub struct BenchOptions {
    /// The feed-forward reconstruction's options; with `recon.refine` set,
    /// each sample is reconstructed twice, without and with the refinement.
    pub recon: ReconOptions,
    pub eval: EvalOptions,
    /// Which reconstructions stay on disk once scored.
    pub keep: KeepRecon,
}

/// Which samples' reconstruction folders a benchmark keeps once they are
/// scored. A `tiny` reconstruction at the default mesh resolution is 10–35
/// MB (mostly its OBJ meshes), so keeping every one of a 560-sample split
/// takes about 10 GB, twice that refined; the metrics are in
/// `metrics.jsonl` either way.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum KeepRecon {
    /// Every sample's.
    #[default]
    All,
    /// These samples' (folder names) only; the others are removed as soon
    /// as they are scored.
    Only(BTreeSet<String>),
}

impl KeepRecon {
    fn keeps(&self, sample: &str) -> bool {
        match self {
            KeepRecon::All => true,
            KeepRecon::Only(kept) => kept.contains(sample),
        }
    }
}

/// Reconstructs each sample into `recon_root/<sample>/` (and, refined,
/// into `recon_root/../recon-refined/<sample>/` when `opts.recon.refine` is
/// set), evaluates it and the baseline; `progress` is called once per finished sample with its
/// name (from worker threads). Results come back in the order of `samples`:
/// a sample that fails is a [`Failure`], and the others still run.
pub fn run_benchmark(
    samples: &[PathBuf],
    weights: &Weights,
    prior: Option<&MeanPrior>,
    opts: &BenchOptions,
    recon_root: &Path,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<Result<Record, Failure>>, BenchError> {
    std::fs::create_dir_all(recon_root).map_err(|e| art_core::Error::io(recon_root, e))?;
    if opts.recon.refine.is_some() {
        let refined = refined_root(recon_root);
        std::fs::create_dir_all(&refined).map_err(|e| art_core::Error::io(&refined, e))?;
    }
    let results = samples
        .par_iter()
        .map(|dir| {
            let r = one_sample(dir, weights, prior, opts, recon_root)
                .map_err(|e| Failure { sample: sample_name(dir), failed: error_chain(&e) });
            progress(&sample_name(dir));
            r
        })
        .collect();
    // A root that kept nothing is not left behind empty.
    for root in recon_roots(recon_root) {
        let _ = std::fs::remove_dir(root);
    }
    Ok(results)
}

/// A sample's category: its ground truth's, or else the folder name's
/// (`<category>_<seed>_s<sequence>`).
pub fn sample_category(dir: &Path) -> String {
    let from_gt =
        read_parts_json(&dir.join("gt/parts.json"), false).ok().and_then(|gt| gt.category);
    from_gt.unwrap_or_else(|| category_from_name(&sample_name(dir)))
}

fn category_from_name(name: &str) -> String {
    name.rsplitn(3, '_').last().unwrap_or(name).to_string()
}

fn sample_name(dir: &Path) -> String {
    dir.file_name().map_or_else(|| "sample".into(), |n| n.to_string_lossy().into_owned())
}

/// An error with its causes, on one line.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let c_text = c.to_string();
        if !text.contains(&c_text) {
            text.push_str(": ");
            text.push_str(&c_text);
        }
        cause = c.source();
    }
    text
}

fn one_sample(
    dir: &Path,
    weights: &Weights,
    prior: Option<&MeanPrior>,
    opts: &BenchOptions,
    recon_root: &Path,
) -> Result<Record, BenchError> {
    let name = sample_name(dir);
    let eval_err = |source| BenchError::Eval { sample: dir.to_path_buf(), source };
    let plain = ReconOptions { refine: None, ..opts.recon.clone() };
    let out = reconstruct_into(dir, weights, &plain, &recon_root.join(&name))?;
    let refined_out = match &opts.recon.refine {
        None => None,
        Some(_) => Some(reconstruct_into(
            dir,
            weights,
            &opts.recon,
            &refined_root(recon_root).join(&name),
        )?),
    };

    // The truth and the novel views, read once for the model and the baseline.
    let gt_path = dir.join("gt/parts.json");
    let gt = read_parts_json(&gt_path, true)?;
    let novel_path = dir.join("novel/transforms.json");
    let novel = (opts.eval.novel_views && novel_path.is_file())
        .then(|| Capture::read(&novel_path))
        .transpose()?;
    let model = evaluate_reconstruction(&out, &gt, novel.as_ref(), &opts.eval).map_err(eval_err)?;
    let refined = refined_out
        .map(|out| evaluate_reconstruction(&out, &gt, novel.as_ref(), &opts.eval))
        .transpose()
        .map_err(eval_err)?;
    let category = gt.category.clone().unwrap_or_else(|| category_from_name(&name));
    let baseline = match prior.and_then(|p| p.predict(&category, gt.parts.len(), gt.state_count()))
    {
        None => None,
        Some(pred) => Some(
            evaluate_objects(&pred, &gt, novel.as_ref(), &opts.eval, &gt_path).map_err(eval_err)?,
        ),
    };
    if !opts.keep.keeps(&name) {
        for root in recon_roots(recon_root) {
            let folder = root.join(&name);
            if folder.exists() {
                std::fs::remove_dir_all(&folder).map_err(|e| art_core::Error::io(&folder, e))?;
            }
        }
    }
    Ok(Record { sample: name, category, parts: gt.parts.len(), model, baseline, refined })
}

/// The refined reconstructions' folder beside `recon_root`: its name with
/// `-refined` (`recon` → `recon-refined`).
fn refined_root(recon_root: &Path) -> PathBuf {
    let name = recon_root.file_name().map_or_else(|| "recon".into(), |n| n.to_string_lossy());
    recon_root.with_file_name(format!("{name}-refined"))
}

/// `recon_root` and its refined twin ([`refined_root`]).
fn recon_roots(recon_root: &Path) -> [PathBuf; 2] {
    [recon_root.to_path_buf(), refined_root(recon_root)]
}

/// Reconstructs the sample at `dir` into `out` (replacing it).
fn reconstruct_into(
    dir: &Path,
    weights: &Weights,
    opts: &ReconOptions,
    out: &Path,
) -> Result<PathBuf, BenchError> {
    let recon_err = |source| BenchError::Recon { sample: dir.to_path_buf(), source };
    let started = std::time::Instant::now();
    let rec = reconstruct(dir, weights, opts).map_err(recon_err)?;
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| art_core::Error::io(out, e))?;
    }
    write_reconstruction(&rec, weights, out, started).map_err(recon_err)?;
    Ok(out.to_path_buf())
}

/// Writes `metrics.jsonl`, one [`Record`] or [`Failure`] per line, in the
/// order given, atomically.
pub fn write_metrics_jsonl(
    results: &[Result<Record, Failure>],
    path: &Path,
) -> Result<(), BenchError> {
    let mut text = String::new();
    for r in results {
        let line = match r {
            Ok(record) => serde_json::to_string(record),
            Err(failure) => serde_json::to_string(failure),
        }
        .map_err(|source| art_core::Error::Json { path: path.to_path_buf(), source })?;
        text.push_str(&line);
        text.push('\n');
    }
    art_core::atomic::write_file(path, text.as_bytes())?;
    Ok(())
}
