//! Procedural materials: a random albedo plus a texture pattern (wood grain,
//! brushed metal, stripes, checker, value noise), so that texture
//! reconstruction is a real task.
//!
//! Every part gets one texture laid out as a small atlas: the pattern fills
//! the top 7/8 of the image and the bottom 1/8 is white, so that pieces of
//! the same part that should be a flat colour (handles, glass, screens)
//! sample white and take their colour from the vertex colours, which the
//! renderer, OBJ viewers and glTF all multiply with the texture.

use art_core::Texture;
use rand::Rng;

/// Side of every generated texture, in texels.
pub const TEXTURE_SIZE: u32 = 64;
/// Fraction of the texture (at the bottom, OBJ `v` from 0) that is white.
pub const FLAT_BAND: f32 = 0.125;
/// UV to use for flat-coloured pieces.
pub const FLAT_UV: [f32; 2] = [0.5, FLAT_BAND * 0.5];

/// What kind of surface a material imitates (picks colours and patterns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    Wood,
    Metal,
    Plastic,
    Any,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    Plain,
    WoodGrain,
    BrushedMetal,
    Stripes,
    Checker,
    Noise,
}

/// A material: its texture already holds the albedo.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub albedo: [f32; 3],
    pub pattern: Pattern,
    pub texture: Texture,
}

