//! Furniture: the cabinet with drawers and the compositional storage
//! furniture (a body with a grid of drawers, doors and flaps, or a chest with
//! a lid), plus the drawer and door builders the appliances reuse.

use super::{aabb, builder, hinge, pick, slide, RawObject, RawPart};
use crate::materials::Surface;
use crate::shapes::{handle_boxes, shell_slabs, HandleStyle, Open, PartBuilder};
use art_core::{Aabb, Vec3};
use rand::Rng;

/// Gap between a front panel and the edge of its opening.
const GAP: f64 = 0.004;
/// Thickness of fronts (drawer fronts, doors).
const FRONT: f64 = 0.018;
/// Thickness of drawer trays' walls.
const TRAY_WALL: f64 = 0.008;

/// A rectangular opening in a body's front face (`y = front_y`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    pub x0: f64,
    pub x1: f64,
    pub z0: f64,
    pub z1: f64,
}

impl Cell {
    fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    fn h(&self) -> f64 {
        self.z1 - self.z0
    }
    fn xc(&self) -> f64 {
        0.5 * (self.x0 + self.x1)
    }
    fn zc(&self) -> f64 {
        0.5 * (self.z0 + self.z1)
    }
}

/// How a door is hinged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum HingeEdge {
    Left,
    Right,
    Top,
    Bottom,
}

/// Front styles, swapped between variants (the paper's StorageFurniture set
/// recombines part geometry the same way).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FrontStyle {
    Flat,
    /// A raised frame of four bars on the panel.
    Framed,
}

fn front_panel(b: &mut PartBuilder, panel: &Aabb, style: FrontStyle, tint: [f32; 3]) {
    b.textured_box(panel, tint);
    if style == FrontStyle::Framed {
        let (lo, hi) = (panel.min(), panel.max());
        let f = (0.12 * panel.size.x.min(panel.size.z)).clamp(0.01, 0.05);
        let y0 = lo.y - 0.006;
        let darker = tint.map(|c| c * 0.85);
        for bar in [
            aabb([lo.x, y0, lo.z], [hi.x, lo.y + 0.001, lo.z + f]),
            aabb([lo.x, y0, hi.z - f], [hi.x, lo.y + 0.001, hi.z]),
            aabb([lo.x, y0, lo.z], [lo.x + f, lo.y + 0.001, hi.z]),
            aabb([hi.x - f, y0, lo.z], [hi.x, lo.y + 0.001, hi.z]),
        ] {
            b.textured_box(&bar, darker);
        }
    }
}

fn add_handle(
    b: &mut PartBuilder,
    style: HandleStyle,
    x: f64,
    z: f64,
    front_y: f64,
    len: f64,
    vertical: bool,
    color: [f32; 3],
) {
    for h in handle_boxes(style, x, z, front_y, len, vertical, 1.0) {
        b.flat_box(&h, color);
    }
}

/// A drawer filling `cell`: a front panel before the body's front face and
/// an open tray `depth` deep behind it; slides out along −Y.
pub(crate) fn drawer(
    rng: &mut impl Rng,
    name: String,
    cell: Cell,
    front_y: f64,
    depth: f64,
    mut b: PartBuilder,
    style: FrontStyle,
    handle: HandleStyle,
    handle_color: [f32; 3],
) -> RawPart {
    let panel = aabb(
        [cell.x0 + GAP, front_y - FRONT, cell.z0 + GAP],
        [cell.x1 - GAP, front_y, cell.z1 - GAP],
    );
    front_panel(&mut b, &panel, style, [1.0; 3]);
    let (x0, x1) = (cell.x0 + 2.0 * GAP, cell.x1 - 2.0 * GAP);
    let (z0, z1) = (cell.z0 + 2.0 * GAP, cell.z0 + 2.0 * GAP + 0.75 * (cell.h() - 4.0 * GAP));
    let (y0, y1) = (front_y, front_y + depth);
    let inner = b.albedo().map(|c| (c * 1.1).min(1.0));
    for wall in [
        aabb([x0, y0, z0], [x1, y1, z0 + TRAY_WALL]),
        aabb([x0, y0, z0], [x0 + TRAY_WALL, y1, z1]),
        aabb([x1 - TRAY_WALL, y0, z0], [x1, y1, z1]),
        aabb([x0, y1 - TRAY_WALL, z0], [x1, y1, z1]),
    ] {
        b.flat_box(&wall, inner);
    }
    let len = (0.45 * cell.w()).clamp(0.05, 0.3);
    add_handle(
        &mut b,
        handle,
        cell.xc(),
        cell.zc() + 0.15 * cell.h(),
        front_y - FRONT,
        len,
        false,
        handle_color,
    );
    let max = depth * rng.random_range(0.6..0.85);
    RawPart { name, mesh: b.finish(), joint: Some(slide(-Vec3::y(), max)) }
}

