//! The training objectives of paper Sec. 3.4: rendering losses on per-part
//! renderings (MSE on RGB and mask, LPIPS on RGB crops) and direct
//! supervision of the articulation (cross-entropy on the motion type, MSE on
//! box, axis, pivot and dynamics), plus a binary cross-entropy on the
//! existence logit (beyond the paper, for `--parts auto`).

use crate::data::Targets;
use art_model::Articulation;
use burn::tensor::activation::{log_sigmoid, log_softmax};
use burn::tensor::{Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Loss weights; defaults documented per field. The paper gives none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    /// Per-part RGB MSE (1.0).
    pub rgb: f64,
    /// Per-part mask (opacity) MSE (1.0).
    pub mask: f64,
    /// Per-part LPIPS on RGB crops (0.2): one square crop per object and
    /// step, around the object, rendered for every part (see
    /// `TrainConfig::lpips_crop`).
    pub lpips: f64,
    /// Motion-type cross-entropy (0.1).
    pub motion: f64,
    /// Box centre + size MSE (1.0).
    pub bbox: f64,
    /// Box `1 − gIoU` at rest (0: off, the paper's objective; see
    /// [`giou_loss`]).
    #[serde(default)]
    pub giou: f64,
    /// Axis MSE (0.5).
    pub axis: f64,
    /// Pivot MSE (1.0), revolute parts only — a prismatic pivot carries no
    /// meaning beyond "the box centre", which the box loss already teaches.
    pub pivot: f64,
    /// Dynamics MSE on the normalised S (1.0).
    pub dynamics: f64,
    /// Existence BCE (0.1).
    pub existence: f64,
    /// Upper-limit MSE on the normalised limit (1.0), movable parts, where
    /// the model has the limit output (beyond the paper).
    #[serde(default = "one")]
    pub limit: f64,
    /// Eikonal term `(‖∇s‖ − 1)²` at random points of every part's box
    /// (0.1; beyond the paper, after IDR/NeuS; see [`eikonal_loss`]); 0
    /// (off) in configurations written before it existed.
    #[serde(default)]
    pub eikonal: f64,
    /// Per-part depth term on the rays of views with a depth map (0.3;
    /// beyond the paper, docs/experiments.md; see `step::depth_loss`); 0
    /// (off) in configurations written before it existed.
    #[serde(default)]
    pub depth: f64,
    /// Free-space term on the samples in front of each part's known surface
    /// (0: off; beyond the paper, docs/experiments.md, "Free space"; see
    /// `step::free_space_loss`).
    #[serde(default)]
    pub free_space: f64,
}

fn one() -> f64 {
    1.0
}

impl LossWeights {
    /// Sets one weight by name (`rgb`, `mask`, `lpips`, `motion`, `bbox`, `giou`,
    /// `axis`, `pivot`, `dynamics`, `existence`, `limit`, `eikonal`, `depth`,
    /// `free_space`).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        if !value.is_finite() || value < 0.0 {
            return Err(format!("loss weight `{name}`: {value} is not a finite value ≥ 0"));
        }
        let slot = match name {
            "rgb" => &mut self.rgb,
            "mask" => &mut self.mask,
            "lpips" => &mut self.lpips,
            "motion" => &mut self.motion,
            "bbox" => &mut self.bbox,
            "giou" => &mut self.giou,
            "axis" => &mut self.axis,
            "pivot" => &mut self.pivot,
            "dynamics" => &mut self.dynamics,
            "existence" => &mut self.existence,
            "limit" => &mut self.limit,
            "eikonal" => &mut self.eikonal,
            "depth" => &mut self.depth,
            "free_space" => &mut self.free_space,
            other => return Err(format!("unknown loss weight `{other}`")),
        };
        *slot = value;
        Ok(())
    }
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            rgb: 1.0,
            mask: 1.0,
            lpips: 0.2,
            motion: 0.1,
            bbox: 1.0,
            giou: 0.0,
            axis: 0.5,
            pivot: 1.0,
            dynamics: 1.0,
            existence: 0.1,
            limit: 1.0,
            eikonal: 0.1,
            depth: 0.3,
            free_space: 0.0,
        }
    }
}

