//! Integration tests through the `art` binary.

use std::path::Path;
use std::process::{Command, Output};

fn art(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_art")).args(args).output().expect("run art")
}

fn ok(args: &[&str]) -> String {
    let out = art(args);
    assert!(out.status.success(), "art {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(args: &[&str]) -> String {
    let out = art(args);
    assert!(!out.status.success(), "art {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn export_example_writes_every_format_and_pose_moves_parts() {
    let dir = tempfile::tempdir().expect("tmp");
    let ex = dir.path().join("example");
    ok(&["export-example", "-o", s(&ex)]);
    for f in [
        "parts.json",
        "object.urdf",
        "object.glb",
        "meshes/part_0.obj",
        "meshes/part_1.obj",
        "meshes/part_2.obj",
    ] {
        assert!(ex.join(f).is_file(), "{f}");
    }
    let urdf = std::fs::read_to_string(ex.join("object.urdf")).expect("urdf");
    assert!(
        urdf.contains("<joint name=\"joint_1\" type=\"prismatic\">")
            && urdf.contains("<joint name=\"joint_2\" type=\"revolute\">")
    );

    let posed = dir.path().join("posed");
    ok(&["pose", s(&ex), "--values", "0.2,1.0", "-o", s(&posed)]);
    let rest = std::fs::read_to_string(ex.join("meshes/part_1.obj")).expect("obj");
    let moved = std::fs::read_to_string(posed.join("part_1.obj")).expect("obj");
    assert_ne!(rest, moved);
    assert_eq!(
        std::fs::read_to_string(ex.join("meshes/part_0.obj")).expect("obj"),
        std::fs::read_to_string(posed.join("part_0.obj")).expect("obj")
    );
}

#[test]
fn bad_pose_arguments_fail_without_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let ex = dir.path().join("example");
    ok(&["export-example", "-o", s(&ex)]);
    let out = dir.path().join("posed");
    let err = fails(&["pose", s(&ex), "--values", "0.2", "-o", s(&out)]);
    assert!(err.contains("2 movable parts"), "{err}");
    let err = fails(&["pose", s(&ex), "--state", "5", "-o", s(&out)]);
    assert!(err.contains("--state 5"), "{err}");
    let err = fails(&["pose", s(&dir.path().join("missing")), "--state", "0", "-o", s(&out)]);
    assert!(err.contains("parts.json"), "{err}");
    assert!(!out.exists());
    let leftovers: Vec<_> =
        std::fs::read_dir(dir.path()).expect("ls").flatten().map(|e| e.file_name()).collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
}

#[test]
fn generate_and_preview_a_small_dataset() {
    let dir = tempfile::tempdir().expect("tmp");
    let data = dir.path().join("data");
    let summary = ok(&[
        "generate",
        "--category",
        "microwave",
        "--count",
        "2",
        "--views",
        "2",
        "--novel",
        "1",
        "--res",
        "32",
        "-o",
        s(&data),
    ]);
    assert!(summary.contains("generated 2 samples"), "{summary}");
    let again = ok(&[
        "generate",
        "--category",
        "microwave",
        "--count",
        "2",
        "--views",
        "2",
        "--novel",
        "1",
        "--res",
        "32",
        "-o",
        s(&data),
    ]);
    assert!(again.contains("generated 0 samples (2 already there)"), "{again}");
    let sheet = dir.path().join("sheet.png");
    ok(&["preview", s(&data), "-o", s(&sheet)]);
    let (w, h) = image_size(&sheet);
    assert!(w > 0 && h > 0);
    let err = fails(&["generate", "--category", "spaceship", "-o", s(&data)]);
    assert!(err.contains("spaceship") && err.contains("--category"), "{err}");
    let err = fails(&["generate", "--split", "holdout", "-o", s(&data)]);
    assert!(err.contains("--split"), "{err}");
    // The train split draws random looks (meta.json), `--looks plain` and
    // the test split do not.
    let small = ["--count", "1", "--views", "1", "--novel", "0", "--res", "16", "--sup-res", "16"];
    for (split, looks, meta) in
        [("train", None, true), ("train", Some("plain"), false), ("test", None, false)]
    {
        let out = dir.path().join(format!("{split}-{}", looks.unwrap_or("default")));
        let mut args = vec!["generate", "--category", "laptop", "--split", split];
        args.extend(small);
        args.extend(looks.map(|l| ["--looks", l]).iter().flatten());
        args.extend(["-o", s(&out)]);
        ok(&args);
        let sample = std::fs::read_dir(&out).expect("ls").flatten().next().expect("sample").path();
        assert_eq!(sample.join("meta.json").is_file(), meta, "{split} {looks:?}");
    }
    // A list of categories (the new ones among them).
    let list = dir.path().join("list");
    let mut args = vec!["generate", "--category", "oven,toilet,oven", "--split", "test"];
    args.extend(small);
    args.extend(["-o", s(&list)]);
    let printed = ok(&args);
    assert!(printed.contains("generated 2 samples"), "{printed}");
    let err = fails(&["generate", "--looks", "fancy", "-o", s(&data)]);
    assert!(err.contains("--looks") && err.contains("random"), "{err}");
}

/// `art generate --assets`: a folder of URDF assets becomes samples of the
/// split each asset falls in (by its name; both assets here are train-split
/// names), with `gt/source.json`; an asset it cannot import is listed with
/// its reason and the others are still written; a split without assets is
/// an error that says so.
#[test]
fn generate_renders_urdf_assets_and_lists_the_ones_it_refuses() {
    let dir = tempfile::tempdir().expect("tmp");
    let assets = dir.path().join("assets");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../crates/art-data/tests/fixtures/assets/nested-cabinet");
    for name in ["nested-cabinet", "continuous-knob"] {
        let to = assets.join(name);
        std::fs::create_dir_all(to.join("meshes")).expect("mkdir");
        for f in ["cabinet.urdf", "meshes/box.obj", "meshes/box.mtl"] {
            std::fs::copy(fixture.join(f), to.join(f)).expect("copy fixture");
        }
    }
    let broken = assets.join("continuous-knob/cabinet.urdf");
    let text = std::fs::read_to_string(&broken).expect("urdf");
    std::fs::write(
        &broken,
        text.replace(
            r#"name="knob_turn" type="revolute""#,
            r#"name="knob_turn" type="continuous""#,
        ),
    )
    .expect("write");
    let out_dir = dir.path().join("data");
    let args = ["generate", "--assets", s(&assets), "--views", "2", "--novel", "1", "--res", "32"];
    let out = art(&[&args[..], &["-o", s(&out_dir)]].concat());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("refused: asset")
            && stderr.contains("continuous-knob")
            && stderr.contains("joint `knob_turn` is continuous"),
        "{stderr}"
    );
    let sample = out_dir.join("asset-nested-cabinet_s0");
    for f in [
        "transforms.json",
        "gt/parts.json",
        "gt/object.urdf",
        "gt/source.json",
        "meta.json",
        "supervise/transforms.json",
    ] {
        assert!(sample.join(f).is_file(), "{f}");
    }
    assert_eq!(
        std::fs::read_dir(&out_dir)
            .expect("data")
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_dir())
            .count(),
        1
    );
    let source: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(sample.join("gt/source.json")).expect("source"),
    )
    .expect("json");
    assert_eq!(source["parts"][2]["frozen"]["knob_turn"], 0.4);
    let err = fails(&[&args[..], &["--split", "val", "-o", s(&dir.path().join("val"))]].concat());
    assert!(err.contains("no asset of the val split"), "{err}");
    assert!(!dir.path().join("val").exists());
    let err = fails(&[&args[..], &["--category", "laptop", "-o", s(&out_dir)]].concat());
    assert!(err.contains("cannot be used with"), "{err}");
}

