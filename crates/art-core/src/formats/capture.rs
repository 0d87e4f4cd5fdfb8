//! A capture folder (FORMATS.md, "A capture"): nerfstudio/instant-ngp style
//! `transforms.json` with images, optional masks, and ART's `state` per frame.
//! [`Capture::read`] checks everything that can be checked without decoding
//! pixels: every referenced file exists, images have the declared size,
//! matrices are rigid, numbers are finite, states run 0..T without gaps.

use super::read_json_fields;
use crate::camera::{Camera, Intrinsics};
use crate::{Error, Isometry, Result};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The JSON document as written on disk. Intrinsics may stand at the top
/// level or in each frame (a frame's own win).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TransformsFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h: Option<u32>,
    /// Blender-style horizontal field of view, used when `fl_x` is absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_angle_x: Option<f64>,
    /// Number of parts, the base included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part_count: Option<i64>,
    /// RGB in [0, 1] behind the object (default white).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<[f64; 3]>,
    pub frames: Vec<FrameEntry>,
}

/// One frame of `transforms.json`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct FrameEntry {
    pub file_path: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_path: Option<String>,
    /// Articulation state shown (0-based); absent means 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<i64>,
    /// Camera-to-world, row-major.
    pub transform_matrix: [[f64; 4]; 4],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h: Option<u32>,
    /// Training extras of a dataset sample (FORMATS.md, "A dataset sample").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part_paths: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_path: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partmask_path: Option<String>,
    /// Each part's ray depth in its `part_paths` render (16-bit PNG, object
    /// units × 1000, 0 = no hit), in the same order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part_depth_paths: Option<Vec<String>>,
}

/// One checked frame; paths are resolved against the capture folder.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureFrame {
    pub image: PathBuf,
    pub mask: Option<PathBuf>,
    pub state: usize,
    pub camera: Camera,
    pub part_images: Vec<PathBuf>,
    /// Each part's depth map in its `part_images` render (may be empty).
    pub part_depths: Vec<PathBuf>,
    pub depth: Option<PathBuf>,
    pub partmask: Option<PathBuf>,
}

/// A checked capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    pub root: PathBuf,
    pub part_count: Option<usize>,
    pub background: [f32; 3],
    pub frames: Vec<CaptureFrame>,
    /// Number of states `T` (states are `0..T`).
    pub state_count: usize,
}

/// Decoded pixels of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameImage {
    pub width: u32,
    pub height: u32,
    /// Row-major RGB in [0, 1] (as stored, sRGB-encoded).
    pub rgb: Vec<f32>,
    /// Row-major object mask in {0, 1}: from `mask_path` (> 127 is object) or
    /// from the image's alpha channel; `None` when neither exists.
    pub mask: Option<Vec<f32>>,
}

/// Most frames a capture may have (README, "Input limits").
pub const MAX_FRAMES: usize = 256;
/// Most articulation states a capture may show.
pub const MAX_STATES: usize = 16;
/// Longest image side a capture may declare, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// Tolerance on `RᵀR = I` for a camera matrix to count as rigid.
const RIGID_TOLERANCE: f64 = 1e-4;

/// Parses a row-major 4×4 camera-to-world matrix into a rigid transform, or
/// says why it is not one.
pub fn rigid_from_matrix(m: &[[f64; 4]; 4]) -> std::result::Result<Isometry, String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("not a finite number".into());
    }
    let last = m[3];
    if last[0].abs() > 1e-6
        || last[1].abs() > 1e-6
        || last[2].abs() > 1e-6
        || (last[3] - 1.0).abs() > 1e-6
    {
        return Err(format!("last row must be [0, 0, 0, 1], got {last:?}"));
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > RIGID_TOLERANCE {
        return Err(format!("rotation part is not orthonormal (max |RᵀR − I| = {err:.2e}): scale or shear is not allowed"));
    }
    if r.determinant() < 0.0 {
        return Err("rotation part is a reflection (determinant < 0)".into());
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry::from_parts(Translation3::from(Vector3::new(m[0][3], m[1][3], m[2][3])), q))
}

