//! Marching cubes over a batch-queried scalar field, evaluated
//! coarse-to-fine.
//!
//! # Grid
//!
//! Cells are cubes of side `h = longest box side / cells`. Each axis gets
//! `max(2, ⌈size / h⌉)` cells and the lattice is centred on the box, so it
//! covers the box (short sides overhang by less than `h / 2` each way, or
//! `h` where a side is under 2 cells).
//! The iso-level is 0; a lattice point is inside when its value is `< 0`.
//! Crossings are placed by linear interpolation along the lattice edge,
//! clamped to `[10⁻³, 1 − 10⁻³]` of the edge so that no two vertices
//! coincide. Vertices are keyed by their lattice edge, so the mesh is
//! indexed and cells share their vertices. Non-finite field values count as
//! far outside (NaN, +∞) or far inside (−∞).
//!
//! # Coarse-to-fine evaluation
//!
//! With `coarse_step = B > 1`, the field is evaluated on a hierarchy of
//! blocks of fine cells, of side `B`, `B/2`, … down to [`FINEST_BLOCK`]
//! (halving while the step is even):
//!
//! 1. The field is evaluated at the corners of every top-level block
//!    (every `B`-th fine lattice point per axis, plus the last one).
//! 2. A block is *active* when its corner values have both signs, or one of
//!    them is within `margin · block diagonal` of 0 (the field is roughly a
//!    distance, so the surface may be near). The corners of the 8 children
//!    of each active block are evaluated and the children tested in turn,
//!    down to the finest level.
//! 3. With `dilate`, the 26 neighbours of active finest blocks are made
//!    active too. All fine lattice points of active finest blocks are
//!    evaluated, in batches.
//! 4. *Crack check*, repeated until nothing changes: for each newly active
//!    block and each inactive face neighbour, the fine points on the face
//!    they share must all have one sign. If not, the surface leaves the
//!    active region there: the neighbour is activated and evaluated, and
//!    checked in turn.
//! 5. Marching cubes runs on the fine cells of active finest blocks only,
//!    in the same cell order as on the full grid.
//!
//! Fine points of inactive blocks are never evaluated and never read: an
//! inactive block holds no surface (as if its points had the sign of the
//! corners that ruled it out). After step 4, every fine cell face between
//! the active region and an inactive block has corners of one sign, so no
//! triangle edge lies on such a face: **no cracks**, whatever the field.
//! Every surface component of the full-grid mesh that touches an active
//! block is reproduced exactly (the check floods along it); only components
//! lying wholly in blocks ruled out at some level are lost. For a true
//! distance field with `margin ≥ 0.5` there are none: a block containing a
//! surface point has a corner within half its diagonal of it, at every
//! level, so the mesh is identical to the full grid's. The same holds for
//! fields that underestimate distance (`|∇f| ≤ 1`, e.g. unions of
//! distances). A field that overestimates it can only lose components
//! that enclose no top-level lattice point (a component enclosing one
//! makes a chain of straddling blocks down to the finest level): small or
//! thin pieces, which [`crate::clean_mesh`] would mostly drop anyway.
//! Raise `margin` (or set `dilate`) for such fields.
//!
//! `coarse_step = 1` evaluates the full lattice.
//!
//! # Closing at the box
//!
//! With `close_boundary`, values on the outer lattice layer are raised to at
//! least 0 (outside), so the surface is closed just inside the lattice
//! where the part touches or crosses the box (a part's box is tight: its
//! faces often lie on the box). The mesh is then always watertight.

use crate::clean::{clean_mesh, CleanOptions, CleanReport};
use crate::lattice::{Lattice, PENDING};
use crate::{MeshError, DEFAULT_BATCH_SIZE};
use art_core::{Aabb, TriMesh, Vec3};

mod blocks;
mod polygonize;

use blocks::{level_steps, BitSet, Level};
use polygonize::polygonize;

/// A scalar field queried in batches: values at the given points, negative
/// inside. Must return one value per point.
pub type ScalarField<'a> = dyn FnMut(&[[f32; 3]]) -> Vec<f32> + 'a;

/// The most cells along one axis.
pub const MAX_CELLS: usize = 1024;

