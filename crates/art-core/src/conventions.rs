//! The conventions that make training targets unique (FORMATS.md, "Frames and
//! units"; paper, "More Implementation Details"): the part order rule, the
//! articulation conventions, and normalisation into the bounding sphere.
//! The generator, the losses and the evaluation all call these functions.

use crate::{ArticulatedObject, JointKind, Vec3};
use std::cmp::Ordering;

/// The category of the static multi-part pre-training objects: the only
/// objects whose parts beyond the base may be static (they have no joints).
pub const STATIC_CATEGORY: &str = "static";

/// Tolerance of the part order rule, as a fraction of the radius `r`.
pub const ORDER_TOLERANCE: f64 = 0.05;

/// Groups indices (already sorted by `key`) into runs: an item joins the
/// current run when its key is within `tol` of the run's first item.
fn runs_by(sorted: &[usize], key: impl Fn(usize) -> f64, tol: f64) -> Vec<Vec<usize>> {
    let mut runs: Vec<Vec<usize>> = Vec::new();
    for &i in sorted {
        match runs.last_mut() {
            Some(run) if (key(i) - key(run[0])).abs() <= tol => run.push(i),
            _ => runs.push(vec![i]),
        }
    }
    runs
}

fn by(key: impl Fn(usize) -> f64) -> impl Fn(&usize, &usize) -> Ordering {
    move |a, b| key(*a).total_cmp(&key(*b)).then(a.cmp(b))
}

/// The part order rule for movable parts, given their rest-state box centres:
/// rows by height (sorted by z; a part joins the current row when its z is
/// within `0.05·r` of the row's first part), rows from low to high; inside a
/// row front to back (y ascending), and where y is within `0.05·r` (same run
/// rule), left to right (x ascending). Returns the indices into `centres` in
/// order. The base is not part of this: it always comes first.
pub fn movable_part_order(centres: &[Vec3], radius: f64) -> Vec<usize> {
    let tol = ORDER_TOLERANCE * radius;
    let mut by_z: Vec<usize> = (0..centres.len()).collect();
    by_z.sort_by(by(|i| centres[i].z));
    let mut order = Vec::with_capacity(centres.len());
    for mut row in runs_by(&by_z, |i| centres[i].z, tol) {
        row.sort_by(by(|i| centres[i].y));
        for mut column in runs_by(&row, |i| centres[i].y, tol) {
            column.sort_by(by(|i| centres[i].x));
            order.extend(column);
        }
    }
    order
}

/// Puts the object's parts in the canonical order: the base first, then the
/// movable parts by [`movable_part_order`]. Names of the form `part_K` are
/// renumbered to match the new index.
pub fn sort_parts(obj: &mut ArticulatedObject) {
    if obj.parts.len() < 2 {
        return;
    }
    let centres: Vec<Vec3> = obj.parts[1..].iter().map(|p| p.bbox.center).collect();
    let order = movable_part_order(&centres, obj.radius);
    let mut movable: Vec<Option<crate::Part>> = obj.parts.drain(1..).map(Some).collect();
    for (k, &i) in order.iter().enumerate() {
        if let Some(mut p) = movable[i].take() {
            if p.name.starts_with("part_") {
                p.name = format!("part_{}", k + 1);
            }
            obj.parts.push(p);
        }
    }
}

/// True when the parts are in canonical order.
pub fn is_sorted(obj: &ArticulatedObject) -> bool {
    if obj.parts.len() < 2 {
        return true;
    }
    let centres: Vec<Vec3> = obj.parts[1..].iter().map(|p| p.bbox.center).collect();
    movable_part_order(&centres, obj.radius).iter().enumerate().all(|(k, &i)| k == i)
}

/// Applies the articulation conventions to every movable part: motion values
/// count the opening from the rest state and are ≥ 0 (where every value is
/// ≤ 0 the axis is flipped and the values negated), limits become
/// `[0, max]`, and a prismatic pivot is the part's box centre.
pub fn canonicalise_joints(obj: &mut ArticulatedObject) {
    for part in obj.parts.iter_mut().skip(1) {
        let Some(joint) = part.joint.as_mut() else { continue };
        let all_nonpositive = part.values.iter().all(|&v| v <= 0.0);
        let some_negative = part.values.iter().any(|&v| v < 0.0)
            || (joint.limits[1] <= 0.0 && joint.limits[0] < 0.0);
        if all_nonpositive && some_negative {
            joint.axis = -joint.axis;
            for v in &mut part.values {
                *v = -*v;
            }
            joint.limits = [-joint.limits[1], -joint.limits[0]];
        }
        joint.limits = [0.0, joint.limits[1].max(0.0)];
        if joint.kind == JointKind::Prismatic {
            joint.pivot = part.bbox.center;
        }
    }
}

