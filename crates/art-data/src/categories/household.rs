//! Household objects beyond the first seven categories: the oven
//! (bottom-hinged door with a window, a rack that slides out once it is
//! open), the front-loading washing machine (a round door hinged on its
//! side), the trash can (lid hinged at the back), the toilet (seat and lid
//! on one hinge line at the back), the door in its frame and the sliding
//! window. Real proportions in metres; `build_object` normalises them.

use super::furniture::{body, door, Cell, FrontStyle, HingeEdge};
use super::{aabb, add_gated_rack, builder, glass_color, hinge, pick, slide, RawObject, RawPart};
use crate::materials::Surface;
use crate::shapes::{handle_boxes, lathe, HandleStyle};
use art_core::nalgebra::{Translation3, UnitQuaternion};
use art_core::{Isometry, TriMesh, Vec3};
use rand::Rng;
use std::f64::consts::PI;

/// `m` turned so that its +Z (a lathe's axis) points along −Y, then moved
/// to `at`: a disc made by [`lathe`] then faces the front.
pub(crate) fn facing_front(m: TriMesh, at: Vec3) -> TriMesh {
    let turn = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), 0.5 * PI);
    m.transformed(&Isometry::from_parts(Translation3::from(at), turn))
}

/// A closed disc of radius `r` and thickness `t` about +Z, bottom at 0.
pub(crate) fn disc(r: f64, t: f64) -> TriMesh {
    lathe(&[(0.0, 0.0), (r, 0.0), (r, t), (0.0, t)], 40, Vec3::zeros())
}

/// Oven: a body on a plinth with a control panel of knobs above the door,
/// a door hinged at the bottom with a tinted window, and one or two racks
/// that slide out once the door is open.
pub(crate) fn oven(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.55..0.75), rng.random_range(0.55..0.65), rng.random_range(0.55..0.7));
    let wall = 0.025;
    let surface = pick(rng, &[Surface::Metal, Surface::Metal, Surface::Plastic]);
    let mut base = builder(rng, surface, 0.6);
    let panel = rng.random_range(0.09..0.13);
    body(&mut base, w, d, 0.0, h, wall, &[]);
    base.flat_box(&aabb([-0.5 * w, -0.5 * d - 0.02, h - panel], [0.5 * w, -0.5 * d, h]), [0.12; 3]);
    let knobs = rng.random_range(2..6);
    for i in 0..knobs {
        let x = -0.5 * w + w * (i as f64 + 0.5) / knobs as f64;
        base.flat_box(
            &aabb(
                [x - 0.018, -0.5 * d - 0.045, h - 0.5 * panel - 0.018],
                [x + 0.018, -0.5 * d - 0.019, h - 0.5 * panel + 0.018],
            ),
            [0.75, 0.75, 0.78],
        );
    }
    let cell = Cell { x0: -0.5 * w, x1: 0.5 * w, z0: 0.0, z1: h - panel };
    let mut db = builder(rng, surface, 0.6);
    // The window, in front of the door's panel (which `door` adds).
    let (m, top) = (0.25 * w, h - panel);
    db.flat_box(
        &aabb(
            [-0.5 * w + m, -0.5 * d - 0.021, 0.3 * top],
            [0.5 * w - m, -0.5 * d - 0.017, 0.75 * top],
        ),
        glass_color(rng),
    );
    let door_part = door(
        rng,
        "door".into(),
        cell,
        -0.5 * d,
        HingeEdge::Bottom,
        db,
        FrontStyle::Flat,
        HandleStyle::Bar,
        [0.8; 3],
        (0.45 * PI, 0.5 * PI),
    );
    let mut raw = RawObject {
        parts: vec![RawPart { name: "base".into(), mesh: base.finish(), joint: None }, door_part],
        requires: vec![],
    };
    let racks = rng.random_range(1..=2);
    for (k, frac) in [0.3, 0.6].into_iter().take(racks).enumerate() {
        let mut rb = builder(rng, Surface::Metal, 0.6);
        let (x0, x1) = (-0.5 * w + wall + 0.01, 0.5 * w - wall - 0.01);
        let (y0, y1) = (-0.5 * d + 0.03, 0.5 * d - wall - 0.02);
        let z = frac * (h - panel);
        let t = 0.008;
        for bar in [
            aabb([x0, y0, z], [x1, y0 + t, z + t]),
            aabb([x0, y1 - t, z], [x1, y1, z + t]),
            aabb([x0, y0, z], [x0 + t, y1, z + t]),
            aabb([x1 - t, y0, z], [x1, y1, z + t]),
        ] {
            rb.flat_box(&bar, [0.6, 0.6, 0.62]);
        }
        for i in 1..7 {
            let x = x0 + (x1 - x0) * i as f64 / 7.0;
            rb.flat_box(&aabb([x - 0.003, y0, z], [x + 0.003, y1, z + 0.006]), [0.6, 0.6, 0.62]);
        }
        let travel = (y1 - y0) * rng.random_range(0.4..0.6);
        add_gated_rack(&mut raw, k, rb.finish(), travel, "door");
    }
    raw
}

