//! The overfit benchmark: can the network, the field and the renderer fit
//! the objects they are trained on? `tiny` is trained on one object (or on
//! one object per articulated category), then scored on what it saw and on
//! the samples' held-out `novel/` views:
//!
//! - per-part PSNR on the training rays (the mean over the last steps of
//!   the run, as `metrics.jsonl` logs it);
//! - the **field render** (all parts volume-rendered and composited, the
//!   reconstruction's `field.safetensors` posed at each state) against the
//!   novel views: PSNR, LPIPS and mask IoU (opacity > 0.5 against the
//!   view's object mask);
//! - the extracted meshes, as `art reconstruct` extracts them on its
//!   defaults (`ReconOptions::default()`: its cells and triangle budget):
//!   FORMATS.md's Chamfer distance (and the mesh render's PSNR) through
//!   `art-eval`;
//! - the wall time of training.
//!
//! "Capability before tuning": if this does not fit, nothing downstream can.
//! Run it with `cargo bench -p art-bench --bench overfit` (`--help` there).

use art_core::formats::capture::Capture;
use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_eval::{EvalOptions, LpipsHook, ViewPair};
use art_model::ModelConfig;
use art_recon::{FieldFile, FieldRenderOptions, ReconOptions};
use art_train::train::{Stage, StepMetrics, TrainConfig, Trainer};
use burn::module::Param;
use burn::tensor::Device;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Errors of the overfit benchmark (each says which step failed).
#[derive(Debug, thiserror::Error)]
pub enum OverfitError {
    #[error("generating the data: {0}")]
    Data(String),
    #[error("training: {0}")]
    Train(#[from] art_train::train::TrainError),
    #[error("reconstructing {path}: {message}")]
    Recon { path: PathBuf, message: String },
    #[error("evaluating {path}: {message}")]
    Eval { path: PathBuf, message: String },
    #[error("config override `{0}`: {1}")]
    Override(String, String),
}

/// What one overfit run is.
#[derive(Debug, Clone)]
pub struct OverfitSpec {
    /// The objects (one train-split object of each, seed 0).
    pub categories: Vec<Category>,
    pub steps: usize,
    /// Per-part PSNR is averaged over this many final steps.
    pub tail: usize,
    /// Overrides of the run's `train.json`, `key.sub=value` (value as JSON,
    /// or a plain string), applied in order after the benchmark's defaults.
    pub overrides: Vec<String>,
    pub seed: u64,
    /// Continue (or only score) the run already in the output folder.
    pub resume: bool,
    /// Extra supervision views per state (`supervise/`, not inputs): 8, as
    /// `art generate` writes for the train split.
    pub supervision: usize,
}

impl OverfitSpec {
    /// The setting: one dishwasher (4 parts), or with `all` one
    /// object per articulated category, 1,500 steps.
    pub fn new(all: bool, steps: usize) -> Self {
        let categories = if all { Category::ORIGINAL.to_vec() } else { vec![Category::Dishwasher] };
        OverfitSpec {
            categories,
            steps,
            tail: (steps / 10).clamp(1, 100),
            overrides: vec![],
            seed: 0,
            resume: false,
            supervision: 8,
        }
    }
}

/// The scores of one object.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectScores {
    pub sample: String,
    /// Per-part PSNR over every pixel of the training views
    /// ([`art_train::val::training_view_psnr`]): the input views and the
    /// extra supervision views.
    pub train_view_psnr: f64,
    /// The same over the input views only.
    pub input_view_psnr: f64,
    /// Field render on the novel views.
    pub field_psnr: f64,
    pub field_lpips: Option<f64>,
    pub mask_iou: f64,
    /// Mesh render on the novel views and FORMATS.md's Chamfer distance.
    pub mesh_psnr: Option<f64>,
    pub chamfer: Option<f64>,
}

/// The result of an overfit run.
#[derive(Debug, Clone, Serialize)]
pub struct OverfitReport {
    pub objects: Vec<ObjectScores>,
    /// Mean per-part PSNR of the training rays over the last `tail` steps,
    /// as `metrics.jsonl` logs it (the step's random rays).
    pub train_ray_psnr: f64,
    pub train_seconds: f64,
    pub steps: usize,
    pub overrides: Vec<String>,
}

