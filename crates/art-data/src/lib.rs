//! `art-data`: the procedural articulated-object generator and its dataset.
//!
//! Category rules build an object in its rest state ([`categories`]), a
//! trajectory draws its motion values per state ([`trajectory`]), cameras are
//! placed around it ([`cameras`]), and [`sample`] renders everything a
//! training sample needs with `art-raster` and writes the folder FORMATS.md
//! describes. [`dataset`] runs that over seeds, in parallel and
//! deterministically, with disjoint seed ranges per split.

pub mod assets;
pub mod cameras;
pub mod categories;
pub mod looks;
pub mod materials;
pub mod shapes;
pub mod trajectory;

pub use categories::{build_object, Category, ObjectSpec};
pub mod dataset;
pub mod preprocess;
pub mod preview;
pub mod repose;
pub mod sample;
