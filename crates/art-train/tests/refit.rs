//! The articulation-head refit (without the readout block, and with one
//! readout per state): it
//! learns on the cached tokens, leaves every other weight as it was, writes
//! a loadable weights folder, and is deterministic, from the network or from
//! its token cache.

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_model::{ModelConfig, Readout};
use art_train::data::{load_inputs, sample_dirs};
use art_train::refit::{refit_articulation_head, RefitConfig, RefitEpoch};
use art_train::train::{Stage, TrainConfig, Trainer};
use burn::tensor::{Device, Tensor};
use std::path::Path;

/// Three objects of each of two categories, two sequences each.
fn dataset(dir: &Path) {
    let spec = DatasetSpec {
        categories: vec![Category::Microwave, Category::Laptop],
        count: 3,
        seed: 0,
        split: Split::Train,
        sequences: 2,
        sample: SampleSettings {
            views: 2,
            states: 2,
            novel: 0,
            res: 64,
            sup_res: 32,
            ..Default::default()
        },
    };
    generate(&spec, dir, &|_, _| {}).expect("generate");
}

/// A weights folder: a freshly initialised tiny model after one step.
fn weights(data: &Path, run: &Path) -> std::path::PathBuf {
    let mut cfg = TrainConfig::new(ModelConfig::tiny(), Stage::Articulated, 1);
    cfg.batch = 1;
    cfg.rays_per_state = 64;
    let mut t =
        Trainer::new(cfg, data, run, false, None, Device::flex().autodiff()).expect("trainer");
    t.run(&mut |_| {}).expect("run");
    run.join("checkpoint")
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

fn read_lines(path: &Path) -> Vec<RefitEpoch> {
    let text = std::fs::read_to_string(path).expect("refit.jsonl");
    text.lines().map(|l| serde_json::from_str(l).expect("line")).collect()
}

#[test]
fn the_refit_learns_the_head_only_and_is_deterministic() {
    refit_learns_and_is_deterministic(Readout::None);
}

#[test]
fn the_refit_with_a_readout_per_state_learns_and_is_deterministic() {
    refit_learns_and_is_deterministic(Readout::PerState);
}

fn refit_learns_and_is_deterministic(readout: Readout) {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    dataset(&data);
    let source = weights(&data, &root.path().join("run"));
    let cfg =
        RefitConfig { epochs: 25, batch: 8, holdout_every: 3, readout, ..RefitConfig::default() };
    let device = Device::flex();
    let out = root.path().join("refit");
    let tokens = root.path().join("tokens.json");
    let report =
        refit_articulation_head(&source, &data, &out, &cfg, Some(&tokens), &device, &mut |_| {})
            .expect("refit");
    assert!(tokens.is_file(), "the token cache is written");
    let with_readout = readout != Readout::None;
    assert_eq!(root.path().join("tokens.json.images").is_file(), with_readout, "image tokens");
    assert_eq!(report.train_samples + report.holdout_samples, 12);
    assert_eq!(report.holdout_samples, 4, "2 of 6 objects, both sequences each");
    assert!(report.best.total <= report.start.total);

    // It learns on the cache: the training loss falls well below the first epoch's.
    let lines = read_lines(&out.join("refit.jsonl"));
    assert_eq!(lines.len(), cfg.epochs + 1);
    let (first, last) = (lines[1].train_loss, lines[cfg.epochs].train_loss);
    assert!(last < 0.5 * first, "training loss {first} → {last}");

    // Only the head changed: same planes, different articulation outputs.
    let before = art_model::checkpoint::load(&source.join("model.safetensors"), None, &device)
        .expect("source");
    let after =
        art_model::checkpoint::load(&out.join("model.safetensors"), None, &device).expect("refit");
    let first_sample = &sample_dirs(&data).expect("samples")[0];
    let s = load_inputs(first_sample, &before.config).expect("sample");
    let a = before.forward(&s.views, s.parts).expect("forward");
    let b = after.forward(&s.views, s.parts).expect("forward");
    assert_eq!(values(a.planes), values(b.planes));
    if report.best_epoch > 0 {
        assert_ne!(values(a.articulation.center), values(b.articulation.center.clone()));
    }
    assert!(
        a.articulation.limit.is_none() && b.articulation.limit.is_some(),
        "the refit adds the limit output"
    );
    assert_eq!(after.config.readout, readout);
    assert_eq!(after.readout.is_some(), with_readout);
    for name in ["decoder.safetensors", "decoder.json", "refit.json", "refit.png"] {
        assert!(out.join(name).is_file(), "{name}");
    }

    // The same seed gives the same head (the second refit reads the tokens
    // from the cache).
    let again = root.path().join("again");
    refit_articulation_head(&source, &data, &again, &cfg, Some(&tokens), &device, &mut |_| {})
        .expect("refit");
    let twin = art_model::checkpoint::load(&again.join("model.safetensors"), None, &device)
        .expect("again");
    let c = twin.forward(&s.views, s.parts).expect("forward");
    let (x, y) = (values(b.articulation.center.clone()), values(c.articulation.center));
    assert!(x == y, "refits with one seed differ: {x:?} vs {y:?}");
    let (x, y) = (
        values(b.articulation.limit.expect("limit output")),
        values(c.articulation.limit.expect("limit output")),
    );
    assert!(x == y, "refits with one seed differ: {x:?} vs {y:?}");
}

#[test]
fn a_refit_that_would_hold_out_every_object_is_an_error() {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    dataset(&data);
    let source = weights(&data, &root.path().join("run"));
    let cfg = RefitConfig { epochs: 1, holdout_every: 1, ..RefitConfig::default() };
    let out = root.path().join("refit");
    let err =
        refit_articulation_head(&source, &data, &out, &cfg, None, &Device::flex(), &mut |_| {})
            .expect_err("everything held out");
    assert!(err.to_string().contains("hold out"), "{err}");
    assert!(!out.exists(), "no partial output");
}
