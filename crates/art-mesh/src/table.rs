//! The marching-cubes case table, generated from the cube's faces instead of
//! being typed in.
//!
//! Corner `c` of a cell is at offset `(c & 1, c >> 1 & 1, c >> 2 & 1)` (x
//! fastest, as [`art_core::Aabb::corners`]); a case is the 8-bit mask of the
//! corners that are *inside* (field `< 0`). Edge `a·4 + k` runs along axis `a`
//! from the corner whose bit `a` is 0; `k` holds the bits of the two other
//! axes (lower axis first).
//!
//! For each case:
//!
//! 1. Every face is walked counter-clockwise as seen from outside the cube.
//!    A sign change from outside to inside is an *entry* crossing, from
//!    inside to outside an *exit*. A face has 0, 2 or 4 crossings; each entry
//!    is joined to one exit by a directed segment `entry → exit`. With 2
//!    crossings there is one choice. With 4 (the ambiguous, diagonal face)
//!    the [`AmbiguousFace`] rule decides, and it looks only at the face's own
//!    corner signs, so the two cells sharing a face draw the same segments
//!    (in opposite directions, as they see the face from opposite sides):
//!    the surface is watertight across cells.
//! 2. Each crossing lies on two faces, entering on one and leaving on the
//!    other, so the segments chain into closed loops.
//! 3. Each loop is triangulated keeping its direction, which puts the
//!    triangle normals on the outside (positive) side. Of all the
//!    triangulations of a loop, the one whose worst triangle (at edge
//!    midpoints) is best is taken, among those whose diagonals never join
//!    two crossings on the same cube face: such a diagonal could also be
//!    drawn by the neighbouring cell and give an edge of four triangles.

use std::sync::OnceLock;

/// How a face whose inside corners are diagonally opposite is cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AmbiguousFace {
    /// The two inside corners are connected through the face centre (the
    /// inside phase is connected; thin solid features stay in one piece).
    JoinInside,
    /// Each inside corner is cut off on its own.
    SeparateInside,
}

/// The rule used by [`case_table`] and so by the marching cubes.
pub const FACE_RULE: AmbiguousFace = AmbiguousFace::JoinInside;

/// The 12 edges as (start corner, end corner), `end = start | 1 << axis`.
pub const EDGE_CORNERS: [[u8; 2]; 12] = edge_corners();

const fn edge_corners() -> [[u8; 2]; 12] {
    let mut out = [[0u8; 2]; 12];
    let mut a = 0;
    while a < 3 {
        let (o1, o2) = if a == 0 {
            (1, 2)
        } else if a == 1 {
            (0, 2)
        } else {
            (0, 1)
        };
        let mut k = 0;
        while k < 4 {
            let start = ((k & 1) << o1) | ((k >> 1) << o2);
            out[a * 4 + k] = [start as u8, (start | 1 << a) as u8];
            k += 1;
        }
        a += 1;
    }
    out
}

/// The edge joining corners `a` and `b` (which must differ in one bit).
pub fn edge_between(a: u8, b: u8) -> u8 {
    let axis = (a ^ b).trailing_zeros() as usize;
    let lo = a.min(b);
    let (o1, o2) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let k = ((lo >> o1) & 1) | (((lo >> o2) & 1) << 1);
    (axis * 4) as u8 + k
}

/// The six faces, each as its four corners counter-clockwise seen from
/// outside the cube. Face `2·axis + side` lies at `axis = side`.
pub const FACES: [[u8; 4]; 6] = faces();

const fn faces() -> [[u8; 4]; 6] {
    let mut out = [[0u8; 4]; 6];
    let mut a = 0;
    while a < 3 {
        let b = (a + 1) % 3;
        let c = (a + 2) % 3;
        // (u_b, u_c) counter-clockwise around +e_a, since e_b × e_c = e_a.
        let ccw = [(0, 0), (1, 0), (1, 1), (0, 1)];
        let mut side = 0;
        while side < 2 {
            let mut i = 0;
            while i < 4 {
                // At side 0 the outward normal is −e_a: reverse the order.
                let (ub, uc) = if side == 1 { ccw[i] } else { ccw[(4 - i) % 4] };
                out[2 * a + side][i] = ((side << a) | (ub << b) | (uc << c)) as u8;
                i += 1;
            }
            side += 1;
        }
        a += 1;
    }
    out
}

