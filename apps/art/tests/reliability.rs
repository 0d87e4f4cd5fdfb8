//! Integration tests through the `art` binary for what it guarantees on
//! careless or hostile input (README, "What art guarantees"): `-o` never
//! deletes data that is not ours, invalid numbers are errors that never score
//! well, and failed commands leave nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn art_in(cwd: &Path, args: &[&str]) -> Output {
    // As a user runs it: no backtraces under the error message.
    Command::new(env!("CARGO_BIN_EXE_art"))
        .current_dir(cwd)
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .args(args)
        .output()
        .expect("run art")
}

fn ok(cwd: &Path, args: &[&str]) -> String {
    let out = art_in(cwd, args);
    assert!(out.status.success(), "art {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(cwd: &Path, args: &[&str]) -> String {
    let out = art_in(cwd, args);
    assert!(!out.status.success(), "art {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("ls")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// One small generated test sample in `dir/g`; returns its path.
fn sample(dir: &Path) -> PathBuf {
    let g = dir.join("g");
    let args = ["generate", "--category", "microwave", "--count", "1", "--views", "2"];
    let small = ["--novel", "1", "--res", "32", "--sup-res", "32", "--split", "test", "-o", "g"];
    ok(dir, &[&args[..], &small[..]].concat());
    std::fs::read_dir(&g).expect("ls").flatten().next().expect("sample").path()
}

/// Rewrites the JSON file at `path` as `edit` changes it.
fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json");
    edit(&mut json);
    std::fs::write(path, json.to_string()).expect("write");
}

/// Repaints the pixels of every image in `capture/images/` for which
/// `paint(x, y, mask value)` gives a colour, the mask read from
/// `masks/` (the same file name); returns how many it repainted.
fn repaint_images(
    capture: &Path,
    masks: &Path,
    mut paint: impl FnMut(u32, u32, u8) -> Option<image::Rgb<u8>>,
) -> usize {
    let mut repainted = 0;
    for e in std::fs::read_dir(capture.join("images")).expect("ls").flatten() {
        let mask = image::open(masks.join(e.file_name())).expect("mask").to_luma8();
        let mut img = image::open(e.path()).expect("image").to_rgb8();
        for (x, y, p) in img.enumerate_pixels_mut() {
            if let Some(colour) = paint(x, y, mask.get_pixel(x, y)[0]) {
                *p = colour;
                repainted += 1;
            }
        }
        img.save(e.path()).expect("save");
    }
    repainted
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("ls").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

#[test]
fn output_folders_never_replace_inputs_or_data_that_is_not_ours() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let c = sample(d);

    // The input itself: refused before any work, the capture intact.
    copy_dir(&c, &d.join("cap"));
    let before = names(&d.join("cap"));
    let err = fails(d, &["reconstruct", "cap", "-o", "cap"]);
    assert!(err.contains("holds the input"), "{err}");
    assert_eq!(names(&d.join("cap")), before);
    // A folder that holds the input, even with --force.
    copy_dir(&c, &d.join("p/cap"));
    std::fs::write(d.join("p/keep"), "x").expect("write");
    let err = fails(d, &["reconstruct", "p/cap", "-o", "p", "--force"]);
    assert!(err.contains("holds the input"), "{err}");
    assert_eq!(names(&d.join("p")), ["cap", "keep"]);
    // The current folder.
    let err = fails(&d.join("p"), &["reconstruct", "cap", "-o", "."]);
    assert!(err.contains("current folder"), "{err}");
    let err = fails(&d.join("p/cap"), &["reconstruct", ".", "-o", ".."]);
    assert!(err.contains("current folder"), "{err}");

    // Someone's data: refused unless --force.
    std::fs::create_dir(d.join("data")).expect("mkdir");
    std::fs::write(d.join("data/f"), "x").expect("write");
    let err = fails(d, &["export-example", "-o", "data"]);
    assert!(err.contains("not an art output") && err.contains("--force"), "{err}");
    assert_eq!(names(&d.join("data")), ["f"]);
    ok(d, &["export-example", "-o", "data", "--force"]);
    assert!(!d.join("data/f").exists() && d.join("data/parts.json").is_file());
    // A file is never replaced by a folder.
    let err = fails(d, &["export-example", "-o", "data/parts.json", "--force"]);
    assert!(err.contains("not a folder"), "{err}");

    // Our own outputs are replaced; an output into its own input is not.
    ok(d, &["export-example", "-o", "ex"]);
    assert!(d.join("ex").join(art_core::atomic::OUTPUT_MARKER).is_file());
    ok(d, &["export-example", "-o", "ex"]);
    let err = fails(d, &["pose", "ex", "--state", "1", "-o", "ex"]);
    assert!(err.contains("holds the input"), "{err}");
    assert!(d.join("ex/parts.json").is_file());
    ok(d, &["pose", "ex", "--state", "1", "-o", "posed"]);
    let err = fails(d, &["pose", "posed", "--state", "1", "-o", "posed"]);
    assert!(err.contains("holds the input"), "{err}");

    // Nothing is left beside the outputs: no temporary folders, no locks.
    let left: Vec<String> = names(d).into_iter().filter(|n| n.starts_with('.')).collect();
    assert!(left.is_empty(), "{left:?}");

    // --help says what -o does to an existing folder.
    let help = ok(d, &["reconstruct", "--help"]);
    assert!(help.contains("--force") && help.contains("replaced only if"), "{help}");
}

#[test]
fn invalid_meshes_are_errors_that_name_the_file_and_line_and_never_score() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let c = sample(d);
    let cs = c.to_str().expect("utf-8");
    // A correct prediction (the truth itself) scores.
    ok(d, &["eval", &format!("{cs}/gt"), cs]);

    let mesh = "meshes/part_1.obj";
    let text = std::fs::read_to_string(c.join("gt").join(mesh)).expect("obj");
    // The text with its first `v` line replaced, and that line's number.
    let with_vertex = |v: &str| -> (String, usize) {
        let k = text.lines().position(|l| l.starts_with("v ")).expect("a vertex");
        let lines: Vec<&str> =
            text.lines().enumerate().map(|(i, l)| if i == k { v } else { l }).collect();
        (lines.join("\n"), k + 1)
    };
    let (nan, nan_line) = with_vertex("v nan nan nan");
    let (inf, inf_line) = with_vertex("v inf 0 0 0.5 0.5 0.5");
    let cases: Vec<(&str, String, String)> = vec![
        ("a NaN vertex", nan, format!("line {nan_line}")),
        ("an infinite vertex", inf, format!("line {inf_line}")),
        ("an empty file", String::new(), "no triangles".into()),
        (
            "vertices only",
            text.lines().filter(|l| !l.starts_with("f ")).collect::<Vec<_>>().join("\n"),
            "no triangles".into(),
        ),
        ("garbage", "\u{1}\u{2} this is not a mesh\n".into(), mesh.into()),
        ("a password file", "root:x:0:0:root:/root:/bin/bash\n".into(), mesh.into()),
    ];
    for (what, content, expected) in cases {
        let bad = d.join("bad");
        let _ = std::fs::remove_dir_all(&bad);
        copy_dir(&c.join("gt"), &bad);
        std::fs::write(bad.join(mesh), content).expect("write");
        let out = art_in(d, &["eval", "bad", cs, "--json", "m.json"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{what}: scored {}", String::from_utf8_lossy(&out.stdout));
        assert!(err.contains("part_1.obj") && err.contains(&expected), "{what}: {err}");
        assert!(!d.join("m.json").exists(), "{what}: no metrics are written");
    }
    // Non-UTF-8 bytes: "not a text file".
    let bad = d.join("bad");
    std::fs::write(bad.join(mesh), [0xff_u8, 0xfe, 0x00, 0x80]).expect("write");
    let err = fails(d, &["eval", "bad", cs]);
    assert!(err.contains("part_1.obj") && err.contains("not a text file"), "{err}");

    // --json naming a folder fails and leaves nothing behind.
    std::fs::create_dir(d.join("j")).expect("mkdir");
    let err = fails(d, &["eval", &format!("{cs}/gt"), cs, "--json", "j"]);
    assert!(err.contains("is a folder"), "{err}");
    let left: Vec<String> = names(d).into_iter().filter(|n| n.starts_with('.')).collect();
    assert!(left.is_empty(), "{left:?}");

    // --json onto an input (the sample's transforms.json) is refused before
    // any work and leaves it as it was; a metrics file is replaced.
    let transforms = c.join("transforms.json");
    let before = std::fs::read(&transforms).expect("read");
    let ts = transforms.to_str().expect("utf-8");
    let err = fails(d, &["eval", &format!("{cs}/gt"), cs, "--json", ts]);
    assert!(err.contains("not a metrics file") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&transforms).expect("read"), before);
    ok(d, &["eval", &format!("{cs}/gt"), cs, "--json", "m.json"]);
    ok(d, &["eval", &format!("{cs}/gt"), cs, "--json", "m.json"]);
}

/// The bundled weights folder.
fn bundled_weights() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/tiny")
}

#[test]
fn damaged_weights_and_empty_captures_are_errors_before_any_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let c = sample(d);
    let cs = c.to_str().expect("utf-8");

    // 200 flipped bytes in the weights: the checksum says so, naming the file.
    let w = d.join("w");
    copy_dir(&bundled_weights(), &w);
    let path = w.join("model.safetensors");
    let mut bytes = std::fs::read(&path).expect("weights");
    let n = bytes.len();
    for b in &mut bytes[n - 4000..n - 3800] {
        *b ^= 0xff;
    }
    std::fs::write(&path, bytes).expect("write");
    let err = fails(d, &["reconstruct", cs, "--weights", "w", "-o", "rec"]);
    assert!(err.contains("model.safetensors") && err.contains("damaged"), "{err}");
    assert!(!d.join("rec").exists());

    // An edited model.json (its readout flag dropped): the tensors do not fit.
    copy_dir(&bundled_weights(), &w);
    let json_path = w.join("model.json");
    let json = std::fs::read_to_string(&json_path).expect("model.json");
    let edited = json.replace("\"readout\": \"per_state\"", "\"readout\": \"none\"");
    assert_ne!(json, edited, "the bundled weights have the readout");
    std::fs::write(&json_path, edited).expect("write");
    let err = fails(d, &["reconstruct", cs, "--weights", "w", "-o", "rec"]);
    assert!(err.contains("not used by the config") && err.lines().count() <= 3, "{err}");

    // Empty masks: nothing to reconstruct.
    let empty = d.join("empty");
    copy_dir(&c, &empty);
    for e in std::fs::read_dir(empty.join("masks")).expect("masks").flatten() {
        let (w, h) = image::image_dimensions(e.path()).expect("mask size");
        image::GrayImage::new(w, h).save(e.path()).expect("black mask");
    }
    let err = fails(d, &["reconstruct", "empty", "-o", "rec"]);
    assert!(err.contains("frames[0]") && err.contains("nothing to reconstruct"), "{err}");
    assert!(!d.join("rec").exists());

    // Over the input limits: a clear error naming the field.
    let big = d.join("big");
    copy_dir(&c, &big);
    let tj = big.join("transforms.json");
    let mut t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&tj).expect("json")).expect("json");
    t["frames"][0]["state"] = 99.into();
    std::fs::write(&tj, t.to_string()).expect("write");
    let err = fails(d, &["reconstruct", "big", "-o", "rec"]);
    assert!(err.contains("frames[0].state") && err.contains("below 16"), "{err}");
    t["frames"][0]["state"] = 0.into();
    t["frames"][0]["w"] = 100_000.into();
    std::fs::write(&tj, t.to_string()).expect("write");
    let err = fails(d, &["reconstruct", "big", "-o", "rec"]);
    assert!(err.contains("frames[0].w") && err.contains("8192"), "{err}");
    t["frames"][0]["w"] = serde_json::Value::Null;
    let frame = t["frames"][0].clone();
    t["frames"] = serde_json::Value::Array(vec![frame; 300]);
    std::fs::write(&tj, t.to_string()).expect("write");
    let err = fails(d, &["reconstruct", "big", "-o", "rec"]);
    assert!(err.contains("frames") && err.contains("at most 256"), "{err}");
}

