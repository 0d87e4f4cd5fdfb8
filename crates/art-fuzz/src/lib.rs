//! Mutation fuzzing of the readers that take a user's files: a seed corpus
//! of valid files (the example object's `parts.json`, `object.urdf` and OBJ
//! meshes, a two-frame capture's `transforms.json`, a small model's
//! safetensors weights), mutated at random — bit flips, deleted, repeated or
//! spliced ranges, truncation, and numbers swapped for `nan`, `1e309`, `-1`
//! and the like — and fed to the reader. A case fails when the reader
//! panics, or when it accepts the file but what it returns breaks the
//! reader's promise (a non-finite number, an index out of range, more frames
//! than the cap). Deterministic: the same seed and case count give the same
//! cases.
//!
//! `cargo run --release -p art-fuzz -- --reader obj --seconds 600` runs one
//! reader for a time budget; `tests/fuzz.rs` runs every reader for a fixed
//! number of cases in `cargo test`.

use art_core::formats::capture::{Capture, MAX_FRAMES};
use art_core::formats::{obj, parts_json, urdf};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The readers under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reader {
    /// `Capture::read` and every frame's `load_image`.
    Transforms,
    /// `read_parts_json` with its meshes.
    PartsJson,
    /// `read_obj`.
    Obj,
    /// `read_urdf_joints`.
    Urdf,
    /// `checkpoint::load` of a small model (with a config whose checksum
    /// fits the mutated bytes, so that the safetensors parser is reached).
    Safetensors,
}

impl Reader {
    pub const ALL: [Reader; 5] =
        [Reader::Transforms, Reader::PartsJson, Reader::Obj, Reader::Urdf, Reader::Safetensors];

    pub fn name(self) -> &'static str {
        match self {
            Reader::Transforms => "transforms",
            Reader::PartsJson => "parts-json",
            Reader::Obj => "obj",
            Reader::Urdf => "urdf",
            Reader::Safetensors => "safetensors",
        }
    }

    pub fn from_name(name: &str) -> Option<Reader> {
        Reader::ALL.into_iter().find(|r| r.name() == name)
    }

    /// Whether the reader reads text (then numbers are mutated as tokens too).
    fn is_text(self) -> bool {
        self != Reader::Safetensors
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FuzzError {
    #[error("setting up the seed corpus: {0}")]
    Setup(String),
}

/// What a run found.
#[derive(Debug, Clone, Default)]
pub struct FuzzReport {
    pub cases: usize,
    /// Cases the reader accepted.
    pub accepted: usize,
    /// Cases the reader refused with an error (as it should for most).
    pub refused: usize,
    /// Panics and broken promises: (what, the input saved under the run's
    /// failure folder).
    pub failures: Vec<(String, PathBuf)>,
}

/// A run's budget: stop after `cases` cases or `time`, whichever is first.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    pub cases: usize,
    pub time: Duration,
}

/// The file under test and the folder around it.
struct Target {
    _dir: tempfile::TempDir,
    /// The file the mutated bytes are written to.
    file: PathBuf,
    /// The valid bytes to start from.
    seed: Vec<u8>,
    device: burn::tensor::Device,
}

fn setup(reader: Reader) -> Result<Target, FuzzError> {
    let bad = |e: &dyn std::fmt::Display| FuzzError::Setup(e.to_string());
    let dir = tempfile::tempdir().map_err(|e| bad(&e))?;
    let root = dir.path().to_path_buf();
    let device = burn::tensor::Device::flex();
    let example = root.join("example");
    let file = match reader {
        Reader::Transforms => write_capture(&root).map_err(|e| bad(&e))?,
        Reader::PartsJson | Reader::Obj | Reader::Urdf => {
            let obj = art_core::example::example_object();
            art_core::formats::write_object_folder(&obj, &example, "example")
                .map_err(|e| bad(&e))?;
            match reader {
                Reader::PartsJson => example.join("parts.json"),
                Reader::Obj => example.join("meshes/part_1.obj"),
                _ => example.join("object.urdf"),
            }
        }
        Reader::Safetensors => {
            let model = art_model::ArtModel::new(&small_model(), &device).map_err(|e| bad(&e))?;
            let path = root.join("model.safetensors");
            art_model::checkpoint::save(&model, &path).map_err(|e| bad(&e))?;
            path
        }
    };
    let seed = std::fs::read(&file).map_err(|e| bad(&e))?;
    Ok(Target { _dir: dir, file, seed, device })
}

/// A small network: its weights file is ~100 kB, so a case takes
/// milliseconds.
fn small_model() -> art_model::ModelConfig {
    art_model::ModelConfig {
        blocks: 1,
        dim: 16,
        heads: 1,
        slots: 2,
        plane_grid: 1,
        plane_upsample: 1,
        plane_channels: 2,
        plane_refine: 0,
        image_size: 16,
        patch_size: 8,
        ..art_model::ModelConfig::tiny()
    }
}