/// The articulation losses, each a scalar tensor (zero where not defined).
#[derive(Debug, Clone)]
pub struct ArticulationLosses {
    pub motion: Tensor<1>,
    pub bbox: Tensor<1>,
    /// `1 − gIoU` of the rest boxes ([`giou_loss`]).
    pub giou: Tensor<1>,
    pub axis: Tensor<1>,
    pub pivot: Tensor<1>,
    pub dynamics: Tensor<1>,
    /// Zero where the model has no limit output.
    pub limit: Tensor<1>,
}

impl ArticulationLosses {
    /// `Σ weight · term` over the articulation terms (existence is separate).
    pub fn weighted(&self, w: &LossWeights) -> Tensor<1> {
        self.bbox.clone() * w.bbox
            + self.giou.clone() * w.giou
            + self.motion.clone() * w.motion
            + self.axis.clone() * w.axis
            + self.pivot.clone() * w.pivot
            + self.dynamics.clone() * w.dynamics
            + self.limit.clone() * w.limit
    }
}

fn rows(v: &[[f32; 3]], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> = v.iter().flatten().copied().collect();
    Tensor::<2>::from_data(TensorData::new(flat, [v.len(), 3]), device)
}

fn masked_mse(pred: Tensor<2>, target: Tensor<2>, mask: &[bool], device: &Device) -> Tensor<1> {
    let n = mask.iter().filter(|m| **m).count();
    if n == 0 {
        return Tensor::<1>::zeros([1], device);
    }
    let cols = pred.dims()[1];
    let w: Vec<f32> = mask.iter().map(|&m| if m { 1.0 } else { 0.0 }).collect();
    let w = Tensor::<2>::from_data(TensorData::new(w, [mask.len(), 1]), device);
    ((pred - target).powf_scalar(2.0) * w).sum().reshape([1]) / (n * cols) as f64
}

/// Articulation losses of `out` (P parts, or rows of several objects) against `targets`. The box loss
/// covers every part (the only articulation loss in pre-training); the
/// others only parts with a joint. `articulated = false` (pre-training)
/// keeps only the box loss.
pub fn articulation_losses(
    out: &Articulation,
    targets: &Targets,
    articulated: bool,
    device: &Device,
) -> ArticulationLosses {
    let p = targets.center.len();
    let all = vec![true; p];
    let (target_center, target_size) = (rows(&targets.center, device), rows(&targets.size, device));
    let bbox = masked_mse(out.center.clone(), target_center.clone(), &all, device)
        + masked_mse(out.size.clone(), target_size.clone(), &all, device);
    let giou = giou_loss(out.center.clone(), out.size.clone(), target_center, target_size);
    let zero = || Tensor::<1>::zeros([1], device);
    if !articulated {
        return ArticulationLosses {
            motion: zero(),
            bbox,
            giou,
            axis: zero(),
            pivot: zero(),
            dynamics: zero(),
            limit: zero(),
        };
    }
    let movable: Vec<bool> = targets.motion.iter().map(Option::is_some).collect();
    let revolute: Vec<bool> = targets.motion.iter().map(|m| *m == Some(1)).collect();
    let axis = masked_mse(out.axis.clone(), rows(&targets.axis, device), &movable, device);
    let pivot = masked_mse(out.pivot.clone(), rows(&targets.pivot, device), &revolute, device);
    let t = out.dynamics.dims()[1];
    let dyn_target: Vec<f32> = targets
        .dynamics
        .iter()
        .flat_map(|d| d.iter().copied().chain(std::iter::repeat(0.0)).take(t))
        .collect();
    let dyn_target = Tensor::<2>::from_data(TensorData::new(dyn_target, [p, t]), device);
    let dynamics = masked_mse(out.dynamics.clone(), dyn_target, &movable, device);
    let limit = match &out.limit {
        Some(pred) => {
            let target = Tensor::<2>::from_data(
                TensorData::new(targets.limit.clone(), [targets.limit.len(), 1]),
                device,
            );
            masked_mse(pred.clone(), target, &movable, device)
        }
        None => zero(),
    };
    // Cross-entropy over (prismatic, revolute) for movable parts.
    let idx: Vec<usize> = (0..p).filter(|&k| movable[k]).collect();
    let motion = if idx.is_empty() {
        zero()
    } else {
        let rows_i = Tensor::<1, Int>::from_data(
            TensorData::new(idx.iter().map(|&k| k as i64).collect::<Vec<_>>(), [idx.len()]),
            device,
        );
        let logp = log_softmax(out.motion_logits.clone().select(0, rows_i), 1);
        let cls: Vec<i64> = idx.iter().map(|&k| targets.motion[k].unwrap_or(0) as i64).collect();
        let cls = Tensor::<2, Int>::from_data(TensorData::new(cls, [idx.len(), 1]), device);
        -(logp.gather(1, cls).sum().reshape([1]) / idx.len() as f64)
    };
    ArticulationLosses { motion, bbox, giou, axis, pivot, dynamics, limit }
}

