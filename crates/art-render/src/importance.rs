//! Where along each ray–box segment the samples go: the uniform strata of
//! the supplementary ("sample 3D points along the valid ray segment"), and
//! beyond the paper a second, importance-sampled set placed where a first,
//! gradient-free pass found the surface (NeRF's hierarchical sampling, as
//! NeuS and VolSDF do for SDFs).
//!
//! Why: the density is VolSDF's Laplace CDF, whose transition is a few `β`
//! wide, and training anneals `β` to 0.005 object units, while 32 uniform
//! samples in a part's box are 0.02–0.06 apart. A surface then falls between
//! samples: only the first sample inside it is seen, its opacity flips
//! between 0 and 1 as the strata jitter (the speckle of the renders), and the
//! SDF gets gradient only where a sample happens to land near its zero
//! level. Importance samples resolve the transition at any `β`.
//!
//! Positions are fractions `u ∈ [0, 1]` of each pair's segment
//! `[t_near, t_far]`, each with the width of the interval it stands for
//! (the intervals tile `[0, 1]`); they are computed on the host and are
//! constants of the backward, while `t = t_near + u·(t_far − t_near)` and
//! `δ = width·(t_far − t_near)` stay differentiable in the box and the
//! articulation, as the uniform strata always were.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Where in its stratum each sample sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Stratum midpoints: deterministic (evaluation, tests).
    Midpoint,
    /// Uniform jitter inside each stratum from a ChaCha8 stream seeded with
    /// `seed` (training: a new seed per step).
    Stratified { seed: u64 },
}

/// Sample positions on `pairs` ray–box segments, `count` per segment,
/// sorted along each: `u` and `width` are `[pairs · count]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentPositions {
    pub pairs: usize,
    pub count: usize,
    pub u: Vec<f32>,
    pub width: Vec<f32>,
}

/// The uniform strata: `count` strata of width `1/count` per segment, each
/// sample at its stratum's midpoint or jittered inside it (a ChaCha8 stream
/// seeded with the sampling's seed, drawn pair by pair).
pub fn uniform_positions(pairs: usize, count: usize, sampling: Sampling) -> SegmentPositions {
    let w = 1.0 / count as f32;
    let mut rng = match sampling {
        Sampling::Midpoint => None,
        Sampling::Stratified { seed } => Some(ChaCha8Rng::seed_from_u64(seed)),
    };
    let mut u = Vec::with_capacity(pairs * count);
    for _ in 0..pairs {
        for k in 0..count {
            let jitter = rng.as_mut().map_or(0.5, |r| r.random::<f32>());
            u.push((k as f32 + jitter) * w);
        }
    }
    SegmentPositions { pairs, count, u, width: vec![w; pairs * count] }
}

/// Share of the importance samples drawn uniformly whatever the weights,
/// so that a segment whose first pass saw nothing (a surface still to
/// grow, a part the coarse pass missed) is still sampled.
pub const UNIFORM_SHARE: f32 = 0.1;

/// Volume-rendering weights `wᵢ = Tᵢ(1 − e^{−τᵢ})` of each segment's
/// samples from their optical depths `τ = σδ` `[pairs · count]`.
pub fn weights_from_tau(tau: &[f32], count: usize) -> Vec<f32> {
    let mut w = Vec::with_capacity(tau.len());
    for seg in tau.chunks(count) {
        let mut acc = 0.0f32;
        for &t in seg {
            let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
            w.push((-acc).exp() * (1.0 - (-t).exp()));
            acc += t;
        }
    }
    w
}

