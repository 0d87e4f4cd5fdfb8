//! Extraction cost on analytic fields in the unit box: a sphere (r = 0.4)
//! and a box with rounded edges (half sizes 0.4 × 0.3 × 0.15, radius 0.03),
//! full grid against coarse-to-fine, at 96 cells (and 192, 256 for
//! coarse-to-fine scaling): field queries and calls, wall time (median),
//! of which in the field closure; then clean-up, colouring and baking.
//! Run with `cargo bench -p art-mesh` (`-- --quick` for fewer repetitions).

use art_core::{Aabb, Vec3};
use art_mesh::{
    bake_texture, clean_mesh, colorize, marching_cubes, CleanOptions, MarchingCubesOptions,
};
use std::hint::black_box;
use std::time::{Duration, Instant};

type Sdf = fn(&[f32; 3]) -> f32;

fn sphere(p: &[f32; 3]) -> f32 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.4
}

fn rounded_box(p: &[f32; 3]) -> f32 {
    let (half, r) = ([0.4f32, 0.3, 0.15], 0.03f32);
    let q: [f32; 3] = std::array::from_fn(|k| p[k].abs() - (half[k] - r));
    let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f32>().sqrt();
    outside + q[0].max(q[1]).max(q[2]).min(0.0) - r
}

struct Run {
    queries: usize,
    calls: usize,
    triangles: usize,
    total: Duration,
    field: Duration,
}

fn run(sdf: Sdf, opts: &MarchingCubesOptions, reps: usize) -> Run {
    let aabb = Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) };
    let mut samples = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let mut in_field = Duration::ZERO;
        let mut f = |pts: &[[f32; 3]]| -> Vec<f32> {
            let t = Instant::now();
            let v: Vec<f32> = pts.iter().map(sdf).collect();
            in_field += t.elapsed();
            v
        };
        let t = Instant::now();
        let (m, stats) = marching_cubes(&mut f, &aabb, opts).expect("mc");
        let total = t.elapsed();
        samples.push((total, in_field));
        last = Some((m.triangles.len(), stats));
        black_box(m);
    }
    samples.sort();
    let (total, field) = samples[samples.len() / 2];
    let (triangles, stats) = last.expect("at least one repetition");
    Run { queries: stats.queries, calls: stats.field_calls, triangles, total, field }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let reps = if quick { 3 } else { 9 };
    println!(
        "{:<13} {:>5} {:<16} {:>10} {:>7} {:>6} {:>9} {:>10} {:>9} {:>9}",
        "field",
        "cells",
        "mode",
        "queries",
        "% full",
        "calls",
        "triangles",
        "total ms",
        "field ms",
        "mesh ms"
    );
    let fields: [(&str, Sdf); 2] = [("sphere", sphere), ("rounded box", rounded_box)];
    for (name, sdf) in fields {
        let mut full_queries = 0;
        for (cells, mode) in [
            (96, "full grid"),
            (96, "coarse-to-fine"),
            (192, "coarse-to-fine"),
            (256, "coarse-to-fine"),
        ] {
            let full = mode == "full grid";
            let opts = MarchingCubesOptions {
                coarse_step: if full { 1 } else { 8 },
                ..MarchingCubesOptions::with_cells(cells)
            };
            let r = run(sdf, &opts, if cells > 96 { reps.min(3) } else { reps });
            if full {
                full_queries = r.queries;
            }
            let pct = 100.0 * r.queries as f64 / ((cells + 1) as f64).powi(3);
            println!(
                "{:<13} {:>5} {:<16} {:>10} {:>6.1}% {:>6} {:>9} {:>10.2} {:>9.2} {:>9.2}",
                name,
                cells,
                mode,
                r.queries,
                pct,
                r.calls,
                r.triangles,
                ms(r.total),
                ms(r.field),
                ms(r.total.saturating_sub(r.field))
            );
        }
        debug_assert!(full_queries > 0);
    }

    // Post-processing on the 96-cell sphere.
    let aabb = Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) };
    let mut f = |pts: &[[f32; 3]]| -> Vec<f32> { pts.iter().map(sphere).collect() };
    let (mesh, _) = marching_cubes(&mut f, &aabb, &MarchingCubesOptions::default()).expect("mc");
    let time = |label: &str, mut op: Box<dyn FnMut()>| {
        let mut t: Vec<Duration> = (0..reps)
            .map(|_| {
                let s = Instant::now();
                op();
                s.elapsed()
            })
            .collect();
        t.sort();
        println!("{label:<44} {:>8.2} ms", ms(t[t.len() / 2]));
    };
    let m0 = mesh.clone();
    time(
        &format!("clean_mesh ({} triangles)", mesh.triangles.len()),
        Box::new(move || {
            let mut m = m0.clone();
            black_box(clean_mesh(&mut m, &CleanOptions::default()));
        }),
    );
    let mut colored = mesh.clone();
    let mut color = |pts: &[[f32; 3]]| -> Vec<[f32; 3]> {
        pts.iter().map(|p| [p[0] + 0.5, p[1] + 0.5, p[2] + 0.5]).collect()
    };
    colorize(&mut colored, &mut color).expect("colorize");
    let m1 = mesh.clone();
    time(
        "colorize",
        Box::new(move || {
            let mut m = m1.clone();
            let mut c = |pts: &[[f32; 3]]| -> Vec<[f32; 3]> {
                pts.iter().map(|p| [p[0] + 0.5, p[1] + 0.5, p[2] + 0.5]).collect()
            };
            colorize(&mut m, &mut c).expect("colorize");
            black_box(m);
        }),
    );
    let baked = bake_texture(&colored, 2048);
    let size = baked.texture.as_ref().map_or(0, |t| t.width);
    time(
        &format!("bake_texture (requested 2048², got {size}²)"),
        Box::new(move || {
            black_box(bake_texture(&colored, 2048));
        }),
    );
}
