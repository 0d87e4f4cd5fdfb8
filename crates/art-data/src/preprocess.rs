//! Input preprocessing, used in both training and reconstruction (paper,
//! "Inference details"): find the object's box in each image from its mask,
//! crop a square around the box's longer side that keeps the whole
//! foreground, resize it to the model's input size, and adjust the
//! intrinsics to match. The object is composited on white
//! ([`INPUT_BACKGROUND`]) whatever the capture's own backdrop, so the network
//! always sees the same kind of picture whatever the capture's resolution and
//! background.

use art_core::camera::Camera;
use art_core::formats::capture::FrameImage;

/// The colour every input view is composited on ([`prepare_view`]),
/// whatever the capture's `background`. The object's mask is known (given,
/// or keyed out of a plain backdrop), so the backdrop tells the network
/// nothing, and a dark one hides a dark object's outline and shading. White
/// is the backdrop that the bundled weights saw most in training (every
/// plain sample, 3 in 10 of the random-looks ones, which were shown on
/// their own). On the test split rendered with random looks, the part and
/// joint metrics' shift from plain looks fell by half or more with it: gIoU
/// distance +15.4 % → +6.2 %, axis error +22.8 % → +10.5 %
/// (docs/experiments.md, "The backdrop of the network's inputs").
pub const INPUT_BACKGROUND: [f32; 3] = [1.0, 1.0, 1.0];

/// Extra room around the foreground box, as a fraction of its longer side.
pub const CROP_MARGIN: f64 = 0.04;
/// Colour distance (max over channels) above which a pixel counts as
/// foreground when a capture has no mask.
pub const BACKGROUND_TOLERANCE: f32 = 0.04;

/// One view ready for the network.
#[derive(Debug, Clone)]
pub struct PreparedView {
    /// `[3, size, size]` channel-major RGB in [0, 1] on the background.
    pub rgb: Vec<f32>,
    /// `[size, size]` object mask in [0, 1].
    pub mask: Vec<f32>,
    /// The camera of the cropped, resized image.
    pub camera: Camera,
    /// The crop window in the original image: `(x0, y0, side)` in pixels.
    pub crop: (f64, f64, f64),
}

/// The mask of a frame: its own, or a segmentation against the background
/// colour (`true` in the second value when it had to be estimated).
pub fn frame_mask(img: &FrameImage, background: [f32; 3]) -> (Vec<f32>, bool) {
    match &img.mask {
        Some(m) => (m.clone(), false),
        None => {
            let m = img
                .rgb
                .chunks_exact(3)
                .map(|p| {
                    let d = (0..3).map(|k| (p[k] - background[k]).abs()).fold(0.0f32, f32::max);
                    if d > BACKGROUND_TOLERANCE {
                        1.0
                    } else {
                        0.0
                    }
                })
                .collect();
            (m, true)
        }
    }
}

/// Share of an image's border pixels that must lie within
/// [`BACKGROUND_TOLERANCE`] of the border's median colour for the background
/// to count as uniform. The object may touch the border on the rest: in the
/// generator's captures, framed as tightly as the bounding sphere allows, it
/// covers up to about a fifth of the border at 32² (17 % on the test
/// sample of `reliability.rs`); a cluttered scene has few border pixels of
/// any one colour.
pub const UNIFORM_BORDER_SHARE: f64 = 0.6;

/// What the border of an image says about its background.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BorderColour {
    /// The per-channel median of the border pixels.
    pub colour: [f32; 3],
    /// The share of border pixels within [`BACKGROUND_TOLERANCE`] of it.
    pub share: f64,
}

impl BorderColour {
    /// Whether the background is one colour that can be keyed out.
    pub fn is_uniform(&self) -> bool {
        self.share >= UNIFORM_BORDER_SHARE
    }
}

