//! Training behaviour: an overfit run on one object learns (and does not
//! when the renderer's gradients are cut), and a resumed run reaches the
//! same parameters as one run straight through, and a batch spread over
//! several workers gives the parameters of one worker.

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_model::ModelConfig;
use art_train::train::{Stage, StepMetrics, TrainConfig, Trainer};
use burn::module::Module;
use burn::tensor::Device;
use std::path::Path;

fn one_object(dir: &Path, category: Category) {
    let spec = DatasetSpec {
        categories: vec![category],
        count: 1,
        seed: 0,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings {
            views: 4,
            states: 2,
            novel: 0,
            res: 64,
            sup_res: 64,
            ..Default::default()
        },
    };
    generate(&spec, dir, &|_, _| {}).expect("generate");
}

fn config(steps: usize) -> TrainConfig {
    let mut cfg = TrainConfig::new(ModelConfig::tiny(), Stage::Articulated, steps);
    cfg.batch = 1;
    cfg.rays_per_state = 256;
    cfg.lr = 1e-3;
    cfg.checkpoint_every = 1000;
    cfg
}

fn mean(v: &[StepMetrics], f: impl Fn(&StepMetrics) -> f32) -> f32 {
    v.iter().map(f).sum::<f32>() / v.len() as f32
}

/// Trains `cfg` on the object in `data`; returns the step metrics and the
/// per-part PSNR of the trained network on every pixel of the object's
/// training views.
fn run_and_score(cfg: TrainConfig, data: &Path, out: &Path) -> (Vec<StepMetrics>, f64) {
    let mut t =
        Trainer::new(cfg, data, out, false, None, Device::flex().autodiff()).expect("trainer");
    let mut log = vec![];
    t.run(&mut |m| log.push(m.clone())).expect("run");
    let dir = art_train::data::sample_dirs(data).expect("samples").remove(0);
    let sample = art_train::data::load_sample(&dir, &t.cfg.model, false).expect("sample");
    let psnr = art_train::val::training_view_psnr(&t.net, &sample, &t.cfg).expect("psnr");
    (log, psnr)
}

/// The short version of the overfit benchmark (`cargo bench -p art-bench
/// --bench overfit`, docs/experiments.md): on the training defaults, 300
/// steps on one object fit its training views to ≥ 22 dB of per-part PSNR
/// (every pixel, each part alone); with the renderer's gradients cut they
/// do not, so the fit comes from the rendering losses. (With the box prior
/// the control is no longer far behind: the boxes, placed by the box loss
/// alone, already draw the parts' silhouettes: 20.9 dB against 22.4 dB;
/// on the sphere prior the gap was more than 5 dB.)
#[test]
fn overfitting_one_object_fits_its_views_and_lowers_articulation_error() {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    one_object(&data, Category::Dishwasher); // the benchmark's object
    let steps = 300;
    let (log, psnr) = run_and_score(config(steps), &data, &root.path().join("run"));
    let err_ratio = mean(&log[steps - 10..], |m| m.articulation_error)
        / mean(&log[..10], |m| m.articulation_error);
    eprintln!(
        "per-part PSNR on the training views {psnr:.2} dB, articulation error ratio {err_ratio:.3}"
    );
    assert!(psnr >= 22.0, "per-part PSNR on the training views is {psnr:.2} dB");
    assert!(err_ratio <= 0.5, "articulation error fell only to {err_ratio:.3} of its start");

    // The control: with the renderer's gradients cut, the views do not fit.
    let mut cut = config(steps);
    cut.cut_render_gradients = true;
    let (_, psnr_cut) = run_and_score(cut, &data, &root.path().join("cut"));
    eprintln!("with cut render gradients: {psnr_cut:.2} dB");
    assert!(
        psnr_cut < 22.0 && psnr_cut < psnr - 1.0,
        "{psnr_cut:.2} dB without render gradients (with them {psnr:.2} dB)"
    );
}

fn parameters(t: &Trainer) -> Vec<f32> {
    float_values(&t.net)
}

