//! Re-posed copies of dataset samples: the same sample with its input
//! cameras carried into another world frame by a similarity, as a capture
//! from a phone and COLMAP arrives (arbitrary origin, scale and up). The
//! ground truth stays in the object frame and records the similarity as
//! `capture_from_object` (FORMATS.md), so that `art eval` scores a
//! reconstruction of the re-posed capture in the truth's frame; the novel
//! and supervision views stay in the object frame (they are the truth's
//! and training's, not the capture's). Optionally the input views are also
//! re-cropped to another size and aspect (each image scaled up or down to
//! fit, centred, padded with the background; the intrinsics follow), as a
//! phone's 4:3 photographs arrive.

use crate::sample::DataError;
use art_core::atomic::AtomicDir;
use art_core::{Similarity, Vec3};
use rand::Rng;
use std::path::Path;

/// A random similarity for re-posing: scale log-uniform in `[0.1, 10]`,
/// translation uniform in `[-100, 100]³`, rotation uniform (a random unit
/// quaternion; "up" is found again from the cameras, so any rotation is
/// fair).
pub fn random_similarity(rng: &mut impl Rng) -> Similarity {
    let scale = 10f64.powf(rng.random_range(-1.0..=1.0));
    let translation = Vec3::from_fn(|_, _| rng.random_range(-100.0..=100.0));
    let q = loop {
        let v = nalgebra::Vector4::from_fn(|_, _| rng.random_range(-1.0..=1.0f64));
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            break nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::from_vector(
                v / n,
            ));
        }
    };
    Similarity { rotation: q.to_rotation_matrix(), translation, scale }
}

/// Copies the sample at `sample` to `out` (atomically) with every input
/// frame's `transform_matrix` carried by `capture_from_object`, and
/// `gt/parts.json` recording it (`None`: the frame is kept); with
/// `recrop`, the input views are also re-cropped to that `(width, height)`
/// ([`recrop_frames`]).
pub fn repose_sample(
    sample: &Path,
    capture_from_object: Option<&Similarity>,
    recrop: Option<(u32, u32)>,
    out: &Path,
) -> Result<(), DataError> {
    let atomic = AtomicDir::create(out)?;
    copy_tree(sample, atomic.path())?;
    let json = atomic.path().join("transforms.json");
    let text = std::fs::read_to_string(&json).map_err(|e| art_core::Error::io(&json, e))?;
    let mut doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DataError::Invalid(format!("{}: {e}", json.display())))?;
    if let Some(size) = recrop {
        recrop_frames(&mut doc, atomic.path(), size)?;
    }
    let Some(capture_from_object) = capture_from_object else {
        write_json(&doc, &json)?;
        atomic.commit()?;
        return Ok(());
    };
    let frames = doc
        .get_mut("frames")
        .and_then(|f| f.as_array_mut())
        .ok_or_else(|| DataError::Invalid(format!("{}: no `frames` list", json.display())))?;
    for (i, frame) in frames.iter_mut().enumerate() {
        let bad = || {
            DataError::Invalid(format!(
                "{}: frames[{i}].transform_matrix is not 4×4",
                json.display()
            ))
        };
        let m: Vec<Vec<f64>> =
            serde_json::from_value(frame["transform_matrix"].clone()).map_err(|_| bad())?;
        if m.len() != 4 || m.iter().any(|r| r.len() != 4) {
            return Err(bad());
        }
        let r = nalgebra::Matrix3::from_fn(|a, b| m[a][b]);
        let t = Vec3::new(m[0][3], m[1][3], m[2][3]);
        let (r2, t2) =
            (capture_from_object.rotation.matrix() * r, capture_from_object.apply_point(&t));
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|a| vec![r2[(a, 0)], r2[(a, 1)], r2[(a, 2)], t2[a]])
            .chain(std::iter::once(m[3].clone()))
            .collect();
        frame["transform_matrix"] = serde_json::json!(rows);
    }
    write_json(&doc, &json)?;
    let parts = atomic.path().join("gt/parts.json");
    let mut gt = art_core::formats::parts_json::read_parts_json(&parts, false)?;
    gt.capture_from_object = Some(*capture_from_object);
    art_core::formats::parts_json::write_parts_json(&gt, &parts)?;
    atomic.commit()?;
    Ok(())
}

