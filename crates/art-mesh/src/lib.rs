//! `art-mesh`: turns a part's predicted signed distance field into a
//! triangle mesh for the exporters (OBJ/MTL, URDF, MuJoCo, glTF).
//!
//! The network predicts, per part, a field inside the part's box (negative
//! inside). This crate:
//!
//! - extracts the zero level set with marching cubes ([`marching_cubes`]),
//!   using a case table generated from the cube's faces ([`table`]) so that
//!   the mesh is indexed, watertight and outward-oriented, and querying the
//!   field coarse-to-fine in batches (a neural field is costly to evaluate);
//! - cleans the result ([`clean`]): small disconnected pieces, zero-area
//!   triangles and unused vertices go; [`is_degenerate`] tells whether the
//!   mesh is empty or flat (MuJoCo rejects coplanar meshes), and
//!   [`box_mesh`] is the fallback for that case;
//! - colours it ([`colorize`], per vertex from a colour field) and bakes the
//!   vertex colours into a texture atlas ([`bake_texture`]) for viewers such
//!   as MuJoCo that ignore vertex colours.
//!
//! [`extract_mesh`] chains extraction and clean-up with default settings.
//! Meshes are [`art_core::TriMesh`]es (`f32` positions, triangles
//! counter-clockwise seen from outside).

pub mod clean;
pub mod color;
mod lattice;
pub mod marching;
pub mod table;

pub use clean::{
    box_mesh, clean_mesh, edge_report, flatness, is_degenerate, remove_degenerate_triangles,
    remove_small_components, remove_unused_vertices, triangle_components, CleanOptions,
    CleanReport, ComponentMeasure, EdgeReport,
};
pub use color::{atlas_layout, bake_texture, colorize, ColorField, MIN_ATLAS_CELL};
pub use marching::{
    extract_mesh, marching_cubes, Extraction, FieldStats, Grid, MarchingCubesOptions, ScalarField,
};

/// Field queries per call of the field closure, by default.
pub const DEFAULT_BATCH_SIZE: usize = 65_536;

/// Why a mesh could not be extracted.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The box is empty, inverted or not finite.
    #[error("invalid box: centre {center:?}, size {size:?}")]
    InvalidBox { center: [f64; 3], size: [f64; 3] },
    /// Fewer than 2 cells along the longest side, or a coarse step of 0.
    #[error("invalid resolution: {0}")]
    Resolution(String),
    /// The grid would have more cells along one axis than supported.
    #[error("grid of {0:?} cells is too large (at most {max} per axis)", max = marching::MAX_CELLS)]
    GridTooLarge([usize; 3]),
    /// A field closure returned the wrong number of values.
    #[error("field returned {got} values for {expected} points")]
    FieldLength { expected: usize, got: usize },
}
