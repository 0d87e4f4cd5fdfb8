//! `art-recon`: reconstruction — a capture folder in, a simulation-ready
//! articulated object out (paper, "Inference details" and "Export into
//! simulator"): read and check the capture, preprocess every view (mask crop,
//! square, resize), one forward pass, articulation to physical values,
//! marching cubes of every part's SDF inside its box with colours from the
//! RGB field (evaluated on the host, [`host_field`]), and the files of
//! FORMATS.md written atomically (plus `mesh_report.json`, [`MeshReport`]).
//!
//! And back: [`load_field`] reads a reconstruction's `field.safetensors`,
//! [`field_parts`] poses it like its `parts.json`, and [`render_field`]
//! volume-renders it with `art-render` (`art render --field`).

pub mod host_field;

use art_core::atomic::AtomicDir;
use art_core::formats::capture::Capture;
use art_core::formats::write_object_files_with_meshes;
use art_core::kinematics::{normalised_from_physical, physical_from_normalised};
use art_core::{Aabb, ArticulatedObject, Joint, JointKind, Part, TriMesh, UnitVec3, Vec3};
use art_data::preprocess::{frame_mask, prepare_view};
use art_mesh::{
    bake_texture, box_mesh, colorize, edge_report, extract_mesh, is_degenerate, CleanOptions,
    MarchingCubesOptions,
};
use art_model::{ArtModel, Articulation, ModelConfig, View};
use art_render::{FieldConfig, FieldDecoder};
use burn::module::{Module, Param};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
use host_field::HostField;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Errors of reconstruction; each names what to fix.
#[derive(Debug, thiserror::Error)]
pub enum ReconError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error(transparent)]
    Model(#[from] art_model::ModelError),
    #[error(transparent)]
    Mesh(#[from] art_mesh::MeshError),
    #[error("{path}: {message}")]
    Weights { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
}

/// How many parts to reconstruct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartCount {
    /// The given count (the base included).
    Fixed(usize),
    /// The capture's `part_count`, or else the existence head's estimate.
    FromCapture,
    /// The existence head's estimate (beyond the paper).
    Auto,
}

/// Options of [`reconstruct`].
#[derive(Debug, Clone)]
pub struct ReconOptions {
    pub parts: PartCount,
    /// Marching-cubes cells along each part box's longest side.
    pub mesh_res: usize,
    /// Texture size of the baked OBJ textures.
    pub texture_size: u32,
    /// Most triangles per part: above it the part is extracted again at a
    /// coarser resolution (halving the cells), so a noisy field cannot make
    /// meshes of millions of triangles.
    pub max_triangles: usize,
    /// Told how far the long stages are (reading the frames, meshing the
    /// parts), for a progress bar.
    pub progress: Progress,
}

/// A progress hook of [`reconstruct`]: called with the stage's name, the
/// items done and the items in all, after each frame read and part meshed.
#[derive(Clone, Default)]
pub struct Progress(Option<std::sync::Arc<ProgressFn>>);

/// The function behind a [`Progress`]: `(stage, done, all)`.
pub type ProgressFn = dyn Fn(&str, usize, usize) + Send + Sync;

impl Progress {
    pub fn new(f: impl Fn(&str, usize, usize) + Send + Sync + 'static) -> Self {
        Progress(Some(std::sync::Arc::new(f)))
    }

    fn report(&self, stage: &str, done: usize, all: usize) {
        if let Some(f) = &self.0 {
            f(stage, done, all);
        }
    }
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() { "Progress(hook)" } else { "Progress(none)" })
    }
}

impl Default for ReconOptions {
    fn default() -> Self {
        ReconOptions {
            parts: PartCount::FromCapture,
            mesh_res: 96,
            texture_size: 512,
            max_triangles: 40_000,
            progress: Progress::default(),
        }
    }
}

/// Trained weights: the network and the field decoder.
#[derive(Debug)]
pub struct Weights {
    pub model: ArtModel,
    pub decoder: FieldDecoder,
}

/// Loads a weights folder: `model.safetensors` (+ `model.json`) and
/// `decoder.safetensors` (+ `decoder.json`), as `art train` writes them in
/// `RUN/checkpoint/`.
pub fn load_weights(dir: &Path, device: &Device) -> Result<Weights, ReconError> {
    let bad = |p: &Path, m: String| ReconError::Weights { path: p.to_path_buf(), message: m };
    if !dir.is_dir() {
        return Err(bad(dir, "weights folder does not exist (expected model.safetensors and decoder.safetensors in it)".into()));
    }
    let model = art_model::checkpoint::load(&dir.join("model.safetensors"), None, device)?;
    let dec_json = dir.join("decoder.json");
    let text = std::fs::read_to_string(&dec_json).map_err(|e| bad(&dec_json, e.to_string()))?;
    let field: FieldConfig =
        serde_json::from_str(&text).map_err(|e| bad(&dec_json, e.to_string()))?;
    if field.plane_channels != model.config.plane_channels {
        return Err(bad(
            &dec_json,
            format!(
                "decoder expects {} plane channels, the model makes {}",
                field.plane_channels, model.config.plane_channels
            ),
        ));
    }
    let mut decoder = field.init(device);
    art_model::checkpoint::load_module(&mut decoder, &dir.join("decoder.safetensors"))?;
    Ok(Weights { model, decoder })
}

