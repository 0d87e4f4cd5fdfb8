//! `art-eval`: scores a reconstruction against a dataset sample, with the
//! metrics and conventions FORMATS.md fixes ("Metrics: what `art eval`
//! writes") so that numbers compare with the paper's and its baselines':
//!
//! - [`views`]: PSNR on the sample's `novel/` views, the reconstruction's
//!   textured meshes posed per state and rasterised as the generator does
//!   (LPIPS through a hook, [`EvalOptions::lpips`]);
//! - [`surface`]: Chamfer distance and F-score on area-uniform surface samples
//!   of the whole posed meshes, per input state;
//! - [`parts`]: SINGAPO's part metrics (Hungarian matching on box centres,
//!   nearest-part rule, both directions averaged, posed-box gIoU with a
//!   Monte-Carlo intersection, centroid distance), with [`hungarian()`];
//! - [`joints`]: motion type accuracy, axis angle and axis-line distance;
//! - [`summary`]: mean ± std tables per category for benchmark reports.
//!
//! [`evaluate`] reads a reconstruction folder and a sample folder and returns
//! [`Metrics`], which serialises exactly as `metrics.json`
//! ([`write_metrics_json`]).

pub mod hungarian;
pub mod joints;
pub mod parts;
pub mod summary;
pub mod surface;
pub mod views;

pub use hungarian::hungarian;
pub use joints::{axis_angle_deg, joint_metrics, line_distance, JointMetrics};
pub use parts::{match_parts, part_metrics, PartMatching, PartMetrics};
pub use summary::{summarise, MeanStd, Summary, SummaryRow};
pub use surface::{chamfer_and_fscore, sample_surface, surface_metrics, SurfaceScores};
pub use views::{psnr, render_novel_views, render_novel_views_reporting, ViewPair, PSNR_MAX_DB};

use art_core::formats::capture::Capture;
use art_core::formats::parts_json::read_parts_json;
use art_core::{ArticulatedObject, TriMesh};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The metrics of one sample, serialised exactly as FORMATS.md's
/// `metrics.json` (every key present; `null` where a metric is undefined).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Mean PSNR (dB) over the novel views, each capped at [`PSNR_MAX_DB`].
    pub psnr: Option<f64>,
    /// Mean LPIPS over the novel views; `None` unless [`EvalOptions::lpips`]
    /// is given.
    pub lpips: Option<f64>,
    /// Squared Chamfer distance, both directions summed, mean over states.
    pub chamfer: Option<f64>,
    /// F-score at `tau`, mean over states.
    pub fscore: Option<f64>,
    /// `1 − mean gIoU` (SINGAPO).
    pub giou_dist: Option<f64>,
    /// Mean posed box-centre distance (SINGAPO).
    pub centroid_dist: Option<f64>,
    /// `None` when the truth has no (matched) movable part.
    pub motion_type_acc: Option<f64>,
    pub axis_err_deg: Option<f64>,
    /// `None` without a matched revolute pair.
    pub pivot_err: Option<f64>,
    /// `total` of the reconstruction's `timings.json`.
    pub runtime_s: Option<f64>,
}

/// Computes LPIPS for a sample's novel views: gets every rendered/reference
/// pair ([`ViewPair`], RGB in `[0, 1]`) at once, so it can batch, and returns
/// one distance per pair; [`evaluate`] stores their mean in
/// [`Metrics::lpips`].
pub type LpipsHook = Arc<dyn Fn(&[ViewPair]) -> Result<Vec<f64>, String> + Send + Sync>;

/// What an evaluation is doing, for a progress display ([`ProgressHook`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalStep {
    /// Sampling the surfaces and the boxes (Chamfer, F-score, gIoU).
    Surfaces,
    /// `done` of `total` novel views rendered and read.
    NovelViews { done: usize, total: usize },
    /// LPIPS on the rendered novel views.
    Lpips,
}

/// Called as an evaluation moves on ([`EvalStep`]); from worker threads too.
pub type ProgressHook = Arc<dyn Fn(EvalStep) + Send + Sync>;

