//! `art reconstruct --refine` (beyond the paper): the feed-forward
//! prediction is the start of a short optimisation on the capture itself.
//! Each part's hexa-planes and its articulation (box, axis, pivot, value per
//! state) are fitted, and the shared field decoder fine-tuned at a low rate
//! ([`RefineOptions::decoder_lr`]), so that the **composite** render of all
//! parts, posed per state, matches the capture's images and object masks
//! (the network's 64² input crops). The network is not run again. Real
//! captures have no per-part masks, so only the images and the object masks
//! are used.
//!
//! `β` anneals from 0.05 to training's final 0.005 (geometric): at the
//! sharp end alone the samples seldom fall in the surface's transition and
//! the geometry gets no gradient (docs/experiments.md, "Refinement on the
//! capture"). The learning rates warm up over the first tenth of the steps
//! and decay as a cosine ([`lr_factor`]).
//!
//! Regularisers keep the parts parts: a pull of every box towards its
//! prediction (a box that drifts takes its part's field with it: the planes
//! are in box-normalised coordinates) and, optionally, the eikonal term of
//! training (off by default, see [`RefineOptions::eikonal_weight`]). Each
//! part stays inside its box by construction: the renderer and the marching
//! cubes evaluate a part's field only inside it. Motion types stay as
//! predicted; optionally, where the network is unsure of one
//! ([`RefineOptions::other_kind_below`], off by default), the other type is
//! fitted too and kept if it fits clearly better.
//!
//! Where the object frame was estimated (`--normalise`), its turn about up
//! and its scale are fitted too ([`FrameCorrection`]): the network follows
//! the frame it is given, so the estimate's errors are in every part, and
//! only a change of the whole frame can take them out.
//!
//! The data term is measured before and after on a fixed grid of rays of
//! every view (midpoint samples, no randomness); if the refined value is
//! not below the starting one, the prediction is kept and the report says
//! so.

