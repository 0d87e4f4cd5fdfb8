//! Part metrics, SINGAPO's protocol (FORMATS.md, "Part metrics"): parts are
//! matched by the Hungarian algorithm on rest-state box-centre distance,
//! unmatched parts of the larger side are paired with their nearest part of
//! the other side, and each score is averaged over prediction→truth and
//! truth→prediction. For a pair, both boxes are posed at evenly spaced points
//! of their own joint range; the generalised IoU uses a Monte-Carlo
//! intersection and the box enclosing both boxes at rest.

use crate::hungarian::hungarian;
use art_core::nalgebra::Point3;
use art_core::{Aabb, ArticulatedObject, Isometry, Part, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// A rest-state box moved rigidly: the oriented box `pose(rest)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosedBox {
    /// The axis-aligned box in the part's rest frame.
    pub rest: Aabb,
    /// `world_from_rest` of the part at the pose.
    pub pose: Isometry,
}

impl PosedBox {
    pub fn volume(&self) -> f64 {
        self.rest.volume()
    }

    /// The posed box centre.
    pub fn center(&self) -> Vec3 {
        (self.pose * Point3::from(self.rest.center)).coords
    }
}

/// `n` points uniform in the unit cube `[-½, ½]³`, deterministic in `seed`:
/// the Monte-Carlo samples of [`mc_intersection_volume`], scaled into each box.
pub fn unit_cube_samples(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            )
        })
        .collect()
}

/// The share of `a`'s samples (the unit samples scaled into `a`'s rest box,
/// posed with `a`) that lie in `b`: each is moved into `b`'s rest frame and
/// tested against `b`'s rest box.
fn share_inside(a: &PosedBox, b: &PosedBox, unit: &[Vec3]) -> f64 {
    if unit.is_empty() {
        return 0.0;
    }
    let b_from_a = b.pose.inverse() * a.pose;
    let inside = unit
        .iter()
        .filter(|u| {
            let p = a.rest.center + a.rest.size.component_mul(u);
            b.rest.contains(&(b_from_a * Point3::from(p)).coords)
        })
        .count();
    inside as f64 / unit.len() as f64
}

/// Monte-Carlo intersection volume of two posed boxes (FORMATS.md, after
/// SINGAPO): `N` uniform points in each box moved into the other box's rest
/// frame, `vol(A∩B) = (vol(A)·n_AB + vol(B)·n_BA) / 2` with `n_AB` the share
/// of `A`'s points inside `B`. `unit` are the points in `[-½, ½]³`
/// ([`unit_cube_samples`]).
pub fn mc_intersection_volume(a: &PosedBox, b: &PosedBox, unit: &[Vec3]) -> f64 {
    0.5 * (a.volume() * share_inside(a, b, unit) + b.volume() * share_inside(b, a, unit))
}

/// When `b`'s rest frame sees `a` as an axis-aligned box (the relative
/// rotation is a signed permutation: at rest, under prismatic motion, both
/// turned alike, quarter turns), that box; else `None`.
fn axis_aligned_in(a: &PosedBox, b: &PosedBox) -> Option<Aabb> {
    let b_from_a = b.pose.inverse() * a.pose;
    let r = b_from_a.rotation.to_rotation_matrix();
    let m = r.matrix();
    const TOL: f64 = 1e-9;
    let mut abs = m.abs();
    for i in 0..3 {
        let mut ones = 0;
        for j in 0..3 {
            let v = abs[(i, j)];
            if (v - 1.0).abs() < TOL {
                abs[(i, j)] = 1.0;
                ones += 1;
            } else if v < TOL {
                abs[(i, j)] = 0.0;
            } else {
                return None;
            }
        }
        if ones != 1 {
            return None;
        }
    }
    let center = (b_from_a * Point3::from(a.rest.center)).coords;
    Some(Aabb { center, size: abs * a.rest.size })
}

/// Intersection volume of two posed boxes: exact where one is axis-aligned
/// in the other's rest frame (in particular at rest, which FORMATS.md asks to
/// be exact, and for prismatic motion), else [`mc_intersection_volume`]
/// (which estimates the same quantity).
pub fn intersection_volume(a: &PosedBox, b: &PosedBox, unit: &[Vec3]) -> f64 {
    match axis_aligned_in(a, b) {
        Some(a_in_b) => a_in_b.intersection_volume(&b.rest),
        None => mc_intersection_volume(a, b, unit),
    }
}