/// A door covering `cell`, hinged on `edge` at the back face of the panel,
/// opening outwards (−Y).
pub(crate) fn door(
    rng: &mut impl Rng,
    name: String,
    cell: Cell,
    front_y: f64,
    edge: HingeEdge,
    mut b: PartBuilder,
    style: FrontStyle,
    handle: HandleStyle,
    handle_color: [f32; 3],
    max_angle: (f64, f64),
) -> RawPart {
    let panel = aabb(
        [cell.x0 + GAP, front_y - FRONT, cell.z0 + GAP],
        [cell.x1 - GAP, front_y, cell.z1 - GAP],
    );
    front_panel(&mut b, &panel, style, [1.0; 3]);
    let (lo, hi) = (panel.min(), panel.max());
    let inset = (0.1 * cell.w().min(cell.h())).clamp(0.025, 0.06);
    let (pivot, axis, hx, hz, vertical) = match edge {
        HingeEdge::Left => {
            (Vec3::new(lo.x, hi.y, cell.zc()), Vec3::z(), hi.x - inset, cell.zc(), true)
        }
        HingeEdge::Right => {
            (Vec3::new(hi.x, hi.y, cell.zc()), Vec3::z(), lo.x + inset, cell.zc(), true)
        }
        HingeEdge::Top => {
            (Vec3::new(cell.xc(), hi.y, hi.z), Vec3::x(), cell.xc(), lo.z + inset, false)
        }
        HingeEdge::Bottom => {
            (Vec3::new(cell.xc(), hi.y, lo.z), Vec3::x(), cell.xc(), hi.z - inset, false)
        }
    };
    let len = if vertical {
        (0.3 * cell.h()).clamp(0.05, 0.35)
    } else {
        (0.4 * cell.w()).clamp(0.05, 0.35)
    };
    add_handle(&mut b, handle, hx, hz, lo.y, len, vertical, handle_color);
    let max = rng.random_range(max_angle.0..max_angle.1);
    RawPart {
        name,
        mesh: b.finish(),
        joint: Some(hinge(panel.center, pivot, axis, -Vec3::y(), max)),
    }
}

/// The body: an open-front shell of outer size `w × d × h` standing on
/// `z = z0`, walls `wall` thick, with optional shelves / dividers at the
/// given heights. Returns the base's builder (more pieces may be added).
pub(crate) fn body(
    b: &mut PartBuilder,
    w: f64,
    d: f64,
    z0: f64,
    h: f64,
    wall: f64,
    dividers: &[f64],
) {
    let outer = aabb([-0.5 * w, -0.5 * d, z0], [0.5 * w, 0.5 * d, z0 + h]);
    for s in shell_slabs(&outer, wall, Open::Front) {
        b.textured_box(&s, [1.0; 3]);
    }
    for &z in dividers {
        b.textured_box(
            &aabb(
                [-0.5 * w + wall, -0.5 * d, z - 0.5 * wall],
                [0.5 * w - wall, 0.5 * d - wall, z + 0.5 * wall],
            ),
            [0.95; 3],
        );
    }
}

/// Four square legs of side `t` under the corners of a `w × d` body that
/// stands on `z0`.
fn add_legs(base: &mut PartBuilder, w: f64, d: f64, z0: f64, t: f64, color: [f32; 3]) {
    for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let (cx, cy) = (x * (0.5 * w - t), y * (0.5 * d - t));
        base.flat_box(
            &aabb([cx - 0.5 * t, cy - 0.5 * t, 0.0], [cx + 0.5 * t, cy + 0.5 * t, z0 + 0.001]),
            color,
        );
    }
}

fn handle_color(rng: &mut impl Rng) -> [f32; 3] {
    let g = pick(rng, &[0.15f32, 0.3, 0.7, 0.85]);
    [g, g, g * 1.02]
}

