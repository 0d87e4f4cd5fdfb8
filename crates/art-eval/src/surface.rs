//! Surface metrics (FORMATS.md, "Chamfer distance" and "F-score"): points
//! sampled uniformly by area on the whole posed meshes, the squared Chamfer
//! distance summed over both directions, and the F-score at a distance
//! threshold, with nearest neighbours from a k-d tree (`kiddo`).

use art_core::nalgebra::Point3;
use art_core::{ArticulatedObject, Isometry, TriMesh};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A point in the object frame.
pub type Point = [f64; 3];

/// `n` points sampled uniformly by area on a mesh, deterministic in `seed`
/// (ChaCha8): each point picks a triangle with probability proportional to
/// its area, then a uniform point in it (`a(1−√r₁) + b√r₁(1−r₂) + c√r₁r₂`),
/// as pytorch3d's `sample_points_from_meshes`. Empty when the mesh has no
/// area.
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> Vec<Point> {
    sample_posed_surface(&[(mesh, Isometry::identity())], n, seed)
}

/// [`sample_surface`] on the union of several meshes, each moved by its
/// rigid pose (`world_from_mesh`): the same as sampling the merged, posed
/// mesh (rigid motions keep areas), without building it.
pub fn sample_posed_surface(parts: &[(&TriMesh, Isometry)], n: usize, seed: u64) -> Vec<Point> {
    // Cumulative triangle areas over every part, and where each part starts.
    let mut cumulative: Vec<f64> = Vec::new();
    let mut owner: Vec<(usize, usize)> = Vec::new(); // (part, triangle)
    let mut total = 0.0;
    for (k, (mesh, _)) in parts.iter().enumerate() {
        let nv = mesh.positions.len();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            if tri.iter().any(|&i| i as usize >= nv) {
                continue;
            }
            let [a, b, c] = tri.map(|i| mesh.vertex(i as usize));
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            if area > 0.0 && area.is_finite() {
                total += area;
                cumulative.push(total);
                owner.push((k, t));
            }
        }
    }
    if total <= 0.0 || n == 0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let pick = rng.random::<f64>() * total;
            let idx = cumulative.partition_point(|&c| c <= pick).min(cumulative.len() - 1);
            let (k, t) = owner[idx];
            let (mesh, pose) = &parts[k];
            let [a, b, c] = mesh.triangles[t].map(|i| mesh.vertex(i as usize));
            let s = rng.random::<f64>().sqrt();
            let r2 = rng.random::<f64>();
            let p = a * (1.0 - s) + b * (s * (1.0 - r2)) + c * (s * r2);
            let q = pose * Point3::from(p);
            [q.x, q.y, q.z]
        })
        .collect()
}

/// Chamfer distance and F-score between two point sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceScores {
    /// `mean_a min_b |a−b|² + mean_b min_a |a−b|²` (squared, summed).
    pub chamfer: f64,
    /// `2PR / (P + R)` (0 when `P + R = 0`).
    pub fscore: f64,
    /// Share of predicted points within `tau` of the truth.
    pub precision: f64,
    /// Share of true points within `tau` of the prediction.
    pub recall: f64,
}

/// The squared distance from each point of `from` to its nearest point of
/// `to` (exact nearest neighbours from a `kiddo` k-d tree, queries in
/// parallel). `to` must not be empty.
pub fn nearest_squared_distances(from: &[Point], to: &[Point]) -> Vec<f64> {
    assert!(!to.is_empty(), "nearest_squared_distances: empty target set");
    // u32 items hold any realistic point count; beyond that, a linear scan.
    let tree: Option<ImmutableKdTree<f64, 3>> = ImmutableKdTree::new_from_slice(to).ok();
    match tree {
        Some(tree) => from
            .par_iter()
            .map(|p| tree.query(p).nearest_one::<SquaredEuclidean<f64>>().execute().distance)
            .collect(),
        None => from
            .par_iter()
            .map(|p| to.iter().map(|q| squared_distance(p, q)).fold(f64::INFINITY, f64::min))
            .collect(),
    }
}

