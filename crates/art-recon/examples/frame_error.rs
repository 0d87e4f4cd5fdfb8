//! How far `art_recon::frame::estimate_object_frame` lands from the truth on
//! re-posed samples (`art repose DATA -o OUT`, whose `gt/parts.json` records
//! the true `capture_from_object`).
//!
//! `cargo run --release -p art-recon --example frame_error -- OUT`
//!
//! Per sample and on average: the rotation error (degrees), the centre's
//! error in object radii, and the estimated scale over the true one. As
//! `art reconstruct` estimates it, the heading turned onto the images'
//! edges where they agree (`art_recon::edges`); `EDGES=0` in the
//! environment leaves the silhouettes' heading.

use anyhow::{bail, Context, Result};
use art_core::formats::capture::Capture;
use art_core::formats::parts_json::read_parts_json;
use art_recon::edges::turn_frame_to_edges;
use art_recon::frame::estimate_object_frame;
use art_recon::READ_MAX_SIDE;
use std::path::Path;

fn main() -> Result<()> {
    let Some(root) = std::env::args().nth(1) else {
        bail!("usage: frame_error RE-POSED-DATA");
    };
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .with_context(|| format!("reading {root}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("gt").join("parts.json").exists())
        .collect();
    dirs.sort();
    let (mut rot, mut centre, mut scale) = (vec![], vec![], vec![]);
    println!("{:<32} {:>8} {:>8} {:>7}  front from", "sample", "rot °", "centre r", "scale");
    for dir in &dirs {
        let (r, c, s, from) = sample_error(dir).with_context(|| format!("{}", dir.display()))?;
        let name = dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        println!("{name:<32} {r:>8.2} {c:>8.3} {s:>7.3}  {from}");
        rot.push(r);
        centre.push(c);
        scale.push(s);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let over = rot.iter().filter(|&&r| r > 15.0).count();
    println!(
        "mean over {}: rotation {:.2}° (worst {:.1}°, {over} over 15°), centre {:.3} r (worst \
         {:.3}), scale {:.3}–{:.3} (mean |log| {:.3})",
        dirs.len(),
        mean(&rot),
        max(&rot),
        mean(&centre),
        max(&centre),
        scale.iter().copied().fold(f64::INFINITY, f64::min),
        max(&scale),
        mean(&scale.iter().map(|s| s.ln().abs()).collect::<Vec<_>>()),
    );
    Ok(())
}

/// (rotation error in degrees, centre error in object radii, scale ratio,
/// where the front came from).
fn sample_error(dir: &Path) -> Result<(f64, f64, f64, &'static str)> {
    let gt = read_parts_json(&dir.join("gt").join("parts.json"), false)?;
    let truth = gt.capture_from_object.context("gt/parts.json has no capture_from_object")?;
    let cap = Capture::read(dir)?;
    let (mut owned, mut rgbs) = (vec![], vec![]);
    for i in 0..cap.frames.len() {
        let (img, camera) = cap.load_image_at_most(i, READ_MAX_SIDE)?;
        let mask = img.mask.context("a frame without a mask")?;
        owned.push((mask, img.width as usize, img.height as usize, camera));
        rgbs.push(img.rgb);
    }
    let states: Vec<usize> = cap.frames.iter().map(|f| f.state).collect();
    let frames: Vec<_> = owned.iter().map(|(m, w, h, c)| (m.as_slice(), *w, *h, c)).collect();
    let mut estimated =
        estimate_object_frame(&frames, &states, gt.radius, None).map_err(|m| anyhow::anyhow!(m))?;
    // As `art reconstruct` does: the heading from the images' edges where
    // they agree; EDGES=0 leaves the silhouettes' estimate.
    if std::env::var("EDGES").map_or(true, |v| v != "0") {
        let rgb: Vec<&[f32]> = rgbs.iter().map(|r| r.as_slice()).collect();
        turn_frame_to_edges(&mut estimated, &frames, &rgb);
    }
    let est = estimated.capture_from_object;
    let rot = (truth.rotation.inverse() * est.rotation).angle().to_degrees();
    let centre = (est.translation - truth.translation).norm() / (truth.scale * gt.radius);
    Ok((rot, centre, est.scale / truth.scale, estimated.front_from))
}
