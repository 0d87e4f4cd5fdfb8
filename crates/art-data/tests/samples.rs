//! Dataset samples: the folder layout of FORMATS.md, readable as a capture,
//! and byte-identical for the same seed whatever the thread count.

use art_core::formats::capture::Capture;
use art_core::formats::parts_json::read_parts_json;
use art_data::dataset::{generate, DatasetSpec, Outcome, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use std::collections::BTreeMap;
use std::path::Path;

fn small_spec(categories: Vec<Category>) -> DatasetSpec {
    DatasetSpec {
        categories,
        count: 1,
        seed: 3,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings {
            views: 2,
            states: 2,
            novel: 2,
            res: 32,
            sup_res: 64,
            ..Default::default()
        },
    }
}

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("ls").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).expect("prefix").to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    out
}

#[test]
fn same_seed_gives_byte_identical_samples_whatever_the_threads() {
    let spec = small_spec(vec![Category::Storage, Category::Microwave]);
    let a = tempfile::tempdir().expect("tmp");
    let b = tempfile::tempdir().expect("tmp");
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
    one.install(|| generate(&spec, a.path(), &|_, _| {})).expect("generate");
    two.install(|| generate(&spec, b.path(), &|_, _| {})).expect("generate");
    let (fa, fb) = (files(a.path()), files(b.path()));
    assert!(fa.len() > 20);
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (k, v) in &fa {
        assert!(fb[k] == *v, "{k} differs");
    }
}

#[test]
fn a_sample_is_a_capture_with_ground_truth_and_extras() {
    let spec = small_spec(vec![Category::DrawerCabinet]);
    let dir = tempfile::tempdir().expect("tmp");
    let out = generate(&spec, dir.path(), &|_, _| {}).expect("generate");
    let sample = dir.path().join(out[0].0.name());
    let cap = Capture::read(&sample).expect("capture");
    assert_eq!(cap.state_count, 2);
    assert_eq!(cap.frames.len(), 4);
    let gt = read_parts_json(&sample.join("gt/parts.json"), true).expect("gt");
    assert_eq!(gt.category.as_deref(), Some("drawer-cabinet"));
    assert_eq!(cap.part_count, Some(gt.parts.len()));
    for (i, f) in cap.frames.iter().enumerate() {
        assert_eq!(f.part_images.len(), gt.parts.len());
        assert_eq!(image::image_dimensions(&f.part_images[0]).expect("dims"), (64, 64));
        assert!(f.depth.is_some() && f.partmask.is_some() && f.mask.is_some());
        // Each part's own depth: where its image is fully covered, a ray
        // depth within the object's bounding sphere (r = 1); where it is
        // empty, 0 (no hit).
        assert_eq!(f.part_depths.len(), gt.parts.len());
        let eye = f.camera.world_from_camera.translation.vector.norm() as f32;
        for (image, depth) in f.part_images.iter().zip(&f.part_depths) {
            let rgba = image::open(image).expect("part image").to_rgba8();
            let depth = image::open(depth).expect("part depth").to_luma16();
            assert_eq!(depth.dimensions(), rgba.dimensions());
            for (c, d) in rgba.pixels().zip(depth.pixels()) {
                let d = d.0[0] as f32 / art_raster::DEPTH_SCALE;
                match c.0[3] {
                    0 => assert_eq!(d, 0.0, "{}: depth where the part is not", image.display()),
                    255 => assert!((eye - 1.01..=eye + 1.01).contains(&d), "{d} from {eye}"),
                    _ => {}
                }
            }
        }
        let img = cap.load_image(i).expect("image");
        assert!(img.mask.expect("mask").iter().any(|&m| m > 0.5), "object visible");
    }
    let novel = Capture::read(sample.join("novel")).expect("novel capture");
    assert_eq!(novel.frames.len(), 4);
    for f in ["gt/object.urdf", "gt/object.glb", "gt/meshes/part_0.obj"] {
        assert!(sample.join(f).is_file(), "{f}");
    }
    // Re-running skips the complete sample.
    let again = generate(&spec, dir.path(), &|_, _| {}).expect("generate");
    assert!(matches!(again[0].1, Outcome::Skipped));
    // Re-running with other settings is refused, not skipped.
    for other in [
        SampleSettings { res: 48, ..spec.sample.clone() },
        SampleSettings { views: 3, ..spec.sample.clone() },
        SampleSettings { looks: art_data::looks::LooksMode::Random, ..spec.sample.clone() },
    ] {
        let spec = DatasetSpec { sample: other, ..spec.clone() };
        let e = generate(&spec, dir.path(), &|_, _| {}).expect_err("other settings");
        assert!(e.to_string().contains("written with other settings"), "{e}");
    }
    // A damaged sample (a file gone) is written again, the same as before.
    let mask = cap.frames[1].mask.clone().expect("mask");
    let before = std::fs::read(&mask).expect("mask");
    std::fs::remove_file(&mask).expect("rm");
    let repaired = generate(&spec, dir.path(), &|_, _| {}).expect("generate");
    assert!(matches!(repaired[0].1, Outcome::Written(_)));
    assert_eq!(std::fs::read(&mask).expect("mask again"), before);
}