/// The colour of an image's one-pixel border (all four edges) and how
/// uniform it is: on a plain backdrop nearly every border pixel is the
/// backdrop's colour; on a cluttered scene few are.
pub fn border_colour(img: &FrameImage) -> BorderColour {
    let (w, h) = (img.width as usize, img.height as usize);
    let border: Vec<[f32; 3]> = border_pixels(w, h)
        .map(|i| [img.rgb[3 * i], img.rgb[3 * i + 1], img.rgb[3 * i + 2]])
        .collect();
    if border.is_empty() {
        return BorderColour { colour: [1.0; 3], share: 0.0 };
    }
    let colour: [f32; 3] = std::array::from_fn(|k| {
        let mut c: Vec<f32> = border.iter().map(|p| p[k]).collect();
        c.sort_by(f32::total_cmp);
        c[c.len() / 2]
    });
    let near = border
        .iter()
        .filter(|p| (0..3).all(|k| (p[k] - colour[k]).abs() <= BACKGROUND_TOLERANCE))
        .count();
    BorderColour { colour, share: near as f64 / border.len() as f64 }
}

/// The indices (`y·w + x`) of an image's outermost rows and columns, each
/// pixel once.
pub fn border_pixels(w: usize, h: usize) -> impl Iterator<Item = usize> {
    let rows =
        (0..w).flat_map(move |x| std::iter::once(x).chain((h > 1).then_some((h - 1) * w + x)));
    let columns = (1..h.saturating_sub(1))
        .flat_map(move |y| std::iter::once(y * w).chain((w > 1).then_some(y * w + w - 1)));
    rows.chain(columns)
}

/// Whether the object (mask > 0.5) reaches an image's outermost row or
/// column: then it may be cut off by the border.
pub fn touches_border(mask: &[f32], width: usize, height: usize) -> bool {
    border_pixels(width, height).any(|i| mask.get(i).is_some_and(|&m| m > 0.5))
}

/// The square crop window `(x0, y0, side)` around the mask's foreground, or
/// the whole image when the mask is empty.
pub fn crop_window(mask: &[f32], width: usize, height: usize) -> (f64, f64, f64) {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    for y in 0..height {
        for x in 0..width {
            if mask[y * width + x] > 0.5 {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x + 1);
                y1 = y1.max(y + 1);
            }
        }
    }
    if x0 == usize::MAX {
        let side = width.max(height) as f64;
        return ((width as f64 - side) * 0.5, (height as f64 - side) * 0.5, side);
    }
    let (w, h) = ((x1 - x0) as f64, (y1 - y0) as f64);
    let side = w.max(h) * (1.0 + 2.0 * CROP_MARGIN);
    let (cx, cy) = ((x0 + x1) as f64 * 0.5, (y0 + y1) as f64 * 0.5);
    (cx - side * 0.5, cy - side * 0.5, side)
}