/// Seconds per stage (`timings.json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    pub read: f64,
    pub preprocess: f64,
    pub forward: f64,
    pub mesh: f64,
    pub export: f64,
    pub total: f64,
}

/// Where the meshing stage of one part went (for benchmarks; not written).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PartMeshProfile {
    /// Marching-cubes runs (more than one when a mesh had too many
    /// triangles and was extracted again at half the cells).
    pub extractions: usize,
    /// Cells along the longest side of the kept extraction.
    pub cells: usize,
    /// SDF queries of all extractions.
    pub sdf_queries: usize,
    /// Seconds in the SDF closure (field queries) of all extractions.
    pub sdf_s: f64,
    /// Seconds of all extractions (field queries, marching cubes, clean-up).
    pub extract_s: f64,
    /// Seconds of colouring (colour queries) and of texture baking.
    pub color_s: f64,
    pub bake_s: f64,
    /// Triangles of the final mesh.
    pub triangles: usize,
    /// The extraction was empty or flat and the part's box stands in.
    pub box_fallback: bool,
}

/// A reconstruction in memory.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Parts with meshes (vertex colours), values per input state.
    pub object: ArticulatedObject,
    /// The same meshes with baked textures (for OBJ/MTL).
    pub textured: Vec<TriMesh>,
    /// Hexa-planes `[P, 6, C, R, R]` and boxes, for `field.safetensors`.
    pub planes: Tensor<5>,
    pub center: Tensor<2>,
    pub size: Tensor<2>,
    pub timings: Timings,
    /// Warnings to show the user (e.g. masks estimated from the background).
    pub warnings: Vec<String>,
    /// Per part, where the meshing time went.
    pub mesh_profile: Vec<PartMeshProfile>,
    /// Per part, the existence head's probability (`scores.json`; beyond
    /// the paper, which takes the part count as given).
    pub existence: Vec<f64>,
}

fn rows(t: &Tensor<2>) -> Vec<Vec<f64>> {
    let [n, m] = t.dims();
    let v: Vec<f32> = t.clone().into_data().iter::<f32>().collect();
    (0..n).map(|i| (0..m).map(|j| v[i * m + j] as f64).collect()).collect()
}

/// Turns the network's outputs into an articulated object (no meshes yet):
/// motion type by argmax, values `2π·S` / `2r·S`, prismatic pivot at the box
/// centre, limits `[min(0, values), max(values)]` (FORMATS.md), or, where
/// the model has the limit output (beyond the paper), `[min(0, values),
/// max(values ∪ {U_phys})]` with `U_phys = 2π·U` / `2r·U`, so the range
/// always covers the observed states.
pub fn object_from_output(
    out: &Articulation,
    cfg: &ModelConfig,
    states: usize,
) -> ArticulatedObject {
    let (c, s, ax, pv, dy, ml) = (
        rows(&out.center),
        rows(&out.size),
        rows(&out.axis),
        rows(&out.pivot),
        rows(&out.dynamics),
        rows(&out.motion_logits),
    );
    let upper = out.limit.as_ref().map(rows);
    let v3 = |r: &[f64]| Vec3::new(r[0], r[1], r[2]);
    let parts = (0..c.len())
        .map(|k| {
            let bbox = Aabb { center: v3(&c[k]), size: v3(&s[k]).map(|x| x.max(1e-4)) };
            if k == 0 {
                return Part {
                    name: "base".into(),
                    bbox,
                    joint: None,
                    values: vec![0.0; states],
                    mesh: None,
                };
            }
            let kind = if ml[k][1] > ml[k][0] { JointKind::Revolute } else { JointKind::Prismatic };
            let values: Vec<f64> =
                (0..states).map(|t| physical_from_normalised(kind, dy[k][t], cfg.radius)).collect();
            let axis = v3(&ax[k]);
            let axis = if axis.norm() > 1e-9 {
                UnitVec3::new_normalize(axis)
            } else {
                UnitVec3::new_normalize(Vec3::z())
            };
            let pivot = if kind == JointKind::Prismatic { bbox.center } else { v3(&pv[k]) };
            let lo = values.iter().copied().fold(0.0, f64::min);
            let observed = values.iter().copied().fold(0.0, f64::max);
            let hi = match &upper {
                Some(u) => observed.max(physical_from_normalised(kind, u[k][0], cfg.radius)),
                None => observed,
            };
            Part {
                name: format!("part_{k}"),
                bbox,
                joint: Some(Joint { kind, axis, pivot, limits: [lo, hi] }),
                values,
                mesh: None,
            }
        })
        .collect();
    ArticulatedObject { radius: cfg.radius, category: None, parts }
}