/// Every float parameter of a module, in module order.
fn float_values<M: Module>(m: &M) -> Vec<f32> {
    let mut out = vec![];
    struct Collect<'a>(&'a mut Vec<f32>);
    impl burn::module::ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(
            &mut self,
            param: &burn::module::Param<burn::tensor::Tensor<D>>,
        ) {
            self.0.extend(param.val().into_data().iter::<f32>());
        }
    }
    m.visit(&mut Collect(&mut out));
    out
}

#[test]
fn a_resumed_run_reaches_the_same_parameters() {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    one_object(&data, Category::Microwave);
    let steps = 6;
    let dev = || Device::flex().autodiff();
    let straight_dir = root.path().join("straight");
    let mut straight =
        Trainer::new(config(steps), &data, &straight_dir, false, None, dev()).expect("trainer");
    straight.run(&mut |_| {}).expect("run");

    let split_dir = root.path().join("split");
    let mut first = config(steps);
    first.checkpoint_every = 3;
    let mut a =
        Trainer::new(first.clone(), &data, &split_dir, false, None, dev()).expect("trainer");
    a.run_until(3, &mut |_| {}).expect("first session"); // checkpoints at 3
    assert_eq!(a.step, 3);
    drop(a); // as if the session ended here

    // A run folder seeded with the committed state only (no exported
    // weights, as session 6's run was seeded from its committed resume
    // state) exports them even with no step left to run.
    let seeded = root.path().join("seeded").join("checkpoint");
    std::fs::create_dir_all(&seeded).expect("mkdir");
    let saved = split_dir.join("checkpoint");
    for e in std::fs::read_dir(&saved).expect("checkpoint") {
        let name = e.expect("entry").file_name();
        if name != "model.safetensors" {
            std::fs::copy(saved.join(&name), seeded.join(&name)).expect("copy");
        }
    }
    let seeded_run = root.path().join("seeded");
    let mut c = Trainer::new(first.clone(), &data, &seeded_run, true, None, dev()).expect("seeded");
    c.run_until(3, &mut |_| {}).expect("no steps");
    assert_eq!(c.step, 3);
    let read = |p: &std::path::Path| {
        let model =
            art_model::checkpoint::load(&p.join("model.safetensors"), None, &Device::flex());
        float_values(&model.expect("exported weights"))
    };
    assert_eq!(read(&seeded), read(&saved), "the exported weights of step 3");

    // A light checkpoint (the exported weights and state.json: what a
    // session commits of a long run) resumes at its step with fresh
    // optimizer moments, the learning rate ramping back up.
    let light_run = root.path().join("light");
    let light = light_run.join("checkpoint");
    std::fs::create_dir_all(&light).expect("mkdir");
    for name in
        ["model.safetensors", "model.json", "decoder.safetensors", "decoder.json", "state.json"]
    {
        if saved.join(name).is_file() {
            std::fs::copy(saved.join(name), light.join(name)).expect("copy");
        }
    }
    // Its decoder.json as written before the box prior (no `prior`): the
    // run resumes on the sphere it was trained with, not today's default.
    let json = light.join("decoder.json");
    let mut legacy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("decoder.json")).expect("json");
    assert_eq!(legacy["prior"], "box", "today's default");
    legacy.as_object_mut().expect("object").remove("prior");
    std::fs::write(&json, legacy.to_string()).expect("write");
    let mut l = Trainer::new(first.clone(), &data, &light_run, true, None, dev()).expect("light");
    assert_eq!(l.step, 3);
    assert_eq!(l.cfg.field.prior, art_render::Prior::Sphere);
    assert_eq!(l.net.decoder.config.prior, art_render::Prior::Sphere);
    assert_eq!(read(&light), read(&saved), "the light checkpoint's weights");
    let m = l.train_step().expect("a step after the light resume");
    let ramp = first.lr_at(3) / art_train::train::REWARM_STEPS as f64;
    assert!((m.lr - ramp).abs() < 1e-12, "lr {} after a light resume, want {ramp}", m.lr);
    // Resumed again inside the ramp (now from a full checkpoint), it keeps
    // the ramp.
    l.save_checkpoint().expect("checkpoint at step 4");
    let saved_json = std::fs::read_to_string(&json).expect("decoder.json");
    assert!(saved_json.contains("\"prior\": \"sphere\""), "{saved_json}");
    drop(l);
    let mut l = Trainer::new(first.clone(), &data, &light_run, true, None, dev()).expect("again");
    let m = l.train_step().expect("a step after resuming inside the ramp");
    let ramp = first.lr_at(4) * 2.0 / art_train::train::REWARM_STEPS as f64;
    assert!((m.lr - ramp).abs() < 1e-12, "lr {} inside the ramp, want {ramp}", m.lr);

    // As if killed at step 5: steps 3 and 4 were logged after the checkpoint.
    let log = split_dir.join("metrics.jsonl");
    let lines = std::fs::read_to_string(&log).expect("metrics");
    let last = lines.lines().last().expect("a line").to_string();
    let mut killed = lines.clone();
    for step in [3, 4] {
        killed.push_str(&last.replacen("\"step\":2", &format!("\"step\":{step}"), 1));
        killed.push('\n');
    }
    std::fs::write(&log, killed).expect("write");
    let mut b = Trainer::new(first.clone(), &data, &split_dir, true, None, dev()).expect("resume");
    assert_eq!(b.step, 3);
    assert_eq!(std::fs::read_to_string(&log).expect("metrics"), lines, "truncated to step 3");
    b.run(&mut |_| {}).expect("run");
    let logged: Vec<u64> = std::fs::read_to_string(&log)
        .expect("metrics")
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).expect("json")["step"]
                .as_u64()
                .expect("step")
        })
        .collect();
    assert_eq!(logged, (0..steps as u64).collect::<Vec<_>>(), "each step logged once");

    // --resume of a run that is not there is an error, and a new run writes
    // no checkpoint before its first step.
    let missing = root.path().join("missing");
    let e = Trainer::new(first.clone(), &data, &missing, true, None, dev()).expect_err("no run");
    assert!(e.to_string().contains("no checkpoint to continue"), "{e}");
    let fresh = root.path().join("fresh");
    let mut f = Trainer::new(first, &data, &fresh, false, None, dev()).expect("trainer");
    f.run_until(0, &mut |_| {}).expect("no steps");
    assert!(!fresh.join("checkpoint").exists(), "no untrained checkpoint");
    let (p, q) = (parameters(&straight), parameters(&b));
    assert_eq!(p.len(), q.len());
    let max = p.iter().zip(&q).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert_eq!(max, 0.0, "resumed parameters differ by up to {max}");
}

