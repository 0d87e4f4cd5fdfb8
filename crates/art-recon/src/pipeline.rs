//! The reconstruction itself: read and check the capture, preprocess every
//! view, one forward pass of the network, the axes snapped onto the object
//! frame ([`snap_axis`]), articulation to physical values
//! ([`object_from_output`]), and marching cubes of every part's SDF inside
//! its box with colours from the RGB field ([`reconstruct`]); plus the
//! options, the weights and the in-memory [`Reconstruction`] it makes.

use crate::host_field::HostField;
use crate::refine::{refine, RefineOptions, RefineReport, RefineView};
use crate::ReconError;
use art_core::formats::capture::Capture;
use art_core::kinematics::physical_from_normalised;
use art_core::{Aabb, ArticulatedObject, Joint, JointKind, Part, TriMesh, UnitVec3, Vec3};
use art_data::preprocess::{
    border_colour, frame_mask, prepare_view, touches_border, UNIFORM_BORDER_SHARE,
};
use art_mesh::{
    bake_texture, box_mesh, colorize, extract_mesh, is_degenerate, CleanOptions,
    MarchingCubesOptions,
};
use art_model::{ArtModel, Articulation, ModelConfig, View};
use art_render::{FieldConfig, FieldDecoder};
use burn::tensor::{Device, Tensor};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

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
    /// coarser resolution ([`cells_within_budget`]), so a noisy field cannot
    /// make meshes of millions of triangles. 64,000: a thin-walled part (a
    /// dishwasher's tub, inside and out) needs ≈ 52,000 at 64 cells, and
    /// 40,000 cut it to a resolution that lost its walls.
    pub max_triangles: usize,
    /// Told how far the long stages are (reading the frames, meshing the
    /// parts), for a progress bar.
    pub progress: Progress,
    /// Refine the prediction on the capture itself (`--refine`,
    /// [`crate::refine`]); `None` is the feed-forward result alone.
    pub refine: Option<RefineOptions>,
    /// When to estimate the object frame from the capture (`--normalise`).
    pub normalise: Normalise,
    /// The capture's up direction, when known (`--up`); else estimated.
    pub up: Option<art_core::Vec3>,
    /// Joint axes predicted within this many degrees of an axis of the
    /// object frame are turned onto it ([`snap_axis`], `--axis-snap`); 0
    /// leaves them as predicted.
    pub axis_snap_deg: f64,
}

/// When `art reconstruct` estimates the object frame
/// ([`crate::frame::estimate_object_frame`]) and runs the network in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normalise {
    /// Only for a capture that is not in the object frame
    /// ([`crate::frame::check_object_frame`] fails).
    #[default]
    Auto,
    /// Always (a capture whose frame is known to be arbitrary).
    Always,
    /// Never: a capture not in the object frame is refused.
    Never,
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
            max_triangles: 64_000,
            progress: Progress::default(),
            refine: None,
            normalise: Normalise::Auto,
            up: None,
            axis_snap_deg: DEFAULT_AXIS_SNAP_DEG,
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
    /// `--refine` (0 without it).
    pub refine: f64,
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
    /// What `--refine` did (`refine.json`), when it ran.
    pub refine: Option<RefineReport>,
    /// The field decoder the meshes and `field.safetensors` come from when
    /// `--refine` fine-tuned it; `None`: the weights' own.
    pub decoder: Option<FieldDecoder>,
    /// Whether the object and meshes were carried into the capture's frame
    /// ([`Reconstruction::into_capture_frame`]); the field is not, so
    /// `field.safetensors` is then not written.
    pub in_capture_frame: bool,
}

impl Reconstruction {
    /// Carries the object (boxes, joints, prismatic values and limits,
    /// radius) and its meshes into the capture's frame through the estimated
    /// `capture_from_object` (`art reconstruct --frame capture`), so that the
    /// result sits where the object stood in the user's scene, in its units.
    /// `parts.json` then records no `capture_from_object` (it is the
    /// identity). Returns `false`, changing nothing, when the capture was in
    /// the object frame already.
    pub fn into_capture_frame(&mut self) -> bool {
        let Some(s) = self.object.capture_from_object.take() else { return false };
        self.object = self.object.mapped(&s);
        self.object.radius *= s.scale;
        self.textured = self.textured.iter().map(|m| m.mapped(&s)).collect();
        self.in_capture_frame = true;
        true
    }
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
    ArticulatedObject { radius: cfg.radius, category: None, parts, capture_from_object: None }
}