/// Longest image side kept when reading a capture: larger images are
/// shrunk as they are read (the network sees a crop of the object resized to
/// its input size, far below this).
pub const READ_MAX_SIDE: u32 = 1024;
/// The object must cover at least this many pixels of every input image…
pub const MIN_OBJECT_PIXELS: f64 = 16.0;
/// …and at least this fraction of it; less is an empty or failed mask.
pub const MIN_OBJECT_FRACTION: f64 = 1e-4;

/// Reconstructs the capture at `capture_dir` with `weights`.
pub fn reconstruct(
    capture_dir: &Path,
    weights: &Weights,
    opts: &ReconOptions,
) -> Result<Reconstruction, ReconError> {
    let start = Instant::now();
    let cfg = &weights.model.config;
    let cap = Capture::read(capture_dir)?;
    let json = capture_dir.join("transforms.json");
    let (w0, h0) = (cap.frames[0].camera.intrinsics.width, cap.frames[0].camera.intrinsics.height);
    if let Some(i) = cap
        .frames
        .iter()
        .position(|f| (f.camera.intrinsics.width, f.camera.intrinsics.height) != (w0, h0))
    {
        return Err(art_core::Error::field(
            &json,
            format!("frames[{i}].w"),
            format!(
                "frames have mixed sizes ({w0}×{h0} and {}×{})",
                cap.frames[i].camera.intrinsics.width, cap.frames[i].camera.intrinsics.height
            ),
        )
        .into());
    }
    if cap.state_count != cfg.states {
        return Err(art_core::Error::field(
            &json,
            "frames[].state",
            format!(
                "the capture has {} states, the model was trained for {}",
                cap.state_count, cfg.states
            ),
        )
        .into());
    }
    let mut images = Vec::with_capacity(cap.frames.len());
    let mut warnings = vec![];
    for i in 0..cap.frames.len() {
        let (img, camera) = cap.load_image_at_most(i, READ_MAX_SIDE)?;
        let (mask, estimated) = frame_mask(&img, cap.background);
        if estimated && warnings.is_empty() {
            warnings.push(format!(
                "{}: no masks (neither masks/ nor alpha); segmenting against the background colour",
                capture_dir.display()
            ));
        }
        let covered = mask.iter().filter(|&&m| m > 0.5).count() as f64;
        let area = covered / mask.len().max(1) as f64;
        if covered < MIN_OBJECT_PIXELS || area < MIN_OBJECT_FRACTION {
            let frame = &cap.frames[i];
            let source = frame.mask.as_ref().unwrap_or(&frame.image);
            return Err(art_core::Error::field(
                &json,
                format!("frames[{i}]"),
                format!(
                    "the object covers {:.2}% of {} ({}×{} px{}); there is nothing to reconstruct \
                     (at least {MIN_OBJECT_PIXELS} px and {}% are needed)",
                    100.0 * area,
                    source.display(),
                    img.width,
                    img.height,
                    if estimated { ", mask estimated against the background colour" } else { "" },
                    100.0 * MIN_OBJECT_FRACTION
                ),
            )
            .into());
        }
        images.push((img, camera));
        opts.progress.report("reading frames", i + 1, cap.frames.len());
    }
    let t_read = start.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let views: Vec<View> = images
        .iter()
        .zip(&cap.frames)
        .map(|((img, camera), f)| {
            let p = prepare_view(img, camera, cap.background, cfg.image_size);
            View { rgb: p.rgb, camera: p.camera, state: f.state }
        })
        .collect();
    let t_pre = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let parts = match opts.parts {
        PartCount::Fixed(n) => n,
        PartCount::FromCapture if cap.part_count.is_some() => cap.part_count.unwrap_or(1),
        _ => {
            let all = weights.model.forward(&views, cfg.slots)?;
            let e: Vec<f32> = all.articulation.existence.into_data().iter::<f32>().collect();
            1 + e.iter().skip(1).filter(|&&z| z > 0.0).count()
        }
    };
    if parts == 0 || parts > cfg.slots {
        return Err(ReconError::Input(format!(
            "--parts {parts}: the model has {} part slots (1..={})",
            cfg.slots, cfg.slots
        )));
    }
    let out = weights.model.forward(&views, parts)?;
    let t_fwd = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut object = object_from_output(&out.articulation, cfg, cap.state_count);
    let mut textured = Vec::with_capacity(parts);
    let mut mesh_profile = Vec::with_capacity(parts);
    for k in 0..parts {
        let mut prof = PartMeshProfile::default();
        // the part's field on the host: the same values as
        // `weights.decoder.query`, several times cheaper per point
        let field = HostField::new(
            &weights.decoder,
            &out.planes,
            &out.articulation.center,
            &out.articulation.size,
            k,
        );
        let bbox = object.parts[k].bbox;
        let (mut sdf_s, mut sdf_queries) = (0.0, 0usize);
        let mut sdf = |pts: &[[f32; 3]]| -> Vec<f32> {
            let t = Instant::now();
            let v = field.sdf(pts);
            sdf_s += t.elapsed().as_secs_f64();
            sdf_queries += pts.len();
            v
        };
        let mut cells = opts.mesh_res;
        let t_extract = Instant::now();
        let mut mesh = loop {
            let mc = MarchingCubesOptions { cells, ..Default::default() };
            let extraction = extract_mesh(&mut sdf, &bbox, &mc, &CleanOptions::default())?;
            prof.extractions += 1;
            if extraction.mesh.triangles.len() <= opts.max_triangles || cells <= 16 {
                break extraction.mesh;
            }
            cells /= 2;
        };
        prof.extract_s = t_extract.elapsed().as_secs_f64();
        prof.cells = cells;
        (prof.sdf_s, prof.sdf_queries) = (sdf_s, sdf_queries);
        if is_degenerate(&mesh) {
            // Never write a flat or empty mesh (MuJoCo rejects them): the box.
            mesh = box_mesh(&bbox);
            prof.box_fallback = true;
        }
        let mut color = |pts: &[[f32; 3]]| field.rgb(pts);
        let t = Instant::now();
        colorize(&mut mesh, &mut color)?;
        prof.color_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        textured.push(bake_texture(&mesh, opts.texture_size));
        prof.bake_s = t.elapsed().as_secs_f64();
        prof.triangles = mesh.triangles.len();
        object.parts[k].mesh = Some(mesh);
        mesh_profile.push(prof);
        opts.progress.report("meshing parts", k + 1, parts);
    }
    let t_mesh = t0.elapsed().as_secs_f64();
    let existence: Vec<f64> = out
        .articulation
        .existence
        .clone()
        .into_data()
        .iter::<f32>()
        .take(parts)
        .map(|z| 1.0 / (1.0 + (-z as f64).exp()))
        .collect();
    Ok(Reconstruction {
        object,
        textured,
        planes: out.planes,
        center: out.articulation.center,
        size: out.articulation.size,
        timings: Timings {
            read: t_read,
            preprocess: t_pre,
            forward: t_fwd,
            mesh: t_mesh,
            export: 0.0,
            total: 0.0,
        },
        warnings,
        mesh_profile,
        existence,
    })
}