use crate::ReconError;
use art_core::Motion;
use art_data::preprocess::{PreparedView, INPUT_BACKGROUND};
use art_model::schedule::{CosineForm, WarmupCosine};
use art_model::ModelOutput;
use art_render::field::{eikonal_loss, EIKONAL_POINTS, EIKONAL_STEP};
use art_render::{kinds_from_logits, render, FieldDecoder, JointKind, Parts, Rays, RenderOptions};
use burn::module::{Module, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Steps of `--refine` without a number: chosen by measurement on the test
/// split (docs/experiments.md, "Refinement on the capture").
pub const DEFAULT_REFINE_STEPS: usize = 50;

/// Settings of [`refine`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineOptions {
    /// Optimisation steps.
    pub steps: usize,
    /// Rays per step, drawn over all views of all states.
    pub rays: usize,
    /// Share of the rays drawn among the object's pixels (mask > 0.5); the
    /// rest over all pixels, so the background stays empty.
    pub foreground: f64,
    /// Adam learning rate of the hexa-planes (the peak of the schedule,
    /// [`lr_factor`]).
    pub planes_lr: f64,
    /// Adam learning rate of the articulation's geometry (box centre and
    /// size, axis, pivot); 0 keeps it as predicted.
    pub articulation_lr: f64,
    /// Adam learning rate of the per-state joint values (the normalised
    /// dynamics in `[-1, 1]`: `2r` of travel or `2π` of turn per unit); 0
    /// keeps them as predicted. Default 0.01, 33× the geometry's: at 3e-4
    /// they moved at most about 0.01 in 50 steps (≈ 3° of turn), and the
    /// pose of each state is what the capture's masks pin down best
    /// (docs/experiments.md, "Refinement on the capture": Chamfer −39 %
    /// against −22 % with the retrain's weights).
    pub values_lr: f64,
    /// Adam learning rate of the field decoder; `None` freezes it. Default
    /// 0.01: fine-tuning the shared decoder on the capture beat freezing it
    /// (docs/experiments.md).
    pub decoder_lr: Option<f64>,
    /// Uniform and importance samples per part per ray (as in training).
    pub samples_per_part: usize,
    pub importance_samples: usize,
    /// VolSDF's `β` at the first and the last step (geometric in
    /// between). The end is training's final `β` (1/200), at which the
    /// fixed rays are measured: the field was trained to render at it.
    pub beta_start: f64,
    pub beta_end: f64,
    /// Weight of the object-mask term beside the RGB term.
    pub mask_weight: f64,
    /// Weight of the eikonal term. Default 0: the bundled weights were
    /// trained without it, their "SDF" has slopes of 30–140, and at
    /// training's weight (0.1) the term is ~10⁴ times the data term and the
    /// refinement does nothing else. Set it for weights trained with it.
    pub eikonal_weight: f64,
    /// Weight of the pull of the boxes (centre and size, object units²)
    /// towards the prediction. Default 100: a drift of 0.005 in every
    /// coordinate then costs 0.005, a seventh of the data term's usual end
    /// (0.037), so the boxes move where the capture asks for it (storage's
    /// gIoU distance still improves) and not for the little render fit
    /// that the planes can give as well. At 1 (before) they drifted freely
    /// (median 0.002, up to 0.008 per coordinate), and a thin part's box
    /// moved by 0.005 loses 0.03 of gIoU; at 1000 the render lost 0.5 dB
    /// (docs/experiments.md, "The boxes' pull").
    pub box_weight: f64,
    /// Every `eval_stride`-th pixel along each axis of every view is in the
    /// fixed ray set the data term is measured on before and after.
    pub eval_stride: usize,
    /// Try the other motion type (prismatic ↔ revolute) for the moving
    /// part least certain of its type when its probability (the softmax of
    /// its motion logits) is below this; 0 (the default) never tries. Off
    /// by default: at 0.95 it swapped 3 of the test split's 560 captures
    /// (one type better, one worse) and doubled the cost of the 19 % it
    /// tried, the 5-part storage capture of the Quickstart among them
    /// (docs/experiments.md, "The other motion type").
    pub other_kind_below: f64,
    /// Keep the other type only when its data term on the fixed rays is
    /// below this share of the predicted type's. With 1 (whichever fits
    /// better) the motion type got worse more often than better: the other
    /// type's extra freedom (a revolute pivot, a slide's reach) fits a few
    /// percent better where it is wrong. On the validation split the swaps
    /// whose data term fell by 40 % or more were right, the wrong ones fell
    /// by at most 18 %.
    pub other_kind_margin: f64,
    /// Adam learning rate of a correction of the object frame fitted with
    /// the parts: a turn about +Z (radians) and a log-scale
    /// ([`FrameCorrection`]), which carry every part at once; 0 keeps the
    /// frame. `art reconstruct` fits it only where it estimated the frame
    /// (`--normalise`), whose heading and size are approximate; a capture
    /// in the object frame keeps its own. Default 0.003: on 48 re-posed
    /// validation captures the frame's rotation error 2.72° → 2.23° and
    /// its size's mean |log ratio| 0.028 → 0.023, the refined gIoU
    /// distance −0.024 and axis error −0.41°; at 0.01 the size got worse
    /// (docs/experiments.md, "The frame fitted while refining").
    pub frame_lr: f64,
    pub seed: u64,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            steps: DEFAULT_REFINE_STEPS,
            rays: 512,
            foreground: 0.5,
            planes_lr: 0.2,
            articulation_lr: 3e-4,
            values_lr: 0.01,
            decoder_lr: Some(0.01),
            samples_per_part: 32,
            importance_samples: 32,
            beta_start: 0.05,
            beta_end: 0.005,
            mask_weight: 1.0,
            eikonal_weight: 0.0,
            box_weight: 100.0,
            eval_stride: 4,
            other_kind_below: 0.0,
            other_kind_margin: 0.75,
            frame_lr: 0.003,
            seed: 0,
        }
    }
}

impl RefineOptions {
    /// The options of `--refine [STEPS]` (`"default"`: the default steps)
    /// with `KEY=VALUE` changes (`--refine-set`), each value read as JSON
    /// (or else as a string).
    pub fn from_args(steps: &str, settings: &[String]) -> Result<Self, ReconError> {
        let mut opts = RefineOptions::default();
        if steps != "default" {
            opts.steps = steps.parse().map_err(|_| {
                ReconError::Input(format!("--refine: expected a number of steps, got `{steps}`"))
            })?;
        }
        let mut value =
            serde_json::to_value(&opts).map_err(|e| ReconError::Input(e.to_string()))?;
        for setting in settings {
            let bad = |m: &str| ReconError::Input(format!("--refine-set {setting}: {m}"));
            let (key, raw) = setting.split_once('=').ok_or_else(|| bad("expected KEY=VALUE"))?;
            let Some(slot) = value.get_mut(key) else {
                return Err(bad("no such setting (see art_recon::RefineOptions)"));
            };
            *slot = serde_json::from_str(raw).unwrap_or_else(|_| raw.into());
        }
        serde_json::from_value(value).map_err(|e| ReconError::Input(format!("--refine-set: {e}")))
    }
}

