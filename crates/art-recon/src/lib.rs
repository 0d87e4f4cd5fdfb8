//! `art-recon`: reconstruction — a capture folder in, a simulation-ready
//! articulated object out (paper, "Inference details" and "Export into
//! simulator"): read and check the capture, preprocess every view (mask crop,
//! square, resize), one forward pass, articulation to physical values,
//! marching cubes of every part's SDF inside its box with colours from the
//! RGB field, and the files of FORMATS.md written atomically.

use art_core::atomic::AtomicDir;
use art_core::formats::capture::Capture;
use art_core::formats::write_object_files_with_meshes;
use art_core::kinematics::physical_from_normalised;
use art_core::{Aabb, ArticulatedObject, Joint, JointKind, Part, TriMesh, UnitVec3, Vec3};
use art_data::preprocess::{frame_mask, prepare_view};
use art_mesh::{
    bake_texture, box_mesh, colorize, extract_mesh, is_degenerate, CleanOptions,
    MarchingCubesOptions,
};
use art_model::{ArtModel, ModelConfig, ModelOutput, View};
use art_render::{FieldConfig, FieldDecoder};
use burn::module::{Module, Param};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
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
}

impl Default for ReconOptions {
    fn default() -> Self {
        ReconOptions {
            parts: PartCount::FromCapture,
            mesh_res: 96,
            texture_size: 512,
            max_triangles: 40_000,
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
    let dec = dir.join("decoder.safetensors");
    if !dec.is_file() {
        return Err(bad(&dec, "file does not exist".into()));
    }
    let mut store = SafetensorsStore::from_file(&dec).allow_partial(false);
    let r = decoder
        .load_from(&mut store)
        .map_err(|e| bad(&dec, format!("corrupt or incompatible weights: {e}")))?;
    if !r.errors.is_empty() || !r.missing.is_empty() {
        return Err(bad(
            &dec,
            format!(
                "weights do not fit the decoder ({} errors, {} missing)",
                r.errors.len(),
                r.missing.len()
            ),
        ));
    }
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
}

fn rows(t: &Tensor<2>) -> Vec<Vec<f64>> {
    let [n, m] = t.dims();
    let v: Vec<f32> = t.clone().into_data().iter::<f32>().collect();
    (0..n).map(|i| (0..m).map(|j| v[i * m + j] as f64).collect()).collect()
}

/// Turns the network's outputs into an articulated object (no meshes yet):
/// motion type by argmax, values `2π·S` / `2r·S`, prismatic pivot at the box
/// centre, limits `[min(0, values), max(values)]` (FORMATS.md).
pub fn object_from_output(
    out: &ModelOutput,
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
            let hi = values.iter().copied().fold(0.0, f64::max);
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

/// Reconstructs the capture at `capture_dir` with `weights`.
pub fn reconstruct(
    capture_dir: &Path,
    weights: &Weights,
    opts: &ReconOptions,
) -> Result<Reconstruction, ReconError> {
    let start = Instant::now();
    let cfg = &weights.model.config;
    let device = weights.model.slots.device();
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
        let img = cap.load_image(i)?;
        if frame_mask(&img, cap.background).1 && warnings.is_empty() {
            warnings.push(format!(
                "{}: no masks (neither masks/ nor alpha); segmenting against the background colour",
                capture_dir.display()
            ));
        }
        images.push(img);
    }
    let t_read = start.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let views: Vec<View> = images
        .iter()
        .zip(&cap.frames)
        .map(|(img, f)| {
            let p = prepare_view(img, &f.camera, cap.background, cfg.image_size);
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
            let e: Vec<f32> = all.existence.into_data().iter::<f32>().collect();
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
    let mut object = object_from_output(&out, cfg, cap.state_count);
    let mut textured = Vec::with_capacity(parts);
    for k in 0..parts {
        let planes = out.planes.clone().narrow(0, k, 1);
        let center = out.center.clone().narrow(0, k, 1);
        let size = out.size.clone().narrow(0, k, 1);
        let query = |pts: &[[f32; 3]]| -> art_render::field::FieldSample {
            let flat: Vec<f32> = pts.iter().flatten().copied().collect();
            let points = Tensor::<3>::from_data(TensorData::new(flat, [1, pts.len(), 3]), &device);
            weights.decoder.query(planes.clone(), center.clone(), size.clone(), points)
        };
        let bbox = object.parts[k].bbox;
        let mut sdf =
            |pts: &[[f32; 3]]| -> Vec<f32> { query(pts).sdf.into_data().iter::<f32>().collect() };
        let mut cells = opts.mesh_res;
        let mut mesh = loop {
            let mc = MarchingCubesOptions { cells, ..Default::default() };
            let extraction = extract_mesh(&mut sdf, &bbox, &mc, &CleanOptions::default())?;
            if extraction.mesh.triangles.len() <= opts.max_triangles || cells <= 16 {
                break extraction.mesh;
            }
            cells /= 2;
        };
        if is_degenerate(&mesh) {
            // Never write a flat or empty mesh (MuJoCo rejects them): the box.
            mesh = box_mesh(&bbox);
        }
        let mut color = |pts: &[[f32; 3]]| -> Vec<[f32; 3]> {
            let v: Vec<f32> = query(pts).rgb.into_data().iter::<f32>().collect();
            v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        };
        colorize(&mut mesh, &mut color)?;
        textured.push(bake_texture(&mesh, opts.texture_size));
        object.parts[k].mesh = Some(mesh);
    }
    let t_mesh = t0.elapsed().as_secs_f64();
    Ok(Reconstruction {
        object,
        textured,
        planes: out.planes,
        center: out.center,
        size: out.size,
        timings: Timings {
            read: t_read,
            preprocess: t_pre,
            forward: t_fwd,
            mesh: t_mesh,
            export: 0.0,
            total: 0.0,
        },
        warnings,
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

/// Writes the reconstruction folder atomically: parts.json, object.urdf,
/// meshes/ (OBJ + MTL + baked texture), object.glb (vertex colours, joint
/// animation), field.safetensors, timings.json. Returns the final timings.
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
        SafetensorsStore::from_file(&fpath).metadata("art_field_config", cfg).overwrite(true);
    field
        .save_into(&mut store)
        .map_err(|e| ReconError::Weights { path: fpath.clone(), message: e.to_string() })?;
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
