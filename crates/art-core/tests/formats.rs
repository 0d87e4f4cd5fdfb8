//! Readers' error cases (one test per case of FORMATS.md) and round trips of
//! every writer.

use art_core::example::example_object;
use art_core::formats::capture::{Capture, FrameEntry, TransformsFile};
use art_core::formats::{glb, obj, parts_json, urdf, write_object_folder};
use art_core::{Error, JointKind};
use serde_json::json;
use std::path::Path;

const IDENTITY_AT_Z3: [[f64; 4]; 4] =
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 0.0, 1.0]];

fn write_png(path: &Path, w: u32, h: u32, rgba: bool) {
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    if rgba {
        let img = image::RgbaImage::from_fn(w, h, |x, _| {
            image::Rgba([200, 10, 10, if x < w / 2 { 255 } else { 0 }])
        });
        img.save(path).expect("save");
    } else {
        image::RgbImage::from_pixel(w, h, image::Rgb([10, 200, 10])).save(path).expect("save");
    }
}

/// A two-state capture of 16×16 images; `edit` changes the JSON before writing.
fn capture_dir(edit: impl FnOnce(&mut serde_json::Value)) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    for name in ["s0_v0", "s1_v0"] {
        write_png(&dir.path().join(format!("images/{name}.png")), 16, 16, false);
        write_png(&dir.path().join(format!("masks/{name}.png")), 16, 16, false);
    }
    let mut doc = json!({
        "fl_x": 20.0, "fl_y": 20.0, "cx": 8.0, "cy": 8.0, "w": 16, "h": 16, "part_count": 3,
        "frames": [
            {"file_path": "images/s0_v0.png", "mask_path": "masks/s0_v0.png", "state": 0, "transform_matrix": IDENTITY_AT_Z3},
            {"file_path": "images/s1_v0.png", "state": 1, "transform_matrix": IDENTITY_AT_Z3},
        ]
    });
    edit(&mut doc);
    std::fs::write(
        dir.path().join("transforms.json"),
        serde_json::to_string_pretty(&doc).expect("json"),
    )
    .expect("write");
    dir
}

fn field_error(e: Error) -> (String, String) {
    match e {
        Error::Field { field, message, path } => {
            assert!(path.ends_with("transforms.json") || path.ends_with("parts.json"), "{path:?}");
            (field, message)
        }
        other => panic!("expected a field error, got {other}"),
    }
}

#[test]
fn capture_reads_states_intrinsics_and_masks() {
    let dir = capture_dir(|d| {
        // A frame's own intrinsics win over the top level.
        d["frames"][1]["fl_x"] = json!(40.0);
    });
    let c = Capture::read(dir.path()).expect("valid capture");
    assert_eq!(c.state_count, 2);
    assert_eq!(c.part_count, Some(3));
    assert_eq!(c.background, [1.0, 1.0, 1.0]);
    assert_eq!(c.frames[0].camera.intrinsics.fl_x, 20.0);
    assert_eq!(c.frames[1].camera.intrinsics.fl_x, 40.0);
    assert!((c.frames[0].camera.origin() - art_core::Vec3::new(0.0, 0.0, 3.0)).norm() < 1e-12);
    let img = c.load_image(0).expect("load");
    assert_eq!(img.rgb.len(), 16 * 16 * 3);
    assert!(img.mask.expect("mask from masks/").iter().all(|&m| m == 1.0));
    assert!(c.load_image(1).expect("load").mask.is_none());
}

#[test]
fn large_images_shrink_as_they_are_read_with_their_camera() {
    let dir = capture_dir(|d| d["frames"][0]["cx"] = json!(6.0));
    let c = Capture::read(dir.path()).expect("valid capture");
    let (img, camera) = c.load_image_at_most(0, 4).expect("load");
    assert_eq!((img.width, img.height, img.rgb.len()), (4, 4, 4 * 4 * 3));
    assert_eq!(img.mask.expect("mask").len(), 16);
    let k = camera.intrinsics;
    assert_eq!((k.width, k.height, k.fl_x, k.fl_y, k.cx, k.cy), (4, 4, 5.0, 5.0, 1.5, 2.0));
    assert_eq!(camera.world_from_camera, c.frames[0].camera.world_from_camera);
    // Within the bound: as stored.
    let (full, same) = c.load_image_at_most(0, 16).expect("load");
    assert_eq!((full.width, same), (16, c.frames[0].camera));
}