fn hash2(x: i64, y: i64, seed: u64) -> f32 {
    let mut h = seed
        ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Smooth value noise in [0, 1] with period `period` texels (tileable).
fn value_noise(x: f32, y: f32, cell: f32, period: i64, seed: u64) -> f32 {
    let (gx, gy) = (x / cell, y / cell);
    let (x0, y0) = (gx.floor(), gy.floor());
    let (fx, fy) = (gx - x0, gy - y0);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let at = |i: i64, j: i64| hash2(i.rem_euclid(period), j.rem_euclid(period), seed);
    let (i, j) = (x0 as i64, y0 as i64);
    let a = at(i, j) * (1.0 - sx) + at(i + 1, j) * sx;
    let b = at(i, j + 1) * (1.0 - sx) + at(i + 1, j + 1) * sx;
    a * (1.0 - sy) + b * sy
}

fn random_albedo(rng: &mut impl Rng, surface: Surface) -> [f32; 3] {
    let jitter = |rng: &mut dyn rand::RngCore, c: [f32; 3], j: f32| -> [f32; 3] {
        let k = 1.0 + (rng.random::<f32>() - 0.5) * j;
        c.map(|v| (v * k + (rng.random::<f32>() - 0.5) * 0.06).clamp(0.02, 0.98))
    };
    match surface {
        Surface::Wood => {
            let tones = [
                [0.62, 0.44, 0.28],
                [0.78, 0.62, 0.42],
                [0.45, 0.3, 0.18],
                [0.85, 0.75, 0.6],
                [0.35, 0.22, 0.14],
            ];
            let tone = tones[rng.random_range(0..tones.len())];
            jitter(rng, tone, 0.3)
        }
        Surface::Metal => {
            let g = rng.random_range(0.45..0.85);
            let blue = g * rng.random_range(0.95..1.05);
            jitter(rng, [g, g, blue], 0.1)
        }
        Surface::Plastic | Surface::Any => {
            if rng.random_bool(0.35) {
                let g = rng.random_range(0.1..0.95);
                [g, g, g]
            } else {
                // A random hue at moderate saturation.
                let h = rng.random::<f32>() * 6.0;
                let (s, v) = (rng.random_range(0.3..0.8), rng.random_range(0.45..0.95));
                let c = v * s;
                let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
                let (r, g, b) = match h as u32 {
                    0 => (c, x, 0.0),
                    1 => (x, c, 0.0),
                    2 => (0.0, c, x),
                    3 => (0.0, x, c),
                    4 => (x, 0.0, c),
                    _ => (c, 0.0, x),
                };
                let m = v - c;
                [r + m, g + m, b + m]
            }
        }
    }
}

/// A random material for the given kind of surface.
pub fn random_material(rng: &mut impl Rng, surface: Surface) -> Material {
    let albedo = random_albedo(rng, surface);
    let pattern = match surface {
        Surface::Wood => {
            if rng.random_bool(0.8) {
                Pattern::WoodGrain
            } else {
                Pattern::Noise
            }
        }
        Surface::Metal => {
            if rng.random_bool(0.7) {
                Pattern::BrushedMetal
            } else {
                Pattern::Plain
            }
        }
        Surface::Plastic => [Pattern::Plain, Pattern::Noise, Pattern::Stripes, Pattern::Checker]
            [rng.random_range(0..4)],
        Surface::Any => [
            Pattern::Plain,
            Pattern::WoodGrain,
            Pattern::BrushedMetal,
            Pattern::Stripes,
            Pattern::Checker,
            Pattern::Noise,
        ][rng.random_range(0..6)],
    };
    let seed: u64 = rng.random();
    let second = random_albedo(rng, Surface::Any);
    let stripes = rng.random_range(2..7) as f32;
    let checker = [2u32, 4, 8][rng.random_range(0..3)];
    let grain_freq = rng.random_range(3.0..8.0f32);
    let n = TEXTURE_SIZE;
    let mut rgb = Vec::with_capacity((n * n * 3) as usize);
    let flat_rows = (n as f32 * FLAT_BAND).round() as u32;
    for y in 0..n {
        for x in 0..n {
            if y >= n - flat_rows {
                rgb.extend_from_slice(&[255, 255, 255]);
                continue;
            }
            let (fx, fy) = (x as f32, y as f32);
            let c: [f32; 3] = match pattern {
                Pattern::Plain => albedo,
                Pattern::WoodGrain => {
                    let warp = value_noise(fx, fy, 16.0, 4, seed) * 2.5;
                    let ring = ((fy / n as f32 * grain_freq + warp) * std::f32::consts::TAU).sin()
                        * 0.5
                        + 0.5;
                    let fine = value_noise(fx, fy, 2.0, 32, seed ^ 7);
                    let k = 0.78 + 0.22 * ring - 0.08 * fine;
                    albedo.map(|v| v * k)
                }
                Pattern::BrushedMetal => {
                    let streak = value_noise(fx * 0.05, fy, 1.0, 64, seed) * 0.6
                        + value_noise(fx, fy, 8.0, 8, seed ^ 3) * 0.4;
                    let k = 0.85 + 0.3 * (streak - 0.5);
                    albedo.map(|v| v * k)
                }
                Pattern::Stripes => {
                    if ((fx / n as f32 * stripes).floor() as i64) % 2 == 0 {
                        albedo
                    } else {
                        second
                    }
                }
                Pattern::Checker => {
                    let cell = n / checker;
                    if ((x / cell) + (y / cell)).is_multiple_of(2) {
                        albedo
                    } else {
                        second
                    }
                }
                Pattern::Noise => {
                    let k = 0.7
                        + 0.5 * (value_noise(fx, fy, 8.0, 8, seed) - 0.5)
                        + 0.2 * (value_noise(fx, fy, 2.0, 32, seed ^ 9) - 0.5);
                    albedo.map(|v| v * k)
                }
            };
            rgb.extend(c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
        }
    }
    Material { albedo, pattern, texture: Texture { width: n, height: n, rgb } }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn flat_band_is_white_and_patterns_vary() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for s in [Surface::Wood, Surface::Metal, Surface::Plastic, Surface::Any] {
            let m = random_material(&mut rng, s);
            assert_eq!(m.texture.sample(FLAT_UV[0], FLAT_UV[1]), [1.0, 1.0, 1.0]);
        }
        let m = random_material(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1), Surface::Wood);
        let first = &m.texture.rgb[0..3];
        assert!(
            m.texture.rgb[..(TEXTURE_SIZE * 40 * 3) as usize].chunks(3).any(|c| c != first),
            "wood grain varies"
        );
    }
}
