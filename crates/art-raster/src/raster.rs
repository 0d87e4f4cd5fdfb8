//! Fixed-point triangle traversal on one sample grid: snapped vertices,
//! integer edge functions stepped incrementally over the triangle's bounding
//! box, and an exact tie-break rule so that triangles sharing an edge cover
//! every sample on it exactly once.
//!
//! Grid units: sample `(k, l)` has its centre at `(k + 0.5, l + 0.5)`.
//! Vertices are snapped to 1/256 of a sample; edge functions are exact `i64`.

/// Fixed-point sub-sample resolution (1/256 of a sample).
const ONE: i64 = 256;
const HALF: i64 = ONE / 2;

/// Vertex coordinates must stay within this many grid units of the origin
/// (the clipper's guard band guarantees it): `2^26` fixed-point units, so an
/// edge function (a sum of two products) stays far below `2^63`.
pub(crate) const MAX_COORD: f64 = (1u64 << 18) as f64;

/// The fill convention: a sample exactly on an edge `a → b`
/// belongs to the triangle when `dy > 0 || (dy == 0 && dx > 0)`. The rule is
/// antisymmetric in the edge direction (it is what perturbing every sample by
/// an infinitesimal `(−ε, ε²)` would decide), so of two triangles sharing an
/// edge — or of a fan around a vertex — exactly one owns each sample on it.
fn owns_edge(dx: i64, dy: i64) -> bool {
    dy > 0 || (dy == 0 && dx > 0)
}

/// One triangle set up for traversal of one grid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriSetup {
    /// Inclusive sample bounding box, clamped to the grid.
    pub x0: usize,
    pub x1: usize,
    pub y0: usize,
    pub y1: usize,
    /// Edge functions (tie-break bias folded in) at sample `(x0, y0)`.
    e0: [i64; 3],
    step_x: [i64; 3],
    step_y: [i64; 3],
    /// `1 / step_x` (0 where `step_x` is 0), for estimating span ends.
    inv_step_x: [f64; 3],
    /// `1/w` at sample `(x0, y0)` and its per-sample steps.
    iw0: f32,
    iw_dx: f32,
    iw_dy: f32,
}

impl TriSetup {
    /// `v`: vertices in grid units (|coordinate| ≤ [`MAX_COORD`]); `iw`: their
    /// reciprocal view depths. Either winding. `None` when the snapped
    /// triangle has no area or its bounding box holds no sample of the
    /// `grid_w × grid_h` grid.
    pub(crate) fn new(
        v: [[f64; 2]; 3],
        iw: [f64; 3],
        grid_w: usize,
        grid_h: usize,
    ) -> Option<Self> {
        if grid_w == 0 || grid_h == 0 {
            return None;
        }
        let snap = |a: f64| (a.clamp(-MAX_COORD, MAX_COORD) * ONE as f64).round() as i64;
        let mut p = v.map(|q| [snap(q[0]), snap(q[1])]);
        let mut iw = iw;
        let mut area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
        if area == 0 {
            return None;
        }
        if area < 0 {
            p.swap(1, 2);
            iw.swap(1, 2);
            area = -area;
        }
        // Samples k with k·ONE + HALF inside [min, max].
        let range = |lo: i64, hi: i64, n: usize| -> Option<(usize, usize)> {
            let k0 = (lo - HALF + ONE - 1).div_euclid(ONE).max(0);
            let k1 = (hi - HALF).div_euclid(ONE).min(n as i64 - 1);
            (k0 <= k1).then_some((k0 as usize, k1 as usize))
        };
        let (xs, ys) = ([p[0][0], p[1][0], p[2][0]], [p[0][1], p[1][1], p[2][1]]);
        let min = |a: [i64; 3]| a[0].min(a[1]).min(a[2]);
        let max = |a: [i64; 3]| a[0].max(a[1]).max(a[2]);
        let (x0, x1) = range(min(xs), max(xs), grid_w)?;
        let (y0, y1) = range(min(ys), max(ys), grid_h)?;

        // Edge i is the one opposite vertex i: a = p[i+1], b = p[i+2];
        // E_i(q) = (b − a) × (q − a), positive inside, E_i(p_i) = area.
        let (sx, sy) = (x0 as i64 * ONE + HALF, y0 as i64 * ONE + HALF);
        let mut e0 = [0i64; 3];
        let mut step_x = [0i64; 3];
        let mut step_y = [0i64; 3];
        let mut lambda0 = [0f64; 3];
        for i in 0..3 {
            let a = p[(i + 1) % 3];
            let b = p[(i + 2) % 3];
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let e = dx * (sy - a[1]) - dy * (sx - a[0]);
            lambda0[i] = e as f64;
            e0[i] = e - i64::from(!owns_edge(dx, dy));
            step_x[i] = -dy * ONE;
            step_y[i] = dx * ONE;
        }
        // 1/w is affine in screen space: Σ λ_i · iw_i with λ_i = E_i / area.
        let inv_area = 1.0 / area as f64;
        let dot = |e: [f64; 3]| (e[0] * iw[0] + e[1] * iw[1] + e[2] * iw[2]) * inv_area;
        let as_f = |a: [i64; 3]| a.map(|v| v as f64);
        Some(TriSetup {
            x0,
            x1,
            y0,
            y1,
            e0,
            step_x,
            step_y,
            inv_step_x: step_x.map(|s| if s == 0 { 0.0 } else { 1.0 / s as f64 }),
            iw0: dot(lambda0) as f32,
            iw_dx: dot(as_f(step_x)) as f32,
            iw_dy: dot(as_f(step_y)) as f32,
        })
    }

