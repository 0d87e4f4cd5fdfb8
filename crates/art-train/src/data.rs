//! Training samples: a dataset sample folder read into what one training
//! step needs — the network's input views (preprocessed exactly as
//! `art reconstruct` does), the per-part supervision images with their
//! cameras, and the articulation targets in the conventions of FORMATS.md
//! (slot k ↔ part k by the part order rule; prismatic pivot target = box
//! centre; dynamics as the network's normalised S).

use art_core::camera::Camera;
use art_core::formats::capture::Capture;
use art_core::formats::parts_json::read_parts_json;
use art_core::kinematics::normalised_from_physical;
use art_core::{Error, JointKind};
use art_data::preprocess::prepare_view;
use art_model::{ModelConfig, View};
use std::path::{Path, PathBuf};

/// Articulation targets, one row per part.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Targets {
    pub center: Vec<[f32; 3]>,
    pub size: Vec<[f32; 3]>,
    /// Motion class per part: 0 prismatic, 1 revolute; `None` for static
    /// parts (the base, and every part of a pre-training object).
    pub motion: Vec<Option<usize>>,
    pub axis: Vec<[f32; 3]>,
    pub pivot: Vec<[f32; 3]>,
    /// Normalised dynamics `S` per state.
    pub dynamics: Vec<Vec<f32>>,
    /// Normalised upper joint limit (units of `S`; 0 for static parts), the
    /// target of the limit output (beyond the paper).
    pub limit: Vec<f32>,
}

/// One supervision view: a camera at the supervision resolution and every
/// part rendered alone (RGBA, straight alpha).
#[derive(Debug, Clone)]
pub struct SupervisionView {
    pub camera: Camera,
    pub state: usize,
    pub width: usize,
    pub height: usize,
    /// Per part, `[h·w]` RGBA texels (row-major) as `[f32; 4]`.
    pub parts: Vec<Vec<[f32; 4]>>,
    /// Where the frame has a depth and a part-index map (the input views of
    /// a generated sample): per pixel of this view's `h·w`, the ray depth of
    /// the nearest surface (object units) and its part index, or `None`
    /// where no part is hit (the maps' pixel nearest to this pixel's centre).
    pub surface: Option<Vec<Option<(f32, u8)>>>,
    /// Where the frame has them (samples generated since session 25) and
    /// the run supervises them (`TrainConfig::part_depth`): per
    /// part, `[h·w]` ray depths of that part's own render (object units, 0
    /// where the part alone is not hit), which see a part's surfaces where
    /// another part hides them in the composite.
    pub part_depths: Option<Vec<Vec<f32>>>,
}

/// Everything one training step needs from a sample.
#[derive(Debug, Clone)]
pub struct TrainSample {
    pub dir: PathBuf,
    pub category: Option<String>,
    pub views: Vec<View>,
    pub parts: usize,
    pub targets: Targets,
    pub supervision: Vec<SupervisionView>,
    pub background: [f32; 3],
}

impl TrainSample {
    /// The same sample seen in an object frame scaled by `s` (the scale
    /// jitter, `TrainConfig::frame_scale_jitter`): every camera centre,
    /// box, pivot and depth is `s` times as far from the origin, prismatic
    /// travel and limits `s` times as long (normalised by the same radius),
    /// turns unchanged. The images are the same: the cameras see the same
    /// object from `s` times as far, at `s` times its size.
    pub fn scaled(&self, s: f32) -> TrainSample {
        let scale_camera = |c: &Camera| {
            let mut c = *c;
            c.world_from_camera.translation.vector *= s as f64;
            c
        };
        let mut out = self.clone();
        for v in &mut out.views {
            v.camera = scale_camera(&v.camera);
        }
        for v in &mut out.supervision {
            v.camera = scale_camera(&v.camera);
            for (depth, _) in v.surface.iter_mut().flatten().flatten() {
                *depth *= s;
            }
            for depth in v.part_depths.iter_mut().flatten().flatten() {
                *depth *= s;
            }
        }
        let t = &mut out.targets;
        let times = |v: &mut [f32; 3]| v.iter_mut().for_each(|x| *x *= s);
        t.center.iter_mut().for_each(times);
        t.size.iter_mut().for_each(times);
        t.pivot.iter_mut().for_each(times);
        for (k, motion) in t.motion.iter().enumerate() {
            if *motion == Some(0) {
                t.dynamics[k].iter_mut().for_each(|x| *x *= s);
                t.limit[k] *= s;
            }
        }
        out
    }