/// Front-loading washing machine: a closed box with a control strip and a
/// round door (a ring with a tinted glass disc) hinged on its left or
/// right side.
pub(crate) fn washing_machine(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.55..0.62), rng.random_range(0.5..0.62), rng.random_range(0.8..0.9));
    let surface = pick(rng, &[Surface::Plastic, Surface::Plastic, Surface::Metal]);
    let mut base = builder(rng, surface, 0.6);
    base.textured_box(&aabb([-0.5 * w, -0.5 * d, 0.0], [0.5 * w, 0.5 * d, h]), [1.0; 3]);
    let strip = rng.random_range(0.1..0.14);
    base.flat_box(
        &aabb([-0.5 * w + 0.02, -0.5 * d - 0.006, h - strip], [0.5 * w - 0.02, -0.5 * d, h - 0.02]),
        [0.2; 3],
    );
    base.flat_box(
        &aabb(
            [0.2 * w - 0.03, -0.5 * d - 0.03, h - 0.5 * strip - 0.03],
            [0.2 * w + 0.03, -0.5 * d, h - 0.5 * strip + 0.03],
        ),
        [0.8; 3],
    );
    let r = rng.random_range(0.3..0.36) * w.min(h - strip);
    let zc = 0.5 * (h - strip);
    // A dark opening behind the door.
    base.flat_mesh(
        facing_front(disc(0.9 * r, 0.004), Vec3::new(0.0, -0.5 * d + 0.001, zc)),
        [0.08; 3],
    );
    let mut db = builder(rng, Surface::Metal, 0.4);
    let t = 0.05;
    let front = -0.5 * d - 0.004;
    db.textured_mesh(facing_front(disc(r, t), Vec3::new(0.0, front, zc)), [0.9; 3]);
    db.flat_mesh(
        facing_front(disc(0.7 * r, 0.012), Vec3::new(0.0, front - t, zc)),
        glass_color(rng).map(|c| c * 1.8),
    );
    let side = pick(rng, &[-1.0, 1.0]);
    for hb in handle_boxes(HandleStyle::Strip, -side * 0.85 * r, zc, front - t, 0.35 * r, true, 0.8)
    {
        db.flat_box(&hb, [0.3; 3]);
    }
    let pivot = Vec3::new(side * r, front - 0.5 * t, zc);
    let max = rng.random_range(0.5..0.6) * PI;
    let joint = hinge(Vec3::new(0.0, front - 0.5 * t, zc), pivot, Vec3::z(), -Vec3::y(), max);
    RawObject::pair("base", base.finish(), "door", db.finish(), joint)
}