/// `art import colmap`: a COLMAP text model written from a test sample's
/// cameras (one folder per state, masks beside) imports into a capture that
/// reconstructs to the same result as the sample itself.
#[test]
fn a_colmap_model_of_a_sample_imports_and_reconstructs_the_same() {
    use art_core::formats::capture::Capture;
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let data = d.join("data");
    ok(&[
        "generate",
        "--category",
        "microwave",
        "--count",
        "1",
        "--split",
        "test",
        "--views",
        "3",
        "--novel",
        "0",
        "--res",
        "48",
        "-o",
        s(&data),
    ]);
    let sample = data.join("microwave_2000000_s0");
    let cap = Capture::read(&sample).expect("capture");
    let (images, masks) = (d.join("colmap/images"), d.join("colmap/masks"));
    let mut names = vec![];
    for f in &cap.frames {
        let name =
            format!("state{}/{}", f.state, f.image.file_name().expect("name").to_string_lossy());
        for (from, to) in [(&f.image, &images), (f.mask.as_ref().expect("mask"), &masks)] {
            std::fs::create_dir_all(to.join(format!("state{}", f.state))).expect("mkdir");
            std::fs::copy(from, to.join(&name)).expect("copy");
        }
        names.push(name);
    }
    let cameras: Vec<_> = cap.frames.iter().map(|f| f.camera).collect();
    let model = d.join("colmap/sparse");
    art_core::formats::colmap::write_colmap_model(&cameras, &names, &model).expect("model");
    let imported = d.join("imported");
    ok(&[
        "import",
        "colmap",
        s(&model),
        "--images",
        s(&images),
        "--masks",
        s(&masks),
        "--state-dirs",
        "-o",
        s(&imported),
    ]);
    let back = Capture::read(&imported).expect("imported capture");
    assert_eq!(back.frames.len(), cap.frames.len());
    assert_eq!(back.state_count, 2);
    for (a, b) in cap.frames.iter().zip(&back.frames) {
        assert_eq!(a.state, b.state);
        let (pa, pb) = (
            a.camera.world_from_camera.translation.vector,
            b.camera.world_from_camera.translation.vector,
        );
        assert!((pa - pb).norm() < 1e-9, "camera centres {pa:?} vs {pb:?}");
    }
    for (capture, out) in [(&sample, "rec-sample"), (&imported, "rec-imported")] {
        ok(&["reconstruct", s(capture), "--mesh-res", "24", "-o", s(&d.join(out))]);
    }
    let read = |out: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(d.join(out).join("parts.json")).expect("parts"),
        )
        .expect("json")
    };
    let (a, b) = (read("rec-sample"), read("rec-imported"));
    let (pa, pb) = (a["parts"].as_array().expect("parts"), b["parts"].as_array().expect("parts"));
    assert_eq!(pa.len(), pb.len());
    for (x, y) in pa.iter().zip(pb) {
        assert_eq!(x["motion"], y["motion"]);
        for key in ["center", "size"] {
            for k in 0..3 {
                let (u, v) = (
                    x["bbox"][key][k].as_f64().expect("n"),
                    y["bbox"][key][k].as_f64().expect("n"),
                );
                assert!((u - v).abs() < 1e-4, "{key}: {u} vs {v}");
            }
        }
    }
    // Without a state for every image, nothing is written.
    let err =
        fails(&["import", "colmap", s(&model), "--images", s(&images), "-o", s(&d.join("none"))]);
    assert!(err.contains("--state-dirs"), "{err}");
    assert!(!d.join("none").exists());

    // The same cameras as nerfstudio's transforms.json (top-level OPENCV
    // intrinsics, per-frame mask_path, no states: a CSV by file name).
    let k = cap.frames[0].camera.intrinsics;
    let ns_frames: Vec<_> = cap
        .frames
        .iter()
        .zip(&names)
        .map(|(f, name)| {
            serde_json::json!({
                "file_path": format!("images/{name}"),
                "mask_path": format!("masks/{name}"),
                "transform_matrix": art_core::formats::capture::matrix_from_rigid(
                    &f.camera.world_from_camera),
            })
        })
        .collect();
    let ns = serde_json::json!({
        "camera_model": "OPENCV", "fl_x": k.fl_x, "fl_y": k.fl_y, "cx": k.cx, "cy": k.cy,
        "w": k.width, "h": k.height, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "frames": ns_frames,
    });
    let ns_json = d.join("colmap/transforms.json");
    std::fs::write(&ns_json, serde_json::to_string(&ns).expect("json")).expect("write");
    let csv: String = cap
        .frames
        .iter()
        .zip(&names)
        .map(|(f, name)| format!("{},{}\n", name.rsplit('/').next().expect("file"), f.state))
        .collect();
    std::fs::write(d.join("states.csv"), format!("image,state\n{csv}")).expect("csv");
    let err = fails(&["import", "nerfstudio", s(&ns_json), "-o", s(&d.join("none"))]);
    assert!(err.contains("no `state`") && err.contains("--states"), "{err}");
    assert!(!d.join("none").exists());
    let ns_capture = d.join("ns");
    let states = d.join("states.csv");
    ok(&["import", "nerfstudio", s(&ns_json), "--states", s(&states), "-o", s(&ns_capture)]);
    let back = Capture::read(&ns_capture).expect("nerfstudio capture");
    assert_eq!(back.frames.len(), cap.frames.len());
    for (a, b) in cap.frames.iter().zip(&back.frames) {
        assert_eq!(a.state, b.state);
        let m = (a.camera.world_from_camera.to_homogeneous()
            - b.camera.world_from_camera.to_homogeneous())
        .abs()
        .max();
        assert!(m < 1e-9, "camera differs by {m}");
        assert_eq!(a.camera.intrinsics, b.camera.intrinsics);
        let (ia, ib) = (image::open(&a.image).expect("a"), image::open(&b.image).expect("b"));
        assert_eq!(ia.to_rgb8(), ib.to_rgb8());
    }
}