/// The per-part fields as one module, so burn-store writes them with the
/// decoder into `field.safetensors` (names `planes`, `center`, `size`,
/// `decoder.*`; the decoder config in the metadata).
#[derive(Module, Debug)]
pub struct FieldFile {
    pub planes: Param<Tensor<5>>,
    pub center: Param<Tensor<2>>,
    pub size: Param<Tensor<2>>,
    pub decoder: FieldDecoder,
}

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

/// Writes the reconstruction folder atomically: parts.json, object.urdf,
/// meshes/ (OBJ + MTL + baked texture), object.glb (vertex colours, joint
/// animation), field.safetensors, mesh_report.json ([`MeshReport`]),
/// timings.json. Returns the final timings.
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
    let field = FieldFile {
        planes: Param::from_tensor(rec.planes.clone()),
        center: Param::from_tensor(rec.center.clone()),
        size: Param::from_tensor(rec.size.clone()),
        decoder: weights.decoder.clone(),
    };
    let fpath = dir.path().join("field.safetensors");
    let cfg = serde_json::to_string(&weights.decoder.config)
        .map_err(|e| ReconError::Input(e.to_string()))?;
    let mut store =
        SafetensorsStore::from_file(&fpath).metadata(FIELD_CONFIG_KEY, cfg).overwrite(true);
    field
        .save_into(&mut store)
        .map_err(|e| ReconError::Weights { path: fpath.clone(), message: e.to_string() })?;
    let rpath = dir.path().join("mesh_report.json");
    let text = serde_json::to_string_pretty(&mesh_report(rec))
        .map_err(|e| ReconError::Input(e.to_string()))?;
    std::fs::write(&rpath, text).map_err(|e| art_core::Error::io(&rpath, e))?;
    let spath = dir.path().join("scores.json");
    let scores = serde_json::json!({ "format": "art-scores/1", "existence": rec.existence });
    let text =
        serde_json::to_string_pretty(&scores).map_err(|e| ReconError::Input(e.to_string()))?;
    std::fs::write(&spath, text).map_err(|e| art_core::Error::io(&spath, e))?;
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

