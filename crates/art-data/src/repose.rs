//! Re-posed copies of dataset samples: the same sample with its input
//! cameras carried into another world frame by a similarity, as a capture
//! from a phone and COLMAP arrives (arbitrary origin, scale and up). The
//! ground truth stays in the object frame and records the similarity as
//! `capture_from_object` (FORMATS.md), so that `art eval` scores a
//! reconstruction of the re-posed capture in the truth's frame; the novel
//! and supervision views stay in the object frame (they are the truth's
//! and training's, not the capture's).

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
/// `gt/parts.json` recording it.
pub fn repose_sample(
    sample: &Path,
    capture_from_object: &Similarity,
    out: &Path,
) -> Result<(), DataError> {
    let atomic = AtomicDir::create(out)?;
    copy_tree(sample, atomic.path())?;
    let json = atomic.path().join("transforms.json");
    let text = std::fs::read_to_string(&json).map_err(|e| art_core::Error::io(&json, e))?;
    let mut doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DataError::Invalid(format!("{}: {e}", json.display())))?;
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
    let text = serde_json::to_string_pretty(&doc)
        .map_err(|e| DataError::Invalid(format!("{}: {e}", json.display())))?;
    std::fs::write(&json, text).map_err(|e| art_core::Error::io(&json, e))?;
    let parts = atomic.path().join("gt/parts.json");
    let mut gt = art_core::formats::parts_json::read_parts_json(&parts, false)?;
    gt.capture_from_object = Some(*capture_from_object);
    art_core::formats::parts_json::write_parts_json(&gt, &parts)?;
    atomic.commit()?;
    Ok(())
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
/// similarities drawn in sample order from `seed`; returns them.
pub fn repose_dataset(
    samples: &[std::path::PathBuf],
    seed: u64,
    out: &Path,
) -> Result<Vec<Similarity>, DataError> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut all = Vec::with_capacity(samples.len());
    for dir in samples {
        let s = random_similarity(&mut rng);
        let name = dir.file_name().map(std::path::PathBuf::from).unwrap_or_default();
        repose_sample(dir, &s, &out.join(name))?;
        all.push(s);
    }
    Ok(all)
}