#[test]
fn flags_out_of_range_are_errors_not_clamps() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let cases: [(&[&str], &str); 8] = [
        (&["train", "--data", "x", "-o", "r", "--batch", "0"], "--batch"),
        (&["train", "--data", "x", "-o", "r", "--rays", "0"], "--rays"),
        (&["train", "--data", "x", "-o", "r", "--lr=-1"], "--lr"),
        (&["train", "--data", "x", "-o", "r", "--steps", "0"], "--steps"),
        (&["reconstruct", "x", "-o", "r", "--mesh-res", "0"], "--mesh-res"),
        (&["generate", "--count", "0", "-o", "g"], "--count"),
        (&["generate", "--res", "100000", "-o", "g"], "--res"),
        (&["refit", "--weights", "w", "--data", "x", "-o", "r", "--lr", "nan"], "--lr"),
    ];
    for (args, flag) in cases {
        let err = fails(d, args);
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    assert!(names(d).is_empty(), "nothing is written: {:?}", names(d));
}

#[test]
fn a_failed_train_leaves_no_run_and_resume_needs_a_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sample(d);
    let err = fails(d, &["train", "--data", "g", "--steps", "2", "--resume", "-o", "run"]);
    assert!(err.contains("no checkpoint to continue"), "{err}");
    assert!(!d.join("run").exists());
    let err = fails(
        d,
        &["train", "--data", "g", "--steps", "2", "--init", "nope.safetensors", "-o", "run"],
    );
    assert!(err.contains("nope.safetensors"), "{err}");
    assert!(!d.join("run").exists(), "a failed run leaves no folder");
    // The free-space term is taken where each part's own depth is known.
    let args =
        ["train", "--data", "g", "--steps", "2", "--loss-weights", "free_space=1", "-o", "run"];
    let err = fails(d, &args);
    assert!(err.contains("free_space") && err.contains("--part-depth"), "{err}");
    assert!(!d.join("run").exists());
    // A resumed run keeps its network: a plane resolution for it is refused.
    let args = ["train", "--data", "g", "--steps", "2", "--resume", "--plane-upsample", "16"];
    let err = fails(d, &[&args[..], &["-o", "run"]].concat());
    assert!(err.contains("--plane-upsample") && err.contains("keeps the network"), "{err}");
    assert!(!d.join("run").exists());
    // A session's share that ends before the first step writes nothing, so
    // the same command starts the run later.
    let printed = ok(d, &["train", "--data", "g", "--steps", "2", "--stop-at", "0", "-o", "run"]);
    assert!(printed.contains("no step to run"), "{printed}");
    assert!(!d.join("run").exists(), "no folder without a checkpoint");
    // A new run takes the plane resolution it is given, and records it.
    ok(d, &["train", "--data", "g", "--steps", "1", "--plane-upsample", "16", "-o", "run16"]);
    let model = std::fs::read_to_string(d.join("run16/checkpoint/model.json")).expect("model.json");
    let model: serde_json::Value = serde_json::from_str(&model).expect("json");
    assert_eq!(model["plane_upsample"], 16, "{model}");
}

