//! Extraction on analytic fields: accuracy, watertightness, orientation,
//! topology, coarse-to-fine against the full grid, clean-up, baking.

use art_core::{Aabb, TriMesh, Vec3};
use art_mesh::{
    bake_texture, box_mesh, clean_mesh, colorize, edge_report, extract_mesh, is_degenerate,
    marching_cubes, CleanOptions, ComponentMeasure, MarchingCubesOptions,
};
use std::f64::consts::PI;

fn unit_box() -> Aabb {
    Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) }
}

fn len(p: &[f32; 3], c: [f32; 3]) -> f32 {
    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt()
}

/// Union of spheres (centre, radius).
fn spheres(s: Vec<([f32; 3], f32)>) -> impl FnMut(&[[f32; 3]]) -> Vec<f32> {
    move |pts| {
        pts.iter()
            .map(|p| s.iter().map(|(c, r)| len(p, *c) - r).fold(f32::INFINITY, f32::min))
            .collect()
    }
}

fn full(opts: MarchingCubesOptions) -> MarchingCubesOptions {
    MarchingCubesOptions { coarse_step: 1, ..opts }
}

#[test]
fn sphere_area_volume_watertight_and_coarse_to_fine_matches_full_grid() {
    let r = 0.4f64;
    let opts = MarchingCubesOptions::with_cells(128);
    let mut f = spheres(vec![([0.0; 3], r as f32)]);
    let (m, stats) = marching_cubes(&mut f, &unit_box(), &opts).expect("mc");
    let (area, vol) = (4.0 * PI * r * r, 4.0 / 3.0 * PI * r.powi(3));
    let (ea, ev) = ((m.area() - area) / area, (m.signed_volume() - vol) / vol);
    println!(
        "sphere 128: {} tris, area err {:+.4}%, volume err {:+.4}%",
        m.triangles.len(),
        100.0 * ea,
        100.0 * ev
    );
    assert!(ea.abs() < 0.01 && ev.abs() < 0.01);
    assert!(m.signed_volume() > 0.0);
    let report = edge_report(&m);
    assert!(report.is_closed_oriented(), "{report:?}");
    assert_eq!(report.euler_characteristic(), 2);
    // Vertices lie on the sphere (linear interpolation of a distance).
    let h = stats.spacing as f32;
    for p in &m.positions {
        assert!((len(p, [0.0; 3]) - r as f32).abs() < 0.05 * h);
    }
    // Outward normals.
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| m.vertex(i as usize));
        assert!((b - a).cross(&(c - a)).dot(&((a + b + c) / 3.0)) > 0.0);
    }

    let (mf, sf) = marching_cubes(&mut f, &unit_box(), &full(opts)).expect("full");
    assert_eq!(sf.queries, 129usize.pow(3));
    assert_eq!(stats.full_grid_queries, sf.queries);
    assert_eq!(m.positions, mf.positions);
    assert_eq!(m.triangles, mf.triangles);
    println!(
        "coarse-to-fine: {} queries in {} calls vs {} full ({:.1}%), {}/{} blocks, {} flood rounds",
        stats.queries,
        stats.field_calls,
        sf.queries,
        100.0 * stats.queries as f64 / sf.queries as f64,
        stats.active_blocks,
        stats.blocks,
        stats.flood_rounds
    );
    assert!(stats.queries * 5 < sf.queries);
    // More cautious settings query more and give the same mesh.
    let cautious = MarchingCubesOptions { dilate: true, margin: 1.0, coarse_step: 4, ..opts };
    let (mc, sc) = marching_cubes(&mut f, &unit_box(), &cautious).expect("cautious");
    println!(
        "step 4, margin 1, dilated: {} queries ({:.1}%)",
        sc.queries,
        100.0 * sc.queries as f64 / sf.queries as f64
    );
    assert_eq!(mc.triangles, mf.triangles);
    assert_eq!(mc.positions, mf.positions);
    assert!(sc.queries > stats.queries);
}

#[test]
fn torus_is_one_closed_genus_one_surface() {
    let (big, small) = (0.3f32, 0.1f32);
    let mut f = |pts: &[[f32; 3]]| -> Vec<f32> {
        pts.iter().map(|p| ((p[0].hypot(p[1]) - big).hypot(p[2])) - small).collect()
    };
    let (m, _) = marching_cubes(&mut f, &unit_box(), &MarchingCubesOptions::default()).expect("mc");
    let r = edge_report(&m);
    assert!(r.is_closed_oriented(), "{r:?}");
    assert_eq!(r.euler_characteristic(), 0);
    let vol = 2.0 * PI * PI * big as f64 * (small as f64).powi(2);
    assert!((m.signed_volume() - vol).abs() / vol < 0.02, "{} vs {vol}", m.signed_volume());
}

