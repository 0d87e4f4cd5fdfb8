//! `art reconstruct`: an articulated object from a capture folder, with the
//! given or the bundled weights: parts.json, object.urdf, meshes/,
//! object.glb, field.safetensors, timings.json (and, with --view, view.html).

use super::common::{progress_bar, ReconFlags};
use anyhow::{Context, Result};
use art_core::atomic::claim_output;
use std::path::{Path, PathBuf};

/// Arguments of `art reconstruct`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Capture folder (transforms.json, images/, optional masks/).
    pub capture: PathBuf,
    /// Number of parts with the base, or `auto` (default: the capture's part_count, else auto).
    #[arg(long)]
    pub parts: Option<String>,
    #[command(flatten)]
    pub recon: ReconFlags,
    /// When to estimate the object frame from the capture (the centre where
    /// the cameras aim, the size and the front from the box that the
    /// silhouettes touch, up from the cameras): `auto` when the capture is
    /// not in FORMATS.md's object frame, `always`, or `never` (such a
    /// capture is then refused). The result is recorded in parts.json as
    /// `capture_from_object`.
    #[arg(long, value_enum, default_value_t = Normalise::Auto)]
    pub normalise: Normalise,
    /// The frame of the outputs: `object` (FORMATS.md's, with
    /// `capture_from_object` recorded), or `capture` (parts.json, URDF,
    /// meshes and GLB carried back to where the object stood in the
    /// capture, in its units; field.safetensors, which lives in the object
    /// frame, is then not written).
    #[arg(long, value_enum, default_value_t = Frame::Object)]
    pub frame: Frame,
    /// The capture's up direction X,Y,Z (default: estimated from the
    /// cameras); used when the frame is estimated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub up: Option<Vec<f64>>,
    /// Print the seconds per stage.
    #[arg(long)]
    pub timings: bool,
    /// Also write OUT/view.html (`art view`), with the capture's cameras.
    #[arg(long)]
    pub view: bool,
    /// Output folder, written atomically. An existing one is replaced only
    /// if an art command wrote it (or with --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

/// `--frame`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    Object,
    Capture,
}

/// `--normalise`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Normalise {
    Auto,
    Always,
    Never,
}

impl From<Normalise> for art_recon::Normalise {
    fn from(n: Normalise) -> Self {
        match n {
            Normalise::Auto => art_recon::Normalise::Auto,
            Normalise::Always => art_recon::Normalise::Always,
            Normalise::Never => art_recon::Normalise::Never,
        }
    }
}

pub fn run(args: Args) -> Result<()> {
    let weights_dir = args.recon.weights_dir()?;
    let refine = args.recon.refine_options()?;
    let _claim = claim_output(&args.out, &[&args.capture, &weights_dir], args.force)?;
    reconstruct(&args, &weights_dir, refine)?;
    if args.view {
        let opts = art_view::ViewOptions { capture: Some(args.capture), ..Default::default() };
        let page = args.out.join("view.html");
        art_view::write_view(&args.out, &opts, &page)?;
        println!("wrote {}", page.display());
    }
    Ok(())
}

/// The reconstruction itself, written to `args.out`.
fn reconstruct(
    args: &Args,
    weights_dir: &Path,
    refine: Option<art_recon::RefineOptions>,
) -> Result<()> {
    use art_recon::{load_weights, reconstruct, write_reconstruction, PartCount, ReconOptions};
    let started = std::time::Instant::now();
    let parts = match args.parts.as_deref() {
        None => PartCount::FromCapture,
        Some("auto") => PartCount::Auto,
        Some(n) => PartCount::Fixed(
            n.parse()
                .with_context(|| format!("--parts: expected a number or `auto`, got `{n}`"))?,
        ),
    };
    let w = load_weights(weights_dir, &art_model::default_device())?;
    let bar = progress_bar(0, "{msg}");
    let progress = {
        let bar = bar.clone();
        art_recon::Progress::new(move |stage, done, all| {
            bar.set_length(all as u64);
            bar.set_position(done as u64);
            bar.set_message(stage.to_string());
        })
    };
    let up = match args.up.as_deref() {
        None => None,
        Some([x, y, z])
            if [x, y, z].iter().all(|v| v.is_finite()) && (x * x + y * y + z * z) > 0.0 =>
        {
            Some(art_core::Vec3::new(*x, *y, *z))
        }
        Some(v) => anyhow::bail!("--up: expected X,Y,Z, finite and not all zero, got {v:?}"),
    };
    let opts = ReconOptions {
        parts,
        mesh_res: args.recon.mesh_res,
        progress,
        refine,
        normalise: args.normalise.into(),
        up,
        axis_snap_deg: args.recon.axis_snap,
        ..Default::default()
    };
    let rec = reconstruct(&args.capture, &w, &opts);
    bar.finish_and_clear();
    let mut rec = rec?;
    for warning in &rec.warnings {
        eprintln!("warning: {warning}");
    }
    if args.frame == Frame::Capture && !rec.into_capture_frame() {
        eprintln!(
            "note: the capture is in the object frame already; --frame capture changes nothing"
        );
    }
    let t = write_reconstruction(&rec, &w, &args.out, started)?;
    println!("wrote {} ({} parts) in {:.2} s", args.out.display(), rec.object.parts.len(), t.total);
    if let Some(r) = &rec.refine {
        println!(
            "refine: {} steps in {:.1} s, composite PSNR on the capture {:.2} → {:.2} dB{}",
            r.options.steps,
            r.seconds,
            r.start_psnr,
            r.end_psnr,
            if r.kept { "" } else { " (not kept)" }
        );
        if let Some(o) = &r.other_kind {
            println!(
                "refine: part_{} unsure of its type ({:.2}), fitted as {} too: data term {:.5} \
                 against {:.5}, {}",
                o.part,
                r.kind_probability.get(o.part).copied().unwrap_or(f64::NAN),
                o.kind.as_str(),
                o.end_loss,
                o.predicted_end_loss,
                if o.kept { "kept" } else { "the predicted type kept" }
            );
        }
    }
    if args.timings {
        println!(
            "read {:.3} s, preprocess {:.3} s, forward {:.3} s, refine {:.3} s, meshing {:.3} s, \
             export {:.3} s",
            t.read, t.preprocess, t.forward, t.refine, t.mesh, t.export
        );
    }
    Ok(())
}