/// Trash can: a tapered open body of revolution and a lid hinged at the
/// back of the rim. Tall and narrow, so that the open lid stays near the
/// bounding sphere of the closed can, which the cameras frame.
pub(crate) fn trash_can(rng: &mut impl Rng) -> RawObject {
    let h = rng.random_range(0.5..0.8);
    let r = rng.random_range(0.12..0.17);
    let surface = pick(rng, &[Surface::Metal, Surface::Plastic]);
    let mut base = builder(rng, surface, 0.5);
    let t = 0.006;
    let rb = r * rng.random_range(0.8..0.95);
    let profile = [(0.0, 0.0), (rb, 0.0), (r, h), (r - t, h), (rb - t, t), (0.0, t)];
    base.textured_mesh(lathe(&profile, 36, Vec3::zeros()), [1.0; 3]);
    let mut lb = builder(rng, surface, 0.5);
    let lid_t = rng.random_range(0.015..0.03);
    let gap = 0.002;
    lb.textured_mesh(
        lathe(
            &[(0.0, 0.0), (r + 0.008, 0.0), (r + 0.008, lid_t), (0.0, lid_t)],
            36,
            Vec3::new(0.0, 0.0, h + gap),
        ),
        [1.0; 3],
    );
    lb.flat_box(&aabb([-0.04, -r - 0.02, h + gap], [0.04, -r + 0.01, h + gap + lid_t]), [0.25; 3]);
    let pivot = Vec3::new(0.0, r + 0.008, h + gap);
    let max = rng.random_range(0.4..0.55) * PI;
    let joint = hinge(Vec3::new(0.0, 0.0, h + gap + 0.5 * lid_t), pivot, Vec3::x(), Vec3::z(), max);
    RawObject::pair("base", base.finish(), "lid", lb.finish(), joint)
}

/// Toilet: a bowl on a pedestal with a cistern behind, a seat ring on the
/// bowl and a lid on the seat, both hinged on one line at the back; the
/// seat lifts only with the lid up.
pub(crate) fn toilet(rng: &mut impl Rng) -> RawObject {
    let r = rng.random_range(0.17..0.21);
    let hb = rng.random_range(0.36..0.42);
    // Glazed ceramic: one flat near-white colour, not a texture.
    let mut base = builder(rng, Surface::Plastic, 0.5);
    let g = rng.random_range(0.88f32..0.97);
    let white = [g, g, g * rng.random_range(0.97f32..1.0)];
    let t = 0.012;
    let profile = [
        (0.0, 0.0),
        (0.6 * r, 0.0),
        (0.75 * r, 0.5 * hb),
        (r, hb),
        (r - t, hb),
        (0.4 * r, 0.45 * hb),
        (0.0, 0.45 * hb),
    ];
    base.flat_mesh(lathe(&profile, 36, Vec3::zeros()), white);
    let tank_d = rng.random_range(0.15..0.2);
    let (tw, th) = (rng.random_range(0.36..0.44), rng.random_range(0.3..0.4));
    let y_back = r + 0.05;
    base.flat_box(
        &aabb([-0.5 * tw, y_back, hb - 0.05], [0.5 * tw, y_back + tank_d, hb + th]),
        white,
    );
    base.flat_box(&aabb([-0.07, y_back - 0.01, hb], [0.07, y_back + 0.001, hb + 0.03]), [0.8; 3]);
    base.flat_box(
        &aabb(
            [0.25 * tw - 0.02, y_back + 0.03, hb + th],
            [0.25 * tw + 0.02, y_back + 0.07, hb + th + 0.012],
        ),
        [0.75; 3],
    );
    let seat_t = 0.02;
    let z_seat = hb + 0.002;
    let color =
        if rng.random_bool(0.6) { white } else { pick(rng, &[[0.2f32; 3], [0.55, 0.4, 0.3]]) };
    let mut sb = builder(rng, Surface::Plastic, 0.5);
    let ring = [(0.6 * r, 0.0), (r + 0.01, 0.0), (r + 0.01, seat_t), (0.6 * r, seat_t)];
    sb.flat_mesh(lathe(&ring, 36, Vec3::new(0.0, 0.0, z_seat)), color);
    // The seat's hinge block at the back.
    sb.flat_box(&aabb([-0.06, r - 0.01, z_seat], [0.06, r + 0.04, z_seat + seat_t]), color);
    let mut lb = builder(rng, Surface::Plastic, 0.5);
    let z_lid = z_seat + seat_t + 0.002;
    lb.flat_mesh(
        lathe(
            &[(0.0, 0.0), (r + 0.015, 0.0), (r + 0.015, 0.015), (0.0, 0.015)],
            36,
            Vec3::new(0.0, 0.0, z_lid),
        ),
        color,
    );
    let y_hinge = r + 0.04;
    let max_lid = rng.random_range(0.5..0.56) * PI;
    let max_seat = rng.random_range(0.48..0.52) * PI;
    let seat = hinge(
        Vec3::new(0.0, 0.0, z_seat),
        Vec3::new(0.0, y_hinge, z_seat + seat_t),
        Vec3::x(),
        Vec3::z(),
        max_seat,
    );
    let lid = hinge(
        Vec3::new(0.0, 0.0, z_lid),
        Vec3::new(0.0, y_hinge, z_lid + 0.015),
        Vec3::x(),
        Vec3::z(),
        max_lid,
    );
    RawObject {
        parts: vec![
            RawPart { name: "base".into(), mesh: base.finish(), joint: None },
            RawPart { name: "seat".into(), mesh: sb.finish(), joint: Some(seat) },
            RawPart { name: "lid".into(), mesh: lb.finish(), joint: Some(lid) },
        ],
        requires: vec![("seat".into(), "lid".into(), 0.9)],
    }
}