    /// The bytes its images hold in memory (input views, per-part
    /// supervision texels, depth and part-index maps): what the loader's
    /// cache budget counts.
    pub fn image_bytes(&self) -> usize {
        use std::mem::size_of;
        let inputs: usize = self.views.iter().map(|v| v.rgb.len() * size_of::<f32>()).sum();
        let supervision: usize = self
            .supervision
            .iter()
            .map(|v| {
                let texels: usize = v.parts.iter().map(Vec::len).sum();
                let surface = v.surface.as_ref().map_or(0, Vec::len);
                let depths: usize = v.part_depths.iter().flatten().map(Vec::len).sum();
                texels * size_of::<[f32; 4]>()
                    + surface * size_of::<Option<(f32, u8)>>()
                    + depths * size_of::<f32>()
            })
            .sum();
        inputs + supervision
    }
}

impl Targets {
    /// The targets of rows `rows`, in that order: row `k` of the result is
    /// row `rows[k]` (a selection, or with a permutation a reordering).
    pub fn pick(&self, rows: &[usize]) -> Targets {
        fn pick<T: Clone>(v: &[T], rows: &[usize]) -> Vec<T> {
            rows.iter().map(|&j| v[j].clone()).collect()
        }
        Targets {
            center: pick(&self.center, rows),
            size: pick(&self.size, rows),
            motion: pick(&self.motion, rows),
            axis: pick(&self.axis, rows),
            pivot: pick(&self.pivot, rows),
            dynamics: pick(&self.dynamics, rows),
            limit: pick(&self.limit, rows),
        }
    }
}

/// A frame's depth map (16-bit, object units × 1000, 0 = no hit) and
/// part-index map (8-bit, 255 = background) as [`SupervisionView::surface`]
/// at `w × h` (nearest pixel: the maps may be at the capture's resolution,
/// the part images at the supervision resolution).
fn load_surface(
    depth: &Path,
    partmask: &Path,
    w: usize,
    h: usize,
) -> Result<Vec<Option<(f32, u8)>>, Error> {
    let open =
        |p: &Path| image::open(p).map_err(|source| Error::Image { path: p.to_path_buf(), source });
    let d = open(depth)?.to_luma16();
    let m = open(partmask)?.to_luma8();
    if d.dimensions() != m.dimensions() {
        return Err(Error::field(
            partmask,
            "size",
            format!("is {:?}, the frame's depth map {:?}", m.dimensions(), d.dimensions()),
        ));
    }
    let (dw, dh) = (d.width() as usize, d.height() as usize);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let sx = ((x * 2 + 1) * dw / (2 * w)).min(dw - 1);
            let sy = ((y * 2 + 1) * dh / (2 * h)).min(dh - 1);
            let (z, k) =
                (d.get_pixel(sx as u32, sy as u32).0[0], m.get_pixel(sx as u32, sy as u32).0[0]);
            out.push(
                (z > 0 && k != art_raster::BACKGROUND_PART)
                    .then(|| (z as f32 / art_raster::DEPTH_SCALE, k)),
            );
        }
    }
    Ok(out)
}

/// One part's depth map (16-bit, object units × 1000, 0 = no hit), which is
/// rendered with its part image and so must be of its size, `w × h`.
fn load_part_depth(path: &Path, w: usize, h: usize) -> Result<Vec<f32>, Error> {
    let d = image::open(path)
        .map_err(|source| Error::Image { path: path.to_path_buf(), source })?
        .to_luma16();
    if (d.width() as usize, d.height() as usize) != (w, h) {
        return Err(Error::field(
            path,
            "size",
            format!("is {}×{}, the frame's part images {w}×{h}", d.width(), d.height()),
        ));
    }
    Ok(d.pixels().map(|p| p.0[0] as f32 / art_raster::DEPTH_SCALE).collect())
}