#[test]
fn extra_supervision_views_leave_the_inputs_as_they_were() {
    let plain = small_spec(vec![Category::Laptop]);
    let mut extra = plain.clone();
    extra.sample.supervision = 3;
    let (a, b) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
    let out = generate(&plain, a.path(), &|_, _| {}).expect("generate");
    generate(&extra, b.path(), &|_, _| {}).expect("generate");
    let name = out[0].0.name();
    let (fa, fb) = (files(&a.path().join(&name)), files(&b.path().join(&name)));
    // Every file of the plain sample is there, byte for byte; the rest is
    // under supervise/.
    for (k, v) in &fa {
        assert!(fb.get(k) == Some(v), "{k} differs");
    }
    assert!(fb.keys().filter(|k| !fa.contains_key(*k)).all(|k| k.starts_with("supervise/")));
    let sup = Capture::read(b.path().join(&name).join("supervise")).expect("supervise/");
    assert_eq!(sup.state_count, 2);
    assert_eq!(sup.frames.len(), 6);
    let inputs = Capture::read(b.path().join(&name)).expect("capture");
    let parts = inputs.part_count.expect("part count");
    for f in &sup.frames {
        assert_eq!(f.part_images.len(), parts);
        assert_eq!(f.part_depths.len(), parts, "each part's depth, as for the inputs");
        assert_eq!(image::image_dimensions(&f.part_images[0]).expect("dims"), (64, 64));
        assert!(f.mask.is_some() && f.depth.is_none());
        // not one of the input cameras
        assert!(inputs.frames.iter().all(|i| {
            (i.camera.world_from_camera.translation.vector
                - f.camera.world_from_camera.translation.vector)
                .norm()
                > 1e-6
        }));
    }
}