#[test]
fn view_writes_one_page_and_never_replaces_a_file_it_did_not_write() {
    let dir = tempfile::tempdir().expect("tmp");
    let ex = dir.path().join("example");
    ok(&["export-example", "-o", s(&ex)]);
    let page = dir.path().join("example.html");
    let printed = ok(&["view", s(&ex), "-o", s(&page)]);
    assert!(printed.contains("wrote"), "{printed}");
    let html = std::fs::read_to_string(&page).expect("page");
    assert!(html.contains("id=\"art-scene\"") && html.contains("ArtPose"), "scene and pose code");
    // once more onto its own page: fine; onto anything else: refused
    ok(&["view", s(&ex), "-o", s(&page)]);
    let notes = dir.path().join("notes.html");
    std::fs::write(&notes, "<html>mine</html>").expect("write");
    let err = fails(&["view", s(&ex), "-o", s(&notes)]);
    assert!(err.contains("notes.html") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&notes).expect("read"), "<html>mine</html>");
    ok(&["view", s(&ex), "-o", s(&notes), "--force"]);
    // the truth with another object to compare; a missing folder names itself
    ok(&["view", s(&ex), "--compare", s(&ex), "-o", s(&page)]);
    let err = fails(&["view", s(&dir.path().join("nowhere")), "-o", s(&page)]);
    assert!(err.contains("nowhere"), "{err}");
    let err = fails(&["view", s(&ex), "-o", s(dir.path())]);
    assert!(err.contains("is a folder"), "{err}");
}