/// One step's losses (`refine.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefineStep {
    pub step: usize,
    pub loss: f64,
    pub rgb: f64,
    pub mask: f64,
    pub eikonal: f64,
    pub boxes: f64,
}

/// What [`refine`] did (`refine.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefineReport {
    pub options: RefineOptions,
    /// The data term (RGB MSE + mask weight × mask MSE) on the fixed rays,
    /// before and after.
    pub start_loss: f64,
    pub end_loss: f64,
    /// The SDF's median slope `‖∇s‖` in the boxes at the start.
    pub sdf_slope: f64,
    /// PSNR of the composite render on the fixed rays, before and after.
    pub start_psnr: f64,
    pub end_psnr: f64,
    /// Whether the refined result was kept (`end_loss < start_loss`).
    pub kept: bool,
    /// Each part's probability of its predicted motion type (1 for the
    /// base).
    pub kind_probability: Vec<f64>,
    /// The fit with one part's motion type swapped, when it was tried
    /// ([`RefineOptions::other_kind_below`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other_kind: Option<OtherKind>,
    /// The object frame's correction, when it was fitted
    /// ([`RefineOptions::frame_lr`]) and the result kept: the refined parts
    /// live in the corrected frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_correction: Option<FrameCorrection>,
    pub seconds: f64,
    /// Where the seconds went.
    pub split: RefineSplit,
    pub losses: Vec<RefineStep>,
}

/// A turn and scale of the object frame about its origin and up axis: a
/// point `x` of the corrected frame is `scale · R_z(yaw) · x` in the frame
/// the network ran in. The centre is not fitted: where the frame is
/// estimated it is the cameras' focus, exact when they aim at the object,
/// and a fitted shift drifted from it (docs/experiments.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameCorrection {
    /// Radians about +Z.
    pub yaw: f64,
    pub scale: f64,
}

impl FrameCorrection {
    /// `network_frame_from_corrected` as a similarity.
    pub fn similarity(&self) -> art_core::Similarity {
        art_core::Similarity {
            rotation: art_core::nalgebra::Rotation3::from_axis_angle(
                &art_core::Vec3::z_axis(),
                self.yaw,
            ),
            translation: art_core::Vec3::zeros(),
            scale: self.scale,
        }
    }
}

/// The fit with the other motion type for one part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OtherKind {
    /// The part's slot (`part_{part}` in parts.json).
    pub part: usize,
    /// The type it was tried with.
    pub kind: Motion,
    /// The data term on the fixed rays after the fit with the predicted
    /// types, and after the fit with this one.
    pub predicted_end_loss: f64,
    pub end_loss: f64,
    /// Whether this fit was kept (its data term below
    /// [`RefineOptions::other_kind_margin`] × the predicted type's).
    pub kept: bool,
}

/// Seconds of each part of [`refine`], summed over the steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RefineSplit {
    /// The data term on the fixed rays, before and after.
    pub measure: f64,
    /// Drawing rays, rendering and the losses.
    pub forward: f64,
    pub backward: f64,
    pub optimizer: f64,
}

/// One view of the capture as the refinement sees it: the network's input
/// crop (image on [`INPUT_BACKGROUND`], object mask, camera) and its state.
#[derive(Debug, Clone, Copy)]
pub struct RefineView<'a> {
    pub view: &'a PreparedView,
    pub state: usize,
}

impl RefineView<'_> {
    fn side(&self) -> usize {
        self.view.mask.len().isqrt()
    }

    fn ray(&self, i: usize) -> art_core::Ray {
        let s = self.side();
        self.view.camera.ray_through((i % s) as f64 + 0.5, (i / s) as f64 + 0.5)
    }

    fn rgb(&self, i: usize) -> [f32; 3] {
        let n = self.view.mask.len();
        [self.view.rgb[i], self.view.rgb[n + i], self.view.rgb[2 * n + i]]
    }
}

/// The hexa-planes being fitted.
#[derive(Module, Debug)]
struct PlaneParams {
    planes: Param<Tensor<5>>,
}

/// The articulation's geometry being fitted (raw model outputs).
#[derive(Module, Debug)]
struct PoseParams {
    center: Param<Tensor<2>>,
    size: Param<Tensor<2>>,
    axis: Param<Tensor<2>>,
    pivot: Param<Tensor<2>>,
}

/// The per-state joint values being fitted (normalised dynamics), apart
/// from the geometry: they take their own learning rate.
#[derive(Module, Debug)]
struct ValueParams {
    dynamics: Param<Tensor<2>>,
}

