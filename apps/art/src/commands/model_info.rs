//! `art model-info`: print a model preset's parameter count and forward
//! FLOPs per component.

use anyhow::Result;

/// Arguments of `art model-info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model preset.
    #[arg(long, value_enum, default_value_t = crate::args::Preset::Tiny)]
    pub preset: crate::args::Preset,
    /// Input views per state (for the FLOP count).
    #[arg(long, default_value_t = 4, value_parser = crate::args::at_least_one::<usize>())]
    pub views: usize,
    /// Parts (for the FLOP count).
    #[arg(long, default_value_t = 4, value_parser = crate::args::at_least_one::<usize>())]
    pub parts: usize,
}

pub fn run(args: Args) -> Result<()> {
    let Args { preset, views, parts } = args;
    let cfg = preset.config();
    let preset = preset.name();
    let model = art_model::ArtModel::new(&cfg, &art_model::default_device())?;
    println!("preset {preset}: {}² inputs, {}×{} patches, dim {}, {} heads, {} blocks, {} slots of {} tokens, planes {}×{}² ({} channels)",
        cfg.image_size, cfg.patch_size, cfg.patch_size, cfg.dim, cfg.heads, cfg.blocks, cfg.slots, cfg.tokens_per_slot(), 6, cfg.plane_resolution(), cfg.plane_channels);
    let report = model.parameter_report();
    let total: usize = report.iter().map(|r| r.1).sum();
    println!("parameters: {total}");
    for (name, n) in &report {
        println!("  {name:18} {n:>10}");
    }
    let f = art_model::flops::forward_flops(&cfg, views * cfg.states, parts);
    println!(
        "forward FLOPs ({views} views × {} states, {parts} parts): {:.3} GFLOP",
        cfg.states,
        f.total() / 1e9
    );
    for (name, v) in [
        ("image encoder", f.image_encoder),
        ("cross blocks", f.cross_blocks),
        ("self blocks", f.self_blocks),
        ("plane head", f.plane_head),
        ("articulation head", f.articulation_head),
    ] {
        println!("  {name:18} {:>10.3} GFLOP", v / 1e9);
    }
    Ok(())
}