/// Bit mask of the (two) faces an edge lies on.
fn edge_faces(e: u8) -> u8 {
    let [c0, c1] = EDGE_CORNERS[e as usize];
    let mut mask = 0;
    for (f, face) in FACES.iter().enumerate() {
        if face.contains(&c0) && face.contains(&c1) {
            mask |= 1 << f;
        }
    }
    mask
}

/// The corner's position in the unit cube.
pub fn corner_position(c: u8) -> [f64; 3] {
    [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64]
}

/// The midpoint of an edge in the unit cube.
pub fn edge_midpoint(e: u8) -> [f64; 3] {
    let [a, b] = EDGE_CORNERS[e as usize].map(corner_position);
    std::array::from_fn(|k| 0.5 * (a[k] + b[k]))
}

/// One directed iso-segment on a face: from the entry crossing to the exit
/// crossing (edge ids).
pub type Segment = [u8; 2];

/// The directed segments a case draws on one face (see the module docs).
pub fn face_segments(case: u8, face: usize, rule: AmbiguousFace) -> Vec<Segment> {
    let inside = |c: u8| (case >> c) & 1 == 1;
    let cyc = FACES[face];
    // (edge, is_entry) in counter-clockwise order.
    let mut crossings: Vec<(u8, bool)> = Vec::with_capacity(4);
    for i in 0..4 {
        let (a, b) = (cyc[i], cyc[(i + 1) % 4]);
        if inside(a) != inside(b) {
            crossings.push((edge_between(a, b), inside(b)));
        }
    }
    let n = crossings.len();
    let mut out = Vec::with_capacity(n / 2);
    for (p, &(edge, is_entry)) in crossings.iter().enumerate() {
        if !is_entry {
            continue;
        }
        // Crossings alternate entry/exit, so both neighbours are exits.
        let partner = match rule {
            AmbiguousFace::SeparateInside => crossings[(p + 1) % n].0,
            AmbiguousFace::JoinInside => crossings[(p + n - 1) % n].0,
        };
        out.push([edge, partner]);
    }
    out
}

/// The iso-loops of a case: each a cycle of edge ids, in segment direction.
pub fn case_loops(case: u8, rule: AmbiguousFace) -> Vec<Vec<u8>> {
    let mut next = [u8::MAX; 12];
    for f in 0..6 {
        for [from, to] in face_segments(case, f, rule) {
            debug_assert_eq!(next[from as usize], u8::MAX);
            next[from as usize] = to;
        }
    }
    let mut seen = [false; 12];
    let mut loops = Vec::new();
    for start in 0..12u8 {
        if next[start as usize] == u8::MAX || seen[start as usize] {
            continue;
        }
        let mut lp = Vec::new();
        let mut e = start;
        while !seen[e as usize] {
            seen[e as usize] = true;
            lp.push(e);
            e = next[e as usize];
        }
        loops.push(lp);
    }
    loops
}

