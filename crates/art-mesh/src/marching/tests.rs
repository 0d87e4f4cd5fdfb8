//! Unit tests of [`super`]: the grid, field errors, and a hand-checked case.

use super::*;

#[test]
fn grid_covers_the_box_with_cubic_cells() {
    let b = Aabb { center: Vec3::new(1.0, 2.0, 3.0), size: Vec3::new(2.0, 0.5, 0.01) };
    let g = Grid::new(&b, 40).expect("grid");
    assert_eq!(g.cells, [40, 10, 2]);
    assert!((g.spacing - 0.05).abs() < 1e-12);
    let a = g.aabb();
    assert!((a.center - b.center).norm() < 1e-12);
    for k in 0..3 {
        assert!(a.size[k] >= b.size[k] - 1e-12);
        assert!(a.size[k] < b.size[k] + 2.0 * g.spacing);
    }
    assert!(Grid::new(&b, 1).is_err());
    let flat = Aabb { center: Vec3::zeros(), size: Vec3::zeros() };
    assert!(Grid::new(&flat, 8).is_err());
    let nan = Aabb { center: Vec3::new(f64::NAN, 0.0, 0.0), size: Vec3::repeat(1.0) };
    assert!(Grid::new(&nan, 8).is_err());
}

#[test]
fn wrong_field_length_is_an_error() {
    let b = Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) };
    let mut f = |p: &[[f32; 3]]| vec![0.0; p.len() / 2];
    let r = marching_cubes(&mut f, &b, &MarchingCubesOptions::with_cells(8));
    assert!(matches!(r, Err(MeshError::FieldLength { .. })));
}

#[test]
fn one_inside_point_gives_an_outward_octahedron() {
    // A single negative lattice point (the centre of a 2×2×2 grid).
    let b = Aabb { center: Vec3::zeros(), size: Vec3::repeat(2.0) };
    let mut f = |p: &[[f32; 3]]| {
        p.iter().map(|q| if q.iter().all(|v| v.abs() < 1e-6) { -1.0 } else { 1.0 }).collect()
    };
    let opts = MarchingCubesOptions { coarse_step: 1, ..MarchingCubesOptions::with_cells(2) };
    let (m, stats) = marching_cubes(&mut f, &b, &opts).expect("mc");
    assert_eq!(stats.queries, 27);
    assert_eq!(m.positions.len(), 6);
    assert_eq!(m.triangles.len(), 8);
    // Crossings halfway along each edge from the centre.
    let expected = 4.0 / 3.0 * 0.5f64.powi(3);
    assert!((m.signed_volume() - expected).abs() < 1e-6, "{}", m.signed_volume());
}