#[test]
fn capture_takes_rgba_alpha_as_mask() {
    let dir = capture_dir(|d| {
        d["frames"][1]["file_path"] = json!("images/rgba.png");
    });
    write_png(&dir.path().join("images/rgba.png"), 16, 16, true);
    let c = Capture::read(dir.path()).expect("valid");
    let mask = c.load_image(1).expect("load").mask.expect("alpha mask");
    assert_eq!(mask[0], 1.0);
    assert_eq!(mask[15], 0.0);
}

#[test]
fn capture_missing_transforms_names_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    match Capture::read(dir.path()) {
        Err(Error::Io { path, .. }) => assert!(path.ends_with("transforms.json")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn capture_missing_image_names_the_field() {
    let dir = capture_dir(|d| d["frames"][1]["file_path"] = json!("images/nope.png"));
    let (field, msg) = field_error(Capture::read(dir.path()).expect_err("missing"));
    assert_eq!(field, "frames[1].file_path");
    assert!(msg.contains("nope.png"), "{msg}");
}

#[test]
fn capture_missing_mask_names_the_field() {
    let dir = capture_dir(|d| d["frames"][0]["mask_path"] = json!("masks/nope.png"));
    assert_eq!(
        field_error(Capture::read(dir.path()).expect_err("missing")).0,
        "frames[0].mask_path"
    );
}

#[test]
fn capture_wrong_image_size_names_the_field() {
    let dir = capture_dir(|_| {});
    write_png(&dir.path().join("images/s1_v0.png"), 8, 16, false);
    let (field, msg) = field_error(Capture::read(dir.path()).expect_err("size"));
    assert_eq!(field, "frames[1].file_path");
    assert!(msg.contains("8×16") && msg.contains("16×16"), "{msg}");
}

#[test]
fn capture_non_rigid_matrix_is_rejected() {
    let dir = capture_dir(|d| {
        d["frames"][0]["transform_matrix"] =
            json!([[2.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 3.0], [0, 0, 0, 1]]);
    });
    let (field, msg) = field_error(Capture::read(dir.path()).expect_err("scale"));
    assert_eq!(field, "frames[0].transform_matrix");
    assert!(msg.contains("orthonormal"), "{msg}");
    let dir = capture_dir(|d| {
        d["frames"][0]["transform_matrix"] =
            json!([[-1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 3.0], [0, 0, 0, 1]]);
    });
    assert!(field_error(Capture::read(dir.path()).expect_err("mirror")).1.contains("reflection"));
}

#[test]
fn capture_nan_names_the_field() {
    let dir = capture_dir(|_| {});
    let p = dir.path().join("transforms.json");
    // Python's json module writes NaN as a bare token.
    let text = std::fs::read_to_string(&p).expect("read").replacen("3.0", "NaN", 1);
    std::fs::write(&p, text).expect("write");
    let (field, msg) = field_error(Capture::read(dir.path()).expect_err("nan"));
    assert!(field.starts_with("frames[0].transform_matrix"), "{field}");
    assert_eq!(msg, "not a finite number");
}

#[test]
fn capture_unknown_state_is_rejected() {
    let dir = capture_dir(|d| d["frames"][1]["state"] = json!(2));
    let (field, msg) = field_error(Capture::read(dir.path()).expect_err("gap"));
    assert_eq!(field, "frames[].state");
    assert!(msg.contains("state 1 has no frames"), "{msg}");
    let dir = capture_dir(|d| d["frames"][1]["state"] = json!(-1));
    assert_eq!(field_error(Capture::read(dir.path()).expect_err("negative")).0, "frames[1].state");
}

#[test]
fn capture_part_count_below_one_is_rejected() {
    let dir = capture_dir(|d| d["part_count"] = json!(0));
    assert_eq!(field_error(Capture::read(dir.path()).expect_err("zero")).0, "part_count");
}

#[test]
fn capture_without_frames_is_rejected() {
    let dir = capture_dir(|d| d["frames"] = json!([]));
    assert_eq!(field_error(Capture::read(dir.path()).expect_err("empty")).0, "frames");
}

#[test]
fn capture_writer_round_trips() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_png(&dir.path().join("images/a.png"), 16, 16, false);
    let file = TransformsFile {
        fl_x: Some(20.0),
        fl_y: Some(20.0),
        cx: Some(8.0),
        cy: Some(8.0),
        w: Some(16),
        h: Some(16),
        part_count: Some(2),
        background: Some([0.5, 0.5, 0.5]),
        frames: vec![FrameEntry {
            file_path: "images/a.png".into(),
            state: Some(0),
            transform_matrix: IDENTITY_AT_Z3,
            ..Default::default()
        }],
        ..Default::default()
    };
    art_core::formats::capture::write_transforms(&file, &dir.path().join("transforms.json"))
        .expect("write");
    let c = Capture::read(dir.path()).expect("read");
    assert_eq!(c.background, [0.5, 0.5, 0.5]);
    assert_eq!(c.frames.len(), 1);
}

// ---- parts.json ----

fn parts_dir(edit: impl FnOnce(&mut serde_json::Value)) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut doc = serde_json::to_value(parts_json::to_file(&example_object())).expect("json");
    edit(&mut doc);
    let p = dir.path().join("parts.json");
    std::fs::write(&p, serde_json::to_string_pretty(&doc).expect("json")).expect("write");
    (dir, p)
}