/// A door in its frame: two jambs and a head (and a sill on some), and a
/// door leaf hinged on its left or right edge with a knob or a lever bar,
/// opening towards the front.
pub(crate) fn door_in_frame(rng: &mut impl Rng) -> RawObject {
    let (w, h) = (rng.random_range(0.75..1.0), rng.random_range(1.95..2.2));
    let (f, depth) = (rng.random_range(0.05..0.09), rng.random_range(0.1..0.16));
    let mut frame = builder(rng, Surface::Wood, 0.8);
    let (x0, x1) = (-0.5 * w, 0.5 * w);
    frame.textured_box(&aabb([x0 - f, -0.5 * depth, 0.0], [x0, 0.5 * depth, h + f]), [1.0; 3]);
    frame.textured_box(&aabb([x1, -0.5 * depth, 0.0], [x1 + f, 0.5 * depth, h + f]), [1.0; 3]);
    frame.textured_box(&aabb([x0, -0.5 * depth, h], [x1, 0.5 * depth, h + f]), [1.0; 3]);
    if rng.random_bool(0.5) {
        frame.textured_box(&aabb([x0, -0.5 * depth, 0.0], [x1, 0.5 * depth, 0.015]), [0.8; 3]);
    }
    let thick = rng.random_range(0.035..0.045);
    let surface = pick(rng, &[Surface::Wood, Surface::Wood, Surface::Plastic]);
    let leaf = builder(rng, surface, 0.8);
    let cell = Cell { x0, x1, z0: 0.016, z1: h };
    let edge = pick(rng, &[HingeEdge::Left, HingeEdge::Right]);
    let style = pick(rng, &[FrontStyle::Flat, FrontStyle::Framed]);
    let handle = pick(rng, &[HandleStyle::Knob, HandleStyle::Bar]);
    let front_y = -0.5 * depth + thick;
    let part = door(
        rng,
        "door".into(),
        cell,
        front_y,
        edge,
        leaf,
        style,
        handle,
        [0.75, 0.7, 0.55],
        (0.5 * PI, 0.6 * PI),
    );
    RawObject {
        parts: vec![RawPart { name: "frame".into(), mesh: frame.finish(), joint: None }, part],
        requires: vec![],
    }
}