/// A two-frame, two-state capture of 8×8 images with masks.
fn write_capture(root: &Path) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let cap = root.join("capture");
    std::fs::create_dir_all(cap.join("images"))?;
    std::fs::create_dir_all(cap.join("masks"))?;
    for i in 0..2 {
        let img =
            image::RgbImage::from_fn(8, 8, |x, y| image::Rgb([(x * 30) as u8, (y * 30) as u8, 90]));
        img.save(cap.join(format!("images/frame_{i}.png")))?;
        let mask =
            image::GrayImage::from_fn(8, 8, |x, _| image::Luma([if x > 2 { 255 } else { 0 }]));
        mask.save(cap.join(format!("masks/frame_{i}.png")))?;
    }
    let text = r#"{
  "fl_x": 10.0, "fl_y": 10.0, "cx": 4.0, "cy": 4.0, "w": 8, "h": 8,
  "part_count": 2,
  "background": [1.0, 1.0, 1.0],
  "frames": [
    {"file_path": "images/frame_0.png", "mask_path": "masks/frame_0.png", "state": 0,
     "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]},
    {"file_path": "images/frame_1", "mask_path": "masks/frame_1.png", "state": 1, "fl_x": 12.5,
     "transform_matrix": [[0, 0, 1, 3], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]}
  ]
}"#;
    let json = cap.join("transforms.json");
    std::fs::write(&json, text)?;
    Ok(json)
}

/// Tokens that break careless number handling.
const TOKENS: [&str; 16] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "-1",
    "0",
    "1e-320",
    "4294967296",
    "18446744073709551616",
    "-0",
    "\"x\"",
    "null",
    "[]",
    "",
];

/// One mutation of `bytes`, in place.
fn mutate(rng: &mut ChaCha8Rng, bytes: &mut Vec<u8>, seed: &[u8], text: bool) {
    let n = bytes.len();
    let choice = rng.random_range(0..if text { 7 } else { 5 });
    match (choice, n) {
        (_, 0) => bytes.extend_from_slice(&seed[..rng.random_range(0..=seed.len())]),
        (0, _) => {
            for _ in 0..rng.random_range(1..=8) {
                let i = rng.random_range(0..n);
                bytes[i] ^= 1 << rng.random_range(0..8);
            }
        }
        (1, _) => {
            let i = rng.random_range(0..n);
            bytes[i] = [0u8, 0xff, 0x7f, 0x80, b'-', b'.', b'e', b'9'][rng.random_range(0..8)];
        }
        (2, _) => {
            let a = rng.random_range(0..n);
            let b = (a + rng.random_range(1..=64)).min(n);
            bytes.drain(a..b);
        }
        (3, _) => {
            let a = rng.random_range(0..n);
            let b = (a + rng.random_range(1..=64)).min(n);
            let piece: Vec<u8> = bytes[a..b].to_vec();
            let at = rng.random_range(0..=n);
            bytes.splice(at..at, piece);
        }
        (4, _) => bytes.truncate(rng.random_range(0..n)),
        _ => {
            // A number (or word) swapped for a token, or a token inserted.
            let at = rng.random_range(0..n);
            let is_num = |c: u8| c.is_ascii_digit() || c == b'.' || c == b'-' || c == b'e';
            let start = (0..=at).rev().find(|&i| !is_num(bytes[i])).map_or(0, |i| i + 1);
            let end = (at..n).find(|&i| !is_num(bytes[i])).unwrap_or(n);
            let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            if choice == 5 && start < end {
                bytes.splice(start..end, token.iter().copied());
            } else {
                bytes.splice(at..at, token.iter().copied());
            }
        }
    }
}

