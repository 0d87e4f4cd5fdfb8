//! `parts.json` (`art-parts/1`, FORMATS.md): the articulated structure of a
//! reconstruction or a ground truth.

use super::read_json_fields;
use crate::{
    Aabb, ArticulatedObject, Error, Joint, JointKind, Motion, Part, Result, UnitVec3, Vec3,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format tag written and accepted.
pub const FORMAT: &str = "art-parts/1";

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartsFile {
    pub format: String,
    pub radius: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub category: Option<String>,
    pub parts: Vec<PartEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_from_object: Option<crate::SimilarityEntry>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BboxEntry {
    pub center: [f64; 3],
    pub size: [f64; 3],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartEntry {
    pub index: usize,
    pub name: String,
    pub motion: Motion,
    pub bbox: BboxEntry,
    pub axis: Option<[f64; 3]>,
    pub pivot: Option<[f64; 3]>,
    pub values: Vec<f64>,
    pub limits: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
}

/// The document for an object; meshes are referred to as `meshes/part_K.obj`.
pub fn to_file(obj: &ArticulatedObject) -> PartsFile {
    PartsFile {
        format: FORMAT.into(),
        radius: obj.radius,
        category: obj.category.clone(),
        capture_from_object: obj.capture_from_object.as_ref().map(Into::into),
        parts: obj
            .parts
            .iter()
            .enumerate()
            .map(|(k, p)| PartEntry {
                index: k,
                name: p.name.clone(),
                motion: p.motion(),
                bbox: BboxEntry { center: p.bbox.center.into(), size: p.bbox.size.into() },
                axis: p.joint.map(|j| j.axis.into_inner().into()),
                pivot: p.joint.map(|j| j.pivot.into()),
                values: p.values.clone(),
                limits: p.joint.map(|j| j.limits),
                mesh: Some(format!("meshes/part_{k}.obj")),
            })
            .collect(),
    }
}

/// Checks a document and builds the object (without meshes; see
/// [`read_parts_json`] for loading them too). Errors name the field.
pub fn from_file(file: &PartsFile, path: &Path) -> Result<ArticulatedObject> {
    let bad = |field: String, msg: String| Error::field(path, field, msg);
    if file.format != FORMAT {
        return Err(bad(
            "format".into(),
            format!("expected \"{FORMAT}\", got \"{}\"", file.format),
        ));
    }
    if !(file.radius.is_finite() && file.radius > 0.0) {
        return Err(bad(
            "radius".into(),
            format!("must be a positive number, got {}", file.radius),
        ));
    }
    if file.parts.is_empty() {
        return Err(bad("parts".into(), "an object needs at least one part (the base)".into()));
    }
    let state_count = file.parts[0].values.len();
    let mut parts = Vec::with_capacity(file.parts.len());
    for (i, e) in file.parts.iter().enumerate() {
        let f = |name: &str| format!("parts[{i}].{name}");
        if e.index != i {
            return Err(bad(
                f("index"),
                format!("must be {i} (parts are listed in order), got {}", e.index),
            ));
        }
        let finite3 = |v: &[f64; 3], name: &str| -> Result<Vec3> {
            if v.iter().all(|x| x.is_finite()) {
                Ok(Vec3::from(*v))
            } else {
                Err(bad(f(name), "not a finite number".into()))
            }
        };
        let center = finite3(&e.bbox.center, "bbox.center")?;
        let size = finite3(&e.bbox.size, "bbox.size")?;
        if size.iter().any(|&s| s <= 0.0) {
            return Err(bad(
                f("bbox.size"),
                format!("side lengths must be positive, got {:?}", e.bbox.size),
            ));
        }
        if e.values.len() != state_count {
            return Err(bad(
                f("values"),
                format!(
                    "has {} entries, but parts[0].values has {state_count} (one per state)",
                    e.values.len()
                ),
            ));
        }
        if e.values.iter().any(|v| !v.is_finite()) {
            return Err(bad(f("values"), "not a finite number".into()));
        }
        let joint = match (i, e.motion) {
            (0, Motion::Static) => None,
            (0, m) => {
                return Err(bad(
                    f("motion"),
                    format!("part 0 is the base and must be \"static\", got \"{}\"", m.as_str()),
                ))
            }
            // Only the pre-training objects (category "static") have static
            // parts beyond the base; conventions::convention_violations flags
            // them anywhere else.
            (_, Motion::Static) => {
                if e.values.iter().any(|&v| v != 0.0) {
                    return Err(bad(f("values"), "a static part's values must all be 0".into()));
                }
                None
            }
            (_, m) => {
                let kind =
                    if m == Motion::Prismatic { JointKind::Prismatic } else { JointKind::Revolute };
                let axis = finite3(
                    e.axis
                        .as_ref()
                        .ok_or_else(|| bad(f("axis"), "required for a movable part".into()))?,
                    "axis",
                )?;
                if axis.norm() < 1e-9 {
                    return Err(bad(f("axis"), "must not be zero".into()));
                }
                let pivot = match (&e.pivot, kind) {
                    (Some(p), _) => finite3(p, "pivot")?,
                    (None, JointKind::Prismatic) => center,
                    (None, JointKind::Revolute) => {
                        return Err(bad(f("pivot"), "required for a revolute part".into()))
                    }
                };
                let limits = match e.limits {
                    Some(l) if l.iter().all(|v| v.is_finite()) && l[0] <= l[1] => l,
                    Some(l) => {
                        return Err(bad(
                            f("limits"),
                            format!("must be finite [lower, upper] with lower <= upper, got {l:?}"),
                        ))
                    }
                    // FORMATS.md: a prediction's limits, where the model gives none.
                    None => [
                        e.values.iter().copied().fold(0.0, f64::min),
                        e.values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ],
                };
                Some(Joint { kind, axis: UnitVec3::new_normalize(axis), pivot, limits })
            }
        };
        parts.push(Part {
            name: e.name.clone(),
            bbox: Aabb { center, size },
            joint,
            values: e.values.clone(),
            mesh: None,
        });
    }
    let capture_from_object = file
        .capture_from_object
        .map(|e| e.to_similarity().map_err(|m| Error::field(path, "capture_from_object", m)))
        .transpose()?;
    Ok(ArticulatedObject {
        radius: file.radius,
        category: file.category.clone(),
        parts,
        capture_from_object,
    })
}

/// Reads `parts.json`; with `load_meshes`, each part's `mesh` (relative to the
/// file's folder) is read too.
pub fn read_parts_json(path: &Path, load_meshes: bool) -> Result<ArticulatedObject> {
    let file: PartsFile = read_json_fields(path)?;
    let mut obj = from_file(&file, path)?;
    if load_meshes {
        let root = path.parent().unwrap_or(Path::new("."));
        for (part, entry) in obj.parts.iter_mut().zip(&file.parts) {
            if let Some(rel) = &entry.mesh {
                part.mesh = Some(super::obj::read_obj(&root.join(rel))?);
            }
        }
    }
    Ok(obj)
}

/// Writes `parts.json` atomically (pretty-printed).
pub fn write_parts_json(obj: &ArticulatedObject, path: &Path) -> Result<()> {
    obj.validate().map_err(Error::Invalid)?;
    let text = serde_json::to_string_pretty(&to_file(obj))
        .map_err(|source| Error::Json { path: path.to_path_buf(), source })?;
    crate::atomic::write_file(path, text.as_bytes())
}
