//! URDF (FORMATS.md, "object.urdf"): link `base` plus `part_K` per movable
//! part, joint `joint_K` from `base` to `part_K` with its origin at the pivot,
//! so the child link's frame sits on the axis and its meshes are offset by
//! `−pivot` to keep vertices in the object frame.
//!
//! Written so that MuJoCo and PyBullet load it unmodified: `<collision>` next
//! to every `<visual>` (MuJoCo drops visual-only links), a `<mujoco>` block
//! that keeps the static base and visual geoms and keeps mesh paths relative
//! to the URDF, and a positive `<inertial>` on every link (solid box of the
//! part's bounding box: mass and inertia positive and satisfying the triangle
//! inequality). Read back through `urdf-rs`.

use crate::{ArticulatedObject, Error, JointKind, Result, Vec3};
use std::fmt::Write as _;
use std::path::Path;

/// Density used for the inertial of every link (kg per cubic object unit;
/// with r = 1 read as metres this is a light wood).
pub const DENSITY: f64 = 500.0;
/// Effort and velocity limits written on every joint (URDF requires them).
const EFFORT: f64 = 100.0;
const VELOCITY: f64 = 1.0;

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn v3(v: &Vec3) -> String {
    // `+ 0.0` turns −0 into 0 for readability.
    format!("{} {} {}", v.x + 0.0, v.y + 0.0, v.z + 0.0)
}

/// The link name of part `k`.
pub fn link_name(k: usize) -> String {
    if k == 0 {
        "base".into()
    } else {
        format!("part_{k}")
    }
}

/// The URDF text for `obj` with meshes at `meshes/part_K.obj`.
pub fn to_urdf_string(obj: &ArticulatedObject, robot_name: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<robot name=\"{}\">", xml_escape(robot_name));
    let _ = writeln!(s, "  <mujoco>\n    <compiler fusestatic=\"false\" discardvisual=\"false\" strippath=\"false\"/>\n  </mujoco>");
    for (k, part) in obj.parts.iter().enumerate() {
        let origin = part.joint.map_or(Vec3::zeros(), |j| j.pivot);
        let mesh_offset = -origin;
        let mass = DENSITY * part.bbox.volume();
        let d = part.bbox.size;
        let (ixx, iyy, izz) = (
            mass / 12.0 * (d.y * d.y + d.z * d.z),
            mass / 12.0 * (d.x * d.x + d.z * d.z),
            mass / 12.0 * (d.x * d.x + d.y * d.y),
        );
        let com = part.bbox.center - origin;
        let mesh = format!("meshes/part_{k}.obj");
        let _ = writeln!(s, "  <link name=\"{}\">", link_name(k));
        let _ = writeln!(s, "    <inertial>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      <mass value=\"{mass}\"/>", v3(&com));
        let _ = writeln!(s, "      <inertia ixx=\"{ixx}\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/>\n    </inertial>");
        for tag in ["visual", "collision"] {
            let _ = writeln!(
                s,
                "    <{tag}>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      <geometry>\n        <mesh filename=\"{mesh}\"/>\n      </geometry>\n    </{tag}>",
                v3(&mesh_offset)
            );
        }
        let _ = writeln!(s, "  </link>");
    }
    for (k, _part, j) in obj.movable() {
        let kind = match j.kind {
            JointKind::Prismatic => "prismatic",
            JointKind::Revolute => "revolute",
        };
        let _ = writeln!(s, "  <joint name=\"joint_{k}\" type=\"{kind}\">");
        let _ = writeln!(s, "    <parent link=\"base\"/>\n    <child link=\"{}\"/>", link_name(k));
        let _ = writeln!(s, "    <origin xyz=\"{}\" rpy=\"0 0 0\"/>", v3(&j.pivot));
        let _ = writeln!(s, "    <axis xyz=\"{}\"/>", v3(&j.axis));
        let _ = writeln!(
            s,
            "    <limit lower=\"{}\" upper=\"{}\" effort=\"{EFFORT}\" velocity=\"{VELOCITY}\"/>",
            j.limits[0], j.limits[1]
        );
        let _ = writeln!(s, "  </joint>");
    }
    // Static parts beyond the base (pre-training objects only) are fixed.
    for (k, _) in obj.parts.iter().enumerate().skip(1).filter(|(_, p)| p.joint.is_none()) {
        let _ = writeln!(
            s,
            "  <joint name=\"joint_{k}\" type=\"fixed\">\n    <parent link=\"base\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n  </joint>",
            link_name(k)
        );
    }
    let _ = writeln!(s, "</robot>");
    s
}

/// Writes `object.urdf` atomically.
pub fn write_urdf(obj: &ArticulatedObject, path: &Path, robot_name: &str) -> Result<()> {
    obj.validate().map_err(Error::Invalid)?;
    crate::atomic::write_file(path, to_urdf_string(obj, robot_name).as_bytes())
}

/// A joint as read back from a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    pub name: String,
    pub kind: Option<JointKind>,
    pub parent: String,
    pub child: String,
    pub origin: Vec3,
    pub axis: Vec3,
    pub limits: [f64; 2],
}

/// Reads the joints of a URDF file (through `urdf-rs`).
pub fn read_urdf_joints(path: &Path) -> Result<Vec<UrdfJoint>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| Error::Urdf { path: path.to_path_buf(), message: e.to_string() })?;
    // Every number a joint gives must be finite (the reader accepts `inf`).
    for j in &robot.joints {
        let fields: [(&str, &[f64]); 4] = [
            ("origin xyz", &j.origin.xyz[..]),
            ("origin rpy", &j.origin.rpy[..]),
            ("axis xyz", &j.axis.xyz[..]),
            ("limit", &[j.limit.lower, j.limit.upper, j.limit.effort, j.limit.velocity]),
        ];
        if let Some((field, _)) = fields.iter().find(|(_, v)| v.iter().any(|x| !x.is_finite())) {
            return Err(Error::Urdf {
                path: path.to_path_buf(),
                message: format!("joint `{}`: {field} holds a value that is not finite", j.name),
            });
        }
    }
    Ok(robot
        .joints
        .iter()
        .map(|j| UrdfJoint {
            name: j.name.clone(),
            kind: match j.joint_type {
                urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
                urdf_rs::JointType::Revolute => Some(JointKind::Revolute),
                _ => None,
            },
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: Vec3::from(*j.origin.xyz),
            axis: Vec3::from(*j.axis.xyz),
            limits: [j.limit.lower, j.limit.upper],
        })
        .collect())
}