#[test]
fn random_looks_are_recorded_seeded_and_leave_the_object_and_its_states_alone() {
    use art_data::looks::{Looks, LooksMode, MaterialStyle};
    let plain = small_spec(vec![Category::Storage, Category::Microwave, Category::Laptop]);
    let mut random = plain.clone();
    random.sample.looks = LooksMode::Random;
    random.sample.supervision = 1;
    let (a, b, c) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    let out = generate(&plain, a.path(), &|_, _| {}).expect("generate");
    generate(&random, b.path(), &|_, _| {}).expect("generate");
    generate(&random, c.path(), &|_, _| {}).expect("generate");
    for (job, _) in &out {
        let name = job.name();
        let (pa, pb) = (a.path().join(&name), b.path().join(&name));
        // Seeded: the same files, byte for byte.
        assert_eq!(files(&pb), files(&c.path().join(&name)), "{name}");
        assert!(!pa.join("meta.json").exists(), "plain samples have no meta.json");
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(pb.join("meta.json")).expect("meta.json"))
                .expect("json");
        let looks: Looks = serde_json::from_value(meta["looks"].clone()).expect("looks");
        assert_eq!(looks.mode, LooksMode::Random);
        // What the capture says is what the looks drew.
        let cap = Capture::read(&pb).expect("capture");
        assert_eq!(cap.background, looks.background);
        let k = cap.frames[0].camera.intrinsics;
        assert_eq!((k.width, k.height), (looks.input_res, looks.input_res));
        let want_fov = 2.0 * (0.5 * k.height as f64 / k.fl_y).atan();
        assert!((want_fov.to_degrees() - looks.fov_deg).abs() < 1e-6);
        for f in &cap.frames {
            assert_eq!(image::image_dimensions(&f.part_images[0]).expect("dims"), (64, 64));
            assert_eq!(image::image_dimensions(&f.image).expect("dims"), (k.width, k.height));
        }
        // The object and its states are the plain sample's: the same
        // kinematics and geometry, only the textures restyled.
        let (ga, gb) = (
            read_parts_json(&pa.join("gt/parts.json"), true).expect("gt"),
            read_parts_json(&pb.join("gt/parts.json"), true).expect("gt"),
        );
        assert_eq!(ga.parts.len(), gb.parts.len());
        for (p, q) in ga.parts.iter().zip(&gb.parts) {
            assert_eq!((p.bbox, p.joint, &p.values), (q.bbox, q.joint, &q.values));
            let (mp, mq) = (p.mesh.as_ref().expect("mesh"), q.mesh.as_ref().expect("mesh"));
            assert_eq!(mp.positions, mq.positions);
            // (A flat colour of a part that was plain already is itself.)
            match looks.materials {
                MaterialStyle::Procedural => assert_eq!(mp.texture, mq.texture, "{name}"),
                MaterialStyle::Flat => {}
                _ => assert_ne!(mp.texture, mq.texture, "{name}"),
            }
        }
        // The novel views keep the settings' cameras.
        let (na, nb) = (
            Capture::read(pa.join("novel")).expect("novel"),
            Capture::read(pb.join("novel")).expect("novel"),
        );
        for (x, y) in na.frames.iter().zip(&nb.frames) {
            assert_eq!(x.camera.world_from_camera, y.camera.world_from_camera);
        }
    }
}

#[test]
fn a_sample_is_written_again_from_its_name_alone_with_other_looks() {
    use art_data::dataset::{settings_of_sample, write_with_looks, Job};
    use art_data::looks::LooksMode;
    let mut spec = small_spec(vec![Category::Fridge]);
    spec.sample.supervision = 1;
    let dir = tempfile::tempdir().expect("tmp");
    let out = generate(&spec, &dir.path().join("plain"), &|_, _| {}).expect("generate");
    let name = out[0].0.name();
    assert_eq!(Job::from_name(&name).map(|j| j.name()), Some(name.clone()));
    assert_eq!(Job::from_name("drawer-cabinet_2000003_s1").map(|j| j.object_seed), Some(2000003));
    assert!(Job::from_name("my-capture").is_none());
    let sample = dir.path().join("plain").join(&name);
    assert_eq!(settings_of_sample(&sample).expect("settings"), spec.sample);
    // Plain again: byte for byte; random: the same object, other looks.
    let again = dir.path().join("again").join(&name);
    write_with_looks(&sample, &again, LooksMode::Plain).expect("plain");
    assert_eq!(files(&sample), files(&again));
    let random = dir.path().join("random").join(&name);
    write_with_looks(&sample, &random, LooksMode::Random).expect("random");
    assert!(random.join("meta.json").is_file());
    let gt = |d: &Path| read_parts_json(&d.join("gt/parts.json"), false).expect("gt");
    assert_eq!(gt(&sample).parts.len(), gt(&random).parts.len());
    let mut settings = settings_of_sample(&random).expect("settings");
    assert_eq!(settings.res, spec.sample.res, "read from the novel views");
    // (its background is the one its looks drew)
    (settings.looks, settings.background) = (LooksMode::Plain, spec.sample.background);
    assert_eq!(settings, spec.sample);
    let err = write_with_looks(dir.path(), &dir.path().join("x"), LooksMode::Random)
        .expect_err("not a sample");
    assert!(err.to_string().contains("not a generated sample"), "{err}");
}