/// `--axis-snap`'s default, in degrees (docs/experiments.md, "Axes onto the
/// object frame").
pub const DEFAULT_AXIS_SNAP_DEG: f64 = 25.0;

/// A joint axis turned onto the nearest axis of the object frame (±X, ±Y
/// or ±Z, the sign kept so that opening stays positive) when it lies within
/// `max_deg` of it; otherwise unchanged. Beyond the paper, which regresses
/// the axis freely: the object frame (FORMATS.md: +Z up, front −Y) is the
/// frame of the object's own faces, and the joints of the articulated
/// things people make (hinges, slides, lids) run along those faces, so a
/// prediction a few degrees off one of its axes is the network's error,
/// not the object's. An axis further from every frame axis than `max_deg`
/// is left free (a tilted lever).
pub fn snap_axis(axis: &Vec3, max_deg: f64) -> Vec3 {
    let Some(unit) = axis.try_normalize(1e-12) else { return *axis };
    let i = unit.iamax();
    if unit[i].abs() < max_deg.to_radians().cos() {
        return *axis;
    }
    let mut snapped = Vec3::zeros();
    snapped[i] = unit[i].signum();
    snapped
}

/// [`snap_axis`] on every part's axis; where an axis turns, it turns about
/// the point of its line nearest the part's box centre, which becomes the
/// pivot (a pivot is any point of the axis line: FORMATS.md), so that the
/// line still passes where it did by the part (the predicted pivot may lie
/// far along the line, where a turn moves the line by the part most).
fn snap_axes(art: &mut Articulation, max_deg: f64) {
    let (axes, pivots, centres) = (rows(&art.axis), rows(&art.pivot), rows(&art.center));
    let v3 = |r: &[f64]| Vec3::new(r[0], r[1], r[2]);
    let (mut axis, mut pivot) = (vec![], vec![]);
    for k in 0..axes.len() {
        let (a, p) = (v3(&axes[k]), v3(&pivots[k]));
        let snapped = snap_axis(&a, max_deg);
        let p = match a.try_normalize(1e-12) {
            Some(unit) if snapped != a => p + unit * (v3(&centres[k]) - p).dot(&unit),
            _ => p,
        };
        axis.extend([snapped.x, snapped.y, snapped.z].map(|x| x as f32));
        pivot.extend([p.x, p.y, p.z].map(|x| x as f32));
    }
    let device = art.axis.device();
    let n = axes.len();
    art.axis = Tensor::from_data(burn::tensor::TensorData::new(axis, [n, 3]), &device);
    art.pivot = Tensor::from_data(burn::tensor::TensorData::new(pivot, [n, 3]), &device);
}

/// Longest image side kept when reading a capture: larger images are
/// shrunk as they are read (the network sees a crop of the object resized to
/// its input size, far below this).
pub const READ_MAX_SIDE: u32 = 1024;
/// The object must cover at least this many pixels of every input image…
pub const MIN_OBJECT_PIXELS: f64 = 16.0;
/// …and at least this fraction of it; less is an empty or failed mask.
pub const MIN_OBJECT_FRACTION: f64 = 1e-4;

/// Frames owned as `(mask, width, height, camera)` lent as
/// [`crate::frame`] takes them.
type OwnedFrame = (Vec<f32>, usize, usize, art_core::camera::Camera);

fn borrow(f: &[OwnedFrame]) -> Vec<crate::frame::MaskView<'_>> {
    f.iter().map(|(m, w, h, c)| (m.as_slice(), *w, *h, c)).collect()
}