/// Generalised IoU of two posed boxes, SINGAPO's variant (FORMATS.md):
/// `gIoU = IoU − (vol(C) − vol(A∪B)) / vol(C)` with `vol(A∪B) = vol(A) +
/// vol(B) − vol(A∩B)` ([`intersection_volume`]) and `C = enclosing_at_rest`,
/// the axis-aligned box enclosing both boxes **at rest** — so identical parts
/// score 1 in every pose.
pub fn giou(a: &PosedBox, b: &PosedBox, enclosing_at_rest: &Aabb, unit: &[Vec3]) -> f64 {
    let inter = intersection_volume(a, b, unit).clamp(0.0, a.volume().min(b.volume()));
    let union = a.volume() + b.volume() - inter;
    let c = enclosing_at_rest.volume();
    let iou = if union > 0.0 { inter / union } else { 0.0 };
    if c > 0.0 {
        iou - (c - union) / c
    } else {
        iou
    }
}

/// The motion values a part is posed at for the part metrics: `count` evenly
/// spaced points of its joint range `[lower, upper]` (its limits), both ends
/// included; the base (and any static part) stays at 0.
pub fn pose_values(part: &Part, count: usize) -> Vec<f64> {
    match &part.joint {
        None => vec![0.0; count],
        Some(j) => {
            let [lo, hi] = j.limits;
            (0..count)
                .map(
                    |k| {
                        if count <= 1 {
                            lo
                        } else {
                            lo + (hi - lo) * k as f64 / (count - 1) as f64
                        }
                    },
                )
                .collect()
        }
    }
}

/// A part's box posed at each of [`pose_values`].
pub fn posed_boxes(part: &Part, count: usize) -> Vec<PosedBox> {
    pose_values(part, count)
        .into_iter()
        .map(|v| PosedBox { rest: part.bbox, pose: part.world_from_rest(v) })
        .collect()
}

/// Scores of one pair of parts, each averaged over the poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairScores {
    /// Mean gIoU over the poses ([`giou`]).
    pub giou: f64,
    /// Mean distance of the posed box centres.
    pub centroid_dist: f64,
}

/// [`PairScores`] of two parts: both posed at `poses` evenly spaced points of
/// their own joint ranges (pose `k` of one with pose `k` of the other).
pub fn pair_scores(a: &Part, b: &Part, poses: usize, unit: &[Vec3]) -> PairScores {
    let poses = poses.max(1);
    let c = a.bbox.union(&b.bbox);
    let (pa, pb) = (posed_boxes(a, poses), posed_boxes(b, poses));
    let n = poses as f64;
    let (mut g, mut d) = (0.0, 0.0);
    for (x, y) in pa.iter().zip(&pb) {
        g += giou(x, y, &c, unit);
        d += (x.center() - y.center()).norm();
    }
    PairScores { giou: g / n, centroid_dist: d / n }
}

/// How the parts of a prediction and a truth are paired.
#[derive(Debug, Clone, PartialEq)]
pub struct PartMatching {
    /// The one-to-one Hungarian matches `(pred, gt)` on box-centre distance
    /// (`min(N_pred, N_gt)` of them), sorted by prediction index.
    pub matched: Vec<(usize, usize)>,
    /// For each predicted part, its truth partner: the Hungarian match, or for
    /// parts left unmatched (the prediction has more parts) the truth part
    /// with the nearest box centre.
    pub pred_to_gt: Vec<usize>,
    /// For each true part, its predicted partner, likewise.
    pub gt_to_pred: Vec<usize>,
}

impl PartMatching {
    /// Every pair either direction uses, without repeats.
    pub fn all_pairs(&self) -> Vec<(usize, usize)> {
        let mut v: Vec<(usize, usize)> = self.pred_to_gt.iter().copied().enumerate().collect();
        v.extend(self.gt_to_pred.iter().enumerate().map(|(g, &p)| (p, g)));
        v.sort_unstable();
        v.dedup();
        v
    }

