//! Backward kernel of the fused hexa-plane query (the forward is
//! `kernel.rs`, beside it). For `out = Σ_corners w·t` with
//! `w00 = (1−fx)(1−fy)`, `w01 = fx(1−fy)`, `w10 = (1−fx)fy`, `w11 = fx·fy`:
//!
//! - `∂L/∂t_corner += w_corner · g` (a scatter-add into the texel table);
//! - `∂L/∂fx = Σ_c g·((1−fy)(t01 − t00) + fy(t11 − t10))`,
//!   `∂L/∂fy = Σ_c g·((1−fx)(t10 − t00) + fx(t11 − t01))`, and
//!   `∂fx/∂u = (W − 1)/2` where the border clamp passes (likewise v);
//! - the `±` plane choice and the corner indices are constants.
//!
//! Work is split into one range of samples per thread, each with its own
//! table gradient, summed at the end (one shared, serial accumulation when
//! the table is too large to copy per thread).

use super::kernel::{lookup, Geometry, Real, U, V};
use rayon::prelude::*;

/// Per-thread table copies are used up to this many elements in all.
const MAX_PRIVATE_TABLE_ELEMENTS: usize = 1 << 26;

/// Accumulates the gradients of samples `range` into `grad_table` and
/// `grad_x` (indexed from `range.start`).
fn accumulate<T: Real>(
    table: &[T],
    x_hat: &[T],
    part: &[usize],
    grad_out: &[T],
    g: &Geometry,
    range: std::ops::Range<usize>,
    grad_table: &mut [T],
    grad_x: &mut [T],
) {
    let c = g.channels;
    let one = T::from_f64(1.0);
    let (su, sv) =
        (T::from_f64((g.width - 1) as f64 / 2.0), T::from_f64((g.height - 1) as f64 / 2.0));
    for s in range.clone() {
        let x = &x_hat[3 * s..3 * s + 3];
        let gx = &mut grad_x[3 * (s - range.start)..3 * (s - range.start) + 3];
        for pair in 0..3 {
            let l = lookup(x, part[s], pair, g);
            let go = &grad_out[(3 * s + pair) * c..(3 * s + pair + 1) * c];
            let rows = [l.row, l.row + 1, l.row + g.width, l.row + g.width + 1];
            let w = [
                (one - l.fx) * (one - l.fy),
                l.fx * (one - l.fy),
                (one - l.fx) * l.fy,
                l.fx * l.fy,
            ];
            let (mut dfx, mut dfy) = (T::default(), T::default());
            for ch in 0..c {
                let t = rows.map(|r| table[r * c + ch]);
                dfx += go[ch] * ((one - l.fy) * (t[1] - t[0]) + l.fy * (t[3] - t[2]));
                dfy += go[ch] * ((one - l.fx) * (t[2] - t[0]) + l.fx * (t[3] - t[1]));
            }
            for (r, w) in rows.iter().zip(w) {
                let dst = &mut grad_table[r * c..(r + 1) * c];
                for ch in 0..c {
                    dst[ch] += w * go[ch];
                }
            }
            if l.inside_u {
                gx[U[pair]] += dfx * su;
            }
            if l.inside_v {
                gx[V[pair]] += dfy * sv;
            }
        }
    }
}

/// `(∂L/∂table [T, C], ∂L/∂x̂ [K, 3])` from `∂L/∂out [K, 3C]`.
pub fn backward<T: Real>(
    table: &[T],
    x_hat: &[T],
    part: &[usize],
    grad_out: &[T],
    g: &Geometry,
) -> (Vec<T>, Vec<T>) {
    let k = part.len();
    let threads = rayon::current_num_threads().max(1);
    let chunks = if table.len() * threads <= MAX_PRIVATE_TABLE_ELEMENTS { threads } else { 1 };
    let per = k.div_ceil(chunks).max(1);
    let partials: Vec<(Vec<T>, Vec<T>)> = (0..chunks)
        .into_par_iter()
        .map(|i| {
            let range = (i * per).min(k)..((i + 1) * per).min(k);
            let mut grad_table = vec![T::default(); table.len()];
            let mut grad_x = vec![T::default(); 3 * range.len()];
            accumulate(table, x_hat, part, grad_out, g, range, &mut grad_table, &mut grad_x);
            (grad_table, grad_x)
        })
        .collect();
    let mut partials = partials.into_iter();
    let (mut grad_table, mut grad_x) = partials.next().unwrap_or_default();
    for (t, x) in partials {
        grad_table.iter_mut().zip(&t).for_each(|(a, b)| *a += *b);
        grad_x.extend(x);
    }
    (grad_table, grad_x)
}