/// The capture's frame (cameras already read, masks made): `None` when it
/// is the object frame, or the estimated `capture_from_object` when it is
/// not (or `opts.normalise` says always); an error naming the frame and
/// field when it is not and may not be normalised, or cannot be.
fn object_frame(
    images: &[(art_core::formats::capture::FrameImage, art_core::camera::Camera)],
    states: &[usize],
    json: &Path,
    radius: f64,
    opts: &ReconOptions,
    warnings: &mut Vec<String>,
) -> Result<Option<art_core::Similarity>, ReconError> {
    use crate::edges::turn_frame_to_edges;
    use crate::frame::{check_object_frame, estimate_object_frame};
    let framed = |cams: &[art_core::camera::Camera]| -> Vec<OwnedFrame> {
        images
            .iter()
            .zip(cams)
            .filter_map(|((img, _), cam)| {
                img.mask.clone().map(|m| (m, img.width as usize, img.height as usize, *cam))
            })
            .collect()
    };
    let cameras: Vec<art_core::camera::Camera> = images.iter().map(|(_, c)| *c).collect();
    let frames = framed(&cameras);
    let check = check_object_frame(&borrow(&frames), radius);
    let field = |frame: Option<usize>| {
        frame.map_or("frames[].transform_matrix".to_string(), |i| {
            format!("frames[{i}].transform_matrix")
        })
    };
    let why = match (opts.normalise, check) {
        (Normalise::Never, Err(off)) => {
            return Err(art_core::Error::field(
                json,
                field(off.frame),
                format!("{} (or let art estimate it: --normalise auto)", off.message),
            )
            .into())
        }
        (Normalise::Never, Ok(())) | (Normalise::Auto, Ok(())) => return Ok(None),
        (Normalise::Auto, Err(off)) => off.message,
        (Normalise::Always, _) => "--normalise always".to_string(),
    };
    let mut estimated =
        estimate_object_frame(&borrow(&frames), states, radius, opts.up).map_err(|m| {
            art_core::Error::field(
                json,
                "frames[].transform_matrix",
                format!("cannot estimate the object frame: {m}"),
            )
        })?;
    // The heading, finer from the images' edges where they agree
    // (crate::edges); `frames` are the images that have masks, in order.
    let rgbs: Vec<&[f32]> =
        images.iter().filter(|(img, _)| img.mask.is_some()).map(|(img, _)| &img.rgb[..]).collect();
    turn_frame_to_edges(&mut estimated, &borrow(&frames), &rgbs);
    let s = estimated.capture_from_object;
    let moved: Vec<art_core::camera::Camera> = cameras
        .iter()
        .map(|c| art_core::camera::Camera {
            world_from_camera: s.inverse().apply_isometry(&c.world_from_camera),
            ..*c
        })
        .collect();
    if let Err(off) = check_object_frame(&borrow(&framed(&moved)), radius) {
        return Err(art_core::Error::field(
            json,
            field(off.frame),
            format!("the estimated object frame does not hold the object either: {}", off.message),
        )
        .into());
    }
    let up = s.rotation * art_core::Vec3::z();
    let front = s.rotation * -art_core::Vec3::y();
    warnings.push(format!(
        "the capture is not in the object frame ({}); estimated it from the masks and cameras: \
         centre ({:.3}, {:.3}, {:.3}) from the {}, radius {:.3} from the {}, up ({:.2}, {:.2}, \
         {:.2}) from the {}, front ({:.2}, {:.2}, {:.2}) from the {}; parts.json records it as \
         capture_from_object",
        why.split(';').next().unwrap_or(&why),
        s.translation.x,
        s.translation.y,
        s.translation.z,
        estimated.centre_from,
        s.scale * radius,
        estimated.size_from,
        up.x,
        up.y,
        up.z,
        estimated.up_from,
        front.x,
        front.y,
        front.z,
        estimated.front_from,
    ));
    Ok(Some(s))
}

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
    let mut cut = vec![];
    for i in 0..cap.frames.len() {
        let (mut img, camera) = cap.load_image_at_most(i, READ_MAX_SIDE)?;
        let estimated = img.mask.is_none();
        let mask = match img.mask.take() {
            Some(m) => m,
            None => {
                // No mask: key out the backdrop, but only a plain one.
                let border = border_colour(&img);
                if !border.is_uniform() {
                    return Err(art_core::Error::field(
                        &json,
                        format!("frames[{i}]"),
                        format!(
                            "{} has no mask (no `mask_path` and no alpha channel) and its \
                             background is not one colour ({:.0}% of its border is, {:.0}% is \
                             needed), so the object cannot be told from it; give every frame a \
                             mask: `mask_path` in transforms.json (an image, object white on \
                             black) or an alpha channel in the image",
                            cap.frames[i].image.display(),
                            100.0 * border.share,
                            100.0 * UNIFORM_BORDER_SHARE
                        ),
                    )
                    .into());
                }
                if warnings.is_empty() {
                    let c = border.colour;
                    warnings.push(format!(
                        "{}: no masks (neither mask_path nor alpha); keying out each frame's \
                         plain background (frame 0: RGB {:.2}, {:.2}, {:.2})",
                        capture_dir.display(),
                        c[0],
                        c[1],
                        c[2]
                    ));
                }
                frame_mask(&img, border.colour).0
            }
        };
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
        if touches_border(&mask, img.width as usize, img.height as usize) {
            cut.push(i);
        }
        img.mask = Some(mask);
        images.push((img, camera));
        opts.progress.report("reading frames", i + 1, cap.frames.len());
    }
    if !cut.is_empty() {
        warnings.push(format!(
            "{}: the object touches the image border in frames {cut:?}: it may be cut off there, \
             and what lies outside the image cannot be reconstructed from those views",
            json.display()
        ));
    }
    // A capture whose cameras are not in the object frame is normalised
    // (or, with `Normalise::Never`, refused) before the network answers it
    // with a flat or distorted object.
    let states: Vec<usize> = cap.frames.iter().map(|f| f.state).collect();
    let capture_from_object =
        object_frame(&images, &states, &json, cfg.radius, opts, &mut warnings)?;
    if let Some(s) = &capture_from_object {
        let object_from_capture = s.inverse();
        for (_, camera) in &mut images {
            camera.world_from_camera =
                object_from_capture.apply_isometry(&camera.world_from_camera);
        }
    }
    let t_read = start.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let prepared: Vec<_> = images
        .iter()
        .map(|(img, camera)| prepare_view(img, camera, cap.background, cfg.image_size))
        .collect();
    let views: Vec<View> = prepared
        .iter()
        .zip(&cap.frames)
        .map(|(p, f)| View { rgb: p.rgb.clone(), camera: p.camera, state: f.state })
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
    let mut out = weights.model.forward(&views, parts)?;
    if opts.axis_snap_deg > 0.0 {
        snap_axes(&mut out.articulation, opts.axis_snap_deg);
    }
    let t_fwd = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (mut out, tuned, refine_report) = match &opts.refine {
        None => (out, None, None),
        Some(ropts) => {
            let targets: Vec<RefineView> = prepared
                .iter()
                .zip(&cap.frames)
                .map(|(view, f)| RefineView { view, state: f.state })
                .collect();
            let progress = |done, all| opts.progress.report("refining", done, all);
            // The frame is fitted only where it was estimated: a capture in
            // the object frame has its own.
            let ropts = match &capture_from_object {
                Some(_) => ropts.clone(),
                None => RefineOptions { frame_lr: 0.0, ..ropts.clone() },
            };
            let (out, tuned, report) = refine(&weights.decoder, &out, &targets, &ropts, &progress)?;
            if !report.kept {
                warnings.push(format!(
                    "--refine did not lower the loss on the capture ({:.5} → {:.5}); kept the \
                     feed-forward prediction",
                    report.start_loss, report.end_loss
                ));
            }
            (out, tuned, Some(report))
        }
    };
    // The refinement moves the axes too: one snapped before it leaves it
    // by a fraction of a degree (validation: +0.14°), which is turned back.
    if opts.axis_snap_deg > 0.0 && refine_report.is_some() {
        snap_axes(&mut out.articulation, opts.axis_snap_deg);
    }
    let decoder = tuned.as_ref().unwrap_or(&weights.decoder);
    let t_refine = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut object = object_from_output(&out.articulation, cfg, cap.state_count);
    // A frame corrected while refining: the refined parts live in it.
    let correction = refine_report.as_ref().and_then(|r| r.frame_correction);
    object.capture_from_object = match correction {
        None => capture_from_object,
        Some(c) => Some(
            capture_from_object
                .unwrap_or_else(art_core::Similarity::identity)
                .compose(&c.similarity()),
        ),
    };
    let mut textured = Vec::with_capacity(parts);
    let mut mesh_profile = Vec::with_capacity(parts);
    for k in 0..parts {
        let mut prof = PartMeshProfile::default();
        // the part's field on the host: the same values as
        // `weights.decoder.query`, several times cheaper per point
        let field = HostField::new(
            decoder,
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
            let triangles = extraction.mesh.triangles.len();
            if triangles <= opts.max_triangles || cells <= 16 {
                break extraction.mesh;
            }
            cells = cells_within_budget(cells, triangles, opts.max_triangles);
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
            refine: t_refine,
            mesh: t_mesh,
            export: 0.0,
            total: 0.0,
        },
        warnings,
        mesh_profile,
        existence,
        in_capture_frame: false,
        refine: refine_report,
        decoder: tuned,
    })
}