impl OverfitReport {
    fn mean(&self, f: impl Fn(&ObjectScores) -> Option<f64>) -> Option<f64> {
        let v: Vec<f64> = self.objects.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }

    /// One summary line: the means over the objects.
    pub fn summary(&self) -> String {
        let f = |v: Option<f64>, d: usize| v.map_or("–".into(), |v| format!("{v:.d$}"));
        format!(
            "{} objects, {} steps in {:.0} s: per-part PSNR {:.2} dB on the training views ({:.2} dB on the input views, {:.2} dB on the last steps' rays) | field novel PSNR {} dB, LPIPS {}, mask IoU {} | mesh PSNR {} dB, Chamfer {}",
            self.objects.len(),
            self.steps,
            self.train_seconds,
            self.mean(|o| Some(o.train_view_psnr)).unwrap_or(0.0),
            self.mean(|o| Some(o.input_view_psnr)).unwrap_or(0.0),
            self.train_ray_psnr,
            f(self.mean(|o| Some(o.field_psnr)), 2),
            f(self.mean(|o| o.field_lpips), 3),
            f(self.mean(|o| Some(o.mask_iou)), 3),
            f(self.mean(|o| o.mesh_psnr), 2),
            f(self.mean(|o| o.chamfer), 4),
        )
    }
}

/// Sets `key` (dot-separated path into the JSON of `value`) to `raw`,
/// parsed as JSON where it parses, else as a string; the key must exist.
pub fn apply_override(value: &mut serde_json::Value, setting: &str) -> Result<(), OverfitError> {
    let err = |m: &str| OverfitError::Override(setting.to_string(), m.to_string());
    let (key, raw) = setting.split_once('=').ok_or_else(|| err("expected key=value"))?;
    let mut slot = &mut *value;
    for name in key.split('.') {
        slot = slot.get_mut(name).ok_or_else(|| err(&format!("no field `{name}`")))?;
    }
    *slot = serde_json::from_str(raw).unwrap_or_else(|_| serde_json::Value::String(raw.into()));
    Ok(())
}

/// The benchmark's training configuration: `tiny` on the training defaults
/// (importance samples, eikonal term, 80 % foreground rays), articulated
/// stage, one object per step, 256 rays per state, peak learning rate 1e-3,
/// no LPIPS, then `spec.overrides`. (256 foreground-weighted rays fit as
/// well as 512 in 300 steps, docs/experiments.md, at 0.55 s a step instead
/// of 0.9.)
pub fn overfit_config(spec: &OverfitSpec) -> Result<TrainConfig, OverfitError> {
    let mut cfg = TrainConfig::new(ModelConfig::tiny(), Stage::Articulated, spec.steps);
    cfg.batch = 1;
    cfg.rays_per_state = 256;
    cfg.lr = 1e-3;
    cfg.weights.lpips = 0.0;
    cfg.seed = spec.seed;
    cfg.checkpoint_every = spec.steps.max(1);
    cfg.val_every = spec.steps.max(1); // the validation grid of the end
    let mut json =
        serde_json::to_value(&cfg).map_err(|e| OverfitError::Override("".into(), e.to_string()))?;
    for o in &spec.overrides {
        apply_override(&mut json, o)?;
    }
    serde_json::from_value(json)
        .map_err(|e| OverfitError::Override(spec.overrides.join(" "), e.to_string()))
}

/// The training objects: one train-split sample of each category (4 input
/// views, `supervision` extra supervision views and 4 novel views per
/// state, 2 states, 64² inputs and supervision).
pub fn overfit_data(
    categories: &[Category],
    supervision: usize,
    dir: &Path,
) -> Result<Vec<PathBuf>, OverfitError> {
    let spec = DatasetSpec {
        categories: categories.to_vec(),
        count: 1,
        seed: 0,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings {
            views: 4,
            states: 2,
            novel: 4,
            supervision,
            res: 64,
            sup_res: 64,
            ..Default::default()
        },
    };
    generate(&spec, dir, &|_, _| {}).map_err(|e| OverfitError::Data(e.to_string()))?;
    let mut samples: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| OverfitError::Data(format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("transforms.json").is_file())
        .collect();
    samples.sort();
    Ok(samples)
}