    /// A pair score averaged SINGAPO's way: the mean of `score(pred, gt)`
    /// over the predicted parts with their partners (prediction→truth) and
    /// the mean over the true parts with theirs (truth→prediction), averaged.
    /// `None` when either side has no parts.
    pub fn bidirectional_mean(&self, mut score: impl FnMut(usize, usize) -> f64) -> Option<f64> {
        if self.pred_to_gt.is_empty() || self.gt_to_pred.is_empty() {
            return None;
        }
        let forward = self.pred_to_gt.iter().enumerate().map(|(p, &g)| score(p, g)).sum::<f64>()
            / self.pred_to_gt.len() as f64;
        let backward = self.gt_to_pred.iter().enumerate().map(|(g, &p)| score(p, g)).sum::<f64>()
            / self.gt_to_pred.len() as f64;
        Some(0.5 * (forward + backward))
    }
}

/// Matches parts SINGAPO's way (FORMATS.md): Hungarian on the Euclidean
/// distance between box centres, then each unmatched part of the larger side
/// paired with the nearest part (by box centre) of the other side.
pub fn match_parts(pred_centres: &[Vec3], gt_centres: &[Vec3]) -> PartMatching {
    let cost: Vec<Vec<f64>> =
        pred_centres.iter().map(|p| gt_centres.iter().map(|g| (p - g).norm()).collect()).collect();
    let matched = hungarian(&cost);
    let nearest = |x: &Vec3, others: &[Vec3]| -> usize {
        others
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - x).norm().total_cmp(&(b.1 - x).norm()))
            .map_or(0, |(i, _)| i)
    };
    let mut pred_to_gt: Vec<usize> = pred_centres.iter().map(|p| nearest(p, gt_centres)).collect();
    let mut gt_to_pred: Vec<usize> = gt_centres.iter().map(|g| nearest(g, pred_centres)).collect();
    for &(p, g) in &matched {
        pred_to_gt[p] = g;
        gt_to_pred[g] = p;
    }
    PartMatching { matched, pred_to_gt, gt_to_pred }
}

/// The part metrics of a prediction against a truth.
#[derive(Debug, Clone, PartialEq)]
pub struct PartMetrics {
    /// `1 − mean gIoU`, both directions averaged.
    pub giou_dist: f64,
    /// Mean posed box-centre distance, both directions averaged.
    pub centroid_dist: f64,
    pub matching: PartMatching,
    /// The scores of every pair used, keyed `(pred, gt)`.
    pub pairs: BTreeMap<(usize, usize), PairScores>,
}