fn image_size(p: &Path) -> (u32, u32) {
    let bytes = std::fs::read(p).expect("png");
    // PNG IHDR: width and height are big-endian u32 at bytes 16..24.
    (
        u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]),
        u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]),
    )
}

#[test]
fn reconstruct_a_generated_sample_with_the_bundled_weights() {
    let dir = tempfile::tempdir().expect("tmp");
    let data = dir.path().join("data");
    ok(&[
        "generate",
        "--category",
        "storage",
        "--count",
        "1",
        "--views",
        "4",
        "--novel",
        "2",
        "--res",
        "64",
        "--sup-res",
        "64",
        "--split",
        "test",
        "-o",
        s(&data),
    ]);
    let sample = std::fs::read_dir(&data).expect("ls").flatten().next().expect("sample").path();
    let out = dir.path().join("rec");
    let printed =
        ok(&["reconstruct", s(&sample), "--mesh-res", "32", "--timings", "--view", "-o", s(&out)]);
    assert!(printed.contains("forward"), "{printed}");
    for f in [
        "parts.json",
        "object.urdf",
        "object.glb",
        "field.safetensors",
        "mesh_report.json",
        "scores.json",
        "view.html",
        "timings.json",
        "meshes/part_0.obj",
        "meshes/part_0.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // parts.json and object.urdf agree.
    let parts = art_core::formats::parts_json::read_parts_json(&out.join("parts.json"), true)
        .expect("parts.json");
    let joints = art_core::formats::urdf::read_urdf_joints(&out.join("object.urdf")).expect("urdf");
    assert_eq!(joints.len(), parts.movable().count());
    for ((k, _, j), u) in parts.movable().zip(&joints) {
        assert_eq!(u.child, format!("part_{k}"));
        assert_eq!(u.kind, Some(j.kind));
        assert!((u.axis - j.axis.into_inner()).norm() < 1e-9 && (u.origin - j.pivot).norm() < 1e-9);
        // `--axis-snap`'s default (25°): an axis is on a frame axis, or far
        // from every one.
        let a = j.axis.into_inner();
        let off_deg = a.amax().min(1.0).acos().to_degrees();
        assert!(off_deg == 0.0 || off_deg > 25.0, "part_{k}: axis {a:?} is {off_deg}° off");
    }
    // mesh_report.json: one entry per part, naming its mesh as parts.json does.
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("mesh_report.json")).expect("mesh_report.json"),
    )
    .expect("json");
    let entries = report["parts"].as_array().expect("parts");
    assert_eq!(entries.len(), parts.parts.len());
    for (k, e) in entries.iter().enumerate() {
        assert_eq!(e["mesh"], format!("meshes/part_{k}.obj"));
        assert!(e["closed"].is_boolean() && e["boundary_edges"].is_u64());
    }
    let gt = art_core::formats::parts_json::read_parts_json(&sample.join("gt/parts.json"), false)
        .expect("gt");
    assert_eq!(parts.parts.len(), gt.parts.len());
    // --refine: refine.json with a loss per step, the stage in
    // timings.json; a bad setting fails before anything is written.
    let refined = dir.path().join("refined");
    let printed = ok(&[
        "reconstruct",
        s(&sample),
        "--mesh-res",
        "32",
        "--refine",
        "3",
        "--refine-set",
        "rays=64",
        "--refine-set",
        "eval_stride=8",
        "-o",
        s(&refined),
    ]);
    assert!(printed.contains("refine: 3 steps"), "{printed}");
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("json")
    };
    let report = read(&refined.join("refine.json"));
    assert_eq!(report["losses"].as_array().expect("losses").len(), 3, "{report}");
    assert!(report["start_loss"].is_number() && report["kept"].is_boolean(), "{report}");
    assert!(read(&refined.join("timings.json"))["refine"].as_f64().expect("refine") > 0.0);
    let bad = dir.path().join("bad");
    let err =
        fails(&["reconstruct", s(&sample), "--refine", "--refine-set", "nope=1", "-o", s(&bad)]);
    assert!(err.contains("no such setting"), "{err}");
    assert!(!bad.exists());
    let err = fails(&["reconstruct", s(&sample), "--axis-snap", "50", "-o", s(&bad)]);
    assert!(err.contains("--axis-snap") && err.contains("[0, 45]"), "{err}");
    assert!(!bad.exists());
    // And it can be scored.
    let json = dir.path().join("metrics.json");
    ok(&["eval", s(&out), s(&sample), "--json", s(&json)]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("metrics");
    assert!(
        m["psnr"].as_f64().is_some()
            && m["lpips"].as_f64().is_some()
            && m["chamfer"].as_f64().is_some()
    );

    // `art render`: the ground truth rendered from the novel cameras is the
    // generator's own novel image, byte for byte; a reconstruction animates.
    let novel = sample.join("novel/transforms.json");
    let gt_render = dir.path().join("gt_render");
    ok(&[
        "render",
        s(&sample.join("gt")),
        "--state",
        "1",
        "--cameras",
        s(&novel),
        "-o",
        s(&gt_render),
    ]);
    assert_eq!(
        std::fs::read(gt_render.join("view_2.png")).expect("render"),
        std::fs::read(sample.join("novel/images/s1_v0.png")).expect("novel")
    );
    let rec_render = dir.path().join("rec_render");
    ok(&[
        "render",
        s(&out),
        "--values",
        &vec!["0.1"; parts.movable().count()].join(","),
        "--cameras",
        s(&novel),
        "--gif",
        "-o",
        s(&rec_render),
    ]);
    assert!(rec_render.join("animation.gif").is_file() && rec_render.join("view_0.png").is_file());
    let err = fails(&[
        "render",
        s(&out),
        "--values",
        "1,2,3,4,5,6,7,8,9",
        "--cameras",
        s(&novel),
        "-o",
        s(&dir.path().join("r2")),
    ]);
    assert!(err.contains("--values"), "{err}");

    // Bad input: too many parts, a missing weights folder: errors, no output.
    let bad = dir.path().join("bad");
    let err = fails(&["reconstruct", s(&sample), "--parts", "99", "-o", s(&bad)]);
    assert!(err.contains("part slots"), "{err}");
    let err = fails(&[
        "reconstruct",
        s(&sample),
        "--weights",
        s(&dir.path().join("nope")),
        "-o",
        s(&bad),
    ]);
    assert!(err.contains("weights folder does not exist"), "{err}");
    let err = fails(&["reconstruct", s(&dir.path().join("nocapture")), "-o", s(&bad)]);
    assert!(err.contains("transforms.json"), "{err}");
    assert!(!bad.exists());
}