/// Trains on the objects in `root/data` (generated if missing) into
/// `root/run`, then reconstructs and scores each object in `root/recon`.
pub fn run_overfit(
    spec: &OverfitSpec,
    root: &Path,
    lpips: Option<LpipsHook>,
    progress: &mut dyn FnMut(&StepMetrics),
) -> Result<OverfitReport, OverfitError> {
    let data = root.join("data");
    let samples = overfit_data(&spec.categories, spec.supervision, &data)?;
    let cfg = overfit_config(spec)?;
    let run = root.join("run");
    let device = art_model::default_device();
    let started = std::time::Instant::now();
    let mut trainer = Trainer::new(cfg, &data, &run, spec.resume, None, device.clone().autodiff())?;
    trainer.run(progress)?;
    let train_seconds = started.elapsed().as_secs_f64();
    let log = run.join("metrics.jsonl");
    let psnr: Vec<f64> = std::fs::read_to_string(&log)
        .map_err(|e| OverfitError::Data(format!("{}: {e}", log.display())))?
        .lines()
        .filter_map(|l| serde_json::from_str::<StepMetrics>(l).ok())
        .map(|m| m.psnr as f64)
        .collect();
    let tail = &psnr[psnr.len().saturating_sub(spec.tail)..];
    let train_ray_psnr = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    let mut view_psnr = vec![];
    for dir in &samples {
        let sample = art_train::data::load_sample(dir, &trainer.cfg.model, false)
            .map_err(art_train::train::TrainError::from)?;
        let all = art_train::val::training_view_psnr(&trainer.net, &sample, &trainer.cfg)?;
        let mut inputs = sample.clone();
        inputs.supervision.truncate(sample.views.len());
        let input = art_train::val::training_view_psnr(&trainer.net, &inputs, &trainer.cfg)?;
        view_psnr.push((all, input));
    }
    drop(trainer);

    let weights = art_recon::load_weights(&run.join("checkpoint"), &device)
        .map_err(|e| OverfitError::Recon { path: run.clone(), message: e.to_string() })?;
    let mut objects = vec![];
    for (sample, &(all, input)) in samples.iter().zip(&view_psnr) {
        let mut scores = score_object(sample, &weights, &root.join("recon"), lpips.clone())?;
        scores.train_view_psnr = all;
        scores.input_view_psnr = input;
        objects.push(scores);
    }
    Ok(OverfitReport {
        objects,
        train_ray_psnr,
        train_seconds,
        steps: spec.steps,
        overrides: spec.overrides.clone(),
    })
}