/// Part metrics (FORMATS.md, SINGAPO's protocol; the base counts as a part):
/// [`match_parts`] on rest box centres, [`pair_scores`] at `poses` poses with
/// `unit` Monte-Carlo samples per box, averaged both ways
/// ([`PartMatching::bidirectional_mean`]). `None` when either object has no
/// parts.
pub fn part_metrics(
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    poses: usize,
    unit: &[Vec3],
) -> Option<PartMetrics> {
    let centres = |o: &ArticulatedObject| o.parts.iter().map(|p| p.bbox.center).collect::<Vec<_>>();
    let matching = match_parts(&centres(pred), &centres(gt));
    let pairs: BTreeMap<(usize, usize), PairScores> = {
        use rayon::prelude::*;
        matching
            .all_pairs()
            .into_par_iter()
            .map(|(p, g)| ((p, g), pair_scores(&pred.parts[p], &gt.parts[g], poses, unit)))
            .collect()
    };
    let giou = matching.bidirectional_mean(|p, g| pairs[&(p, g)].giou)?;
    let centroid_dist = matching.bidirectional_mean(|p, g| pairs[&(p, g)].centroid_dist)?;
    Some(PartMetrics { giou_dist: 1.0 - giou, centroid_dist, matching, pairs })
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::{Joint, JointKind, UnitVec3};

    fn aabb(c: [f64; 3], s: [f64; 3]) -> Aabb {
        Aabb { center: Vec3::from(c), size: Vec3::from(s) }
    }

    fn at_rest(b: Aabb) -> PosedBox {
        PosedBox { rest: b, pose: Isometry::identity() }
    }

    /// gIoU of two axis-aligned boxes from their min/max corners alone.
    fn analytic_giou(a: &Aabb, b: &Aabb) -> f64 {
        let (alo, ahi, blo, bhi) = (a.min(), a.max(), b.min(), b.max());
        let mut inter = 1.0;
        let mut hull = 1.0;
        for k in 0..3 {
            inter *= (ahi[k].min(bhi[k]) - alo[k].max(blo[k])).max(0.0);
            hull *= ahi[k].max(bhi[k]) - alo[k].min(blo[k]);
        }
        let va = (0..3).map(|k| ahi[k] - alo[k]).product::<f64>();
        let vb = (0..3).map(|k| bhi[k] - blo[k]).product::<f64>();
        let union = va + vb - inter;
        inter / union - (hull - union) / hull
    }

    fn cases() -> Vec<(Aabb, Aabb)> {
        vec![
            (aabb([0.0; 3], [1.0; 3]), aabb([0.5, 0.0, 0.0], [1.0; 3])),
            (aabb([0.0; 3], [1.0, 0.5, 2.0]), aabb([0.2, 0.1, -0.3], [0.4, 1.0, 1.0])),
            (aabb([0.0; 3], [1.0; 3]), aabb([2.0, 0.0, 0.0], [0.5; 3])), // disjoint
            (aabb([0.0; 3], [1.0; 3]), aabb([0.1, 0.0, 0.0], [0.3; 3])), // nested
            (aabb([0.3, -0.2, 0.1], [0.6, 0.8, 0.4]), aabb([0.3, -0.2, 0.1], [0.6, 0.8, 0.4])),
        ]
    }

    #[test]
    fn exact_path_equals_analytic_aabb_giou_at_rest() {
        let unit = unit_cube_samples(10, 1);
        for (a, b) in cases() {
            let c = a.union(&b);
            let g = giou(&at_rest(a), &at_rest(b), &c, &unit);
            assert!((g - analytic_giou(&a, &b)).abs() < 1e-12, "{g} vs {}", analytic_giou(&a, &b));
        }
    }

    #[test]
    fn monte_carlo_intersection_matches_analytic_aabb_values() {
        let unit = unit_cube_samples(10_000, 42);
        for (a, b) in cases() {
            let exact = a.intersection_volume(&b);
            let mc = mc_intersection_volume(&at_rest(a), &at_rest(b), &unit);
            // Each share is a binomial mean over 10,000 points: 4σ bound.
            let sigma = |v: f64, p: f64| v * (p * (1.0 - p) / 1e4).sqrt();
            let (pa, pb) = (exact / a.volume(), exact / b.volume());
            let tol = 4.0 * 0.5 * (sigma(a.volume(), pa) + sigma(b.volume(), pb)) + 1e-12;
            assert!((mc - exact).abs() <= tol, "MC {mc} vs exact {exact} (tol {tol})");
            // And the gIoU through the MC intersection.
            let c = a.union(&b);
            let union = a.volume() + b.volume() - mc;
            let g_mc = mc / union - (c.volume() - union) / c.volume();
            assert!((g_mc - analytic_giou(&a, &b)).abs() < 0.02, "{g_mc}");
        }
    }

    #[test]
    fn monte_carlo_on_quarter_turn_matches_exact_and_45_degrees_matches_prism_area() {
        let unit = unit_cube_samples(10_000, 5);
        // A door (1 × 0.1 × 1) turned a quarter about its hinge at x = 0.5
        // is axis-aligned again: compare MC against the exact (permutation)
        // path and the hand computation.
        let door = aabb([0.0, -0.05, 0.0], [1.0, 0.1, 1.0]);
        let j = Joint {
            kind: JointKind::Revolute,
            axis: UnitVec3::new_normalize(Vec3::z()),
            pivot: Vec3::new(0.5, 0.0, 0.0),
            limits: [0.0, std::f64::consts::FRAC_PI_2],
        };
        let turned = PosedBox {
            rest: door,
            pose: art_core::kinematics::world_from_rest(&j, std::f64::consts::FRAC_PI_2),
        };
        let other = at_rest(aabb([0.3, -0.3, 0.0], [0.6, 0.6, 0.6]));
        let exact = intersection_volume(&turned, &other, &[]);
        assert!(axis_aligned_in(&turned, &other).is_some());
        // Turned door: x ∈ [0.5, 0.6], y ∈ [-1, 0], z ∈ [-0.5, 0.5];
        // other: x ∈ [0, 0.6], y ∈ [-0.6, 0], z ∈ [-0.3, 0.3].
        assert!((exact - 0.1 * 0.6 * 0.6).abs() < 1e-9, "{exact}");
        let mc = mc_intersection_volume(&turned, &other, &unit);
        assert!((mc - exact).abs() < 0.004, "MC {mc} vs {exact}");
        // 45° about z through the centre: the unit cube against itself
        // overlaps in a regular octagonal prism of base area 2(√2 − 1).
        let cube = aabb([0.0; 3], [1.0; 3]);
        let rot = Isometry::rotation(Vec3::z() * std::f64::consts::FRAC_PI_4);
        let turned = PosedBox { rest: cube, pose: rot };
        assert!(axis_aligned_in(&turned, &at_rest(cube)).is_none());
        let mc = intersection_volume(&turned, &at_rest(cube), &unit);
        let octagon = 2.0 * (2f64.sqrt() - 1.0);
        assert!((mc - octagon).abs() < 0.015, "{mc} vs {octagon}");
    }

    #[test]
    fn both_directions_and_nearest_part_rule_on_a_hand_made_case() {
        // Truth: 2 parts at x = 0 and x = 10. Prediction: 3 parts at x = 0.1,
        // 9.5 and 10.2. Hungarian: (0,0) and one of (1,1)/(2,1): cost
        // 0.1 + 0.5 vs 0.1 + 0.2 → (2,1). Unmatched prediction part 1
        // (x = 9.5) goes to its nearest truth part, 1.
        let gt = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(10.0, 0.0, 0.0)];
        let pred = [Vec3::new(0.1, 0.0, 0.0), Vec3::new(9.5, 0.0, 0.0), Vec3::new(10.2, 0.0, 0.0)];
        let m = match_parts(&pred, &gt);
        assert_eq!(m.matched, vec![(0, 0), (2, 1)]);
        assert_eq!(m.pred_to_gt, vec![0, 1, 1]);
        assert_eq!(m.gt_to_pred, vec![0, 2]);
        assert_eq!(m.all_pairs(), vec![(0, 0), (1, 1), (2, 1)]);
        // Score = centre distance: forward (0.1 + 0.5 + 0.2)/3, backward
        // (0.1 + 0.2)/2, averaged.
        let d = |p: usize, g: usize| (pred[p] - gt[g]).norm();
        let got = m.bidirectional_mean(d).expect("parts");
        let want = 0.5 * ((0.1 + 0.5 + 0.2) / 3.0 + (0.1 + 0.2) / 2.0);
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        // Swapping the roles gives the same value (the rule is symmetric).
        let m2 = match_parts(&gt, &pred);
        assert_eq!(m2.gt_to_pred, vec![0, 1, 1]);
        let got2 = m2.bidirectional_mean(|g, p| d(p, g)).expect("parts");
        assert!((got2 - want).abs() < 1e-12);
    }

    #[test]
    fn pose_values_span_the_limits() {
        let part = Part {
            name: "p".into(),
            bbox: aabb([0.0; 3], [1.0; 3]),
            joint: Some(Joint {
                kind: JointKind::Prismatic,
                axis: UnitVec3::new_normalize(Vec3::y()),
                pivot: Vec3::zeros(),
                limits: [0.0, 0.4],
            }),
            values: vec![0.0],
            mesh: None,
        };
        let v = pose_values(&part, 5);
        assert_eq!(v.len(), 5);
        assert!(v.iter().zip([0.0, 0.1, 0.2, 0.3, 0.4]).all(|(a, b)| (a - b).abs() < 1e-12));
        // A drawer against itself: gIoU 1 and centroid distance 0 in every pose.
        let unit = unit_cube_samples(100, 0);
        let s = pair_scores(&part, &part, 5, &unit);
        assert!((s.giou - 1.0).abs() < 1e-12 && s.centroid_dist < 1e-12, "{s:?}");
    }
}
