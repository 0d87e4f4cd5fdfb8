//! What several subcommands share: the weights to load, the
//! reconstruction's flags (`art reconstruct`, `art benchmark`),
//! `--loss-weights`, a joint-value pose from `--values`/`--state`, and the
//! progress bar.

use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// `--weights`, or else the bundled weights (trained here, see
/// docs/training.md; carried inside the binary, `bundled`).
pub fn weights_or_bundled(weights: Option<PathBuf>) -> Result<PathBuf> {
    match weights {
        Some(w) => Ok(w),
        None => crate::bundled::weights_dir(),
    }
}

/// The flags of the reconstruction that `art reconstruct` and `art
/// benchmark` share.
#[derive(clap::Args, Debug)]
pub struct ReconFlags {
    /// Weights folder (model.safetensors + decoder.safetensors, as `art train`
    /// writes in RUN/checkpoint). Default: the bundled weights/tiny.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Marching-cubes cells along each part box's longest side (4 to 512).
    #[arg(long, default_value_t = 96, value_parser = crate::args::within::<usize>(4, crate::args::MAX_MESH_RES))]
    pub mesh_res: usize,
    /// After the network's prediction, fit it to the capture itself for
    /// STEPS steps (default without a number: art_recon::DEFAULT_REFINE_STEPS):
    /// the parts' planes and articulation against the images and masks.
    /// `art reconstruct` writes OUT/refine.json; `art benchmark` reconstructs
    /// every sample refined as well, into OUT/recon-refined/, and reports
    /// the feed-forward and refined results side by side.
    #[arg(long, value_name = "STEPS", num_args = 0..=1, default_missing_value = "default")]
    pub refine: Option<String>,
    /// Change one refinement setting, KEY=VALUE (a field of
    /// art_recon::RefineOptions, e.g. planes_lr=0.02); repeatable.
    #[arg(long, value_name = "KEY=VALUE", requires = "refine")]
    pub refine_set: Vec<String>,
    /// Turn a predicted joint axis within DEG degrees of an axis of the
    /// object frame onto it (art_recon::snap_axis); 0: as predicted.
    #[arg(long, value_name = "DEG", default_value_t = art_recon::DEFAULT_AXIS_SNAP_DEG, value_parser = crate::args::snap_degrees)]
    pub axis_snap: f64,
}

impl ReconFlags {
    /// The weights folder to load ([`weights_or_bundled`]).
    pub fn weights_dir(&self) -> Result<PathBuf> {
        weights_or_bundled(self.weights.clone())
    }

    /// `--refine [STEPS]` with its `--refine-set`s, when refining.
    pub fn refine_options(&self) -> Result<Option<art_recon::RefineOptions>> {
        let refine = self.refine.as_deref();
        Ok(refine.map(|s| art_recon::RefineOptions::from_args(s, &self.refine_set)).transpose()?)
    }
}

/// Applies `--loss-weights name=value,…`.
pub fn set_loss_weights(w: &mut art_train::losses::LossWeights, pairs: &[String]) -> Result<()> {
    for kv in pairs {
        let (name, value) = kv
            .split_once('=')
            .with_context(|| format!("--loss-weights: expected name=value, got `{kv}`"))?;
        let value: f64 = value
            .parse()
            .with_context(|| format!("--loss-weights: `{value}` in `{kv}` is not a number"))?;
        w.set(name.trim(), value).map_err(|e| anyhow::anyhow!("--loss-weights: {e}"))?;
    }
    Ok(())
}

/// Every part's motion value from `--values` (one per movable part, in part
/// order) or `--state` (the object's stored values of that state).
pub fn per_part_values(
    obj: &art_core::ArticulatedObject,
    values: Option<Vec<f64>>,
    state: Option<usize>,
) -> Result<Vec<f64>> {
    let movable = obj.movable().count();
    match (values, state) {
        (Some(v), _) => {
            if v.len() != movable {
                bail!(
                    "--values has {} entries, but the object has {movable} movable parts",
                    v.len()
                );
            }
            if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                bail!("--values: {bad} is not a finite number");
            }
            let mut it = v.into_iter();
            Ok(obj
                .parts
                .iter()
                .map(|p| if p.joint.is_some() { it.next().unwrap_or(0.0) } else { 0.0 })
                .collect())
        }
        (None, Some(t)) if t < obj.state_count() => Ok(obj.values_at_state(t)),
        (None, Some(t)) => bail!(
            "--state {t}: the object has {} states (0..{})",
            obj.state_count(),
            obj.state_count()
        ),
        (None, None) => bail!("give --values or --state"),
    }
}

/// A progress bar of `len` steps (on stderr, drawn only on a terminal):
/// `[elapsed] bar pos/len` and then `suffix`, an indicatif template such as
/// `"{msg}"` or `"steps {msg}"`.
pub fn progress_bar(len: u64, suffix: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "[{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {suffix}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}