fn load_rgba(path: &Path) -> Result<(usize, usize, Vec<[f32; 4]>), Error> {
    let img = image::open(path)
        .map_err(|source| Error::Image { path: path.to_path_buf(), source })?
        .to_rgba32f();
    Ok((img.width() as usize, img.height() as usize, img.pixels().map(|p| p.0).collect()))
}

/// What the network reads of a sample and what its articulation head is
/// supervised with — a [`TrainSample`] without the supervision images (the
/// head refit's input, see [`crate::refit`]).
#[derive(Debug, Clone)]
pub struct SampleInputs {
    pub dir: PathBuf,
    pub category: Option<String>,
    pub views: Vec<View>,
    pub parts: usize,
    pub targets: Targets,
}

/// The capture and ground truth of a sample folder, checked against the
/// model's state count.
fn read_capture_and_gt(
    dir: &Path,
    cfg: &ModelConfig,
) -> Result<(Capture, art_core::ArticulatedObject), Error> {
    let cap = Capture::read(dir)?;
    let gt_path = dir.join("gt/parts.json");
    let gt = read_parts_json(&gt_path, false)?;
    if cap.state_count > cfg.states {
        return Err(Error::field(
            dir.join("transforms.json"),
            "frames[].state",
            format!("the sample has {} states, the model {}", cap.state_count, cfg.states),
        ));
    }
    Ok((cap, gt))
}

/// Frame `i` of the capture as the network's input view (preprocessed as
/// `art reconstruct` does).
fn input_view(cap: &Capture, i: usize, cfg: &ModelConfig) -> Result<View, Error> {
    let f = &cap.frames[i];
    let img = cap.load_image(i)?;
    let prepared = prepare_view(&img, &f.camera, cap.background, cfg.image_size);
    Ok(View { rgb: prepared.rgb, camera: prepared.camera, state: f.state })
}

/// The articulation targets of a ground-truth object.
fn targets_of(gt: &art_core::ArticulatedObject, cfg: &ModelConfig) -> Targets {
    let r = gt.radius;
    let v3 = |v: art_core::Vec3| [v.x as f32, v.y as f32, v.z as f32];
    Targets {
        center: gt.parts.iter().map(|p| v3(p.bbox.center)).collect(),
        size: gt.parts.iter().map(|p| v3(p.bbox.size)).collect(),
        motion: gt
            .parts
            .iter()
            .map(|p| p.joint.map(|j| usize::from(j.kind == JointKind::Revolute)))
            .collect(),
        axis: gt
            .parts
            .iter()
            .map(|p| p.joint.map_or([0.0, 0.0, 1.0], |j| v3(j.axis.into_inner())))
            .collect(),
        pivot: gt
            .parts
            .iter()
            .map(|p| p.joint.map_or(v3(p.bbox.center), |j| v3(j.pivot)))
            .collect(),
        dynamics: gt
            .parts
            .iter()
            .map(|p| {
                (0..cfg.states)
                    .map(|t| {
                        let v = p.values.get(t).copied().unwrap_or(0.0);
                        p.joint.map_or(0.0, |j| normalised_from_physical(j.kind, v, r) as f32)
                    })
                    .collect()
            })
            .collect(),
        limit: gt
            .parts
            .iter()
            .map(|p| {
                p.joint.map_or(0.0, |j| normalised_from_physical(j.kind, j.limits[1], r) as f32)
            })
            .collect(),
    }
}

/// Reads a sample folder's input views and articulation targets.
pub fn load_inputs(dir: &Path, cfg: &ModelConfig) -> Result<SampleInputs, Error> {
    let (cap, gt) = read_capture_and_gt(dir, cfg)?;
    let views =
        (0..cap.frames.len()).map(|i| input_view(&cap, i, cfg)).collect::<Result<_, _>>()?;
    Ok(SampleInputs {
        dir: dir.to_path_buf(),
        category: gt.category.clone(),
        views,
        parts: gt.parts.len(),
        targets: targets_of(&gt, cfg),
    })
}