/// Cabinet with drawers: a body with a grid of 2–5 rows and 1–2 columns of
/// drawers.
pub(crate) fn drawer_cabinet(rng: &mut impl Rng) -> RawObject {
    let (w, d, h) =
        (rng.random_range(0.4..1.0), rng.random_range(0.4..0.6), rng.random_range(0.5..1.2));
    let wall = 0.018;
    let cols = if w > 0.7 && rng.random_bool(0.5) { 2 } else { 1 };
    // At most 7 drawers (P ≤ 8 with the base).
    let rows = rng.random_range(2..=((h / 0.14) as usize).clamp(2, 5)).min(7 / cols);
    let legs = rng.random_bool(0.4);
    let z0 = if legs { rng.random_range(0.05..0.15) } else { 0.0 };
    let surface = pick(rng, &[Surface::Wood, Surface::Wood, Surface::Plastic, Surface::Metal]);
    let mut base = builder(rng, surface, 0.5);
    let row_z: Vec<f64> =
        (0..=rows).map(|r| z0 + wall + (h - 2.0 * wall) * r as f64 / rows as f64).collect();
    body(&mut base, w, d, z0, h, wall, &row_z[1..rows]);
    if legs {
        add_legs(&mut base, w, d, z0, 0.04, [0.2; 3]);
    }
    let style = pick(rng, &[FrontStyle::Flat, FrontStyle::Framed]);
    let handle = pick(rng, &[HandleStyle::Bar, HandleStyle::Knob, HandleStyle::Strip]);
    let hc = handle_color(rng);
    let front_mat_same = rng.random_bool(0.6);
    let mut parts = vec![RawPart { name: "base".into(), mesh: base.finish(), joint: None }];
    let xs: Vec<f64> =
        (0..=cols).map(|c| -0.5 * w + wall + (w - 2.0 * wall) * c as f64 / cols as f64).collect();
    let front_surface = if front_mat_same { surface } else { Surface::Any };
    let shared_seed: u64 = rng.random();
    for r in 0..rows {
        for c in 0..cols {
            let cell = Cell { x0: xs[c], x1: xs[c + 1], z0: row_z[r], z1: row_z[r + 1] };
            let mut mrng =
                <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(shared_seed);
            let b = builder(&mut mrng, front_surface, 0.5);
            parts.push(drawer(
                rng,
                format!("drawer_{r}_{c}"),
                cell,
                -0.5 * d,
                d - wall - 0.02,
                b,
                style,
                handle,
                hc,
            ));
        }
    }
    RawObject { parts, requires: vec![] }
}

/// What fills one cell of a storage grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CellKind {
    Drawer,
    Door(HingeEdge),
    Flap,
    Fixed,
}

