//! Writing a reconstruction folder ([`write_reconstruction`]): parts.json,
//! object.urdf, meshes/, object.glb (through `art_core::formats`),
//! `field.safetensors` ([`FieldFile`]), `mesh_report.json` ([`MeshReport`]),
//! `scores.json` and `timings.json`, all committed at once.

use crate::field::{FieldFile, FIELD_CONFIG_KEY};
use crate::{ReconError, Reconstruction, Timings, Weights};
use art_core::atomic::AtomicDir;
use art_core::formats::write_object_files_with_meshes;
use art_core::TriMesh;
use art_mesh::{box_mesh, edge_report};
use burn::module::Param;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// `mesh_report.json`: per part, what its mesh is made of and whether it is
/// closed, counted on the indexed mesh (the OBJ's baked texture gives every
/// triangle its own vertices; merged by position they are this mesh again),
/// so that outside checks know which meshes must read as volumes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshReport {
    pub format: &'static str,
    pub parts: Vec<PartMeshReport>,
}

/// One part's entry of [`MeshReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartMeshReport {
    pub index: usize,
    /// As in parts.json.
    pub mesh: String,
    pub vertices: usize,
    pub triangles: usize,
    /// Edges of one triangle (an open border), of more than two, and of two
    /// that traverse it the same way (`art_mesh::EdgeReport`).
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
    pub inconsistent_edges: usize,
    /// No boundary, non-manifold or inconsistent edge: a closed, oriented
    /// surface (marching cubes closes parts at their box, so this is the
    /// rule; clean-up that drops a zero-area triangle can open one).
    pub closed: bool,
    /// The extraction was empty or flat and the part's box stands in.
    pub box_fallback: bool,
    /// Marching-cubes cells along the box's longest side (0 for a box).
    pub cells: usize,
}

/// The [`MeshReport`] of a reconstruction.
pub fn mesh_report(rec: &Reconstruction) -> MeshReport {
    let parts = rec
        .object
        .parts
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mesh = p.mesh.clone().unwrap_or_else(|| box_mesh(&p.bbox));
            let e = edge_report(&mesh);
            let prof = rec.mesh_profile.get(k).copied().unwrap_or_default();
            PartMeshReport {
                index: k,
                mesh: format!("meshes/part_{k}.obj"),
                vertices: e.vertices,
                triangles: e.triangles,
                boundary_edges: e.boundary_edges,
                non_manifold_edges: e.non_manifold_edges,
                inconsistent_edges: e.inconsistent_edges,
                closed: e.is_closed_oriented(),
                box_fallback: prof.box_fallback || p.mesh.is_none(),
                cells: if prof.box_fallback { 0 } else { prof.cells },
            }
        })
        .collect();
    MeshReport { format: "art-mesh-report/1", parts }
}

/// `field.safetensors`: the parts' planes and boxes with the field decoder
/// (its config in the metadata), in the object frame.
fn write_field(rec: &Reconstruction, weights: &Weights, dir: &Path) -> Result<(), ReconError> {
    let field = FieldFile {
        planes: Param::from_tensor(rec.planes.clone()),
        center: Param::from_tensor(rec.center.clone()),
        size: Param::from_tensor(rec.size.clone()),
        decoder: rec.decoder.clone().unwrap_or_else(|| weights.decoder.clone()),
    };
    let fpath = dir.join("field.safetensors");
    let cfg = serde_json::to_string(&field.decoder.config)
        .map_err(|e| ReconError::Input(e.to_string()))?;
    let mut store =
        SafetensorsStore::from_file(&fpath).metadata(FIELD_CONFIG_KEY, cfg).overwrite(true);
    field
        .save_into(&mut store)
        .map_err(|e| ReconError::Weights { path: fpath.clone(), message: e.to_string() })?;
    Ok(())
}

/// Writes the reconstruction folder atomically: parts.json, object.urdf,
/// meshes/ (OBJ + MTL + baked texture), object.glb (vertex colours, joint
/// animation), field.safetensors (not when the object was carried into the
/// capture's frame: the field stays in the object frame), mesh_report.json
/// ([`MeshReport`]), timings.json. Returns the final timings.
pub fn write_reconstruction(
    rec: &Reconstruction,
    weights: &Weights,
    out: &Path,
    started: Instant,
) -> Result<Timings, ReconError> {
    let t0 = Instant::now();
    let dir = AtomicDir::create(out)?;
    let glb: Vec<TriMesh> = rec
        .object
        .parts
        .iter()
        .map(|p| p.mesh.clone().unwrap_or_else(|| box_mesh(&p.bbox)))
        .collect();
    write_object_files_with_meshes(&rec.object, &rec.textured, &glb, dir.path(), "reconstruction")?;
    if !rec.in_capture_frame {
        write_field(rec, weights, dir.path())?;
    }
    let rpath = dir.path().join("mesh_report.json");
    let text = serde_json::to_string_pretty(&mesh_report(rec))
        .map_err(|e| ReconError::Input(e.to_string()))?;
    std::fs::write(&rpath, text).map_err(|e| art_core::Error::io(&rpath, e))?;
    let spath = dir.path().join("scores.json");
    let scores = serde_json::json!({ "format": "art-scores/1", "existence": rec.existence });
    let text =
        serde_json::to_string_pretty(&scores).map_err(|e| ReconError::Input(e.to_string()))?;
    std::fs::write(&spath, text).map_err(|e| art_core::Error::io(&spath, e))?;
    if let Some(report) = &rec.refine {
        let path = dir.path().join("refine.json");
        let text =
            serde_json::to_string_pretty(report).map_err(|e| ReconError::Input(e.to_string()))?;
        std::fs::write(&path, text).map_err(|e| art_core::Error::io(&path, e))?;
    }
    let mut timings = rec.timings;
    timings.export = t0.elapsed().as_secs_f64();
    timings.total = started.elapsed().as_secs_f64();
    let tpath = dir.path().join("timings.json");
    let text =
        serde_json::to_string_pretty(&timings).map_err(|e| ReconError::Input(e.to_string()))?;
    std::fs::write(&tpath, text).map_err(|e| art_core::Error::io(&tpath, e))?;
    dir.commit()?;
    Ok(timings)
}
