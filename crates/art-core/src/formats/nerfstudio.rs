//! nerfstudio's `transforms.json` (what `ns-process-data` writes) into a
//! capture (`art import nerfstudio`). Its cameras are already camera-to-world
//! in NeRF/OpenGL axes, as a capture's are; what differs is the rest:
//! intrinsics at the top level or per frame, OpenCV lens distortion
//! (`k1, k2, k3, p1, p2`), `file_path`s relative to the file's folder
//! (Blender-style ones without an extension mean `.png`), per-frame
//! `mask_path`s, image sizes that may be left out, and no articulation
//! state. The `OPENCV`, `PINHOLE` and `SIMPLE_PINHOLE` camera models are
//! read; fisheye and equirectangular ones are refused. The rest (states,
//! undistortion, masks, writing) is [`super::import`]'s.

use super::import::{write_capture, ImportFrame, ImportOptions};
use super::read_json_fields;
use crate::camera::Intrinsics;
use crate::formats::capture::rigid_from_matrix;
use crate::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The camera fields nerfstudio allows at the top level and in each frame
/// (a frame's own win).
#[derive(Debug, Clone, Copy, Default, Deserialize)]
struct CameraFields {
    fl_x: Option<f64>,
    fl_y: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    w: Option<u32>,
    h: Option<u32>,
    k1: Option<f64>,
    k2: Option<f64>,
    k3: Option<f64>,
    k4: Option<f64>,
    p1: Option<f64>,
    p2: Option<f64>,
}

impl CameraFields {
    fn or(self, top: CameraFields) -> CameraFields {
        CameraFields {
            fl_x: self.fl_x.or(top.fl_x),
            fl_y: self.fl_y.or(top.fl_y),
            cx: self.cx.or(top.cx),
            cy: self.cy.or(top.cy),
            w: self.w.or(top.w),
            h: self.h.or(top.h),
            k1: self.k1.or(top.k1),
            k2: self.k2.or(top.k2),
            k3: self.k3.or(top.k3),
            k4: self.k4.or(top.k4),
            p1: self.p1.or(top.p1),
            p2: self.p2.or(top.p2),
        }
    }
}

#[derive(Debug, Deserialize)]
struct NerfstudioFrame {
    file_path: String,
    transform_matrix: [[f64; 4]; 4],
    #[serde(default)]
    mask_path: Option<String>,
    #[serde(default)]
    state: Option<i64>,
    #[serde(flatten)]
    camera: CameraFields,
}

#[derive(Debug, Deserialize)]
struct NerfstudioFile {
    #[serde(default)]
    camera_model: Option<String>,
    /// Blender's horizontal field of view, where `fl_x` is absent.
    #[serde(default)]
    camera_angle_x: Option<f64>,
    #[serde(flatten)]
    camera: CameraFields,
    frames: Vec<NerfstudioFrame>,
}

/// `file_path` resolved against the file's folder; one without an
/// extension that does not exist means its `.png` (nerfstudio's rule).
fn resolve(root: &Path, rel: &str) -> PathBuf {
    let p = root.join(rel);
    if !p.exists() && p.extension().is_none() {
        return p.with_extension("png");
    }
    p
}

