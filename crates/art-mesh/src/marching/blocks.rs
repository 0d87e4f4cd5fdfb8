//! The block hierarchy of the coarse-to-fine evaluation (see the
//! [module docs](super)): the blocks of one refinement level, their
//! neighbours, the steps of the levels, and a bit set of active blocks.

use super::FINEST_BLOCK;

/// A set of cell indices.
#[derive(Debug, Clone)]
pub(super) struct BitSet(Vec<u64>);

impl BitSet {
    pub(super) fn new(n: usize) -> Self {
        BitSet(vec![0; n.div_ceil(64)])
    }

    pub(super) fn get(&self, i: usize) -> bool {
        (self.0[i / 64] >> (i % 64)) & 1 == 1
    }

    /// Sets bit `i`; whether it was clear.
    pub(super) fn insert(&mut self, i: usize) -> bool {
        let (w, b) = (i / 64, 1u64 << (i % 64));
        let was_clear = self.0[w] & b == 0;
        self.0[w] |= b;
        was_clear
    }

    pub(super) fn len(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The members in increasing order.
    pub(super) fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.0.iter().enumerate().flat_map(|(wi, &w)| {
            let mut w = w;
            std::iter::from_fn(move || {
                (w != 0).then(|| {
                    let b = w.trailing_zeros() as usize;
                    w &= w - 1;
                    wi * 64 + b
                })
            })
        })
    }
}

/// The cells of one level: blocks of `step³` fine cells (clipped at the
/// lattice's end).
#[derive(Debug, Clone, Copy)]
pub(super) struct Level {
    pub(super) step: usize,
    n: [usize; 3],
    pub(super) nc: [usize; 3],
}

impl Level {
    pub(super) fn new(step: usize, n: [usize; 3]) -> Self {
        Level { step, n, nc: n.map(|x| x.div_ceil(step)) }
    }

    pub(super) fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.nc[0] * (c[1] + self.nc[1] * c[2])
    }

    pub(super) fn cell(&self, idx: usize) -> [usize; 3] {
        [idx % self.nc[0], (idx / self.nc[0]) % self.nc[1], idx / (self.nc[0] * self.nc[1])]
    }

    /// First and last fine lattice index of cell coordinate `c` along `axis`.
    fn range(&self, c: usize, axis: usize) -> (usize, usize) {
        ((c * self.step).min(self.n[axis]), ((c + 1) * self.step).min(self.n[axis]))
    }

    pub(super) fn ranges(&self, c: [usize; 3]) -> [(usize, usize); 3] {
        [0, 1, 2].map(|a| self.range(c[a], a))
    }

    /// The fine lattice indices of the 8 corners of cell `c`.
    pub(super) fn corners(&self, c: [usize; 3]) -> [[usize; 3]; 8] {
        let r = self.ranges(c);
        std::array::from_fn(|corner| {
            std::array::from_fn(|a| if (corner >> a) & 1 == 1 { r[a].1 } else { r[a].0 })
        })
    }

    pub(super) fn len(&self) -> usize {
        self.nc.iter().product()
    }

    /// In-range neighbours: the 6 across faces, or all 26.
    pub(super) fn neighbours(
        &self,
        c: [usize; 3],
        all: bool,
    ) -> impl Iterator<Item = [usize; 3]> + '_ {
        let offsets: &[[usize; 3]] = if all { &ALL_NEIGHBOURS } else { &FACE_NEIGHBOURS };
        offsets.iter().filter_map(move |off| {
            let mut nb = [0usize; 3];
            for a in 0..3 {
                // Offsets are stored plus one.
                let v = (c[a] + off[a]).checked_sub(1)?;
                if v >= self.nc[a] {
                    return None;
                }
                nb[a] = v;
            }
            Some(nb)
        })
    }
}

/// Neighbour offsets plus one (so unsigned): across faces, and all 26.
const FACE_NEIGHBOURS: [[usize; 3]; 6] =
    [[0, 1, 1], [2, 1, 1], [1, 0, 1], [1, 2, 1], [1, 1, 0], [1, 1, 2]];
const ALL_NEIGHBOURS: [[usize; 3]; 26] = all_neighbours();

const fn all_neighbours() -> [[usize; 3]; 26] {
    let mut out = [[0; 3]; 26];
    let (mut d, mut n) = (0, 0);
    while d < 27 {
        if d != 13 {
            out[n] = [d % 3, (d / 3) % 3, d / 9];
            n += 1;
        }
        d += 1;
    }
    out
}

/// The steps of the refinement levels: `coarse_step`, halved while even
/// and above [`FINEST_BLOCK`].
pub(super) fn level_steps(coarse_step: usize) -> Vec<usize> {
    let mut steps = vec![coarse_step];
    let mut s = coarse_step;
    while s > FINEST_BLOCK && s & 1 == 0 {
        s /= 2;
        steps.push(s);
    }
    steps
}
