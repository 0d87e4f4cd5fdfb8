//! Fixtures and controls: the casement window (one sash hinged on its side,
//! a pair hinged on their outer edges, or one top-hung sash, all opening
//! outwards), the faucet (a spout on a deck plate with one lifting lever, or
//! two turning handles and sometimes a swivelling spout) and the control box
//! (push buttons, sliders, rotary knobs and toggle levers on the front of a
//! box). Real proportions in metres; `build_object` normalises them.

use super::household::{disc, facing_front};
use super::{aabb, builder, glass_color, hinge, pick, slide, RawObject, RawPart};
use crate::materials::Surface;
use crate::shapes::{bar_between, lathe, PartBuilder};
use art_core::Vec3;
use rand::Rng;
use std::f64::consts::PI;

/// A sash filling `[x0, x1] × [z0, z1]` from `y0` back by `t`: four
/// textured bars around a pane, and a small grip on its inside (+Y) near
/// the free edge at `(grip_x, grip_z)`.
fn sash(
    b: &mut PartBuilder,
    (x0, x1, z0, z1): (f64, f64, f64, f64),
    (y0, t): (f64, f64),
    s: f64,
    pane: [f32; 3],
    (grip_x, grip_z): (f64, f64),
) {
    let y1 = y0 + t;
    for bar in [
        aabb([x0, y0, z0], [x1, y1, z0 + s]),
        aabb([x0, y0, z1 - s], [x1, y1, z1]),
        aabb([x0, y0, z0 + s], [x0 + s, y1, z1 - s]),
        aabb([x1 - s, y0, z0 + s], [x1, y1, z1 - s]),
    ] {
        b.textured_box(&bar, [0.95; 3]);
    }
    let ym = y0 + 0.5 * t;
    b.flat_box(&aabb([x0 + s, ym - 0.003, z0 + s], [x1 - s, ym + 0.003, z1 - s]), pane);
    b.flat_box(
        &aabb([grip_x - 0.01, y1, grip_z - 0.05], [grip_x + 0.01, y1 + 0.025, grip_z + 0.05]),
        [0.25; 3],
    );
}

/// Casement window: a frame (with a sill on some) and one side-hung sash,
/// a pair of sashes hinged on their outer edges, or one top-hung sash; the
/// sashes sit at the front of the frame and open outwards (towards −Y).
/// A side-hung sash is at most 0.7 m wide, so that it stays near the
/// bounding sphere of the closed window when open.
pub(crate) fn casement_window<R: Rng>(rng: &mut R) -> RawObject {
    // 0: one side-hung sash, 1: a pair, 2: one top-hung sash.
    let style = rng.random_range(0..3);
    let w = match style {
        0 => rng.random_range(0.45..0.75),
        1 => rng.random_range(0.8..1.4),
        _ => rng.random_range(0.5..1.2),
    };
    let h = if style == 2 { rng.random_range(0.4..0.8) } else { rng.random_range(0.7..1.3) };
    let f = rng.random_range(0.04..0.07);
    let depth = rng.random_range(0.07..0.12);
    let surface = pick(rng, &[Surface::Plastic, Surface::Wood, Surface::Metal]);
    let mut frame = builder(rng, surface, 0.6);
    let (x0, x1) = (-0.5 * w, 0.5 * w);
    let (y0, y1) = (-0.5 * depth, 0.5 * depth);
    for bar in [
        aabb([x0, y0, 0.0], [x1, y1, f]),
        aabb([x0, y0, h - f], [x1, y1, h]),
        aabb([x0, y0, f], [x0 + f, y1, h - f]),
        aabb([x1 - f, y0, f], [x1, y1, h - f]),
    ] {
        frame.textured_box(&bar, [1.0; 3]);
    }
    if rng.random_bool(0.5) {
        frame.textured_box(&aabb([x0 - 0.03, y0 - 0.05, -0.025], [x1 + 0.03, y1, 0.0]), [0.9; 3]);
    }
    let pane = glass_color(rng).map(|c| c * 2.2);
    let s = rng.random_range(0.035..0.055);
    let t = rng.random_range(0.035..0.05f64).min(0.6 * depth);
    let gap = 0.003;
    let (ox0, ox1, oz0, oz1) = (x0 + f + gap, x1 - f - gap, f + gap, h - f - gap);
    let (zc, front) = (0.5 * (oz0 + oz1), y0 + 0.004);
    let max_side = (0.4 * PI, 0.55 * PI);
    let mut parts = vec![RawPart { name: "frame".into(), mesh: frame.finish(), joint: None }];
    let side_hung = |name: &str, (a, b): (f64, f64), hinge_x: f64, rng: &mut R| {
        let mut sb = builder(rng, surface, 0.6);
        let free_x = if (hinge_x - a).abs() < (hinge_x - b).abs() { b - s } else { a + s };
        sash(&mut sb, (a, b, oz0, oz1), (front, t), s, pane, (free_x, zc));
        let max = rng.random_range(max_side.0..max_side.1);
        let centre = Vec3::new(0.5 * (a + b), front + 0.5 * t, zc);
        let joint = hinge(centre, Vec3::new(hinge_x, front, zc), Vec3::z(), -Vec3::y(), max);
        RawPart { name: name.into(), mesh: sb.finish(), joint: Some(joint) }
    };
    match style {
        0 => {
            let hinge_x = pick(rng, &[ox0, ox1]);
            parts.push(side_hung("sash", (ox0, ox1), hinge_x, rng));
        }
        1 => {
            let mid = 0.5 * (ox0 + ox1);
            parts.push(side_hung("sash_left", (ox0, mid - gap), ox0, rng));
            parts.push(side_hung("sash_right", (mid + gap, ox1), ox1, rng));
        }
        _ => {
            let mut sb = builder(rng, surface, 0.6);
            sash(&mut sb, (ox0, ox1, oz0, oz1), (front, t), s, pane, (0.0, oz0 + s + 0.05));
            let max = rng.random_range(0.15..0.3) * PI;
            let centre = Vec3::new(0.0, front + 0.5 * t, zc);
            let joint = hinge(centre, Vec3::new(0.0, front, oz1), Vec3::x(), -Vec3::y(), max);
            parts.push(RawPart { name: "sash".into(), mesh: sb.finish(), joint: Some(joint) });
        }
    }
    RawObject { parts, requires: vec![] }
}

