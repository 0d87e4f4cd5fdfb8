//! Forward kernel of the fused hexa-plane query: one pass over the samples,
//! the four corner texels of each pair's selected plane blended in place.
//! Exactly the arithmetic of `field::query_hexaplanes` (bilinear, corners
//! aligned to ±1, border clamp, `+` plane where the split coordinate is
//! `≥ 0`). Its backward is `kernel_bwd.rs`, beside it.

use rayon::prelude::*;
use std::ops::{Add, AddAssign, Mul, Sub};

/// The float types the kernels run in (`f32` for training, `f64` for the
/// gradient checks).
pub trait Real:
    Copy
    + Send
    + Sync
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + AddAssign
    + 'static
{
    fn from_f64(v: f64) -> Self;
    fn floor(self) -> Self;
    fn to_usize(self) -> usize;
}

impl Real for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn floor(self) -> Self {
        f32::floor(self)
    }
    fn to_usize(self) -> usize {
        self as usize
    }
}

impl Real for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn floor(self) -> Self {
        f64::floor(self)
    }
    fn to_usize(self) -> usize {
        self as usize
    }
}

/// Per pair (xy, yz, xz): the coordinate indices of `u`, `v` and the split
/// coordinate (`DESIGN.md`, "Conventions inside the model").
pub const U: [usize; 3] = [0, 1, 0];
pub const V: [usize; 3] = [1, 2, 2];
pub const SPLIT: [usize; 3] = [2, 0, 1];

/// Samples per parallel work item.
pub const BLOCK: usize = 256;

/// Texel-table geometry: `[P·6·H·W, C]`, row `((p·6 + plane)·H + y)·W + x`.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub channels: usize,
    pub height: usize,
    pub width: usize,
}

/// One axis of the bilinear lookup: the lower corner index, the fraction,
/// and whether the border clamp lets the gradient through (burn's clamp
/// passes it where `0 ≤ p ≤ n − 1`).
#[inline]
pub fn locate<T: Real>(coord: T, n: usize) -> (usize, T, bool) {
    let max = T::from_f64((n - 1) as f64);
    let p = (coord + T::from_f64(1.0)) * T::from_f64((n - 1) as f64 / 2.0);
    let inside = p >= T::default() && p <= max;
    let p = if p < T::default() {
        T::default()
    } else if p > max {
        max
    } else {
        p
    };
    let i0 = p.floor().to_usize().min(n - 2);
    (i0, p - T::from_f64(i0 as f64), inside)
}

/// The lookup of one pair for one sample: table row of the lower-left
/// corner, the fractions and the clamp flags.
#[derive(Debug, Clone, Copy)]
pub struct Lookup<T> {
    pub row: usize,
    pub fx: T,
    pub fy: T,
    pub inside_u: bool,
    pub inside_v: bool,
}

#[inline]
pub fn lookup<T: Real>(x: &[T], part: usize, pair: usize, g: &Geometry) -> Lookup<T> {
    let (x0, fx, inside_u) = locate(x[U[pair]], g.width);
    let (y0, fy, inside_v) = locate(x[V[pair]], g.height);
    let plane = 2 * pair + usize::from(x[SPLIT[pair]] < T::default());
    Lookup { row: ((part * 6 + plane) * g.height + y0) * g.width + x0, fx, fy, inside_u, inside_v }
}

/// `out [K, 3C] = query(table [T, C], x̂ [K, 3], part [K])`.
pub fn forward<T: Real>(table: &[T], x_hat: &[T], part: &[usize], g: &Geometry) -> Vec<T> {
    let c = g.channels;
    let k = part.len();
    let mut out = vec![T::default(); k * 3 * c];
    out.par_chunks_mut(BLOCK * 3 * c).enumerate().for_each(|(block, out)| {
        let one = T::from_f64(1.0);
        for (j, out) in out.chunks_mut(3 * c).enumerate() {
            let s = block * BLOCK + j;
            let x = &x_hat[3 * s..3 * s + 3];
            for pair in 0..3 {
                let l = lookup(x, part[s], pair, g);
                let (w00, w01) = ((one - l.fx) * (one - l.fy), l.fx * (one - l.fy));
                let (w10, w11) = ((one - l.fx) * l.fy, l.fx * l.fy);
                let t00 = &table[l.row * c..(l.row + 1) * c];
                let t01 = &table[(l.row + 1) * c..(l.row + 2) * c];
                let t10 = &table[(l.row + g.width) * c..(l.row + g.width + 1) * c];
                let t11 = &table[(l.row + g.width + 1) * c..(l.row + g.width + 2) * c];
                let o = &mut out[pair * c..(pair + 1) * c];
                for ch in 0..c {
                    o[ch] = w00 * t00[ch] + w01 * t01[ch] + w10 * t10[ch] + w11 * t11[ch];
                }
            }
        }
    });
    out
}