/// Pixels that differ from the background by more than 0.2 in a channel.
fn foreground(p: &Path, background: [u8; 3]) -> Vec<bool> {
    let img = image::open(p).expect("png").to_rgb8();
    img.pixels().map(|px| (0..3).any(|c| px[c].abs_diff(background[c]) > 51)).collect()
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let both = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let either = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    both as f64 / either.max(1) as f64
}

#[test]
fn render_field_volume_renders_a_reconstruction_where_its_meshes_are() {
    let dir = tempfile::tempdir().expect("tmp");
    let data = dir.path().join("data");
    ok(&[
        "generate",
        "--category",
        "storage",
        "--count",
        "1",
        "--views",
        "4",
        "--novel",
        "0",
        "--res",
        "32",
        "--sup-res",
        "32",
        "--split",
        "test",
        "-o",
        s(&data),
    ]);
    let sample = std::fs::read_dir(&data).expect("ls").flatten().next().expect("sample").path();
    let rec = dir.path().join("rec");
    ok(&["reconstruct", s(&sample), "--mesh-res", "32", "-o", s(&rec)]);
    let cameras = sample.join("transforms.json");
    let (field, meshes) = (dir.path().join("field"), dir.path().join("meshes"));
    let printed = ok(&[
        "render",
        s(&rec),
        "--state",
        "1",
        "--cameras",
        s(&cameras),
        "--field",
        "--gif",
        "-o",
        s(&field),
    ]);
    assert!(printed.contains("8 views + animation.gif"), "{printed}");
    assert!(field.join("animation.gif").is_file());
    ok(&["render", s(&rec), "--state", "1", "--cameras", s(&cameras), "-o", s(&meshes)]);
    // The volume-rendered fields cover what the marching-cubes meshes cover.
    // Measured here: IoU 0.69–0.79 per view (mean 0.74). Broken cameras
    // give 0 and fields at twice their box size 0.42–0.47 (mean 0.45). (With
    // the bundled smoke-test weights the moving parts barely show, so a
    // wrong pose hardly changes the masks: art-recon's unit test
    // `field_render_poses_parts_like_the_kinematics` checks the posing.)
    let mut ious = vec![];
    for i in 0..8 {
        let (f, m) = (field.join(format!("view_{i}.png")), meshes.join(format!("view_{i}.png")));
        assert_eq!(image_size(&f), (32, 32), "view_{i}.png");
        let (ff, mf) = (foreground(&f, [255; 3]), foreground(&m, [255; 3]));
        assert!(ff.iter().any(|&x| x), "view_{i}: the field render is empty");
        ious.push(iou(&ff, &mf));
    }
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    let min = ious.iter().copied().fold(1.0, f64::min);
    assert!(mean > 0.6 && min > 0.5, "field/mesh foreground IoU per view {ious:?}");

    // Without field.safetensors (a ground truth): an error naming it.
    let err = fails(&[
        "render",
        s(&sample.join("gt")),
        "--state",
        "0",
        "--cameras",
        s(&cameras),
        "--field",
        "-o",
        s(&dir.path().join("bad")),
    ]);
    assert!(err.contains("field.safetensors") && err.contains("does not exist"), "{err}");
    assert!(!dir.path().join("bad").exists());
}

