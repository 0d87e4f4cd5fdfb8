//! `art generate --assets`: URDF assets imported as objects in FORMATS.md's
//! conventions. The project's own ground truths (every category, written as
//! `gt/object.urdf` + `gt/meshes/`) come back as they were; a hand-written
//! asset with nested links, mesh scales, `<origin>` offsets, a tilted hinge
//! and a `package://` path is imported by the rules of `art_data::assets`;
//! assets it cannot handle are refused with the reason. (The interop script
//! checks the imported ground truth against yourdfpy's kinematics of the
//! source.)

use art_core::formats::write_object_files;
use art_core::{JointKind, Vec3};
use art_data::assets::{import_urdf, rest_value, SignedAxis, SourceFrame};
use art_data::sample::object_for;
use art_data::Category;
use nalgebra::{Rotation3, Vector3};
use std::path::{Path, PathBuf};

fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
    (a - b).norm() < tol
}

/// Every category's object, written as the generator writes a ground truth
/// and imported again, is the same object: part order, boxes, joints.
#[test]
fn the_projects_own_ground_truths_import_as_they_were() {
    for category in Category::ARTICULATED {
        let want = object_for(category, 3, 1.0).object;
        let dir = tempfile::tempdir().expect("test setup");
        write_object_files(&want, dir.path(), "asset").expect("test setup");
        let got = import_urdf(&dir.path().join("object.urdf"), SourceFrame::default(), 1.0)
            .unwrap_or_else(|e| panic!("{}: {e}", category.name()))
            .spec
            .object;
        assert_eq!(got.parts.len(), want.parts.len(), "{}", category.name());
        for (g, w) in got.parts.iter().zip(&want.parts) {
            let what = format!("{} {}", category.name(), w.name);
            assert!(
                close(g.bbox.center, w.bbox.center, 1e-4),
                "{what}: centre {:?} vs {:?}",
                g.bbox.center,
                w.bbox.center
            );
            assert!(close(g.bbox.size, w.bbox.size, 1e-4), "{what}: size");
            match (&g.joint, &w.joint) {
                (None, None) => {}
                (Some(gj), Some(wj)) => {
                    assert_eq!(gj.kind, wj.kind, "{what}");
                    assert!(
                        close(gj.axis.into_inner(), wj.axis.into_inner(), 1e-5),
                        "{what}: axis"
                    );
                    assert!(close(gj.pivot, wj.pivot, 1e-4), "{what}: pivot");
                    assert!((gj.limits[1] - wj.limits[1]).abs() < 1e-4, "{what}: limits");
                }
                _ => panic!("{what}: joint presence differs"),
            }
        }
    }
}

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/assets/nested-cabinet/cabinet.urdf")
}

/// The hand-written asset, against the values worked out from its URDF.
#[test]
fn a_hand_written_asset_follows_the_import_rules() {
    let imported = import_urdf(&fixture(), SourceFrame::default(), 1.0).expect("test setup");
    let (obj, src) = (&imported.spec.object, &imported.source);
    // The knob is frozen into the door, the handle fixed to the drawer.
    assert_eq!(obj.parts.len(), 3);
    let names: Vec<_> = src.parts.iter().map(|p| p.joint.clone().unwrap_or_default()).collect();
    assert_eq!(names, ["", "drawer_slide", "door_hinge"]);
    assert_eq!(src.parts[0].links, ["root", "carcass"]);
    assert_eq!(src.parts[1].links, ["drawer", "handle"]);
    assert_eq!(src.parts[2].links, ["door", "knob"]);
    assert_eq!(src.parts[2].frozen.get("knob_turn"), Some(&0.4));
    // The hinge's range [-1.5, 0] ends at its rest: opening runs the other way.
    assert_eq!((src.parts[2].rest, src.parts[2].direction), (0.0, -1.0));
    assert_eq!((src.parts[1].rest, src.parts[1].direction), (0.0, 1.0));

    // The similarity from the source: object = s·x + t (the frame is already
    // +Z up, front −Y, so no rotation).
    let s = src.object_from_source.scale;
    let t = Vec3::from(src.object_from_source.translation);
    let to_object = |x: Vec3| x * s + t;
    // The mount: yaw 90° about Z, offset (0.1, 0, 0.2).
    let mount = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let carcass = |x: Vec3| mount * x + Vec3::new(0.1, 0.0, 0.2);
    let door = obj.parts[2].joint.expect("test setup");
    assert_eq!(door.kind, JointKind::Revolute);
    let hinge = mount * Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3);
    let axis = -(hinge * Vec3::new(0.0, 0.2, 1.0).normalize());
    assert!(close(door.axis.into_inner(), axis, 1e-9), "door axis {:?} vs {axis:?}", door.axis);
    assert!(close(door.pivot, to_object(carcass(Vec3::new(0.41, -0.3, 0.6))), 1e-9));
    assert!((door.limits[1] - 1.5).abs() < 1e-12);
    let drawer = obj.parts[1].joint.expect("test setup");
    assert_eq!(drawer.kind, JointKind::Prismatic);
    assert!(close(drawer.axis.into_inner(), mount * Vec3::x(), 1e-9));
    assert!((drawer.limits[1] - 0.35 * s).abs() < 1e-9, "prismatic range scales");
    // The base: the carcass mesh (0.8 × 0.6 × 1 scaled cube, lifted 0.5) and
    // the 0.9 × 0.7 × 0.05 top plate at 1.025, yawed: x and y swap.
    let base = &obj.parts[0].bbox;
    assert!(close(base.size, Vec3::new(0.7, 0.9, 1.05) * s, 1e-5), "base size {:?}", base.size);
    assert!(close(base.center, to_object(carcass(Vec3::new(0.0, 0.0, 0.525))), 1e-5));
    // The drawer and its handle: 0.7 long box at the joint, handle 0.37 out.
    let d = &obj.parts[1].bbox;
    assert!(
        close(d.size, Vec3::new(0.5, 0.37 + 0.02 + 0.35, 0.2) * s, 1e-5),
        "drawer size {:?}",
        d.size
    );
    // Normalised into the unit sphere like a generated object.
    let (centre, r) = art_core::conventions::bounding_sphere(obj);
    assert!(centre.norm() < 1e-6 && (r - 1.0).abs() < 1e-6);
    assert!(art_core::conventions::convention_violations(obj).is_empty());
}

