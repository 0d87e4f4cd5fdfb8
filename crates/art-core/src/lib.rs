//! `art-core`: the articulated object and everything that reads or writes it.
//!
//! One [`ArticulatedObject`] type describes both ground truth and predictions:
//! a static base plus movable parts, each with a rest-state box, a joint
//! (prismatic or revolute: axis, pivot, limits), one motion value per observed
//! state and optionally a mesh. Around it:
//!
//! - [`geometry`]: axis-aligned boxes, rays and their intersection;
//! - [`kinematics`]: the paper's stage-t rigid transforms (supp. "Dynamic parts
//!   rendering") and the inverse ray transforms used to render moving parts;
//! - [`conventions`]: the part order rule, the articulation conventions that
//!   make training targets unique, normalisation into the bounding sphere;
//! - [`formats`]: capture `transforms.json`, `parts.json`, URDF, OBJ/MTL and
//!   glTF binary, exactly as `FORMATS.md` fixes them;
//! - [`atomic`]: output folders that appear whole or not at all.
//!
//! All geometry is in the object frame (+Z up, front is −Y), in `f64`.

pub mod atomic;
pub mod camera;
pub mod conventions;
pub mod error;
pub mod example;
pub mod formats;
pub mod geometry;
pub mod kinematics;
pub mod mesh;
pub mod object;

pub use error::{Error, Result};
pub use geometry::{Aabb, Ray, Similarity, SimilarityEntry};
pub use mesh::{Texture, TriMesh};
pub use object::{ArticulatedObject, Joint, JointKind, Motion, Part};

/// Re-exported so that downstream crates use the same linear algebra types.
pub use nalgebra;

/// 3-vector in `f64`, the type of every position and direction here.
pub type Vec3 = nalgebra::Vector3<f64>;
/// Unit 3-vector.
pub type UnitVec3 = nalgebra::Unit<Vec3>;
/// A rigid transform (rotation + translation).
pub type Isometry = nalgebra::Isometry3<f64>;
