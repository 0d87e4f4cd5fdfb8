//! Quantising a [`Render`] into 8/16-bit pixel buffers and encoding them as
//! PNG. The two steps are separate functions so that callers can time PNG
//! encoding on its own.
//!
//! Encoding uses the `image` crate's PNG encoder with
//! [`CompressionType::Fast`] (the `fdeflate` fast path) and the
//! [`PNG_FILTER`] row filter: fast to write, losslessly readable by any PNG
//! decoder; files are larger than with the default compression.

use crate::render::{Render, BACKGROUND_PART};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

/// Depth PNGs store `round(depth · DEPTH_SCALE)` (object units × 1000), 0 for
/// no hit, clamped to `1..=65535` for hits.
pub const DEPTH_SCALE: f32 = 1000.0;

/// The compression level every PNG here is written with.
pub const PNG_COMPRESSION: CompressionType = CompressionType::Fast;
/// The row filter every PNG here is written with.
pub const PNG_FILTER: FilterType = FilterType::Adaptive;

/// Pixel layout of a buffer handed to [`encode_png`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PngFormat {
    /// 8-bit grey, one byte per pixel.
    L8,
    /// 16-bit grey, two bytes per pixel in native byte order (as
    /// `u16::to_ne_bytes`; [`encode_png_u16`] takes `&[u16]`).
    L16,
    /// 8-bit RGB.
    Rgb8,
    /// 8-bit RGBA, straight (not premultiplied) alpha.
    Rgba8,
}

impl PngFormat {
    fn bytes_per_pixel(self) -> usize {
        match self {
            PngFormat::L8 => 1,
            PngFormat::L16 => 2,
            PngFormat::Rgb8 => 3,
            PngFormat::Rgba8 => 4,
        }
    }

    fn color_type(self) -> ExtendedColorType {
        match self {
            PngFormat::L8 => ExtendedColorType::L8,
            PngFormat::L16 => ExtendedColorType::L16,
            PngFormat::Rgb8 => ExtendedColorType::Rgb8,
            PngFormat::Rgba8 => ExtendedColorType::Rgba8,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("{got} bytes of pixels for a {width}x{height} {format:?} image, expected {expected}")]
    Size { width: u32, height: u32, format: PngFormat, got: usize, expected: usize },
    #[error("PNG encoding failed: {0}")]
    Png(#[from] image::ImageError),
}

/// Encodes renders of one size as a looping GIF animation, `delay_ms`
/// between frames ([`Render::rgb8`] of each, opaque).
pub fn encode_gif(frames: &[Render], delay_ms: u32) -> Result<Vec<u8>, EncodeError> {
    let mut bytes = vec![];
    {
        let mut enc = image::codecs::gif::GifEncoder::new(&mut bytes);
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)?;
        for r in frames {
            let rgba: Vec<u8> =
                r.rgb8().chunks_exact(3).flat_map(|c| [c[0], c[1], c[2], 255]).collect();
            let expected = 4 * r.width as usize * r.height as usize;
            let got = rgba.len();
            let img =
                image::RgbaImage::from_raw(r.width, r.height, rgba).ok_or(EncodeError::Size {
                    width: r.width,
                    height: r.height,
                    format: PngFormat::Rgba8,
                    got,
                    expected,
                })?;
            let delay = image::Delay::from_numer_denom_ms(delay_ms, 1);
            enc.encode_frame(image::Frame::from_parts(img, 0, 0, delay))?;
        }
    }
    Ok(bytes)
}

/// Encodes a row-major pixel buffer (row 0 at the top) as PNG bytes, with
/// [`PNG_COMPRESSION`] and [`PNG_FILTER`].
pub fn encode_png(
    pixels: &[u8],
    width: u32,
    height: u32,
    format: PngFormat,
) -> Result<Vec<u8>, EncodeError> {
    encode_png_with(pixels, width, height, format, PNG_COMPRESSION, PNG_FILTER)
}

/// [`encode_png`] with an explicit compression level and filter.
pub fn encode_png_with(
    pixels: &[u8],
    width: u32,
    height: u32,
    format: PngFormat,
    compression: CompressionType,
    filter: FilterType,
) -> Result<Vec<u8>, EncodeError> {
    let expected = width as usize * height as usize * format.bytes_per_pixel();
    if pixels.len() != expected {
        return Err(EncodeError::Size { width, height, format, got: pixels.len(), expected });
    }
    let mut out = Vec::with_capacity(expected / 2 + 1024);
    PngEncoder::new_with_quality(&mut out, compression, filter).write_image(
        pixels,
        width,
        height,
        format.color_type(),
    )?;
    Ok(out)
}

/// Encodes 16-bit grey values as a 16-bit PNG.
pub fn encode_png_u16(values: &[u16], width: u32, height: u32) -> Result<Vec<u8>, EncodeError> {
    let mut bytes = vec![0u8; values.len() * 2];
    for (b, v) in bytes.chunks_exact_mut(2).zip(values) {
        b.copy_from_slice(&v.to_ne_bytes());
    }
    encode_png(&bytes, width, height, PngFormat::L16)
}

/// `2^23`: adding it to a float in `[0, 2^23)` leaves the nearest integer in
/// the low mantissa bits.
const MAGIC: f32 = 8_388_608.0;

/// `[0, 1]` → `0..=255`, rounded to nearest (ties to even); NaN gives 0.
/// Written without float → int conversions (saturating ones are scalar on
/// x86-64) so that loops over it vectorise; `max`/`min` rather than `clamp`
/// so NaN is dropped.
#[inline(always)]
#[allow(clippy::manual_clamp)]
fn to_u8(v: f32) -> u8 {
    ((v * 255.0).max(0.0).min(255.0) + MAGIC).to_bits() as u8
}

impl Render {
    /// 8-bit RGB of [`Render::rgb`] (composited on the background; values are
    /// written as they are, no sRGB transfer curve).
    pub fn rgb8(&self) -> Vec<u8> {
        let mut out = vec![0u8; self.rgb.len()];
        for (o, &v) in out.iter_mut().zip(&self.rgb) {
            *o = to_u8(v);
        }
        out
    }

