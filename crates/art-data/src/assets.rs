//! Articulated assets from real libraries (`art generate --assets DIR`): a
//! URDF whose visuals are OBJ meshes (with their MTL colours and textures)
//! or boxes — PartNet-Mobility's `mobility.urdf` + `textured_objs/` is the
//! main case — imported as an object in FORMATS.md's conventions, which the
//! generator then renders like its own.
//!
//! The rules, in order:
//! - **Parts.** The root link and every link fixed to it (recursively) are
//!   the static base. Each revolute or prismatic joint whose parent is in the
//!   base starts a movable part: its child link and everything below it.
//!   Joints further down (a knob on a door) are frozen at their rest value
//!   into that part, as FORMATS.md has one joint per part.
//! - **Rest state.** A joint's rest value is the end of its range nearest to
//!   its zero (URDF assets are mostly modelled closed at 0, and open towards
//!   one end); opening runs from there to the other end, so the part's axis
//!   is flipped where the rest is the upper end.
//! - **Frame.** The source's up and front axes (`SourceFrame`; by default
//!   FORMATS.md's own +Z up, front −Y) are turned into +Z and −Y, then the
//!   rest-state object is normalised into the bounding sphere, the
//!   articulation conventions are applied and the parts are ordered, exactly
//!   as for a generated object.
//! - **Refused**, with the asset's path and the reason: no static geometry,
//!   no revolute or prismatic joint, continuous, floating, planar or
//!   spherical joints, a range that is not finite or empty, a missing mesh
//!   file, a mesh that is not OBJ, cylinder, sphere and capsule visuals, a
//!   link tree with more than one root, more than [`MAX_PARTS`] parts.
//!
//! Each import also gives a [`SourceMap`] (written as `gt/source.json`): the
//! similarity from the source's frame to the object frame and, per part, its
//! links and joint, the joint's rest value and direction, so that the
//! ground truth can be checked against the source's own kinematics.

use crate::categories::ObjectSpec;
use crate::dataset::Split;
use art_core::conventions::{
    bounding_sphere, canonicalise_joints, movable_part_order, normalise_into_sphere,
};
use art_core::formats::obj::read_obj;
use art_core::{
    Aabb, ArticulatedObject, Isometry, Joint, JointKind, Part, TriMesh, UnitVec3, Vec3,
};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The most parts an imported object may have: the generator's own budget
/// (its categories make 2–8) and the part slots of every preset.
pub const MAX_PARTS: usize = 8;

/// Why an asset cannot be imported.
#[derive(Debug, thiserror::Error)]
#[error("asset {}: {reason}", path.display())]
pub struct AssetError {
    pub path: PathBuf,
    pub reason: String,
}

/// One signed coordinate axis of the source's frame (`+x`, `-y`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignedAxis {
    pub axis: usize,
    pub negative: bool,
}

impl SignedAxis {
    /// Parses `+x`, `x`, `-z`, ….
    pub fn parse(text: &str) -> Option<SignedAxis> {
        let (negative, name) = match text.as_bytes().first()? {
            b'-' => (true, &text[1..]),
            b'+' => (false, &text[1..]),
            _ => (false, text),
        };
        let axis = ["x", "y", "z"].iter().position(|a| a.eq_ignore_ascii_case(name))?;
        Some(SignedAxis { axis, negative })
    }

    fn vector(self) -> Vec3 {
        let mut v = Vec3::zeros();
        v[self.axis] = if self.negative { -1.0 } else { 1.0 };
        v
    }
}

/// Which way the source's frame points: its up and its front (the side the
/// doors and drawers face). FORMATS.md's object frame, the default, is +Z up
/// with the front towards −Y.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SourceFrame {
    pub up: SignedAxis,
    pub front: SignedAxis,
}

impl Default for SourceFrame {
    fn default() -> Self {
        SourceFrame {
            up: SignedAxis { axis: 2, negative: false },
            front: SignedAxis { axis: 1, negative: true },
        }
    }
}

impl SourceFrame {
    /// The rotation from the source's frame into the object frame (up → +Z,
    /// front → −Y); `None` where up and front are not perpendicular.
    pub fn object_from_source(&self) -> Option<Rotation3<f64>> {
        if self.up.axis == self.front.axis {
            return None;
        }
        let z = self.up.vector();
        let y = -self.front.vector();
        let x = y.cross(&z);
        Some(Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
            x.transpose(),
            y.transpose(),
            z.transpose(),
        ])))
    }
}

