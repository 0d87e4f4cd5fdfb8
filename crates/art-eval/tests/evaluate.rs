//! End to end: generated samples, their ground truth copied as a prediction,
//! evaluated from the folders.

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_eval::{evaluate, EvalOptions, EvalStep, Metrics, ViewPair};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read dir") {
        let e = e.expect("entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("type").is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).expect("copy");
        }
    }
}

/// Small samples (32², 2 views, 2 novel views per state) of a few categories.
fn samples(root: &Path) -> Vec<PathBuf> {
    let spec = DatasetSpec {
        categories: vec![Category::Storage, Category::Laptop, Category::Microwave],
        count: 1,
        seed: 0,
        split: Split::Test,
        sequences: 1,
        sample: SampleSettings { views: 2, novel: 2, res: 32, sup_res: 32, ..Default::default() },
    };
    let out = generate(&spec, root, &|_, _| {}).expect("generate");
    out.iter().map(|(job, _)| root.join(job.name())).collect()
}

fn gt_as_prediction(sample: &Path, pred: &Path) {
    copy_dir(&sample.join("gt"), pred);
}

#[test]
fn a_perfect_prediction_scores_perfectly() {
    let dir = tempfile::tempdir().expect("tmp");
    let seen: Arc<Mutex<Vec<(usize, usize, u32)>>> = Arc::default();
    let log = seen.clone();
    let steps: Arc<Mutex<Vec<EvalStep>>> = Arc::default();
    let told = steps.clone();
    let opts = EvalOptions {
        progress: Some(Arc::new(move |step| told.lock().expect("lock").push(step))),
        lpips: Some(Arc::new(move |views: &[ViewPair]| {
            let mut l = log.lock().map_err(|e| e.to_string())?;
            l.extend(views.iter().map(|v| (v.frame, v.state, v.width)));
            Ok(views.iter().map(|v| 1.0 / (1.0 + v.psnr())).collect())
        })),
        ..Default::default()
    };
    for sample in samples(&dir.path().join("data")) {
        let pred = dir.path().join("pred").join(sample.file_name().expect("name"));
        gt_as_prediction(&sample, &pred);
        seen.lock().expect("lock").clear();
        steps.lock().expect("lock").clear();
        let m: Metrics = evaluate(&pred, &sample, &opts).expect("evaluate");
        // The progress hook heard every step: surfaces, each of the 4 novel
        // views (in any order, counted up), then LPIPS.
        let told = steps.lock().expect("lock").clone();
        let mut counts: Vec<usize> = told
            .iter()
            .filter_map(|s| match s {
                EvalStep::NovelViews { done, total: 4 } => Some(*done),
                _ => None,
            })
            .collect();
        counts.sort_unstable();
        assert_eq!(counts, [0, 1, 2, 3, 4], "{told:?}");
        assert_eq!(
            (told.first(), told.last()),
            (Some(&EvalStep::Surfaces), Some(&EvalStep::Lpips))
        );
        println!("{}: {m:?}", sample.display());
        let name = sample.display();
        assert!(m.giou_dist.expect("giou") < 1e-9, "{name}: {m:?}");
        assert!(m.centroid_dist.expect("cdist") < 1e-9, "{name}: {m:?}");
        assert_eq!(m.chamfer, Some(0.0), "{name}");
        assert_eq!(m.fscore, Some(1.0), "{name}");
        assert_eq!(m.motion_type_acc, Some(1.0), "{name}");
        assert_eq!(m.axis_err_deg, Some(0.0), "{name}");
        if let Some(p) = m.pivot_err {
            assert!(p < 1e-12, "{name}: {p}");
        }
        // Rendered in float against the 8-bit PNGs: only quantisation differs
        // (a uniform ±½ LSB error alone would give 58.9 dB).
        let psnr = m.psnr.expect("psnr");
        assert!(psnr > 55.0, "{name}: PSNR {psnr}");
        assert_eq!(m.runtime_s, None);
        // The LPIPS hook saw every novel view once: 2 states × 2 views, 32².
        let mut s = seen.lock().expect("lock").clone();
        s.sort_unstable();
        assert_eq!(s.iter().map(|v| v.0).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
        assert_eq!(s.iter().map(|v| v.1).collect::<Vec<_>>(), vec![0, 0, 1, 1]);
        assert!(s.iter().all(|v| v.2 == 32));
        assert!((m.lpips.expect("lpips") - 1.0 / (1.0 + psnr)).abs() < 0.01);

        // Pixel by pixel: the render rounds to the stored 8-bit value.
        let obj = art_core::formats::parts_json::read_parts_json(&pred.join("parts.json"), true)
            .expect("read");
        let capture =
            art_core::formats::capture::Capture::read(sample.join("novel")).expect("capture");
        for v in art_eval::render_novel_views(&obj, &capture).expect("render") {
            let worst =
                v.rendered.iter().zip(&v.reference).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(worst <= 0.5 / 255.0 + 1e-6, "{name} view {}: off by {worst}", v.frame);
        }
    }
}

#[test]
fn a_worse_prediction_scores_worse_and_errors_name_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let sample = samples(&dir.path().join("data")).remove(0);
    let pred = dir.path().join("pred");
    gt_as_prediction(&sample, &pred);
    // Open every movable part a little further in every state, and slow.
    let path = pred.join("parts.json");
    let mut doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    for part in doc["parts"].as_array_mut().expect("parts").iter_mut().skip(1) {
        for v in part["values"].as_array_mut().expect("values") {
            *v = serde_json::json!(v.as_f64().expect("number") + 0.3);
        }
        let a = part["axis"].as_array().expect("axis").clone();
        let tilted =
            [a[0].as_f64().expect("x") + 0.2, a[1].as_f64().expect("y"), a[2].as_f64().expect("z")];
        let n = tilted.iter().map(|x| x * x).sum::<f64>().sqrt();
        part["axis"] = serde_json::json!(tilted.map(|x| x / n));
    }
    std::fs::write(&path, serde_json::to_vec(&doc).expect("json")).expect("write");
    std::fs::write(pred.join("timings.json"), r#"{"forward": 0.5, "total": 1.25}"#).expect("write");
    let m = evaluate(&pred, &sample, &EvalOptions::default()).expect("evaluate");
    println!("perturbed: {m:?}");
    assert!(m.psnr.expect("psnr") < 45.0, "{m:?}");
    assert!(m.chamfer.expect("cd") > 1e-5, "{m:?}");
    assert!(m.giou_dist.expect("giou") > 1e-3, "{m:?}");
    assert!(m.axis_err_deg.expect("axis") > 1.0, "{m:?}");
    assert_eq!(m.motion_type_acc, Some(1.0));
    assert_eq!(m.runtime_s, Some(1.25));

    // One state too many in the prediction: the error names its parts.json.
    for part in doc["parts"].as_array_mut().expect("parts") {
        part["values"].as_array_mut().expect("values").push(serde_json::json!(0.0));
    }
    std::fs::write(&path, serde_json::to_vec(&doc).expect("json")).expect("write");
    let e = evaluate(&pred, &sample, &EvalOptions::default()).expect_err("states").to_string();
    assert!(e.contains("parts.json") && e.contains("states"), "{e}");

    // A missing mesh file and a missing prediction are named.
    std::fs::remove_file(pred.join("meshes/part_0.obj")).expect("rm");
    let e = evaluate(&pred, &sample, &EvalOptions::default()).expect_err("mesh").to_string();
    assert!(e.contains("part_0.obj"), "{e}");
    let e = evaluate(&dir.path().join("nothing"), &sample, &EvalOptions::default())
        .expect_err("absent")
        .to_string();
    assert!(e.contains("nothing") && e.contains("parts.json"), "{e}");
}