#[test]
fn extra_supervision_views_are_fitted_but_not_inputs() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = DatasetSpec {
        categories: vec![Category::Microwave],
        count: 1,
        seed: 0,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings {
            views: 2,
            states: 2,
            novel: 0,
            supervision: 3,
            res: 32,
            sup_res: 48,
            ..Default::default()
        },
    };
    generate(&spec, dir.path(), &|_, _| {}).expect("generate");
    let sample_dir = art_train::data::sample_dirs(dir.path()).expect("samples").remove(0);
    let s = art_train::data::load_sample(&sample_dir, &ModelConfig::tiny(), false).expect("sample");
    assert_eq!(s.views.len(), 4, "the inputs are the capture's frames only");
    assert_eq!(s.supervision.len(), 4 + 6, "inputs first, then supervise/");
    for (i, v) in s.supervision.iter().enumerate() {
        assert_eq!((v.width, v.height, v.parts.len()), (48, 48, s.parts));
        assert_eq!(v.camera.intrinsics.width, 48, "camera at the supervision resolution");
        let state = if i < 4 { i / 2 } else { (i - 4) / 3 };
        assert_eq!(v.state, state, "view {i}");
    }
}

#[test]
fn a_batch_on_two_workers_reaches_the_parameters_of_one() {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    one_object(&data, Category::Laptop);
    let mut cfg = config(2);
    cfg.batch = 3;
    let run = |workers: usize| {
        let dir = root.path().join(format!("workers-{workers}"));
        let mut t = Trainer::new(cfg.clone(), &data, &dir, false, None, Device::flex().autodiff())
            .expect("trainer");
        t.workers = workers;
        let mut losses = vec![];
        t.run(&mut |m| losses.push(m.loss)).expect("run");
        (losses, parameters(&t))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.0, two.0, "the losses of each step");
    assert!(one.1 == two.1, "the parameters after two steps differ");
}