/// The metadata key of `field.safetensors` that holds the decoder's
/// [`FieldConfig`] as JSON.
pub const FIELD_CONFIG_KEY: &str = "art_field_config";

/// What [`safetensors_header`] reads: the metadata and every tensor's name
/// and shape.
type Header = (serde_json::Map<String, serde_json::Value>, Vec<(String, Vec<usize>)>);

/// The JSON header of a safetensors file: `(metadata, tensor name → shape)`.
fn safetensors_header(path: &Path) -> Result<Header, ReconError> {
    use std::io::Read;
    let bad = |m: String| ReconError::Weights { path: path.to_path_buf(), message: m };
    let mut file = std::fs::File::open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            bad("file does not exist (write it with `art reconstruct`)".into())
        } else {
            ReconError::Core(art_core::Error::io(path, e))
        }
    })?;
    let file_len = file.metadata().map_err(|e| art_core::Error::io(path, e))?.len();
    let corrupt = |why: &str| bad(format!("not a safetensors file ({why})"));
    let mut len = [0u8; 8];
    file.read_exact(&mut len).map_err(|_| corrupt("shorter than its header"))?;
    let len = u64::from_le_bytes(len);
    if len > file_len.saturating_sub(8) || len > 100_000_000 {
        return Err(corrupt("header length beyond the end of the file"));
    }
    let mut header = vec![0u8; len as usize];
    file.read_exact(&mut header).map_err(|_| corrupt("truncated header"))?;
    let serde_json::Value::Object(mut map) =
        serde_json::from_slice(&header).map_err(|_| corrupt("header is not JSON"))?
    else {
        return Err(corrupt("header is not a JSON object"));
    };
    let meta = match map.remove("__metadata__") {
        Some(serde_json::Value::Object(m)) => m,
        _ => serde_json::Map::new(),
    };
    let shapes = map
        .into_iter()
        .map(|(name, v)| {
            let shape = v["shape"]
                .as_array()
                .and_then(|s| s.iter().map(|d| d.as_u64().map(|d| d as usize)).collect())
                .ok_or_else(|| corrupt(&format!("tensor `{name}` has no shape")))?;
            Ok((name, shape))
        })
        .collect::<Result<_, ReconError>>()?;
    Ok((meta, shapes))
}

/// Reads a reconstruction's `field.safetensors` (as [`write_reconstruction`]
/// writes it): the hexa-planes `[P, 6, C, R, R]`, the boxes `[P, 3]` the
/// fields are normalised by, and the decoder, whose configuration is the
/// JSON under [`FIELD_CONFIG_KEY`] in the file's metadata. A missing,
/// truncated or foreign file is an error naming it.
pub fn load_field(path: &Path, device: &Device) -> Result<FieldFile, ReconError> {
    let bad = |m: String| ReconError::Weights { path: path.to_path_buf(), message: m };
    let (meta, shapes) = safetensors_header(path)?;
    let config = meta.get(FIELD_CONFIG_KEY).and_then(|v| v.as_str()).ok_or_else(|| {
        bad(format!(
            "no `{FIELD_CONFIG_KEY}` in the metadata: not a field written by `art reconstruct`"
        ))
    })?;
    let config: FieldConfig = serde_json::from_str(config)
        .map_err(|e| bad(format!("metadata `{FIELD_CONFIG_KEY}`: {e}")))?;
    let shape = |name: &str| {
        shapes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s.clone())
            .ok_or_else(|| bad(format!("no tensor `{name}`")))
    };
    let planes = shape("planes")?;
    let p = planes.first().copied().unwrap_or(0);
    if planes.len() != 5 || p == 0 || planes[1] != 6 || planes[3] < 2 || planes[4] < 2 {
        return Err(bad(format!("planes of shape {planes:?}, expected [P, 6, C, R, R]")));
    }
    if planes[2] != config.plane_channels {
        return Err(bad(format!(
            "planes have {} channels, the decoder in the metadata expects {}",
            planes[2], config.plane_channels
        )));
    }
    for name in ["center", "size"] {
        let s = shape(name)?;
        if s != [p, 3] {
            return Err(bad(format!("{name} of shape {s:?}, expected [{p}, 3]")));
        }
    }
    let dims: [usize; 5] = std::array::from_fn(|k| planes[k]);
    let mut field = FieldFile {
        planes: Param::from_tensor(Tensor::zeros(dims, device)),
        center: Param::from_tensor(Tensor::zeros([p, 3], device)),
        size: Param::from_tensor(Tensor::zeros([p, 3], device)),
        decoder: config.init(device),
    };
    let mut store = SafetensorsStore::from_file(path).allow_partial(false);
    let r = field.load_from(&mut store).map_err(|e| {
        bad(format!(
            "corrupt or incompatible field: {}",
            art_model::checkpoint::first_line(&e.to_string())
        ))
    })?;
    if !r.errors.is_empty() || !r.missing.is_empty() {
        return Err(bad(format!(
            "tensors do not fit the field ({} errors, {} missing: {:?})",
            r.errors.len(),
            r.missing.len(),
            r.missing.iter().take(3).collect::<Vec<_>>()
        )));
    }
    Ok(field)
}