/// The rows of a `[n, 3]` tensor (box centres, say) as triples.
pub fn row_triples(t: Tensor<2>) -> Vec<[f32; 3]> {
    let v: Vec<f32> = t.into_data().iter::<f32>().collect();
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The product of the three columns of `[n, 3]` → `[n, 1]` (written out:
/// its gradient stays finite where a factor is zero).
fn volume(v: Tensor<2>) -> Tensor<2> {
    v.clone().narrow(1, 0, 1) * v.clone().narrow(1, 1, 1) * v.narrow(1, 2, 1)
}

/// Generalised-IoU loss `1 − gIoU` of axis-aligned boxes `(centre, size)`,
/// row against row, averaged: `gIoU = |A∩B|/|A∪B| − (|C| − |A∪B|)/|C|` with
/// `C` the smallest box enclosing both (Rezatofighi et al. 2019; DETR pairs
/// it with an L1 box loss). Beyond the paper, whose box loss is the MSE: the
/// MSE weighs an error the same on a thin door as on a deep cabinet, gIoU in
/// proportion to the box, as the benchmark's gIoU distance does.
pub fn giou_loss(
    center: Tensor<2>,
    size: Tensor<2>,
    target_center: Tensor<2>,
    target_size: Tensor<2>,
) -> Tensor<1> {
    let half = |s: Tensor<2>| s / 2.0;
    let (a_lo, a_hi) = (center.clone() - half(size.clone()), center + half(size.clone()));
    let (b_lo, b_hi) = (
        target_center.clone() - half(target_size.clone()),
        target_center + half(target_size.clone()),
    );
    let overlap =
        (a_hi.clone().min_pair(b_hi.clone()) - a_lo.clone().max_pair(b_lo.clone())).clamp_min(0.0);
    let inter = volume(overlap);
    let union = volume(size) + volume(target_size) - inter.clone();
    let hull = volume(a_hi.max_pair(b_hi) - a_lo.min_pair(b_lo));
    let eps = 1e-9;
    let giou = inter / (union.clone() + eps) - (hull.clone() - union) / (hull + eps);
    (giou.neg() + 1.0).mean().reshape([1])
}

/// Existence BCE: the first `parts` slots exist, the rest do not. Slot 0
/// (the base) always exists and is left out.
pub fn existence_loss(logits: Tensor<1>, parts: usize, device: &Device) -> Tensor<1> {
    let n = logits.dims()[0];
    if n <= 1 {
        return Tensor::<1>::zeros([1], device);
    }
    let target: Vec<f32> = (1..n).map(|k| if k < parts { 1.0 } else { 0.0 }).collect();
    binary_cross_entropy(logits.narrow(0, 1, n - 1), &target, device)
}

/// Mean binary cross-entropy of `logits` against 0/1 `target`s,
/// `−[y log σ(z) + (1 − y) log σ(−z)]`.
pub fn binary_cross_entropy(logits: Tensor<1>, target: &[f32], device: &Device) -> Tensor<1> {
    let y = Tensor::<1>::from_data(TensorData::new(target.to_vec(), [target.len()]), device);
    let z = logits;
    let l = -(y.clone() * log_sigmoid(z.clone()) + (y.neg() + 1.0) * log_sigmoid(z.neg()));
    l.mean().reshape([1])
}

pub use art_render::field::eikonal_loss;

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[[f32; 3]]) -> Tensor<2> {
        rows(v, &Device::flex())
    }

    fn giou(a: ([f32; 3], [f32; 3]), b: ([f32; 3], [f32; 3])) -> f32 {
        giou_loss(t(&[a.0]), t(&[a.1]), t(&[b.0]), t(&[b.1])).into_scalar::<f32>()
    }

    #[test]
    fn giou_loss_of_analytic_cases() {
        let unit = [1.0, 1.0, 1.0];
        // Identical boxes: gIoU 1.
        assert!(giou(([0.0; 3], unit), ([0.0; 3], unit)).abs() < 1e-6);
        // Unit cubes half overlapping along x: IoU 0.5/1.5, hull = union.
        let l = giou(([0.0; 3], unit), ([0.5, 0.0, 0.0], unit));
        assert!((l - 2.0 / 3.0).abs() < 1e-6, "{l}");
        // Disjoint: IoU 0, hull 3 × 1 × 1 around a union of 2 → gIoU −1/3.
        let l = giou(([0.0; 3], unit), ([2.0, 0.0, 0.0], unit));
        assert!((l - 4.0 / 3.0).abs() < 1e-6, "{l}");
        // A box inside another: IoU = volume ratio, hull = the larger.
        let l = giou(([0.0; 3], unit), ([0.0; 3], [0.5, 1.0, 1.0]));
        assert!((l - 0.5).abs() < 1e-6, "{l}");
    }

    #[test]
    fn giou_loss_gradient_matches_finite_differences() {
        let device = Device::flex().autodiff();
        let (c, s) = ([0.1f32, -0.2, 0.05], [0.8f32, 0.5, 1.2]);
        // No face of one box level with the other's: gIoU has kinks there.
        let (tc, ts) = ([0.3f32, 0.0, -0.12], [1.0f32, 0.7, 0.9]);
        let center = rows(&[c], &device).require_grad();
        let loss = giou_loss(
            center.clone(),
            rows(&[s], &device),
            rows(&[tc], &device),
            rows(&[ts], &device),
        );
        let grads = loss.backward();
        let g: Vec<f32> = center.grad(&grads).expect("grad").into_data().iter::<f32>().collect();
        let h = 1e-3f32;
        for k in 0..3 {
            let (mut plus, mut minus) = (c, c);
            plus[k] += h;
            minus[k] -= h;
            let f = |cc: [f32; 3]| giou((cc, s), (tc, ts));
            let fd = (f(plus) - f(minus)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 2e-3,
                "d/dc{k}: autodiff {} vs finite differences {fd}",
                g[k]
            );
        }
    }

    /// With the field MLPs at zero the SDF is the prior `‖x − c‖ − 0.1r`,
    /// a true distance, and the eikonal term vanishes; a random field is
    /// not one, is penalised, and the term's gradient reaches its planes.
    #[test]
    fn eikonal_term_vanishes_for_a_distance_only() {
        use burn::nn::{Initializer, LinearConfig};
        use burn::tensor::Distribution;
        use rand::SeedableRng;
        let dev = burn::tensor::Device::flex().autodiff();
        dev.seed(2);
        let cfg = art_render::FieldConfig { plane_channels: 4, hidden: 8, ..Default::default() };
        let zero = |i: usize, o: usize| {
            LinearConfig::new(i, o).with_initializer(Initializer::Zeros).init(&dev)
        };
        let (f, h) = (cfg.feature_width(), cfg.hidden);
        let prior_only = art_render::FieldDecoder {
            sdf_hidden: zero(f, h),
            sdf_out: zero(h, 1),
            rgb_hidden: zero(f, h),
            rgb_out: zero(h, 3),
            config: cfg.clone(),
        };
        let center = Tensor::<2>::from_floats([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]], &dev);
        let size = Tensor::<2>::from_floats([[0.8, 0.6, 0.4], [0.3, 0.5, 0.2]], &dev);
        let planes = Tensor::<5>::random([2, 6, 4, 4, 4], Distribution::Normal(0.0, 1.0), &dev)
            .require_grad();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut loss = |d: &art_render::FieldDecoder| {
            eikonal_loss(d, planes.clone(), center.clone(), size.clone(), 200, 1e-3, &mut rng)
        };
        let l = loss(&prior_only).into_scalar::<f32>();
        assert!(l < 1e-3, "eikonal loss of the prior sphere: {l}");
        let random = loss(&cfg.init(&dev));
        let grads = random.clone().backward();
        let l = random.into_scalar::<f32>();
        assert!(l > 1e-2, "a random field passes as a distance: {l}");
        let g = planes.grad(&grads).expect("plane gradient").abs().sum().into_scalar::<f32>();
        assert!(g > 0.0, "no gradient reaches the planes");
    }
}