/// Evaluation settings; the defaults are FORMATS.md's.
#[derive(Clone)]
pub struct EvalOptions {
    /// Surface points per mesh and state for Chamfer/F-score (10,000).
    pub surface_points: usize,
    /// F-score threshold on the nearest-neighbour distance (0.1).
    pub fscore_tau: f64,
    /// Monte-Carlo points per box for the gIoU intersection (10,000).
    pub box_points: usize,
    /// Poses per joint range for the part metrics (5).
    pub box_poses: usize,
    /// Seed of every random sample (surface points, box points).
    pub seed: u64,
    /// Render and score the novel views (PSNR, LPIPS); off leaves both `None`.
    pub novel_views: bool,
    /// LPIPS on the novel views, if available.
    pub lpips: Option<LpipsHook>,
    /// Told what the evaluation is doing (a progress bar), if set.
    pub progress: Option<ProgressHook>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            surface_points: 10_000,
            fscore_tau: 0.1,
            box_points: 10_000,
            box_poses: 5,
            seed: 0,
            novel_views: true,
            lpips: None,
            progress: None,
        }
    }
}

impl std::fmt::Debug for EvalOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EvalOptions")
            .field("surface_points", &self.surface_points)
            .field("fscore_tau", &self.fscore_tau)
            .field("box_points", &self.box_points)
            .field("box_poses", &self.box_poses)
            .field("seed", &self.seed)
            .field("novel_views", &self.novel_views)
            .field("lpips", &self.lpips.as_ref().map(|_| "<hook>"))
            .field("progress", &self.progress.as_ref().map(|_| "<hook>"))
            .finish()
    }
}

/// Everything that can go wrong in an evaluation; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Reading `parts.json`, a mesh, the novel capture or an image (the core
    /// error names the file and field).
    #[error(transparent)]
    Core(#[from] art_core::Error),
    /// Prediction, truth and capture do not fit together.
    #[error("{path}: {message}")]
    Mismatch { path: PathBuf, message: String },
    /// `timings.json` exists but cannot be used.
    #[error("{path}: {message}")]
    Timings { path: PathBuf, message: String },
    /// The LPIPS hook failed.
    #[error("LPIPS: {0}")]
    Lpips(String),
}