/// A vertical cylinder of radius `r` from `z0` to `z1` about `(x, y)`.
fn post(r: f64, (x, y): (f64, f64), z0: f64, z1: f64) -> art_core::TriMesh {
    lathe(&[(0.0, 0.0), (r, 0.0), (r, z1 - z0), (0.0, z1 - z0)], 24, Vec3::new(x, y, z0))
}

/// Faucet: a deck plate and a round body with a spout reaching forward
/// (−Y); either one lever on top of the body that lifts (about X), or two
/// handles beside it that turn (about Z) and, on half of those, a spout that
/// swivels about the body's axis. Closed: the lever down, the handles and
/// the spout at their rest angles.
pub(crate) fn faucet(rng: &mut impl Rng) -> RawObject {
    let chrome = pick(rng, &[[0.8f32, 0.8, 0.82], [0.7, 0.7, 0.72], [0.15, 0.15, 0.15]]);
    let rb = rng.random_range(0.018..0.028);
    let hb = rng.random_range(0.08..0.16);
    let plate_t = 0.012;
    let ls = rng.random_range(0.1..0.18);
    let ts = rng.random_range(0.018..0.026);
    let levered = rng.random_bool(0.55);
    let dx = rng.random_range(0.1..0.13);
    let mut base = builder(rng, Surface::Metal, 0.3);
    // The deck plate: round under a lever mixer, long under two handles.
    if levered {
        base.textured_mesh(post(rb + 0.02, (0.0, 0.0), 0.0, plate_t), [1.0; 3]);
    } else {
        base.textured_box(
            &aabb([-dx - 0.035, -0.035, 0.0], [dx + 0.035, 0.035, plate_t]),
            [1.0; 3],
        );
    }
    base.flat_mesh(post(rb, (0.0, 0.0), plate_t, hb), chrome);
    // The spout: out from the body near its top, then down to the nozzle.
    let zs = hb - 0.025;
    let spout = |b: &mut PartBuilder| {
        b.flat_mesh(post(rb * 1.05, (0.0, 0.0), zs - 0.02, zs + 0.015), chrome);
        b.flat_mesh(
            bar_between(Vec3::new(0.0, -0.6 * rb, zs), Vec3::new(0.0, -ls, zs), ts),
            chrome,
        );
        b.flat_mesh(
            bar_between(Vec3::new(0.0, -ls, zs), Vec3::new(0.0, -ls, zs - 0.035), ts * 0.9),
            chrome,
        );
    };
    let swivel = !levered && rng.random_bool(0.5);
    if !swivel {
        spout(&mut base);
    }
    let mut parts = vec![];
    if levered {
        // A hub on the body's top and a lever reaching back (+Y), lifted
        // about X through the hub.
        let mut lb = builder(rng, Surface::Metal, 0.3);
        let zh = hb + 0.003;
        lb.flat_mesh(post(rb * 0.95, (0.0, 0.0), zh, zh + 0.022), chrome);
        let ll = rng.random_range(0.06..0.11);
        let (a, b) = (Vec3::new(0.0, 0.0, zh + 0.015), Vec3::new(0.0, ll, zh + 0.03));
        lb.flat_mesh(bar_between(a, b, rng.random_range(0.012..0.018)), chrome);
        let max = rng.random_range(0.12..0.25) * PI;
        let joint =
            hinge(0.5 * (a + b), Vec3::new(0.0, 0.0, zh + 0.011), Vec3::x(), Vec3::z(), max);
        parts.push(RawPart { name: "lever".into(), mesh: lb.finish(), joint: Some(joint) });
    } else {
        // A post on the plate and, on it, a cap with a lever arm (or a
        // cross), turned about Z; each handle opens outwards.
        let cross = rng.random_bool(0.4);
        let hp = rng.random_range(0.03..0.05);
        let arm = rng.random_range(0.04..0.06);
        for (name, side) in [("handle_left", -1.0), ("handle_right", 1.0)] {
            let x = side * dx;
            base.flat_mesh(post(0.012, (x, 0.0), plate_t, plate_t + hp), chrome);
            let mut hb_ = builder(rng, Surface::Metal, 0.3);
            let z = plate_t + hp + 0.002;
            hb_.flat_mesh(post(0.018, (x, 0.0), z, z + 0.016), chrome);
            let zt = z + 0.012;
            hb_.flat_mesh(
                bar_between(Vec3::new(x, 0.0, zt), Vec3::new(x, -arm, zt), 0.012),
                chrome,
            );
            if cross {
                hb_.flat_mesh(
                    bar_between(
                        Vec3::new(x - 0.6 * arm, 0.0, zt),
                        Vec3::new(x + 0.6 * arm, 0.0, zt),
                        0.012,
                    ),
                    chrome,
                );
                hb_.flat_mesh(
                    bar_between(Vec3::new(x, 0.0, zt), Vec3::new(x, 0.6 * arm, zt), 0.012),
                    chrome,
                );
            }
            let max = rng.random_range(0.25..0.5) * PI;
            let out = Vec3::new(side, 0.0, 0.0);
            let centre = Vec3::new(x, -0.5 * arm, zt);
            let joint = hinge(centre, Vec3::new(x, 0.0, zt), Vec3::z(), out, max);
            parts.push(RawPart { name: name.into(), mesh: hb_.finish(), joint: Some(joint) });
        }
        if swivel {
            let mut sb = builder(rng, Surface::Metal, 0.3);
            spout(&mut sb);
            let max = rng.random_range(0.25..0.45) * PI;
            let centre = Vec3::new(0.0, -0.5 * ls, zs);
            let joint = hinge(centre, Vec3::new(0.0, 0.0, zs), Vec3::z(), Vec3::x(), max);
            parts.push(RawPart { name: "spout".into(), mesh: sb.finish(), joint: Some(joint) });
        }
    }
    parts.insert(0, RawPart { name: "base".into(), mesh: base.finish(), joint: None });
    RawObject { parts, requires: vec![] }
}

