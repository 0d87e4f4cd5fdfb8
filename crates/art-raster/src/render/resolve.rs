//! The resolve pass: turns the two sample grids into a [`Render`]: colour
//! and coverage box-filtered from the supersamples (each visible triangle
//! shaded once per pixel, at the centroid of its samples there), depth and
//! part from the pixel-centre samples.

use super::{dot, Albedo, MeshInstance, Prim, Render, Renderer};
use art_core::camera::Intrinsics;

impl Renderer {
    pub(super) fn resolve(
        &self,
        instances: &[MeshInstance],
        k: &Intrinsics,
        s: usize,
        bg: [f32; 3],
        out: &mut Render,
    ) {
        let (w, h) = (k.width as usize, k.height as usize);
        out.clear(w as u32, h as u32, bg);
        let shade =
            |id: u32, x: f32, y: f32| self.shade(instances, &self.prims[id as usize - 1], x, y);
        if let Some([x0, y0, x1, y1]) = self.samples.dirty {
            let gw = self.samples.width;
            let ids = &self.samples.id;
            let ns = (s * s) as f32;
            let inv_ns = 1.0 / ns;
            // Box filter and composite: `sum` is the shaded colour summed over
            // the `covered` samples.
            let mut put = |o: usize, sum: [f32; 3], covered: usize| {
                let a = covered as f32 * inv_ns;
                out.alpha[o] = a;
                for ch in 0..3 {
                    out.rgb[3 * o + ch] = (sum[ch] * inv_ns + (1.0 - a) * bg[ch]).clamp(0.0, 1.0);
                }
            };
            let mut groups: Vec<(u32, u32, f32, f32)> = Vec::with_capacity(s * s);
            for py in y0 / s..=y1 / s {
                let rows = &ids[py * s * gw..(py + 1) * s * gw];
                for px in x0 / s..=x1 / s {
                    let o = py * w + px;
                    let (cx, cy) = (px as f32 + 0.5, py as f32 + 0.5);
                    if s == 2 {
                        let (a, b) = (rows[2 * px], rows[2 * px + 1]);
                        let (c, d) = (rows[gw + 2 * px], rows[gw + 2 * px + 1]);
                        if a | b | c | d == 0 {
                            continue;
                        }
                        if a == b && a == c && a == d {
                            put(o, shade(a, cx, cy).map(|v| v * 4.0), 4);
                            continue;
                        }
                    } else {
                        let first = rows[px * s];
                        let uniform = (0..s).all(|j| {
                            rows[j * gw + px * s..j * gw + px * s + s].iter().all(|&i| i == first)
                        });
                        if uniform {
                            if first != 0 {
                                put(o, shade(first, cx, cy).map(|v| v * ns), s * s);
                            }
                            continue;
                        }
                    }
                    // Several triangles (or some background) in this pixel:
                    // shade each once, at the centroid of its samples.
                    groups.clear();
                    for j in 0..s {
                        for i in 0..s {
                            let id = rows[j * gw + px * s + i];
                            if id == 0 {
                                continue;
                            }
                            let (x, y) = (i as f32, j as f32);
                            match groups.iter_mut().find(|g| g.0 == id) {
                                Some(g) => *g = (id, g.1 + 1, g.2 + x, g.3 + y),
                                None => groups.push((id, 1, x, y)),
                            }
                        }
                    }
                    let (mut sum, mut covered) = ([0.0f32; 3], 0);
                    for &(id, n, sx, sy) in &groups {
                        let nf = n as f32;
                        let x = px as f32 + (sx / nf + 0.5) / s as f32;
                        let y = py as f32 + (sy / nf + 0.5) / s as f32;
                        let c = shade(id, x, y);
                        for ch in 0..3 {
                            sum[ch] += c[ch] * nf;
                        }
                        covered += n as usize;
                    }
                    put(o, sum, covered);
                }
            }
        }
        // Depth and part at the pixel centres.
        if let Some([x0, y0, x1, y1]) = self.centres.dirty {
            for py in y0..=y1 {
                let dy = -(py as f64 + 0.5 - k.cy) / k.fl_y;
                for px in x0..=x1 {
                    let o = py * w + px;
                    let id = self.centres.id[o];
                    if id == 0 {
                        continue;
                    }
                    let prim = &self.prims[id as usize - 1];
                    out.part[o] = prim.part;
                    let d = [(px as f64 + 0.5 - k.cx) / k.fl_x, dy, -1.0];
                    // Ray–plane intersection: the exact depth of the triangle's
                    // plane (the z-buffer's 1/w as a fallback, edge-on).
                    let t = prim.plane_d / dot(&prim.plane_n, &d);
                    let t =
                        if t.is_finite() && t > 0.0 { t } else { 1.0 / self.centres.iw[o] as f64 };
                    out.depth[o] = (t * dot(&d, &d).sqrt()) as f32;
                }
            }
        }
    }

    /// Shaded colour of `prim` at pixel position `(x, y)`.
    #[inline]
    fn shade(&self, instances: &[MeshInstance], prim: &Prim, x: f32, y: f32) -> [f32; 3] {
        if let Albedo::Flat(c) = prim.albedo {
            return c;
        }
        let (dx, dy) = (x - prim.origin[0], y - prim.origin[1]);
        let eval = |p: &[f32; 3]| p[0] + p[1] * dx + p[2] * dy;
        let iw = eval(&prim.planes[0]);
        let inv = if iw > 0.0 { 1.0 / iw } else { 0.0 };
        let texture = match (prim.albedo, &instances[prim.instance as usize].mesh.texture) {
            (Albedo::Texture | Albedo::TextureColors, Some(t)) => {
                crate::texture::sample(t, eval(&prim.planes[1]) * inv, eval(&prim.planes[2]) * inv)
            }
            _ => [1.0; 3],
        };
        let albedo: [f32; 3] = match prim.albedo {
            Albedo::Colors | Albedo::TextureColors => {
                std::array::from_fn(|ch| texture[ch] * eval(&prim.planes[3 + ch]) * inv)
            }
            _ => texture,
        };
        std::array::from_fn(|ch| {
            (prim.base[ch] * albedo[ch] * prim.shade + prim.highlight).clamp(0.0, 1.0)
        })
    }
}
