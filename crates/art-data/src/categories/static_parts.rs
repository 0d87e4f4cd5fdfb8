//! Static multi-part objects for pre-training: random assemblies of 2–8
//! primitive or composite parts (boxes, cylinders, cones, spheres, tables),
//! each part touching an earlier one, none overlapping, no joints. The paper
//! pre-trains on 130k licensed static part-decomposed assets; these stand in.

use super::{builder, RawObject, RawPart};
use crate::materials::Surface;
use crate::shapes::{lathe, PartBuilder};
use art_core::{Aabb, Vec3};
use rand::Rng;

fn primitive(rng: &mut impl Rng, b: &mut PartBuilder, size: Vec3) {
    let centre = Vec3::new(0.0, 0.0, -0.5 * size.z);
    let r = 0.5 * size.x.min(size.y);
    match rng.random_range(0..5) {
        0 => b.textured_box(&Aabb { center: Vec3::zeros(), size }, [1.0; 3]),
        1 => b.textured_mesh(
            lathe(&[(0.0, 0.0), (r, 0.0), (r, size.z), (0.0, size.z)], 24, centre),
            [1.0; 3],
        ),
        2 => {
            let top = r * rng.random_range(0.0..0.6);
            b.textured_mesh(
                lathe(&[(0.0, 0.0), (r, 0.0), (top, size.z), (0.0, size.z)], 24, centre),
                [1.0; 3],
            )
        }
        3 => {
            let n = 10;
            let prof: Vec<(f64, f64)> = (0..=n)
                .map(|i| {
                    let a =
                        -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / n as f64;
                    (r * a.cos().max(0.0), 0.5 * size.z * (1.0 + a.sin()))
                })
                .collect();
            b.textured_mesh(lathe(&prof, 24, centre), [1.0; 3])
        }
        _ => {
            // A small table: a top and four legs.
            let t = 0.12 * size.z;
            let (lo, hi) = (-0.5 * size, 0.5 * size);
            b.textured_box(&Aabb::from_min_max(Vec3::new(lo.x, lo.y, hi.z - t), hi), [1.0; 3]);
            let l = 0.12 * size.x.min(size.y);
            for (sx, sy) in [(lo.x, lo.y), (hi.x - l, lo.y), (lo.x, hi.y - l), (hi.x - l, hi.y - l)]
            {
                b.textured_box(
                    &Aabb::from_min_max(
                        Vec3::new(sx, sy, lo.z),
                        Vec3::new(sx + l, sy + l, hi.z - t + 0.001),
                    ),
                    [0.9; 3],
                );
            }
        }
    }
}

/// A random assembly of 2–8 parts.
pub(crate) fn assembly(rng: &mut impl Rng) -> RawObject {
    let count = rng.random_range(2..=8);
    let mut boxes: Vec<Aabb> = vec![];
    let mut parts = vec![];
    let mut tries = 0;
    while boxes.len() < count && tries < 200 {
        tries += 1;
        let size = Vec3::new(
            rng.random_range(0.1..0.6),
            rng.random_range(0.1..0.6),
            rng.random_range(0.1..0.6),
        );
        let center = if boxes.is_empty() {
            Vec3::new(0.0, 0.0, 0.5 * size.z)
        } else {
            // Attach to a face of an earlier part: on top, or at a side, on the ground.
            let anchor = boxes[rng.random_range(0..boxes.len())];
            let side = rng.random_range(0..5);
            let jitter =
                |rng: &mut dyn rand::RngCore, half: f64| (rng.random::<f64>() - 0.5) * half;
            match side {
                0 => Vec3::new(
                    anchor.center.x + jitter(rng, anchor.size.x),
                    anchor.center.y + jitter(rng, anchor.size.y),
                    anchor.max().z + 0.5 * size.z + 0.002,
                ),
                1 | 2 => {
                    let s = if side == 1 { -1.0 } else { 1.0 };
                    Vec3::new(
                        anchor.center.x + s * (0.5 * anchor.size.x + 0.5 * size.x + 0.002),
                        anchor.center.y + jitter(rng, anchor.size.y),
                        0.5 * size.z,
                    )
                }
                _ => {
                    let s = if side == 3 { -1.0 } else { 1.0 };
                    Vec3::new(
                        anchor.center.x + jitter(rng, anchor.size.x),
                        anchor.center.y + s * (0.5 * anchor.size.y + 0.5 * size.y + 0.002),
                        0.5 * size.z,
                    )
                }
            }
        };
        let candidate = Aabb { center, size };
        if boxes.iter().any(|b| b.intersection_volume(&candidate) > 0.0) {
            continue;
        }
        let mut b = builder(rng, Surface::Any, 0.4);
        primitive(rng, &mut b, size);
        let mesh = b.finish().scaled_translated(1.0, center);
        let name =
            if boxes.is_empty() { "base".to_string() } else { format!("piece_{}", boxes.len()) };
        boxes.push(candidate);
        parts.push(RawPart { name, mesh, joint: None });
    }
    RawObject { parts, requires: vec![] }
}
