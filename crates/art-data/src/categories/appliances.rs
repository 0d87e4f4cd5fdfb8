//! Appliances: dishwasher (bottom-hinged door, sliding racks), beverage
//! refrigerator (side-hinged door, glass optional) and microwave oven
//! (side-hinged door, control panel).

use super::furniture::{body, door, Cell, FrontStyle, HingeEdge};
use super::{aabb, add_gated_rack, builder, glass_color, hinge, pick, RawObject, RawPart};
use crate::materials::Surface;
use crate::shapes::{handle_boxes, HandleStyle};
use art_core::Vec3;
use rand::Rng;
use std::f64::consts::PI;

fn appliance_surface(rng: &mut impl Rng) -> Surface {
    pick(rng, &[Surface::Metal, Surface::Metal, Surface::Plastic])
}

/// Dishwasher: a body with a control strip on top, a door hinged at the
/// bottom, and one or two racks that slide out once the door is open.
pub(crate) fn dishwasher(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.55..0.65), rng.random_range(0.55..0.65), rng.random_range(0.8..0.9));
    let wall = 0.02;
    let surface = appliance_surface(rng);
    let mut base = builder(rng, surface, 0.6);
    body(&mut base, w, d, 0.0, h, wall, &[]);
    let strip = rng.random_range(0.08..0.12);
    base.flat_box(&aabb([-0.5 * w, -0.5 * d - 0.02, h - strip], [0.5 * w, -0.5 * d, h]), [0.15; 3]);
    for i in 0..rng.random_range(2..5) {
        let x = 0.5 * w - 0.06 - 0.05 * i as f64;
        base.flat_box(
            &aabb(
                [x - 0.012, -0.5 * d - 0.026, h - 0.5 * strip - 0.008],
                [x + 0.012, -0.5 * d - 0.019, h - 0.5 * strip + 0.008],
            ),
            [0.8, 0.8, 0.85],
        );
    }
    let cell = Cell { x0: -0.5 * w, x1: 0.5 * w, z0: 0.0, z1: h - strip };
    let db = builder(rng, surface, 0.6);
    let handle = pick(rng, &[HandleStyle::Bar, HandleStyle::Strip]);
    let door_part = door(
        rng,
        "door".into(),
        cell,
        -0.5 * d,
        HingeEdge::Bottom,
        db,
        FrontStyle::Flat,
        handle,
        [0.75; 3],
        (0.45 * PI, 0.5 * PI),
    );
    let mut raw = RawObject {
        parts: vec![RawPart { name: "base".into(), mesh: base.finish(), joint: None }, door_part],
        requires: vec![],
    };
    let rack_color = [0.7, 0.72, 0.75];
    let racks = rng.random_range(1..=2);
    for (k, z) in [0.1, 0.45 * h].into_iter().take(racks).enumerate() {
        let mut rb = builder(rng, Surface::Metal, 0.6);
        let (x0, x1) = (-0.5 * w + wall + 0.015, 0.5 * w - wall - 0.015);
        let (y0, y1) = (-0.5 * d + 0.03, 0.5 * d - wall - 0.02);
        let (z0, z1) = (z, z + 0.12);
        let t = 0.008;
        for bar in [
            aabb([x0, y0, z0], [x1, y1, z0 + t]),
            aabb([x0, y0, z0], [x0 + t, y1, z1]),
            aabb([x1 - t, y0, z0], [x1, y1, z1]),
            aabb([x0, y0, z0], [x1, y0 + t, z1]),
            aabb([x0, y1 - t, z0], [x1, y1, z1]),
        ] {
            rb.flat_box(&bar, rack_color);
        }
        // Tines across the rack.
        for i in 1..8 {
            let y = y0 + (y1 - y0) * i as f64 / 8.0;
            rb.flat_box(&aabb([x0, y - 0.003, z0], [x1, y + 0.003, z0 + 0.06]), rack_color);
        }
        let travel = (y1 - y0) * rng.random_range(0.55..0.8);
        add_gated_rack(&mut raw, k, rb.finish(), travel, "door");
    }
    raw
}