/// Smallest box side (object units) while fitting.
const MIN_SIZE: f64 = 1e-3;

/// The parts at state `t` from fitted values (sizes kept positive, values
/// in `[-1, 1]`).
#[allow(clippy::too_many_arguments)]
fn parts_at(
    planes: Tensor<5>,
    center: Tensor<2>,
    size: Tensor<2>,
    axis: Tensor<2>,
    pivot: Tensor<2>,
    dynamics: Tensor<2>,
    kinds: &[Option<JointKind>],
    t: usize,
) -> Parts {
    let p = center.dims()[0];
    Parts {
        planes,
        center,
        size: size.clamp_min(MIN_SIZE),
        axis,
        pivot,
        dynamics: dynamics.narrow(1, t, 1).reshape([p]).clamp(-1.0, 1.0),
        kinds: kinds.to_vec(),
    }
}

/// The parts of a (plain or fitted) model output at state `t`.
fn output_parts(out: &ModelOutput, kinds: &[Option<JointKind>], t: usize) -> Parts {
    let a = &out.articulation;
    parts_at(
        out.planes.clone(),
        a.center.clone(),
        a.size.clone(),
        a.axis.clone(),
        a.pivot.clone(),
        a.dynamics.clone(),
        kinds,
        t,
    )
}

/// Targets of a list of (view, pixel) picks of one state, as tensors:
/// RGB `[N, 3]` and mask `[N]`.
fn targets(
    views: &[RefineView],
    picks: &[(usize, usize)],
    device: &Device,
) -> (Tensor<2>, Tensor<1>) {
    let n = picks.len();
    let rgb: Vec<f32> = picks.iter().flat_map(|&(v, i)| views[v].rgb(i)).collect();
    let mask: Vec<f32> = picks.iter().map(|&(v, i)| views[v].view.mask[i]).collect();
    (
        Tensor::from_data(TensorData::new(rgb, [n, 3]), device),
        Tensor::from_data(TensorData::new(mask, [n]), device),
    )
}

fn rays_of(views: &[RefineView], picks: &[(usize, usize)], device: &Device) -> Rays {
    let rays: Vec<art_core::Ray> = picks.iter().map(|&(v, i)| views[v].ray(i)).collect();
    Rays::from_core(&rays, device)
}

/// The frame correction being fitted: `[1]` yaw (radians), `[1]` log
/// scale.
#[derive(Module, Debug)]
struct FrameParams {
    yaw: Param<Tensor<1>>,
    log_scale: Param<Tensor<1>>,
}

/// Rays of the network's frame in the corrected one: a point `x` there is
/// `e^{−σ} R_z(−ψ) x` here (the inverse of [`FrameCorrection`]);
/// directions only turn.
fn rays_in_corrected(rays: Rays, yaw: Tensor<1>, log_scale: Tensor<1>) -> Rays {
    let (c, s) = (yaw.clone().cos().reshape([1, 1]), yaw.sin().reshape([1, 1]));
    let turn = |v: Tensor<2>| {
        let (x, y, z) = (v.clone().narrow(1, 0, 1), v.clone().narrow(1, 1, 1), v.narrow(1, 2, 1));
        Tensor::cat(
            vec![x.clone() * c.clone() + y.clone() * s.clone(), y * c.clone() - x * s.clone(), z],
            1,
        )
    };
    let shrink = (-log_scale).exp().reshape([1, 1]);
    Rays { origins: turn(rays.origins) * shrink, directions: turn(rays.directions) }
}

/// [`rays_in_corrected`] for a fitted correction.
fn rays_in_fixed_frame(rays: Rays, frame: &FrameCorrection, device: &Device) -> Rays {
    let t = |v: f64| Tensor::<1>::from_data(TensorData::new(vec![v as f32], [1]), device);
    rays_in_corrected(rays, t(frame.yaw), t(frame.scale.ln()))
}