/// The row-major 4×4 matrix of a rigid transform (for writing).
pub fn matrix_from_rigid(t: &Isometry) -> [[f64; 4]; 4] {
    let m = t.to_homogeneous();
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

impl Capture {
    /// Reads and checks `dir/transforms.json` (or the file itself when `path`
    /// is a `.json` file).
    pub fn read(path: impl AsRef<Path>) -> Result<Capture> {
        let path = path.as_ref();
        let is_json_file = path.is_file() || path.extension().is_some_and(|e| e == "json");
        let (root, json) = if !is_json_file {
            (path.to_path_buf(), path.join("transforms.json"))
        } else {
            (path.parent().map(Path::to_path_buf).unwrap_or_default(), path.to_path_buf())
        };
        let file: TransformsFile = read_json_fields(&json)?;
        Capture::from_file(file, &root, &json)
    }

    fn from_file(file: TransformsFile, root: &Path, json: &Path) -> Result<Capture> {
        let bad = |field: String, msg: String| Error::field(json, field, msg);
        if file.frames.is_empty() {
            return Err(bad("frames".into(), "a capture needs at least one frame".into()));
        }
        if file.frames.len() > MAX_FRAMES {
            return Err(bad(
                "frames".into(),
                format!("{} frames; art reads at most {MAX_FRAMES}", file.frames.len()),
            ));
        }
        let part_count = match file.part_count {
            None => None,
            Some(n) if n >= 1 => Some(n as usize),
            Some(n) => {
                return Err(bad(
                    "part_count".into(),
                    format!("must be at least 1 (the base), got {n}"),
                ))
            }
        };
        let background = checked_background(&file, json)?;
        let resolve = |i: usize, field: &str, rel: &str| -> Result<PathBuf> {
            let p = root.join(rel);
            if p.is_file() {
                return Ok(p);
            }
            // Blender-style paths may omit the extension.
            let with_png = root.join(format!("{rel}.png"));
            if Path::new(rel).extension().is_none() && with_png.is_file() {
                return Ok(with_png);
            }
            Err(bad(format!("frames[{i}].{field}"), format!("file {} does not exist", p.display())))
        };
        let mut frames = Vec::with_capacity(file.frames.len());
        for (i, f) in file.frames.iter().enumerate() {
            let field = |name: &str| format!("frames[{i}].{name}");
            let (camera, state) = frame_camera(&file, i, json)?;
            let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
            let image = resolve(i, "file_path", &f.file_path)?;
            check_size(&image, w, h, json, &field("file_path"))?;
            let mask = match &f.mask_path {
                Some(m) => {
                    let p = resolve(i, "mask_path", m)?;
                    check_size(&p, w, h, json, &field("mask_path"))?;
                    Some(p)
                }
                None => None,
            };
            // a per-part list of paths (absent: empty)
            let resolve_all = |list: &Option<Vec<String>>, name: &str| {
                list.iter()
                    .flatten()
                    .enumerate()
                    .map(|(k, p)| resolve(i, &format!("{name}[{k}]"), p))
                    .collect::<Result<Vec<_>>>()
            };
            let part_images = resolve_all(&f.part_paths, "part_paths")?;
            let part_depths = resolve_all(&f.part_depth_paths, "part_depth_paths")?;
            let depth = f.depth_path.as_ref().map(|p| resolve(i, "depth_path", p)).transpose()?;
            let partmask =
                f.partmask_path.as_ref().map(|p| resolve(i, "partmask_path", p)).transpose()?;
            frames.push(CaptureFrame {
                image,
                mask,
                state,
                camera,
                part_images,
                part_depths,
                depth,
                partmask,
            });
        }
        let state_count = frames.iter().map(|f| f.state).max().map_or(0, |m| m + 1);
        for t in 0..state_count {
            if !frames.iter().any(|f| f.state == t) {
                let seen: Vec<String> = {
                    let mut s: Vec<usize> = frames.iter().map(|f| f.state).collect();
                    s.sort_unstable();
                    s.dedup();
                    s.iter().map(|v| v.to_string()).collect()
                };
                return Err(bad(
                    "frames[].state".into(),
                    format!(
                        "state {t} has no frames (states must run 0..T without gaps; seen: {})",
                        seen.join(", ")
                    ),
                ));
            }
        }
        Ok(Capture { root: root.to_path_buf(), part_count, background, frames, state_count })
    }

    /// Indices of the frames showing state `t`.
    pub fn frames_of_state(&self, t: usize) -> impl Iterator<Item = usize> + '_ {
        self.frames.iter().enumerate().filter(move |(_, f)| f.state == t).map(|(i, _)| i)
    }

    /// Decodes frame `i`'s image and mask, at full size.
    pub fn load_image(&self, i: usize) -> Result<FrameImage> {
        Ok(self.load_image_at_most(i, u32::MAX)?.0)
    }

    /// Decodes frame `i`'s image and mask, shrunk (area filter) so that its
    /// longer side is at most `max_side`, with the camera of the pixels it
    /// returns (the frame's, scaled to the new size). Shrinking as it reads
    /// keeps a capture of huge images from taking gigabytes.
    pub fn load_image_at_most(&self, i: usize, max_side: u32) -> Result<(FrameImage, Camera)> {
        let frame = &self.frames[i];
        let open = |path: &Path| {
            image::open(path).map_err(|source| Error::Image { path: path.to_path_buf(), source })
        };
        let mut img = open(&frame.image)?;
        let (w0, h0) = (img.width(), img.height());
        let longer = w0.max(h0);
        let (w, h) = if longer > max_side {
            let s = f64::from(max_side) / f64::from(longer);
            let side = |v: u32| ((f64::from(v) * s).round() as u32).max(1);
            (side(w0), side(h0))
        } else {
            (w0, h0)
        };
        let filter = image::imageops::FilterType::Triangle;
        if (w, h) != (w0, h0) {
            img = img.resize_exact(w, h, filter);
        }
        let mut camera = frame.camera;
        let (sx, sy) = (f64::from(w) / f64::from(w0), f64::from(h) / f64::from(h0));
        let k = &mut camera.intrinsics;
        (k.fl_x, k.cx, k.fl_y, k.cy, k.width, k.height) =
            (k.fl_x * sx, k.cx * sx, k.fl_y * sy, k.cy * sy, w, h);
        let has_alpha = img.color().has_alpha();
        let rgba = img.to_rgba32f();
        let rgb: Vec<f32> = rgba.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
        let mask = match &frame.mask {
            Some(path) => {
                let mut m = open(path)?;
                if (m.width(), m.height()) != (w, h) {
                    m = m.resize_exact(w, h, filter);
                }
                let m = m.to_luma8();
                Some(m.pixels().map(|p| if p[0] > 127 { 1.0 } else { 0.0 }).collect())
            }
            None if has_alpha => {
                Some(rgba.pixels().map(|p| if p[3] > 0.5 { 1.0 } else { 0.0 }).collect())
            }
            None => None,
        };
        Ok((FrameImage { width: w, height: h, rgb, mask }, camera))
    }
}