#[test]
fn parts_json_round_trip_is_identical() {
    let obj = example_object();
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("parts.json");
    parts_json::write_parts_json(&obj, &p).expect("write");
    let back = parts_json::read_parts_json(&p, false).expect("read");
    let a = serde_json::to_value(parts_json::to_file(&obj)).expect("json");
    let b = serde_json::to_value(parts_json::to_file(&back)).expect("json");
    assert_eq!(a, b);
    assert_eq!(back.category.as_deref(), Some("example"));
}

#[test]
fn parts_json_values_of_wrong_length_are_rejected() {
    let (_d, p) = parts_dir(|d| d["parts"][1]["values"] = json!([0.0]));
    let (field, msg) = field_error(parts_json::read_parts_json(&p, false).expect_err("len"));
    assert_eq!(field, "parts[1].values");
    assert!(msg.contains("one per state"), "{msg}");
}

#[test]
fn parts_json_unknown_motion_is_rejected() {
    let (_d, p) = parts_dir(|d| d["parts"][2]["motion"] = json!("spinning"));
    let (field, msg) = field_error(parts_json::read_parts_json(&p, false).expect_err("motion"));
    assert_eq!(field, "parts[2].motion");
    assert!(msg.contains("spinning"), "{msg}");
}

#[test]
fn parts_json_static_rules_are_enforced() {
    // A static part beyond the base reads (pre-training objects have them),
    // but breaks the conventions of an articulated category...
    let (_d, p) = parts_dir(|d| {
        d["parts"][1]["motion"] = json!("static");
        d["parts"][1]["values"] = json!([0.0, 0.0]);
    });
    let obj = parts_json::read_parts_json(&p, false).expect("static part reads");
    assert!(art_core::conventions::convention_violations(&obj)
        .iter()
        .any(|v| v.contains("only part 0")));
    // ...and a static part cannot move.
    let (_d, p) = parts_dir(|d| d["parts"][1]["motion"] = json!("static"));
    let (field, msg) =
        field_error(parts_json::read_parts_json(&p, false).expect_err("moving static part"));
    assert_eq!(field, "parts[1].values");
    assert!(msg.contains("static"), "{msg}");
    let (_d, p) = parts_dir(|d| d["parts"][0]["motion"] = json!("revolute"));
    assert_eq!(
        field_error(parts_json::read_parts_json(&p, false).expect_err("base")).0,
        "parts[0].motion"
    );
}

