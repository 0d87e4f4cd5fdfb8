//! Randomised looks (beyond the paper): how a sample is lit, coloured,
//! framed and degraded, drawn per sequence so that a model trained on the
//! generator learns articulated objects rather than one renderer.
//!
//! `LooksMode::Plain` is the generator as it always was (one light, the
//! procedural textures, a white background, the default cameras, clean
//! images at the input resolution): datasets written before looks existed
//! are reproduced bit for bit. `LooksMode::Random` draws, from a random
//! stream of its own (so that the object, its states and the order of the
//! other draws do not depend on it):
//! - the light: direction (anywhere in front of and above the object),
//!   ambient and diffuse strength, and on half the samples a specular
//!   highlight;
//! - the materials: the procedural textures, or every part a flat colour,
//!   near-white, near-black, or all parts of nearly one colour (low
//!   contrast);
//! - the background: white, black, grey or a random flat colour;
//! - the cameras: field of view, distance, elevation band, azimuth spread
//!   and a jitter of the point they look at, within what `art reconstruct`
//!   accepts (the whole object in view, the preprocessing crops to it);
//! - the input resolution the images are rendered at, before the network's
//!   resize;
//! - mild Gaussian blur and noise on the input images (never on the masks
//!   or the supervision images, which are what the field should render).
//!
//! The novel views stay plainly lit (the evaluation renders meshes with the
//! default light) on the sample's background. A sample's looks are written
//! to its `meta.json`.

use crate::cameras::CameraRanges;
use crate::materials::FLAT_BAND;
use art_core::{ArticulatedObject, Texture, Vec3};
use art_raster::Lighting;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Whether a dataset's looks are the plain default or drawn per sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LooksMode {
    /// One light, procedural textures, the settings' background and
    /// cameras, clean images (every dataset before looks existed).
    #[default]
    Plain,
    /// Drawn per sequence (module docs).
    Random,
}

/// How the parts' textures are restyled ([`restyle`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialStyle {
    /// The procedural textures as generated.
    Procedural,
    /// Every part one flat colour: its texture's mean.
    Flat,
    /// Every part close to white, its pattern faint.
    NearWhite,
    /// Every part close to black, its pattern faint.
    NearBlack,
    /// Every part close to one common colour.
    LowContrast,
}

/// Everything a sample's looks set (written to `meta.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Looks {
    pub mode: LooksMode,
    /// Unit direction from the surface towards the light, object frame.
    pub direction_to_light: [f64; 3],
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
    pub materials: MaterialStyle,
    /// With [`MaterialStyle::LowContrast`]: the colour all parts lean to.
    pub common_color: [f32; 3],
    pub background: [f32; 3],
    pub fov_deg: f64,
    pub distance_factor: f64,
    pub elevation_deg: (f64, f64),
    pub azimuth_deg: (f64, f64),
    /// Largest offset (object units, per axis) of the point each input
    /// camera looks at from the origin.
    pub look_at_jitter: f64,
    /// Side of the input images (and of the supervision views' composite
    /// images) as rendered.
    pub input_res: u32,
    /// Standard deviation of the Gaussian blur of the input images, pixels
    /// (0: none).
    pub blur_sigma: f32,
    /// Standard deviation of the Gaussian noise added to the input images,
    /// in [0, 1] units (0: none).
    pub noise_std: f32,
}

/// The input resolution's range under random looks, as a multiple of the
/// settings' `res`.
pub const INPUT_RES_RANGE: (f64, f64) = (0.75, 1.5);

impl Looks {
    /// The plain looks of a sample rendered at `res` with `cameras` on
    /// `background`.
    pub fn plain(res: u32, cameras: &CameraRanges, background: [f32; 3]) -> Self {
        let light = Lighting::default();
        let d = light.direction_to_light;
        Looks {
            mode: LooksMode::Plain,
            direction_to_light: [d.x, d.y, d.z],
            ambient: light.ambient,
            diffuse: light.diffuse,
            specular: light.specular,
            shininess: light.shininess,
            materials: MaterialStyle::Procedural,
            common_color: [1.0; 3],
            background,
            fov_deg: cameras.fov_deg,
            distance_factor: cameras.distance_factor,
            elevation_deg: cameras.elevation_deg,
            azimuth_deg: cameras.azimuth_deg,
            look_at_jitter: cameras.look_at_jitter,
            input_res: res,
            blur_sigma: 0.0,
            noise_std: 0.0,
        }
    }

