//! The articulated object: a static base and movable parts, each a rigid body
//! with a rest-state box, a joint and per-state motion values (the paper's
//! `X_p = {T_p, A_p}`, `A_p = (B_p, C_p, D_p, O_p, S_p)`, Sec. 3.1).

use crate::{kinematics, Aabb, Isometry, TriMesh, UnitVec3, Vec3};
use serde::{Deserialize, Serialize};

/// Motion type `C_p` as parts.json spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Motion {
    Static,
    Prismatic,
    Revolute,
}

impl Motion {
    pub fn as_str(self) -> &'static str {
        match self {
            Motion::Static => "static",
            Motion::Prismatic => "prismatic",
            Motion::Revolute => "revolute",
        }
    }
}

/// The two kinds of joint a movable part can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Translation along the axis; values in object units.
    Prismatic,
    /// Rotation about the axis line through the pivot; values in radians.
    Revolute,
}

impl JointKind {
    pub fn motion(self) -> Motion {
        match self {
            JointKind::Prismatic => Motion::Prismatic,
            JointKind::Revolute => Motion::Revolute,
        }
    }
}

/// A joint connecting a movable part to the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    pub kind: JointKind,
    /// Unit axis direction `D_p` (oriented so that opening is positive).
    pub axis: UnitVec3,
    /// A point `O_p` on the axis (the hinge for revolute joints; the box
    /// centre, by convention and without meaning, for prismatic ones).
    pub pivot: Vec3,
    /// Joint range `[lower, upper]` in physical units.
    pub limits: [f64; 2],
}

/// One rigid part.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub name: String,
    /// Axis-aligned box in the rest-state object frame.
    pub bbox: Aabb,
    /// `None` for the static base.
    pub joint: Option<Joint>,
    /// One physical motion value per observed state (all 0 for the base).
    pub values: Vec<f64>,
    /// Geometry in the rest-state object frame, if known.
    pub mesh: Option<TriMesh>,
}

impl Part {
    pub fn motion(&self) -> Motion {
        self.joint.map_or(Motion::Static, |j| j.kind.motion())
    }

    /// `world_from_rest` of this part at a physical motion value (identity for
    /// the base).
    pub fn world_from_rest(&self, value: f64) -> Isometry {
        match &self.joint {
            None => Isometry::identity(),
            Some(j) => kinematics::world_from_rest(j, value),
        }
    }

    /// The part's mesh posed at a physical motion value.
    pub fn posed_mesh(&self, value: f64) -> Option<TriMesh> {
        self.mesh.as_ref().map(|m| m.transformed(&self.world_from_rest(value)))
    }
}

/// An articulated object in its rest state. Part 0 is the static base.
#[derive(Debug, Clone, PartialEq)]
pub struct ArticulatedObject {
    /// Radius `r` of the bounding sphere the object is normalised into.
    pub radius: f64,
    /// Generator category (ground truth), if known.
    pub category: Option<String>,
    pub parts: Vec<Part>,
    /// Where the object frame sits in the capture it was reconstructed
    /// from, when that capture was in another frame (`art reconstruct`
    /// normalised it; FORMATS.md's `capture_from_object`); `None`: the same
    /// frame.
    pub capture_from_object: Option<crate::Similarity>,
}

impl ArticulatedObject {
    /// The object carried into another frame by `sim` (`x ↦ s·R·x + t`):
    /// meshes, pivots and axes exactly, prismatic limits and values scaled
    /// by `s`; each box becomes the axis-aligned box of its mapped corners
    /// (exact when `R` permutes axes, larger otherwise). `radius`,
    /// `category` and `capture_from_object` are kept.
    pub fn mapped(&self, sim: &crate::Similarity) -> ArticulatedObject {
        let mut out = self.clone();
        for p in &mut out.parts {
            let corners: Vec<crate::Vec3> =
                p.bbox.corners().iter().map(|c| sim.apply_point(c)).collect();
            if let Some(b) = crate::Aabb::from_points(corners) {
                p.bbox = b;
            }
            p.mesh = p.mesh.as_ref().map(|m| m.mapped(sim));
            if let Some(j) = p.joint.as_mut() {
                j.axis = crate::UnitVec3::new_normalize(sim.apply_direction(&j.axis.into_inner()));
                j.pivot = sim.apply_point(&j.pivot);
                if j.kind == JointKind::Prismatic {
                    j.limits = j.limits.map(|v| v * sim.scale);
                    p.values.iter_mut().for_each(|v| *v *= sim.scale);
                }
            }
        }
        out
    }

    /// Number of observed states (the length of every part's `values`).
    pub fn state_count(&self) -> usize {
        self.parts.first().map_or(0, |p| p.values.len())
    }

    /// Movable parts with their index.
    pub fn movable(&self) -> impl Iterator<Item = (usize, &Part, &Joint)> {
        self.parts.iter().enumerate().filter_map(|(i, p)| p.joint.as_ref().map(|j| (i, p, j)))
    }

    /// Motion values of every part at state `t` (the base's is 0).
    pub fn values_at_state(&self, t: usize) -> Vec<f64> {
        self.parts.iter().map(|p| p.values.get(t).copied().unwrap_or(0.0)).collect()
    }

    /// Every part's mesh posed at the given per-part values, merged into one.
    pub fn posed_mesh(&self, values: &[f64]) -> TriMesh {
        let mut out = TriMesh::default();
        for (p, v) in self.parts.iter().zip(values) {
            if let Some(m) = p.posed_mesh(*v) {
                out.append(&m);
            }
        }
        out
    }

    /// Checks the structural invariants every file and command relies on:
    /// at least one part, part 0 static, the same number of values on
    /// every part, finite numbers, unit axes, positive box sizes, limits in
    /// order. Returns a message naming the part and field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(format!("radius must be positive, got {}", self.radius));
        }
        if self.parts.is_empty() {
            return Err("an object needs at least one part (the base)".into());
        }
        let t = self.state_count();
        for (i, p) in self.parts.iter().enumerate() {
            let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
            if !finite(&p.bbox.center) || !finite(&p.bbox.size) {
                return Err(format!("parts[{i}].bbox is not finite"));
            }
            if p.bbox.size.iter().any(|&s| s <= 0.0) {
                return Err(format!(
                    "parts[{i}].bbox.size must be positive, got {:?}",
                    p.bbox.size.as_slice()
                ));
            }
            if p.values.len() != t {
                return Err(format!(
                    "parts[{i}].values has {} entries, part 0 has {t}",
                    p.values.len()
                ));
            }
            if p.values.iter().any(|v| !v.is_finite()) {
                return Err(format!("parts[{i}].values is not finite"));
            }
            match (i, &p.joint) {
                (0, Some(_)) => return Err("parts[0] is the base and must be static".into()),
                (0, None) => {}
                // Static parts beyond the base occur only in the pre-training
                // objects (category "static"); see conventions::convention_violations.
                (_, None) => {}
                (_, Some(j)) => {
                    if !finite(&j.axis) || ((j.axis.norm() - 1.0).abs() > 1e-6) {
                        return Err(format!("parts[{i}].axis must be a finite unit vector"));
                    }
                    if !finite(&j.pivot) {
                        return Err(format!("parts[{i}].pivot is not finite"));
                    }
                    if !(j.limits[0].is_finite()
                        && j.limits[1].is_finite()
                        && j.limits[0] <= j.limits[1])
                    {
                        return Err(format!(
                            "parts[{i}].limits must be finite with lower <= upper, got {:?}",
                            j.limits
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