fn triangle_quality(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let sub = |p: [f64; 3], q: [f64; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
    let (u, v, w) = (sub(b, a), sub(c, a), sub(c, b));
    let cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let area2 = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
    let l2: f64 = [u, v, w].iter().map(|d| d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sum();
    // 1 for an equilateral triangle, 0 for a degenerate one.
    2.0 * 3f64.sqrt() * area2 / l2
}

/// Triangulates one loop (see the module docs). Returns triangles of edge
/// ids; `strict` forbids same-face diagonals.
fn triangulate_loop(lp: &[u8], strict: bool) -> Option<Vec<[u8; 3]>> {
    let n = lp.len();
    if n < 3 {
        return None;
    }
    let pos: Vec<[f64; 3]> = lp.iter().map(|&e| edge_midpoint(e)).collect();
    let allowed = |i: usize, j: usize| {
        // Polygon sides are always fine; diagonals must not share a face.
        j == i + 1
            || (i == 0 && j == n - 1)
            || !strict
            || edge_faces(lp[i]) & edge_faces(lp[j]) == 0
    };
    // best[i][j]: the best worst-quality of triangulating the sub-polygon
    // i..=j (NEG_INFINITY: impossible), choice[i][j] the apex used.
    let mut best = vec![vec![f64::NEG_INFINITY; n]; n];
    let mut choice = vec![vec![usize::MAX; n]; n];
    for i in 0..n - 1 {
        best[i][i + 1] = f64::INFINITY;
    }
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            if !allowed(i, j) {
                continue;
            }
            for k in i + 1..j {
                let q = triangle_quality(pos[i], pos[k], pos[j]).min(best[i][k]).min(best[k][j]);
                if q > best[i][j] + 1e-12 {
                    best[i][j] = q;
                    choice[i][j] = k;
                }
            }
        }
    }
    if best[0][n - 1] == f64::NEG_INFINITY {
        return None;
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let k = choice[i][j];
        out.push([lp[i], lp[k], lp[j]]);
        stack.push((k, j));
        stack.push((i, k));
    }
    Some(out)
}

/// The triangles of one case, as edge-id triples, oriented with the normal
/// pointing from the inside corners to the outside ones.
pub fn case_triangles(case: u8, rule: AmbiguousFace) -> Vec<[u8; 3]> {
    let mut out = Vec::new();
    for lp in case_loops(case, rule) {
        let tris = triangulate_loop(&lp, true).or_else(|| triangulate_loop(&lp, false));
        out.extend(tris.unwrap_or_default());
    }
    out
}

/// All 256 cases, flattened.
#[derive(Debug, Clone)]
pub struct CaseTable {
    offsets: [u16; 257],
    triangles: Vec<[u8; 3]>,
}

impl CaseTable {
    /// Builds the table for a face rule.
    pub fn build(rule: AmbiguousFace) -> CaseTable {
        let mut offsets = [0u16; 257];
        let mut triangles = Vec::new();
        for case in 0..256usize {
            triangles.extend(case_triangles(case as u8, rule));
            offsets[case + 1] = triangles.len() as u16;
        }
        CaseTable { offsets, triangles }
    }

