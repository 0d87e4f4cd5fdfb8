//! Small objects: the laptop (lid hinged at the back) and the bucket
//! (handle hinged on the rim).

use super::{aabb, builder, glass_color, hinge, pick, RawObject};
use crate::materials::Surface;
use crate::shapes::{bar_between, lathe};
use art_core::Vec3;
use rand::Rng;
use std::f64::consts::PI;

/// Laptop: a base with keyboard and touchpad, a lid with a screen, hinged
/// along the back edge; closed, the lid lies on the base.
pub(crate) fn laptop(rng: &mut impl Rng) -> RawObject {
    let (w, d) = (rng.random_range(0.28..0.4), rng.random_range(0.2..0.28));
    let (tb, tl) = (rng.random_range(0.012..0.025), rng.random_range(0.006..0.012));
    let surface = pick(rng, &[Surface::Metal, Surface::Plastic]);
    let mut base = builder(rng, surface, 0.4);
    base.textured_box(&aabb([-0.5 * w, -0.5 * d, 0.0], [0.5 * w, 0.5 * d, tb]), [1.0; 3]);
    let key = glass_color(rng);
    base.flat_box(
        &aabb([-0.42 * w, -0.05 * d, tb - 0.002], [0.42 * w, 0.42 * d, tb + 0.0004]),
        key,
    );
    base.flat_box(
        &aabb([-0.12 * w, -0.45 * d, tb - 0.002], [0.12 * w, -0.15 * d, tb + 0.0004]),
        key.map(|c| c * 2.0),
    );
    let mut lid = builder(rng, surface, 0.4);
    let gap = 0.002;
    let lid_box = aabb([-0.5 * w, -0.5 * d, tb + gap], [0.5 * w, 0.5 * d, tb + gap + tl]);
    lid.textured_box(
        &aabb([-0.5 * w, -0.5 * d, tb + gap + 0.3 * tl], [0.5 * w, 0.5 * d, tb + gap + tl]),
        [1.0; 3],
    );
    lid.flat_box(
        &aabb([-0.5 * w, -0.5 * d, tb + gap], [0.5 * w, 0.5 * d, tb + gap + 0.3 * tl]),
        [0.05; 3],
    );
    let max = rng.random_range(0.55..0.68) * PI;
    let joint = hinge(lid_box.center, Vec3::new(0.0, 0.5 * d, tb + gap), Vec3::x(), Vec3::z(), max);
    RawObject::pair("base", base.finish(), "lid", lid.finish(), joint)
}

/// Bucket: a tapered open body of revolution with a rim, and a semicircular
/// handle hinged at two lugs; closed, the handle lies folded to the front.
pub(crate) fn bucket(rng: &mut impl Rng) -> RawObject {
    let rb = rng.random_range(0.1..0.15);
    let rt = rb * rng.random_range(1.1..1.35);
    let h = rng.random_range(0.2..0.35);
    let t = 0.008;
    let surface = pick(rng, &[Surface::Metal, Surface::Plastic, Surface::Plastic]);
    let mut base = builder(rng, surface, 0.5);
    // Counter-clockwise in (r, z): out along the bottom, up the outside to a
    // small rolled rim, over it, down the inside, back to the axis.
    let profile = [
        (0.0, 0.0),
        (rb, 0.0),
        (rt + 0.006, h - 0.012),
        (rt + 0.006, h),
        (rt, h),
        (rt - t, h - 0.006),
        (rb - t, t),
        (0.0, t),
    ];
    base.textured_mesh(lathe(&profile, 32, Vec3::zeros()), [1.0; 3]);
    let zh = h - 0.03;
    let r_handle = rt + 0.014;
    for s in [-1.0, 1.0] {
        base.flat_box(
            &aabb(
                [s * (rt + 0.004) - 0.006, -0.012, zh - 0.012],
                [s * (rt + 0.004) + 0.006, 0.012, zh + 0.012],
            ),
            [0.3; 3],
        );
    }
    let mut hb = builder(rng, Surface::Metal, 0.5);
    let color = pick(rng, &[[0.2f32, 0.2, 0.2], [0.7, 0.7, 0.72], [0.6, 0.15, 0.1]]);
    let n = 14;
    let pts: Vec<Vec3> = (0..=n)
        .map(|i| {
            let a = PI * i as f64 / n as f64;
            Vec3::new(r_handle * a.cos(), -r_handle * a.sin(), zh)
        })
        .collect();
    for seg in pts.windows(2) {
        hb.flat_mesh(bar_between(seg[0], seg[1], 0.007), color);
    }
    let max = rng.random_range(0.5..0.9) * PI;
    let apex = Vec3::new(0.0, -r_handle, zh);
    let joint = hinge(apex, Vec3::new(0.0, 0.0, zh), Vec3::x(), Vec3::z(), max);
    RawObject::pair("base", base.finish(), "handle", hb.finish(), joint)
}
