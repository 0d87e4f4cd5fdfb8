//! The assignment problem on a rectangular cost matrix (Kuhn–Munkres with
//! potentials, the `O(n²m)` shortest-augmenting-path form).

/// Minimum-cost assignment for an `n × m` cost matrix (`cost[i][j]` is the
/// cost of pairing row `i` with column `j`), rectangular allowed: returns
/// `min(n, m)` pairs `(row, column)`, each row and each column used at most
/// once, sorted by row, whose total cost is minimal (the Hungarian algorithm
/// SINGAPO matches parts with; ties are broken deterministically).
///
/// Every row must have the same length and every cost must be finite
/// (checked in debug builds). An empty matrix gives no pairs.
pub fn hungarian(cost: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return Vec::new();
    }
    debug_assert!(cost.iter().all(|r| r.len() == m), "hungarian: ragged cost matrix");
    debug_assert!(cost.iter().flatten().all(|c| c.is_finite()), "hungarian: non-finite cost");
    if n > m {
        // Assign each column a row instead: the same problem transposed.
        let t: Vec<Vec<f64>> = (0..m).map(|j| (0..n).map(|i| cost[i][j]).collect()).collect();
        let mut pairs: Vec<(usize, usize)> =
            hungarian(&t).into_iter().map(|(j, i)| (i, j)).collect();
        pairs.sort_unstable();
        return pairs;
    }
    // Rows 1..=n, columns 1..=m; index 0 is the virtual start column.
    let mut u = vec![0.0f64; n + 1];
    let mut v = vec![0.0f64; m + 1];
    // row_of[j]: the row assigned to column j (0 = none).
    let mut row_of = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            if j1 == 0 {
                // Only reachable with non-finite costs: stop rather than loop.
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        // Augment along the path back to the start column.
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> =
        (1..=m).filter(|&j| row_of[j] != 0).map(|j| (row_of[j] - 1, j - 1)).collect();
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The minimum total over every injective map of the smaller side into
    /// the larger one, by enumeration.
    fn brute_force(cost: &[Vec<f64>]) -> f64 {
        let (n, m) = (cost.len(), cost[0].len());
        fn rec(cost: &[Vec<f64>], i: usize, used: &mut Vec<bool>, transposed: bool) -> f64 {
            let (n, m) =
                if transposed { (cost[0].len(), cost.len()) } else { (cost.len(), cost[0].len()) };
            if i == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..m {
                if !used[j] {
                    used[j] = true;
                    let c = if transposed { cost[j][i] } else { cost[i][j] };
                    best = best.min(c + rec(cost, i + 1, used, transposed));
                    used[j] = false;
                }
            }
            best
        }
        let transposed = n > m;
        rec(cost, 0, &mut vec![false; n.max(m)], transposed)
    }

    #[test]
    fn matches_enumeration_on_random_matrices_up_to_6() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in 1..=6 {
            for m in 1..=6 {
                for trial in 0..20 {
                    let integer = trial % 2 == 0; // integer costs exercise ties
                    let cost: Vec<Vec<f64>> = (0..n)
                        .map(|_| {
                            (0..m)
                                .map(|_| {
                                    if integer {
                                        rng.random_range(0..5) as f64
                                    } else {
                                        rng.random_range(-3.0..10.0)
                                    }
                                })
                                .collect()
                        })
                        .collect();
                    let pairs = hungarian(&cost);
                    assert_eq!(pairs.len(), n.min(m), "{n}x{m}");
                    let mut rows: Vec<usize> = pairs.iter().map(|p| p.0).collect();
                    let mut cols: Vec<usize> = pairs.iter().map(|p| p.1).collect();
                    rows.dedup();
                    cols.sort_unstable();
                    cols.dedup();
                    assert_eq!(rows.len(), n.min(m), "rows reused in {pairs:?}");
                    assert_eq!(cols.len(), n.min(m), "columns reused in {pairs:?}");
                    let total: f64 = pairs.iter().map(|&(i, j)| cost[i][j]).sum();
                    let best = brute_force(&cost);
                    assert!((total - best).abs() < 1e-9, "{n}x{m}: {total} vs optimum {best}");
                }
            }
        }
    }

    #[test]
    fn empty_and_trivial() {
        assert!(hungarian(&[]).is_empty());
        assert!(hungarian(&[vec![]]).is_empty());
        assert_eq!(hungarian(&[vec![5.0]]), vec![(0, 0)]);
        // The greedy choice (0,0) is wrong here.
        assert_eq!(hungarian(&[vec![1.0, 2.0], vec![1.0, 10.0]]), vec![(0, 1), (1, 0)]);
    }
}