/// Sliding window: a frame with a fixed pane on one side and a sash on the
/// other, in a track behind it, that slides across it.
pub(crate) fn sliding_window(rng: &mut impl Rng) -> RawObject {
    let (w, h) = (rng.random_range(0.8..1.6), rng.random_range(0.6..1.2));
    let f = rng.random_range(0.04..0.06);
    let depth = 0.08;
    let surface = pick(rng, &[Surface::Plastic, Surface::Metal, Surface::Wood]);
    let mut frame = builder(rng, surface, 0.6);
    let (lo_x, hi_x) = (-0.5 * w, 0.5 * w);
    for b in [
        aabb([lo_x, -0.5 * depth, 0.0], [hi_x, 0.5 * depth, f]),
        aabb([lo_x, -0.5 * depth, h - f], [hi_x, 0.5 * depth, h]),
        aabb([lo_x, -0.5 * depth, 0.0], [lo_x + f, 0.5 * depth, h]),
        aabb([hi_x - f, -0.5 * depth, 0.0], [hi_x, 0.5 * depth, h]),
    ] {
        frame.textured_box(&b, [1.0; 3]);
    }
    let pane = glass_color(rng).map(|c| c * 2.2);
    let s = 0.03; // sash frame width
                  // The fixed half in the front track, on the side the sash opens to.
    let side = pick(rng, &[-1.0, 1.0]);
    let (fx0, fx1) = if side < 0.0 { (lo_x + f, 0.0) } else { (0.0, hi_x - f) };
    let (z0, z1) = (f, h - f);
    let front = (-0.5 * depth + 0.005, -0.5 * depth + 0.03);
    for b in [
        aabb([fx0, front.0, z0], [fx1, front.1, z0 + s]),
        aabb([fx0, front.0, z1 - s], [fx1, front.1, z1]),
        aabb([fx0, front.0, z0], [fx0 + s, front.1, z1]),
        aabb([fx1 - s, front.0, z0], [fx1, front.1, z1]),
    ] {
        frame.textured_box(&b, [0.9; 3]);
    }
    frame.flat_box(
        &aabb([fx0 + s, front.0 + 0.01, z0 + s], [fx1 - s, front.0 + 0.015, z1 - s]),
        pane,
    );
    // The sash in the back track, on the other half.
    let (sx0, sx1) = if side < 0.0 { (0.0, hi_x - f) } else { (lo_x + f, 0.0) };
    let back = (0.5 * depth - 0.035, 0.5 * depth - 0.008);
    let mut sash = builder(rng, surface, 0.6);
    for b in [
        aabb([sx0, back.0, z0 + 0.002], [sx1, back.1, z0 + s]),
        aabb([sx0, back.0, z1 - s], [sx1, back.1, z1 - 0.002]),
        aabb([sx0, back.0, z0 + 0.002], [sx0 + s, back.1, z1 - 0.002]),
        aabb([sx1 - s, back.0, z0 + 0.002], [sx1, back.1, z1 - 0.002]),
    ] {
        sash.textured_box(&b, [0.9; 3]);
    }
    sash.flat_box(&aabb([sx0 + s, back.0 + 0.01, z0 + s], [sx1 - s, back.0 + 0.015, z1 - s]), pane);
    let grip_x = if side < 0.0 { sx1 - 0.5 * s } else { sx0 + 0.5 * s };
    sash.flat_box(
        &aabb([grip_x - 0.008, back.0 - 0.012, 0.45 * h], [grip_x + 0.008, back.0, 0.55 * h]),
        [0.3; 3],
    );
    let travel = (sx1 - sx0) * rng.random_range(0.6..0.9);
    let joint = slide(Vec3::new(side, 0.0, 0.0), travel);
    RawObject::pair("frame", frame.finish(), "sash", sash.finish(), joint)
}