#[test]
fn an_output_another_art_process_writes_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // As if another art process held the claim on `ex`.
    let claim = art_core::atomic::claim_output(&d.join("ex"), &[], false).expect("claim");
    let err = fails(d, &["export-example", "-o", "ex"]);
    assert!(err.contains("another art process"), "{err}");
    drop(claim);
    ok(d, &["export-example", "-o", "ex"]);
}

#[test]
fn train_and_generate_never_write_into_their_inputs_another_run_or_a_claimed_folder() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let s = sample(d);
    let before = names(&s);
    fn train<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
        [&["train", "--data", "g", "--steps", "2", "-o", out][..], extra].concat()
    }
    // The dataset, or a folder holding it: refused; a sample in it holds
    // files. All untouched.
    for out in ["g", "."] {
        let err = fails(d, &train(out, &[]));
        assert!(err.contains("holds the input"), "-o {out}: {err}");
    }
    let sample_arg = format!("g/{}", s.file_name().expect("name").to_string_lossy());
    let err = fails(d, &train(&sample_arg, &[]));
    assert!(err.contains("already holds files"), "{err}");
    let err = fails(d, &train("init-run", &["--init", "init-run/model.safetensors"]));
    assert!(err.contains("holds the input"), "{err}");
    assert_eq!(names(&s), before, "the sample is untouched");
    assert!(!d.join("g/checkpoint").exists() && !d.join("g/train.json").exists());

    // A folder with other files, or another run, without --resume: refused.
    std::fs::create_dir_all(d.join("notes")).expect("mkdir");
    std::fs::write(d.join("notes/keep.txt"), "x").expect("write");
    let err = fails(d, &train("notes", &[]));
    assert!(err.contains("already holds files") && err.contains("new or empty"), "{err}");
    assert_eq!(names(&d.join("notes")), ["keep.txt"]);
    std::fs::create_dir_all(d.join("old-run")).expect("mkdir");
    std::fs::write(d.join("old-run/train.json"), "{}").expect("write");
    let err = fails(d, &train("old-run", &[]));
    assert!(err.contains("already holds a training run with no checkpoint"), "{err}");
    std::fs::create_dir_all(d.join("old-run/checkpoint")).expect("mkdir");
    std::fs::write(d.join("old-run/checkpoint/state.json"), "{}").expect("write");
    let err = fails(d, &train("old-run", &[]));
    assert!(err.contains("already holds a training run; continue it with --resume"), "{err}");

    // A run or dataset that another art process is writing.
    let claim = art_core::atomic::claim_growing_folder(&d.join("busy"), &[]).expect("claim");
    let err = fails(d, &train("busy", &[]));
    assert!(err.contains("another art process"), "{err}");
    let err = fails(d, &["generate", "--category", "microwave", "--count", "1", "-o", "busy"]);
    assert!(err.contains("another art process"), "{err}");
    drop(claim);
    // A file is not a dataset folder.
    std::fs::write(d.join("file"), "x").expect("write");
    let err = fails(d, &["generate", "--category", "microwave", "--count", "1", "-o", "file"]);
    assert!(err.contains("not a folder"), "{err}");
}