/// NeRF's hierarchical sampling on each segment: the coarse strata's
/// weights (`coarse` positions, `weights` from [`weights_from_tau`]) are
/// widened to their neighbours (`max(wᵢ₋₁, wᵢ, wᵢ₊₁)`, because a surface
/// seen by the first sample inside it lies in that sample's stratum or the
/// one before), mixed with [`UNIFORM_SHARE`] of a uniform density, and
/// `extra` positions are drawn from the piecewise-constant density by
/// inverse transform (stratified in the CDF, midpoints or seeded jitter).
/// The result holds the coarse and the new positions, sorted, each standing
/// for the interval between the midpoints to its neighbours.
pub fn importance_positions(
    coarse: &SegmentPositions,
    weights: &[f32],
    extra: usize,
    sampling: Sampling,
) -> SegmentPositions {
    let (pairs, s) = (coarse.pairs, coarse.count);
    assert_eq!(weights.len(), pairs * s, "one weight per coarse sample");
    let count = s + extra;
    let mut rng = match sampling {
        Sampling::Midpoint => None,
        Sampling::Stratified { seed } => Some(ChaCha8Rng::seed_from_u64(seed ^ 0x1A2B_3C4D)),
    };
    let mut out =
        SegmentPositions { pairs, count, u: Vec::with_capacity(pairs * count), width: vec![] };
    out.width.reserve(pairs * count);
    let mut pdf = vec![0.0f32; s];
    let mut cdf = vec![0.0f32; s + 1];
    let mut merged = Vec::with_capacity(count);
    for p in 0..pairs {
        let w = &weights[p * s..(p + 1) * s];
        for k in 0..s {
            let lo = if k > 0 { w[k - 1] } else { 0.0 };
            let hi = if k + 1 < s { w[k + 1] } else { 0.0 };
            pdf[k] = lo.max(w[k]).max(hi).max(0.0);
        }
        let total: f32 = pdf.iter().sum();
        let share = if total > 1e-8 { 1.0 - UNIFORM_SHARE } else { 0.0 };
        for k in 0..s {
            let wk = if total > 1e-8 { pdf[k] / total } else { 0.0 };
            cdf[k + 1] = cdf[k] + share * wk + (1.0 - share) / s as f32;
        }
        merged.clear();
        merged.extend_from_slice(&coarse.u[p * s..(p + 1) * s]);
        let mut bin = 0usize;
        for j in 0..extra {
            let jitter = rng.as_mut().map_or(0.5, |r| r.random::<f32>());
            let c = ((j as f32 + jitter) / extra as f32) * cdf[s];
            while bin + 1 < s && cdf[bin + 1] < c {
                bin += 1;
            }
            let span = (cdf[bin + 1] - cdf[bin]).max(1e-12);
            let f = ((c - cdf[bin]) / span).clamp(0.0, 1.0);
            merged.push((bin as f32 + f) / s as f32);
        }
        merged.sort_by(f32::total_cmp);
        for i in 0..count {
            let lo = if i == 0 { 0.0 } else { 0.5 * (merged[i - 1] + merged[i]) };
            let hi = if i + 1 == count { 1.0 } else { 0.5 * (merged[i] + merged[i + 1]) };
            out.u.push(merged[i]);
            out.width.push((hi - lo).max(0.0));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_positions_are_the_strata() {
        let m = uniform_positions(2, 4, Sampling::Midpoint);
        assert_eq!(m.u, [0.125, 0.375, 0.625, 0.875, 0.125, 0.375, 0.625, 0.875]);
        assert!(m.width.iter().all(|&w| w == 0.25));
        let j = uniform_positions(3, 5, Sampling::Stratified { seed: 9 });
        for (i, &u) in j.u.iter().enumerate() {
            let k = (i % 5) as f32;
            assert!(u >= k / 5.0 && u < (k + 1.0) / 5.0, "{i}: {u}");
        }
        assert_eq!(j, uniform_positions(3, 5, Sampling::Stratified { seed: 9 }));
    }

    #[test]
    fn weights_are_transmittance_times_alpha() {
        let w = weights_from_tau(&[0.0, 1.0, 2.0, 0.5], 4);
        let e = |x: f32| (-x).exp();
        let expect = [0.0, 1.0 - e(1.0), e(1.0) * (1.0 - e(2.0)), e(3.0) * (1.0 - e(0.5))];
        for (a, b) in w.iter().zip(expect) {
            assert!((a - b).abs() < 1e-6, "{w:?}");
        }
    }

    /// A surface in stratum 5 of 8: nearly all new samples land in strata
    /// 4–6 (the weight widened to its neighbours), the positions are sorted,
    /// the intervals tile [0, 1], and a segment with no weight gets uniform
    /// samples.
    #[test]
    fn importance_samples_concentrate_where_the_weight_is() {
        let coarse = uniform_positions(2, 8, Sampling::Midpoint);
        let mut weights = vec![0.0f32; 16];
        weights[5] = 1.0;
        let fine = importance_positions(&coarse, &weights, 40, Sampling::Midpoint);
        assert_eq!((fine.pairs, fine.count), (2, 48));
        for seg in 0..2 {
            let u = &fine.u[seg * 48..(seg + 1) * 48];
            let w = &fine.width[seg * 48..(seg + 1) * 48];
            assert!(u.windows(2).all(|p| p[0] <= p[1]), "sorted");
            let total: f32 = w.iter().sum();
            assert!((total - 1.0).abs() < 1e-5, "intervals tile the segment: {total}");
            let near = u.iter().filter(|&&x| (4.0 / 8.0..7.0 / 8.0).contains(&x)).count();
            if seg == 0 {
                // 8 coarse of which 3 in the window, + 90 % of 40 new ones
                assert!(near >= 3 + 36, "{near} samples near the surface");
            } else {
                // 3 coarse + 3/8 of 40 uniform ones
                assert_eq!(near, 3 + 15, "uniform");
            }
        }
        let again = importance_positions(&coarse, &weights, 40, Sampling::Stratified { seed: 1 });
        assert_eq!(
            again,
            importance_positions(&coarse, &weights, 40, Sampling::Stratified { seed: 1 })
        );
    }
}