/// Describes every way the object breaks the conventions (empty when none):
/// order, values ≥ 0 within limits, limits starting at 0, prismatic pivot at
/// the box centre.
pub fn convention_violations(obj: &ArticulatedObject) -> Vec<String> {
    let mut out = Vec::new();
    if !is_sorted(obj) {
        out.push("movable parts are not in the part order".to_string());
    }
    if obj.category.as_deref() != Some(STATIC_CATEGORY) {
        for (i, p) in obj.parts.iter().enumerate().skip(1) {
            if p.joint.is_none() {
                out.push(format!("parts[{i}] is static, but only part 0 may be (outside the \"{STATIC_CATEGORY}\" pre-training objects)"));
            }
        }
    }
    for (i, part, joint) in obj.movable() {
        if joint.limits[0] != 0.0 {
            out.push(format!("parts[{i}].limits must start at 0, got {:?}", joint.limits));
        }
        for (t, &v) in part.values.iter().enumerate() {
            if v < -1e-9 || v > joint.limits[1] + 1e-9 {
                out.push(format!(
                    "parts[{i}].values[{t}] = {v} is outside [0, {}]",
                    joint.limits[1]
                ));
            }
        }
        if joint.kind == JointKind::Prismatic && (joint.pivot - part.bbox.center).norm() > 1e-9 {
            out.push(format!("parts[{i}] is prismatic but its pivot is not the box centre"));
        }
    }
    out
}

/// Centre and radius of the sphere the rest-state object is normalised by:
/// centred at the centre of the bounding box of all meshes (or part boxes
/// where there are no meshes), with the largest distance from it to a vertex
/// (or box corner) as radius.
pub fn bounding_sphere(obj: &ArticulatedObject) -> (Vec3, f64) {
    let mut points: Vec<Vec3> = Vec::new();
    for p in &obj.parts {
        match &p.mesh {
            Some(m) if !m.positions.is_empty() => {
                points.extend((0..m.positions.len()).map(|i| m.vertex(i)))
            }
            _ => points.extend(p.bbox.corners()),
        }
    }
    let Some(b) = crate::Aabb::from_points(points.iter().copied()) else {
        return (Vec3::zeros(), 0.0);
    };
    let r = points.iter().map(|p| (p - b.center).norm()).fold(0.0, f64::max);
    (b.center, r)
}

/// Scales and moves the object (rest state) into the sphere of radius
/// `radius` centred at the origin: boxes, pivots, meshes, prismatic values and
/// limits are all mapped; revolute angles are unchanged.
pub fn normalise_into_sphere(obj: &mut ArticulatedObject, radius: f64) {
    let (centre, r) = bounding_sphere(obj);
    if r <= 0.0 {
        return;
    }
    let s = radius / r;
    let map = |p: Vec3| (p - centre) * s;
    for part in &mut obj.parts {
        part.bbox.center = map(part.bbox.center);
        part.bbox.size *= s;
        if let Some(m) = &part.mesh {
            part.mesh = Some(m.scaled_translated(s, -centre * s));
        }
        if let Some(j) = part.joint.as_mut() {
            j.pivot = map(j.pivot);
            if j.kind == JointKind::Prismatic {
                j.limits = [j.limits[0] * s, j.limits[1] * s];
                for v in &mut part.values {
                    *v *= s;
                }
            }
        }
    }
    obj.radius = radius;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_then_front_to_back_then_left_to_right() {
        // Two rows (z ≈ 0 and z ≈ 1); the lower row has a front part and two
        // parts side by side behind it at the same depth (y within 0.05).
        let c = [
            Vec3::new(0.0, 0.0, 1.0),   // upper row
            Vec3::new(0.5, 0.31, 0.02), // lower row, back, right
            Vec3::new(-0.5, 0.3, 0.0),  // lower row, back, left
            Vec3::new(0.0, -0.3, 0.03), // lower row, front
        ];
        assert_eq!(movable_part_order(&c, 1.0), vec![3, 2, 1, 0]);
    }

    #[test]
    fn row_tolerance_is_measured_from_the_rows_first_part() {
        // z = 0, 0.04, 0.08: the third is within 0.05 of the second but not
        // of the first, so it starts a new row even though it is in front.
        let c = [Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.4, 0.04), Vec3::new(0.0, -0.5, 0.08)];
        assert_eq!(movable_part_order(&c, 1.0), vec![1, 0, 2]);
    }
}