    /// 8-bit RGBA with straight alpha = coverage: the colour is the meshes'
    /// own (un-composited from the background), fully transparent pixels are
    /// black. For per-part images.
    pub fn rgba8(&self) -> Vec<u8> {
        let bg = self.background;
        let mut out = vec![0u8; self.alpha.len() * 4];
        for ((o, rgb), &a) in out.chunks_exact_mut(4).zip(self.rgb.chunks_exact(3)).zip(&self.alpha)
        {
            // rgb = a·c + (1 − a)·bg; exact for a = 1, all zeros for a = 0.
            let inv = if a > 0.0 { 1.0 / a } else { 0.0 };
            let un = |ch: usize| to_u8((rgb[ch] - (1.0 - a) * bg[ch]) * inv);
            o.copy_from_slice(&[un(0), un(1), un(2), to_u8(a)]);
        }
        out
    }

    /// 8-bit mask, 255 on the object and 0 elsewhere: where coverage > 0.5;
    /// at exactly 0.5 (an edge through the middle of a 2×2-sampled pixel,
    /// common) the pixel-centre sample decides, so the mask is unbiased.
    pub fn mask8(&self) -> Vec<u8> {
        self.alpha
            .iter()
            .zip(&self.part)
            .map(|(&a, &p)| if a > 0.5 || (a == 0.5 && p != BACKGROUND_PART) { 255 } else { 0 })
            .collect()
    }

    /// Depth in object units × [`DEPTH_SCALE`], rounded, 0 = no hit; hits are
    /// clamped to `1..=65535`.
    #[allow(clippy::manual_clamp)] // as in `to_u8`
    pub fn depth_u16(&self) -> Vec<u16> {
        let mut out = vec![0u16; self.depth.len()];
        for (o, &d) in out.iter_mut().zip(&self.depth) {
            let v = ((d * DEPTH_SCALE).max(1.0).min(65535.0) + MAGIC).to_bits() as u16;
            *o = if d > 0.0 { v } else { 0 };
        }
        out
    }

    /// The mask of one part: 255 where the nearest surface at the pixel
    /// centre is `part`, else 0.
    pub fn part_mask8(&self, part: u8) -> Vec<u8> {
        self.part.iter().map(|&p| if p == part && p != BACKGROUND_PART { 255 } else { 0 }).collect()
    }

    /// [`Render::rgb8`] as an RGB8 PNG.
    pub fn rgb_png(&self) -> Result<Vec<u8>, EncodeError> {
        encode_png(&self.rgb8(), self.width, self.height, PngFormat::Rgb8)
    }

    /// [`Render::rgba8`] as an RGBA8 PNG.
    pub fn rgba_png(&self) -> Result<Vec<u8>, EncodeError> {
        encode_png(&self.rgba8(), self.width, self.height, PngFormat::Rgba8)
    }

    /// [`Render::mask8`] as an 8-bit grey PNG.
    pub fn mask_png(&self) -> Result<Vec<u8>, EncodeError> {
        encode_png(&self.mask8(), self.width, self.height, PngFormat::L8)
    }

    /// [`Render::depth_u16`] as a 16-bit grey PNG.
    pub fn depth_png(&self) -> Result<Vec<u8>, EncodeError> {
        encode_png_u16(&self.depth_u16(), self.width, self.height)
    }

    /// [`Render::part`] (255 = background) as an 8-bit grey PNG.
    pub fn part_png(&self) -> Result<Vec<u8>, EncodeError> {
        encode_png(&self.part, self.width, self.height, PngFormat::L8)
    }
}