#[test]
fn benchmark_a_small_split_beside_the_mean_prior() {
    let dir = tempfile::tempdir().expect("tmp");
    let gen = |split: &str, count: &str, novel: &str, out: &Path| {
        ok(&[
            "generate",
            "--category",
            "all",
            "--count",
            count,
            "--views",
            "4",
            "--novel",
            novel,
            "--res",
            "64",
            "--sup-res",
            "64",
            "--split",
            split,
            "-o",
            s(out),
        ]);
    };
    let (train, test) = (dir.path().join("train"), dir.path().join("test"));
    gen("train", "2", "0", &train);
    gen("test", "1", "2", &test);
    // One broken sample (an input image gone): recorded as failed, and the
    // benchmark goes on with the others.
    let mut names: Vec<_> =
        std::fs::read_dir(&test).expect("ls").flatten().map(|e| e.path()).collect();
    names.sort();
    let broken = &names[0];
    let transforms: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(broken.join("transforms.json")).expect("transforms.json"),
    )
    .expect("json");
    let image = transforms["frames"][0]["file_path"].as_str().expect("file_path").to_string();
    std::fs::remove_file(broken.join(&image)).expect("rm");
    let broken_name = broken.file_name().expect("name").to_string_lossy().into_owned();
    let out = dir.path().join("bench");
    let printed = ok(&[
        "benchmark",
        "--data",
        s(&test),
        "--baseline-data",
        s(&train),
        "--mesh-res",
        "24",
        "--limit",
        "3",
        "--no-lpips",
        "--refine",
        "2",
        "--refine-set",
        "rays=64",
        "--refine-set",
        "eval_stride=8",
        "--looks",
        "-o",
        s(&out),
    ]);
    assert!(printed.contains("## Overall: model vs mean-prior baseline"), "{printed}");
    assert!(printed.contains("## Shift: plain vs random looks"), "{printed}");
    assert!(out.join("looks-metrics.jsonl").is_file());
    // The random looks' reconstructions are not on the sheet: removed once
    // scored (without --keep-recon), and their empty folder with them.
    assert!(!out.join("recon-looks").exists());
    let shifted: Vec<_> =
        std::fs::read_dir(out.join("data-looks")).expect("ls").flatten().collect();
    assert!(!shifted.is_empty() && shifted.iter().all(|e| e.path().join("meta.json").is_file()));
    assert!(printed.contains("## Overall: feed-forward vs refined"), "{printed}");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("metrics.jsonl"))
        .expect("metrics.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["sample"], broken_name.as_str());
    let failed = lines[0]["failed"].as_str().expect("failed");
    assert!(failed.contains(image.trim_end_matches(".png")), "{failed}");
    for l in &lines[1..] {
        assert!(l["model"]["giou_dist"].is_number(), "{l}");
        assert!(l["baseline"]["giou_dist"].is_number(), "{l}");
        assert!(l["model"]["runtime_s"].is_number(), "{l}");
        let sample = l["sample"].as_str().expect("sample");
        assert!(out.join("recon").join(sample).join("object.urdf").is_file());
        assert!(l["refined"]["giou_dist"].is_number(), "{l}");
        assert!(out.join("recon-refined").join(sample).join("refine.json").is_file());
    }
    let report = std::fs::read_to_string(out.join("report.md")).expect("report");
    assert!(report.contains("given the category and the part count"));
    assert!(report.contains("1 of 3 samples failed") && report.contains(&broken_name), "{report}");
    for png in ["hist_giou_dist.png", "bars_giou_dist.png", "bars_chamfer.png"] {
        assert!(out.join(png).is_file(), "{png}");
    }
    // The sheet of reconstructions: the two scored samples' category (a
    // row), each row the first input of both states and four tiles per
    // state (prediction and truth, meshes and parts).
    let sheet = image::open(out.join("reconstructions.png")).expect("reconstructions.png");
    assert!(sheet.width() > 10 * 96, "{} wide", sheet.width());
    // A folder with no samples: an error, no output.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    let bad = dir.path().join("bad");
    let err = fails(&["benchmark", "--data", s(&empty), "-o", s(&bad)]);
    assert!(err.contains("no dataset samples"), "{err}");
    assert!(!bad.exists());
}