/// What sits in one slot of a control box's front.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Control {
    Button,
    Slider,
    Knob,
    Toggle,
}

/// Control box: a box with one to four controls in a row on its front
/// face: push buttons (pressed in along +Y), sliders in a slot (along X, or
/// along Z on a tall box), rotary knobs with a pointer (turned about Y) and
/// toggle levers (flipped up about X). Closed: buttons out, sliders at the
/// left or bottom end, knobs at their start, levers down.
pub(crate) fn control_box(rng: &mut impl Rng) -> RawObject {
    let n = rng.random_range(1..=4usize);
    let w = rng.random_range(0.09..0.12) * n as f64 + rng.random_range(0.04..0.1);
    let (d, h) = (rng.random_range(0.08..0.15), rng.random_range(0.08..0.18));
    let surface = pick(rng, &[Surface::Plastic, Surface::Plastic, Surface::Metal]);
    let mut base = builder(rng, surface, 0.4);
    base.textured_box(&aabb([-0.5 * w, -0.5 * d, 0.0], [0.5 * w, 0.5 * d, h]), [1.0; 3]);
    let front = -0.5 * d;
    let slot = (w - 0.04) / n as f64;
    let zc = 0.5 * h;
    let colors: [[f32; 3]; 6] = [
        [0.8, 0.12, 0.1],
        [0.1, 0.6, 0.2],
        [0.9, 0.75, 0.1],
        [0.15, 0.3, 0.8],
        [0.1, 0.1, 0.1],
        [0.92, 0.92, 0.9],
    ];
    let mut parts = vec![];
    for i in 0..n {
        let x = -0.5 * w + 0.02 + slot * (i as f64 + 0.5);
        let kind = pick(
            rng,
            &[Control::Button, Control::Button, Control::Slider, Control::Knob, Control::Toggle],
        );
        let color = pick(rng, &colors);
        let mut cb = builder(rng, Surface::Plastic, 0.2);
        let (name, joint) = match kind {
            Control::Button => {
                let r = (0.3 * slot).min(0.3 * h).min(rng.random_range(0.012..0.025f64));
                let t = rng.random_range(0.01..0.018);
                // A bezel on the box, the cap standing out of it.
                base.flat_mesh(
                    facing_front(disc(r + 0.006, 0.003), Vec3::new(x, front, zc)),
                    [0.2; 3],
                );
                cb.flat_mesh(facing_front(disc(r, t), Vec3::new(x, front - 0.003, zc)), color);
                ("button", slide(Vec3::y(), rng.random_range(0.5..0.8) * t))
            }
            Control::Slider => {
                let vertical = h > 0.13 && rng.random_bool(0.5);
                let len = if vertical { 0.7 * h } else { 0.8 * slot };
                let k = 0.018f64.min(0.3 * len);
                let (dir, lo) = if vertical {
                    (Vec3::z(), Vec3::new(x, front, zc - 0.5 * len))
                } else {
                    (Vec3::x(), Vec3::new(x - 0.5 * len, front, zc))
                };
                let hi = lo + dir * len;
                let slot_box = aabb(
                    [lo.x.min(hi.x) - 0.004, front - 0.002, lo.z.min(hi.z) - 0.004],
                    [lo.x.max(hi.x) + 0.004, front, lo.z.max(hi.z) + 0.004],
                );
                base.flat_box(&slot_box, [0.08; 3]);
                let at = lo + dir * (0.5 * k);
                cb.flat_box(
                    &aabb(
                        [at.x - 0.5 * k, front - 0.018, at.z - 0.5 * k],
                        [at.x + 0.5 * k, front - 0.0025, at.z + 0.5 * k],
                    ),
                    color,
                );
                ("slider", slide(dir, len - k))
            }
            Control::Knob => {
                let r = (0.35 * slot).min(0.3 * h).min(rng.random_range(0.015..0.028f64));
                let t = rng.random_range(0.012..0.02);
                cb.flat_mesh(facing_front(disc(r, t), Vec3::new(x, front - 0.001, zc)), color);
                // The pointer on the knob's face, from the centre up.
                let tip = Vec3::new(x, front - 0.001 - t, zc + 0.8 * r);
                cb.flat_mesh(
                    bar_between(Vec3::new(x, front - 0.001 - t, zc), tip, 0.2 * r),
                    [0.95; 3],
                );
                let max = rng.random_range(0.4..0.9) * PI;
                let pivot = Vec3::new(x, front, zc);
                ("knob", hinge(tip, pivot, Vec3::y(), Vec3::x(), max))
            }
            Control::Toggle => {
                let plate = (0.3 * slot).min(0.3 * h).min(0.02);
                base.flat_box(
                    &aabb([x - plate, front - 0.006, zc - plate], [x + plate, front, zc + plate]),
                    [0.3; 3],
                );
                // The lever points forward and down at rest, up when flipped.
                let len = rng.random_range(0.025..0.045);
                let pivot = Vec3::new(x, front - 0.01, zc);
                let tip = pivot + Vec3::new(0.0, -len * 0.8, -len * 0.6);
                cb.flat_mesh(bar_between(pivot + Vec3::new(0.0, -0.004, 0.0), tip, 0.008), color);
                let max = rng.random_range(0.25..0.4) * PI;
                ("toggle", hinge(tip, pivot, Vec3::x(), Vec3::z(), max))
            }
        };
        parts.push(RawPart { name: format!("{name}_{i}"), mesh: cb.finish(), joint: Some(joint) });
    }
    parts.insert(0, RawPart { name: "base".into(), mesh: base.finish(), joint: None });
    RawObject { parts, requires: vec![] }
}
