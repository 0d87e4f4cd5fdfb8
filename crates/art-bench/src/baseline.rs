//! The mean-prior baseline, so that benchmark numbers mean something.
//!
//! Defined exactly (issue "Evaluation"): for the sample's category and part
//! count, per slot `k` (slot k ↔ part k by the part order rule), the
//! training split's mean box centre and size, majority motion type, mean
//! axis (renormalised), mean pivot, mean values per state and mean limits
//! (over the training parts of slot `k` with the majority motion type), and
//! a box mesh per part.
//!
//! It is given the sample's category and part count — which the model is
//! not — so it is a strong prior on these procedurally generated
//! categories, not a straw man.
//!
//! Where the training split has no object of that category with that part
//! count, the closest part count of the category is used (ties go to the
//! larger count); slots it lacks copy its last slot. A category absent from
//! the training split is an error.

use art_core::formats::parts_json::read_parts_json;
use art_core::{Aabb, ArticulatedObject, Joint, JointKind, Motion, Part, TriMesh, UnitVec3, Vec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors of the baseline.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error("{path}: {message}")]
    Data { path: PathBuf, message: String },
}

/// Running sums of one slot over the training objects of one
/// (category, part count).
#[derive(Debug, Clone, Default)]
struct SlotSums {
    count: usize,
    center: Vec3,
    size: Vec3,
    /// Per motion type (static, prismatic, revolute): count, axis, pivot,
    /// values per state, limits.
    by_motion: [MotionSums; 3],
}

#[derive(Debug, Clone, Default)]
struct MotionSums {
    count: usize,
    axis: Vec3,
    pivot: Vec3,
    values: Vec<f64>,
    limits: [f64; 2],
}

fn motion_index(m: Motion) -> usize {
    match m {
        Motion::Static => 0,
        Motion::Prismatic => 1,
        Motion::Revolute => 2,
    }
}

/// One slot of the prior.
#[derive(Debug, Clone, PartialEq)]
pub struct PriorSlot {
    pub bbox: Aabb,
    pub motion: Motion,
    pub axis: Vec3,
    pub pivot: Vec3,
    pub values: Vec<f64>,
    pub limits: [f64; 2],
}

/// The prior of every (category, part count) of a training split.
#[derive(Debug, Clone, Default)]
pub struct MeanPrior {
    slots: BTreeMap<(String, usize), Vec<PriorSlot>>,
    /// Training objects per (category, part count).
    counts: BTreeMap<(String, usize), usize>,
    radius: f64,
}

impl MeanPrior {
    /// Fits the prior on ground-truth objects (their `category` must be set).
    pub fn fit<'a>(objects: impl IntoIterator<Item = &'a ArticulatedObject>) -> Self {
        let mut sums: BTreeMap<(String, usize), Vec<SlotSums>> = BTreeMap::new();
        let mut counts: BTreeMap<(String, usize), usize> = BTreeMap::new();
        let (mut radius, mut objects_seen) = (0.0, 0usize);
        for obj in objects {
            let Some(cat) = obj.category.clone() else { continue };
            let key = (cat, obj.parts.len());
            *counts.entry(key.clone()).or_default() += 1;
            radius += obj.radius;
            objects_seen += 1;
            let slots =
                sums.entry(key).or_insert_with(|| vec![SlotSums::default(); obj.parts.len()]);
            for (s, p) in slots.iter_mut().zip(&obj.parts) {
                s.count += 1;
                s.center += p.bbox.center;
                s.size += p.bbox.size;
                let m = &mut s.by_motion[motion_index(p.motion())];
                m.count += 1;
                if m.values.len() < p.values.len() {
                    m.values.resize(p.values.len(), 0.0);
                }
                for (acc, v) in m.values.iter_mut().zip(&p.values) {
                    *acc += v;
                }
                match &p.joint {
                    Some(j) => {
                        m.axis += j.axis.into_inner();
                        m.pivot += j.pivot;
                        m.limits[0] += j.limits[0];
                        m.limits[1] += j.limits[1];
                    }
                    None => m.pivot += p.bbox.center,
                }
            }
        }
        let slots = sums
            .into_iter()
            .map(|(key, slots)| {
                let slots = slots.iter().map(mean_slot).collect();
                (key, slots)
            })
            .collect();
        MeanPrior {
            slots,
            counts,
            radius: if objects_seen > 0 { radius / objects_seen as f64 } else { 1.0 },
        }
    }

    /// Fits the prior on every `*/gt/parts.json` of a dataset folder (the
    /// training split).
    pub fn fit_dataset(dataset: &Path) -> Result<Self, BaselineError> {
        let mut objects = Vec::new();
        let entries = std::fs::read_dir(dataset).map_err(|e| art_core::Error::io(dataset, e))?;
        let mut dirs: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        dirs.sort();
        for d in dirs {
            let gt = d.join("gt/parts.json");
            if gt.is_file() {
                objects.push(read_parts_json(&gt, false)?);
            }
        }
        if objects.is_empty() {
            return Err(BaselineError::Data {
                path: dataset.to_path_buf(),
                message: "no training samples (folders with gt/parts.json) to fit the mean prior"
                    .into(),
            });
        }
        Ok(Self::fit(&objects))
    }

    /// Training objects per (category, part count).
    pub fn counts(&self) -> &BTreeMap<(String, usize), usize> {
        &self.counts
    }

    /// The slots used for `category` with `parts` parts (see the module
    /// doc for the fallback), or `None` for an unknown category.
    pub fn slots_for(&self, category: &str, parts: usize) -> Option<Vec<PriorSlot>> {
        let best = self
            .slots
            .iter()
            .filter(|((c, _), _)| c == category)
            .min_by_key(|((_, n), _)| (n.abs_diff(parts), usize::MAX - n))?;
        let src = best.1;
        Some((0..parts).map(|k| src[k.min(src.len() - 1)].clone()).collect())
    }

    /// The baseline's prediction for a sample of `category` with `parts`
    /// parts and `states` observed states: an object with a box mesh per
    /// part. `None` for a category the training split does not have.
    pub fn predict(
        &self,
        category: &str,
        parts: usize,
        states: usize,
    ) -> Option<ArticulatedObject> {
        let slots = self.slots_for(category, parts)?;
        let parts = slots
            .into_iter()
            .enumerate()
            .map(|(k, s)| {
                // The base is static by definition (part 0 of every object).
                let motion = if k == 0 { Motion::Static } else { s.motion };
                let axis = UnitVec3::try_new(s.axis, 1e-9);
                let joint = match (motion, axis) {
                    (Motion::Static, _) | (_, None) => None,
                    (m, Some(axis)) => Some(Joint {
                        kind: if m == Motion::Revolute {
                            JointKind::Revolute
                        } else {
                            JointKind::Prismatic
                        },
                        axis,
                        pivot: s.pivot,
                        limits: [s.limits[0].min(s.limits[1]), s.limits[0].max(s.limits[1])],
                    }),
                };
                let values = (0..states)
                    .map(|t| {
                        if joint.is_some() {
                            s.values.get(t).copied().unwrap_or(0.0)
                        } else {
                            0.0
                        }
                    })
                    .collect();
                Part {
                    name: if k == 0 { "base".into() } else { format!("part_{k}") },
                    mesh: Some(TriMesh::cuboid(&s.bbox, [0.7, 0.7, 0.7])),
                    bbox: s.bbox,
                    joint,
                    values,
                }
            })
            .collect();
        Some(ArticulatedObject {
            radius: self.radius,
            category: Some(category.into()),
            parts,
            capture_from_object: None,
        })
    }
}