fn squared_distance(a: &Point, b: &Point) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Chamfer distance and F-score (FORMATS.md): `CD = mean_{a∈pred} min_{b∈gt}
/// |a−b|² + mean_{b∈gt} min_{a∈pred} |a−b|²` (squared, both directions
/// summed, as pytorch3d and PARIS/DTA/ArtGS use); precision = share of
/// predicted points whose (unsquared) nearest-neighbour distance to the truth
/// is `≤ tau`, recall the converse, `F = 2PR/(P+R)`. `None` when either set is
/// empty (the distance is undefined). A point that is not finite makes the
/// worst scores (infinite distance, F-score 0), never better ones.
pub fn chamfer_and_fscore(pred: &[Point], gt: &[Point], tau: f64) -> Option<SurfaceScores> {
    if pred.is_empty() || gt.is_empty() {
        return None;
    }
    if pred.iter().chain(gt).flatten().any(|v| !v.is_finite()) {
        return Some(SurfaceScores {
            chamfer: f64::INFINITY,
            fscore: 0.0,
            precision: 0.0,
            recall: 0.0,
        });
    }
    let (d_pg, d_gp) =
        rayon::join(|| nearest_squared_distances(pred, gt), || nearest_squared_distances(gt, pred));
    let mean = |d: &[f64]| d.iter().sum::<f64>() / d.len() as f64;
    let tau2 = tau * tau;
    let within = |d: &[f64]| d.iter().filter(|&&x| x <= tau2).count() as f64 / d.len() as f64;
    let (precision, recall) = (within(&d_pg), within(&d_gp));
    let fscore = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Some(SurfaceScores { chamfer: mean(&d_pg) + mean(&d_gp), fscore, precision, recall })
}

/// The posed meshes of every part of `obj` at state `t` (parts without a
/// mesh are left out).
pub fn posed_meshes(obj: &ArticulatedObject, t: usize) -> Vec<(&TriMesh, Isometry)> {
    obj.parts
        .iter()
        .filter_map(|p| {
            let v = p.values.get(t).copied().unwrap_or(0.0);
            p.mesh.as_ref().map(|m| (m, p.world_from_rest(v)))
        })
        .collect()
}

/// Chamfer distance and F-score of the whole posed meshes, averaged over the
/// states `0..states` (FORMATS.md): at each state `points` points are sampled
/// on the prediction and as many on the truth, both with the seed
/// `seed ⊕ state` — so a prediction identical to the truth scores CD 0 and
/// F 1 exactly, not up to sampling noise. `None` when either side has no
/// surface in some state.
pub fn surface_metrics(
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    states: usize,
    points: usize,
    tau: f64,
    seed: u64,
) -> Option<SurfaceScores> {
    if states == 0 {
        return None;
    }
    let per_state: Vec<Option<SurfaceScores>> = (0..states)
        .into_par_iter()
        .map(|t| {
            let s = crate::mix_seed(seed, t as u64);
            let (a, b) = rayon::join(
                || sample_posed_surface(&posed_meshes(pred, t), points, s),
                || sample_posed_surface(&posed_meshes(gt, t), points, s),
            );
            chamfer_and_fscore(&a, &b, tau)
        })
        .collect();
    let all: Option<Vec<SurfaceScores>> = per_state.into_iter().collect();
    let all = all?;
    let n = all.len() as f64;
    let avg = |f: fn(&SurfaceScores) -> f64| all.iter().map(f).sum::<f64>() / n;
    Some(SurfaceScores {
        chamfer: avg(|s| s.chamfer),
        fscore: avg(|s| s.fscore),
        precision: avg(|s| s.precision),
        recall: avg(|s| s.recall),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::{Aabb, Vec3};

    fn brute(pred: &[Point], gt: &[Point], tau: f64) -> (f64, f64) {
        let nn = |from: &[Point], to: &[Point]| -> Vec<f64> {
            from.iter()
                .map(|p| to.iter().map(|q| squared_distance(p, q)).fold(f64::INFINITY, f64::min))
                .collect()
        };
        let (a, b) = (nn(pred, gt), nn(gt, pred));
        let cd = a.iter().sum::<f64>() / a.len() as f64 + b.iter().sum::<f64>() / b.len() as f64;
        let p = a.iter().filter(|d| d.sqrt() <= tau).count() as f64 / a.len() as f64;
        let r = b.iter().filter(|d| d.sqrt() <= tau).count() as f64 / b.len() as f64;
        let f = if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 };
        (cd, f)
    }

    #[test]
    fn chamfer_and_fscore_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Random clouds, and surface samples of boxes (many coplanar points,
        // which stress k-d tree splits).
        let cube = TriMesh::cuboid(
            &Aabb { center: Vec3::new(0.1, 0.0, 0.2), size: Vec3::new(0.8, 0.3, 0.5) },
            [1.0; 3],
        );
        let moved = TriMesh::cuboid(
            &Aabb { center: Vec3::new(0.15, 0.05, 0.2), size: Vec3::new(0.7, 0.3, 0.6) },
            [1.0; 3],
        );
        let cases: Vec<(Vec<Point>, Vec<Point>)> = vec![
            (
                (0..700).map(|_| [rng.random(), rng.random(), rng.random()]).collect(),
                (0..500).map(|_| [rng.random::<f64>() * 1.2, rng.random(), rng.random()]).collect(),
            ),
            (sample_surface(&cube, 1500, 1), sample_surface(&moved, 1200, 2)),
            (vec![[0.0; 3]], vec![[0.3, 0.4, 0.0]]),
        ];
        for (i, (a, b)) in cases.iter().enumerate() {
            for tau in [0.02, 0.1, 0.6] {
                let s = chamfer_and_fscore(a, b, tau).expect("non-empty");
                let (cd, f) = brute(a, b, tau);
                assert!((s.chamfer - cd).abs() < 1e-12 * cd.max(1.0), "case {i}: {s:?} vs {cd}");
                assert!((s.fscore - f).abs() < 1e-12, "case {i} tau {tau}: {} vs {f}", s.fscore);
            }
        }
        // Two single points 0.5 apart: CD = 2·0.25, F = 0 at tau 0.1, 1 at 0.6.
        let s = chamfer_and_fscore(&cases[2].0, &cases[2].1, 0.1).expect("non-empty");
        assert!((s.chamfer - 0.5).abs() < 1e-12 && s.fscore == 0.0);
        assert!(chamfer_and_fscore(&[], &cases[2].1, 0.1).is_none());
    }

    #[test]
    fn samples_are_on_the_surface_uniform_by_area_and_deterministic() {
        let b = Aabb { center: Vec3::zeros(), size: Vec3::new(2.0, 1.0, 0.5) };
        let m = TriMesh::cuboid(&b, [1.0; 3]);
        let pts = sample_surface(&m, 20_000, 9);
        assert_eq!(pts, sample_surface(&m, 20_000, 9));
        assert_ne!(pts, sample_surface(&m, 20_000, 10));
        let h = [1.0, 0.5, 0.25];
        let mut on_face = [0usize; 3];
        for p in &pts {
            // On the surface: inside the box, and on one face.
            assert!((0..3).all(|k| p[k].abs() <= h[k] + 1e-9));
            let k = (0..3).find(|&k| (p[k].abs() - h[k]).abs() < 1e-9).expect("on a face");
            on_face[k] += 1;
        }
        // Face pairs have areas 2·(1·0.5), 2·(2·0.5), 2·(2·1) of 7 in total.
        let expect = [1.0 / 7.0, 2.0 / 7.0, 4.0 / 7.0];
        for k in 0..3 {
            let share = on_face[k] as f64 / pts.len() as f64;
            assert!((share - expect[k]).abs() < 0.015, "axis {k}: {share} vs {}", expect[k]);
        }
        assert!(sample_surface(&TriMesh::default(), 10, 0).is_empty());
    }
}