#[test]
fn without_masks_a_plain_background_is_keyed_out_and_a_cluttered_one_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let s = sample(d);
    // The capture without its masks (no mask_path; the images have no alpha).
    let nomask = d.join("nomask");
    copy_dir(&s, &nomask);
    edit_json(&nomask.join("transforms.json"), |json| {
        for f in json["frames"].as_array_mut().expect("frames") {
            f.as_object_mut().expect("frame").remove("mask_path");
        }
    });
    std::fs::remove_dir_all(nomask.join("masks")).expect("rm masks");
    let out = art_in(d, &["reconstruct", "nomask", "-o", "plain-rec"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("keying out") && err.contains("RGB 1.00, 1.00, 1.00"), "{err}");

    // The same frames on a cluttered background: refused, nothing written.
    let cluttered = d.join("cluttered");
    copy_dir(&nomask, &cluttered);
    repaint_images(&cluttered, &s.join("masks"), |x, y, mask| {
        let n = (x * 7919 + y * 104_729) % 251;
        (mask < 128).then(|| image::Rgb([n as u8, (n * 3 % 251) as u8, (n * 7 % 251) as u8]))
    });
    let err = fails(d, &["reconstruct", "cluttered", "-o", "rec"]);
    assert!(err.contains("frames[0]") && err.contains("has no mask"), "{err}");
    assert!(err.contains("not one colour") && err.contains("mask_path"), "{err}");
    assert!(!d.join("rec").exists());
}

