//! What the importers (`art import colmap`, `art import nerfstudio`) share:
//! a list of posed images from another tool's files becomes a capture folder
//! (FORMATS.md, "A capture": `transforms.json`, `images/`, `masks/`). Each
//! image gets its articulation state (from a CSV, from the folder it is in,
//! or from the source file itself), is undistorted where its camera has lens
//! distortion (to a pinhole camera with the same focal lengths and principal
//! point: bilinear for images, nearest for masks), and is copied with its
//! mask. The world frame stays the source's: `art reconstruct` estimates the
//! object frame (`--normalise`).

use crate::camera::Intrinsics;
use crate::formats::capture::{matrix_from_rigid, write_transforms, FrameEntry, TransformsFile};
use crate::{Error, Isometry, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// OpenCV's lens distortion `k1, k2, p1, p2, k3` (all zero: a pinhole).
pub type Distortion = [f64; 5];

/// One posed image of a source model.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportFrame {
    /// Its name in the source (what a state CSV and `--masks` refer to).
    pub name: String,
    /// The image file.
    pub image: PathBuf,
    /// Its mask, where the source names one (object white).
    pub mask: Option<PathBuf>,
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
    /// Camera-to-world, NeRF camera axes (x right, y up, looking down −z).
    pub world_from_camera: Isometry,
    /// Its state, where the source gives one.
    pub state: Option<i64>,
}

/// Where each image's articulation state comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum States {
    /// A CSV of `image name,state` rows (a header row is allowed); a name
    /// matches the image's whole name or its file name.
    Csv(PathBuf),
    /// The folder each image is in, one folder per state, in name order
    /// (`open/IMG_1.jpg`, `shut/IMG_7.jpg`: `open` is 0, `shut` 1).
    Folders,
    /// The source file's own per-frame `state`.
    Given,
}

/// How to write the capture.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    pub states: States,
    /// A folder of masks by the images' names (or file names; a `.png`
    /// beside other extensions is found too), for frames the source gives
    /// none.
    pub masks: Option<PathBuf>,
    /// The capture's background colour (FORMATS.md).
    pub background: [f64; 3],
}

fn bad_row(path: &Path, line: usize, message: String) -> Error {
    Error::field(path, format!("line {line}"), message)
}

/// The state of each frame, by name, or the error naming the first frame
/// without one (`source` is the model file, for that error).
fn frame_states(states: &States, frames: &[ImportFrame], source: &Path) -> Result<Vec<i64>> {
    let file_name = |n: &str| Path::new(n).file_name().map(|f| f.to_string_lossy().to_string());
    let folder = |n: &str| {
        Path::new(n).parent().and_then(|p| p.file_name()).map(|f| f.to_string_lossy().to_string())
    };
    match states {
        States::Csv(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            let mut map = BTreeMap::new();
            for (n, line) in text.lines().enumerate() {
                let line = line.trim();
                if line.is_empty() || line.starts_with('#') {
                    continue;
                }
                let Some((name, state)) = line.rsplit_once(',') else {
                    return Err(bad_row(path, n + 1, "expected `image name,state`".into()));
                };
                match state.trim().parse::<i64>() {
                    Ok(s) if s >= 0 => {
                        map.insert(name.trim().to_string(), s);
                    }
                    _ if n == 0 => {} // a header
                    _ => {
                        return Err(bad_row(
                            path,
                            n + 1,
                            format!("state `{}` is not an integer ≥ 0", state.trim()),
                        ))
                    }
                }
            }
            frames
                .iter()
                .map(|f| {
                    map.get(&f.name)
                        .or_else(|| file_name(&f.name).and_then(|n| map.get(&n)))
                        .copied()
                        .ok_or_else(|| {
                            Error::field(path, f.name.clone(), "the image has no state row")
                        })
                })
                .collect()
        }
        States::Folders => {
            let mut folders: Vec<String> = frames.iter().filter_map(|f| folder(&f.name)).collect();
            folders.sort();
            folders.dedup();
            frames
                .iter()
                .map(|f| {
                    folder(&f.name)
                        .and_then(|d| folders.iter().position(|x| *x == d))
                        .map(|s| s as i64)
                        .ok_or_else(|| {
                            Error::field(
                                source,
                                f.name.clone(),
                                "the image is in no state folder (--state-dirs wants names like \
                                 `open/IMG_1.jpg`)",
                            )
                        })
                })
                .collect()
        }
        States::Given => frames
            .iter()
            .map(|f| {
                f.state.ok_or_else(|| {
                    Error::field(
                        source,
                        f.name.clone(),
                        "the frame has no `state`: say which state each image shows with \
                         --states STATES.csv or --state-dirs",
                    )
                })
            })
            .collect(),
    }
}