fn mean_slot(s: &SlotSums) -> PriorSlot {
    let n = s.count.max(1) as f64;
    // Majority motion type; ties go to the lower index (static, prismatic,
    // revolute), which keeps the choice deterministic.
    let (mi, m) = s
        .by_motion
        .iter()
        .enumerate()
        .max_by(|(i, a), (j, b)| a.count.cmp(&b.count).then(j.cmp(i)))
        .unwrap_or((0, &s.by_motion[0]));
    let k = m.count.max(1) as f64;
    let motion = [Motion::Static, Motion::Prismatic, Motion::Revolute][mi];
    let axis = if m.axis.norm() > 1e-12 { m.axis / m.axis.norm() } else { Vec3::z() };
    PriorSlot {
        bbox: Aabb { center: s.center / n, size: (s.size / n).map(|x| x.max(1e-4)) },
        motion,
        axis,
        pivot: m.pivot / k,
        values: m.values.iter().map(|v| v / k).collect(),
        limits: [m.limits[0] / k, m.limits[1] / k],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object(cat: &str, centre_x: f64, revolute: bool, opening: f64) -> ArticulatedObject {
        let base = Part {
            name: "base".into(),
            bbox: Aabb { center: Vec3::new(centre_x, 0.0, 0.0), size: Vec3::new(1.0, 1.0, 1.0) },
            joint: None,
            values: vec![0.0, 0.0],
            mesh: None,
        };
        let axis = if revolute { Vec3::new(0.0, 0.0, 1.0) } else { Vec3::new(1.0, 0.0, 0.0) };
        let door = Part {
            name: "part_1".into(),
            bbox: Aabb { center: Vec3::new(0.5, 0.0, 0.0), size: Vec3::new(0.1, 1.0, 1.0) },
            joint: Some(Joint {
                kind: if revolute { JointKind::Revolute } else { JointKind::Prismatic },
                axis: UnitVec3::new_normalize(axis),
                pivot: Vec3::new(0.5, 0.5, 0.0),
                limits: [0.0, 1.0],
            }),
            values: vec![0.0, opening],
            mesh: None,
        };
        ArticulatedObject {
            radius: 1.0,
            category: Some(cat.into()),
            parts: vec![base, door],
            capture_from_object: None,
        }
    }

    #[test]
    fn means_majority_and_renormalised_axis() {
        let objs = [
            object("fridge", 0.0, true, 1.0),
            object("fridge", 0.2, true, 0.5),
            object("fridge", 0.4, false, 0.3),
        ];
        let prior = MeanPrior::fit(&objs);
        let pred = prior.predict("fridge", 2, 2).expect("known category");
        assert!(pred.validate().is_ok());
        assert!((pred.parts[0].bbox.center.x - 0.2).abs() < 1e-12);
        let j = pred.parts[1].joint.expect("movable");
        assert_eq!(j.kind, JointKind::Revolute, "two of three are revolute");
        // The mean is over the revolute parts only: both +z.
        assert!((j.axis.into_inner() - Vec3::z()).norm() < 1e-12);
        assert!((pred.parts[1].values[1] - 0.75).abs() < 1e-12);
        assert!(pred.parts.iter().all(|p| p.mesh.is_some()));
        assert!(prior.predict("laptop", 2, 2).is_none());
    }

    #[test]
    fn closest_part_count_is_used_when_missing() {
        let prior = MeanPrior::fit(&[object("fridge", 0.0, true, 1.0)]);
        let pred = prior.predict("fridge", 3, 2).expect("fallback to 2 parts");
        assert_eq!(pred.parts.len(), 3);
        assert_eq!(pred.parts[2].bbox, pred.parts[1].bbox, "missing slot copies the last one");
        assert!(pred.validate().is_ok());
    }
}