#[test]
fn the_backdrop_behind_a_masked_object_does_not_change_the_reconstruction() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let s = sample(d);
    // The same capture with every pixel outside the masks black, and
    // `background` saying so: the network sees the object on white either way.
    let black = d.join("black");
    copy_dir(&s, &black);
    edit_json(&black.join("transforms.json"), |json| {
        json["background"] = serde_json::json!([0.0, 0.0, 0.0]);
    });
    let recoloured = repaint_images(&black, &s.join("masks"), |_, _, mask| {
        (mask == 0).then_some(image::Rgb([0, 0, 0]))
    });
    assert!(recoloured > 0);
    for (capture, out) in [(&s, "rec"), (&black, "rec-black")] {
        ok(d, &["reconstruct", capture.to_str().expect("utf-8"), "--mesh-res", "16", "-o", out]);
    }
    let read = |out: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(out).join("parts.json")).expect("p"))
            .expect("json")
    };
    assert_eq!(read("rec")["parts"], read("rec-black")["parts"]);
}

#[test]
fn cameras_moved_or_scaled_out_of_the_object_frame_are_normalised_or_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let s = sample(d);
    // The reliability probe's cases: every camera translated by +100, or the
    // whole capture scaled ×100 (the images as they were).
    for (name, edit, centre, scale) in [
        ("moved", (|t: f64| t + 100.0) as fn(f64) -> f64, 100.0, 1.0),
        ("scaled", (|t: f64| t * 100.0) as fn(f64) -> f64, 0.0, 100.0),
    ] {
        let c = d.join(name);
        copy_dir(&s, &c);
        edit_json(&c.join("transforms.json"), |json| {
            for f in json["frames"].as_array_mut().expect("frames") {
                for row in 0..3 {
                    let t = f["transform_matrix"][row][3].as_f64().expect("number");
                    f["transform_matrix"][row][3] = serde_json::json!(edit(t));
                }
            }
        });
        // Refused where normalising is not allowed, with nothing written.
        let out = format!("{name}-refused");
        let err = fails(d, &["reconstruct", name, "--normalise", "never", "-o", &out]);
        assert!(err.contains("frames[0].transform_matrix"), "{name}: {err}");
        assert!(err.contains("+Z up") && err.contains("--normalise auto"), "{name}: {err}");
        assert!(!d.join(&out).exists(), "{name}: nothing written");
        // By default the frame is estimated, said, and recorded.
        let out = format!("{name}-rec");
        let run = art_in(d, &["reconstruct", name, "-o", &out]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{name}: {stderr}");
        assert!(
            stderr.contains("not in the object frame") && stderr.contains("capture_from_object"),
            "{stderr}"
        );
        let parts: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(&out).join("parts.json")).expect("parts.json"),
        )
        .expect("json");
        let frame = &parts["capture_from_object"];
        let t: Vec<f64> = (0..3).map(|k| frame["translation"][k].as_f64().expect("t")).collect();
        let got = frame["scale"].as_f64().expect("scale");
        // The estimate is approximate (frame.rs): centre within 0.5 r, size within 30 %.
        assert!(t.iter().all(|v| (v - centre).abs() < 0.5 * scale), "{name}: centre {t:?}");
        assert!((got / scale - 1.0).abs() < 0.3, "{name}: scale {got}");
    }
    // `--refine` on an estimated frame fits its turn and scale too, and the
    // record carries the correction: the estimate's scale times the fit's.
    let refine = ["--refine", "5", "--refine-set", "rays=64", "--refine-set", "eval_stride=8"];
    ok(d, &[&["reconstruct", "moved", "-o", "moved-refined"][..], &refine].concat());
    let read = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(p)).expect("read")).expect("json")
    };
    let report = read("moved-refined/refine.json");
    assert!(report["options"]["frame_lr"].as_f64().expect("frame_lr") > 0.0, "{report}");
    assert_eq!(report["kept"], true, "{report}");
    let correction = report["frame_correction"]["scale"].as_f64().expect("a correction");
    let estimated = read("moved-rec/parts.json")["capture_from_object"]["scale"].as_f64();
    let refined = read("moved-refined/parts.json")["capture_from_object"]["scale"].as_f64();
    let (estimated, refined) = (estimated.expect("scale"), refined.expect("scale"));
    assert!(
        (refined - estimated * correction).abs() < 1e-9,
        "{refined} vs {estimated} × {correction}"
    );
    // `--frame capture`: the outputs carried back to where the object
    // stood (about +100), with no record and no object-frame field.
    ok(d, &["reconstruct", "moved", "--frame", "capture", "-o", "moved-capture"]);
    let parts: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("moved-capture/parts.json")).expect("parts.json"),
    )
    .expect("json");
    assert!(parts.get("capture_from_object").is_none());
    let centre = &parts["parts"][0]["bbox"]["center"];
    for k in 0..3 {
        let c = centre[k].as_f64().expect("centre");
        assert!((c - 100.0).abs() < 1.0, "base box centre {centre}");
    }
    assert!(!d.join("moved-capture/field.safetensors").exists());
    assert!(d.join("moved-capture/object.urdf").exists());
    // The capture as it was reconstructs in its own frame, with no record,
    // refined or not: its frame is not fitted.
    let own = s.to_str().expect("utf-8");
    ok(d, &["reconstruct", own, "-o", "rec"]);
    let parts = std::fs::read_to_string(d.join("rec/parts.json")).expect("parts.json");
    assert!(!parts.contains("capture_from_object"));
    ok(d, &[&["reconstruct", own, "-o", "rec-refined"][..], &refine].concat());
    let parts = std::fs::read_to_string(d.join("rec-refined/parts.json")).expect("parts.json");
    assert!(!parts.contains("capture_from_object"));
    let report = read("rec-refined/refine.json");
    assert_eq!(report["options"]["frame_lr"], 0.0, "{report}");
    assert!(report.get("frame_correction").is_none(), "{report}");
}

