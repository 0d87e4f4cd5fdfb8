//! A hand-built three-part object (a cabinet body, a revolute door and a
//! prismatic drawer, all boxes) used by `art export-example` and by the
//! interop tests: small, but it exercises every path of every writer
//! (texture, vertex colours, plain colour, both joint kinds).

use crate::conventions::{canonicalise_joints, normalise_into_sphere, sort_parts};
use crate::{Aabb, ArticulatedObject, Joint, JointKind, Part, Texture, TriMesh, UnitVec3, Vec3};

fn checker_texture(size: u32, cells: u32, a: [u8; 3], b: [u8; 3]) -> Texture {
    let mut rgb = Vec::with_capacity((size * size * 3) as usize);
    for y in 0..size {
        for x in 0..size {
            let odd = (x * cells / size + y * cells / size) % 2 == 1;
            rgb.extend_from_slice(if odd { &a } else { &b });
        }
    }
    Texture { width: size, height: size, rgb }
}

/// The example object in its rest state, normalised into the unit sphere, in
/// part order, with two states: closed, and door at 1.1 rad / drawer out.
pub fn example_object() -> ArticulatedObject {
    let body = Aabb { center: Vec3::new(0.0, 0.02, 0.0), size: Vec3::new(1.0, 0.56, 1.2) };
    let mut body_mesh = TriMesh::cuboid(&body, [1.0, 1.0, 1.0]);
    body_mesh.texture = Some(checker_texture(64, 8, [150, 100, 60], [200, 160, 110]));

    // Door on the upper front, hinged on the right edge of the front face: a
    // positive rotation about +Z swings it out towards −Y.
    let door = Aabb { center: Vec3::new(0.0, -0.27, 0.28), size: Vec3::new(0.9, 0.02, 0.56) };
    let door_mesh = TriMesh::cuboid(&door, [0.2, 0.35, 0.6]);
    let door_joint = Joint {
        kind: JointKind::Revolute,
        axis: UnitVec3::new_normalize(Vec3::z()),
        pivot: Vec3::new(0.45, -0.26, 0.28),
        limits: [0.0, std::f64::consts::FRAC_PI_2],
    };

    // Drawer in the lower half, sliding out along −Y.
    let drawer = Aabb { center: Vec3::new(0.0, -0.03, -0.3), size: Vec3::new(0.9, 0.48, 0.5) };
    let mut drawer_mesh = TriMesh::cuboid(&drawer, [1.0, 1.0, 1.0]);
    drawer_mesh.uvs = None;
    drawer_mesh.colors = Some(
        drawer_mesh
            .positions
            .iter()
            .map(|p| if p[1] < -0.2 { [0.8, 0.2, 0.2] } else { [0.3, 0.3, 0.3] })
            .collect(),
    );
    let drawer_joint = Joint {
        kind: JointKind::Prismatic,
        axis: UnitVec3::new_normalize(-Vec3::y()),
        pivot: drawer.center,
        limits: [0.0, 0.4],
    };

    let mut obj = ArticulatedObject {
        radius: 1.0,
        category: Some("example".into()),
        capture_from_object: None,
        parts: vec![
            Part {
                name: "base".into(),
                bbox: body,
                joint: None,
                values: vec![0.0, 0.0],
                mesh: Some(body_mesh),
            },
            Part {
                name: "part_1".into(),
                bbox: door,
                joint: Some(door_joint),
                values: vec![0.0, 1.1],
                mesh: Some(door_mesh),
            },
            Part {
                name: "part_2".into(),
                bbox: drawer,
                joint: Some(drawer_joint),
                values: vec![0.0, 0.25],
                mesh: Some(drawer_mesh),
            },
        ],
    };
    normalise_into_sphere(&mut obj, 1.0);
    canonicalise_joints(&mut obj);
    sort_parts(&mut obj);
    obj
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::convention_violations;

    #[test]
    fn example_is_valid_ordered_and_normalised() {
        let obj = example_object();
        obj.validate().expect("valid");
        assert!(convention_violations(&obj).is_empty(), "{:?}", convention_violations(&obj));
        // The drawer (lower) comes before the door (upper).
        assert_eq!(obj.parts[1].motion(), crate::Motion::Prismatic);
        assert_eq!(obj.parts[2].motion(), crate::Motion::Revolute);
        let (c, r) = crate::conventions::bounding_sphere(&obj);
        assert!(c.norm() < 1e-6 && (r - 1.0).abs() < 1e-6);
    }
}