    /// Random looks for a sample whose settings ask for `res` (module docs
    /// for the ranges). `max_res` caps the input resolution.
    pub fn draw(rng: &mut impl Rng, res: u32, max_res: u32) -> Self {
        // The light: azimuth within ±110° of the front (−Y), 10–75° up.
        let az = rng.random_range(-110.0f64..=110.0).to_radians();
        let el = rng.random_range(10.0f64..=75.0).to_radians();
        let direction = [az.sin() * el.cos(), -az.cos() * el.cos(), el.sin()];
        let ambient = rng.random_range(0.25f32..=0.65);
        let diffuse = rng.random_range(0.35f32..=0.8);
        let (specular, shininess) = if rng.random_bool(0.5) {
            (rng.random_range(0.05f32..=0.3), rng.random_range(8.0f32..=64.0))
        } else {
            (0.0, 32.0)
        };
        let materials = match rng.random_range(0..10) {
            0..=3 => MaterialStyle::Procedural,
            4 | 5 => MaterialStyle::Flat,
            6 => MaterialStyle::NearWhite,
            7 => MaterialStyle::NearBlack,
            _ => MaterialStyle::LowContrast,
        };
        let common_color = std::array::from_fn(|_| rng.random_range(0.15f32..=0.85));
        let background = match rng.random_range(0..20) {
            0..=5 => [1.0; 3],
            6..=8 => [0.0; 3],
            9..=12 => [rng.random_range(0.3f32..=0.8); 3],
            _ => std::array::from_fn(|_| rng.random_range(0.0f32..=1.0)),
        };
        let fov_deg = rng.random_range(30.0..=60.0);
        let distance_factor = rng.random_range(1.1..=1.5);
        let el_mid: f64 = rng.random_range(10.0..=35.0);
        let el_half: f64 = rng.random_range(8.0..=20.0);
        let elevation_deg = ((el_mid - el_half).max(0.0), (el_mid + el_half).min(70.0));
        let az_half = rng.random_range(40.0..=90.0);
        let look_at_jitter = rng.random_range(0.0..=0.1);
        let scale = rng.random_range(INPUT_RES_RANGE.0..=INPUT_RES_RANGE.1);
        let input_res = (((res as f64 * scale) / 2.0).round() as u32 * 2).clamp(8, max_res);
        let blur_sigma = if rng.random_bool(0.5) { rng.random_range(0.3f32..=1.0) } else { 0.0 };
        let noise_std = if rng.random_bool(0.5) { rng.random_range(0.005f32..=0.03) } else { 0.0 };
        Looks {
            mode: LooksMode::Random,
            direction_to_light: direction,
            ambient,
            diffuse,
            specular,
            shininess,
            materials,
            common_color,
            background,
            fov_deg,
            distance_factor,
            elevation_deg,
            azimuth_deg: (-az_half, az_half),
            look_at_jitter,
            input_res,
            blur_sigma,
            noise_std,
        }
    }

    /// The renderer's light.
    pub fn lighting(&self) -> Lighting {
        let [x, y, z] = self.direction_to_light;
        Lighting {
            ambient: self.ambient,
            diffuse: self.diffuse,
            direction_to_light: Vec3::new(x, y, z),
            specular: self.specular,
            shininess: self.shininess,
        }
    }

    /// The input cameras' ranges.
    pub fn cameras(&self) -> CameraRanges {
        CameraRanges {
            azimuth_deg: self.azimuth_deg,
            elevation_deg: self.elevation_deg,
            fov_deg: self.fov_deg,
            distance_factor: self.distance_factor,
            look_at_jitter: self.look_at_jitter,
        }
    }
}

/// Restyles every part's texture of `object` as `looks.materials` says
/// (the flat band of each texture, which handles and glass sample, stays
/// white so their vertex colours still show).
pub fn restyle(object: &mut ArticulatedObject, looks: &Looks) {
    for part in &mut object.parts {
        if let Some(tex) = part.mesh.as_mut().and_then(|m| m.texture.as_mut()) {
            restyle_texture(tex, looks.materials, looks.common_color);
        }
    }
}