#[test]
fn parts_json_nan_names_the_field() {
    let (_d, p) = parts_dir(|_| {});
    let text = std::fs::read_to_string(&p).expect("read");
    let i = text.find("\"size\"").expect("size");
    let j = i + text[i..].find('[').expect("[") + 1;
    let k = j + text[j..].find(',').expect(",");
    let text = format!("{}NaN{}", &text[..j], &text[k..]);
    std::fs::write(&p, text).expect("write");
    let (field, msg) = field_error(parts_json::read_parts_json(&p, false).expect_err("nan"));
    assert_eq!(field, "parts[0].bbox.size[0]");
    assert_eq!(msg, "not a finite number");
}

#[test]
fn parts_json_missing_limits_come_from_values() {
    let (_d, p) = parts_dir(|d| d["parts"][2]["limits"] = json!(null));
    let obj = parts_json::read_parts_json(&p, false).expect("read");
    let j = obj.parts[2].joint.expect("joint");
    assert_eq!(j.limits, [0.0, obj.parts[2].values[1]]);
}

#[test]
fn parts_json_missing_mesh_file_names_it() {
    let (_d, p) = parts_dir(|_| {});
    match parts_json::read_parts_json(&p, true) {
        Err(Error::Io { path, .. }) => assert!(path.ends_with("meshes/part_0.obj"), "{path:?}"),
        other => panic!("{other:?}"),
    }
}

// ---- URDF, OBJ, GLB, folders ----

#[test]
fn urdf_round_trip_keeps_joints() {
    let obj = example_object();
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("object.urdf");
    urdf::write_urdf(&obj, &p, "example").expect("write");
    let joints = urdf::read_urdf_joints(&p).expect("read");
    assert_eq!(joints.len(), obj.movable().count());
    for ((k, _part, j), u) in obj.movable().zip(&joints) {
        assert_eq!(u.name, format!("joint_{k}"));
        assert_eq!(u.parent, "base");
        assert_eq!(u.child, format!("part_{k}"));
        assert_eq!(u.kind, Some(j.kind));
        assert!((u.origin - j.pivot).norm() < 1e-12);
        assert!((u.axis - j.axis.into_inner()).norm() < 1e-12);
        assert_eq!(u.limits, j.limits);
    }
    assert!(joints.iter().any(|j| j.kind == Some(JointKind::Revolute)));
    assert!(joints.iter().any(|j| j.kind == Some(JointKind::Prismatic)));
    // A non-finite number is an error naming the joint (found by art-fuzz).
    let text = std::fs::read_to_string(&p).expect("urdf");
    let joint = text.find("<joint").expect("a joint");
    let at = joint + text[joint..].find("<origin xyz=\"").expect("its origin") + 13;
    let end = at + text[at..].find(' ').expect("three numbers");
    std::fs::write(&p, format!("{}-inf{}", &text[..at], &text[end..])).expect("write");
    let e = urdf::read_urdf_joints(&p).expect_err("inf").to_string();
    assert!(
        e.contains("object.urdf") && e.contains("origin xyz") && e.contains("not finite"),
        "{e}"
    );
}

#[test]
fn obj_round_trip_keeps_geometry_colours_and_texture() {
    let obj = example_object();
    let dir = tempfile::tempdir().expect("tempdir");
    for (k, part) in obj.parts.iter().enumerate() {
        let m = part.mesh.as_ref().expect("mesh");
        obj::write_obj(m, dir.path(), &format!("part_{k}")).expect("write");
        let back = obj::read_obj(&dir.path().join(format!("part_{k}.obj"))).expect("read");
        assert_eq!(back.positions, m.positions);
        assert_eq!(back.triangles, m.triangles);
        assert_eq!(back.uvs.is_some(), m.uvs.is_some());
        assert_eq!(back.colors, m.colors);
        assert_eq!(back.texture, m.texture);
        assert_eq!(back.base_color, m.base_color);
    }
}

