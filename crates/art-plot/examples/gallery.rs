//! Writes one chart of each kind (and the awkward inputs) to a folder, to
//! look at: `cargo run -p art-plot --example gallery -- OUT_DIR`.

use std::path::PathBuf;

use art_plot::{bar_chart, histogram, line_chart, smooth, PlotError, Series};

fn main() -> Result<(), PlotError> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out/plot-gallery".into()));
    let raw: Vec<(f64, f64)> = (0..5000)
        .map(|i| {
            let noise = ((i * 7919) % 97) as f64 / 97.0;
            (i as f64, 2.0 * (-(i as f64) / 800.0).exp() + 0.05 + 0.1 * noise)
        })
        .collect();
    line_chart(
        &out.join("loss.png"),
        "Training loss",
        "step",
        "loss",
        &[Series::new("loss", raw.clone()), Series::new("mean of 101", smooth(&raw, 101))],
        true,
    )?;
    let psnr: Vec<(f64, f64)> =
        raw.iter().map(|&(x, y)| (x, 10.0 * (1.0 / y).log10() + 12.0)).collect();
    line_chart(
        &out.join("psnr.png"),
        "PSNR (validation)",
        "step",
        "PSNR (dB)",
        &[Series::new("psnr", psnr.clone()), Series::new("mean of 101", smooth(&psnr, 101))],
        false,
    )?;
    line_chart(&out.join("empty.png"), "Empty", "step", "loss", &[], true)?;
    line_chart(
        &out.join("single.png"),
        "One point",
        "step",
        "loss",
        &[Series::new("loss", vec![(10.0, 0.3), (20.0, f64::NAN)])],
        true,
    )?;
    let values: Vec<f64> = raw.iter().map(|p| p.1.ln()).collect();
    histogram(&out.join("histogram.png"), "log loss", "ln(loss)", &values, 40)?;
    let groups: Vec<(String, Vec<(String, f64)>)> =
        ["storage", "microwave", "oven", "dishwasher", "refrigerator", "washer", "table"]
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let art = 0.2 + 0.05 * i as f64;
                (c.to_string(), vec![("ART".into(), art), ("mean prior".into(), art * 1.8)])
            })
            .collect();
    bar_chart(&out.join("bars.png"), "Part gIoU distance per category", "giou_dist", &groups)?;
    bar_chart(&out.join("bars_empty.png"), "No bars", "giou_dist", &[])?;
    println!("{}", out.display());
    Ok(())
}
