//! Readers and writers for every file of FORMATS.md. Readers parse into typed
//! values at the edge ("parse, don't validate") and name the file and field of
//! whatever is wrong; writers never leave partial output.

pub mod capture;
pub mod colmap;
pub mod glb;
pub mod import;
pub mod nerfstudio;
pub mod obj;
pub mod parts_json;
pub mod urdf;

use crate::{atomic::AtomicDir, ArticulatedObject, Error, Result};
use std::path::Path;

/// Replaces the bare tokens `NaN`, `Infinity` and `-Infinity` (which Python's
/// `json` writes, but JSON does not allow) outside strings with the string
/// `"NaN"`, so that a file holding them fails on the field that holds them
/// rather than on a line and column.
fn quote_non_finite_tokens(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_string = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_string {
            out.push(c);
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
            rest = &rest[c.len_utf8()..];
            continue;
        }
        if c == '"' {
            in_string = true;
        }
        let token = ["-Infinity", "Infinity", "NaN"].into_iter().find(|t| rest.starts_with(t));
        match token {
            Some(t) => {
                out.push_str("\"NaN\"");
                rest = &rest[t.len()..];
            }
            None => {
                out.push(c);
                rest = &rest[c.len_utf8()..];
            }
        }
    }
    out
}

/// Reads a JSON file into `T`; a value of the wrong shape becomes an
/// [`Error::Field`] naming its path inside the document.
pub(crate) fn read_json_fields<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = crate::error::read_file(path)?;
    let text = String::from_utf8_lossy(&bytes);
    let text = quote_non_finite_tokens(&text);
    let de = &mut serde_json::Deserializer::from_str(&text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_data() {
            let msg = inner.to_string();
            let msg = if msg.contains("\"NaN\"") { "not a finite number".to_string() } else { msg };
            Error::field(path, field, msg)
        } else {
            Error::Json { path: path.to_path_buf(), source: inner }
        }
    })
}

/// Writes a whole reconstruction-style folder for `obj` atomically:
/// `parts.json`, `object.urdf`, `meshes/part_K.obj` (+ `.mtl`, + texture) and
/// `object.glb`, as FORMATS.md describes. Parts without a mesh get their box.
pub fn write_object_folder(obj: &ArticulatedObject, out: &Path, robot_name: &str) -> Result<()> {
    let dir = AtomicDir::create(out)?;
    write_object_files(obj, dir.path(), robot_name)?;
    dir.commit()?;
    Ok(())
}

/// Writes the files of [`write_object_folder`] into an existing folder (for
/// callers that assemble a larger atomic folder themselves).
pub fn write_object_files(obj: &ArticulatedObject, dir: &Path, robot_name: &str) -> Result<()> {
    let meshes: Vec<crate::TriMesh> = obj
        .parts
        .iter()
        .map(|p| p.mesh.clone().unwrap_or_else(|| crate::TriMesh::cuboid(&p.bbox, [0.7, 0.7, 0.7])))
        .collect();
    write_object_files_with_meshes(obj, &meshes, &meshes, dir, robot_name)
}

/// [`write_object_files`] with one mesh per part for the OBJ files and
/// another for the GLB (a reconstruction writes a baked texture for OBJ/MTL,
/// which MuJoCo shows, and vertex colours in the GLB).
pub fn write_object_files_with_meshes(
    obj: &ArticulatedObject,
    obj_meshes: &[crate::TriMesh],
    glb_meshes: &[crate::TriMesh],
    dir: &Path,
    robot_name: &str,
) -> Result<()> {
    obj.validate().map_err(Error::Invalid)?;
    if obj_meshes.len() != obj.parts.len() || glb_meshes.len() != obj.parts.len() {
        return Err(Error::Invalid(format!(
            "{} parts but {} / {} meshes",
            obj.parts.len(),
            obj_meshes.len(),
            glb_meshes.len()
        )));
    }
    let mesh_dir = dir.join("meshes");
    std::fs::create_dir_all(&mesh_dir).map_err(|e| Error::io(&mesh_dir, e))?;
    for (k, m) in obj_meshes.iter().enumerate() {
        obj::write_obj(m, &mesh_dir, &format!("part_{k}"))?;
    }
    parts_json::write_parts_json(obj, &dir.join("parts.json"))?;
    urdf::write_urdf(obj, &dir.join("object.urdf"), robot_name)?;
    glb::write_glb(obj, glb_meshes, &dir.join("object.glb"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_tokens_are_quoted_outside_strings_only() {
        let s = r#"{"a": NaN, "b": [-Infinity, 1], "c": "NaN \" Infinity"}"#;
        assert_eq!(
            quote_non_finite_tokens(s),
            r#"{"a": "NaN", "b": ["NaN", 1], "c": "NaN \" Infinity"}"#
        );
    }
}