/// The camera and state of frame `i` of a parsed `transforms.json` (a frame's
/// own intrinsics win over the top level), checked: rigid matrix, finite
/// positive focal lengths, a 0-based state.
fn frame_camera(file: &TransformsFile, i: usize, json: &Path) -> Result<(Camera, usize)> {
    let bad = |field: String, msg: String| Error::field(json, field, msg);
    let f = &file.frames[i];
    let field = |name: &str| format!("frames[{i}].{name}");
    let world_from_camera =
        rigid_from_matrix(&f.transform_matrix).map_err(|m| bad(field("transform_matrix"), m))?;
    let pick = |own: Option<f64>, top: Option<f64>, name: &str| -> Result<f64> {
        let v = own.or(top).ok_or_else(|| {
            bad(field(name), "missing (neither in the frame nor at the top level)".to_string())
        })?;
        if !v.is_finite() {
            return Err(bad(field(name), "not a finite number".into()));
        }
        Ok(v)
    };
    let w = f.w.or(file.w).ok_or_else(|| {
        bad(field("w"), "missing (neither in the frame nor at the top level)".into())
    })?;
    let h = f.h.or(file.h).ok_or_else(|| {
        bad(field("h"), "missing (neither in the frame nor at the top level)".into())
    })?;
    for (name, side) in [("w", w), ("h", h)] {
        if side == 0 || side > MAX_IMAGE_SIDE {
            return Err(bad(
                field(name),
                format!("image side {side} px is outside 1..={MAX_IMAGE_SIDE}"),
            ));
        }
    }
    let fl_from_angle = file.camera_angle_x.map(|a| 0.5 * w as f64 / (0.5 * a).tan());
    let fl_x = pick(f.fl_x, file.fl_x.or(fl_from_angle), "fl_x")?;
    let fl_y = pick(f.fl_y, file.fl_y, "fl_y").or_else(|_| pick(None, Some(fl_x), "fl_y"))?;
    let cx = pick(f.cx, file.cx, "cx").unwrap_or(w as f64 * 0.5);
    let cy = pick(f.cy, file.cy, "cy").unwrap_or(h as f64 * 0.5);
    if fl_x <= 0.0 || fl_y <= 0.0 {
        return Err(bad(
            field("fl_x"),
            format!("focal lengths must be positive, got ({fl_x}, {fl_y})"),
        ));
    }
    let state = match f.state {
        None => 0,
        Some(s) if (0..MAX_STATES as i64).contains(&s) => s as usize,
        Some(s) => {
            return Err(bad(
                field("state"),
                format!("must be a 0-based state index below {MAX_STATES}, got {s}"),
            ))
        }
    };
    Ok((
        Camera {
            intrinsics: Intrinsics { fl_x, fl_y, cx, cy, width: w, height: h },
            world_from_camera,
        },
        state,
    ))
}