/// Runs the reader on the file as it is now; `Ok(true)` when it accepted the
/// file, `Ok(false)` when it refused it with an error, `Err` with what broke.
fn check(reader: Reader, t: &Target) -> Result<bool, String> {
    let finite3 = |v: &[f64]| v.iter().all(|x| x.is_finite());
    match reader {
        Reader::Transforms => {
            let Ok(cap) = Capture::read(&t.file) else { return Ok(false) };
            if cap.frames.is_empty() || cap.frames.len() > MAX_FRAMES {
                return Err(format!("{} frames accepted", cap.frames.len()));
            }
            for (i, f) in cap.frames.iter().enumerate() {
                let k = &f.camera.intrinsics;
                let nums = [k.fl_x, k.fl_y, k.cx, k.cy];
                if !finite3(&nums) || k.fl_x <= 0.0 || k.fl_y <= 0.0 {
                    return Err(format!("frame {i}: intrinsics {nums:?} accepted"));
                }
                if !f.camera.world_from_camera.to_homogeneous().iter().all(|x| x.is_finite()) {
                    return Err(format!("frame {i}: a non-finite pose accepted"));
                }
                if let Ok(img) = cap.load_image(i) {
                    if (img.width, img.height) != (k.width, k.height) {
                        return Err(format!("frame {i}: image size differs from the camera"));
                    }
                }
            }
            Ok(true)
        }
        Reader::PartsJson => {
            let Ok(obj) = parts_json::read_parts_json(&t.file, true) else { return Ok(false) };
            for (k, p) in obj.parts.iter().enumerate() {
                let b = [p.bbox.center.as_slice(), p.bbox.size.as_slice()].concat();
                if !finite3(&b) || !finite3(&p.values) {
                    return Err(format!("part {k}: a non-finite box or value accepted"));
                }
                if let Some(j) = &p.joint {
                    if !finite3(j.axis.as_slice())
                        || !finite3(j.pivot.as_slice())
                        || !finite3(&j.limits)
                    {
                        return Err(format!("part {k}: a non-finite joint accepted"));
                    }
                }
                if let Some(m) = &p.mesh {
                    check_mesh(m).map_err(|e| format!("part {k}: {e}"))?;
                }
            }
            Ok(true)
        }
        Reader::Obj => {
            let Ok(m) = obj::read_obj(&t.file) else { return Ok(false) };
            check_mesh(&m)?;
            Ok(true)
        }
        Reader::Urdf => {
            let Ok(joints) = urdf::read_urdf_joints(&t.file) else { return Ok(false) };
            for j in &joints {
                if !finite3(j.origin.as_slice()) || !finite3(j.axis.as_slice()) {
                    return Err(format!("joint {}: a non-finite origin or axis accepted", j.name));
                }
            }
            Ok(true)
        }
        Reader::Safetensors => {
            // The config's checksum fits the mutated bytes: the parser runs.
            let cfg = small_model();
            if art_model::checkpoint::write_config(&cfg, &t.file).is_err() {
                return Ok(false);
            }
            Ok(art_model::checkpoint::load(&t.file, Some(&cfg), &t.device).is_ok())
        }
    }
}

fn check_mesh(m: &art_core::mesh::TriMesh) -> Result<(), String> {
    if m.triangles.is_empty() {
        return Err("a mesh without triangles accepted".into());
    }
    if !m.positions.iter().flatten().all(|x| x.is_finite()) {
        return Err("a non-finite vertex accepted".into());
    }
    if let Some(uv) = &m.uvs {
        if uv.len() != m.positions.len() || !uv.iter().flatten().all(|x| x.is_finite()) {
            return Err("bad texture coordinates accepted".into());
        }
    }
    if let Some(c) = &m.colors {
        if c.len() != m.positions.len() || !c.iter().flatten().all(|x| x.is_finite()) {
            return Err("bad vertex colours accepted".into());
        }
    }
    let n = m.positions.len() as u32;
    if m.triangles.iter().flatten().any(|&i| i >= n) {
        return Err("a triangle index out of range accepted".into());
    }
    Ok(())
}

/// Fuzzes `reader` from `seed` within `budget`; failing inputs are saved
/// under `failures_dir` (as `READER-CASE.bin`).
pub fn run(
    reader: Reader,
    seed: u64,
    budget: Budget,
    failures_dir: &Path,
) -> Result<FuzzReport, FuzzError> {
    let target = setup(reader)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (reader as u64) << 32);
    let mut corpus: Vec<Vec<u8>> = vec![target.seed.clone()];
    let mut report = FuzzReport::default();
    let start = Instant::now();
    // Panics are caught and counted; their message is not printed per case.
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    while report.cases < budget.cases && start.elapsed() < budget.time {
        let mut bytes = corpus[rng.random_range(0..corpus.len())].clone();
        for _ in 0..rng.random_range(1..=4) {
            mutate(&mut rng, &mut bytes, &target.seed, reader.is_text());
        }
        if std::fs::write(&target.file, &bytes).is_err() {
            continue;
        }
        report.cases += 1;
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| check(reader, &target)));
        let failure = match outcome {
            Ok(Ok(true)) => {
                report.accepted += 1;
                if corpus.len() < 256 {
                    corpus.push(bytes.clone());
                }
                None
            }
            Ok(Ok(false)) => {
                report.refused += 1;
                None
            }
            Ok(Err(broken)) => Some(broken),
            Err(panic) => Some(format!(
                "panicked: {}",
                panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default()
            )),
        };
        if let Some(what) = failure {
            let _ = std::fs::create_dir_all(failures_dir);
            let path = failures_dir.join(format!("{}-{}.bin", reader.name(), report.cases));
            let _ = std::fs::write(&path, &bytes);
            report.failures.push((what, path));
        }
    }
    std::panic::set_hook(previous_hook);
    Ok(report)
}