/// Settings of [`marching_cubes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarchingCubesOptions {
    /// Cells along the box's longest side (cells are cubes). Default 96.
    pub cells: usize,
    /// Fine cells per top-level block along each axis; blocks are halved
    /// down to [`FINEST_BLOCK`]. 1 evaluates the full lattice. Default 8.
    pub coarse_step: usize,
    /// A block is refined when a corner's `|f|` is below `margin ·` its
    /// diagonal. Default 0.5, which is exact for a distance field or any
    /// field that underestimates distance (see the module docs).
    pub margin: f32,
    /// Also refine the 26 neighbours of the active finest blocks. Default
    /// false: the crack check already extends the active region along
    /// the surface wherever it reaches an inactive block.
    pub dilate: bool,
    /// Close the surface at the lattice boundary (see the module docs).
    /// Default true.
    pub close_boundary: bool,
    /// Points per field call. Default [`DEFAULT_BATCH_SIZE`].
    pub batch_size: usize,
}

impl Default for MarchingCubesOptions {
    fn default() -> Self {
        MarchingCubesOptions {
            cells: 96,
            coarse_step: 8,
            margin: 0.5,
            dilate: false,
            close_boundary: true,
            batch_size: DEFAULT_BATCH_SIZE,
        }
    }
}

impl MarchingCubesOptions {
    /// The defaults at another resolution.
    pub fn with_cells(cells: usize) -> Self {
        MarchingCubesOptions { cells, ..Default::default() }
    }
}

/// The lattice: point `(i, j, k)` is at `origin + h · (i, j, k)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub origin: Vec3,
    /// Cell side `h`.
    pub spacing: f64,
    /// Cells per axis (points are one more).
    pub cells: [usize; 3],
}

impl Grid {
    /// The grid for a box at `cells` along its longest side (see the module
    /// docs).
    pub fn new(aabb: &Aabb, cells: usize) -> Result<Grid, MeshError> {
        let (c, s) = (aabb.center, aabb.size);
        let longest = s.x.max(s.y).max(s.z);
        let finite = c.iter().chain(s.iter()).all(|v| v.is_finite());
        if !finite || s.min() < 0.0 || longest <= 0.0 {
            return Err(MeshError::InvalidBox { center: [c.x, c.y, c.z], size: [s.x, s.y, s.z] });
        }
        if cells < 2 {
            return Err(MeshError::Resolution(format!("{cells} cells (at least 2)")));
        }
        if cells > MAX_CELLS {
            return Err(MeshError::GridTooLarge([cells; 3]));
        }
        let h = longest / cells as f64;
        let n: [usize; 3] = std::array::from_fn(|k| {
            if s[k] == longest {
                cells
            } else {
                ((s[k] / h - 1e-6).ceil() as usize).max(2)
            }
        });
        let extent = Vec3::new(n[0] as f64, n[1] as f64, n[2] as f64) * h;
        Ok(Grid { origin: c - extent * 0.5, spacing: h, cells: n })
    }

    /// The position of lattice point `(i, j, k)`.
    pub fn point(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.origin + Vec3::new(i as f64, j as f64, k as f64) * self.spacing
    }

    /// Lattice points: what a full-grid evaluation queries.
    pub fn lattice_points(&self) -> usize {
        self.cells.iter().map(|n| n + 1).product()
    }

    /// The box the lattice spans.
    pub fn aabb(&self) -> Aabb {
        let n = self.cells;
        let max = self.point(n[0], n[1], n[2]);
        Aabb::from_min_max(self.origin, max)
    }
}

/// What an extraction cost.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FieldStats {
    /// Points the field was queried at.
    pub queries: usize,
    /// Calls of the field closure.
    pub field_calls: usize,
    /// Points a full-grid evaluation would query.
    pub full_grid_queries: usize,
    /// Cells per axis.
    pub grid: [usize; 3],
    /// Cell side.
    pub spacing: f64,
    /// Refinement levels (1 for the full grid).
    pub levels: usize,
    /// Finest-level blocks ([`FINEST_BLOCK`]³ fine cells) in all, and those
    /// evaluated and meshed.
    pub blocks: usize,
    pub active_blocks: usize,
    /// Crack-check rounds that activated more blocks.
    pub flood_rounds: usize,
    /// Bytes held for field values (they only grow during a run).
    pub value_bytes: usize,
}

/// Queries the field in batches and stores sanitised values.
struct Evaluator<'f, 'a> {
    field: &'f mut ScalarField<'a>,
    batch: usize,
    close_boundary: bool,
    cells: [usize; 3],
    queries: usize,
    calls: usize,
    positions: Vec<[f32; 3]>,
}