/// The supervision views of a capture's frames: each frame's part images,
/// with its camera scaled to their resolution.
fn supervision_views(
    cap: &Capture,
    parts: usize,
    part_depths: bool,
    json: &Path,
) -> Result<Vec<SupervisionView>, Error> {
    let mut views = Vec::with_capacity(cap.frames.len());
    for (i, f) in cap.frames.iter().enumerate() {
        if f.part_images.len() != parts {
            return Err(Error::field(
                json,
                format!("frames[{i}].part_paths"),
                format!("has {} images, the object {parts} parts", f.part_images.len()),
            ));
        }
        let mut images = Vec::with_capacity(parts);
        let (mut w, mut h) = (0, 0);
        for p in &f.part_images {
            let (pw, ph, px) = load_rgba(p)?;
            if images.is_empty() {
                (w, h) = (pw, ph);
            } else if (pw, ph) != (w, h) {
                return Err(Error::field(
                    p,
                    "size",
                    format!("is {pw}×{ph}, the frame's other part images {w}×{h}"),
                ));
            }
            images.push(px);
        }
        let scale = w as f64 / f.camera.intrinsics.width as f64;
        let camera = Camera {
            intrinsics: f.camera.intrinsics.cropped_resized(0.0, 0.0, scale, w as u32, h as u32),
            ..f.camera
        };
        let surface = match (&f.depth, &f.partmask) {
            (Some(d), Some(m)) => Some(load_surface(d, m, w, h)?),
            _ => None,
        };
        let part_depths = if !part_depths || f.part_depths.is_empty() {
            None
        } else if f.part_depths.len() != parts {
            return Err(Error::field(
                json,
                format!("frames[{i}].part_depth_paths"),
                format!("has {} depth maps, the object {parts} parts", f.part_depths.len()),
            ));
        } else {
            Some(f.part_depths.iter().map(|p| load_part_depth(p, w, h)).collect::<Result<_, _>>()?)
        };
        views.push(SupervisionView {
            camera,
            state: f.state,
            width: w,
            height: h,
            parts: images,
            surface,
            part_depths,
        });
    }
    Ok(views)
}

/// Reads a sample folder for training with the model's config: the input
/// views, and as supervision their per-part images and those of the
/// sample's extra supervision views (`supervise/`, when it has them), with
/// their per-part depth maps where the sample has them and `part_depths`
/// asks for them (`TrainConfig::part_depth`; else they are not read).
pub fn load_sample(dir: &Path, cfg: &ModelConfig, part_depths: bool) -> Result<TrainSample, Error> {
    let (cap, gt) = read_capture_and_gt(dir, cfg)?;
    let views =
        (0..cap.frames.len()).map(|i| input_view(&cap, i, cfg)).collect::<Result<_, _>>()?;
    let parts = gt.parts.len();
    let mut supervision =
        supervision_views(&cap, parts, part_depths, &dir.join("transforms.json"))?;
    let extra = dir.join("supervise");
    let extra_json = extra.join("transforms.json");
    if extra_json.is_file() {
        let cap = Capture::read(&extra)?;
        if cap.state_count > cfg.states {
            return Err(Error::field(
                &extra_json,
                "frames[].state",
                format!("the sample has {} states, the model {}", cap.state_count, cfg.states),
            ));
        }
        supervision.extend(supervision_views(&cap, parts, part_depths, &extra_json)?);
    }
    Ok(TrainSample {
        dir: dir.to_path_buf(),
        category: gt.category.clone(),
        views,
        parts,
        targets: targets_of(&gt, cfg),
        supervision,
        background: cap.background,
    })
}

pub use art_data::dataset::sample_dirs;