#[test]
fn small_components_are_removed() {
    let s = vec![([-0.25, 0.0, 0.0], 0.18), ([0.25, 0.0, 0.0], 0.18), ([0.0, 0.35, 0.35], 0.03)];
    let mut f = spheres(s);
    let (raw, _) =
        marching_cubes(&mut f, &unit_box(), &MarchingCubesOptions::default()).expect("mc");
    assert_eq!(art_mesh::triangle_components(&raw).1, 3);
    let r = edge_report(&raw);
    assert!(r.is_closed_oriented());
    assert_eq!(r.euler_characteristic(), 6);
    for measure in [ComponentMeasure::Area, ComponentMeasure::Triangles] {
        let mut m = raw.clone();
        let report = clean_mesh(&mut m, &CleanOptions { min_component_fraction: 0.05, measure });
        assert_eq!(report.removed_components, 1, "{measure:?}");
        assert_eq!(report.components, 2);
        assert!(report.unused_vertices > 0);
        let r = edge_report(&m);
        assert!(r.is_closed_oriented());
        assert_eq!(r.euler_characteristic(), 4);
        assert!(m.positions.iter().all(|p| p[1] < 0.3));
    }
    // The pipeline does the same.
    let ex = extract_mesh(
        &mut f,
        &unit_box(),
        &MarchingCubesOptions::default(),
        &CleanOptions::default(),
    )
    .expect("extract");
    assert_eq!(ex.clean.components, 2);
    assert!(!is_degenerate(&ex.mesh));
}

/// A box-shaped part filling its own (tight) box: the faces lie on the box,
/// where the field is 0. Closing at the boundary makes it a closed solid of
/// the box's volume.
#[test]
fn part_touching_its_box_is_closed_at_the_boundary() {
    let b = Aabb { center: Vec3::new(0.1, -0.2, 0.3), size: Vec3::new(0.8, 0.5, 0.04) };
    let (c, half) = (b.center.map(|v| v as f32), (b.size * 0.5).map(|v| v as f32));
    let mut f = |pts: &[[f32; 3]]| -> Vec<f32> {
        pts.iter()
            .map(|p| {
                let q: [f32; 3] = std::array::from_fn(|k| (p[k] - c[k]).abs() - half[k]);
                let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f32>().sqrt();
                outside + q[0].max(q[1]).max(q[2]).min(0.0)
            })
            .collect()
    };
    let (m, stats) = marching_cubes(&mut f, &b, &MarchingCubesOptions::default()).expect("mc");
    assert_eq!(stats.grid[2], 5);
    let r = edge_report(&m);
    assert!(r.is_closed_oriented(), "{r:?}");
    assert_eq!(r.euler_characteristic(), 2);
    // Marching cubes bevels the box's edges (by about a cell): 1% here.
    let rel = (m.signed_volume() - b.volume()).abs() / b.volume();
    assert!(rel < 0.02, "volume {} vs {}", m.signed_volume(), b.volume());
    let mb = m.aabb().expect("aabb");
    assert!((mb.size - b.size).abs().max() < 1e-3 && (mb.center - b.center).norm() < 1e-4);
    assert!(!is_degenerate(&m));
}

#[test]
fn empty_field_gives_degenerate_mesh_and_box_fallback() {
    let mut f = |pts: &[[f32; 3]]| vec![1.0; pts.len()];
    let (m, stats) =
        marching_cubes(&mut f, &unit_box(), &MarchingCubesOptions::default()).expect("mc");
    assert!(m.triangles.is_empty());
    assert!(is_degenerate(&m));
    // Far from 0 everywhere: only the coarse lattice is queried.
    assert_eq!(stats.queries, 13usize.pow(3));
    assert_eq!(stats.levels, 3);
    assert_eq!(stats.active_blocks, 0);
    let fallback = box_mesh(&unit_box());
    assert!(!is_degenerate(&fallback) && edge_report(&fallback).is_closed_oriented());
    // A flat quad.
    let quad = TriMesh {
        positions: vec![[0.0, 0.0, 0.2], [1.0, 0.0, 0.2], [1.0, 1.0, 0.2], [0.0, 1.0, 0.2]],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    };
    assert!(is_degenerate(&quad));
}