/// Settings of [`render_field`].
#[derive(Debug, Clone)]
pub struct FieldRenderOptions {
    /// Samples per part per ray (default 64: against 128, half the colour
    /// error of 32, at twice its cost).
    pub samples_per_part: usize,
    /// VolSDF's `β` (default 0.005, where training's annealing ends).
    pub beta: f64,
    /// Rays per renderer call, so memory stays bounded (default 1024: at
    /// 5 parts × 64 samples, 128² views rendered ~25% faster than with 4096,
    /// measured on 2 cores).
    pub chunk: usize,
}

impl Default for FieldRenderOptions {
    fn default() -> Self {
        FieldRenderOptions { samples_per_part: 64, beta: 0.005, chunk: 1024 }
    }
}

/// A volume-rendered view: `width × height` pixels, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldImage {
    pub width: u32,
    pub height: u32,
    /// `3 · width · height` RGB in [0, 1], composited on the background.
    pub rgb: Vec<f32>,
    /// Opacity per pixel.
    pub opacity: Vec<f32>,
}

/// The renderer's parts for `field` posed like `object` at `values` (one
/// physical value per part, as [`ArticulatedObject::values_at_state`]
/// gives): the field's planes and boxes (the ones the fields are normalised
/// by) and, from `parts.json`, every part's motion type, axis and pivot, the
/// values normalised as the renderer expects (`θ/2π`, `d/2r`).
pub fn field_parts(
    field: &FieldFile,
    object: &ArticulatedObject,
    values: &[f64],
) -> Result<art_render::Parts, ReconError> {
    let p = field.planes.dims()[0];
    if object.parts.len() != p || values.len() != p {
        return Err(ReconError::Input(format!(
            "the field has {p} parts, parts.json {} ({} values)",
            object.parts.len(),
            values.len()
        )));
    }
    let device = field.planes.device();
    let radius = field.decoder.config.radius;
    let (mut axis, mut pivot, mut dynamics, mut kinds) = (vec![], vec![], vec![], vec![]);
    for (part, &v) in object.parts.iter().zip(values) {
        match &part.joint {
            Some(j) => {
                axis.extend(j.axis.iter().map(|&a| a as f32));
                pivot.extend(j.pivot.iter().map(|&a| a as f32));
                dynamics.push(normalised_from_physical(j.kind, v, radius) as f32);
                kinds.push(Some(j.kind));
            }
            None => {
                axis.extend([0.0, 0.0, 1.0]);
                pivot.extend([0.0; 3]);
                dynamics.push(0.0);
                kinds.push(None);
            }
        }
    }
    let t2 = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [p, 3]), &device);
    Ok(art_render::Parts {
        planes: field.planes.val(),
        center: field.center.val(),
        size: field.size.val(),
        axis: t2(axis),
        pivot: t2(pivot),
        dynamics: Tensor::from_data(TensorData::new(dynamics, [p]), &device),
        kinds,
    })
}