/// An asset found under `--assets DIR`: a name (its folder's, or its file
/// stem's) and its URDF.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Asset {
    pub name: String,
    pub urdf: PathBuf,
}

/// The assets under `dir`, sorted by name: each sub-folder holding a
/// `mobility.urdf` (PartNet-Mobility) or exactly one `*.urdf`, and each
/// `*.urdf` directly in `dir`. Errors when `dir` cannot be read or holds
/// none.
pub fn find_assets(dir: &Path) -> Result<Vec<Asset>, AssetError> {
    let refuse = |reason: String| AssetError { path: dir.to_path_buf(), reason };
    let urdfs_in = |d: &Path| -> Result<Vec<PathBuf>, AssetError> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| AssetError { path: d.to_path_buf(), reason: format!("cannot read: {e}") })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
            })
            .collect();
        v.sort();
        Ok(v)
    };
    let stem =
        |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut out: Vec<Asset> =
        urdfs_in(dir)?.into_iter().map(|u| Asset { name: stem(&u), urdf: u }).collect();
    let mut subdirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| refuse(format!("cannot read: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    subdirs.sort();
    for sub in subdirs {
        let name = sub.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let mobility = sub.join("mobility.urdf");
        let urdf = if mobility.is_file() {
            mobility
        } else {
            let mut v = urdfs_in(&sub)?;
            match v.len() {
                0 => continue,
                1 => v.remove(0),
                n => {
                    return Err(AssetError {
                        path: sub,
                        reason: format!(
                            "holds {n} URDF files and no mobility.urdf: which one is the asset?"
                        ),
                    })
                }
            }
        };
        out.push(Asset { name, urdf });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    if let Some(w) = out.windows(2).find(|w| w[0].name == w[1].name) {
        return Err(refuse(format!("two assets are named `{}`", w[0].name)));
    }
    if out.is_empty() {
        return Err(refuse(
            "holds no URDF asset (a sub-folder with mobility.urdf or one *.urdf, or a *.urdf file)"
                .into(),
        ));
    }
    Ok(out)
}

/// The split an asset belongs to, from its name alone (FNV-1a of the name,
/// mod 10: 0–7 train, 8 val, 9 test), so that adding assets never moves one.
pub fn asset_split(name: &str) -> Split {
    match crate::sample::fnv1a(name) % 10 {
        8 => Split::Val,
        9 => Split::Test,
        _ => Split::Train,
    }
}

/// Where an imported object came from, written as `gt/source.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceMap {
    /// The URDF file (absolute, where it can be made so).
    pub urdf: PathBuf,
    /// A point `x` of the source's root-link frame, at the rest state, is
    /// `scale · rotation · x + translation` in the object frame.
    pub object_from_source: art_core::SimilarityEntry,
    /// One entry per part, in part order.
    pub parts: Vec<SourcePart>,
}

/// One part's origin in the source.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourcePart {
    /// The part's name in `gt/parts.json`.
    pub name: String,
    /// The source links merged into it (frozen joints included).
    pub links: Vec<String>,
    /// The source joint it moves by (`None` for the base).
    pub joint: Option<String>,
    /// The joint's rest value in the source (radians or source units).
    pub rest: f64,
    /// `+1` or `−1`: the source joint's value is `rest + direction · v` for a
    /// revolute part at value `v`, and `rest + direction · v / scale` for a
    /// prismatic one (object units back into the source's).
    pub direction: f64,
    /// The source's nested joints frozen into this part, with the values
    /// they are frozen at.
    pub frozen: BTreeMap<String, f64>,
}

/// An imported asset: the object (as `build_object` returns a category's)
/// and where it came from.
#[derive(Debug, Clone)]
pub struct Imported {
    pub spec: ObjectSpec,
    pub source: SourceMap,
}

/// A joint's rest value: the end of `[lower, upper]` nearest to 0.
pub fn rest_value(lower: f64, upper: f64) -> f64 {
    if lower.abs() <= upper.abs() {
        lower
    } else {
        upper
    }
}

fn isometry_of(pose: &urdf_rs::Pose) -> Isometry {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    // URDF's rpy: fixed-axis roll about X, then pitch about Y, then yaw about Z.
    Isometry::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yaw))
}

/// The transform a joint's motion by `value` adds in its own frame.
fn motion(kind: JointKind, axis: &UnitVec3, value: f64) -> Isometry {
    match kind {
        JointKind::Revolute => Isometry::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(axis, value),
        ),
        JointKind::Prismatic => Isometry::from_parts(
            Translation3::from(axis.into_inner() * value),
            UnitQuaternion::identity(),
        ),
    }
}