/// The ground-truth joint kind of each part: the renderer poses part `k`
/// with the predicted axis and motion but the true type (teacher forcing,
/// as the losses compare against the true motion).
pub(crate) fn joint_kinds(sample: &TrainSample) -> Vec<Option<JointKind>> {
    sample
        .targets
        .motion
        .iter()
        .map(|m| m.map(|c| if c == 1 { JointKind::Revolute } else { JointKind::Prismatic }))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picked_targets_take_every_field_from_the_picked_row() {
        let t = Targets {
            center: vec![[0.0; 3], [1.0; 3], [2.0; 3]],
            size: vec![[0.5; 3], [1.5; 3], [2.5; 3]],
            motion: vec![None, Some(0), Some(1)],
            axis: vec![[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
            pivot: vec![[0.0; 3], [0.1; 3], [0.2; 3]],
            dynamics: vec![vec![0.0, 0.0], vec![0.1, 0.9], vec![0.3, 0.7]],
            limit: vec![0.0, 1.0, 2.0],
        };
        let r = t.pick(&[0, 2, 1]);
        assert_eq!(r.center, vec![[0.0; 3], [2.0; 3], [1.0; 3]]);
        assert_eq!(r.size[1], [2.5; 3]);
        assert_eq!(r.motion, vec![None, Some(1), Some(0)]);
        assert_eq!(r.axis[2], [0.0, 1.0, 0.0]);
        assert_eq!(r.pivot[1], [0.2; 3]);
        assert_eq!(r.dynamics[2], vec![0.1, 0.9]);
        assert_eq!(r.limit, vec![0.0, 2.0, 1.0]);
        assert_eq!(t.pick(&[0, 1, 2]), t);
        assert_eq!(t.pick(&[2]).limit, vec![2.0]);
    }

    /// A surface point seen by a pixel (camera origin + depth × direction)
    /// lands at `s` times the point in the scaled sample, and the targets
    /// scale with it: prismatic travel and limits too, turns not.
    #[test]
    fn a_scaled_sample_sees_the_same_surfaces_at_s_times_the_distance() {
        use art_core::camera::Intrinsics;
        let camera = Camera::look_at(
            Intrinsics::from_fov(4, 4, 0.7),
            art_core::Vec3::new(0.5, -3.5, 1.0),
            art_core::Vec3::new(0.1, 0.0, 0.2),
        );
        let depth = 3.25f32;
        let sample = TrainSample {
            dir: PathBuf::from("x"),
            category: None,
            views: vec![View { rgb: vec![0.0; 48], camera, state: 0 }],
            parts: 3,
            targets: Targets {
                center: vec![[0.1, 0.2, 0.3]; 3],
                size: vec![[1.0, 0.5, 0.25]; 3],
                motion: vec![None, Some(0), Some(1)],
                axis: vec![[0.0, 0.0, 1.0]; 3],
                pivot: vec![[0.4, -0.2, 0.1]; 3],
                dynamics: vec![vec![0.0, 0.0], vec![0.1, 0.3], vec![0.2, 0.05]],
                limit: vec![0.0, 0.4, 0.25],
            },
            supervision: vec![SupervisionView {
                camera,
                state: 0,
                width: 4,
                height: 4,
                parts: vec![],
                surface: Some(vec![Some((depth, 1)); 16]),
                part_depths: Some(vec![vec![depth; 16]]),
            }],
            background: [1.0; 3],
        };
        let s = 1.1f32;
        let scaled = sample.scaled(s);
        let point = |c: &Camera, d: f32| {
            let ray = c.ray_through(1.5, 2.5);
            ray.origin + ray.direction * d as f64
        };
        let v = &scaled.supervision[0];
        let (d, part) = v.surface.as_ref().and_then(|s| s[5]).expect("a depth");
        assert_eq!(part, 1);
        let want = point(&camera, depth) * s as f64;
        assert!((point(&v.camera, d) - want).norm() < 1e-5);
        let d = v.part_depths.as_ref().expect("part depths")[0][5];
        assert!((point(&v.camera, d) - want).norm() < 1e-5);
        let input = &scaled.views[0].camera;
        assert!((input.origin() - camera.origin() * s as f64).norm() < 1e-9);
        assert_eq!(input.world_from_camera.rotation, camera.world_from_camera.rotation);
        let t = &scaled.targets;
        assert!((t.center[0][2] - 0.3 * s).abs() < 1e-6);
        assert!((t.size[2][0] - s).abs() < 1e-6);
        assert!((t.pivot[1][0] - 0.4 * s).abs() < 1e-6);
        assert_eq!(t.axis, sample.targets.axis);
        assert!((t.dynamics[1][1] - 0.3 * s).abs() < 1e-6);
        assert!((t.limit[1] - 0.4 * s).abs() < 1e-6);
        assert_eq!(t.dynamics[2], sample.targets.dynamics[2]);
        assert_eq!(t.limit[2], sample.targets.limit[2]);
        assert_eq!(sample.scaled(1.0).targets, sample.targets);
    }
}