/// splitmix64 of `(a, b)`: independent seeds per state or stream.
pub(crate) fn mix_seed(a: u64, b: u64) -> u64 {
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_add(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The first non-finite number of an object (a box, joint, value, mesh
/// vertex, texture coordinate or colour), named as `parts[k].…`: a
/// prediction holding one is an error, never a score.
pub fn first_non_finite(obj: &ArticulatedObject) -> Option<String> {
    let bad = |v: &[f64]| v.iter().any(|x| !x.is_finite());
    let bad32 = |v: &[f32]| v.iter().any(|x| !x.is_finite());
    for (k, p) in obj.parts.iter().enumerate() {
        let b = &p.bbox;
        if bad(&[b.center.x, b.center.y, b.center.z, b.size.x, b.size.y, b.size.z]) {
            return Some(format!("parts[{k}].bbox"));
        }
        if bad(&p.values) {
            return Some(format!("parts[{k}].values"));
        }
        if let Some(j) = &p.joint {
            if bad(&[j.axis.x, j.axis.y, j.axis.z, j.pivot.x, j.pivot.y, j.pivot.z])
                || bad(&j.limits)
            {
                return Some(format!("parts[{k}].joint"));
            }
        }
        if let Some(m) = &p.mesh {
            if let Some(i) = m.positions.iter().position(|v| bad32(v)) {
                return Some(format!("parts[{k}].mesh vertex {i}"));
            }
            if let Some(i) = m.uvs.iter().flatten().position(|v| bad32(v)) {
                return Some(format!("parts[{k}].mesh texture coordinate {i}"));
            }
            if let Some(i) = m.colors.iter().flatten().position(|v| bad32(v)) {
                return Some(format!("parts[{k}].mesh colour {i}"));
            }
        }
    }
    None
}

/// Gives every part without a mesh its box (grey, as `art-core` writes such
/// parts), so that a reconstruction without meshes still renders and has a
/// surface.
pub fn with_box_meshes(mut obj: ArticulatedObject) -> ArticulatedObject {
    for p in &mut obj.parts {
        if p.mesh.is_none() {
            p.mesh = Some(TriMesh::cuboid(&p.bbox, [0.7, 0.7, 0.7]));
        }
    }
    obj
}

/// Every metric but `runtime_s` for objects already in memory: `pred` and
/// `gt` must have the same number of states (the length of `values`);
/// `novel` is the sample's novel-view capture (`None` leaves PSNR and LPIPS
/// undefined). Errors name `pred_path`, the capture or the image concerned.
pub fn evaluate_objects(
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    novel: Option<&Capture>,
    opts: &EvalOptions,
    pred_path: &Path,
) -> Result<Metrics, EvalError> {
    let states = gt.state_count();
    if pred.state_count() != states {
        return Err(EvalError::Mismatch {
            path: pred_path.to_path_buf(),
            message: format!(
                "values has {} entries per part, the ground truth has {states} states",
                pred.state_count()
            ),
        });
    }
    if let Some(what) = first_non_finite(pred) {
        return Err(EvalError::Mismatch {
            path: pred_path.to_path_buf(),
            message: format!("{what} holds a value that is not a finite number"),
        });
    }
    let mut m = Metrics::default();
    let tell = |step: EvalStep| {
        if let Some(hook) = &opts.progress {
            hook(step);
        }
    };

    // Geometry and parts (CPU-parallel inside), while nothing else runs.
    tell(EvalStep::Surfaces);
    let (surface, parts) = rayon::join(
        || {
            surface_metrics(
                pred,
                gt,
                states,
                opts.surface_points,
                opts.fscore_tau,
                mix_seed(opts.seed, 1),
            )
        },
        || {
            let unit = parts::unit_cube_samples(opts.box_points, mix_seed(opts.seed, 2));
            part_metrics(pred, gt, opts.box_poses, &unit)
        },
    );
    if let Some(s) = surface {
        m.chamfer = finite(s.chamfer);
        m.fscore = finite(s.fscore);
    }
    if let Some(p) = &parts {
        m.giou_dist = finite(p.giou_dist);
        m.centroid_dist = finite(p.centroid_dist);
        let j = joint_metrics(pred, gt, &p.matching.matched);
        m.motion_type_acc = j.motion_type_acc.and_then(finite);
        m.axis_err_deg = j.axis_err_deg.and_then(finite);
        m.pivot_err = j.pivot_err.and_then(finite);
    }

    if let (Some(capture), true) = (novel, opts.novel_views) {
        let total = capture.frames.len();
        tell(EvalStep::NovelViews { done: 0, total });
        let views = render_novel_views_reporting(pred, capture, &|done| {
            tell(EvalStep::NovelViews { done, total })
        })?;
        if !views.is_empty() {
            let n = views.len() as f64;
            m.psnr = finite(views.iter().map(ViewPair::psnr).sum::<f64>() / n);
            if let Some(hook) = &opts.lpips {
                tell(EvalStep::Lpips);
                let d = hook(&views).map_err(EvalError::Lpips)?;
                if d.len() != views.len() {
                    return Err(EvalError::Lpips(format!(
                        "the hook returned {} values for {} views",
                        d.len(),
                        views.len()
                    )));
                }
                m.lpips = finite(d.iter().sum::<f64>() / n);
            }
        }
    }
    Ok(m)
}

/// `total` of a reconstruction's `timings.json`: `None` when the file or the
/// field is absent; an error naming the file when it is not JSON or `total`
/// is not a non-negative number.
pub fn read_runtime(timings: &Path) -> Result<Option<f64>, EvalError> {
    let bytes = match std::fs::read(timings) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(art_core::Error::io(timings, e).into()),
    };
    let bad = |message: String| EvalError::Timings { path: timings.to_path_buf(), message };
    let v: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| bad(format!("invalid JSON: {e}")))?;
    match v.get("total") {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(t) => match t.as_f64() {
            Some(s) if s.is_finite() && s >= 0.0 => Ok(Some(s)),
            _ => {
                Err(bad(format!("field `total` must be a non-negative number of seconds, got {t}")))
            }
        },
    }
}

/// Scores the reconstruction in `pred_dir` (FORMATS.md, "A reconstruction":
/// `parts.json` with its meshes, optional `timings.json`) against the sample
/// in `sample_dir` (`gt/parts.json` with meshes, `novel/transforms.json` with
/// its images). Predicted parts without a mesh are scored as their boxes
/// ([`with_box_meshes`]). A sample without `novel/transforms.json` gets
/// `psnr`/`lpips` null. Errors name the file (and field) at fault.
pub fn evaluate(
    pred_dir: &Path,
    sample_dir: &Path,
    opts: &EvalOptions,
) -> Result<Metrics, EvalError> {
    let gt_path = sample_dir.join("gt").join("parts.json");
    let novel_path = sample_dir.join("novel").join("transforms.json");
    let (gt, novel) = rayon::join(
        || read_parts_json(&gt_path, true),
        || {
            (opts.novel_views && novel_path.is_file())
                .then(|| Capture::read(&novel_path))
                .transpose()
        },
    );
    evaluate_reconstruction(pred_dir, &gt?, novel?.as_ref(), opts)
}

/// [`evaluate`] with the ground truth and the novel-view capture already
/// read (for callers that score several predictions of one sample).
pub fn evaluate_reconstruction(
    pred_dir: &Path,
    gt: &ArticulatedObject,
    novel: Option<&Capture>,
    opts: &EvalOptions,
) -> Result<Metrics, EvalError> {
    let pred_path = pred_dir.join("parts.json");
    let pred = in_frame_of(with_box_meshes(read_parts_json(&pred_path, true)?), gt);
    let mut m = evaluate_objects(&pred, gt, novel, opts, &pred_path)?;
    m.runtime_s = read_runtime(&pred_dir.join("timings.json"))?;
    Ok(m)
}

/// `pred` in the object frame of `gt`: where either records
/// `capture_from_object` (a reconstruction of a capture in another frame,
/// or a ground truth whose capture was re-posed), the prediction is carried
/// through the capture's frame into the truth's, `gt_from_pred =
/// (capture_from_gt)⁻¹ ∘ capture_from_pred` (a missing one is the
/// identity), so that every metric compares in the truth's object frame as
/// FORMATS.md defines them. Boxes become the axis-aligned boxes of their
/// mapped corners ([`ArticulatedObject::mapped`]).
pub fn in_frame_of(pred: ArticulatedObject, gt: &ArticulatedObject) -> ArticulatedObject {
    let id = art_core::Similarity::identity();
    let capture_from_pred = pred.capture_from_object.unwrap_or(id);
    let capture_from_gt = gt.capture_from_object.unwrap_or(id);
    let gt_from_pred = capture_from_gt.inverse().compose(&capture_from_pred);
    if gt_from_pred.is_identity(1e-12) {
        return pred;
    }
    ArticulatedObject { capture_from_object: gt.capture_from_object, ..pred.mapped(&gt_from_pred) }
}

/// Writes `metrics.json` atomically (pretty-printed; `null` for undefined
/// metrics).
pub fn write_metrics_json(metrics: &Metrics, path: &Path) -> Result<(), EvalError> {
    let text = serde_json::to_string_pretty(metrics)
        .map_err(|source| art_core::Error::Json { path: path.to_path_buf(), source })?;
    art_core::atomic::write_file(path, format!("{text}\n").as_bytes())?;
    Ok(())
}

/// The LPIPS hook of FORMATS.md's metrics: AlexNet LPIPS v0.1 (`art-lpips`,
/// the committed weights) on every novel view pair, one image at a time.
pub fn lpips_hook(lpips: art_lpips::Lpips, device: burn::tensor::Device) -> LpipsHook {
    let lpips = std::sync::Mutex::new(lpips);
    Arc::new(move |pairs: &[ViewPair]| {
        let net = lpips.lock().map_err(|_| "LPIPS model lock poisoned".to_string())?;
        pairs
            .iter()
            .map(|p| {
                let (w, h) = (p.width as usize, p.height as usize);
                let to_chw = |rgb: &[f32]| -> Vec<f32> {
                    let mut out = vec![0.0f32; 3 * w * h];
                    for i in 0..w * h {
                        for c in 0..3 {
                            out[c * w * h + i] = rgb[3 * i + c];
                        }
                    }
                    out
                };
                let t = |rgb: &[f32]| {
                    burn::tensor::Tensor::<4>::from_data(
                        burn::tensor::TensorData::new(to_chw(rgb), [1, 3, h, w]),
                        &device,
                    )
                };
                if w < art_lpips::MIN_SIZE || h < art_lpips::MIN_SIZE {
                    return Err(format!(
                        "novel views of {w}×{h} are smaller than LPIPS' {} pixels",
                        art_lpips::MIN_SIZE
                    ));
                }
                Ok(net.forward(t(&p.rendered), t(&p.reference)).into_scalar::<f32>() as f64)
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prediction made in a capture's frame (the truth carried there by a
    /// similarity that keeps axes axis-aligned, and recording it) scores as
    /// the truth itself once carried back: every metric in the truth's frame.
    #[test]
    fn a_prediction_in_another_frame_is_scored_in_the_truths() {
        let gt = art_core::example::example_object();
        let capture_from_object = art_core::Similarity {
            rotation: art_core::nalgebra::Rotation3::from_axis_angle(
                &art_core::Vec3::z_axis(),
                std::f64::consts::FRAC_PI_2,
            ),
            translation: art_core::Vec3::new(100.0, -3.0, 40.0),
            scale: 20.0,
        };
        // The reconstruction's object frame is the capture's frame itself here.
        let pred = ArticulatedObject {
            capture_from_object: Some(art_core::Similarity::identity()),
            ..gt.mapped(&capture_from_object)
        };
        let truth =
            ArticulatedObject { capture_from_object: Some(capture_from_object), ..gt.clone() };
        let back = in_frame_of(pred.clone(), &truth);
        let opts = EvalOptions { novel_views: false, ..Default::default() };
        let m = evaluate_objects(&back, &truth, None, &opts, Path::new("pred")).expect("scores");
        assert!(m.chamfer.expect("chamfer") < 1e-8, "{m:?}");
        assert!(m.giou_dist.expect("giou") < 1e-3 && m.axis_err_deg.expect("axis") < 1e-4, "{m:?}");
        assert!(m.pivot_err.expect("pivot") < 1e-6, "{m:?}");
        // Without the records, the same prediction is far off.
        let raw = ArticulatedObject { capture_from_object: None, ..pred };
        let m = evaluate_objects(&in_frame_of(raw, &gt), &gt, None, &opts, Path::new("pred"))
            .expect("scores");
        assert!(m.chamfer.expect("chamfer") > 1.0);
    }

    #[test]
    fn metrics_serialise_as_formats_md() {
        let m = Metrics { psnr: Some(27.1), runtime_s: Some(0.8), ..Default::default() };
        let v: serde_json::Value = serde_json::to_value(m).expect("json");
        let keys: Vec<&str> = v.as_object().expect("object").keys().map(|k| k.as_str()).collect();
        let mut want = vec![
            "psnr",
            "lpips",
            "chamfer",
            "fscore",
            "giou_dist",
            "centroid_dist",
            "motion_type_acc",
            "axis_err_deg",
            "pivot_err",
            "runtime_s",
        ];
        let mut got = keys.clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want);
        assert!(v["lpips"].is_null());
        let text = serde_json::to_string(&m).expect("json");
        assert!(text.starts_with("{\"psnr\":27.1,\"lpips\":null,\"chamfer\":null"), "{text}");
        let back: Metrics = serde_json::from_str(&text).expect("read back");
        assert_eq!(back, m);
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("metrics.json");
        write_metrics_json(&m, &p).expect("write");
        let read: Metrics =
            serde_json::from_slice(&std::fs::read(&p).expect("read")).expect("parse");
        assert_eq!(read, m);
    }

    #[test]
    fn runtime_from_timings_json() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("timings.json");
        assert_eq!(read_runtime(&p).expect("absent"), None);
        std::fs::write(&p, r#"{"read": 0.1, "total": 0.75}"#).expect("write");
        assert_eq!(read_runtime(&p).expect("ok"), Some(0.75));
        std::fs::write(&p, r#"{"read": 0.1}"#).expect("write");
        assert_eq!(read_runtime(&p).expect("no total"), None);
        std::fs::write(&p, r#"{"total": "fast"}"#).expect("write");
        let e = read_runtime(&p).expect_err("bad total").to_string();
        assert!(e.contains("timings.json") && e.contains("total"), "{e}");
        std::fs::write(&p, "{").expect("write");
        assert!(read_runtime(&p).expect_err("bad json").to_string().contains("timings.json"));
    }
}