/// OpenCV's distortion of normalised image coordinates.
pub fn distort(x: f64, y: f64, d: &Distortion) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = *d;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// The image undistorted to the pinhole camera `k` (bilinear, or nearest
/// for masks); pixels whose source falls outside are black.
fn undistort(
    img: &image::RgbaImage,
    k: &Intrinsics,
    d: &Distortion,
    nearest: bool,
) -> image::RgbaImage {
    let (w, h) = img.dimensions();
    image::RgbaImage::from_fn(w, h, |u, v| {
        let x = (u as f64 + 0.5 - k.cx) / k.fl_x;
        let y = (v as f64 + 0.5 - k.cy) / k.fl_y;
        let (xd, yd) = distort(x, y, d);
        let (sx, sy) = (xd * k.fl_x + k.cx - 0.5, yd * k.fl_y + k.cy - 0.5);
        if nearest {
            let (ix, iy) = (sx.round(), sy.round());
            if ix < 0.0 || iy < 0.0 || ix >= w as f64 || iy >= h as f64 {
                return image::Rgba([0, 0, 0, 255]);
            }
            return *img.get_pixel(ix as u32, iy as u32);
        }
        let (x0, y0) = (sx.floor(), sy.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= w as f64 || y0 + 1.0 >= h as f64 {
            return image::Rgba([0, 0, 0, 255]);
        }
        let (fx, fy) = (sx - x0, sy - y0);
        let p = |dx: u32, dy: u32| img.get_pixel(x0 as u32 + dx, y0 as u32 + dy).0;
        let (a, b, c, e) = (p(0, 0), p(1, 0), p(0, 1), p(1, 1));
        image::Rgba(std::array::from_fn(|ch| {
            let top = a[ch] as f64 * (1.0 - fx) + b[ch] as f64 * fx;
            let bottom = c[ch] as f64 * (1.0 - fx) + e[ch] as f64 * fx;
            (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8
        }))
    })
}

/// The mask of image `name` in `dir`: the same name, its file name, or
/// either with `.png`.
fn find_mask(dir: &Path, name: &str) -> Option<PathBuf> {
    let file = Path::new(name).file_name().map(PathBuf::from).unwrap_or_default();
    [dir.join(name), dir.join(Path::new(name).with_extension("png")), dir.join(&file)]
        .into_iter()
        .chain(std::iter::once(dir.join(file.with_extension("png"))))
        .find(|p| p.is_file())
}

/// Writes the capture `out/` (transforms.json, images/, masks/) from the
/// frames of a source model (`source`, named in errors); returns the number
/// of frames. Every frame must have a state; nothing is left behind on an
/// error.
pub fn write_capture(
    frames: &[ImportFrame],
    opts: &ImportOptions,
    source: &Path,
    out: &Path,
) -> Result<usize> {
    if frames.is_empty() {
        return Err(Error::field(source, "frames", "no posed image"));
    }
    let states = frame_states(&opts.states, frames, source)?;
    let atomic = crate::atomic::AtomicDir::create(out)?;
    let root = atomic.path();
    for sub in ["images", "masks"] {
        std::fs::create_dir_all(root.join(sub)).map_err(|e| Error::io(root.join(sub), e))?;
    }
    let open =
        |p: &Path| image::open(p).map_err(|source| Error::Image { path: p.to_path_buf(), source });
    let save = |img: image::DynamicImage, rel: &str| {
        let p = root.join(rel);
        img.save(&p).map_err(|source| Error::Image { path: p.clone(), source })
    };
    let mut entries = vec![];
    for (i, (frame, state)) in frames.iter().zip(states).enumerate() {
        let source_image = open(&frame.image)?;
        let alpha = source_image.color().has_alpha();
        let rgba = source_image.to_rgba8();
        let k = frame.intrinsics;
        if rgba.dimensions() != (k.width, k.height) {
            return Err(Error::field(
                &frame.image,
                "size",
                format!(
                    "is {:?}, its camera in {} says {}×{}",
                    rgba.dimensions(),
                    source.display(),
                    k.width,
                    k.height
                ),
            ));
        }
        let distorted = frame.distortion.iter().any(|v| *v != 0.0);
        let fix = |img: image::RgbaImage, nearest: bool| {
            if distorted {
                undistort(&img, &k, &frame.distortion, nearest)
            } else {
                img
            }
        };
        // Saved as they came (RGB, or RGBA whose alpha is a mask), masks as grey.
        let file = format!("images/f{i:04}.png");
        let fixed = image::DynamicImage::ImageRgba8(fix(rgba, false));
        save(if alpha { fixed } else { image::DynamicImage::ImageRgb8(fixed.to_rgb8()) }, &file)?;
        let mask_file = match (&frame.mask, &opts.masks) {
            (Some(m), _) => Some(m.clone()),
            (None, Some(dir)) => Some(find_mask(dir, &frame.name).ok_or_else(|| {
                Error::io(
                    dir.join(&frame.name),
                    std::io::Error::new(std::io::ErrorKind::NotFound, "no mask for this image"),
                )
            })?),
            (None, None) => None,
        };
        let mask_path = match mask_file {
            None => None,
            Some(m) => {
                let rel = format!("masks/f{i:04}.png");
                let mask = image::DynamicImage::ImageRgba8(fix(open(&m)?.to_rgba8(), true));
                save(image::DynamicImage::ImageLuma8(mask.to_luma8()), &rel)?;
                Some(rel)
            }
        };
        entries.push(FrameEntry {
            file_path: file,
            mask_path,
            state: Some(state),
            transform_matrix: matrix_from_rigid(&frame.world_from_camera),
            fl_x: Some(k.fl_x),
            fl_y: Some(k.fl_y),
            cx: Some(k.cx),
            cy: Some(k.cy),
            w: Some(k.width),
            h: Some(k.height),
            ..Default::default()
        });
    }
    let n = entries.len();
    let file =
        TransformsFile { background: Some(opts.background), frames: entries, ..Default::default() };
    write_transforms(&file, &root.join("transforms.json"))?;
    atomic.commit()?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(name: &str, state: Option<i64>) -> ImportFrame {
        ImportFrame {
            name: name.to_string(),
            image: PathBuf::from(name),
            mask: None,
            intrinsics: Intrinsics::from_fov(8, 8, 0.8),
            distortion: [0.0; 5],
            world_from_camera: Isometry::identity(),
            state,
        }
    }

    /// OpenCV's distortion with zero coefficients is the identity, and each
    /// radial coefficient scales by its power of r².
    #[test]
    fn distortion_is_opencvs() {
        assert_eq!(distort(0.3, -0.2, &[0.0; 5]), (0.3, -0.2));
        let (x, _) = distort(0.5, 0.0, &[0.1, 0.0, 0.0, 0.0, 0.0]);
        assert!((x - 0.5 * (1.0 + 0.1 * 0.25)).abs() < 1e-12);
        let (x, _) = distort(0.5, 0.0, &[0.0, 0.0, 0.0, 0.0, 0.2]);
        assert!((x - 0.5 * (1.0 + 0.2 * 0.25f64.powi(3))).abs() < 1e-12);
    }

    /// States come from the folder an image is in (in name order), from a
    /// CSV by whole name or file name, or from the source; a frame without
    /// one is an error that names it.
    #[test]
    fn states_from_folders_csv_or_the_source() {
        let src = Path::new("model.txt");
        let frames = [frame("images/shut/a.png", Some(1)), frame("images/open/b.png", None)];
        assert_eq!(frame_states(&States::Folders, &frames, src).expect("dirs"), [1, 0]);
        let e = frame_states(&States::Given, &frames, src).expect_err("no state").to_string();
        assert!(e.contains("images/open/b.png") && e.contains("--states"), "{e}");
        let dir = tempfile::tempdir().expect("tmp");
        let csv = dir.path().join("states.csv");
        std::fs::write(&csv, "image,state\nimages/shut/a.png,0\nb.png,1\n").expect("write");
        assert_eq!(frame_states(&States::Csv(csv.clone()), &frames, src).expect("csv"), [0, 1]);
        std::fs::write(&csv, "image,state\na.png,0\n").expect("write");
        let e = frame_states(&States::Csv(csv), &frames, src).expect_err("missing").to_string();
        assert!(e.contains("b.png") && e.contains("no state row"), "{e}");
        let flat = [frame("a.png", None)];
        assert!(frame_states(&States::Folders, &flat, src).is_err());
    }
}
