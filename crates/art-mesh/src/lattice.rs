//! Sparse storage of field values on the fine lattice: 4³-point tiles,
//! allocated when a point in them is first written. Unevaluated points read
//! as NaN.

const TILE_BITS: usize = 2;
const TILE: usize = 1 << TILE_BITS;
const TILE_MASK: usize = TILE - 1;
const TILE_LEN: usize = TILE * TILE * TILE;
const NONE: u32 = u32::MAX;

/// Marks a point queued for evaluation (real values are always finite).
pub(crate) const PENDING: f32 = f32::INFINITY;

#[derive(Debug)]
pub(crate) struct Lattice {
    /// Tiles per axis.
    tiles: [usize; 3],
    /// Tile index → offset / TILE_LEN into `pool`, or NONE.
    table: Vec<u32>,
    pool: Vec<f32>,
}

impl Lattice {
    /// A lattice of `points[k]` points per axis.
    pub(crate) fn new(points: [usize; 3]) -> Self {
        let tiles = points.map(|p| p.div_ceil(TILE));
        Lattice { tiles, table: vec![NONE; tiles[0] * tiles[1] * tiles[2]], pool: Vec::new() }
    }

    #[inline]
    fn tile_of(&self, i: usize, j: usize, k: usize) -> usize {
        (i >> TILE_BITS) + self.tiles[0] * ((j >> TILE_BITS) + self.tiles[1] * (k >> TILE_BITS))
    }

    #[inline]
    fn offset_in_tile(i: usize, j: usize, k: usize) -> usize {
        (i & TILE_MASK) | ((j & TILE_MASK) << TILE_BITS) | ((k & TILE_MASK) << (2 * TILE_BITS))
    }

    /// The value at a point; NaN if not evaluated.
    #[inline]
    pub(crate) fn get(&self, i: usize, j: usize, k: usize) -> f32 {
        let t = self.table[self.tile_of(i, j, k)];
        if t == NONE {
            f32::NAN
        } else {
            self.pool[t as usize * TILE_LEN + Self::offset_in_tile(i, j, k)]
        }
    }

    /// Sets the value at a point, allocating its tile.
    pub(crate) fn set(&mut self, i: usize, j: usize, k: usize, v: f32) {
        let tile = self.tile_of(i, j, k);
        let mut t = self.table[tile];
        if t == NONE {
            t = (self.pool.len() / TILE_LEN) as u32;
            self.table[tile] = t;
            self.pool.resize(self.pool.len() + TILE_LEN, f32::NAN);
        }
        self.pool[t as usize * TILE_LEN + Self::offset_in_tile(i, j, k)] = v;
    }

    /// Bytes held by the value tiles.
    pub(crate) fn allocated_bytes(&self) -> usize {
        self.pool.len() * 4 + self.table.len() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unset_points_are_nan_and_set_points_read_back() {
        let mut l = Lattice::new([20, 9, 17]);
        assert!(l.get(19, 8, 16).is_nan());
        l.set(19, 8, 16, 1.5);
        l.set(0, 0, 0, -2.0);
        let e = TILE - 1;
        l.set(e, e, e, 3.0);
        assert_eq!(l.get(19, 8, 16), 1.5);
        assert_eq!(l.get(0, 0, 0), -2.0);
        assert_eq!(l.get(e, e, e), 3.0);
        assert!(l.get(e + 1, e, e).is_nan());
        assert!(l.get(18, 8, 16).is_nan());
        assert_eq!(l.pool.len(), 2 * TILE_LEN);
    }
}