/// A mesh file named by a URDF: `package://NAME/rest` is looked for as
/// `rest` and `NAME/rest` beside the URDF and in the folders above it
/// (there is no ROS package path here), `file://` as an absolute path, and
/// anything else relative to the URDF.
fn resolve_mesh(urdf_dir: &Path, filename: &str) -> Option<PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, inner) = rest.split_once('/')?;
        let mut dir = Some(urdf_dir);
        while let Some(d) = dir {
            for candidate in [d.join(inner), d.join(package).join(inner)] {
                if candidate.is_file() {
                    return Some(candidate);
                }
            }
            dir = d.parent();
        }
        return None;
    }
    let path = match filename.strip_prefix("file://") {
        Some(abs) => PathBuf::from(abs),
        None => urdf_dir.join(filename),
    };
    path.is_file().then_some(path)
}

/// Imports the URDF at `path` (see the module's rules), normalised into the
/// sphere of `radius`.
pub fn import_urdf(path: &Path, frame: SourceFrame, radius: f64) -> Result<Imported, AssetError> {
    let refuse = |reason: String| AssetError { path: path.to_path_buf(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| refuse(format!("cannot read: {e}")))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| refuse(format!("not a URDF: {e}")))?;
    let object_from_source = frame.object_from_source().ok_or_else(|| {
        refuse("the source frame's up and front axes are not perpendicular".into())
    })?;
    let urdf_dir = path.parent().unwrap_or(Path::new("."));
    let materials: HashMap<&str, [f64; 4]> = robot
        .materials
        .iter()
        .filter_map(|m| Some((m.name.as_str(), m.color.as_ref()?.rgba.0)))
        .collect();

    // The tree: every joint by its child link, the children of each link.
    let mut joint_of_child: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        if joint_of_child.insert(j.child.link.as_str(), j).is_some() {
            return Err(refuse(format!("link `{}` is the child of two joints", j.child.link)));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => continue,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic => "",
            urdf_rs::JointType::Continuous => "continuous",
            urdf_rs::JointType::Floating => "floating",
            urdf_rs::JointType::Planar => "planar",
            urdf_rs::JointType::Spherical => "spherical",
        };
        if !kind.is_empty() {
            return Err(refuse(format!(
                "joint `{}` is {kind}; only revolute and prismatic joints with a finite range \
                 (and fixed joints) can be imported",
                j.name
            )));
        }
        let [lo, hi] = [j.limit.lower, j.limit.upper];
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(refuse(format!(
                "joint `{}`: its range [{lo}, {hi}] is not a finite, non-empty interval",
                j.name
            )));
        }
        if !j.axis.xyz.0.iter().all(|v| v.is_finite()) || Vec3::from(j.axis.xyz.0).norm() < 1e-9 {
            return Err(refuse(format!("joint `{}`: its axis is zero or not finite", j.name)));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !joint_of_child.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [one] => *one,
        [] => {
            return Err(refuse("every link is some joint's child: the links form no tree".into()))
        }
        many => {
            return Err(refuse(format!(
                "the links form {} trees (roots {}), not one",
                many.len(),
                many.join(", ")
            )))
        }
    };

    // Walk the tree at the rest state: each link's pose in the source frame
    // and the part it belongs to (0 the base, k the k-th movable joint off the base).
    struct PartBuild<'a> {
        joint: Option<&'a urdf_rs::Joint>,
        links: Vec<String>,
        frozen: BTreeMap<String, f64>,
        mesh: Vec<TriMesh>,
    }
    let mut parts: Vec<PartBuild> =
        vec![PartBuild { joint: None, links: vec![], frozen: BTreeMap::new(), mesh: vec![] }];
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut pose_of: HashMap<&str, Isometry> = HashMap::new();
    let mut stack: Vec<(&str, Isometry, usize)> = vec![(root, Isometry::identity(), 0)];
    while let Some((name, pose, part)) = stack.pop() {
        if pose_of.insert(name, pose).is_some() || pose_of.len() > robot.links.len() {
            return Err(refuse("the joints form a cycle".into()));
        }
        parts[part].links.push(name.to_string());
        if let Some(link) = links.get(name) {
            for (vi, visual) in link.visual.iter().enumerate() {
                let piece = visual_mesh(visual, urdf_dir, &materials)
                    .map_err(|reason| refuse(format!("link `{name}`, visual {vi}: {reason}")))?;
                parts[part].mesh.push(piece.transformed(&(pose * isometry_of(&visual.origin))));
            }
        }
        for j in children.get(name).into_iter().flatten() {
            let origin = pose * isometry_of(&j.origin);
            let (child_part, child_pose) = match j.joint_type {
                urdf_rs::JointType::Fixed => (part, origin),
                _ => {
                    let kind = if j.joint_type == urdf_rs::JointType::Revolute {
                        JointKind::Revolute
                    } else {
                        JointKind::Prismatic
                    };
                    let axis = UnitVec3::new_normalize(Vec3::from(j.axis.xyz.0));
                    let rest = rest_value(j.limit.lower, j.limit.upper);
                    let child_part = if part == 0 {
                        parts.push(PartBuild {
                            joint: Some(j),
                            links: vec![],
                            frozen: BTreeMap::new(),
                            mesh: vec![],
                        });
                        parts.len() - 1
                    } else {
                        parts[part].frozen.insert(j.name.clone(), rest);
                        part
                    };
                    (child_part, origin * motion(kind, &axis, rest))
                }
            };
            stack.push((j.child.link.as_str(), child_pose, child_part));
        }
    }
    if parts.len() < 2 {
        return Err(refuse(
            "no revolute or prismatic joint moves a part off the static base".into(),
        ));
    }
    if parts.len() > MAX_PARTS {
        return Err(refuse(format!(
            "{} parts (the base and {} movable joints off it); at most {MAX_PARTS} fit the model's part slots",
            parts.len(),
            parts.len() - 1
        )));
    }
    if parts[0].mesh.is_empty() {
        return Err(refuse(format!(
            "no static base: the root link `{root}` and the links fixed to it have no visual geometry"
        )));
    }

    // Into the object frame's orientation; then the parts as a generated
    // object's, normalised, canonicalised and ordered.
    let rotate = Isometry::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&object_from_source),
    );
    let mut object_parts = Vec::with_capacity(parts.len());
    let mut source_parts = Vec::with_capacity(parts.len());
    for (k, p) in parts.iter().enumerate() {
        let mut mesh = TriMesh::default();
        let several = p.mesh.len() > 1;
        for piece in &p.mesh {
            mesh.append(&if several { piece.with_texture_baked() } else { piece.clone() });
        }
        let mesh = mesh.transformed(&rotate);
        let name = if k == 0 { "base".to_string() } else { format!("part_{k}") };
        let bbox = mesh.aabb().ok_or_else(|| {
            refuse(format!(
                "the part moved by joint `{}` has no visual geometry",
                p.joint.map_or("", |j| &j.name)
            ))
        })?;
        let (joint, rest, direction) = match p.joint {
            None => (None, 0.0, 1.0),
            Some(j) => {
                let kind = if j.joint_type == urdf_rs::JointType::Revolute {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                };
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                let rest = rest_value(lo, hi);
                let direction = if rest == lo { 1.0 } else { -1.0 };
                // The joint frame on its parent, a link of the base.
                let parent_pose = pose_of.get(j.parent.link.as_str()).copied().unwrap_or_default();
                let joint_frame = rotate * parent_pose * isometry_of(&j.origin);
                let axis_src = UnitVec3::new_normalize(Vec3::from(j.axis.xyz.0));
                let axis = joint_frame.rotation * axis_src.into_inner() * direction;
                let pivot = joint_frame.translation.vector;
                let joint = Joint {
                    kind,
                    axis: UnitVec3::new_normalize(axis),
                    pivot: if kind == JointKind::Prismatic { bbox.center } else { pivot },
                    limits: [0.0, hi - lo],
                };
                (Some(joint), rest, direction)
            }
        };
        source_parts.push(SourcePart {
            name: name.clone(),
            links: p.links.clone(),
            joint: p.joint.map(|j| j.name.clone()),
            rest,
            direction,
            frozen: p.frozen.clone(),
        });
        object_parts.push(Part { name, bbox, joint, values: vec![], mesh: Some(mesh) });
    }
    let category = category_of(path);
    let mut object =
        ArticulatedObject { radius, category, parts: object_parts, capture_from_object: None };
    let (centre, r) = bounding_sphere(&object);
    if r <= 0.0 {
        return Err(refuse("its geometry has no extent".into()));
    }
    normalise_into_sphere(&mut object, radius);
    canonicalise_joints(&mut object);
    // The part order rule (as `sort_parts`), applied to the source entries
    // alike; movable parts are then named `part_1`, `part_2`, … in order.
    let centres: Vec<Vec3> = object.parts[1..].iter().map(|p| p.bbox.center).collect();
    let order: Vec<usize> = std::iter::once(0)
        .chain(movable_part_order(&centres, radius).into_iter().map(|i| i + 1))
        .collect();
    let mut sorted: Vec<Part> = order.iter().map(|&i| object.parts[i].clone()).collect();
    let mut ordered: Vec<SourcePart> = order.iter().map(|&i| source_parts[i].clone()).collect();
    for (k, (p, s)) in sorted.iter_mut().zip(&mut ordered).enumerate().skip(1) {
        p.name = format!("part_{k}");
        s.name = p.name.clone();
    }
    object.parts = sorted;
    let scale = radius / r;
    let object_from_source =
        art_core::Similarity { rotation: object_from_source, translation: -centre * scale, scale };
    let source = SourceMap {
        urdf: std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()),
        object_from_source: (&object_from_source).into(),
        parts: ordered,
    };
    Ok(Imported { spec: ObjectSpec { object, requires: vec![] }, source })
}