/// Storage furniture, compositional: a body (optionally on legs, with a top
/// plate) with rows of cells, each a drawer, a left- or right-hinged door, a
/// top-hinged flap or a fixed panel (1–7 movable parts); or a chest with a
/// top lid and optional drawers. Front and handle styles, materials and
/// proportions are drawn per object.
pub(crate) fn storage(rng: &mut impl Rng) -> RawObject {
    let chest = rng.random_bool(0.15);
    let (w, d) = (rng.random_range(0.4..1.6), rng.random_range(0.35..0.6));
    let h = if chest { rng.random_range(0.4..0.7) } else { rng.random_range(0.4..1.8) };
    let wall = rng.random_range(0.015..0.025);
    let legs = rng.random_bool(0.35);
    let z0 = if legs { rng.random_range(0.05..0.2) } else { 0.0 };
    let surface =
        pick(rng, &[Surface::Wood, Surface::Wood, Surface::Plastic, Surface::Metal, Surface::Any]);
    let mut base = builder(rng, surface, 0.6);
    let style = pick(rng, &[FrontStyle::Flat, FrontStyle::Framed]);
    let handle = pick(rng, &[HandleStyle::Bar, HandleStyle::Knob, HandleStyle::Strip]);
    let hc = handle_color(rng);
    let front_surface = if rng.random_bool(0.5) { surface } else { Surface::Any };
    let front_seed: u64 = rng.random();
    let front_builder = |_: &mut dyn rand::RngCore| {
        let mut mrng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(front_seed);
        builder(&mut mrng, front_surface, 0.6)
    };
    let mut movable: Vec<RawPart> = vec![];

    if chest {
        // A box open at the top with a lid hinged at the back edge.
        let outer = aabb([-0.5 * w, -0.5 * d, z0], [0.5 * w, 0.5 * d, z0 + h]);
        for s in shell_slabs(&outer, wall, Open::Top) {
            base.textured_box(&s, [1.0; 3]);
        }
        let mut lb = front_builder(rng);
        let t = wall * 1.2;
        let lid = aabb([-0.5 * w, -0.5 * d - 0.01, z0 + h], [0.5 * w, 0.5 * d, z0 + h + t]);
        lb.textured_box(&lid, [1.0; 3]);
        add_handle(
            &mut lb,
            handle,
            0.0,
            z0 + h + 0.5 * t,
            -0.5 * d - 0.01,
            0.2f64.min(0.4 * w),
            false,
            hc,
        );
        let max = rng.random_range(0.45..0.6) * std::f64::consts::PI;
        let joint = hinge(lid.center, Vec3::new(0.0, 0.5 * d, z0 + h), Vec3::x(), Vec3::z(), max);
        movable.push(RawPart { name: "lid".into(), mesh: lb.finish(), joint: Some(joint) });
    } else {
        let rows = rng.random_range(1..=((h / 0.2) as usize).clamp(1, 4));
        // Random row heights (proportions 1–2).
        let weights: Vec<f64> = (0..rows).map(|_| rng.random_range(1.0..2.0)).collect();
        let total: f64 = weights.iter().sum();
        let mut row_z = vec![z0 + wall];
        for wgt in &weights {
            let last = row_z[row_z.len() - 1];
            row_z.push(last + (h - 2.0 * wall) * wgt / total);
        }
        body(&mut base, w, d, z0, h, wall, &row_z[1..rows]);
        // First decide what fills each cell, then build: at most 7 movable
        // parts, and at least one.
        let mut budget = 7usize;
        let mut cells: Vec<(Cell, CellKind, String)> = vec![];
        for r in 0..rows {
            let row_h = row_z[r + 1] - row_z[r];
            let max_cols = ((w / 0.25) as usize).clamp(1, 3);
            let cols = rng.random_range(1..=max_cols);
            let xs: Vec<f64> = (0..=cols)
                .map(|c| -0.5 * w + wall + (w - 2.0 * wall) * c as f64 / cols as f64)
                .collect();
            // Drawers suit low rows, doors tall ones.
            let drawer_p = if row_h < 0.3 { 0.7 } else { 0.25 };
            for c in 0..cols {
                let cell = Cell { x0: xs[c], x1: xs[c + 1], z0: row_z[r], z1: row_z[r + 1] };
                let kind = if budget == 0 {
                    CellKind::Fixed
                } else if rng.random_bool(drawer_p) {
                    CellKind::Drawer
                } else {
                    let u: f64 = rng.random();
                    if u < 0.12 {
                        CellKind::Fixed
                    } else if u < 0.22 {
                        CellKind::Flap
                    } else {
                        // Outer columns hinge on the outside, inner ones at random.
                        let edge = if cols == 1 {
                            pick(rng, &[HingeEdge::Left, HingeEdge::Right])
                        } else if c == 0 {
                            HingeEdge::Left
                        } else if c == cols - 1 {
                            HingeEdge::Right
                        } else {
                            pick(rng, &[HingeEdge::Left, HingeEdge::Right])
                        };
                        CellKind::Door(edge)
                    }
                };
                if kind != CellKind::Fixed {
                    budget -= 1;
                }
                cells.push((cell, kind, format!("cell_{r}_{c}")));
            }
        }
        if cells.iter().all(|c| c.1 == CellKind::Fixed) {
            cells[0].1 = CellKind::Drawer;
        }
        let pi = std::f64::consts::PI;
        for (cell, kind, name) in cells {
            match kind {
                CellKind::Fixed => {
                    let panel = aabb(
                        [cell.x0 + GAP, -0.5 * d - FRONT, cell.z0 + GAP],
                        [cell.x1 - GAP, -0.5 * d, cell.z1 - GAP],
                    );
                    front_panel(&mut base, &panel, style, [0.95; 3]);
                }
                CellKind::Drawer => {
                    let b = front_builder(rng);
                    movable.push(drawer(
                        rng,
                        name,
                        cell,
                        -0.5 * d,
                        d - wall - 0.02,
                        b,
                        style,
                        handle,
                        hc,
                    ));
                }
                CellKind::Door(edge) => {
                    let b = front_builder(rng);
                    movable.push(door(
                        rng,
                        name,
                        cell,
                        -0.5 * d,
                        edge,
                        b,
                        style,
                        handle,
                        hc,
                        (0.4 * pi, 0.5 * pi),
                    ));
                }
                CellKind::Flap => {
                    let b = front_builder(rng);
                    movable.push(door(
                        rng,
                        name,
                        cell,
                        -0.5 * d,
                        HingeEdge::Top,
                        b,
                        style,
                        handle,
                        hc,
                        (0.3 * pi, 0.45 * pi),
                    ));
                }
            }
        }
        if rng.random_bool(0.5) {
            let o = rng.random_range(0.0..0.03);
            base.textured_box(
                &aabb(
                    [-0.5 * w - o, -0.5 * d - o - FRONT, z0 + h],
                    [0.5 * w + o, 0.5 * d + o, z0 + h + 0.025],
                ),
                [1.0; 3],
            );
        }
    }
    if legs {
        let t = rng.random_range(0.03..0.06);
        add_legs(&mut base, w, d, z0, t, hc);
    }
    let mut parts = vec![RawPart { name: "base".into(), mesh: base.finish(), joint: None }];
    parts.extend(movable);
    RawObject { parts, requires: vec![] }
}