/// Re-crops the input views of the capture `doc` (its `transforms.json`,
/// in folder `root`, top-level intrinsics) to `width × height`: each image
/// and mask is scaled by the largest factor that fits (Catmull-Rom for
/// images, linear for masks), placed ([`placement`]) and padded (the
/// background colour, mask 0); the intrinsics are scaled and shifted to
/// match and written per frame. The frames' training extras (per-part
/// images, depth, part index), which keep the old size, are dropped from
/// the file.
pub fn recrop_frames(
    doc: &mut serde_json::Value,
    root: &Path,
    (width, height): (u32, u32),
) -> Result<(), DataError> {
    let json = root.join("transforms.json");
    let invalid = |m: String| DataError::Invalid(format!("{}: {m}", json.display()));
    let num = |key: &str| {
        doc.get(key)
            .and_then(|v| v.as_f64())
            .ok_or_else(|| invalid(format!("no top-level `{key}` to re-crop from")))
    };
    let (fx, fy, cx, cy, w, h) =
        (num("fl_x")?, num("fl_y")?, num("cx")?, num("cy")?, num("w")?, num("h")?);
    let bg: [f64; 3] = doc
        .get("background")
        .and_then(|b| serde_json::from_value(b.clone()).ok())
        .unwrap_or([1.0; 3]);
    let scale = (width as f64 / w).min(height as f64 / h);
    let (nw, nh) = ((w * scale).round() as u32, (h * scale).round() as u32);
    let (sx, sy) = (nw as f64 / w, nh as f64 / h);
    let frames = doc
        .get_mut("frames")
        .and_then(|f| f.as_array_mut())
        .ok_or_else(|| invalid("no `frames` list".into()))?;
    for (i, frame) in frames.iter_mut().enumerate() {
        if ["fl_x", "w"].iter().any(|k| frame.get(k).is_some()) {
            return Err(invalid(format!("frames[{i}] has its own intrinsics; not re-cropped")));
        }
        // The frame's image and mask, each read once: the mask places both.
        let mut views = vec![];
        for (key, mask) in [("file_path", false), ("mask_path", true)] {
            let Some(rel) = frame.get(key).and_then(|v| v.as_str()) else { continue };
            let path = root.join(rel);
            let img = image::open(&path)
                .map_err(|source| art_core::Error::Image { path: path.clone(), source })?;
            views.push((path, mask, img));
        }
        let (ox, oy) = match views.iter().find(|(_, mask, _)| *mask) {
            Some((_, _, img)) => placement(&img.to_luma8(), (width - nw, height - nh)),
            None => ((width - nw) / 2, (height - nh) / 2),
        };
        for (path, mask, img) in views {
            let alpha = img.color().has_alpha();
            let filter = if mask {
                image::imageops::FilterType::Triangle
            } else {
                image::imageops::FilterType::CatmullRom
            };
            let scaled = image::imageops::resize(&img.to_rgba8(), nw, nh, filter);
            let fill = if mask {
                image::Rgba([0, 0, 0, 255])
            } else {
                let c = bg.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8);
                image::Rgba([c[0], c[1], c[2], if alpha { 0 } else { 255 }])
            };
            let mut canvas = image::RgbaImage::from_pixel(width, height, fill);
            image::imageops::overlay(&mut canvas, &scaled, ox as i64, oy as i64);
            let out = image::DynamicImage::ImageRgba8(canvas);
            let out = match (mask, alpha) {
                (true, _) => image::DynamicImage::ImageLuma8(out.to_luma8()),
                (false, false) => image::DynamicImage::ImageRgb8(out.to_rgb8()),
                (false, true) => out,
            };
            out.save(&path).map_err(|source| art_core::Error::Image { path, source })?;
        }
        if let Some(f) = frame.as_object_mut() {
            for key in ["part_paths", "part_depth_paths", "depth_path", "partmask_path"] {
                f.remove(key);
            }
            f.insert("fl_x".into(), serde_json::json!(fx * sx));
            f.insert("fl_y".into(), serde_json::json!(fy * sy));
            f.insert("cx".into(), serde_json::json!(cx * sx + ox as f64));
            f.insert("cy".into(), serde_json::json!(cy * sy + oy as f64));
            f.insert("w".into(), serde_json::json!(width));
            f.insert("h".into(), serde_json::json!(height));
        }
    }
    Ok(())
}