    /// The exact covered span `[k0, k1]` (offsets from `x0`) of a row whose
    /// edge values at `x0` are `e`, or `None`. Each edge function is affine
    /// along the row, so the covered set is one interval; its ends are
    /// estimated in floating point and then corrected with the exact integer
    /// test, so the result is the same as testing every sample.
    #[inline(always)]
    fn span(&self, e: &[i64; 3], n: i64) -> Option<(usize, usize)> {
        let (mut lo, mut hi) = (0i64, n - 1);
        for i in 0..3 {
            let (ei, si) = (e[i], self.step_x[i]);
            let inside = |k: i64| ei + k * si >= 0;
            if si > 0 {
                if ei < 0 {
                    // First k with ei + k·si ≥ 0.
                    // (Truncation, not ceil/floor: those are libm calls on baseline x86-64;
                    // the exact correction below absorbs the difference.)
                    let est = -(ei as f64) * self.inv_step_x[i];
                    let mut k = est.clamp(0.0, n as f64) as i64;
                    while k > 0 && inside(k - 1) {
                        k -= 1;
                    }
                    while k < n && !inside(k) {
                        k += 1;
                    }
                    lo = lo.max(k);
                }
            } else if si < 0 {
                if ei < 0 {
                    return None;
                }
                // Last k with ei + k·si ≥ 0.
                let est = ei as f64 * -self.inv_step_x[i];
                let mut k = est.clamp(-1.0, (n - 1) as f64) as i64;
                while k < n - 1 && inside(k + 1) {
                    k += 1;
                }
                while k >= 0 && !inside(k) {
                    k -= 1;
                }
                hi = hi.min(k);
            } else if ei < 0 {
                return None;
            }
        }
        (lo <= hi).then_some((lo as usize, hi as usize))
    }

    /// Calls `f(y, x_first, x_last, 1/w at x_first)` for the covered span of
    /// every row that has one; `1/w` steps by [`TriSetup::iw_dx`] along it.
    #[inline(always)]
    pub(crate) fn for_each_span(&self, mut f: impl FnMut(usize, usize, usize, f32)) {
        let mut row = self.e0;
        let n = (self.x1 - self.x0 + 1) as i64;
        for y in self.y0..=self.y1 {
            if let Some((k0, k1)) = self.span(&row, n) {
                let iw = self.iw0 + self.iw_dy * (y - self.y0) as f32 + self.iw_dx * k0 as f32;
                f(y, self.x0 + k0, self.x0 + k1, iw);
            }
            row[0] += self.step_y[0];
            row[1] += self.step_y[1];
            row[2] += self.step_y[2];
        }
    }

    /// The per-sample step of 1/w along a row.
    #[inline(always)]
    pub(crate) fn iw_dx(&self) -> f32 {
        self.iw_dx
    }

    /// Calls `f(sample index, 1/w)` for every covered sample of a grid
    /// `grid_w` samples wide.
    #[cfg(test)]
    pub(crate) fn for_each_sample(&self, grid_w: usize, mut f: impl FnMut(usize, f32)) {
        self.for_each_span(|y, a, b, iw| {
            for x in a..=b {
                f(y * grid_w + x, iw + self.iw_dx * (x - a) as f32);
            }
        });
    }