/// Reconstructs one sample with `weights` and scores its field render and
/// its meshes on the sample's novel views.
pub fn score_object(
    sample: &Path,
    weights: &art_recon::Weights,
    recon_root: &Path,
    lpips: Option<LpipsHook>,
) -> Result<ObjectScores, OverfitError> {
    let name = sample.file_name().map_or("sample".into(), |n| n.to_string_lossy().to_string());
    let out = recon_root.join(&name);
    let recon_err = |e: String| OverfitError::Recon { path: sample.to_path_buf(), message: e };
    let rec = art_recon::reconstruct(sample, weights, &ReconOptions::default())
        .map_err(|e| recon_err(e.to_string()))?;
    art_recon::write_reconstruction(&rec, weights, &out, std::time::Instant::now())
        .map_err(|e| recon_err(e.to_string()))?;
    let eval_err = |e: String| OverfitError::Eval { path: sample.to_path_buf(), message: e };
    let opts = EvalOptions { lpips: lpips.clone(), ..Default::default() };
    let mesh = art_eval::evaluate(&out, sample, &opts).map_err(|e| eval_err(e.to_string()))?;

    let novel = Capture::read(sample.join("novel").join("transforms.json"))
        .map_err(|e| eval_err(e.to_string()))?;
    let field = FieldFile {
        planes: Param::from_tensor(rec.planes.clone()),
        center: Param::from_tensor(rec.center.clone()),
        size: Param::from_tensor(rec.size.clone()),
        decoder: weights.decoder.clone(),
    };
    // The true masks of the novel views: the ground truth rasterised as
    // the generator rasterised the views.
    let gt =
        art_core::formats::parts_json::read_parts_json(&sample.join("gt").join("parts.json"), true)
            .map_err(|e| eval_err(e.to_string()))?;
    let mut raster = art_raster::Renderer::new();
    let settings = art_eval::views::render_settings(novel.background);
    let (mut pairs, mut ious) = (vec![], vec![]);
    for (i, frame) in novel.frames.iter().enumerate() {
        let truth = raster.render(
            &art_raster::MeshInstance::object_at(&gt, &gt.values_at_state(frame.state)),
            &frame.camera,
            &settings,
        );
        let values = rec.object.values_at_state(frame.state);
        let parts = art_recon::field_parts(&field, &rec.object, &values)
            .map_err(|e| eval_err(e.to_string()))?;
        let img = art_recon::render_field(
            &field,
            &parts,
            &frame.camera,
            novel.background,
            &FieldRenderOptions::default(),
        )
        .map_err(|e| eval_err(e.to_string()))?;
        let reference = novel.load_image(i).map_err(|e| eval_err(e.to_string()))?;
        let (mut inter, mut union) = (0usize, 0usize);
        for (&a, &m) in img.opacity.iter().zip(&truth.alpha) {
            let (a, m) = (a > 0.5, m > 0.5);
            inter += usize::from(a && m);
            union += usize::from(a || m);
        }
        ious.push(if union == 0 { 1.0 } else { inter as f64 / union as f64 });
        pairs.push(ViewPair {
            frame: i,
            state: frame.state,
            width: img.width,
            height: img.height,
            rendered: img.rgb,
            reference: reference.rgb,
        });
    }
    write_strip(&pairs, &out.join("field_novel.png")).map_err(eval_err)?;
    let field_psnr = pairs.iter().map(ViewPair::psnr).sum::<f64>() / pairs.len().max(1) as f64;
    let field_lpips = match &lpips {
        Some(hook) => {
            let d = hook(&pairs).map_err(eval_err)?;
            Some(d.iter().sum::<f64>() / d.len().max(1) as f64)
        }
        None => None,
    };
    let mask_iou = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
    Ok(ObjectScores {
        sample: name,
        train_view_psnr: 0.0,
        input_view_psnr: 0.0,
        field_psnr,
        field_lpips,
        mask_iou,
        mesh_psnr: mesh.psnr,
        chamfer: mesh.chamfer,
    })
}

/// The device LPIPS runs on in the benchmark.
pub fn lpips_on(device: &Device) -> Result<LpipsHook, String> {
    let path = art_lpips::Lpips::default_weights_path();
    let net =
        art_lpips::Lpips::load(&path, device).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(art_eval::lpips_hook(net, device.clone()))
}

/// The novel views, truth above the field render, side by side (PNG).
fn write_strip(pairs: &[ViewPair], path: &Path) -> Result<(), String> {
    let Some(first) = pairs.first() else { return Ok(()) };
    let (w, h) = (first.width as usize, first.height as usize);
    let mut img = image::RgbImage::new((w * pairs.len()) as u32, (2 * h) as u32);
    for (k, pair) in pairs.iter().enumerate() {
        for (row, rgb) in [&pair.reference, &pair.rendered].into_iter().enumerate() {
            for i in 0..w * h {
                let px =
                    std::array::from_fn(|c| (rgb[3 * i + c].clamp(0.0, 1.0) * 255.0).round() as u8);
                img.put_pixel((k * w + i % w) as u32, (row * h + i / w) as u32, image::Rgb(px));
            }
        }
    }
    img.save(path).map_err(|e| format!("{}: {e}", path.display()))
}