/// The `background` of a `transforms.json` (white when absent), checked.
fn checked_background(file: &TransformsFile, json: &Path) -> Result<[f32; 3]> {
    match file.background {
        None => Ok([1.0; 3]),
        Some(b) if b.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)) => {
            Ok(b.map(|v| v as f32))
        }
        Some(b) => {
            Err(Error::field(json, "background", format!("must be RGB in [0, 1], got {b:?}")))
        }
    }
}

/// The cameras of a `transforms.json` and its background (for rendering
/// from any cameras: the images it names need not exist).
#[derive(Debug, Clone)]
pub struct CameraSet {
    /// Each frame's camera and state.
    pub cameras: Vec<(Camera, usize)>,
    /// `background` (white when absent).
    pub background: [f32; 3],
}

/// Only the cameras, states and background of a `transforms.json` (a file,
/// or a folder holding one).
pub fn read_cameras(path: &Path) -> Result<CameraSet> {
    let json = if path.is_dir() { path.join("transforms.json") } else { path.to_path_buf() };
    let file: TransformsFile = read_json_fields(&json)?;
    if file.frames.is_empty() {
        return Err(Error::field(&json, "frames", "needs at least one frame"));
    }
    let cameras =
        (0..file.frames.len()).map(|i| frame_camera(&file, i, &json)).collect::<Result<_>>()?;
    Ok(CameraSet { cameras, background: checked_background(&file, &json)? })
}

fn check_size(image: &Path, w: u32, h: u32, json: &Path, field: &str) -> Result<()> {
    let (iw, ih) = image::image_dimensions(image)
        .map_err(|source| Error::Image { path: image.to_path_buf(), source })?;
    if (iw, ih) != (w, h) {
        return Err(Error::field(
            json,
            field,
            format!("image {} is {iw}×{ih}, but the capture says {w}×{h}", image.display()),
        ));
    }
    Ok(())
}

/// Writes `transforms.json` (pretty-printed) atomically.
pub fn write_transforms(file: &TransformsFile, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(file)
        .map_err(|source| Error::Json { path: path.to_path_buf(), source })?;
    crate::atomic::write_file(path, text.as_bytes())
}