/// Where a view scaled into a larger frame goes, `(x, y)` of its top-left
/// corner given the `(x, y)` room left: centred, except along an axis where
/// its mask touches one side of the image only: that side stays on the
/// frame's border. A real capture's object, cut by its image's border, is
/// cut at the border of whatever frame it was taken in; padding the cut
/// side would move the cut inside the picture, where it reads as the
/// object's own edge (docs/experiments.md, "The re-crop's cut").
pub fn placement(mask: &image::GrayImage, (room_x, room_y): (u32, u32)) -> (u32, u32) {
    let (w, h) = mask.dimensions();
    if w == 0 || h == 0 {
        return (room_x / 2, room_y / 2);
    }
    let on = |x: u32, y: u32| mask.get_pixel(x, y)[0] > 127;
    let touches_column = |x: u32| (0..h).any(|y| on(x, y));
    let touches_row = |y: u32| (0..w).any(|x| on(x, y));
    let place = |first: bool, last: bool, room: u32| match (first, last) {
        (true, false) => 0,
        (false, true) => room,
        _ => room / 2,
    };
    (
        place(touches_column(0), touches_column(w - 1), room_x),
        place(touches_row(0), touches_row(h - 1), room_y),
    )
}

fn write_json(doc: &serde_json::Value, json: &Path) -> Result<(), DataError> {
    let text = serde_json::to_string_pretty(doc)
        .map_err(|e| DataError::Invalid(format!("{}: {e}", json.display())))?;
    std::fs::write(json, text).map_err(|e| art_core::Error::io(json, e).into())
}

fn copy_tree(from: &Path, to: &Path) -> Result<(), DataError> {
    std::fs::create_dir_all(to).map_err(|e| art_core::Error::io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| art_core::Error::io(from, e))? {
        let entry = entry.map_err(|e| art_core::Error::io(from, e))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| art_core::Error::io(&src, e))?;
        }
    }
    Ok(())
}

