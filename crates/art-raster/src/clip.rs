//! Clipping in the camera frame: against the near plane, and against a guard
//! band far outside the image (which only keeps snapped coordinates small
//! enough for exact integer edge functions; it never cuts visible pixels).
//!
//! Intersections are always computed from the inside vertex towards the
//! outside one, so two triangles sharing a clipped edge get bit-identical new
//! vertices and stay watertight.

use art_core::camera::Intrinsics;

/// A vertex in the camera frame (camera looks down −Z) with its attributes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct ClipVert {
    pub p: [f64; 3],
    pub uv: [f32; 2],
    pub col: [f32; 3],
}

/// The largest polygon clipping a triangle against [`N_PLANES`] planes makes.
pub(crate) const MAX_POLY: usize = 3 + N_PLANES;
const N_PLANES: usize = 5;

/// Clip planes `a·x + b·y + c·z + d ≥ 0` (inside): near, then the guard band
/// on the left, right, top and bottom.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClipPlanes {
    planes: [[f64; 4]; N_PLANES],
}

impl ClipPlanes {
    /// `guard`: how far (in pixels) outside the image the guard band lies.
    pub(crate) fn new(k: &Intrinsics, near: f64, guard: f64) -> Self {
        let (w, h) = (k.width as f64, k.height as f64);
        // With view depth w = −z: px = cx + fx·x/w, py = cy − fy·y/w.
        ClipPlanes {
            planes: [
                [0.0, 0.0, -1.0, -near],                  // w ≥ near
                [k.fl_x, 0.0, -(k.cx + guard), 0.0],      // px ≥ −guard
                [-k.fl_x, 0.0, -(w + guard - k.cx), 0.0], // px ≤ w + guard
                [0.0, -k.fl_y, -(k.cy + guard), 0.0],     // py ≥ −guard
                [0.0, k.fl_y, -(h + guard - k.cy), 0.0],  // py ≤ h + guard
            ],
        }
    }

    fn dist(&self, plane: usize, p: &[f64; 3]) -> f64 {
        let q = &self.planes[plane];
        q[0] * p[0] + q[1] * p[1] + q[2] * p[2] + q[3]
    }

    /// Bit `i` set where the point is outside plane `i` (NaN counts as outside).
    pub(crate) fn outcode(&self, p: &[f64; 3]) -> u8 {
        let mut code = 0u8;
        for i in 0..N_PLANES {
            let d = self.dist(i, p);
            if d.is_nan() || d < 0.0 {
                code |= 1 << i;
            }
        }
        code
    }

    /// Clips the triangle against the planes in `mask` (Sutherland–Hodgman);
    /// writes the convex polygon into `out` and returns its vertex count
    /// (0 when nothing is left).
    pub(crate) fn clip(
        &self,
        tri: [ClipVert; 3],
        mask: u8,
        out: &mut [ClipVert; MAX_POLY],
    ) -> usize {
        let mut buf = [ClipVert::default(); MAX_POLY];
        out[..3].copy_from_slice(&tri);
        let mut n = 3;
        for plane in 0..N_PLANES {
            if mask & (1 << plane) == 0 {
                continue;
            }
            buf[..n].copy_from_slice(&out[..n]);
            let mut m = 0;
            for i in 0..n {
                let (a, b) = (buf[i], buf[(i + 1) % n]);
                let (da, db) = (self.dist(plane, &a.p), self.dist(plane, &b.p));
                let (a_in, b_in) = (da >= 0.0, db >= 0.0);
                if a_in {
                    out[m] = a;
                    m += 1;
                }
                if a_in != b_in {
                    let (vi, di, vo, dout) = if a_in { (a, da, b, db) } else { (b, db, a, da) };
                    out[m] = lerp(&vi, &vo, di / (di - dout));
                    m += 1;
                }
            }
            n = m;
            if n < 3 {
                return 0;
            }
        }
        n
    }
}

fn lerp(a: &ClipVert, b: &ClipVert, t: f64) -> ClipVert {
    let tf = t as f32;
    ClipVert {
        p: std::array::from_fn(|k| a.p[k] + (b.p[k] - a.p[k]) * t),
        uv: std::array::from_fn(|k| a.uv[k] + (b.uv[k] - a.uv[k]) * tf),
        col: std::array::from_fn(|k| a.col[k] + (b.col[k] - a.col[k]) * tf),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> ClipVert {
        ClipVert { p: [x, y, z], uv: [x as f32, y as f32], col: [0.0; 3] }
    }

    #[test]
    fn near_plane_cuts_a_triangle_crossing_behind_the_camera() {
        let k = Intrinsics::from_fov(64, 64, 1.0);
        let planes = ClipPlanes::new(&k, 0.1, 1000.0);
        // One vertex behind the camera (z > 0), two in front.
        let tri = [v(0.0, 0.0, 1.0), v(0.5, 0.0, -2.0), v(-0.5, 0.1, -2.0)];
        let code =
            planes.outcode(&tri[0].p) | planes.outcode(&tri[1].p) | planes.outcode(&tri[2].p);
        assert_eq!(code & 1, 1);
        let mut out = [ClipVert::default(); MAX_POLY];
        let n = planes.clip(tri, code, &mut out);
        assert_eq!(n, 4);
        for q in &out[..n] {
            assert!(-q.p[2] >= 0.1 - 1e-12, "{:?}", q.p);
            // Attributes follow the position (uv = (x, y) here).
            assert!((q.uv[0] as f64 - q.p[0]).abs() < 1e-6);
        }
        // Fully behind: nothing left.
        let behind = [v(0.0, 0.0, 1.0), v(1.0, 0.0, 1.0), v(0.0, 1.0, 0.05)];
        assert_eq!(planes.clip(behind, 1, &mut out), 0);
    }

    #[test]
    fn shared_edge_clips_to_identical_vertices() {
        let k = Intrinsics::from_fov(64, 64, 1.0);
        let planes = ClipPlanes::new(&k, 0.1, 1000.0);
        let (a, b) = (v(0.3, 0.1, 0.7), v(-0.2, 0.05, -3.0));
        let t1 = [a, b, v(1.0, 0.0, -2.0)];
        let t2 = [b, a, v(-1.0, 0.5, -2.0)];
        let (mut o1, mut o2) = ([ClipVert::default(); MAX_POLY], [ClipVert::default(); MAX_POLY]);
        let n1 = planes.clip(t1, 1, &mut o1);
        let n2 = planes.clip(t2, 1, &mut o2);
        let on_edge = |o: &[ClipVert]| -> Vec<[f64; 3]> {
            o.iter().filter(|q| (-q.p[2] - 0.1).abs() < 1e-9).map(|q| q.p).collect()
        };
        let (e1, e2) = (on_edge(&o1[..n1]), on_edge(&o2[..n2]));
        assert!(e1.iter().any(|p| e2.contains(p)), "{e1:?} vs {e2:?}");
    }
}