/// Beverage refrigerator: a tall body with shelves, one side-hinged door,
/// glass (a frame with a tinted pane) or solid.
pub(crate) fn fridge(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.45..0.6), rng.random_range(0.45..0.6), rng.random_range(0.8..1.5));
    let wall = 0.03;
    let surface = appliance_surface(rng);
    let mut base = builder(rng, surface, 0.6);
    let z0 = rng.random_range(0.03..0.08);
    let shelves: Vec<f64> = (1..rng.random_range(3..5)).map(|i| z0 + h * i as f64 / 4.0).collect();
    body(&mut base, w, d, z0, h, wall, &[]);
    for &z in &shelves {
        base.flat_box(
            &aabb(
                [-0.5 * w + wall, -0.5 * d + 0.04, z - 0.004],
                [0.5 * w - wall, 0.5 * d - wall, z + 0.004],
            ),
            [0.85, 0.88, 0.9],
        );
    }
    base.flat_box(
        &aabb([-0.5 * w, -0.5 * d + 0.01, 0.0], [0.5 * w, 0.5 * d, z0 + 0.001]),
        [0.1; 3],
    );
    let edge = pick(rng, &[HingeEdge::Left, HingeEdge::Right]);
    let glass = rng.random_bool(0.5);
    let mut db = builder(rng, surface, 0.6);
    let (x0, x1, zlo, zhi) = (-0.5 * w, 0.5 * w, z0, z0 + h);
    let (y0, y1) = (-0.5 * d - 0.04, -0.5 * d);
    let door_box = aabb([x0 + 0.003, y0, zlo + 0.003], [x1 - 0.003, y1, zhi - 0.003]);
    if glass {
        let f = rng.random_range(0.04..0.07);
        let (lo, hi) = (door_box.min(), door_box.max());
        for bar in [
            aabb([lo.x, lo.y, lo.z], [hi.x, hi.y, lo.z + f]),
            aabb([lo.x, lo.y, hi.z - f], [hi.x, hi.y, hi.z]),
            aabb([lo.x, lo.y, lo.z], [lo.x + f, hi.y, hi.z]),
            aabb([hi.x - f, lo.y, lo.z], [hi.x, hi.y, hi.z]),
        ] {
            db.textured_box(&bar, [1.0; 3]);
        }
        let pane = glass_color(rng);
        db.flat_box(
            &aabb([lo.x + f, lo.y + 0.015, lo.z + f], [hi.x - f, hi.y - 0.015, hi.z - f]),
            pane.map(|c| c * 2.0),
        );
    } else {
        db.textured_box(&door_box, [1.0; 3]);
    }
    let (lo, hi) = (door_box.min(), door_box.max());
    let (pivot, hx) = match edge {
        HingeEdge::Left => (Vec3::new(lo.x, hi.y, door_box.center.z), hi.x - 0.04),
        _ => (Vec3::new(hi.x, hi.y, door_box.center.z), lo.x + 0.04),
    };
    for hb in handle_boxes(
        HandleStyle::Bar,
        hx,
        door_box.center.z + 0.1 * h,
        lo.y,
        (0.35 * h).min(0.4),
        true,
        1.2,
    ) {
        db.flat_box(&hb, [0.8; 3]);
    }
    let max = rng.random_range(0.5..0.6) * PI;
    let joint = hinge(door_box.center, pivot, Vec3::z(), -Vec3::y(), max);
    RawObject::pair("base", base.finish(), "door", db.finish(), joint)
}

/// Microwave oven: a body with a control panel on the right and a door with
/// a window, hinged on its left edge.
pub(crate) fn microwave(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.45..0.6), rng.random_range(0.35..0.45), rng.random_range(0.26..0.35));
    let wall = 0.02;
    let surface = appliance_surface(rng);
    let mut base = builder(rng, surface, 0.5);
    body(&mut base, w, d, 0.0, h, wall, &[]);
    let panel_w = rng.random_range(0.18..0.26) * w;
    let xp = 0.5 * w - panel_w;
    base.flat_box(&aabb([xp, -0.5 * d - 0.02, 0.0], [0.5 * w, -0.5 * d + 0.001, h]), [0.12; 3]);
    for i in 0..rng.random_range(3..7) {
        let z = h - 0.05 - 0.035 * i as f64;
        if z < 0.03 {
            break;
        }
        base.flat_box(
            &aabb(
                [xp + 0.02, -0.5 * d - 0.026, z - 0.01],
                [0.5 * w - 0.02, -0.5 * d - 0.019, z + 0.01],
            ),
            [0.6, 0.62, 0.66],
        );
    }
    // Turntable plate inside.
    base.flat_box(&aabb([-0.5 * w + 0.08, -0.1, wall], [xp - 0.08, 0.1, wall + 0.01]), [0.85; 3]);
    let mut db = builder(rng, surface, 0.5);
    let door_box =
        aabb([-0.5 * w + 0.003, -0.5 * d - 0.03, 0.003], [xp - 0.003, -0.5 * d, h - 0.003]);
    db.textured_box(&door_box, [1.0; 3]);
    let (lo, hi) = (door_box.min(), door_box.max());
    let f = 0.045;
    db.flat_box(
        &aabb([lo.x + f, lo.y - 0.003, lo.z + f], [hi.x - 1.6 * f, lo.y + 0.001, hi.z - f]),
        glass_color(rng),
    );
    let handle = pick(rng, &[HandleStyle::Bar, HandleStyle::Strip]);
    for hb in handle_boxes(handle, hi.x - 0.03, door_box.center.z, lo.y, 0.6 * h, true, 1.0) {
        db.flat_box(&hb, [0.75; 3]);
    }
    let max = rng.random_range(0.5..0.6) * PI;
    let joint = hinge(
        door_box.center,
        Vec3::new(lo.x, hi.y, door_box.center.z),
        Vec3::z(),
        -Vec3::y(),
        max,
    );
    RawObject::pair("base", base.finish(), "door", db.finish(), joint)
}
