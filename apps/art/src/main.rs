//! `art`: the command line of ART, the Articulated Reconstruction Transformer.
//! Thin by design: it parses arguments, calls the libraries, reports. Each
//! subcommand (its arguments and what it does) lives in `commands/`.

mod args;
mod bundled;
mod commands;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "art",
    version,
    about = "Articulated objects from a few images: reconstruct, export, evaluate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands; a variant's doc comment is its line in `art --help`
/// and the head of `art <command> --help`.
#[derive(Subcommand, Debug)]
enum Command {
    /// Write a hand-built three-part object (base, revolute door, prismatic
    /// drawer) in every output format: parts.json, object.urdf, meshes/, object.glb.
    ExportExample(commands::export_example::Args),
    /// Generate a dataset of procedural articulated objects: one sample folder
    /// per object sequence (capture + per-part images + novel views + ground truth).
    Generate(commands::generate::Args),
    /// Turn another tool's capture into FORMATS.md's capture folder
    /// (`art import colmap MODEL --images DIR --state-dirs -o CAPTURE`).
    #[command(subcommand)]
    Import(commands::import::Import),
    /// Write a contact sheet of a dataset: a row per sample with its input
    /// views in every state and the part-index image.
    Preview(commands::preview::Args),
    /// Reconstruct an articulated object from a capture folder: parts.json,
    /// object.urdf, meshes/, object.glb, field.safetensors, timings.json.
    Reconstruct(commands::reconstruct::Args),
    /// Write one self-contained HTML page (it needs no network or server)
    /// that shows an object folder — a reconstruction or a sample's gt/ — in
    /// a browser: orbit, a slider per joint, a button per state, joint
    /// arrows, part colours and a part list.
    View(commands::view::Args),
    /// Render a reconstruction (or any object folder with parts.json and
    /// meshes) posed at a state's values or explicit values, from the cameras
    /// of a transforms.json, with the generator's rasteriser (or, with
    /// --field, the reconstruction's fields with the volume renderer).
    Render(commands::render::Args),
    /// Train ART on a generated dataset (or continue a run with --resume).
    Train(commands::train::Args),
    /// Refit the articulation head of trained weights on the frozen
    /// network's tokens of a training split (the bundled weights' last
    /// stage, docs/training.md): writes a weights folder.
    Refit(commands::refit::Args),
    /// Score a reconstruction against a dataset sample with the paper's
    /// metrics (FORMATS.md, "Metrics"); prints them and writes --json.
    Eval(commands::eval::Args),
    /// The tool end to end: generate a test object of a random category,
    /// reconstruct it with the bundled weights, evaluate it, write a contact
    /// sheet and print a summary.
    Demo(commands::demo::Args),
    /// Reconstruct and score every sample of a dataset split, beside the
    /// mean-prior baseline: OUT/metrics.jsonl, OUT/report.md, OUT/*.png.
    Benchmark(commands::benchmark::Args),
    /// Copy dataset samples with their input cameras carried into a random
    /// world frame (scale, translation, rotation), the ground truth recording
    /// it as capture_from_object: captures to test automatic normalisation on.
    Repose(commands::repose::Args),
    /// Print a model preset's parameter count and forward FLOPs per component.
    ModelInfo(commands::model_info::Args),
    /// Pose an object folder (one holding parts.json) at joint values and
    /// write each part's posed mesh (object frame, vertex order kept) as
    /// OUT/part_K.obj, plus the whole object as OUT/posed.obj.
    Pose(commands::pose::Args),
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // As `fn main() -> Result` prints it, in the paths the user named.
            eprintln!("Error: {}", art_core::atomic::in_user_terms(&format!("{e:?}")));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    use commands::*;
    match cli.command {
        Command::ExportExample(a) => export_example::run(a),
        Command::Generate(a) => generate::run(a),
        Command::Preview(a) => preview::run(a),
        Command::Import(a) => import::run(a),
        Command::Reconstruct(a) => reconstruct::run(a),
        Command::View(a) => view::run(a),
        Command::Render(a) => render::run(a),
        Command::Train(a) => train::run(a),
        Command::Refit(a) => refit::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Benchmark(a) => benchmark::run(a),
        Command::ModelInfo(a) => model_info::run(a),
        Command::Pose(a) => pose::run(a),
        Command::Repose(a) => repose::run(a),
    }
}
