//! The training objectives of paper Sec. 3.4: rendering losses on per-part
//! renderings (MSE on RGB and mask, LPIPS on RGB crops) and direct
//! supervision of the articulation (cross-entropy on the motion type, MSE on
//! box, axis, pivot and dynamics), plus a binary cross-entropy on the
//! existence logit (beyond the paper, for `--parts auto`).

use crate::data::Targets;
use art_model::ModelOutput;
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
    /// Axis MSE (0.5).
    pub axis: f64,
    /// Pivot MSE (1.0), revolute parts only — a prismatic pivot carries no
    /// meaning beyond "the box centre", which the box loss already teaches.
    pub pivot: f64,
    /// Dynamics MSE on the normalised S (1.0).
    pub dynamics: f64,
    /// Existence BCE (0.1).
    pub existence: f64,
}

impl LossWeights {
    /// Sets one weight by name (`rgb`, `mask`, `lpips`, `motion`, `bbox`,
    /// `axis`, `pivot`, `dynamics`, `existence`).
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
            "axis" => &mut self.axis,
            "pivot" => &mut self.pivot,
            "dynamics" => &mut self.dynamics,
            "existence" => &mut self.existence,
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
            axis: 0.5,
            pivot: 1.0,
            dynamics: 1.0,
            existence: 0.1,
        }
    }
}

/// The articulation losses, each a scalar tensor (zero where not defined).
#[derive(Debug, Clone)]
pub struct ArticulationLosses {
    pub motion: Tensor<1>,
    pub bbox: Tensor<1>,
    pub axis: Tensor<1>,
    pub pivot: Tensor<1>,
    pub dynamics: Tensor<1>,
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

/// Articulation losses of `out` (P parts) against `targets`. The box loss
/// covers every part (the only articulation loss in pre-training); the
/// others only parts with a joint. `articulated = false` (pre-training)
/// keeps only the box loss.
pub fn articulation_losses(
    out: &ModelOutput,
    targets: &Targets,
    articulated: bool,
    device: &Device,
) -> ArticulationLosses {
    let p = targets.center.len();
    let all = vec![true; p];
    let bbox = masked_mse(out.center.clone(), rows(&targets.center, device), &all, device)
        + masked_mse(out.size.clone(), rows(&targets.size, device), &all, device);
    let zero = || Tensor::<1>::zeros([1], device);
    if !articulated {
        return ArticulationLosses {
            motion: zero(),
            bbox,
            axis: zero(),
            pivot: zero(),
            dynamics: zero(),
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
    ArticulationLosses { motion, bbox, axis, pivot, dynamics }
}

/// Existence BCE: the first `parts` slots exist, the rest do not. Slot 0
/// (the base) always exists and is left out.
pub fn existence_loss(logits: Tensor<1>, parts: usize, device: &Device) -> Tensor<1> {
    let n = logits.dims()[0];
    if n <= 1 {
        return Tensor::<1>::zeros([1], device);
    }
    let target: Vec<f32> = (1..n).map(|k| if k < parts { 1.0 } else { 0.0 }).collect();
    let y = Tensor::<1>::from_data(TensorData::new(target, [n - 1]), device);
    let z = logits.narrow(0, 1, n - 1);
    // −[y log σ(z) + (1 − y) log σ(−z)]
    let l = -(y.clone() * log_sigmoid(z.clone()) + (y.neg() + 1.0) * log_sigmoid(z.neg()));
    l.mean().reshape([1])
}
