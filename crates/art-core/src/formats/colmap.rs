//! COLMAP's text model (`cameras.txt`, `images.txt`) into a capture
//! (`art import colmap`): each registered image becomes a frame of
//! `transforms.json`, its camera converted from COLMAP's world-to-camera
//! pose in OpenCV axes (x right, y down, looking down +z) to the capture's
//! camera-to-world in NeRF axes (x right, y up, looking down −z). The
//! PINHOLE, SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV models are
//! read; the rest (states, undistortion, masks, writing) is
//! [`super::import`]'s.

use super::import::{write_capture, Distortion, ImportFrame, ImportOptions};
use crate::camera::{Camera, Intrinsics};
use crate::{Error, Isometry, Result};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

/// A COLMAP camera: its model's pinhole part and its distortion.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapCamera {
    pub intrinsics: Intrinsics,
    /// OpenCV's `k1, k2, p1, p2, k3` (zeros for the pinhole models).
    pub distortion: Distortion,
}

/// A registered image: its name (relative to the image folder) and camera.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapImage {
    pub name: String,
    pub camera_id: u32,
    /// Camera-to-world in the capture's (NeRF) axes.
    pub world_from_camera: Isometry,
}

fn bad(path: &Path, line: usize, message: String) -> Error {
    Error::field(path, format!("line {line}"), message)
}

/// The meaningful lines of a COLMAP text file: `(line number, text)`,
/// comments dropped, blank lines kept (an image without 2-D points has an
/// empty second line).
fn lines(path: &Path) -> Result<Vec<(usize, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    Ok(text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with('#'))
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .collect())
}

fn numbers(path: &Path, line: usize, fields: &[&str]) -> Result<Vec<f64>> {
    fields
        .iter()
        .map(|f| {
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(path, line, format!("`{f}` is not a finite number")))
        })
        .collect()
}

/// The camera-axes change from NeRF's (x right, y up, looking down −z) to
/// OpenCV's (x right, y down, looking down +z): a half turn about x, its
/// own inverse.
fn opencv_from_nerf_axes() -> Isometry {
    Isometry::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        )),
    )
}