/// The posed images of a nerfstudio `transforms.json`.
pub fn nerfstudio_frames(json: &Path) -> Result<Vec<ImportFrame>> {
    let file: NerfstudioFile = read_json_fields(json)?;
    let root = json.parent().map(Path::to_path_buf).unwrap_or_default();
    match file.camera_model.as_deref() {
        None | Some("OPENCV" | "PINHOLE" | "SIMPLE_PINHOLE") => {}
        Some(other) => {
            return Err(Error::field(
                json,
                "camera_model",
                format!(
                    "{other} is not read (OPENCV, PINHOLE and SIMPLE_PINHOLE are); undistort the \
                     images to a pinhole camera first"
                ),
            ))
        }
    }
    file.frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let field = |name: &str| format!("frames[{i}].{name}");
            let image = resolve(&root, &f.file_path);
            let c = f.camera.or(file.camera);
            let (w, h) = match (c.w, c.h) {
                (Some(w), Some(h)) => (w, h),
                _ => image::image_dimensions(&image)
                    .map_err(|source| Error::Image { path: image.clone(), source })?,
            };
            let fl_x = match (c.fl_x, file.camera_angle_x) {
                (Some(f), _) => f,
                (None, Some(angle)) => 0.5 * w as f64 / (0.5 * angle).tan(),
                (None, None) => {
                    return Err(Error::field(json, field("fl_x"), "no focal length (fl_x)"))
                }
            };
            let intrinsics = Intrinsics {
                fl_x,
                fl_y: c.fl_y.unwrap_or(fl_x),
                cx: c.cx.unwrap_or(0.5 * w as f64),
                cy: c.cy.unwrap_or(0.5 * h as f64),
                width: w,
                height: h,
            };
            let k = intrinsics;
            if ![k.fl_x, k.fl_y, k.cx, k.cy].iter().all(|v| v.is_finite())
                || k.fl_x <= 0.0
                || k.fl_y <= 0.0
            {
                return Err(Error::field(
                    json,
                    field("fl_x"),
                    format!("the intrinsics {k:?} are not a camera"),
                ));
            }
            if c.k4.is_some_and(|v| v != 0.0) {
                return Err(Error::field(
                    json,
                    field("k4"),
                    "k4 is a fisheye coefficient; fisheye cameras are not read",
                ));
            }
            let d = [c.k1, c.k2, c.p1, c.p2, c.k3].map(|v| v.unwrap_or(0.0));
            if d.iter().any(|v| !v.is_finite()) {
                return Err(Error::field(json, field("k1"), "not a finite number"));
            }
            let world_from_camera = rigid_from_matrix(&f.transform_matrix)
                .map_err(|m| Error::field(json, field("transform_matrix"), m))?;
            Ok(ImportFrame {
                name: f.file_path.trim_start_matches("./").to_string(),
                image,
                mask: f.mask_path.as_deref().map(|m| resolve(&root, m)),
                intrinsics,
                distortion: d,
                world_from_camera,
                state: f.state,
            })
        })
        .collect()
}

/// Writes the capture `out/` from a nerfstudio `transforms.json` (`art
/// import nerfstudio`); returns the number of frames.
pub fn import_nerfstudio(json: &Path, opts: &ImportOptions, out: &Path) -> Result<usize> {
    write_capture(&nerfstudio_frames(json)?, opts, json, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Top-level intrinsics are each frame's unless it has its own; a
    /// fisheye model and a scaled matrix are refused with their fields.
    #[test]
    fn frames_take_the_top_level_camera_unless_they_have_their_own() {
        let dir = tempfile::tempdir().expect("tmp");
        let json = dir.path().join("transforms.json");
        let eye = "[[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]";
        std::fs::write(
            &json,
            format!(
                r#"{{"camera_model": "OPENCV", "fl_x": 50, "fl_y": 51, "cx": 32, "cy": 24,
                "w": 64, "h": 48, "k1": 0.01, "applied_transform": [[1,0,0,0]],
                "frames": [{{"file_path": "images/a.png", "transform_matrix": {eye}}},
                           {{"file_path": "./images/b.png", "transform_matrix": {eye},
                             "fl_x": 60, "state": 1, "mask_path": "masks/b.png"}}]}}"#
            ),
        )
        .expect("write");
        let frames = nerfstudio_frames(&json).expect("frames");
        assert_eq!(frames[0].intrinsics.fl_x, 50.0);
        assert_eq!(frames[1].intrinsics.fl_x, 60.0);
        assert_eq!(frames[1].intrinsics.fl_y, 51.0);
        assert_eq!(frames[1].distortion[0], 0.01);
        assert_eq!((frames[1].name.as_str(), frames[1].state), ("images/b.png", Some(1)));
        assert_eq!(frames[1].mask, Some(dir.path().join("masks/b.png")));
        assert_eq!(frames[0].world_from_camera.translation.vector.z, 3.0);

        std::fs::write(&json, r#"{"camera_model": "OPENCV_FISHEYE", "frames": []}"#)
            .expect("write");
        let e = nerfstudio_frames(&json).expect_err("fisheye").to_string();
        assert!(e.contains("camera_model") && e.contains("OPENCV_FISHEYE"), "{e}");
        let scaled = "[[2,0,0,0],[0,2,0,0],[0,0,2,3],[0,0,0,1]]";
        std::fs::write(
            &json,
            format!(
                r#"{{"fl_x": 50, "w": 64, "h": 48,
                "frames": [{{"file_path": "a.png", "transform_matrix": {scaled}}}]}}"#
            ),
        )
        .expect("write");
        let e = nerfstudio_frames(&json).expect_err("scaled").to_string();
        assert!(e.contains("frames[0].transform_matrix"), "{e}");
    }
}