/// Crops, composites on [`INPUT_BACKGROUND`] and resizes one frame to
/// `size × size`. Each output pixel averages a grid of bilinear taps over
/// its footprint in the source (an area filter when shrinking, bilinear when
/// enlarging); outside the image is [`INPUT_BACKGROUND`]. `background`, the
/// capture's own backdrop, only keys out the mask of a frame that has none
/// ([`frame_mask`]).
pub fn prepare_view(
    img: &FrameImage,
    camera: &Camera,
    background: [f32; 3],
    size: usize,
) -> PreparedView {
    let (w, h) = (img.width as usize, img.height as usize);
    let (mask, _) = frame_mask(img, background);
    let (x0, y0, side) = crop_window(&mask, w, h);
    let scale = size as f64 / side;
    // Object on white in the source.
    let comp: Vec<f32> = (0..w * h)
        .flat_map(|i| {
            let m = mask[i];
            let p = &img.rgb[3 * i..3 * i + 3];
            [0, 1, 2].map(|k| p[k] * m + INPUT_BACKGROUND[k] * (1.0 - m))
        })
        .collect();
    let taps = ((side / size as f64).ceil() as usize).clamp(1, 8);
    let sample = |x: f64, y: f64| -> ([f32; 3], f32) {
        // Bilinear at continuous source position (pixel centres at +0.5).
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (ix, iy) = (fx.floor(), fy.floor());
        let (ax, ay) = ((fx - ix) as f32, (fy - iy) as f32);
        let mut rgb = [0.0f32; 3];
        let mut m = 0.0f32;
        for (dy, wy) in [(0.0, 1.0 - ay), (1.0, ay)] {
            for (dx, wx) in [(0.0, 1.0 - ax), (1.0, ax)] {
                let (sx, sy) = (ix + dx, iy + dy);
                let wgt = wx * wy;
                if sx < 0.0 || sy < 0.0 || sx >= w as f64 || sy >= h as f64 {
                    for k in 0..3 {
                        rgb[k] += wgt * INPUT_BACKGROUND[k];
                    }
                    continue;
                }
                let i = sy as usize * w + sx as usize;
                for k in 0..3 {
                    rgb[k] += wgt * comp[3 * i + k];
                }
                m += wgt * mask[i];
            }
        }
        (rgb, m)
    };
    let mut rgb = vec![0.0f32; 3 * size * size];
    let mut out_mask = vec![0.0f32; size * size];
    let inv = 1.0 / (taps * taps) as f32;
    for oy in 0..size {
        for ox in 0..size {
            let (mut acc, mut macc) = ([0.0f32; 3], 0.0f32);
            for ty in 0..taps {
                for tx in 0..taps {
                    let u = ox as f64 + (tx as f64 + 0.5) / taps as f64;
                    let v = oy as f64 + (ty as f64 + 0.5) / taps as f64;
                    let (c, m) = sample(x0 + u / scale, y0 + v / scale);
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                    macc += m;
                }
            }
            for k in 0..3 {
                rgb[(k * size + oy) * size + ox] = acc[k] * inv;
            }
            out_mask[oy * size + ox] = macc * inv;
        }
    }
    let intrinsics = camera.intrinsics.cropped_resized(x0, y0, scale, size as u32, size as u32);
    PreparedView {
        rgb,
        mask: out_mask,
        camera: Camera { intrinsics, ..*camera },
        crop: (x0, y0, side),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_on_the_outermost_pixels_touches_the_border() {
        let mut m = vec![0.0f32; 4 * 3];
        m[5] = 1.0; // (1, 1): inside
        assert!(!touches_border(&m, 4, 3));
        m[7] = 1.0; // (3, 1): the last column
        assert!(touches_border(&m, 4, 3));
        let mut m = vec![0.0f32; 4 * 3];
        m[9] = 0.9; // (1, 2): the last row
        assert!(touches_border(&m, 4, 3));
        // Each border pixel once, also for one-row and one-column images.
        let mut b: Vec<usize> = border_pixels(4, 3).collect();
        b.sort_unstable();
        assert_eq!(b, [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]);
        assert_eq!(border_pixels(3, 1).count(), 3);
        assert_eq!(border_pixels(1, 3).count(), 3);
    }

    use art_core::camera::Intrinsics;
    use art_core::Vec3;

    fn disc_image(w: u32, h: u32, cx: f64, cy: f64, r: f64) -> FrameImage {
        let mut rgb = vec![1.0f32; (w * h * 3) as usize];
        let mut mask = vec![0.0f32; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                if ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt() < r {
                    let i = (y * w + x) as usize;
                    mask[i] = 1.0;
                    rgb[3 * i] = 0.8;
                    rgb[3 * i + 1] = 0.1;
                    rgb[3 * i + 2] = 0.1;
                }
            }
        }
        FrameImage { width: w, height: h, rgb, mask: Some(mask) }
    }

    /// A `w × h` camera 3 in front of the origin, looking at it.
    fn camera(w: u32, h: u32) -> Camera {
        Camera::look_at(Intrinsics::from_fov(w, h, 0.8), Vec3::new(0.0, -3.0, 0.5), Vec3::zeros())
    }

    #[test]
    fn crop_keeps_the_foreground_and_intrinsics_follow() {
        let img = disc_image(200, 100, 150.0, 40.0, 20.0);
        let cam = camera(200, 100);
        let p = prepare_view(&img, &cam, [1.0; 3], 32);
        let (x0, y0, side) = p.crop;
        assert!(x0 <= 130.0 && y0 <= 20.0 && x0 + side >= 170.0 && y0 + side >= 60.0);
        // A world point projects to the same place relative to the crop.
        let q = Vec3::new(0.1, 0.2, 0.05);
        let (u, v, _) = cam.project(&q).expect("visible");
        let (u2, v2, _) = p.camera.project(&q).expect("visible");
        assert!(
            (u2 - (u - x0) * 32.0 / side).abs() < 1e-9
                && (v2 - (v - y0) * 32.0 / side).abs() < 1e-9
        );
        // The disc fills the middle of the output.
        let mid = 16 * 32 + 16;
        assert!(p.mask[mid] > 0.99 && p.mask[0] < 0.01);
        assert!((p.rgb[mid] - 0.8).abs() < 1e-3);
    }

    #[test]
    fn every_view_is_composited_on_white_whatever_its_backdrop() {
        let cam = camera(64, 64);
        let on_white = disc_image(64, 64, 30.0, 34.0, 12.0);
        let mut on_black = on_white.clone();
        let mask = on_black.mask.clone().expect("mask");
        for (i, &m) in mask.iter().enumerate() {
            if m == 0.0 {
                on_black.rgb[3 * i..3 * i + 3].copy_from_slice(&[0.0; 3]);
            }
        }
        let want = prepare_view(&on_white, &cam, [1.0; 3], 32);
        assert_eq!(want.rgb[0], INPUT_BACKGROUND[0]);
        // With its mask, and with the mask keyed out of the black backdrop.
        let got = prepare_view(&on_black, &cam, [0.0; 3], 32);
        assert_eq!(got.rgb, want.rgb);
        on_black.mask = None;
        let keyed = prepare_view(&on_black, &cam, [0.0; 3], 32);
        assert_eq!(keyed.mask, want.mask);
        assert_eq!(keyed.rgb, want.rgb);
    }

    #[test]
    fn the_same_object_at_two_resolutions_gives_the_same_input() {
        let small = disc_image(64, 64, 30.0, 34.0, 12.0);
        let large = disc_image(256, 256, 120.0, 136.0, 48.0);
        let cam_s = camera(64, 64);
        let cam_l = camera(256, 256);
        let a = prepare_view(&small, &cam_s, [1.0; 3], 32);
        let b = prepare_view(&large, &cam_l, [1.0; 3], 32);
        let diff = a.mask.iter().zip(&b.mask).map(|(x, y)| (x - y).abs()).sum::<f32>()
            / a.mask.len() as f32;
        assert!(diff < 0.03, "{diff}");
        assert!(
            (a.camera.intrinsics.fl_x - b.camera.intrinsics.fl_x).abs() / a.camera.intrinsics.fl_x
                < 0.05
        );
    }

    #[test]
    fn a_plain_border_is_uniform_and_a_cluttered_one_is_not() {
        // A grey backdrop with the object touching the bottom edge.
        let (w, h) = (40usize, 30usize);
        let mut rgb = vec![0.5f32; 3 * w * h];
        for y in 20..h {
            for x in 15..25 {
                rgb[3 * (y * w + x)..][..3].copy_from_slice(&[0.9, 0.1, 0.1]);
            }
        }
        let img = FrameImage { width: w as u32, height: h as u32, rgb, mask: None };
        let b = border_colour(&img);
        assert_eq!(b.colour, [0.5; 3]);
        assert!(b.is_uniform() && b.share > 0.8 && b.share < 1.0, "{b:?}");
        // Every pixel a different colour: clutter.
        let noisy: Vec<f32> = (0..3 * w * h).map(|i| ((i * 7919) % 101) as f32 / 100.0).collect();
        let img = FrameImage { width: w as u32, height: h as u32, rgb: noisy, mask: None };
        let b = border_colour(&img);
        assert!(!b.is_uniform() && b.share < 0.2, "{b:?}");
    }

    #[test]
    fn missing_mask_is_estimated_from_the_background() {
        let mut img = disc_image(32, 32, 16.0, 16.0, 6.0);
        let truth = img.mask.take().expect("mask");
        let (m, estimated) = frame_mask(&img, [1.0; 3]);
        assert!(estimated);
        assert_eq!(m, truth);
    }
}