impl Evaluator<'_, '_> {
    fn evaluate(
        &mut self,
        grid: &Grid,
        lattice: &mut Lattice,
        points: &[[u32; 3]],
    ) -> Result<(), MeshError> {
        let n = self.cells;
        for chunk in points.chunks(self.batch) {
            self.positions.clear();
            self.positions.extend(chunk.iter().map(|p| {
                let q = grid.point(p[0] as usize, p[1] as usize, p[2] as usize);
                [q.x as f32, q.y as f32, q.z as f32]
            }));
            let values = (self.field)(&self.positions);
            if values.len() != chunk.len() {
                return Err(MeshError::FieldLength { expected: chunk.len(), got: values.len() });
            }
            self.queries += chunk.len();
            self.calls += 1;
            for (p, &v) in chunk.iter().zip(&values) {
                let [i, j, k] = p.map(|c| c as usize);
                let mut v = if v.is_nan() { f32::MAX } else { v.clamp(-f32::MAX, f32::MAX) };
                let on_boundary = i == 0 || j == 0 || k == 0 || i == n[0] || j == n[1] || k == n[2];
                if self.close_boundary && on_boundary {
                    v = v.max(0.0);
                }
                lattice.set(i, j, k, v);
            }
        }
        Ok(())
    }
}

/// Fine cells per side of the blocks marching cubes finally works on.
pub const FINEST_BLOCK: usize = 2;

/// Queues lattice point `p` unless it is evaluated or queued already.
fn queue(lattice: &mut Lattice, pending: &mut Vec<[u32; 3]>, p: [usize; 3]) {
    if lattice.get(p[0], p[1], p[2]).is_nan() {
        lattice.set(p[0], p[1], p[2], PENDING);
        pending.push(p.map(|v| v as u32));
    }
}

