//! The learning-rate schedule of everything that optimises the network or
//! its outputs: training, the head refit and `art reconstruct --refine`
//! (linear warm-up, then a cosine decay to a floor).

/// How a cosine decay is written. Both go from `peak` to `peak · floor`;
/// as floating-point expressions they differ in the last bit of about a
/// third of the values, and each keeps the values that its runs were made
/// (and their tests pinned) with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CosineForm {
    /// `min + (peak − min) · ½(1 + cos πp)` with `min = peak · floor`
    /// (training, `art_train::TrainConfig::lr_at`).
    Interpolate,
    /// `peak · (floor + (1 − floor) · ½(1 + cos πp))` (the refit and
    /// `art reconstruct --refine`).
    Scale,
}

/// A learning-rate schedule: linear warm-up over the first `warmup` steps
/// (step `s` < `warmup` gets `peak · (s + 1)/warmup`), then a cosine decay
/// over the remaining `steps − warmup` steps from `peak` to `peak · floor`,
/// which it stays at past `steps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmupCosine {
    pub peak: f64,
    /// The share of `peak` the cosine ends at.
    pub floor: f64,
    pub warmup: usize,
    pub steps: usize,
    pub form: CosineForm,
}

impl WarmupCosine {
    /// The learning rate at `step` (0-based).
    pub fn at(&self, step: usize) -> f64 {
        if step < self.warmup {
            return self.peak * (step + 1) as f64 / self.warmup as f64;
        }
        let span = (self.steps.saturating_sub(self.warmup)).max(1) as f64;
        let p = ((step - self.warmup) as f64 / span).min(1.0);
        let cos = (std::f64::consts::PI * p).cos();
        // The operations in the order each form has always had (see
        // `CosineForm`): regrouping them changes last bits.
        match self.form {
            CosineForm::Interpolate => {
                let min = self.peak * self.floor;
                min + (self.peak - min) * 0.5 * (1.0 + cos)
            }
            CosineForm::Scale => self.peak * (self.floor + (1.0 - self.floor) * 0.5 * (1.0 + cos)),
        }
    }
}