/// Re-posed copies of `samples` under `out` (same folder names), the
/// similarities drawn in sample order from `seed` (with `keep_frame`,
/// drawn but not applied: a re-crop alone), the input views re-cropped to
/// `recrop` where given; returns the similarities drawn.
pub fn repose_dataset(
    samples: &[std::path::PathBuf],
    seed: u64,
    keep_frame: bool,
    recrop: Option<(u32, u32)>,
    out: &Path,
) -> Result<Vec<Similarity>, DataError> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut all = Vec::with_capacity(samples.len());
    for dir in samples {
        let s = random_similarity(&mut rng);
        let name = dir.file_name().map(std::path::PathBuf::from).unwrap_or_default();
        repose_sample(dir, (!keep_frame).then_some(&s), recrop, &out.join(name))?;
        all.push(s);
    }
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::{Camera, Intrinsics};

    /// A re-cropped view keeps its pixels where its new camera projects
    /// them: intrinsics scaled by the fit and shifted by the padding, the
    /// image and mask resampled to match, the training extras dropped.
    #[test]
    fn recropped_views_project_where_their_pixels_went() {
        let dir = tempfile::tempdir().expect("tmp");
        let root = dir.path();
        std::fs::create_dir_all(root.join("images")).expect("mkdir");
        let k = Intrinsics::from_fov(8, 8, 0.9);
        let mut mask = image::GrayImage::new(8, 8);
        for (x, y) in [(2, 2), (3, 2), (2, 3), (3, 3)] {
            mask.put_pixel(x, y, image::Luma([255]));
        }
        mask.save(root.join("images/m.png")).expect("mask");
        image::RgbImage::from_pixel(8, 8, image::Rgb([10, 20, 30]))
            .save(root.join("images/a.png"))
            .expect("image");
        let mut doc = serde_json::json!({
            "fl_x": k.fl_x, "fl_y": k.fl_y, "cx": k.cx, "cy": k.cy, "w": 8, "h": 8,
            "background": [1.0, 1.0, 1.0],
            "frames": [{"file_path": "images/a.png", "mask_path": "images/m.png",
                        "depth_path": "depth/a.png", "transform_matrix": []}],
        });
        recrop_frames(&mut doc, root, (16, 12)).expect("recrop");
        let f = &doc["frames"][0];
        assert!(f.get("depth_path").is_none());
        let num = |key: &str| f[key].as_f64().expect("number");
        let k2 = Intrinsics {
            fl_x: num("fl_x"),
            fl_y: num("fl_y"),
            cx: num("cx"),
            cy: num("cy"),
            width: 16,
            height: 12,
        };
        // The fit is 1.5 (8 → 12 rows), the padding 2 columns each side.
        let eye = art_core::Vec3::new(0.0, -3.0, 0.0);
        let (c1, c2) = (
            Camera::look_at(k, eye, art_core::Vec3::zeros()),
            Camera::look_at(k2, eye, art_core::Vec3::zeros()),
        );
        let p = art_core::Vec3::new(0.3, 0.1, -0.2);
        let ((u, v, _), (u2, v2, _)) =
            (c1.project(&p).expect("front"), c2.project(&p).expect("front"));
        assert!((u2 - (1.5 * u + 2.0)).abs() < 1e-9 && (v2 - 1.5 * v).abs() < 1e-9);
        let img = image::open(root.join("images/a.png")).expect("image").to_rgb8();
        assert_eq!(img.dimensions(), (16, 12));
        assert_eq!(img.get_pixel(0, 5).0, [255, 255, 255], "padding is the background");
        assert_eq!(img.get_pixel(8, 6).0, [10, 20, 30]);
        let m = image::open(root.join("images/m.png")).expect("mask").to_luma8();
        // Pixels [2, 4)² go to [3, 6)² scaled, then 2 columns right.
        assert!(m.get_pixel(6, 4).0[0] > 200 && m.get_pixel(1, 1).0[0] == 0);
    }

    /// A view is centred in the larger frame unless its mask is cut by one
    /// side of its image: that side stays on the frame's border.
    #[test]
    fn a_view_cut_by_one_side_keeps_that_side_on_the_border() {
        let square = |pixels: &[(u32, u32)]| {
            let mut m = image::GrayImage::new(8, 8);
            for &(x, y) in pixels {
                m.put_pixel(x, y, image::Luma([255]));
            }
            m
        };
        assert_eq!(placement(&square(&[(3, 3)]), (4, 0)), (2, 0), "inside: centred");
        assert_eq!(placement(&square(&[(0, 3)]), (4, 0)), (0, 0), "cut on the left");
        assert_eq!(placement(&square(&[(7, 3)]), (4, 0)), (4, 0), "cut on the right");
        assert_eq!(placement(&square(&[(0, 3), (7, 3)]), (4, 0)), (2, 0), "cut on both");
        assert_eq!(placement(&square(&[(3, 7)]), (0, 6)), (0, 6), "cut at the bottom");
    }
}