/// Extracts the zero level set of `field` inside `aabb` (see the module
/// docs). The mesh is indexed, counter-clockwise seen from outside
/// (normals point from negative to positive values), with base colour white.
pub fn marching_cubes(
    field: &mut ScalarField<'_>,
    aabb: &Aabb,
    opts: &MarchingCubesOptions,
) -> Result<(TriMesh, FieldStats), MeshError> {
    let grid = Grid::new(aabb, opts.cells)?;
    if opts.coarse_step == 0 {
        return Err(MeshError::Resolution("coarse step 0 (at least 1)".into()));
    }
    let n = grid.cells;
    let mut lattice = Lattice::new(n.map(|x| x + 1));
    let mut ev = Evaluator {
        field,
        batch: opts.batch_size.max(1),
        close_boundary: opts.close_boundary,
        cells: n,
        queries: 0,
        calls: 0,
        positions: Vec::new(),
    };
    let steps = level_steps(opts.coarse_step);
    let mut pending: Vec<[u32; 3]> = Vec::new();
    let mut rounds = 0;
    let (finest, active) = if opts.coarse_step == 1 {
        let level = Level::new(1, n);
        for k in 0..=n[2] {
            for j in 0..=n[1] {
                pending.extend((0..=n[0]).map(|i| [i as u32, j as u32, k as u32]));
            }
        }
        ev.evaluate(&grid, &mut lattice, &pending)?;
        let mut all = BitSet::new(level.len());
        (0..level.len()).for_each(|i| {
            all.insert(i);
        });
        (level, all)
    } else {
        // Top level: every cell is a candidate.
        let mut level = Level::new(steps[0], n);
        let mut candidates: Vec<usize> = (0..level.len()).collect();
        let mut active = BitSet::new(0);
        for (l, &step) in steps.iter().enumerate() {
            if l > 0 {
                let parent = level;
                level = Level::new(step, n);
                candidates.clear();
                for p in active.iter() {
                    let pc = parent.cell(p);
                    for d in 0..8 {
                        let c: [usize; 3] = std::array::from_fn(|a| 2 * pc[a] + ((d >> a) & 1));
                        if (0..3).all(|a| c[a] < level.nc[a]) {
                            candidates.push(level.index(c));
                        }
                    }
                }
            }
            pending.clear();
            for &idx in &candidates {
                for p in level.corners(level.cell(idx)) {
                    queue(&mut lattice, &mut pending, p);
                }
            }
            ev.evaluate(&grid, &mut lattice, &pending)?;
            let diag = 3f64.sqrt() * step as f64 * grid.spacing;
            let threshold = (opts.margin.max(0.0) as f64 * diag) as f32;
            active = BitSet::new(level.len());
            for &idx in &candidates {
                let (mut neg, mut pos, mut near) = (false, false, false);
                for [i, j, k] in level.corners(level.cell(idx)) {
                    let v = lattice.get(i, j, k);
                    if v < 0.0 {
                        neg = true;
                    } else {
                        pos = true;
                    }
                    near |= v.abs() < threshold;
                }
                if (neg && pos) || near {
                    active.insert(idx);
                }
            }
        }
        if opts.dilate {
            let seeds: Vec<usize> = active.iter().collect();
            for idx in seeds {
                for nb in level.neighbours(level.cell(idx), true) {
                    active.insert(level.index(nb));
                }
            }
        }
        // Evaluate the fine lattice of active blocks; grow the active set
        // where the surface reaches an inactive neighbour (crack check).
        let mut frontier: Vec<usize> = active.iter().collect();
        while !frontier.is_empty() {
            pending.clear();
            for &idx in &frontier {
                let [r0, r1, r2] = level.ranges(level.cell(idx));
                for k in r2.0..=r2.1 {
                    for j in r1.0..=r1.1 {
                        for i in r0.0..=r0.1 {
                            queue(&mut lattice, &mut pending, [i, j, k]);
                        }
                    }
                }
            }
            ev.evaluate(&grid, &mut lattice, &pending)?;
            let mut next = Vec::new();
            for &idx in &frontier {
                let c = level.cell(idx);
                for nb in level.neighbours(c, false) {
                    let nb_idx = level.index(nb);
                    if !active.get(nb_idx) && !shared_face_uniform(&level, &lattice, c, nb) {
                        active.insert(nb_idx);
                        next.push(nb_idx);
                    }
                }
            }
            if !next.is_empty() {
                rounds += 1;
            }
            frontier = next;
        }
        (level, active)
    };
    let mesh = polygonize(&grid, &lattice, &finest, &active);
    let stats = FieldStats {
        queries: ev.queries,
        field_calls: ev.calls,
        full_grid_queries: grid.lattice_points(),
        grid: n,
        spacing: grid.spacing,
        levels: steps.len(),
        blocks: finest.len(),
        active_blocks: active.len(),
        flood_rounds: rounds,
        value_bytes: lattice.allocated_bytes(),
    };
    Ok((mesh, stats))
}

/// Whether the fine points on the face shared by blocks `c` and `nb` (face
/// neighbours) all have one sign.
fn shared_face_uniform(level: &Level, lattice: &Lattice, c: [usize; 3], nb: [usize; 3]) -> bool {
    let rc = level.ranges(c);
    let span: [(usize, usize); 3] = std::array::from_fn(|a| match nb[a].cmp(&c[a]) {
        std::cmp::Ordering::Less => (rc[a].0, rc[a].0),
        std::cmp::Ordering::Greater => (rc[a].1, rc[a].1),
        std::cmp::Ordering::Equal => rc[a],
    });
    let first = lattice.get(span[0].0, span[1].0, span[2].0) < 0.0;
    for k in span[2].0..=span[2].1 {
        for j in span[1].0..=span[1].1 {
            for i in span[0].0..=span[0].1 {
                if (lattice.get(i, j, k) < 0.0) != first {
                    return false;
                }
            }
        }
    }
    true
}

/// A cleaned extraction.
#[derive(Debug, Clone)]
pub struct Extraction {
    pub mesh: TriMesh,
    pub stats: FieldStats,
    pub clean: CleanReport,
}

/// [`marching_cubes`] followed by [`clean_mesh`]. The mesh may still be
/// empty or flat: check [`crate::is_degenerate`] and fall back to
/// [`crate::box_mesh`] where a solid is required.
pub fn extract_mesh(
    field: &mut ScalarField<'_>,
    aabb: &Aabb,
    mc: &MarchingCubesOptions,
    clean: &CleanOptions,
) -> Result<Extraction, MeshError> {
    let (mut mesh, stats) = marching_cubes(field, aabb, mc)?;
    let report = clean_mesh(&mut mesh, clean);
    Ok(Extraction { mesh, stats, clean: report })
}

#[cfg(test)]
mod tests;