/// The data term on the fixed rays, without gradients: (RGB MSE, mask MSE).
#[allow(clippy::too_many_arguments)]
fn measure(
    decoder: &FieldDecoder,
    out: &ModelOutput,
    kinds: &[Option<JointKind>],
    frame: Option<&FrameCorrection>,
    views: &[RefineView],
    fixed: &[Vec<(usize, usize)>],
    options: &RenderOptions,
    device: &Device,
) -> Result<(f64, f64), ReconError> {
    const CHUNK: usize = 2048;
    let (mut rgb_sse, mut mask_sse, mut count) = (0.0f64, 0.0f64, 0usize);
    for (t, picks) in fixed.iter().enumerate() {
        let parts = output_parts(out, kinds, t);
        for chunk in picks.chunks(CHUNK) {
            let mut rays = rays_of(views, chunk, device);
            if let Some(frame) = frame {
                rays = rays_in_fixed_frame(rays, frame, device);
            }
            let r = render(decoder, &parts, &rays, options)?;
            let (rgb, mask) = targets(views, chunk, device);
            rgb_sse += (r.composite.rgb - rgb).square().sum().into_scalar::<f32>() as f64 / 3.0;
            mask_sse += (r.composite.opacity - mask).square().sum().into_scalar::<f32>() as f64;
            count += chunk.len();
        }
    }
    let n = count.max(1) as f64;
    Ok((rgb_sse / n, mask_sse / n))
}

/// The learning-rate schedule, a factor of each peak rate at `step` of
/// `steps`: linear warm-up over the first tenth (Adam's first steps move
/// every texel by about the full rate, whatever its gradient), then a cosine
/// decay to a tenth.
pub fn lr_factor(step: usize, steps: usize) -> f64 {
    WarmupCosine {
        peak: 1.0,
        floor: 0.1,
        warmup: (steps / 10).max(1),
        steps,
        form: CosineForm::Scale,
    }
    .at(step)
}

fn psnr(mse: f64) -> f64 {
    -10.0 * mse.max(1e-10).log10()
}

/// The median SDF slope `‖∇s‖` (central differences, as the eikonal term)
/// at points drawn uniformly in every part's box; 1 for a true distance.
/// Guarded to `[1e-3, 1e4]`.
pub fn sdf_slope(decoder: &FieldDecoder, out: &ModelOutput, rng: &mut ChaCha8Rng) -> f64 {
    const POINTS: usize = 512;
    let a = &out.articulation;
    let [p, _] = a.center.dims();
    let device = a.center.device();
    let unit: Vec<f32> = (0..p * POINTS * 3).map(|_| rng.random_range(-1.0f32..1.0)).collect();
    let unit = Tensor::<3>::from_data(TensorData::new(unit, [p, POINTS, 3]), &device);
    let size = a.size.clone().clamp_min(MIN_SIZE);
    let points =
        a.center.clone().reshape([p, 1, 3]) + unit * (size.clone().reshape([p, 1, 3]) * 0.5);
    let grad =
        decoder.sdf_gradient(out.planes.clone(), a.center.clone(), size, points, EIKONAL_STEP);
    let mut norms: Vec<f32> = grad
        .square()
        .sum_dim(2)
        .sqrt()
        .into_data()
        .iter::<f32>()
        .filter(|x| x.is_finite())
        .collect();
    if norms.is_empty() {
        return 1.0;
    }
    norms.sort_by(f32::total_cmp);
    (norms[norms.len() / 2] as f64).clamp(1e-3, 1e4)
}

/// A tensor of the plain device as a fitted parameter on `ad`.
fn param<const D: usize>(t: &Tensor<D>, ad: &Device) -> Param<Tensor<D>> {
    Param::from_tensor(Tensor::from_data(t.clone().into_data(), ad).require_grad())
}

/// A tensor's values on another device (the fitted values back on the
/// plain one, the prediction onto the autodiff one as a constant).
fn to_device<const D: usize>(t: Tensor<D>, device: &Device) -> Tensor<D> {
    Tensor::from_data(t.into_data(), device)
}

/// What one fit of [`fit`] gives: the fitted output, the decoder it was
/// tuned into (when tuned), the data term's parts on the fixed rays at the
/// end, and the steps' losses.
struct Fit {
    out: ModelOutput,
    tuned: Option<FieldDecoder>,
    /// The frame's correction, when fitted.
    frame: Option<FrameCorrection>,
    rgb: f64,
    mask: f64,
    losses: Vec<RefineStep>,
}

/// The capture as [`fit`] uses it: its views, the fixed rays (one list
/// per state), every view's object pixels, and the render settings the
/// fixed rays are measured with.
struct Target<'a> {
    views: &'a [RefineView<'a>],
    fixed: Vec<Vec<(usize, usize)>>,
    foreground: Vec<Vec<usize>>,
    eval_options: RenderOptions,
}