/// Reads `cameras.txt`: `CAMERA_ID MODEL WIDTH HEIGHT PARAMS…`.
pub fn read_cameras(path: &Path) -> Result<BTreeMap<u32, ColmapCamera>> {
    let mut out = BTreeMap::new();
    for (n, line) in lines(path)? {
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 4 {
            return Err(bad(path, n, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS…".into()));
        }
        let id: u32 = f[0].parse().map_err(|_| bad(path, n, format!("camera id `{}`", f[0])))?;
        let (w, h): (u32, u32) = match (f[2].parse(), f[3].parse()) {
            (Ok(w), Ok(h)) if w > 0 && h > 0 => (w, h),
            _ => return Err(bad(path, n, format!("image size `{} {}`", f[2], f[3]))),
        };
        let p = numbers(path, n, &f[4..])?;
        let want = |k: usize| -> Result<()> {
            if p.len() == k {
                Ok(())
            } else {
                Err(bad(path, n, format!("model {} takes {k} parameters, got {}", f[1], p.len())))
            }
        };
        let (fx, fy, cx, cy, d) = match f[1] {
            "SIMPLE_PINHOLE" => {
                want(3)?;
                (p[0], p[0], p[1], p[2], [0.0; 5])
            }
            "PINHOLE" => {
                want(4)?;
                (p[0], p[1], p[2], p[3], [0.0; 5])
            }
            "SIMPLE_RADIAL" => {
                want(4)?;
                (p[0], p[0], p[1], p[2], [p[3], 0.0, 0.0, 0.0, 0.0])
            }
            "RADIAL" => {
                want(5)?;
                (p[0], p[0], p[1], p[2], [p[3], p[4], 0.0, 0.0, 0.0])
            }
            "OPENCV" => {
                want(8)?;
                (p[0], p[1], p[2], p[3], [p[4], p[5], p[6], p[7], 0.0])
            }
            other => {
                return Err(bad(
                    path,
                    n,
                    format!(
                        "camera model {other} is not read (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, \
                         RADIAL and OPENCV are); undistort the images with COLMAP's \
                         image_undistorter first"
                    ),
                ))
            }
        };
        if !(fx > 0.0 && fy > 0.0) {
            return Err(bad(path, n, format!("focal length {fx} {fy} is not positive")));
        }
        let intrinsics = Intrinsics { fl_x: fx, fl_y: fy, cx, cy, width: w, height: h };
        out.insert(id, ColmapCamera { intrinsics, distortion: d });
    }
    Ok(out)
}

/// Reads `images.txt`: per image a line `IMAGE_ID QW QX QY QZ TX TY TZ
/// CAMERA_ID NAME` (world-to-camera, OpenCV axes) and a line of 2-D points
/// (ignored).
pub fn read_images(path: &Path) -> Result<Vec<ColmapImage>> {
    let all = lines(path)?;
    // Skip blank lines before the first image line (files end with one too).
    let mut out = vec![];
    let mut i = 0;
    while i < all.len() {
        let (n, line) = &all[i];
        if line.is_empty() {
            i += 1;
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 10 {
            return Err(bad(
                path,
                *n,
                "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME".into(),
            ));
        }
        let v = numbers(path, *n, &f[1..8])?;
        let q = nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]);
        if (q.norm() - 1.0).abs() > 1e-3 {
            return Err(bad(
                path,
                *n,
                format!("the rotation quaternion has norm {:.4}, not 1", q.norm()),
            ));
        }
        let camera_from_world = Isometry::from_parts(
            Translation3::new(v[4], v[5], v[6]),
            UnitQuaternion::from_quaternion(q),
        );
        let camera_id = f[8].parse().map_err(|_| bad(path, *n, format!("camera id `{}`", f[8])))?;
        out.push(ColmapImage {
            name: f[9..].join(" "),
            camera_id,
            world_from_camera: camera_from_world.inverse() * opencv_from_nerf_axes(),
        });
        i += 2; // the 2-D points line
    }
    Ok(out)
}

/// The posed images of a COLMAP text model (`model/cameras.txt`,
/// `model/images.txt`), their files in `images/` by the names images.txt
/// gives, sorted by name.
pub fn colmap_frames(model: &Path, images: &Path) -> Result<Vec<ImportFrame>> {
    let cameras = read_cameras(&model.join("cameras.txt"))?;
    let images_txt = model.join("images.txt");
    let mut registered = read_images(&images_txt)?;
    registered.sort_by(|a, b| a.name.cmp(&b.name));
    registered
        .into_iter()
        .map(|image| {
            let cam = cameras.get(&image.camera_id).ok_or_else(|| {
                Error::field(
                    &images_txt,
                    image.name.clone(),
                    format!("camera {} is not in cameras.txt", image.camera_id),
                )
            })?;
            Ok(ImportFrame {
                image: images.join(&image.name),
                name: image.name,
                mask: None,
                intrinsics: cam.intrinsics,
                distortion: cam.distortion,
                world_from_camera: image.world_from_camera,
                state: None,
            })
        })
        .collect()
}

/// Writes the capture `out/` from a COLMAP text model (`art import
/// colmap`); returns the number of frames.
pub fn import_colmap(
    model: &Path,
    images: &Path,
    opts: &ImportOptions,
    out: &Path,
) -> Result<usize> {
    let frames = colmap_frames(model, images)?;
    write_capture(&frames, opts, &model.join("images.txt"), out)
}

/// Writes a COLMAP text model (`cameras.txt` with one PINHOLE camera per
/// frame, `images.txt`) of cameras given in the capture's convention, image
/// `k` named `names[k]`: the inverse of [`read_images`] (for tests and for
/// handing a capture to COLMAP tools).
pub fn write_colmap_model(cameras: &[Camera], names: &[String], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut cams = String::from("# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]\n");
    let mut imgs = String::from(
        "# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME\n# POINTS2D[] as (X, Y, POINT3D_ID)\n",
    );
    let flip = opencv_from_nerf_axes();
    for (k, (c, name)) in cameras.iter().zip(names).enumerate() {
        let i = &c.intrinsics;
        cams += &format!(
            "{} PINHOLE {} {} {:.17} {:.17} {:.17} {:.17}\n",
            k + 1,
            i.width,
            i.height,
            i.fl_x,
            i.fl_y,
            i.cx,
            i.cy
        );
        let camera_from_world = (c.world_from_camera * flip).inverse();
        let q = camera_from_world.rotation.quaternion();
        let t = camera_from_world.translation.vector;
        imgs += &format!(
            "{} {:.17} {:.17} {:.17} {:.17} {:.17} {:.17} {:.17} {} {name}\n\n",
            k + 1,
            q.w,
            q.i,
            q.j,
            q.k,
            t.x,
            t.y,
            t.z,
            k + 1
        );
    }
    let write = |file: &str, text: &str| {
        let p = dir.join(file);
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))
    };
    write("cameras.txt", &cams)?;
    write("images.txt", &imgs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera written as a COLMAP model and read back is the same camera;
    /// a point projects to the same pixel through both conventions.
    #[test]
    fn a_colmap_model_round_trips_the_cameras() {
        let k = Intrinsics::from_fov(64, 48, 0.8);
        let cams = [
            Camera::look_at(k, crate::Vec3::new(0.3, -3.0, 1.0), crate::Vec3::zeros()),
            Camera::look_at(k, crate::Vec3::new(-2.0, -2.2, 0.8), crate::Vec3::new(0.1, 0.0, 0.2)),
        ];
        let names = vec!["0/a.png".to_string(), "1/b.png".to_string()];
        let dir = tempfile::tempdir().expect("tmp");
        write_colmap_model(&cams, &names, dir.path()).expect("write");
        let read = read_images(&dir.path().join("images.txt")).expect("images");
        let intr = read_cameras(&dir.path().join("cameras.txt")).expect("cameras");
        assert_eq!(read.len(), 2);
        for (c, r) in cams.iter().zip(&read) {
            let back = Camera {
                intrinsics: intr[&r.camera_id].intrinsics,
                world_from_camera: r.world_from_camera,
            };
            let p = crate::Vec3::new(0.2, -0.1, 0.3);
            let (a, b) = (c.project(&p).expect("in front"), back.project(&p).expect("in front"));
            assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9, "{a:?} vs {b:?}");
        }
    }

    /// A model with an unknown camera model is refused with the line.
    #[test]
    fn unknown_camera_models_are_refused() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("cameras.txt");
        std::fs::write(&p, "# c\n1 FISHEYE 64 48 1 2 3 4\n").expect("write");
        let e = read_cameras(&p).expect_err("fisheye").to_string();
        assert!(e.contains("line 2") && e.contains("FISHEYE"), "{e}");
    }
}