#[test]
fn demo_runs_end_to_end_on_the_bundled_weights() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("demo");
    let printed = ok(&["demo", "--seed", "4", "-o", s(&out)]);
    assert!(printed.contains("seed 4"), "{printed}");
    assert!(printed.contains("gIoU dist"), "{printed}");
    for f in ["metrics.json", "contact_sheet.png", "view.html", "reconstruction/object.urdf"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Seed 4 picks the fifth articulated category and test object 0.
    assert!(printed.contains("bucket_2000000_s0"), "{printed}");
    let err = fails(&["demo", "--category", "static", "-o", s(&dir.path().join("x"))]);
    assert!(err.contains("--category"), "{err}");
}

#[test]
fn the_binary_works_alone_in_an_empty_folder() {
    // no checkout around it: the weights it ships are inside it
    let dir = tempfile::tempdir().expect("tmp");
    let bin = dir.path().join("art");
    std::fs::copy(env!("CARGO_BIN_EXE_art"), &bin).expect("copy the binary");
    let out = Command::new(&bin)
        .args(["demo", "--seed", "1", "-o", "demo"])
        .current_dir(dir.path())
        .env_remove("CARGO_MANIFEST_DIR")
        .output()
        .expect("run the copy");
    let printed = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{printed}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        printed.contains("LPIPS") && dir.path().join("demo/metrics.json").is_file(),
        "{printed}"
    );
    // and it did not read them from the checkout it was built in
    let checkout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let checkout = checkout.canonicalize().expect("checkout");
    let line = printed.lines().find(|l| l.starts_with("weights: ")).expect("a weights line");
    let used = Path::new(line.trim_start_matches("weights: "));
    assert!(!used.starts_with(&checkout), "{line}");
}