/// The marching-cubes resolution to try after `cells` gave `triangles`, over
/// the budget `max`: a surface's triangle count grows as the square of the
/// cells, so the resolution that should just fit (with 5 % to spare), at
/// least one cell coarser and never under 16. Halving instead (a quarter of
/// the triangles) lost thin walls that the budget had room for: a
/// dishwasher's tub walls, 0.02 thick, vanish at 32 cells over 1.4.
fn cells_within_budget(cells: usize, triangles: usize, max: usize) -> usize {
    let fit = cells as f64 * (max as f64 / triangles.max(1) as f64).sqrt() * 0.95;
    (fit.floor() as usize).min(cells.saturating_sub(1)).max(16)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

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
    fn an_axis_near_a_frame_axis_is_turned_onto_it_and_a_tilted_one_is_left() {
        let turned = |deg: f64| {
            let t = deg.to_radians();
            Vec3::new(t.sin(), 0.0, -t.cos())
        };
        // 9° off −Z: onto −Z (its sign kept).
        assert_eq!(snap_axis(&turned(9.0), 10.0), Vec3::new(0.0, 0.0, -1.0));
        // 11° off: left as it is; and a limit of 0 never snaps.
        assert_eq!(snap_axis(&turned(11.0), 10.0), turned(11.0));
        assert_eq!(snap_axis(&turned(1.0), 0.0), turned(1.0));
        // Not unit: the nearest axis by direction, +X.
        assert_eq!(snap_axis(&Vec3::new(3.0, 0.2, -0.1), 10.0), Vec3::x());
        // A zero axis stays zero.
        assert_eq!(snap_axis(&Vec3::zeros(), 10.0), Vec3::zeros());
        // Every part of an articulation: the turned axis turns about the
        // point of its line nearest the box centre, the other is left.
        let device = Device::flex();
        let mut art = output([0.0, 0.0], None, &device);
        let t2 = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [2, 3]), &device);
        art.axis = t2(vec![0.05, 0.0, 1.0, 0.5, 0.75, 0.0]);
        art.pivot = t2(vec![0.0, 0.0, 0.0, 0.25, 0.0, 0.0]);
        art.center = t2(vec![0.0, 0.5, 0.5, 0.5, 0.5, 0.5]);
        snap_axes(&mut art, 10.0);
        assert_eq!(rows(&art.axis), [[0.0, 0.0, 1.0], [0.5, 0.75, 0.0]]);
        let pivots = rows(&art.pivot);
        // The foot of the box centre (0, 0.5, 0.5) on the first line.
        let u = Vec3::new(0.05, 0.0, 1.0).normalize();
        let foot = u * 0.5 * u.z;
        for i in 0..3 {
            assert!((pivots[0][i] - foot[i]).abs() < 1e-6, "{pivots:?} {foot}");
        }
        assert_eq!(pivots[1], [0.25, 0.0, 0.0]);
    }

    #[test]
    fn a_mesh_over_budget_is_extracted_again_at_the_resolution_that_fits() {
        // 45,944 triangles at 64 cells, 40,000 allowed: 0.933 × 64 × 0.95.
        assert_eq!(cells_within_budget(64, 45_944, 40_000), 56);
        // Always coarser, never under 16.
        assert_eq!(cells_within_budget(64, 40_001, 40_000), 60);
        assert_eq!(cells_within_budget(20, 4_000_000, 40_000), 16);
        assert_eq!(cells_within_budget(17, 40_001, 40_000), 16);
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
}