/// Refines the network's output `out` (planes and articulation of every
/// part) on the capture's `views` (composited on [`INPUT_BACKGROUND`], as
/// every prepared view is, and rendered on it); returns the
/// refined output (or `out` itself when refining did not lower the data
/// term), the decoder to mesh it with (the same one unless fine-tuned), and
/// the report. `progress` is told each step.
///
/// Where the predicted motion type of the least certain moving part is in
/// doubt ([`RefineOptions::other_kind_below`]), the fit is run a second
/// time from the same start with that part's type swapped (prismatic ↔
/// revolute, the same axis, and the same normalised values read as the
/// other type's), and kept if it fits the capture clearly better
/// ([`RefineOptions::other_kind_margin`]).
pub fn refine(
    decoder: &FieldDecoder,
    out: &ModelOutput,
    views: &[RefineView],
    opts: &RefineOptions,
    progress: &dyn Fn(usize, usize),
) -> Result<(ModelOutput, Option<FieldDecoder>, RefineReport), ReconError> {
    let started = Instant::now();
    let device = out.planes.device();
    let states = out.articulation.dynamics.dims()[1];
    if views.is_empty() || views.iter().any(|v| v.state >= states || v.view.mask.is_empty()) {
        return Err(ReconError::Input(format!(
            "refine: {} views, each needs a state below {states} and an image",
            views.len()
        )));
    }
    let kinds = kinds_from_logits(out.articulation.motion_logits.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let slope = sdf_slope(decoder, out, &mut rng);
    // The fixed rays, per state.
    let stride = opts.eval_stride.max(1);
    let mut fixed = vec![vec![]; states];
    for (v, view) in views.iter().enumerate() {
        let s = view.side();
        for y in (0..s).step_by(stride) {
            for x in (0..s).step_by(stride) {
                fixed[view.state].push((v, y * s + x));
            }
        }
    }
    let target = Target {
        views,
        fixed,
        // Where the random rays come from: every view's object pixels.
        foreground: views
            .iter()
            .map(|v| (0..v.view.mask.len()).filter(|&i| v.view.mask[i] > 0.5).collect())
            .collect(),
        eval_options: RenderOptions {
            samples_per_part: opts.samples_per_part,
            importance_samples: opts.importance_samples,
            beta: opts.beta_end,
            background: INPUT_BACKGROUND,
            ..Default::default()
        },
    };
    let mut split = RefineSplit::default();
    let clock = Instant::now();
    let (rgb0, mask0) =
        measure(decoder, out, &kinds, None, views, &target.fixed, &target.eval_options, &device)?;
    split.measure += clock.elapsed().as_secs_f64();
    // The data term on the fixed rays, as it is compared before and after.
    let data_term = |rgb: f64, mask: f64| rgb + opts.mask_weight * mask;
    let start_loss = data_term(rgb0, mask0);

    // The other type's fit draws the same rays as the predicted one's.
    let rng_other = rng.clone();
    let mut best = fit(decoder, out, &kinds, &target, opts, &mut rng, &mut split, progress)?;
    let kind_probability = kind_probabilities(out);
    let doubtful = (1..kinds.len())
        .filter(|&p| kind_probability[p] < opts.other_kind_below)
        .min_by(|&a, &b| kind_probability[a].total_cmp(&kind_probability[b]));
    let mut other_kind = None;
    if let Some(part) = doubtful {
        let swapped = with_kind_swapped(out, part);
        let swapped_kinds = kinds_from_logits(swapped.articulation.motion_logits.clone());
        let mut rng = rng_other;
        let other =
            fit(decoder, &swapped, &swapped_kinds, &target, opts, &mut rng, &mut split, progress)?;
        let loss = |f: &Fit| data_term(f.rgb, f.mask);
        let kept = loss(&other) < opts.other_kind_margin * loss(&best);
        other_kind = Some(OtherKind {
            part,
            kind: swapped_kinds[part].map_or(Motion::Static, JointKind::motion),
            predicted_end_loss: loss(&best),
            end_loss: loss(&other),
            kept,
        });
        if kept {
            best = other;
        }
    }
    let end_loss = data_term(best.rgb, best.mask);
    let kept = end_loss < start_loss;
    let report = RefineReport {
        options: opts.clone(),
        start_loss,
        end_loss,
        sdf_slope: slope,
        start_psnr: psnr(rgb0),
        end_psnr: psnr(best.rgb),
        kept,
        kind_probability,
        other_kind,
        frame_correction: best.frame.filter(|_| kept),
        seconds: started.elapsed().as_secs_f64(),
        split,
        losses: best.losses,
    };
    if kept {
        Ok((best.out, best.tuned, report))
    } else {
        Ok((out.clone(), None, report))
    }
}

/// Each part's probability of its predicted motion type (the softmax of
/// its two motion logits at the larger); 1 for the base, which is static.
pub fn kind_probabilities(out: &ModelOutput) -> Vec<f64> {
    let logits: Vec<f32> =
        out.articulation.motion_logits.clone().into_data().iter::<f32>().collect();
    logits
        .chunks(2)
        .enumerate()
        .map(|(p, l)| {
            if p == 0 {
                return 1.0;
            }
            let gap = (l[0] as f64 - l[1] as f64).abs();
            1.0 / (1.0 + (-gap).exp())
        })
        .collect()
}

/// `out` with part `part`'s two motion logits exchanged, so that its type
/// (the argmax) is the other one.
fn with_kind_swapped(out: &ModelOutput, part: usize) -> ModelOutput {
    let logits = &out.articulation.motion_logits;
    let [p, _] = logits.dims();
    let mut v: Vec<f32> = logits.clone().into_data().iter::<f32>().collect();
    v.swap(2 * part, 2 * part + 1);
    let mut swapped = out.clone();
    swapped.articulation.motion_logits =
        Tensor::from_data(TensorData::new(v, [p, 2]), &logits.device());
    swapped
}

/// One fit of `out` with the motion types `kinds` on the capture: the
/// optimisation of [`refine`], then the data term on the fixed rays.
#[allow(clippy::too_many_arguments)]
fn fit(
    decoder: &FieldDecoder,
    out: &ModelOutput,
    kinds: &[Option<JointKind>],
    target: &Target,
    opts: &RefineOptions,
    rng: &mut ChaCha8Rng,
    split: &mut RefineSplit,
    progress: &dyn Fn(usize, usize),
) -> Result<Fit, ReconError> {
    let device = out.planes.device();
    let ad = device.clone().autodiff();
    let (views, states) = (target.views, target.fixed.len());
    let beta_at = |step: usize| {
        let p = step as f64 / opts.steps.saturating_sub(1).max(1) as f64;
        opts.beta_start * (opts.beta_end / opts.beta_start).powf(p.min(1.0))
    };
    let a = &out.articulation;
    let mut planes = PlaneParams { planes: param(&out.planes, &ad) };
    let mut pose = PoseParams {
        center: param(&a.center, &ad),
        size: param(&a.size, &ad),
        axis: param(&a.axis, &ad),
        pivot: param(&a.pivot, &ad),
    };
    let mut values = ValueParams { dynamics: param(&a.dynamics, &ad) };
    let fit_frame = opts.frame_lr > 0.0;
    let zero = || Param::from_tensor(Tensor::<1>::zeros([1], &ad).require_grad());
    let mut frame = FrameParams { yaw: zero(), log_scale: zero() };
    let tune_decoder = opts.decoder_lr.is_some_and(|lr| lr > 0.0);
    // `train()`: loaded weights are in the validation state, whose
    // parameters a fork would leave without gradients
    let mut dec = if tune_decoder {
        decoder.clone().train().fork(&ad)
    } else {
        decoder.clone().fork(&ad).no_grad()
    };
    let adam = || AdamConfig::new().with_beta_2(0.99).init();
    let (mut planes_opt, mut pose_opt, mut values_opt, mut dec_opt) =
        (adam(), adam(), adam(), adam());
    let mut frame_opt = adam();
    let center0 = to_device(a.center.clone(), &ad);
    let size0 = to_device(a.size.clone(), &ad);
    let n_fg = (opts.foreground.clamp(0.0, 1.0) * opts.rays as f64).round() as usize;
    let mut losses = Vec::with_capacity(opts.steps);
    for step in 0..opts.steps {
        let clock = Instant::now();
        let mut picks = vec![vec![]; states];
        for i in 0..opts.rays {
            let v = rng.random_range(0..views.len());
            let foreground = &target.foreground[v];
            let pixel = if i < n_fg && !foreground.is_empty() {
                foreground[rng.random_range(0..foreground.len())]
            } else {
                rng.random_range(0..views[v].view.mask.len())
            };
            picks[views[v].state].push((v, pixel));
        }
        let options = RenderOptions {
            sampling: art_render::Sampling::Stratified { seed: rng.random() },
            beta: beta_at(step),
            ..target.eval_options.clone()
        };
        let zero = || Tensor::<1>::zeros([1], &ad);
        let (mut rgb_loss, mut mask_loss) = (zero(), zero());
        for (t, picks) in picks.iter().enumerate() {
            if picks.is_empty() {
                continue;
            }
            let parts = parts_at(
                planes.planes.val(),
                pose.center.val(),
                pose.size.val(),
                pose.axis.val(),
                pose.pivot.val(),
                values.dynamics.val(),
                kinds,
                t,
            );
            let mut rays = rays_of(views, picks, &ad);
            if fit_frame {
                rays = rays_in_corrected(rays, frame.yaw.val(), frame.log_scale.val());
            }
            let r = render(&dec, &parts, &rays, &options)?;
            let (rgb, mask) = targets(views, picks, &ad);
            let share = picks.len() as f64 / opts.rays as f64;
            rgb_loss = rgb_loss + (r.composite.rgb - rgb).square().mean().reshape([1]) * share;
            mask_loss =
                mask_loss + (r.composite.opacity - mask).square().mean().reshape([1]) * share;
        }
        let eikonal = eikonal_loss(
            &dec,
            planes.planes.val(),
            pose.center.val(),
            pose.size.val(),
            EIKONAL_POINTS,
            EIKONAL_STEP,
            rng,
        );
        let boxes = (pose.center.val() - center0.clone()).square().mean().reshape([1])
            + (pose.size.val() - size0.clone()).square().mean().reshape([1]);
        let total = rgb_loss.clone()
            + mask_loss.clone() * opts.mask_weight
            + eikonal.clone() * opts.eikonal_weight
            + boxes.clone() * opts.box_weight;
        let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>() as f64;
        let loss = scalar(&total);
        if !loss.is_finite() {
            return Err(ReconError::Input(format!("refine: the loss is {loss} at step {step}")));
        }
        losses.push(RefineStep {
            step,
            loss,
            rgb: scalar(&rgb_loss),
            mask: scalar(&mask_loss),
            eikonal: scalar(&eikonal),
            boxes: scalar(&boxes),
        });
        split.forward += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let mut grads = total.backward();
        let planes_grads = GradientsParams::from_module(&mut grads, &planes);
        let pose_grads = GradientsParams::from_module(&mut grads, &pose);
        let values_grads = GradientsParams::from_module(&mut grads, &values);
        let decoder_grads = tune_decoder.then(|| GradientsParams::from_module(&mut grads, &dec));
        let frame_grads = fit_frame.then(|| GradientsParams::from_module(&mut grads, &frame));
        split.backward += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let f = lr_factor(step, opts.steps);
        if let Some(g) = decoder_grads {
            dec = dec_opt.step(f * opts.decoder_lr.unwrap_or(0.0), dec, g);
        }
        planes = planes_opt.step(f * opts.planes_lr, planes, planes_grads);
        if opts.articulation_lr > 0.0 {
            pose = pose_opt.step(f * opts.articulation_lr, pose, pose_grads);
        }
        if opts.values_lr > 0.0 {
            values = values_opt.step(f * opts.values_lr, values, values_grads);
        }
        if let Some(g) = frame_grads {
            frame = frame_opt.step(f * opts.frame_lr, frame, g);
        }
        // the optimiser's work may be queued: wait for it, for a true split
        ad.sync().map_err(|e| ReconError::Input(format!("device sync: {e:?}")))?;
        split.optimizer += clock.elapsed().as_secs_f64();
        progress(step + 1, opts.steps);
    }

    let mut refined = out.clone();
    refined.planes = to_device(planes.planes.val(), &device);
    let r = &mut refined.articulation;
    r.center = to_device(pose.center.val(), &device);
    r.size = to_device(pose.size.val(), &device).clamp_min(MIN_SIZE);
    r.axis = to_device(pose.axis.val(), &device);
    r.pivot = to_device(pose.pivot.val(), &device);
    r.dynamics = to_device(values.dynamics.val(), &device).clamp(-1.0, 1.0);
    let tuned = tune_decoder.then(|| dec.valid());
    let eval_decoder = tuned.as_ref().unwrap_or(decoder);
    let frame = fit_frame.then(|| FrameCorrection {
        yaw: frame.yaw.val().into_scalar::<f32>() as f64,
        scale: (frame.log_scale.val().into_scalar::<f32>() as f64).exp(),
    });
    let clock = Instant::now();
    let (rgb, mask) = measure(
        eval_decoder,
        &refined,
        kinds,
        frame.as_ref(),
        views,
        &target.fixed,
        &target.eval_options,
        &device,
    )?;
    split.measure += clock.elapsed().as_secs_f64();
    Ok(Fit { out: refined, tuned, frame, rgb, mask, losses })
}

#[cfg(test)]
mod tests;