    /// Brute force: every sample of the bounding box tested (for tests).
    #[cfg(test)]
    fn for_each_sample_brute(&self, grid_w: usize, mut f: impl FnMut(usize)) {
        let mut row = self.e0;
        for y in self.y0..=self.y1 {
            let mut e = row;
            for x in self.x0..=self.x1 {
                if (e[0] | e[1] | e[2]) >= 0 {
                    f(y * grid_w + x);
                }
                for i in 0..3 {
                    e[i] += self.step_x[i];
                }
            }
            for i in 0..3 {
                row[i] += self.step_y[i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random sequence in [0, 1).
    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    fn count_coverage(tris: &[[[f64; 2]; 3]], w: usize, h: usize) -> Vec<u32> {
        let mut count = vec![0u32; w * h];
        for t in tris {
            if let Some(s) = TriSetup::new(*t, [1.0; 3], w, h) {
                s.for_each_sample(w, |i, _| count[i] += 1);
            }
        }
        count
    }

    /// A jittered grid of vertices, triangulated with both diagonals' kinds
    /// and random winding, must cover every sample of its interior exactly
    /// once — including samples placed exactly on edges and vertices.
    #[test]
    fn shared_edges_and_vertices_cover_each_sample_once() {
        let (w, h) = (40usize, 40usize);
        let n = 8;
        let mut st = 7u64;
        let mut grid = vec![[0.0f64; 2]; (n + 1) * (n + 1)];
        for j in 0..=n {
            for i in 0..=n {
                let mut x = 4.0 + i as f64 * 4.0;
                let mut y = 4.0 + j as f64 * 4.0;
                if i > 0 && i < n && j > 0 && j < n {
                    // Half the interior vertices sit exactly on sample centres
                    // (or on sample rows/columns), the rest are jittered.
                    match (i + j) % 3 {
                        0 => {
                            x = x.floor() + 0.5;
                            y = y.floor() + 0.5;
                        }
                        1 => {
                            x += (lcg(&mut st) - 0.5) * 2.5;
                            y = y.floor() + 0.5;
                        }
                        _ => {
                            x += (lcg(&mut st) - 0.5) * 2.5;
                            y += (lcg(&mut st) - 0.5) * 2.5;
                        }
                    }
                }
                grid[j * (n + 1) + i] = [x, y];
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = grid[j * (n + 1) + i];
                let b = grid[j * (n + 1) + i + 1];
                let c = grid[(j + 1) * (n + 1) + i + 1];
                let d = grid[(j + 1) * (n + 1) + i];
                let (t1, t2) =
                    if (i + j) % 2 == 0 { ([a, b, c], [a, c, d]) } else { ([a, b, d], [b, c, d]) };
                let flip = |t: [[f64; 2]; 3], s: &mut u64| {
                    if lcg(s) < 0.5 {
                        [t[0], t[2], t[1]]
                    } else {
                        t
                    }
                };
                tris.push(flip(t1, &mut st));
                tris.push(flip(t2, &mut st));
            }
        }
        // A fan around a vertex lying exactly on a sample centre.
        let c = [30.5, 10.5];
        let ring: Vec<[f64; 2]> = (0..7)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 7.0;
                [c[0] + 3.0 * a.cos(), c[1] + 3.0 * a.sin()]
            })
            .collect();
        let count = count_coverage(&tris, w, h);
        // Interior: the box [4, 36]² minus a margin for the jittered border.
        for y in 5..35 {
            for x in 5..35 {
                assert_eq!(
                    count[y * w + x],
                    1,
                    "sample ({x}, {y}) covered {} times",
                    count[y * w + x]
                );
            }
        }
        assert!(count.iter().all(|&c| c <= 1), "a sample is covered twice");
        let fan: Vec<[[f64; 2]; 3]> = (0..7).map(|k| [c, ring[k], ring[(k + 1) % 7]]).collect();
        let count = count_coverage(&fan, w, h);
        assert_eq!(count[10 * w + 30], 1, "the fan's centre sample");
        assert!(count.iter().all(|&c| c <= 1));
    }

    #[test]
    fn spans_equal_brute_force_sample_tests() {
        let mut st = 11u64;
        let (w, h) = (64usize, 48usize);
        for _ in 0..3000 {
            // Mostly small triangles, some huge and some slivers, on and off grid.
            let scale = [2.0, 10.0, 80.0, 3000.0][(lcg(&mut st) * 4.0) as usize];
            let c = [lcg(&mut st) * 80.0 - 8.0, lcg(&mut st) * 64.0 - 8.0];
            let mut v = [[0.0; 2]; 3];
            for q in &mut v {
                *q = [c[0] + (lcg(&mut st) - 0.5) * scale, c[1] + (lcg(&mut st) - 0.5) * scale];
                if lcg(&mut st) < 0.3 {
                    // On sample centres or rows.
                    q[1] = q[1].floor() + 0.5;
                }
            }
            let Some(s) = TriSetup::new(v, [1.0; 3], w, h) else { continue };
            let (mut a, mut b) = (Vec::new(), Vec::new());
            s.for_each_sample(w, |i, _| a.push(i));
            s.for_each_sample_brute(w, |i| b.push(i));
            assert_eq!(a, b, "{v:?}");
        }
    }

    #[test]
    fn degenerate_and_offscreen_triangles_are_rejected() {
        assert!(TriSetup::new([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [1.0; 3], 8, 8).is_none());
        assert!(TriSetup::new([[-5.0, -5.0], [-1.0, -5.0], [-1.0, -1.0]], [1.0; 3], 8, 8).is_none());
        // Covers no sample centre: a sliver between two sample rows.
        assert!(TriSetup::new([[0.0, 0.6], [8.0, 0.6], [8.0, 1.4]], [1.0; 3], 8, 8).is_none());
    }

    #[test]
    fn reciprocal_depth_is_affine_in_screen_space() {
        let s = TriSetup::new([[0.0, 0.0], [16.0, 0.0], [0.0, 16.0]], [1.0, 0.5, 0.25], 16, 16)
            .expect("covers samples");
        s.for_each_sample(16, |i, iw| {
            let (x, y) = ((i % 16) as f64 + 0.5, (i / 16) as f64 + 0.5);
            let want = 1.0 + (0.5 - 1.0) * x / 16.0 + (0.25 - 1.0) * y / 16.0;
            assert!((iw as f64 - want).abs() < 1e-5, "{iw} vs {want}");
        });
    }
}