/// [`restyle`] of one texture: every texel above the flat band mapped by
/// `style` (`common`: [`MaterialStyle::LowContrast`]'s colour).
pub fn restyle_texture(tex: &mut Texture, style: MaterialStyle, common: [f32; 3]) {
    let (w, h) = (tex.width as usize, tex.height as usize);
    let flat_rows = (h as f32 * FLAT_BAND).round() as usize;
    let pattern_len = 3 * w * h.saturating_sub(flat_rows);
    let pattern = &mut tex.rgb[..pattern_len.min(3 * w * h)];
    let map = |c: &mut [u8], f: &dyn Fn(usize, f32) -> f32| {
        for (ch, v) in c.iter_mut().enumerate() {
            let x = f(ch, *v as f32 / 255.0);
            *v = (x.clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    };
    match style {
        MaterialStyle::Procedural => {}
        MaterialStyle::Flat => {
            let n = (pattern.len() / 3).max(1) as f32;
            let mean: [f32; 3] = std::array::from_fn(|ch| {
                pattern.chunks_exact(3).map(|p| p[ch] as f32 / 255.0).sum::<f32>() / n
            });
            for texel in pattern.chunks_exact_mut(3) {
                map(texel, &|ch, _| mean[ch]);
            }
        }
        MaterialStyle::NearWhite => {
            for texel in pattern.chunks_exact_mut(3) {
                map(texel, &|_, v| 0.86 + 0.12 * v);
            }
        }
        MaterialStyle::NearBlack => {
            for texel in pattern.chunks_exact_mut(3) {
                map(texel, &|_, v| 0.03 + 0.12 * v);
            }
        }
        MaterialStyle::LowContrast => {
            for texel in pattern.chunks_exact_mut(3) {
                map(texel, &|ch, v| 0.8 * common[ch] + 0.2 * v);
            }
        }
    }
}

/// Blurs (Gaussian, `sigma` pixels, edges clamped) and then adds Gaussian
/// noise (`noise_std`) to a row-major RGB image in [0, 1], in place.
pub fn degrade(
    rgb: &mut [f32],
    width: usize,
    height: usize,
    sigma: f32,
    noise_std: f32,
    rng: &mut impl Rng,
) {
    if sigma > 0.0 {
        gaussian_blur(rgb, width, height, sigma);
    }
    if noise_std > 0.0 {
        for v in rgb.iter_mut() {
            *v = (*v + noise_std * standard_normal(rng)).clamp(0.0, 1.0);
        }
    }
}

/// A standard normal draw (Box–Muller).
fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Separable Gaussian blur of an RGB image (kernel radius ⌈3σ⌉, weights
/// normalised, edges clamped).
pub fn gaussian_blur(rgb: &mut [f32], width: usize, height: usize, sigma: f32) {
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> =
        (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let pass = |src: &[f32], horizontal: bool| -> Vec<f32> {
        let mut out = vec![0.0; src.len()];
        for y in 0..height {
            for x in 0..width {
                let mut acc = [0.0f32; 3];
                for (j, k) in kernel.iter().enumerate() {
                    let o = j as isize - radius;
                    let (sx, sy) = if horizontal {
                        ((x as isize + o).clamp(0, width as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + o).clamp(0, height as isize - 1) as usize)
                    };
                    let i = 3 * (sy * width + sx);
                    for ch in 0..3 {
                        acc[ch] += k * src[i + ch];
                    }
                }
                out[3 * (y * width + x)..][..3].copy_from_slice(&acc);
            }
        }
        out
    };
    let once = pass(rgb, true);
    let twice = pass(&once, false);
    rgb.copy_from_slice(&twice);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_looks_stay_in_their_ranges_and_are_seeded() {
        let draw = |seed| Looks::draw(&mut ChaCha8Rng::seed_from_u64(seed), 128, 2048);
        assert_eq!(draw(4), draw(4));
        let all: Vec<Looks> = (0..200).map(draw).collect();
        for l in &all {
            let d = l.direction_to_light;
            assert!(((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - 1.0).abs() < 1e-9);
            assert!(d[2] > 0.0, "the light is above");
            assert!((30.0..=60.0).contains(&l.fov_deg) && l.distance_factor >= 1.0);
            assert!(l.elevation_deg.0 >= 0.0 && l.elevation_deg.1 <= 70.0);
            assert!((96..=192).contains(&l.input_res) && l.input_res % 2 == 0, "{}", l.input_res);
            assert!(l.look_at_jitter <= 0.1 && l.noise_std <= 0.03 && l.blur_sigma <= 1.0);
        }
        // Every style and every kind of background shows up.
        for style in [
            MaterialStyle::Procedural,
            MaterialStyle::Flat,
            MaterialStyle::NearWhite,
            MaterialStyle::NearBlack,
            MaterialStyle::LowContrast,
        ] {
            assert!(all.iter().any(|l| l.materials == style), "{style:?}");
        }
        assert!(all.iter().any(|l| l.background == [1.0; 3]));
        assert!(all.iter().any(|l| l.background == [0.0; 3]));
        assert!(all.iter().any(|l| l.specular > 0.0) && all.iter().any(|l| l.specular == 0.0));
    }

    #[test]
    fn plain_looks_are_the_default_renderer_and_cameras() {
        let l = Looks::plain(64, &CameraRanges::default(), [1.0; 3]);
        assert_eq!(l.lighting(), Lighting::default());
        assert_eq!(l.cameras(), CameraRanges::default());
        assert_eq!((l.input_res, l.blur_sigma, l.noise_std), (64, 0.0, 0.0));
    }

    #[test]
    fn restyling_keeps_the_flat_band_and_maps_the_pattern() {
        let (w, h) = (8u32, 8u32);
        let mut rgb = vec![];
        for y in 0..h {
            for x in 0..w {
                let white = y >= 7;
                rgb.extend(if white { [255, 255, 255] } else { [(x * 30) as u8, 100, 20] });
            }
        }
        let tex = Texture { width: w, height: h, rgb };
        let band = |t: &Texture| t.rgb[3 * 7 * 8..].to_vec();
        for style in [MaterialStyle::Flat, MaterialStyle::NearBlack, MaterialStyle::NearWhite] {
            let mut t = tex.clone();
            restyle_texture(&mut t, style, [0.5; 3]);
            assert_eq!(band(&t), band(&tex), "{style:?} keeps the white band");
            let pattern = &t.rgb[..3 * 7 * 8];
            match style {
                MaterialStyle::Flat => assert!(pattern.chunks(3).all(|c| c == &pattern[..3])),
                MaterialStyle::NearBlack => assert!(pattern.iter().all(|&v| v <= 40)),
                _ => assert!(pattern.iter().all(|&v| v >= 219)),
            }
        }
        let mut t = tex.clone();
        restyle_texture(&mut t, MaterialStyle::Procedural, [0.5; 3]);
        assert_eq!(t, tex);
    }

    #[test]
    fn blur_keeps_a_constant_image_and_spreads_an_impulse_by_its_sigma() {
        let (w, h) = (21, 21);
        let mut flat = vec![0.4f32; w * h * 3];
        gaussian_blur(&mut flat, w, h, 1.0);
        assert!(flat.iter().all(|v| (v - 0.4).abs() < 1e-6));
        let mut img = vec![0.0f32; w * h * 3];
        img[3 * (10 * w + 10)] = 1.0;
        gaussian_blur(&mut img, w, h, 1.0);
        let total: f32 = img.iter().step_by(3).sum();
        assert!((total - 1.0).abs() < 1e-5, "mass kept: {total}");
        // Second moment along x: σ² = 1.
        let var: f32 = (0..w * h).map(|i| img[3 * i] * ((i % w) as f32 - 10.0).powi(2)).sum();
        assert!((var - 1.0).abs() < 0.02, "{var}");
        // Noise: zero-mean, of its standard deviation.
        let mut grey = vec![0.5f32; 3 * 10_000];
        degrade(&mut grey, 100, 100, 0.0, 0.02, &mut ChaCha8Rng::seed_from_u64(1));
        let n = grey.len() as f32;
        let mean = grey.iter().sum::<f32>() / n;
        let sd = (grey.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt();
        assert!((mean - 0.5).abs() < 1e-3 && (sd - 0.02).abs() < 1e-3, "{mean} {sd}");
    }
}
