//! The overfit benchmark ([`art_bench::overfit`]): `tiny` trained on one
//! dishwasher, or with `--all` on one object per articulated category, then
//! scored on its training rays, its field render and meshes on the novel
//! views.
//!
//! ```text
//! cargo bench -p art-bench --bench overfit -- [--all] [--steps N]
//!     [--set key=value ...] [--out DIR] [--resume]
//!     [--supervision-views N] [--no-lpips]
//! ```
//!
//! `--set` changes the run's `train.json` (e.g. `--set inv_beta_end=100`,
//! `--set field.hidden=128`): the ablations of docs/experiments.md.
//! `--supervision-views N` gives each object N extra supervision views per
//! state (`supervise/`: fitted, not network inputs; 8 by default, as the
//! train split has them; 0 reproduces the runs before they existed).
//! `--resume` continues (or, when finished, only scores) the run in OUT.
//! Prints a progress line every 100 steps and the report (also
//! written as JSON to `OUT/report.json`; OUT defaults to a temporary
//! folder).

use art_bench::overfit::{lpips_on, run_overfit, OverfitSpec};

fn main() {
    if let Err(e) = run() {
        eprintln!("overfit: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let (mut all, mut steps, mut sets, mut out, mut lpips) = (false, 1500, vec![], None, true);
    let (mut resume, mut supervision) = (false, 8);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--all" => all = true,
            "--steps" => steps = value("--steps")?.parse().map_err(|e| format!("--steps: {e}"))?,
            "--set" => sets.push(value("--set")?),
            "--out" => out = Some(std::path::PathBuf::from(value("--out")?)),
            "--no-lpips" => lpips = false,
            "--resume" => resume = true,
            "--supervision-views" => {
                supervision = value("--supervision-views")?
                    .parse()
                    .map_err(|e| format!("--supervision-views: {e}"))?
            }
            "--bench" => {} // passed by `cargo bench`
            "--help" | "-h" => {
                println!("cargo bench -p art-bench --bench overfit -- [--all] [--steps N] [--set key=value ...] [--out DIR] [--resume] [--supervision-views N] [--no-lpips]");
                return Ok(());
            }
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    let mut spec = OverfitSpec::new(all, steps);
    spec.overrides = sets;
    spec.resume = resume;
    spec.supervision = supervision;
    let tmp = tempfile::tempdir().map_err(|e| e.to_string())?;
    let root = out.unwrap_or_else(|| tmp.path().to_path_buf());
    let hook = if lpips { Some(lpips_on(&art_model::default_device())?) } else { None };
    let bar = indicatif::ProgressBar::new(steps as u64);
    let mut window = vec![];
    let report = run_overfit(&spec, &root, hook, &mut |m| {
        bar.set_position(m.step as u64 + 1);
        window.push(m.psnr);
        if (m.step + 1) % 100 == 0 {
            let mean = window.iter().sum::<f32>() / window.len() as f32;
            bar.suspend(|| {
                println!(
                "steps {:>5}–{:>5}: per-part PSNR {mean:.2} dB, mask {:.4}, β {:.4}, {:.2} s/step",
                m.step + 1 - window.len(),
                m.step,
                m.mask,
                m.beta,
                m.seconds
            )
            });
            window.clear();
        }
    })
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    for o in &report.objects {
        println!(
            "{:<28} training views per-part PSNR {:.2} dB (inputs {:.2}) | field PSNR {:.2} dB, LPIPS {}, mask IoU {:.3} | mesh PSNR {}, Chamfer {}",
            o.sample,
            o.train_view_psnr,
            o.input_view_psnr,
            o.field_psnr,
            o.field_lpips.map_or("–".into(), |v| format!("{v:.3}")),
            o.mask_iou,
            o.mesh_psnr.map_or("–".into(), |v| format!("{v:.2}")),
            o.chamfer.map_or("–".into(), |v| format!("{v:.4}")),
        );
    }
    println!("{}", report.summary());
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&root).map_err(|e| e.to_string())?;
    std::fs::write(root.join("report.json"), json).map_err(|e| e.to_string())?;
    Ok(())
}