/// A source with +Y up and its front along +X ends up +Z up, front −Y.
#[test]
fn the_source_frame_turns_into_the_object_frame() {
    let frame = SourceFrame {
        up: SignedAxis::parse("+y").expect("test setup"),
        front: SignedAxis::parse("x").expect("test setup"),
    };
    let r = frame.object_from_source().expect("test setup");
    assert!(close(r * Vec3::y(), Vec3::z(), 1e-12));
    assert!(close(r * Vec3::x(), -Vec3::y(), 1e-12));
    assert!((r.matrix().determinant() - 1.0).abs() < 1e-12, "a rotation, not a mirror");
    let bad = SourceFrame {
        up: SignedAxis::parse("-z").expect("test setup"),
        front: SignedAxis::parse("+z").expect("test setup"),
    };
    assert!(bad.object_from_source().is_none());
    assert!(SignedAxis::parse("w").is_none());
    // The fixture imported with its front along +X: the object is the
    // default import turned by 90° about Z (source +Y is object +X).
    let plain =
        import_urdf(&fixture(), SourceFrame::default(), 1.0).expect("test setup").spec.object;
    let turned = SourceFrame {
        up: SignedAxis::parse("+z").expect("test setup"),
        front: SignedAxis::parse("+x").expect("test setup"),
    };
    let turned = import_urdf(&fixture(), turned, 1.0).expect("test setup").spec.object;
    let b = (plain.parts[0].bbox.size, turned.parts[0].bbox.size);
    assert!(close(b.1, Vec3::new(b.0.y, b.0.x, b.0.z), 1e-6), "{b:?}");
    assert_eq!(rest_value(-1.5, 0.0), 0.0);
    assert_eq!(rest_value(0.2, 0.9), 0.2);
    assert_eq!(rest_value(-0.3, 0.5), -0.3);
}

/// Assets the importer cannot handle are refused with the reason.
#[test]
fn bad_assets_are_refused_with_the_reason() {
    let text = std::fs::read_to_string(fixture()).expect("test setup");
    let cases: [(&str, String, &str); 6] = [
        (
            "continuous",
            text.replace(r#"name="door_hinge" type="revolute""#, r#"name="door_hinge" type="continuous""#),
            "joint `door_hinge` is continuous",
        ),
        ("missing mesh", text.replace("meshes/box.obj\" scale=\"0.02", "meshes/gone.obj\" scale=\"0.02"), "does not exist"),
        (
            "no static base",
            text.replace(r#"name="mount" type="fixed""#, r#"name="mount" type="prismatic""#)
                .replace(r#"<origin xyz="0.1 0 0.2" rpy="0 0 1.5707963267948966"/>"#, r#"<origin xyz="0.1 0 0.2"/><axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/>"#),
            "no static base",
        ),
        (
            "cylinder",
            text.replace(r#"<box size="0.04 0.04 0.04"/>"#, r#"<cylinder radius="0.02" length="0.04"/>"#),
            "cylinder visuals are not read",
        ),
        ("no range", text.replace(r#"lower="0" upper="0.35""#, r#"lower="0" upper="0""#), "not a finite, non-empty interval"),
        (
            "two roots",
            text.replace(r#"<link name="root"/>"#, r#"<link name="root"/><link name="stray"/>"#),
            "2 trees",
        ),
    ];
    let dir = tempfile::tempdir().expect("test setup");
    std::fs::create_dir_all(dir.path().join("meshes")).expect("test setup");
    let fixture_dir = fixture().parent().expect("test setup").to_path_buf();
    for f in ["box.obj", "box.mtl"] {
        std::fs::copy(fixture_dir.join("meshes").join(f), dir.path().join("meshes").join(f))
            .expect("test setup");
    }
    for (what, urdf, reason) in cases {
        let path = dir.path().join(format!("{}.urdf", what.replace(' ', "_")));
        std::fs::write(&path, urdf).expect("test setup");
        let err = import_urdf(&path, SourceFrame::default(), 1.0)
            .err()
            .unwrap_or_else(|| panic!("{what}: imported"));
        let msg = err.to_string();
        assert!(msg.contains(reason), "{what}: {msg}");
        assert!(
            msg.contains(&path.display().to_string()),
            "{what}: the message names the file: {msg}"
        );
    }
}