    /// The triangles (edge-id triples) of a case.
    pub fn triangles(&self, case: u8) -> &[[u8; 3]] {
        let c = case as usize;
        &self.triangles[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }

    /// The largest number of triangles of any case.
    pub fn max_triangles(&self) -> usize {
        (0..256).map(|c| (self.offsets[c + 1] - self.offsets[c]) as usize).max().unwrap_or(0)
    }
}

/// The table for [`FACE_RULE`], built on first use.
pub fn case_table() -> &'static CaseTable {
    static TABLE: OnceLock<CaseTable> = OnceLock::new();
    TABLE.get_or_init(|| CaseTable::build(FACE_RULE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    const RULES: [AmbiguousFace; 2] = [AmbiguousFace::JoinInside, AmbiguousFace::SeparateInside];

    /// Vertex ids of the per-case closed surface: corners 0..8, crossings
    /// 8 + edge.
    fn vertex_position(v: u8) -> [f64; 3] {
        if v < 8 {
            corner_position(v)
        } else {
            edge_midpoint(v - 8)
        }
    }

    /// The polygons of the region of one face on the given side (inside when
    /// `want_inside`), counter-clockwise seen from outside the cube, closed
    /// along the iso-segments.
    fn face_regions(case: u8, face: usize, rule: AmbiguousFace, want_inside: bool) -> Vec<Vec<u8>> {
        let inside = |c: u8| (case >> c) & 1 == 1;
        let cyc = FACES[face];
        // The face boundary as a cyclic sequence of vertex ids.
        let mut boundary: Vec<u8> = Vec::new();
        for i in 0..4 {
            let (a, b) = (cyc[i], cyc[(i + 1) % 4]);
            boundary.push(a);
            if inside(a) != inside(b) {
                boundary.push(8 + edge_between(a, b));
            }
        }
        // Segments as a jump table: from the crossing where the boundary
        // walk leaves the wanted region to where it comes back.
        let mut jump: HashMap<u8, u8> = HashMap::new();
        for [entry, exit] in face_segments(case, face, rule) {
            if want_inside {
                jump.insert(8 + exit, 8 + entry);
            } else {
                jump.insert(8 + entry, 8 + exit);
            }
        }
        let m = boundary.len();
        let at = |v: u8| boundary.iter().position(|&b| b == v).unwrap_or(0);
        let mut used = vec![false; m];
        let mut regions = Vec::new();
        for s in 0..m {
            let v = boundary[s];
            if v >= 8 || inside(v) != want_inside || used[s] {
                continue;
            }
            let mut poly = Vec::new();
            let mut p = s;
            loop {
                used[p] = true;
                poly.push(boundary[p]);
                let cur = boundary[p];
                p = match jump.get(&cur) {
                    Some(&to) => {
                        poly.push(to);
                        (at(to) + 1) % m
                    }
                    None => (p + 1) % m,
                };
                if p == s {
                    break;
                }
            }
            regions.push(poly);
        }
        regions
    }

    fn signed_volume(polys: &[Vec<u8>]) -> f64 {
        let mut v = 0.0;
        for poly in polys {
            let a = vertex_position(poly[0]);
            for w in poly[1..].windows(2) {
                let (b, c) = (vertex_position(w[0]), vertex_position(w[1]));
                let bxc = [
                    b[1] * c[2] - b[2] * c[1],
                    b[2] * c[0] - b[0] * c[2],
                    b[0] * c[1] - b[1] * c[0],
                ];
                v += (a[0] * bxc[0] + a[1] * bxc[1] + a[2] * bxc[2]) / 6.0;
            }
        }
        v
    }

    /// Every directed edge is matched by exactly one reversed edge.
    fn assert_closed(polys: &[Vec<u8>], what: &str) {
        let mut count: HashMap<(u8, u8), i32> = HashMap::new();
        for poly in polys {
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                *count.entry((a, b)).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &count {
            assert_eq!(n, 1, "{what}: directed edge {a}->{b} used {n} times");
            assert_eq!(count.get(&(b, a)), Some(&1), "{what}: edge {a}->{b} unmatched");
        }
    }

    #[test]
    fn edges_and_faces_are_consistent() {
        for (e, [a, b]) in EDGE_CORNERS.iter().enumerate() {
            assert_eq!((a ^ b).count_ones(), 1);
            assert_eq!(edge_between(*a, *b) as usize, e);
            assert_eq!(edge_between(*b, *a) as usize, e);
            assert_eq!(edge_faces(e as u8).count_ones(), 2);
        }
        // Counter-clockwise from outside: (p1 − p0) × (p2 − p0) is outward.
        for (f, face) in FACES.iter().enumerate() {
            let [p0, p1, p2] = [face[0], face[1], face[2]].map(corner_position);
            let (u, v) = (
                [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]],
                [p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]],
            );
            let n =
                [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
            let axis = f / 2;
            let outward = if f % 2 == 1 { 1.0 } else { -1.0 };
            assert_eq!(n[axis], outward, "face {f}");
        }
    }

    #[test]
    fn triangles_lie_on_sign_changing_edges() {
        for rule in RULES {
            let table = CaseTable::build(rule);
            for case in 0..=255u8 {
                for tri in table.triangles(case) {
                    assert!(tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2]);
                    for &e in tri {
                        let [a, b] = EDGE_CORNERS[e as usize];
                        assert_ne!((case >> a) & 1, (case >> b) & 1, "case {case} edge {e}");
                    }
                }
                // Each sign-changing edge carries a vertex.
                let used: std::collections::HashSet<u8> =
                    table.triangles(case).iter().flatten().copied().collect();
                let changing = (0..12u8)
                    .filter(|&e| {
                        let [a, b] = EDGE_CORNERS[e as usize];
                        (case >> a) & 1 != (case >> b) & 1
                    })
                    .count();
                assert_eq!(used.len(), changing, "case {case}");
            }
            assert!(table.max_triangles() <= 5, "{rule:?}: {}", table.max_triangles());
            assert!(table.triangles(0).is_empty() && table.triangles(255).is_empty());
        }
    }

    /// The case's triangles together with the inside parts of the cube faces
    /// bound the inside region: closed, outward (positive volume); the same
    /// with the outside parts bounds the outside region, and the two volumes
    /// add up to the cube's.
    #[test]
    fn every_case_closes_with_the_cube_faces() {
        for rule in RULES {
            let table = CaseTable::build(rule);
            for case in 0..=255u8 {
                let tris: Vec<Vec<u8>> = table
                    .triangles(case)
                    .iter()
                    .map(|t| t.iter().map(|e| e + 8).collect())
                    .collect();
                let mut inside = tris.clone();
                let mut outside: Vec<Vec<u8>> =
                    tris.iter().map(|t| t.iter().rev().copied().collect()).collect();
                for f in 0..6 {
                    inside.extend(face_regions(case, f, rule, true));
                    outside.extend(face_regions(case, f, rule, false));
                }
                assert_closed(&inside, &format!("{rule:?} case {case} inside"));
                assert_closed(&outside, &format!("{rule:?} case {case} outside"));
                let (vi, vo) = (signed_volume(&inside), signed_volume(&outside));
                let n_in = case.count_ones();
                if n_in > 0 {
                    assert!(vi > 0.0, "{rule:?} case {case}: inside volume {vi}");
                }
                if n_in < 8 {
                    assert!(vo > 0.0, "{rule:?} case {case}: outside volume {vo}");
                }
                assert!((vi + vo - 1.0).abs() < 1e-12, "{rule:?} case {case}: {vi} + {vo}");
            }
        }
    }

    /// No diagonal of a loop's triangulation joins two crossings of one face
    /// (which a neighbouring cell could also draw).
    #[test]
    fn diagonals_stay_inside_the_cell() {
        for rule in RULES {
            for case in 0..=255u8 {
                for lp in case_loops(case, rule) {
                    assert!(
                        triangulate_loop(&lp, true).is_some(),
                        "{rule:?} case {case} loop {lp:?}"
                    );
                }
            }
        }
    }

    /// The ambiguous face rule depends only on the face: the two cells that
    /// share a face draw the same segments, reversed.
    #[test]
    fn neighbouring_cells_agree_on_shared_faces() {
        for rule in RULES {
            for case in 0..=255u8 {
                for axis in 0..3 {
                    // The neighbour across the face `axis = 1`: its corners
                    // with bit `axis` = 0 are this cell's with bit = 1.
                    for other in 0..=255u8 {
                        let mut agree = true;
                        for c in 0..8u8 {
                            if (c >> axis) & 1 == 1 {
                                let nc = c & !(1 << axis);
                                agree &= (case >> c) & 1 == (other >> nc) & 1;
                            }
                        }
                        if !agree {
                            continue;
                        }
                        let shift = |e: u8| {
                            let [a, b] = EDGE_CORNERS[e as usize];
                            edge_between(a & !(1 << axis), b & !(1 << axis))
                        };
                        let mut mine: Vec<[u8; 2]> = face_segments(case, 2 * axis + 1, rule)
                            .iter()
                            .map(|s| [shift(s[1]), shift(s[0])])
                            .collect();
                        let mut theirs = face_segments(other, 2 * axis, rule);
                        mine.sort_unstable();
                        theirs.sort_unstable();
                        assert_eq!(mine, theirs, "{rule:?} case {case} / {other} axis {axis}");
                    }
                }
            }
        }
    }
}