/// A baked mesh gives every triangle corner its own texture coordinate:
/// the file then has a `v` line per position (and colour), a `vt` line per
/// corner, and reads back as it was written.
#[test]
fn obj_with_a_uv_per_corner_writes_each_position_once() {
    let corners = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let other = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let positions: Vec<[f32; 3]> = corners.into_iter().chain(other).collect();
    let m = art_core::TriMesh {
        triangles: vec![[0, 1, 2], [3, 4, 5]],
        uvs: Some((0..6).map(|i| [i as f32 / 8.0, 0.5]).collect()),
        colors: Some(positions.iter().map(|p| [p[0], p[1], 0.5]).collect()),
        positions,
        base_color: [1.0; 3],
        texture: None,
    };
    let dir = tempfile::tempdir().expect("tempdir");
    obj::write_obj(&m, dir.path(), "m").expect("write");
    let text = std::fs::read_to_string(dir.path().join("m.obj")).expect("read");
    let count = |prefix: &str| text.lines().filter(|l| l.starts_with(prefix)).count();
    assert_eq!((count("v "), count("vt "), count("f ")), (4, 6, 2), "{text}");
    assert!(text.contains("f 2/4 4/5 3/6"), "{text}");
    let back = obj::read_obj(&dir.path().join("m.obj")).expect("read");
    assert_eq!(back.positions, m.positions);
    assert_eq!(back.triangles, m.triangles);
    assert_eq!(back.uvs, m.uvs);
    assert_eq!(back.colors, m.colors);
}

#[test]
fn glb_parses_with_one_node_per_part_under_a_y_up_root() {
    let obj = example_object();
    let meshes: Vec<_> = obj.parts.iter().map(|p| p.mesh.clone().expect("mesh")).collect();
    let bytes = glb::to_glb_bytes(&obj, &meshes).expect("glb");
    let g = gltf::Gltf::from_slice(&bytes).expect("valid glTF");
    let scene = g.default_scene().expect("scene");
    let root = scene.nodes().next().expect("root");
    let (_, r, _) = root.transform().decomposed();
    assert!(
        (r[0] + std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6
            && (r[3] - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6
    );
    let names: Vec<String> =
        root.children().map(|n| n.name().unwrap_or_default().to_string()).collect();
    let expected: Vec<String> = obj.parts.iter().map(|p| p.name.clone()).collect();
    assert_eq!(names, expected);
    for (node, part) in root.children().zip(&obj.parts) {
        let (t, _, _) = node.transform().decomposed();
        let pivot = part.joint.map_or(art_core::Vec3::zeros(), |j| j.pivot);
        assert!((0..3).all(|k| (t[k] as f64 - pivot[k]).abs() < 1e-6));
    }
    let anim = g.animations().next().expect("animation");
    assert_eq!(anim.channels().count(), obj.movable().count());
}

#[test]
fn object_folder_has_every_file_and_fails_without_leftovers() {
    let root = tempfile::tempdir().expect("tempdir");
    let out = root.path().join("out");
    write_object_folder(&example_object(), &out, "example").expect("write");
    for f in [
        "parts.json",
        "object.urdf",
        "object.glb",
        "meshes/part_0.obj",
        "meshes/part_0.mtl",
        "meshes/part_0.png",
        "meshes/part_2.obj",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let mut bad = example_object();
    bad.parts[1].values.pop();
    let out2 = root.path().join("bad");
    assert!(matches!(write_object_folder(&bad, &out2, "bad"), Err(Error::Invalid(_))));
    assert!(!out2.exists());
    let leftovers: Vec<_> = std::fs::read_dir(root.path())
        .expect("ls")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
}

#[test]
fn obj_round_trip_keeps_vertex_order_that_is_not_first_use_order() {
    let mut m = art_core::TriMesh::cuboid(
        &art_core::Aabb { center: art_core::Vec3::zeros(), size: art_core::Vec3::repeat(1.0) },
        [0.5; 3],
    );
    m.triangles.reverse();
    for t in &mut m.triangles {
        t.reverse();
    }
    let dir = tempfile::tempdir().expect("tempdir");
    obj::write_obj(&m, dir.path(), "m").expect("write");
    let back = obj::read_obj(&dir.path().join("m.obj")).expect("read");
    let written = m.in_first_use_order();
    assert_ne!(written.positions, m.positions, "the test needs a mesh out of first-use order");
    assert_eq!(back.positions, written.positions);
    assert_eq!(back.triangles, written.triangles);
    assert_eq!(back.uvs, written.uvs);
    // Written again, it stays as it is.
    assert_eq!(back.in_first_use_order(), back);
}
