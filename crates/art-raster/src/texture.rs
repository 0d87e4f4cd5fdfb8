//! Bilinear texture lookup: [`art_core::Texture::sample`] (the same texel
//! addressing and weights, equal up to float rounding; checked by a test)
//! without its library calls, integer remainders and per-texel divisions,
//! which dominate the cost of shading textured pixels.

use art_core::Texture;

/// `t.sample(u, v)` (up to rounding) for a non-empty texture.
#[inline]
pub(crate) fn sample(t: &Texture, u: f32, v: f32) -> [f32; 3] {
    let (w, h) = (t.width as f32, t.height as f32);
    // rem_euclid and floor are library calls on baseline x86-64; these fast
    // paths give identical results.
    let frac = |a: f32| if (0.0..1.0).contains(&a) { a } else { a.rem_euclid(1.0) };
    let floor = |a: f32| if (0.0..8_388_608.0).contains(&a) { a as i32 as f32 } else { a.floor() };
    let x = frac(u) * w - 0.5;
    let y = (1.0 - frac(v)) * h - 0.5;
    let (x0, y0) = (floor(x), floor(y));
    let (fx, fy) = (x - x0, y - y0);
    // x ∈ [−0.5, w − 0.5] and y ∈ [−0.5, h − 0.5], so the texel indices are
    // in [−1, w] and [−1, h]: one conditional wrap is the Euclidean remainder.
    let wrap = |i: i64, n: i64| {
        if i < 0 {
            i + n
        } else if i >= n {
            i - n
        } else {
            i
        }
    };
    let (wi, hi) = (t.width as i64, t.height as i64);
    let (xa, xb) = (wrap(x0 as i64, wi) as usize, wrap(x0 as i64 + 1, wi) as usize);
    let (ya, yb) = (wrap(y0 as i64, hi) as usize, wrap(y0 as i64 + 1, hi) as usize);
    let row = t.width as usize * 3;
    let px = |xi: usize, yi: usize| -> [f32; 3] {
        let i = yi * row + xi * 3;
        match t.rgb.get(i..i + 3) {
            Some(p) => [p[0] as f32, p[1] as f32, p[2] as f32],
            None => [0.0; 3],
        }
    };
    let (a, b, c, d) = (px(xa, ya), px(xb, ya), px(xa, yb), px(xb, yb));
    // Blend the 8-bit values, then scale once (the core sampler scales each
    // texel first: the same value up to rounding).
    std::array::from_fn(|k| {
        ((a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy)
            * (1.0 / 255.0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_core_sampler() {
        let mut st = 3u64;
        let mut rnd = || {
            st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        for (w, h) in [(1u32, 1u32), (2, 3), (7, 5), (64, 64)] {
            let rgb = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
            let t = Texture { width: w, height: h, rgb };
            let mut uvs: Vec<(f32, f32)> = (0..2000)
                .map(|_| (((rnd() - 0.5) * 6.0) as f32, ((rnd() - 0.5) * 6.0) as f32))
                .collect();
            uvs.extend([(0.0, 0.0), (1.0, 1.0), (-1e-9, -1e-9), (0.999_999_9, 1e-9), (-3.0, 2.0)]);
            for (u, v) in uvs {
                let (a, b) = (sample(&t, u, v), t.sample(u, v));
                assert!(
                    (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6),
                    "{w}x{h} at ({u}, {v}): {a:?} vs {b:?}"
                );
            }
        }
    }
}
