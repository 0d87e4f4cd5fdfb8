//! Polygonisation: marching cubes over the fine cells of the active blocks,
//! with crossings shared between cells through an edge-keyed vertex cache.

use super::blocks::{BitSet, Level};
use super::Grid;
use crate::lattice::Lattice;
use crate::table::{case_table, EDGE_CORNERS};
use art_core::TriMesh;

/// Crossings stay this fraction of an edge away from its ends.
const T_EPS: f64 = 1e-3;

/// Vertex ids of lattice edges for the current slab of cells, keyed by
/// `(plane << 32) | vertex`, so that no reset is needed between slabs.
struct EdgeCache {
    width: usize,
    /// x- and y-edges in the planes `z = k` and `k + 1`, by parity of z.
    x: [Vec<u64>; 2],
    y: [Vec<u64>; 2],
    /// z-edges between the planes.
    z: Vec<u64>,
}

impl EdgeCache {
    fn vertex(
        &mut self,
        grid: &Grid,
        positions: &mut Vec<[f32; 3]>,
        cell: [usize; 3],
        edge: u8,
        values: &[f32; 8],
    ) -> u32 {
        let [c0, c1] = EDGE_CORNERS[edge as usize];
        let axis = (edge / 4) as usize;
        let p = [
            cell[0] + (c0 & 1) as usize,
            cell[1] + ((c0 >> 1) & 1) as usize,
            cell[2] + ((c0 >> 2) & 1) as usize,
        ];
        let at = p[0] + self.width * p[1];
        let slot = match axis {
            0 => &mut self.x[p[2] & 1][at],
            1 => &mut self.y[p[2] & 1][at],
            _ => &mut self.z[at],
        };
        let stamp = p[2] as u64;
        if *slot != u64::MAX && *slot >> 32 == stamp {
            return *slot as u32;
        }
        let (f0, f1) = (values[c0 as usize] as f64, values[c1 as usize] as f64);
        let t = (f0 / (f0 - f1)).clamp(T_EPS, 1.0 - T_EPS);
        let mut q = grid.point(p[0], p[1], p[2]);
        q[axis] += t * grid.spacing;
        let id = positions.len() as u32;
        positions.push([q.x as f32, q.y as f32, q.z as f32]);
        *slot = (stamp << 32) | id as u64;
        id
    }
}

/// Marching cubes over the fine cells of the `active` blocks of `level`,
/// visited in full-grid cell order: the indexed mesh, base colour white.
pub(super) fn polygonize(
    grid: &Grid,
    lattice: &Lattice,
    level: &Level,
    active: &BitSet,
) -> TriMesh {
    let table = case_table();
    let n = grid.cells;
    let width = n[0] + 1;
    let plane = width * (n[1] + 1);
    let mut cache = EdgeCache {
        width,
        x: [vec![u64::MAX; plane], vec![u64::MAX; plane]],
        y: [vec![u64::MAX; plane], vec![u64::MAX; plane]],
        z: vec![u64::MAX; plane],
    };
    // Active blocks by block row (y, z), x increasing: the cells are then
    // visited in full-grid order.
    let rows = level.nc[1] * level.nc[2];
    let mut row_start = vec![0usize; rows + 1];
    let mut cols: Vec<usize> = Vec::with_capacity(active.len());
    for idx in active.iter() {
        row_start[idx / level.nc[0] + 1] += 1;
        cols.push(idx % level.nc[0]);
    }
    for r in 0..rows {
        row_start[r + 1] += row_start[r];
    }
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let b = level.step;
    for k in 0..n[2] {
        for j in 0..n[1] {
            let row = j / b + level.nc[1] * (k / b);
            for &ci in &cols[row_start[row]..row_start[row + 1]] {
                // Corner values, the x = i face carried over from the last
                // cell.
                let mut values = [0f32; 8];
                let i0 = ci * b;
                for c in [1, 3, 5, 7] {
                    values[c] = lattice.get(i0, j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                }
                for i in i0..((ci + 1) * b).min(n[0]) {
                    for c in [0, 2, 4, 6] {
                        values[c] = values[c + 1];
                        values[c + 1] = lattice.get(i + 1, j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                    }
                    let mut case = 0u8;
                    for (c, v) in values.iter().enumerate() {
                        debug_assert!(!v.is_nan(), "unevaluated point in an active cell");
                        if *v < 0.0 {
                            case |= 1 << c;
                        }
                    }
                    if case == 0 || case == 255 {
                        continue;
                    }
                    for tri in table.triangles(case) {
                        triangles.push(
                            tri.map(|e| cache.vertex(grid, &mut positions, [i, j, k], e, &values)),
                        );
                    }
                }
            }
        }
    }
    TriMesh { positions, triangles, base_color: [1.0; 3], ..Default::default() }
}