/// A capture re-cropped to 4:3 at 4× its resolution (`art repose
/// --keep-frame --recrop`: each view scaled, centred and padded, the
/// intrinsics following) reconstructs to the same parts as the capture
/// itself: the crop around the mask and the resize make the network's
/// input the same picture whatever the image's size and aspect.
#[test]
fn a_capture_recropped_to_4_by_3_at_4x_its_size_reconstructs_the_same() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let s = sample(d); // 32² views
    let name = s.file_name().expect("name").to_string_lossy().to_string();
    ok(d, &["repose", "g", "--keep-frame", "--recrop", "170x128", "-o", "wide"]);
    let wide = d.join("wide").join(&name);
    let img = image::open(wide.join("images/s0_v0.png")).expect("image");
    assert_eq!((img.width(), img.height()), (170, 128));
    let gt = std::fs::read_to_string(wide.join("gt/parts.json")).expect("gt");
    assert!(!gt.contains("capture_from_object"), "--keep-frame keeps the frame");
    ok(d, &["reconstruct", s.to_str().expect("utf-8"), "-o", "rec"]);
    let run = art_in(d, &["reconstruct", wide.to_str().expect("utf-8"), "-o", "rec-wide"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(!stderr.contains("not in the object frame"), "{stderr}");
    let read = |out: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(out).join("parts.json")).expect("p"))
            .expect("json")
    };
    let (a, b) = (read("rec"), read("rec-wide"));
    let (pa, pb) = (a["parts"].as_array().expect("parts"), b["parts"].as_array().expect("parts"));
    assert_eq!(pa.len(), pb.len());
    let num = |v: &serde_json::Value| v.as_f64().expect("number");
    for (x, y) in pa.iter().zip(pb) {
        assert_eq!(x["motion"], y["motion"]);
        for key in ["center", "size"] {
            for k in 0..3 {
                let (u, v) = (num(&x["bbox"][key][k]), num(&y["bbox"][key][k]));
                assert!((u - v).abs() < RECROP_TOLERANCE, "bbox {key}[{k}]: {u} vs {v}");
            }
        }
    }
}

/// How far a box coordinate may move when the views are re-cropped
/// (object radius 1): the resampled pixels differ a little.
const RECROP_TOLERANCE: f64 = 0.05;