/// The joint values of a reconstruction's movable parts, per state.
fn predicted_values(rec: &Path) -> Vec<Vec<f64>> {
    let parts = art_core::formats::parts_json::read_parts_json(&rec.join("parts.json"), true)
        .expect("parts.json");
    parts.parts.iter().skip(1).map(|p| p.values.clone()).collect()
}

#[test]
fn the_bundled_weights_read_each_state_from_its_own_images() {
    // The first five laptops of the test split, each reconstructed as it is
    // and with the `state` labels of its frames swapped (the swapped
    // capture points at the same image files): the lid's predicted opening
    // must follow the images, not the state index. Swapping the labels
    // swaps which state opens more, on every laptop; and the state that
    // opens more is the true one on at least four of the five. (The
    // bundled weights read a lid opened past ≈ 100° as less open than it
    // is: of the split's 35 laptops, 31 get the more open state right, and
    // the 4 others have both states open, one past 100°, as the first one
    // here.)
    let dir = tempfile::tempdir().expect("tmp");
    let data = dir.path().join("data");
    let gen = ["generate", "--category", "laptop", "--count", "5", "--split", "test"];
    let res = ["--views", "4", "--novel", "0", "--res", "64", "--sup-res", "64"];
    ok(&[&gen[..], &res[..], &["-o", s(&data)]].concat());
    let mut right = 0;
    for k in 0..5 {
        let name = format!("laptop_{}_s0", 2_000_000 + k);
        let sample = data.join(&name);
        let text = std::fs::read_to_string(sample.join("transforms.json")).expect("transforms");
        let mut t: serde_json::Value = serde_json::from_str(&text).expect("json");
        let prefix = |v: &mut serde_json::Value| {
            if let Some(p) = v.as_str() {
                *v = format!("../data/{name}/{p}").into();
            }
        };
        for f in t["frames"].as_array_mut().expect("frames") {
            let state = f["state"].as_u64().expect("state");
            f["state"] = (1 - state).into();
            for key in ["file_path", "mask_path", "depth_path", "partmask_path"] {
                prefix(&mut f[key]);
            }
            for key in ["part_paths", "part_depth_paths"] {
                for p in f[key].as_array_mut().into_iter().flatten() {
                    prefix(p);
                }
            }
        }
        let swapped = dir.path().join(format!("swapped{k}"));
        std::fs::create_dir_all(&swapped).expect("mkdir");
        std::fs::write(swapped.join("transforms.json"), t.to_string()).expect("write");

        let (a, b) = (dir.path().join(format!("a{k}")), dir.path().join(format!("b{k}")));
        ok(&["reconstruct", s(&sample), "--mesh-res", "8", "-o", s(&a)]);
        ok(&["reconstruct", s(&swapped), "--mesh-res", "8", "-o", s(&b)]);
        let truth =
            art_core::formats::parts_json::read_parts_json(&sample.join("gt/parts.json"), true)
                .expect("gt");
        let delta = |v: &[f64]| v[0] - v[1];
        let true_delta = delta(&truth.parts[1].values);
        let (pa, pb) = (predicted_values(&a), predicted_values(&b));
        let (da, db) = (delta(&pa[0]), delta(&pb[0]));
        assert!(true_delta.abs() > 0.3, "{name}'s lid moves: {true_delta}");
        assert!(
            da * db < 0.0,
            "{name}: with the states swapped the lid {:?} should swap, got {:?}",
            pa[0],
            pb[0]
        );
        if da * true_delta > 0.0 {
            right += 1;
        }
    }
    assert!(right >= 4, "the more open state right on {right} of 5 laptops");
}
