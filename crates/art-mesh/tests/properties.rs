//! Property tests: coarse-to-fine never cracks the surface, whatever the
//! field, and reproduces the full grid exactly for distance fields.

use art_core::{Aabb, Vec3};
use art_mesh::{edge_report, marching_cubes, MarchingCubesOptions};
use proptest::prelude::*;
use std::collections::HashSet;

type Wave = ([f32; 3], f32, f32);

/// `c + Σ a · sin(w · p + φ)`: wiggly, not a distance, many components.
fn waves(c: f32, waves: Vec<Wave>) -> impl FnMut(&[[f32; 3]]) -> Vec<f32> {
    move |pts| {
        pts.iter()
            .map(|p| {
                c + waves
                    .iter()
                    .map(|(w, a, phi)| a * (w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + phi).sin())
                    .sum::<f32>()
            })
            .collect()
    }
}

fn wave() -> impl Strategy<Value = Wave> {
    (prop::array::uniform3(-25.0f32..25.0), 0.2f32..1.0, 0.0f32..6.3)
}

fn triangle_set(m: &art_core::TriMesh) -> HashSet<[[u32; 3]; 3]> {
    m.triangles.iter().map(|t| t.map(|i| m.positions[i as usize].map(f32::to_bits))).collect()
}

fn box_strategy() -> impl Strategy<Value = Aabb> {
    (prop::array::uniform3(-1.0f64..1.0), prop::array::uniform3(0.3f64..1.5))
        .prop_map(|(c, s)| Aabb { center: Vec3::from(c), size: Vec3::from(s) })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    /// Closed at the box, the mesh is watertight and consistently oriented
    /// for any field, and it is a subset of the full-grid mesh.
    #[test]
    fn coarse_to_fine_never_cracks(
        c in -0.5f32..0.5,
        ws in prop::collection::vec(wave(), 1..4),
        aabb in box_strategy(),
        cells in 6usize..40,
        step in prop::sample::select(vec![2usize, 4, 8, 16]),
        margin in prop::sample::select(vec![0.0f32, 0.5]),
        dilate in any::<bool>(),
    ) {
        let mut f = waves(c, ws);
        let opts = MarchingCubesOptions { cells, coarse_step: step, margin, dilate, ..Default::default() };
        let (m, stats) = marching_cubes(&mut f, &aabb, &opts).expect("mc");
        let r = edge_report(&m);
        prop_assert!(r.is_closed_oriented(), "{:?} {:?}", r, stats);
        let full = MarchingCubesOptions { coarse_step: 1, ..opts };
        let (mf, sf) = marching_cubes(&mut f, &aabb, &full).expect("full");
        prop_assert!(edge_report(&mf).is_closed_oriented());
        prop_assert!(stats.queries <= sf.queries);
        let (part, all) = (triangle_set(&m), triangle_set(&mf));
        prop_assert_eq!(part.len(), m.triangles.len());
        prop_assert!(part.is_subset(&all));
    }

    /// For a union of spheres (distances, underestimated inside), the
    /// coarse-to-fine mesh is the full-grid mesh, closed or not at the box.
    #[test]
    fn coarse_to_fine_is_exact_for_distance_fields(
        spheres in prop::collection::vec((prop::array::uniform3(-0.6f32..0.6), 0.02f32..0.5), 1..4),
        cells in 8usize..48,
        step in prop::sample::select(vec![2usize, 4, 8, 16]),
        close_boundary in any::<bool>(),
    ) {
        let mut f = move |pts: &[[f32; 3]]| -> Vec<f32> {
            pts.iter()
                .map(|p| {
                    spheres
                        .iter()
                        .map(|(c, r)| {
                            ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
                        })
                        .fold(f32::INFINITY, f32::min)
                })
                .collect()
        };
        let aabb = Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.2) };
        let opts = MarchingCubesOptions { cells, coarse_step: step, close_boundary, ..Default::default() };
        let (m, _) = marching_cubes(&mut f, &aabb, &opts).expect("mc");
        let (mf, _) = marching_cubes(&mut f, &aabb, &MarchingCubesOptions { coarse_step: 1, ..opts }).expect("full");
        prop_assert_eq!(&m.positions, &mf.positions);
        prop_assert_eq!(&m.triangles, &mf.triangles);
        let r = edge_report(&m);
        if close_boundary {
            prop_assert!(r.is_closed_oriented(), "{:?}", r);
        } else {
            // Open only where the surface leaves the lattice.
            prop_assert_eq!(r.inconsistent_edges, 0);
            prop_assert_eq!(r.non_manifold_edges, 0);
        }
    }
}

/// The crack check is what closes the surface when the margin rules out
/// blocks the surface passes through.
#[test]
fn crack_check_floods_along_the_surface() {
    // A bumpy sheet: with margin 0 only blocks whose corners straddle it
    // are refined at first; the bumps poke into others, which the flood
    // picks up.
    let mut f = |pts: &[[f32; 3]]| -> Vec<f32> {
        pts.iter()
            .map(|p| p[2] - 0.013 - 0.06 * (20.0 * p[0]).sin() * (20.0 * p[1]).sin())
            .collect()
    };
    let aabb = Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) };
    let opts = MarchingCubesOptions { cells: 64, margin: 0.0, ..Default::default() };
    let (m, stats) = marching_cubes(&mut f, &aabb, &opts).expect("mc");
    assert!(edge_report(&m).is_closed_oriented());
    let (mf, _) = marching_cubes(&mut f, &aabb, &MarchingCubesOptions { coarse_step: 1, ..opts })
        .expect("full");
    assert_eq!(m.triangles, mf.triangles);
    assert!(stats.flood_rounds > 0, "{stats:?}");
}