#[test]
fn baked_texture_reproduces_vertex_colours() {
    let mut f = spheres(vec![([0.0; 3], 0.4)]);
    let (mut m, _) =
        marching_cubes(&mut f, &unit_box(), &MarchingCubesOptions::with_cells(32)).expect("mc");
    let mut color = |pts: &[[f32; 3]]| -> Vec<[f32; 3]> {
        pts.iter()
            .map(|p| [p[0] + 0.5, (3.0 * p[1]).sin() * 0.5 + 0.5, p[2] * p[2] * 4.0])
            .collect()
    };
    colorize(&mut m, &mut color).expect("colorize");
    let baked = bake_texture(&m, 256);
    let tex = baked.texture.as_ref().expect("texture");
    assert!(tex.width >= 256 && tex.width == tex.height);
    let uvs = baked.uvs.as_ref().expect("uvs");
    assert_eq!(baked.positions.len(), 3 * m.triangles.len());
    assert!(baked.colors.is_none());
    assert!((baked.area() - m.area()).abs() < 1e-9 * m.area().max(1.0));
    assert!((baked.signed_volume() - m.signed_volume()).abs() < 1e-6);
    let colors = m.colors.as_ref().expect("colors");
    let mut worst = 0.0f32;
    for (src, dst) in m.triangles.iter().zip(&baked.triangles) {
        // At the centroid and near each corner (bilinear lookups at the
        // triangle's edges).
        for c in 0..4 {
            let w: [f32; 3] = std::array::from_fn(|j| match c {
                3 => 1.0 / 3.0,
                _ if j == c => 0.9,
                _ => 0.05,
            });
            let uv = [0, 1].map(|k| (0..3).map(|j| w[j] * uvs[dst[j] as usize][k]).sum::<f32>());
            let got = tex.sample(uv[0], uv[1]);
            for k in 0..3 {
                let want: f32 = (0..3).map(|j| w[j] * colors[src[j] as usize][k]).sum();
                worst = worst.max((got[k] - want).abs());
            }
        }
    }
    println!(
        "bake: {} triangles, {}² texture, worst error {:.4} ({:.2}/255)",
        m.triangles.len(),
        tex.width,
        worst,
        worst * 255.0
    );
    assert!(worst <= 2.0 / 255.0, "worst {worst}");
}

#[test]
fn batches_respect_the_batch_size() {
    let mut calls = Vec::new();
    let mut f = |pts: &[[f32; 3]]| -> Vec<f32> {
        calls.push(pts.len());
        pts.iter().map(|p| len(p, [0.0; 3]) - 0.3).collect()
    };
    let opts = MarchingCubesOptions { batch_size: 1000, ..MarchingCubesOptions::with_cells(48) };
    let (_, stats) = marching_cubes(&mut f, &unit_box(), &opts).expect("mc");
    assert!(calls.iter().all(|&n| n <= 1000 && n > 0));
    assert_eq!(calls.iter().sum::<usize>(), stats.queries);
    assert_eq!(calls.len(), stats.field_calls);
}

/// A baked part survives the OBJ/MTL/PNG writer and reader with its colours.
#[test]
fn baked_mesh_round_trips_through_obj() {
    let mut f = spheres(vec![([0.1, 0.0, 0.0], 0.3)]);
    let ex = extract_mesh(
        &mut f,
        &unit_box(),
        &MarchingCubesOptions::with_cells(24),
        &CleanOptions::default(),
    )
    .expect("extract");
    let mut m = ex.mesh;
    colorize(&mut m, &mut |pts: &[[f32; 3]]| {
        pts.iter().map(|p| [p[0] + 0.5, 0.25, 1.0 - (p[2] + 0.5)]).collect()
    })
    .expect("colorize");
    let baked = bake_texture(&m, 512);
    let dir = tempfile::tempdir().expect("tempdir");
    art_core::formats::obj::write_obj(&baked, dir.path(), "part_0").expect("write");
    let back = art_core::formats::obj::read_obj(&dir.path().join("part_0.obj")).expect("read");
    let (tex, uvs) = (back.texture.as_ref().expect("texture"), back.uvs.as_ref().expect("uvs"));
    assert_eq!(tex.width, baked.texture.as_ref().map_or(0, |t| t.width));
    assert_eq!(back.triangles.len(), m.triangles.len());
    assert!((back.signed_volume() - m.signed_volume()).abs() < 1e-5);
    let colors = m.colors.as_ref().expect("colors");
    for (src, dst) in m.triangles.iter().zip(&back.triangles) {
        let uv = [0, 1].map(|k| dst.iter().map(|&i| uvs[i as usize][k]).sum::<f32>() / 3.0);
        let got = tex.sample(uv[0], uv[1]);
        for k in 0..3 {
            let want = src.iter().map(|&i| colors[i as usize][k]).sum::<f32>() / 3.0;
            assert!((got[k] - want).abs() <= 2.0 / 255.0, "{got:?} vs {want}");
        }
    }
}

#[test]
fn colorize_checks_the_colour_count() {
    let mut m = box_mesh(&unit_box());
    let r = colorize(&mut m, &mut |pts: &[[f32; 3]]| vec![[0.5; 3]; pts.len() + 1]);
    assert!(r.is_err());
    colorize(&mut m, &mut |pts: &[[f32; 3]]| vec![[f32::NAN, 2.0, 0.5]; pts.len()]).expect("ok");
    assert_eq!(m.colors.as_ref().map(|c| c[0]), Some([0.0, 1.0, 0.5]));
}
