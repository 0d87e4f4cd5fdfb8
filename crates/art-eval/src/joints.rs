//! Joint errors (FORMATS.md, "Joint errors"): on matched movable parts, the
//! motion type accuracy, the angle between axes (direction sign ignored) and,
//! for revolute joints, the distance between the axis lines.

use art_core::{ArticulatedObject, Motion, Vec3};

/// The angle between two axis directions in degrees, the sign of either
/// ignored (`0..=90`): `atan2(|a×b|, |a·b|)`, accurate near 0 and 90° (unlike
/// `acos`). Inputs need not be unit vectors; a zero vector gives 90°.
pub fn axis_angle_deg(a: &Vec3, b: &Vec3) -> f64 {
    let (na, nb) = (a.norm(), b.norm());
    if na == 0.0 || nb == 0.0 {
        return 90.0;
    }
    let (a, b) = (a / na, b / nb);
    a.cross(&b).norm().atan2(a.dot(&b).abs()).to_degrees()
}

/// The distance between two infinite lines `p1 + s·d1` and `p2 + t·d2`:
/// `|(p2 − p1)·(d1×d2)| / |d1×d2|` for skew or crossing lines; for parallel
/// lines (`|d̂1×d̂2| < 1e-9`) the distance from `p2` to the first line,
/// `|(p2 − p1) × d̂1|`. Directions need not be unit vectors (nor point the
/// same way).
pub fn line_distance(p1: &Vec3, d1: &Vec3, p2: &Vec3, d2: &Vec3) -> f64 {
    let (u1, u2) = (d1.normalize(), d2.normalize());
    let w = p2 - p1;
    let n = u1.cross(&u2);
    let sin = n.norm();
    if sin < 1e-9 {
        w.cross(&u1).norm()
    } else {
        w.dot(&n).abs() / sin
    }
}

/// Joint errors of a prediction against a truth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointMetrics {
    /// Share of matched pairs with a movable true part whose predicted part
    /// has the same motion type (a static predicted part counts as wrong).
    /// `None` when no matched true part is movable.
    pub motion_type_acc: Option<f64>,
    /// Mean axis angle in degrees over the pairs where both parts are
    /// movable (`None` if there are none).
    pub axis_err_deg: Option<f64>,
    /// Mean axis-line distance over the pairs where both parts are revolute
    /// (`None` if there are none).
    pub pivot_err: Option<f64>,
    /// Pairs that count for `motion_type_acc`.
    pub movable_pairs: usize,
}

/// Joint errors on the matched movable parts (FORMATS.md): over the
/// one-to-one matches `(pred, gt)` whose true part is movable. Motion types
/// are compared on all of them, axes where both are movable
/// ([`axis_angle_deg`]), pivots where both are revolute ([`line_distance`]
/// between the axis lines through the pivots).
pub fn joint_metrics(
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    matched: &[(usize, usize)],
) -> JointMetrics {
    let (mut same_type, mut n) = (0usize, 0usize);
    let (mut axis, mut n_axis) = (0.0, 0usize);
    let (mut pivot, mut n_pivot) = (0.0, 0usize);
    for &(p, g) in matched {
        let (Some(pp), Some(gp)) = (pred.parts.get(p), gt.parts.get(g)) else { continue };
        let Some(gj) = &gp.joint else { continue };
        n += 1;
        if pp.motion() == gp.motion() {
            same_type += 1;
        }
        let Some(pj) = &pp.joint else { continue };
        axis += axis_angle_deg(&pj.axis, &gj.axis);
        n_axis += 1;
        if pp.motion() == Motion::Revolute && gp.motion() == Motion::Revolute {
            pivot += line_distance(&pj.pivot, &pj.axis, &gj.pivot, &gj.axis);
            n_pivot += 1;
        }
    }
    let mean = |s: f64, n: usize| (n > 0).then(|| s / n as f64);
    JointMetrics {
        motion_type_acc: mean(same_type as f64, n),
        axis_err_deg: mean(axis, n_axis),
        pivot_err: mean(pivot, n_pivot),
        movable_pairs: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_angle_ignores_sign() {
        let z = Vec3::z();
        assert_eq!(axis_angle_deg(&z, &z), 0.0);
        assert_eq!(axis_angle_deg(&z, &-z), 0.0);
        assert!((axis_angle_deg(&z, &Vec3::x()) - 90.0).abs() < 1e-12);
        let a = Vec3::new(1.0, 0.0, 1.0);
        assert!((axis_angle_deg(&z, &a) - 45.0).abs() < 1e-12);
        assert!((axis_angle_deg(&-z, &(a * 3.0)) - 45.0).abs() < 1e-12);
        // 1e-6 rad apart: acos would lose this, atan2 keeps it.
        let tiny = Vec3::new(1e-6, 0.0, 1.0);
        assert!((axis_angle_deg(&z, &tiny) - 1e-6f64.to_degrees()).abs() < 1e-12);
    }

    #[test]
    fn line_distance_analytic_cases() {
        let o = Vec3::zeros();
        // Skew: the x axis and the line through (0, 0, 2) along y: distance 2.
        let d = line_distance(&o, &Vec3::x(), &Vec3::new(5.0, -3.0, 2.0), &Vec3::y());
        assert!((d - 2.0).abs() < 1e-12, "{d}");
        // Crossing lines: 0.
        let d = line_distance(&o, &Vec3::x(), &Vec3::new(3.0, 1.0, 0.0), &Vec3::new(1.0, 1.0, 0.0));
        assert!(d.abs() < 1e-12, "{d}");
        // Parallel (and anti-parallel), offset by (0, 3, 4): 5, wherever along.
        for dir in [Vec3::x(), -Vec3::x() * 2.0] {
            let d = line_distance(&o, &Vec3::x(), &Vec3::new(7.0, 3.0, 4.0), &dir);
            assert!((d - 5.0).abs() < 1e-12, "{d}");
        }
        // The same line given by different points: 0.
        let d = line_distance(
            &Vec3::new(0.5, -0.3, 0.0),
            &Vec3::z(),
            &Vec3::new(0.5, -0.3, 9.0),
            &-Vec3::z(),
        );
        assert!(d.abs() < 1e-12);
        // Skew, general direction: the x axis and p2 = (0, 1, 1), d2 = (1, 0, 1):
        // n = x × d2 = (0, −1, 0), so the distance is |p2 · n| = 1.
        let d = line_distance(&o, &Vec3::x(), &Vec3::new(0.0, 1.0, 1.0), &Vec3::new(1.0, 0.0, 1.0));
        assert!((d - 1.0).abs() < 1e-12, "{d}");
    }
}