/// Volume-renders `parts` (see [`field_parts`]) from `camera` at the
/// camera's resolution with the differentiable SDF renderer (no autodiff):
/// one ray per pixel centre, all parts composited, on `background`.
pub fn render_field(
    field: &FieldFile,
    parts: &art_render::Parts,
    camera: &art_core::camera::Camera,
    background: [f32; 3],
    opts: &FieldRenderOptions,
) -> Result<FieldImage, ReconError> {
    let k = camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let device = field.planes.device();
    let options = art_render::RenderOptions {
        samples_per_part: opts.samples_per_part,
        beta: opts.beta,
        background,
        ..Default::default()
    };
    let rays: Vec<art_core::Ray> = (0..w * h)
        .map(|i| camera.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5))
        .collect();
    let mut image = FieldImage {
        width: k.width,
        height: k.height,
        rgb: Vec::with_capacity(3 * w * h),
        opacity: Vec::with_capacity(w * h),
    };
    for chunk in rays.chunks(opts.chunk.max(1)) {
        let r = art_render::render(
            &field.decoder,
            parts,
            &art_render::Rays::from_core(chunk, &device),
            &options,
        )
        .map_err(|e| ReconError::Input(e.to_string()))?;
        image.rgb.extend(r.composite.rgb.into_data().iter::<f32>());
        image.opacity.extend(r.composite.opacity.into_data().iter::<f32>());
    }
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::{Camera, Intrinsics};
    use burn::nn::{Initializer, LinearConfig};

    /// A decoder whose MLPs are all zero: every part's SDF is the prior
    /// alone, a sphere of radius 0.1 around its box centre, grey.
    fn sphere_decoder(device: &Device) -> FieldDecoder {
        let cfg = FieldConfig::default();
        let zero = |i: usize, o: usize| {
            LinearConfig::new(i, o).with_initializer(Initializer::Zeros).init(device)
        };
        let (f, h) = (cfg.feature_width(), cfg.hidden);
        FieldDecoder {
            sdf_hidden: zero(f, h),
            sdf_out: zero(h, 1),
            rgb_hidden: zero(f, h),
            rgb_out: zero(h, 3),
            config: cfg,
        }
    }

    fn part(center: Vec3, joint: Option<Joint>) -> Part {
        Part {
            name: "p".into(),
            bbox: Aabb { center, size: Vec3::repeat(0.4) },
            joint,
            values: vec![0.0],
            mesh: None,
        }
    }

    /// Three spheres: the base at the origin, a revolute part at (0.5, 0, 0)
    /// hinged on the z axis through the origin, a prismatic part at
    /// (0, −0.5, 0) sliding along x.
    fn spheres(device: &Device) -> (FieldFile, ArticulatedObject) {
        let centers = [Vec3::zeros(), Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.0, -0.5, 0.0)];
        let z = UnitVec3::new_normalize(Vec3::z());
        let x = UnitVec3::new_normalize(Vec3::x());
        let object = ArticulatedObject {
            radius: 1.0,
            category: None,
            parts: vec![
                part(centers[0], None),
                part(
                    centers[1],
                    Some(Joint {
                        kind: JointKind::Revolute,
                        axis: z,
                        pivot: Vec3::zeros(),
                        limits: [0.0, 2.0],
                    }),
                ),
                part(
                    centers[2],
                    Some(Joint {
                        kind: JointKind::Prismatic,
                        axis: x,
                        pivot: centers[2],
                        limits: [0.0, 0.5],
                    }),
                ),
            ],
        };
        let flat: Vec<f32> = centers.iter().flat_map(|c| c.iter().map(|&v| v as f32)).collect();
        let field = FieldFile {
            planes: Param::from_tensor(Tensor::zeros([3, 6, 16, 4, 4], device)),
            center: Param::from_tensor(Tensor::from_data(TensorData::new(flat, [3, 3]), device)),
            size: Param::from_tensor(Tensor::full([3, 3], 0.4, device)),
            decoder: sphere_decoder(device),
        };
        (field, object)
    }

    /// The volume render poses each part where `art_core`'s forward
    /// kinematics (the mesh path's) puts it, seen through the camera as
    /// `Camera::project` sees it.
    /// The articulation outputs of two parts (base, one revolute part) with the
    /// given dynamics and, optionally, the upper-limit output.
    fn output(dynamics: [f32; 2], limit: Option<f32>, device: &Device) -> Articulation {
        let t2 = |v: Vec<f32>, cols: usize| {
            let n = v.len() / cols;
            Tensor::<2>::from_data(TensorData::new(v, [n, cols]), device)
        };
        Articulation {
            center: t2(vec![0.0; 6], 3),
            size: t2(vec![0.5; 6], 3),
            motion_logits: t2(vec![0.0, 0.0, 0.0, 1.0], 2),
            axis: t2(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 3),
            pivot: t2(vec![0.0; 6], 3),
            dynamics: t2(vec![0.0, 0.0, dynamics[0], dynamics[1]], 2),
            existence: Tensor::zeros([2], device),
            limit: limit.map(|u| t2(vec![0.0, u], 1)),
        }
    }

    #[test]
    fn limits_cover_the_states_and_the_predicted_upper_limit() {
        let device = Device::flex();
        let cfg = ModelConfig::tiny();
        let limits = |dynamics, limit| {
            let obj = object_from_output(&output(dynamics, limit, &device), &cfg, 2);
            obj.parts[1].joint.expect("revolute").limits
        };
        let tau = std::f64::consts::TAU;
        // Without the limit output: the observed range (FORMATS.md).
        let [lo, hi] = limits([0.05, 0.1], None);
        assert!(lo == 0.0 && (hi - 0.1 * tau).abs() < 1e-6, "{lo} {hi}");
        // With it: up to the predicted limit, 2π·U …
        let [lo, hi] = limits([0.05, 0.1], Some(0.25));
        assert!(lo == 0.0 && (hi - 0.25 * tau).abs() < 1e-6, "{lo} {hi}");
        // … but never short of an observed state.
        let [_, hi] = limits([0.05, 0.1], Some(0.02));
        assert!((hi - 0.1 * tau).abs() < 1e-6, "{hi}");
    }

    #[test]
    fn field_render_poses_parts_like_the_kinematics() {
        let dev = Device::flex();
        let (field, object) = spheres(&dev);
        // an oblique camera (not symmetric in the image's axes)
        let k = Intrinsics::from_fov(48, 40, 0.9);
        let camera = Camera::look_at(k, Vec3::new(0.7, -1.6, 2.2), Vec3::new(0.1, -0.1, 0.0));
        let values = [0.0, std::f64::consts::FRAC_PI_2, 0.3];
        let parts = field_parts(&field, &object, &values).expect("parts");
        let opts = FieldRenderOptions { chunk: 500, ..Default::default() };
        let img = render_field(&field, &parts, &camera, [1.0, 0.0, 0.0], &opts).expect("render");
        assert_eq!((img.width, img.height, img.rgb.len(), img.opacity.len()), (48, 40, 5760, 1920));
        let opacity_at = |p: Vec3| {
            let (px, py, _) = camera.project(&p).expect("in front");
            img.opacity[py as usize * 48 + px as usize]
        };
        for (p, &v) in object.parts.iter().zip(&values) {
            let posed = p.world_from_rest(v).transform_point(&p.bbox.center.into());
            assert!(opacity_at(posed.coords) > 0.9, "posed centre {posed:?}");
            if v != 0.0 {
                assert!(opacity_at(p.bbox.center) < 0.05, "rest centre {:?}", p.bbox.center);
            }
        }
        // three discs of radius 0.1 seen from ~2.8 units: a small share of
        // the image; the rest is the (red) background
        let covered = img.opacity.iter().filter(|&&a| a > 0.5).count();
        assert!(covered > 20 && covered < 300, "{covered}");
        assert!(img.rgb[..3] == [1.0, 0.0, 0.0], "{:?}", &img.rgb[..3]);
        let errs = field_parts(&field, &object, &values[..2]);
        assert!(matches!(errs, Err(ReconError::Input(_))));
    }

    #[test]
    fn field_file_round_trips_and_bad_files_are_named() {
        let dev = Device::flex();
        let (field, _) = spheres(&dev);
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("field.safetensors");
        let cfg = serde_json::to_string(&field.decoder.config).expect("json");
        let mut store =
            SafetensorsStore::from_file(&path).metadata(FIELD_CONFIG_KEY, cfg).overwrite(true);
        field.clone().save_into(&mut store).expect("save");
        let back = load_field(&path, &dev).expect("load");
        assert_eq!(back.planes.dims(), [3, 6, 16, 4, 4]);
        let v = |t: Tensor<2>| t.into_data().iter::<f32>().collect::<Vec<_>>();
        assert_eq!(v(back.center.val()), v(field.center.val()));
        assert_eq!(back.decoder.config, field.decoder.config);

        let msg = |p: &Path| load_field(p, &dev).expect_err("must fail").to_string();
        let missing = dir.path().join("nope.safetensors");
        let m = msg(&missing);
        assert!(m.contains("nope.safetensors") && m.contains("does not exist"), "{m}");
        let garbage = dir.path().join("garbage.safetensors");
        std::fs::write(&garbage, b"\x10\0\0\0\0\0\0\0not json at all!").expect("write");
        let m = msg(&garbage);
        assert!(m.contains("garbage.safetensors") && m.contains("not a safetensors file"), "{m}");
        let bytes = std::fs::read(&path).expect("read");
        let truncated = dir.path().join("truncated.safetensors");
        std::fs::write(&truncated, &bytes[..bytes.len() - 100]).expect("write");
        let m = msg(&truncated);
        assert!(m.contains("truncated.safetensors"), "{m}");
        // weights without the field's metadata
        let plain = dir.path().join("plain.safetensors");
        let mut store = SafetensorsStore::from_file(&plain).overwrite(true);
        field.save_into(&mut store).expect("save");
        let m = msg(&plain);
        assert!(m.contains("plain.safetensors") && m.contains(FIELD_CONFIG_KEY), "{m}");
    }
}