/// A visual's geometry in its own frame: an OBJ mesh (scaled) or a box, with
/// the URDF material's colour where the mesh brings none of its own.
fn visual_mesh(
    visual: &urdf_rs::Visual,
    urdf_dir: &Path,
    materials: &HashMap<&str, [f64; 4]>,
) -> Result<TriMesh, String> {
    let colour = visual.material.as_ref().and_then(|m| {
        m.color.as_ref().map(|c| c.rgba.0).or_else(|| materials.get(m.name.as_str()).copied())
    });
    let colour = colour.map(|c| [c[0] as f32, c[1] as f32, c[2] as f32]);
    match &visual.geometry {
        urdf_rs::Geometry::Box { size } => {
            let size = Vec3::from(size.0);
            if !size.iter().all(|s| s.is_finite() && *s > 0.0) {
                return Err(format!("box size {size:?} is not positive"));
            }
            Ok(TriMesh::cuboid(&Aabb { center: Vec3::zeros(), size }, colour.unwrap_or([0.7; 3])))
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let file = resolve_mesh(urdf_dir, filename)
                .ok_or_else(|| format!("mesh file `{filename}` does not exist"))?;
            if !file.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
                return Err(format!(
                    "mesh `{filename}` is not an OBJ file (only OBJ meshes are read)"
                ));
            }
            let mut mesh = read_obj(&file).map_err(|e| e.to_string())?;
            if let Some(s) = scale {
                if !s.0.iter().all(|v| v.is_finite() && *v != 0.0) {
                    return Err(format!(
                        "mesh `{filename}`: scale {:?} is not finite and non-zero",
                        s.0
                    ));
                }
                for p in &mut mesh.positions {
                    for k in 0..3 {
                        p[k] = (p[k] as f64 * s.0[k]) as f32;
                    }
                }
                if s.0.iter().filter(|v| **v < 0.0).count() % 2 == 1 {
                    // A mirroring scale turns the triangles inside out.
                    for t in &mut mesh.triangles {
                        t.swap(1, 2);
                    }
                }
            }
            let plain =
                mesh.texture.is_none() && mesh.colors.is_none() && mesh.base_color == [1.0; 3];
            if let (true, Some(c)) = (plain, colour) {
                mesh.base_color = c;
            }
            Ok(mesh)
        }
        other => Err(format!(
            "{} visuals are not read (only OBJ meshes and boxes)",
            match other {
                urdf_rs::Geometry::Cylinder { .. } => "cylinder",
                urdf_rs::Geometry::Sphere { .. } => "sphere",
                _ => "capsule",
            }
        )),
    }
}

/// The asset's category: PartNet-Mobility's `meta.json` beside the URDF
/// names it (`model_cat`, e.g. `StorageFurniture` → `storage-furniture`);
/// `None` without one.
fn category_of(urdf: &Path) -> Option<String> {
    let meta = urdf.parent()?.join("meta.json");
    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meta).ok()?).ok()?;
    let cat = value.get("model_cat")?.as_str()?;
    let mut out = String::new();
    for (i, ch) in cat.chars().enumerate() {
        if ch.is_uppercase() && i > 0 && !out.ends_with('-') {
            out.push('-');
        }
        out.extend(ch.to_lowercase());
    }
    Some(out.replace([' ', '_'], "-"))
}
