//! Is a capture in the object frame that the network needs? FORMATS.md asks
//! for the object at the origin, inside a sphere of radius `r`, with +Z up;
//! the network was trained only on such captures and, given cameras moved
//! or scaled away from it, answers with a flat or distorted object without
//! any sign of trouble. A capture that is clearly not in the frame is
//! normalised ([`estimate_object_frame`], `art reconstruct --normalise
//! auto`, the default) or refused with an error that says what is wrong
//! (`--normalise never`).
//!
//! Two checks, on what every capture has (cameras and masks):
//! - **where the object is**: most of each frame's mask must lie inside the
//!   image of the sphere of radius [`SPHERE_MARGIN`]` · r` about the origin
//!   (the margin leaves room for parts opened beyond the rest-state
//!   sphere), and no camera may stand inside the sphere of radius `r`. A
//!   capture translated away from the origin, or scaled up, puts its masks
//!   outside that image; one scaled down puts its cameras inside the sphere;
//! - **which way is up**: the cameras' image-up directions must lean on
//!   average towards +Z ([`MIN_MEAN_UP`]), as every capture of an object
//!   standing upright does; a capture rotated onto its side does not.

use art_core::camera::Camera;
use art_core::nalgebra;
use art_core::{Ray, Similarity, Vec3};

/// The sphere whose image must hold most of each mask, as a multiple of `r`.
pub const SPHERE_MARGIN: f64 = 1.5;
/// The share of each frame's mask that must fall inside that image.
pub const MIN_MASK_IN_SPHERE: f64 = 0.5;
/// The least mean `up · Z` of the cameras' image-up directions (cos 72°).
pub const MIN_MEAN_UP: f64 = 0.3;
/// At most this many mask pixels per frame are tested (evenly strided).
const MAX_TESTED_PIXELS: usize = 20_000;

/// The share of the mask pixels (`mask` row-major `width × height`, > 0.5
/// is object, at `camera`'s resolution) whose ray passes within `radius` of
/// the world origin in front of the camera; `None` for an empty mask.
pub fn mask_share_in_sphere(
    mask: &[f32],
    width: usize,
    height: usize,
    camera: &Camera,
    radius: f64,
) -> Option<f64> {
    let on: Vec<usize> = (0..width * height).filter(|&i| mask[i] > 0.5).collect();
    if on.is_empty() {
        return None;
    }
    let stride = on.len().div_ceil(MAX_TESTED_PIXELS);
    let o = camera.origin();
    let (mut inside, mut tested) = (0usize, 0usize);
    for &i in on.iter().step_by(stride) {
        let (px, py) = ((i % width) as f64 + 0.5, (i / width) as f64 + 0.5);
        let ray = camera.ray_through(px, py);
        // The ray's closest approach to the origin, in front of the camera.
        let t = (-o).dot(&ray.direction).max(0.0);
        let closest = o + ray.direction * t;
        if closest.norm() <= radius {
            inside += 1;
        }
        tested += 1;
    }
    Some(inside as f64 / tested as f64)
}

/// The mean `up · Z` of the cameras' image-up directions (camera +Y in the
/// world).
pub fn mean_up_z(cameras: &[Camera]) -> f64 {
    if cameras.is_empty() {
        return 1.0;
    }
    let sum: f64 =
        cameras.iter().map(|c| (c.world_from_camera.rotation * Vec3::y()).dot(&Vec3::z())).sum();
    sum / cameras.len() as f64
}

/// Why a capture is not in the object frame: the frame concerned (if one)
/// and what is wrong, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct OffFrame {
    pub frame: Option<usize>,
    pub message: String,
}

/// A frame as the checks and the estimate take it: `(mask, width, height,
/// camera)`, the mask row-major in `[0, 1]`.
pub type MaskView<'a> = (&'a [f32], usize, usize, &'a Camera);

/// Checks frames `(mask, width, height, camera)` against the object frame
/// of radius `radius` (module docs); the first problem found, if any.
pub fn check_object_frame(frames: &[MaskView], radius: f64) -> Result<(), OffFrame> {
    let hint = "art reconstruct needs the object at the origin inside a sphere of radius 1 with \
                +Z up (FORMATS.md); move, scale or rotate the cameras so that it is";
    for (i, &(mask, w, h, camera)) in frames.iter().enumerate() {
        let d = camera.origin().norm();
        if d <= radius {
            return Err(OffFrame {
                frame: Some(i),
                message: format!(
                    "the camera stands {d:.3} from the origin, inside the object's sphere of \
                     radius {radius}; {hint}"
                ),
            });
        }
        let r = SPHERE_MARGIN * radius;
        if let Some(share) = mask_share_in_sphere(mask, w, h, camera, r) {
            if share < MIN_MASK_IN_SPHERE {
                return Err(OffFrame {
                    frame: Some(i),
                    message: format!(
                        "only {:.0}% of its mask falls inside the image of the sphere of radius \
                         {r} around the origin (at least {:.0}% is needed); {hint}",
                        100.0 * share,
                        100.0 * MIN_MASK_IN_SPHERE
                    ),
                });
            }
        }
    }
    let cameras: Vec<Camera> = frames.iter().map(|f| *f.3).collect();
    let up = mean_up_z(&cameras);
    if up < MIN_MEAN_UP {
        return Err(OffFrame {
            frame: None,
            message: format!(
                "the cameras' image-up directions do not lean towards +Z (mean up·Z = {up:.2}, at \
                 least {MIN_MEAN_UP} is needed): the object is not upright; {hint}"
            ),
        });
    }
    Ok(())
}

/// Voxels per side of each carving pass of [`estimate_object_frame`].
pub const HULL_CELLS: usize = 48;
/// Yaw steps of the footprint search (per 90°).
const YAW_STEPS: usize = 90;
/// The front snaps to a face of the hull's footprint within this angle of
/// the middle of the cameras' arc (degrees).
pub const MAX_FACE_SNAP_DEG: f64 = 20.0;
/// The silhouette radius (the widest mask over the views, as a distance at
/// the camera's range, from the centre estimate) over the rest-state
/// object's bounding-sphere radius, as measured on 39 generated test
/// samples (3 of each of the 13 categories, 4 views × 2 states): 1.15
/// median, 0.94–1.34. It is larger than 1 because the states open parts
/// beyond the rest-state sphere and the centre is not exact.
pub const SILHOUETTE_OVER_RADIUS: f64 = 1.15;

/// A capture's object frame, as [`estimate_object_frame`] finds it.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedFrame {
    /// A point `x` of the object frame is `s·R·x + t` in the capture.
    pub capture_from_object: Similarity,
    /// How "up" was found: `"given"`, `"cameras"` (the direction every
    /// camera's image x-axis is perpendicular to) or `"mean camera up"`.
    pub up_from: &'static str,
    /// How the centre was found: `"cameras' optical axes"` (the point they
    /// pass nearest, where it lies within every mask's bounding rectangle)
    /// or `"masks' centroids"`.
    pub centre_from: &'static str,
    /// How the front was found: a face of the `"silhouettes' box"` or of
    /// the `"hull's footprint"`, or the middle of the `"cameras' arc"`.
    pub front_from: &'static str,
    /// How the size was found: the `"silhouettes' box"` or the `"widest
    /// silhouette"`.
    pub size_from: &'static str,
    /// The middle of the cameras' arc about "up" (a horizontal unit vector
    /// from the object towards the cameras), the direction the front was
    /// chosen nearest to.
    pub seen_from: Vec3,
}

/// The mask value at the pixel nearest to `(px, py)`, `None` outside.
fn mask_at(mask: &[f32], w: usize, h: usize, px: f64, py: f64) -> Option<f32> {
    if !(px >= 0.0 && py >= 0.0 && px < w as f64 && py < h as f64) {
        return None;
    }
    Some(mask[py as usize * w + px as usize])
}

/// Whether the world point `p` projects into every frame's mask (not
/// outside the image, not behind the camera).
fn inside_every_mask(frames: &[MaskView], p: &Vec3) -> bool {
    frames.iter().all(|&(mask, w, h, cam)| {
        cam.project(p).and_then(|(px, py, _)| mask_at(mask, w, h, px, py)).is_some_and(|m| m > 0.5)
    })
}

/// The frames of each state of a capture, the states in order.
fn frames_by_state<'a>(frames: &[MaskView<'a>], states: &[usize]) -> Vec<Vec<MaskView<'a>>> {
    let mut ids = states.to_vec();
    ids.sort_unstable();
    ids.dedup();
    ids.into_iter()
        .map(|t| frames.iter().zip(states).filter(|&(_, &s)| s == t).map(|(f, _)| *f).collect())
        .collect()
}

/// The smallest pixel rectangle `(x0, y0, x1, y1)` (pixel edges) that
/// holds every pixel of the mask (> 0.5); `None` for an empty mask.
fn mask_bounds(mask: &[f32], w: usize, h: usize) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(usize, usize, usize, usize)> = None;
    for (i, _) in mask.iter().enumerate().take(w * h).filter(|(_, &m)| m > 0.5) {
        let (x, y) = (i % w, i / w);
        b = Some(match b {
            None => (x, y, x, y),
            Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
        });
    }
    b.map(|(x0, y0, x1, y1)| (x0 as f64, y0 as f64, x1 as f64 + 1.0, y1 as f64 + 1.0))
}

/// Whether the world point `p` projects, in front of every frame's
/// camera, into the bounding rectangle of that frame's mask. This, not
/// the mask itself, is what says that the cameras aim at the object: the
/// object's centre (that of its box) need not lie on the object. An
/// opened part uncovers it (the doorway of an opened door, a window's open
/// sash), and a faucet's arch or a ring-shaped handle never covers it.
fn inside_every_mask_bounds(frames: &[MaskView], p: &Vec3) -> bool {
    frames.iter().all(|&(mask, w, h, cam)| {
        let (Some((px, py, _)), Some((x0, y0, x1, y1))) = (cam.project(p), mask_bounds(mask, w, h))
        else {
            return false;
        };
        (x0..=x1).contains(&px) && (y0..=y1).contains(&py)
    })
}

/// The voxel centres of the cube `centre ± half` (`cells`³) that every
/// frame's mask keeps: a voxel is carved by a frame where it falls outside
/// the mask, outside the image or behind the camera (every view of a
/// capture shows the whole object, as the network's preprocessing assumes).
fn carve(frames: &[MaskView], centre: Vec3, half: f64, cells: usize) -> Vec<Vec3> {
    let step = 2.0 * half / cells as f64;
    let mut kept = vec![];
    for k in 0..cells {
        for j in 0..cells {
            for i in 0..cells {
                let x = centre + Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * step
                    - Vec3::repeat(half);
                if inside_every_mask(frames, &x) {
                    kept.push(x);
                }
            }
        }
    }
    kept
}

/// The point nearest (least squares) to the lines along `rays`; `None`
/// where they are all parallel.
fn nearest_to_rays(rays: &[Ray]) -> Option<Vec3> {
    let (mut a, mut b) = (nalgebra::Matrix3::<f64>::zeros(), Vec3::zeros());
    for ray in rays {
        let p = nalgebra::Matrix3::identity() - ray.direction * ray.direction.transpose();
        a += p;
        b += p * ray.origin;
    }
    a.try_inverse().map(|inv| inv * b).filter(|c| c.iter().all(|v| v.is_finite()))
}

/// A plane `normal · x = offset` that the object touches and lies below
/// (`normal · x ≤ offset` for every point of it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentPlane {
    pub normal: Vec3,
    pub offset: f64,
}

/// The four planes through a camera's centre that touch the object where
/// its mask ends: left and right, the vertical planes (containing `up`) at
/// the extreme azimuths of the mask's rays; top and bottom, the planes
/// through the camera's horizontal right axis at their extreme
/// elevations. Each mask pixel on the silhouette's edge contributes the
/// rays through its four corners, so the planes hold the whole pixel.
/// `None` for an empty mask or a camera looking straight along `up`.
pub fn silhouette_planes(
    mask: &[f32],
    width: usize,
    height: usize,
    camera: &Camera,
    up: &Vec3,
) -> Option<Vec<TangentPlane>> {
    let rotation = camera.world_from_camera.rotation;
    let forward = rotation * -Vec3::z();
    let forward = (forward - up * forward.dot(up)).try_normalize(1e-6)?;
    let right = forward.cross(up);
    let on = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && mask[y as usize * width + x as usize] > 0.5
    };
    // The extreme azimuths and elevations, and whether the pixel that gave
    // each lies on the image's border (where the object may go on).
    let mut ext = [
        (f64::INFINITY, false),
        (f64::NEG_INFINITY, false),
        (f64::INFINITY, false),
        (f64::NEG_INFINITY, false),
    ];
    let last = (width as isize - 1, height as isize - 1);
    for y in 0..height as isize {
        for x in 0..width as isize {
            let edge = on(x, y) && !(on(x - 1, y) && on(x + 1, y) && on(x, y - 1) && on(x, y + 1));
            if !edge {
                continue;
            }
            let border = x == 0 || y == 0 || x == last.0 || y == last.1;
            for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                let d = camera.ray_through(x as f64 + dx, y as f64 + dy).direction;
                let a = d.dot(&right).atan2(d.dot(&forward));
                let e = d.dot(up).atan2(d.dot(&forward));
                for (k, v, lower) in [(0, a, true), (1, a, false), (2, e, true), (3, e, false)] {
                    // Beyond the extreme so far; or level with it (a row or
                    // column of the silhouette) away from the border.
                    let beyond = if lower { ext[k].0 - v } else { v - ext[k].0 };
                    if beyond > 1e-9 || (beyond > -1e-9 && ext[k].1 && !border) {
                        ext[k] = (v, border);
                    }
                }
            }
        }
    }
    if !ext[0].0.is_finite() {
        return None;
    }
    let o = camera.origin();
    let toward = |a: f64, side: &Vec3| forward * a.cos() + side * a.sin();
    let normals = [
        // Left and right: vertical planes, outward normals ∓ (ray × up).
        up.cross(&toward(ext[0].0, &right)),
        toward(ext[1].0, &right).cross(up),
        // Bottom and top: planes through the right axis.
        toward(ext[2].0, up).cross(&right),
        right.cross(&toward(ext[3].0, up)),
    ];
    Some(
        normals
            .into_iter()
            .zip(ext)
            .filter(|(_, (_, border))| !*border)
            .map(|(normal, _)| TangentPlane { normal, offset: normal.dot(&o) })
            .collect(),
    )
}

/// A box standing upright: one axis along `up`, the other two turned about
/// it by the yaw that [`fit_upright_box`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UprightBox {
    pub centre: Vec3,
    /// The first horizontal axis (the second is `up × axis`).
    pub axis: Vec3,
    /// Half-extents along `axis`, `up × axis` and `up`.
    pub half: Vec3,
    /// The root-mean-square distance of the planes from the box.
    pub rms: f64,
    /// The largest `rms` over the yaws searched over the smallest: how
    /// sharply the planes pin the yaw down (near 1 for a ball).
    pub contrast: f64,
    /// The fit's smallest singular value over its largest
    /// ([`MIN_BOX_CONDITION`]).
    pub condition: f64,
}

/// The least [`UprightBox::contrast`] at which the box's faces give the
/// front (chosen on 96 re-posed validation captures, plain and random
/// looks; docs/experiments.md, "Estimating a capture's object frame").
pub const MIN_BOX_CONTRAST: f64 = 3.0;

/// The least ratio of the smallest singular value of the box fit's system
/// to its largest. Below it the planes leave the box free along some
/// direction (an opened part cut by the image border loses the planes on
/// that side, and then a centre and a half-extent trade off against each
/// other) and the least-squares box is arbitrary there: an oven's box 0.04
/// tall. On 48 re-posed test captures and on the validation captures the
/// well-posed fits lay at 0.09 and above, the free ones at 0.006 and below.
pub const MIN_BOX_CONDITION: f64 = 0.02;

/// The largest [`roundness`] (a cylinder's fit of the vertical planes over
/// a box's) at which a state reads as round, so that neither its box's nor
/// its footprint's faces give the front, only the cameras' arc. Buckets
/// and trash cans lay at 0.1–5 (their handles and lids stand out of the
/// circle), box-like objects mostly above 1.3; chosen on 240 re-posed
/// validation captures (0.6–0.9 alike: the mean rotation error 4.53° →
/// 4.35°; docs/experiments.md, "Round objects have no faces").
pub const MAX_ROUNDNESS: f64 = 0.75;

/// Yaw steps of the box fit's search (per 90°: a box turned by 90° is the
/// same box).
const BOX_YAW_STEPS: usize = 180;

/// The upright box that best touches the silhouettes' tangent planes
/// ([`silhouette_planes`]), least squares: a box of centre `c`, axes `uᵢ`
/// and half-extents `hᵢ` reaches `n · c + Σᵢ hᵢ |n · uᵢ|` along a normal
/// `n` (its support function), which is linear in `c` and `h` for a fixed
/// yaw; the yaw is searched, from the horizontal direction `start` (so that
/// the search turns with the capture). Every view's planes pin the box from where
/// that camera stands, so views from one side pin its far side too, which
/// the visual hull leaves open. `None` with fewer than 6 planes or none
/// that fit.
pub fn fit_upright_box(planes: &[TangentPlane], up: &Vec3, start: &Vec3) -> Option<UprightBox> {
    let fits: Vec<UprightBox> = searched_yaws(up, start)?
        .filter_map(|axis| fit_upright_box_along(planes, up, &axis))
        .collect();
    let worst = fits.iter().map(|b| b.rms).fold(0.0, f64::max);
    let best = fits.into_iter().min_by(|a, b| a.rms.total_cmp(&b.rms))?;
    Some(UprightBox { contrast: worst / best.rms.max(f64::MIN_POSITIVE), ..best })
}

/// The box fits' first horizontal axes: [`BOX_YAW_STEPS`] over 90° about
/// `up`, from the horizontal direction `start`; `None` where `start` has no
/// horizontal part.
fn searched_yaws(up: &Vec3, start: &Vec3) -> Option<impl Iterator<Item = Vec3>> {
    let e1 = (start - up * start.dot(up)).try_normalize(1e-9)?;
    let e2 = up.cross(&e1);
    Some((0..BOX_YAW_STEPS).map(move |i| {
        let theta = i as f64 * std::f64::consts::FRAC_PI_2 / BOX_YAW_STEPS as f64;
        e1 * theta.cos() + e2 * theta.sin()
    }))
}

/// [`fit_upright_box`] with the first horizontal axis given (`axis`,
/// perpendicular to `up`): the linear least-squares part of the fit.
pub fn fit_upright_box_along(
    planes: &[TangentPlane],
    up: &Vec3,
    axis: &Vec3,
) -> Option<UprightBox> {
    if planes.len() < 6 {
        return None;
    }
    let u2 = up.cross(axis);
    let a = nalgebra::DMatrix::from_fn(planes.len(), 6, |k, j| {
        let n = planes[k].normal;
        match j {
            0..=2 => n[j],
            3 => n.dot(axis).abs(),
            4 => n.dot(&u2).abs(),
            _ => n.dot(up).abs(),
        }
    });
    let b = nalgebra::DVector::from_iterator(planes.len(), planes.iter().map(|p| p.offset));
    let svd = a.clone().svd(true, true);
    let singular = &svd.singular_values;
    let condition = singular.min() / singular.max();
    let x = svd.solve(&b, 1e-12).ok()?;
    let rms = ((&a * &x - &b).norm_squared() / planes.len() as f64).sqrt();
    let half = Vec3::new(x[3], x[4], x[5]);
    (rms.is_finite() && half.iter().all(|&h| h > 0.0)).then(|| UprightBox {
        centre: Vec3::new(x[0], x[1], x[2]),
        axis: *axis,
        half,
        rms,
        contrast: 1.0,
        condition,
    })
}

/// Estimates the object frame of a capture that is not in it (automatic
/// normalisation): frames `(mask, width, height, camera)` of every state,
/// and each frame's state. It is approximate; on 48 re-posed generated
/// test samples (3 of each of the 16 categories, 4 views × 2 states) the
/// centre was off by 0.001 r on average (0.03 at worst; exact on the 560
/// of the whole test split, re-posed; 0.024 on validation captures with
/// random looks, whose cameras aim up to 0.1 off the centre, 0.11 at
/// worst; 0.14 from the centroids alone), the rotation about up 3.9°
/// on average (23° at worst, 4 of 48 over 15°; 4.5° on the whole test
/// split, 43 of 560 over 15°: mostly round objects, whose silhouettes do
/// not show their front, and boxes whose yaw 4 views leave ambiguous), the
/// size within 0.85–1.21 (mean |log ratio| 0.035; docs/experiments.md,
/// "Estimating a capture's object frame", "The centre of an opened object,
/// and a box free in height", "The centre need not lie on the object",
/// "The middle of the cameras' arc" and "Round
/// objects have no faces").
///
/// - **Centre**: the point the cameras' optical axes pass nearest (least
///   squares), where it lies within every mask's bounding rectangle: a
///   capture made around an object keeps it in view (nerfstudio centres
///   object captures on this "focus" too), and the centre of the object's
///   box need not lie on the object itself (a doorway, a faucet's arch).
///   Else the point nearest to the rays through the masks' centroids.
/// - **Up**: `up` when given; otherwise the direction that every camera's
///   image x-axis is perpendicular to (upright cameras have no roll, so
///   their x-axes are horizontal), signed like their image-up; the mean
///   image-up where the x-axes do not pin it down (all cameras at one
///   azimuth).
/// - **The silhouettes' box**: per state, the upright box that best
///   touches the planes where the masks end ([`silhouette_planes`],
///   [`fit_upright_box`]); of the states', the smallest (opening parts
///   makes an object's box larger, so it is the state nearest the rest
///   state).
/// - **Front**: the face of that box nearest the middle of the smallest
///   arc of azimuths that holds every camera ([`middle_of_cameras_arc`]:
///   captures are taken from in front), where
///   the planes pin its yaw down ([`MIN_BOX_CONTRAST`]); else that direction
///   snapped to a face of the smallest rectangle around the footprint of
///   the masks' visual hull ([`HULL_CELLS`]³ voxels carved by every mask,
///   twice) where one is within [`MAX_FACE_SNAP_DEG`]. Object frames follow
///   the faces of box-like objects. A round object (a state whose vertical
///   planes a cylinder fits about as well as a box, [`MAX_ROUNDNESS`]) has
///   no faces: its front is the arc's middle.
/// - **Size**: the half-diagonal of the smallest box that the planes pin
///   down in every direction ([`MIN_BOX_CONDITION`]: an opened part cut by
///   the border leaves a box free in height, and its yaw but not its size
///   is kept); without one, the widest
///   silhouette over the views (the largest angle from the centre's ray to
///   a mask pixel's, at the camera's distance) over
///   [`SILHOUETTE_OVER_RADIUS`]. (The visual hull is too large for this
///   with views from one side only: 1.0–2.0 r on the same samples.)
pub fn estimate_object_frame(
    frames: &[MaskView],
    states: &[usize],
    radius: f64,
    up: Option<Vec3>,
) -> Result<EstimatedFrame, String> {
    if frames.len() < 2 {
        return Err("at least two views are needed to estimate the object frame".into());
    }
    if states.len() != frames.len() {
        return Err(format!("{} frames but {} states", frames.len(), states.len()));
    }
    // The centre: where the cameras' optical axes meet, if that point lies
    // within every mask's bounding rectangle; else the point nearest to the
    // rays through the masks' centroids.
    let mut centroid_rays = Vec::with_capacity(frames.len());
    for &(mask, w, h, cam) in frames {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        for (i, &m) in mask.iter().enumerate().take(w * h) {
            if m > 0.5 {
                sx += (i % w) as f64 + 0.5;
                sy += (i / w) as f64 + 0.5;
                n += 1.0;
            }
        }
        if n == 0.0 {
            return Err("a frame's mask is empty".into());
        }
        centroid_rays.push(cam.ray_through(sx / n, sy / n));
    }
    let axes: Vec<Ray> =
        frames.iter().map(|f| f.3.ray_through(f.3.intrinsics.cx, f.3.intrinsics.cy)).collect();
    let focus = nearest_to_rays(&axes).filter(|p| inside_every_mask_bounds(frames, p));
    let (centre0, centre_from) = match focus {
        Some(p) => (p, "cameras' optical axes"),
        None => (
            nearest_to_rays(&centroid_rays).ok_or(
                "the cameras' rays through the masks do not cross: the views do not share an \
                 object",
            )?,
            "masks' centroids",
        ),
    };
    let nearest =
        frames.iter().map(|f| (f.3.origin() - centre0).norm()).fold(f64::INFINITY, f64::min);
    let first = carve(frames, centre0, 0.75 * nearest, HULL_CELLS);
    if first.is_empty() {
        return Err("no point lies inside every mask: the masks and cameras disagree".into());
    }
    let bbox = art_core::Aabb::from_points(first.iter().copied()).ok_or("empty hull")?;
    let pad = 2.0 * 1.5 * nearest / HULL_CELLS as f64;
    let hull = carve(frames, bbox.center, 0.5 * bbox.size.max() + pad, HULL_CELLS);
    if hull.len() < 8 {
        return Err("the masks' visual hull is a few voxels: the masks and cameras disagree".into());
    }
    // Up.
    let (up, up_from) = match up {
        Some(u) if u.norm() > 0.0 => (u.normalize(), "given"),
        Some(_) => return Err("--up must not be the zero vector".into()),
        None => {
            let mut m = nalgebra::Matrix3::<f64>::zeros();
            let mut mean_up = Vec3::zeros();
            for f in frames {
                let r = f.3.world_from_camera.rotation;
                let x = r * Vec3::x();
                m += x * x.transpose();
                mean_up += r * Vec3::y();
            }
            let eig = m.symmetric_eigen();
            let mut order: Vec<usize> = (0..3).collect();
            order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
            let (low, mid) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
            if mid > 0.0 && low < 0.3 * mid {
                let v: Vec3 = eig.eigenvectors.column(order[0]).into_owned();
                (if v.dot(&mean_up) < 0.0 { -v } else { v }, "cameras")
            } else {
                (mean_up.normalize(), "mean camera up")
            }
        }
    };
    // The front's candidates: the faces of the most compact state's box
    // where the silhouettes pin its yaw down, else those of the smallest
    // rectangle around the hull's footprint, unless a state is round.
    let seen_from = middle_of_cameras_arc(frames.iter().map(|f| f.3.origin() - centre0), &up)
        .unwrap_or_else(|| any_horizontal(&up));
    // A box that the planes leave free along some direction still has its
    // yaw pinned by the planes it has, but not its size.
    let boxes = state_boxes(frames, states, &up, &seen_from);
    let fitted = most_compact(boxes.iter().map(|(b, _)| b));
    let sized =
        most_compact(boxes.iter().map(|(b, _)| b).filter(|b| b.condition >= MIN_BOX_CONDITION));
    // A round object has no faces: neither its box's nor its footprint's.
    let round = boxes.iter().any(|&(_, r)| r <= MAX_ROUNDNESS);
    let pinned = fitted.filter(|b| b.contrast >= MIN_BOX_CONTRAST && !round);
    // The faces that may give the front, with how near the middle of the
    // cameras' arc the nearest must be (a cosine): the box's always, the
    // footprint's within `MAX_FACE_SNAP_DEG`, a round object's none.
    let faces = match &pinned {
        Some(b) => Some((b.axis, -1.0, "silhouettes' box")),
        None if round => None,
        None => Some((
            footprint_face(&hull, &up),
            MAX_FACE_SNAP_DEG.to_radians().cos(),
            "hull's footprint",
        )),
    };
    // The front: that face, else the arc's middle itself.
    let snapped = faces.and_then(|(face, min_cos, from)| {
        let f = nearest_face(&face, &up, &seen_from);
        (f.dot(&seen_from) >= min_cos).then_some((f, from))
    });
    let (front, front_from) = snapped.unwrap_or((seen_from, "cameras' arc"));
    let rotation = object_axes(&up, &front);
    // The size: the box's half-diagonal, the rest-state sphere's radius of
    // a box-like object (and closer on round ones than the larger
    // horizontal half-extent: docs/experiments.md); without a box, the
    // widest silhouette.
    let (size, size_from) = match &sized {
        Some(b) => (b.half.norm(), "silhouettes' box"),
        None => (widest_silhouette(frames, &centre0) / SILHOUETTE_OVER_RADIUS, "widest silhouette"),
    };
    if size <= 0.0 {
        return Err("the masks have no extent".into());
    }
    let (translation, scale) = (centre0, size / radius);
    Ok(EstimatedFrame {
        capture_from_object: Similarity { rotation, translation, scale },
        up_from,
        centre_from,
        front_from,
        size_from,
        seen_from,
    })
}

/// Each state's upright box ([`fit_upright_box`]), for the states whose
/// silhouettes fit one, with how round that state is ([`roundness`]).
fn state_boxes(
    frames: &[MaskView],
    states: &[usize],
    up: &Vec3,
    start: &Vec3,
) -> Vec<(UprightBox, f64)> {
    frames_by_state(frames, states)
        .iter()
        .filter_map(|of_state| {
            let planes: Vec<TangentPlane> = of_state
                .iter()
                .filter_map(|&(m, w, h, c)| silhouette_planes(m, w, h, c, up))
                .flatten()
                .collect();
            let b = fit_upright_box(&planes, up, start)?;
            Some((b, roundness(&planes, up, start).unwrap_or(f64::INFINITY)))
        })
        .collect()
}

/// How much better an upright cylinder fits the vertical planes (those
/// that contain `up`: the left and right edges of the silhouettes) than an
/// upright box does: the cylinder's root-mean-square distance from them
/// over the best box's (both least squares on the same planes; the box's
/// yaw searched). A cylinder of centre `c` and radius `ρ` reaches `n · c +
/// ρ` along a horizontal normal `n`; a box reaches further at its corners.
/// A box-like object's planes leave the cylinder far off (ratio ≫ 1); a
/// round one's fit it as well as any box (≲ 1), whose yaw then says
/// nothing however sharply its fit picks one (4 views per state give 8
/// planes, which a box at some yaw can happen to touch closely).
/// `None` with fewer than 5 vertical planes.
fn roundness(planes: &[TangentPlane], up: &Vec3, start: &Vec3) -> Option<f64> {
    let vertical: Vec<&TangentPlane> =
        planes.iter().filter(|p| p.normal.dot(up).abs() < 1e-6 * p.normal.norm()).collect();
    if vertical.len() < 5 {
        return None;
    }
    let e1 = (start - up * start.dot(up)).try_normalize(1e-9)?;
    let e2 = up.cross(&e1);
    let rms_of = |columns: &dyn Fn(&Vec3) -> Vec<f64>| -> Option<f64> {
        let k = columns(&vertical[0].normal).len();
        let a =
            nalgebra::DMatrix::from_fn(vertical.len(), k, |i, j| columns(&vertical[i].normal)[j]);
        let b = nalgebra::DVector::from_iterator(vertical.len(), vertical.iter().map(|p| p.offset));
        let x = a.clone().svd(true, true).solve(&b, 1e-12).ok()?;
        Some(((&a * &x - &b).norm_squared() / vertical.len() as f64).sqrt())
    };
    let cylinder = rms_of(&|n| vec![n.dot(&e1), n.dot(&e2), 1.0])?;
    let boxed = searched_yaws(up, start)?
        .filter_map(|u1| {
            let u2 = up.cross(&u1);
            rms_of(&|n| vec![n.dot(&e1), n.dot(&e2), n.dot(&u1).abs(), n.dot(&u2).abs()])
        })
        .fold(f64::INFINITY, f64::min);
    Some(cylinder / boxed.max(1e-12))
}

/// The smallest of the states' boxes: the state nearest the rest state, as
/// opening a part makes an object's box larger.
fn most_compact<'a>(boxes: impl Iterator<Item = &'a UprightBox>) -> Option<&'a UprightBox> {
    boxes.min_by(|a, b| a.half.product().total_cmp(&b.half.product()))
}

/// The first axis of the smallest rectangle around the visual hull's
/// footprint on the plane perpendicular to `up`.
fn footprint_face(hull: &[Vec3], up: &Vec3) -> Vec3 {
    let e1 = any_horizontal(up);
    let e2 = up.cross(&e1);
    let flat: Vec<(f64, f64)> = hull.iter().map(|p| (p.dot(&e1), p.dot(&e2))).collect();
    let area = |theta: f64| {
        let (c, s) = (theta.cos(), theta.sin());
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &(u, v) in &flat {
            let q = [c * u + s * v, -s * u + c * v];
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        (hi[0] - lo[0]) * (hi[1] - lo[1])
    };
    let theta = (0..YAW_STEPS)
        .map(|i| i as f64 * std::f64::consts::FRAC_PI_2 / YAW_STEPS as f64)
        .min_by(|a, b| area(*a).total_cmp(&area(*b)))
        .unwrap_or(0.0);
    e1 * theta.cos() + e2 * theta.sin()
}

/// The horizontal direction (perpendicular to `up`) in the middle of the
/// smallest arc of azimuths about `up` that holds every one of `toward`
/// (directions from the object to its cameras): the direction opposite the
/// middle of the widest gap between cameras. A capture is taken from in
/// front, over some arc; the arc's middle does not care how densely each
/// stretch of it was shot, where the cameras' mean direction leans towards
/// the densest (a video lingers). For the generator's cameras (azimuths
/// uniform over ±70°) it is also the closer estimate: the midrange of n
/// uniform draws spreads as 1/n, their mean as 1/√n. On the 560 test
/// captures' 8 cameras (their azimuths about the object's centre) it is
/// 7.8° from the front on average (the mean direction 12.7°); on the 240
/// validation captures', 7.3° (11.7°).
/// `None` when no direction has a horizontal part.
fn middle_of_cameras_arc(toward: impl Iterator<Item = Vec3>, up: &Vec3) -> Option<Vec3> {
    let e1 = any_horizontal(up);
    let e2 = up.cross(&e1);
    let mut azimuths: Vec<f64> = toward
        .filter_map(|d| {
            let flat = d - up * d.dot(up);
            (flat.norm() > 1e-9 * d.norm()).then(|| flat.dot(&e2).atan2(flat.dot(&e1)))
        })
        .collect();
    azimuths.sort_by(f64::total_cmp);
    let (first, last) = (*azimuths.first()?, *azimuths.last()?);
    // The widest gap (`(width, where it starts)`), the one from the last
    // azimuth round to the first included; the arc's middle is opposite
    // the gap's.
    let mut widest = (first + std::f64::consts::TAU - last, last);
    for pair in azimuths.windows(2) {
        if pair[1] - pair[0] > widest.0 {
            widest = (pair[1] - pair[0], pair[0]);
        }
    }
    let middle = widest.1 + 0.5 * widest.0 + std::f64::consts::PI;
    Some(e1 * middle.cos() + e2 * middle.sin())
}

/// Of the four faces of an upright box whose first horizontal axis is
/// `axis` (`±axis`, `±up × axis`), the one nearest `toward`.
pub(crate) fn nearest_face(axis: &Vec3, up: &Vec3, toward: &Vec3) -> Vec3 {
    let side = up.cross(axis);
    [*axis, side, -axis, -side]
        .into_iter()
        .max_by(|a, b| a.dot(toward).total_cmp(&b.dot(toward)))
        .unwrap_or(*axis)
}

/// The object's axes in the capture: Z `up`, Y away from `front` (both
/// unit vectors, perpendicular), X completing a right-handed frame.
pub(crate) fn object_axes(up: &Vec3, front: &Vec3) -> nalgebra::Rotation3<f64> {
    let y = -front;
    let x = y.cross(up);
    nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, *up]))
}

/// A unit vector perpendicular to `up` (a unit vector).
pub(crate) fn any_horizontal(up: &Vec3) -> Vec3 {
    let t = if up.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    (t - up * t.dot(up)).normalize()
}

/// The widest silhouette over the views: the largest angle between the ray
/// to `centre` and a mask pixel's ray, as a distance at the camera's range.
fn widest_silhouette(frames: &[MaskView], centre: &Vec3) -> f64 {
    frames
        .iter()
        .map(|&(mask, w, h, cam)| {
            let to = (centre - cam.origin()).normalize();
            let mut widest: f64 = 0.0;
            for (i, &m) in mask.iter().enumerate().take(w * h) {
                if m > 0.5 {
                    let d = cam.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5).direction;
                    widest = widest.max(d.dot(&to).clamp(-1.0, 1.0).acos());
                }
            }
            (centre - cam.origin()).norm() * widest.min(std::f64::consts::FRAC_PI_2).sin()
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::Intrinsics;
    use art_core::nalgebra::{Translation3, UnitQuaternion};
    use art_core::Isometry;

    /// The mask a camera sees of a ball of radius `ball` at `centre`.
    fn ball_mask(camera: &Camera, centre: Vec3, ball: f64) -> Vec<f32> {
        let (w, h) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
        (0..w * h)
            .map(|i| {
                let ray = camera.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let t = (centre - ray.origin).dot(&ray.direction).max(0.0);
                let hit = (ray.origin + ray.direction * t - centre).norm() <= ball;
                if hit {
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    fn cameras(shift: Vec3, scale: f64) -> Vec<Camera> {
        let k = Intrinsics::from_fov(48, 48, 0.7);
        [(0.3, -3.0, 1.0), (-2.0, -2.2, 0.8), (2.5, -1.5, 1.4)]
            .into_iter()
            .map(|(x, y, z)| Camera::look_at(k, Vec3::new(x, y, z) * scale + shift, shift))
            .collect()
    }

    fn check(cams: &[Camera], centre: Vec3, ball: f64) -> Result<(), OffFrame> {
        let masks: Vec<Vec<f32>> = cams.iter().map(|c| ball_mask(c, centre, ball)).collect();
        let frames: Vec<MaskView> =
            masks.iter().zip(cams).map(|(m, c)| (m.as_slice(), 48, 48, c)).collect();
        check_object_frame(&frames, 1.0)
    }

    #[test]
    fn a_ball_in_the_unit_sphere_is_in_frame_and_moved_or_scaled_captures_are_not() {
        // The object (a ball of radius 0.8 at the origin) seen as FORMATS.md says.
        check(&cameras(Vec3::zeros(), 1.0), Vec3::zeros(), 0.8).expect("in frame");
        // A sphere's image is exactly the rays within its radius.
        let cam = &cameras(Vec3::zeros(), 1.0)[0];
        let m = ball_mask(cam, Vec3::zeros(), 1.5);
        assert_eq!(mask_share_in_sphere(&m, 48, 48, cam, 1.5), Some(1.0));
        // Every camera moved by +100 (the object with them): off frame.
        let shift = Vec3::repeat(100.0);
        let e = check(&cameras(shift, 1.0), shift, 0.8).expect_err("translated");
        assert_eq!(e.frame, Some(0));
        assert!(e.message.contains("inside the image of the sphere"), "{}", e.message);
        // Scaled ×100: the object is 100 times larger than the sphere.
        let e = check(&cameras(Vec3::zeros(), 100.0), Vec3::zeros(), 80.0).expect_err("scaled");
        assert!(e.message.contains("0% of its mask"), "{}", e.message);
        // Scaled ×0.01: the cameras stand inside the sphere.
        let e = check(&cameras(Vec3::zeros(), 0.01), Vec3::zeros(), 0.008).expect_err("small");
        assert!(e.message.contains("inside the object's sphere"), "{}", e.message);
    }

    #[test]
    fn a_capture_rotated_onto_its_side_is_not_upright() {
        let turn = Isometry::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vec3::y_axis(), 0.5 * std::f64::consts::PI),
        );
        let upright = cameras(Vec3::zeros(), 1.0);
        assert!(mean_up_z(&upright) > 0.9);
        let sideways: Vec<Camera> = upright
            .iter()
            .map(|c| Camera { world_from_camera: turn * c.world_from_camera, ..*c })
            .collect();
        let e = check(&sideways, Vec3::zeros(), 0.8).expect_err("sideways");
        assert!(e.frame.is_none() && e.message.contains("not upright"), "{}", e.message);
    }

    /// The mask a camera sees of an upright box (centre, first horizontal
    /// axis, half-extents along it, `Z × axis` and `Z`): slab test.
    fn box_mask(camera: &Camera, centre: Vec3, axis: Vec3, half: Vec3) -> Vec<f32> {
        let (w, h) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
        let axes = [axis, Vec3::z().cross(&axis), Vec3::z()];
        (0..w * h)
            .map(|i| {
                let ray = camera.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let (mut near, mut far) = (0.0f64, f64::INFINITY);
                for k in 0..3 {
                    let (o, d) = ((ray.origin - centre).dot(&axes[k]), ray.direction.dot(&axes[k]));
                    let (t0, t1) = ((-half[k] - o) / d, (half[k] - o) / d);
                    near = near.max(t0.min(t1));
                    far = far.min(t0.max(t1));
                }
                if near <= far {
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Four views (azimuth from −Y towards +X, elevation, in degrees) on
    /// an object's front side.
    const FOUR_VIEWS: [(f64, f64); 4] = [(-60.0, 10.0), (-20.0, 30.0), (15.0, 20.0), (50.0, 5.0)];

    /// 128² cameras looking at `centre` from 3.5 away, one per view of
    /// `views` (azimuth, elevation in degrees).
    fn cameras_around(centre: Vec3, views: &[(f64, f64)]) -> Vec<Camera> {
        let k = Intrinsics::from_fov(128, 128, 0.9);
        views
            .iter()
            .map(|&(az, el)| {
                let (az, el) = (az.to_radians(), el.to_radians());
                let eye =
                    centre + Vec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin()) * 3.5;
                Camera::look_at(k, eye, centre)
            })
            .collect()
    }

    /// The silhouettes' tangent planes of an upright box seen from
    /// [`FOUR_VIEWS`].
    fn four_views_planes(centre: Vec3, axis: Vec3, half: Vec3) -> Vec<TangentPlane> {
        let mut planes = vec![];
        for cam in cameras_around(centre, &FOUR_VIEWS) {
            let mask = box_mask(&cam, centre, axis, half);
            planes.extend(silhouette_planes(&mask, 128, 128, &cam, &Vec3::z()).expect("planes"));
        }
        planes
    }

    /// The silhouettes of an upright box, seen from one side only (its
    /// back never in view), give back its yaw, centre and size.
    #[test]
    fn an_upright_box_is_fitted_to_its_silhouettes_tangent_planes() {
        let yaw: f64 = 20f64.to_radians();
        let axis = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
        let (centre, half) = (Vec3::new(0.1, -0.2, 0.05), Vec3::new(0.5, 0.3, 0.7));
        let planes = four_views_planes(centre, axis, half);
        assert_eq!(planes.len(), 16, "the box is inside every image");
        let fit = fit_upright_box(&planes, &Vec3::z(), &Vec3::x()).expect("fit");
        // The yaw modulo 90° (the fit's axis may be the box's second one).
        let off = fit.axis.dot(&axis).abs().min(1.0).acos().to_degrees();
        assert!(off.min(90.0 - off) < 1.0, "yaw off by {off:.2}°");
        assert!((fit.centre - centre).norm() < 0.02, "centre {:?}", fit.centre);
        let mut got = [fit.half.x, fit.half.y];
        if off > 45.0 {
            got.swap(0, 1);
        }
        for (g, want) in got.iter().chain([fit.half.z].iter()).zip(half.iter()) {
            assert!((g - want).abs() < 0.02, "half-extents {:?}, want {half:?}", fit.half);
        }
        assert!(fit.contrast > 5.0, "the yaw is pinned down: contrast {}", fit.contrast);
        // The whole estimate: the box's faces give the front (the one
        // nearest the cameras, here the box's −axis₂ face), its
        // half-diagonal the size.
        let cams = cameras_around(centre, &FOUR_VIEWS);
        let masks: Vec<Vec<f32>> = cams.iter().map(|c| box_mask(c, centre, axis, half)).collect();
        let frames: Vec<MaskView> =
            masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 128, 128, c)).collect();
        let est = estimate_object_frame(&frames, &[0; 4], 1.0, None).expect("estimate");
        assert_eq!((est.front_from, est.size_from), ("silhouettes' box", "silhouettes' box"));
        let s = est.capture_from_object;
        let front = s.rotation * -Vec3::y();
        let want = -Vec3::z().cross(&axis);
        assert!(front.dot(&want) > 1f64.to_radians().cos(), "front {front:?}, want {want:?}");
        assert!((s.scale / half.norm() - 1.0).abs() < 0.02, "size {} for {}", s.scale, half.norm());
    }

    /// The mask of an upright cylinder (`centre` at mid-height).
    fn cylinder_mask(camera: &Camera, centre: Vec3, radius: f64, half_height: f64) -> Vec<f32> {
        let (w, h) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
        (0..w * h)
            .map(|i| {
                let ray = camera.ray_through((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let o = ray.origin - centre;
                let d = ray.direction;
                // Between the caps, then inside the circle somewhere there.
                let (t0, t1) = ((-half_height - o.z) / d.z, (half_height - o.z) / d.z);
                let (near, far) = (t0.min(t1).max(0.0), t0.max(t1));
                let (a, b) = (d.x * d.x + d.y * d.y, o.x * d.x + o.y * d.y);
                let c = o.x * o.x + o.y * o.y - radius * radius;
                let disc = b * b - a * c;
                let hit = disc >= 0.0 && {
                    let (s0, s1) = ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a);
                    s0.max(near) <= s1.min(far)
                };
                if hit {
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// A cylinder's silhouettes fit a cylinder better than any box, a box's
    /// the other way round; and a cylinder's front is the middle of the
    /// cameras' arc, even where some box happens to touch its few planes
    /// closely at one yaw.
    #[test]
    fn a_round_object_has_no_faces_to_give_its_front() {
        let centre = Vec3::new(0.1, -0.2, 0.05);
        let cams =
            cameras_around(centre, &[(-60.0, 10.0), (-35.0, 30.0), (25.0, 20.0), (50.0, 5.0)]);
        let masks: Vec<Vec<f32>> =
            cams.iter().map(|c| cylinder_mask(c, centre, 0.4, 0.6)).collect();
        let planes: Vec<TangentPlane> = masks
            .iter()
            .zip(&cams)
            .flat_map(|(m, c)| silhouette_planes(m, 128, 128, c, &Vec3::z()).expect("planes"))
            .collect();
        // These 8 planes happen to pin a box's yaw down...
        let fit = fit_upright_box(&planes, &Vec3::z(), &Vec3::x()).expect("fit");
        assert!(fit.contrast >= MIN_BOX_CONTRAST, "contrast {}", fit.contrast);
        // ...but a cylinder fits them better.
        let round = roundness(&planes, &Vec3::z(), &Vec3::x()).expect("roundness");
        assert!(round < MAX_ROUNDNESS, "a cylinder's roundness {round}");
        let yaw: f64 = 20f64.to_radians();
        let axis = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
        let boxed = four_views_planes(centre, axis, Vec3::new(0.5, 0.3, 0.7));
        let square = roundness(&boxed, &Vec3::z(), &Vec3::x()).expect("roundness");
        assert!(square > 2.0, "a box's roundness {square}");
        let frames: Vec<MaskView> =
            masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 128, 128, c)).collect();
        let est = estimate_object_frame(&frames, &[0; 4], 1.0, None).expect("estimate");
        assert_eq!(est.front_from, "cameras' arc");
        // The cameras stand at azimuths −60° to 50°: the arc's middle is −5°.
        // (Here the box's faces happen to lie near it; on the test split's
        // buckets and trash cans a box pinned by a handle or a lid lay 25°–54°
        // off the front.)
        let front = est.capture_from_object.rotation * -Vec3::y();
        let want = Vec3::new((-5f64).to_radians().sin(), -(-5f64).to_radians().cos(), 0.0);
        assert!(front.dot(&want) > 0.5f64.to_radians().cos(), "front {front:?}, want {want:?}");
    }

    /// Without the planes below a box (each view's bottom cut by the
    /// image's border) its height and its centre's height trade off: the
    /// fit flags itself as free ([`MIN_BOX_CONDITION`]) but keeps the yaw,
    /// which the vertical planes pin.
    #[test]
    fn a_box_without_its_bottom_planes_is_free_in_height_but_keeps_its_yaw() {
        let yaw: f64 = 20f64.to_radians();
        let axis = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
        let (centre, half) = (Vec3::new(0.1, -0.2, 0.05), Vec3::new(0.5, 0.3, 0.7));
        let mut planes = four_views_planes(centre, axis, half);
        let whole = fit_upright_box(&planes, &Vec3::z(), &Vec3::x()).expect("fit");
        assert!(whole.condition >= MIN_BOX_CONDITION, "condition {}", whole.condition);
        planes.retain(|p| p.normal.z > -0.3);
        assert_eq!(planes.len(), 12, "the four bottom planes are dropped");
        let free = fit_upright_box(&planes, &Vec3::z(), &Vec3::x()).expect("fit");
        assert!(free.condition < MIN_BOX_CONDITION, "condition {}", free.condition);
        let off = free.axis.dot(&axis).abs().min(1.0).acos().to_degrees();
        assert!(off.min(90.0 - off) < 1.0, "yaw off by {off:.2}°");
    }

    /// A silhouette cut by the image's border gives no plane on that side:
    /// the object may go on beyond it.
    #[test]
    fn a_silhouette_cut_by_the_border_has_no_plane_there() {
        let cam = Camera::look_at(
            Intrinsics::from_fov(64, 64, 0.8),
            Vec3::new(0.0, -3.0, 0.0),
            Vec3::zeros(),
        );
        let inside: Vec<f32> = (0..64 * 64)
            .map(|i| f32::from((10..30).contains(&(i % 64)) && (20..40).contains(&(i / 64))))
            .collect();
        assert_eq!(silhouette_planes(&inside, 64, 64, &cam, &Vec3::z()).map(|p| p.len()), Some(4));
        let cut: Vec<f32> =
            (0..64 * 64).map(|i| f32::from(i % 64 < 20 && (20..40).contains(&(i / 64)))).collect();
        let planes = silhouette_planes(&cut, 64, 64, &cam, &Vec3::z()).expect("planes");
        assert_eq!(planes.len(), 3);
        // The left plane (outward normal towards −X) is the one missing.
        assert!(planes.iter().all(|p| p.normal.x > -0.5), "{planes:?}");
    }

    /// A ball: the estimate finds its centre and size, and the cameras' up;
    /// the same cameras moved, scaled and turned give the same estimate
    /// carried along (the estimate commutes with a change of frame).
    #[test]
    fn the_frame_of_a_ball_is_found_in_any_frame() {
        let cams = cameras(Vec3::zeros(), 1.0);
        let masks: Vec<Vec<f32>> = cams.iter().map(|c| ball_mask(c, Vec3::zeros(), 0.8)).collect();
        let frames: Vec<MaskView> =
            masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 48, 48, c)).collect();
        let est = estimate_object_frame(&frames, &[0, 0, 1], 1.0, None).expect("estimate");
        let s = est.capture_from_object;
        assert!(s.translation.norm() < 0.02, "centre {:?}", s.translation);
        // A ball's box (from the two views of state 0) is its cube, whose
        // half-diagonal reaches past the ball, up to √3 times its radius:
        // the size is made for box-like objects.
        assert_eq!(est.size_from, "silhouettes' box");
        assert!(s.scale > 0.8 && s.scale < 0.8 * 3f64.sqrt(), "radius {}", s.scale);
        assert!((s.rotation * Vec3::z() - Vec3::z()).norm() < 1e-6, "up");
        assert_eq!(est.up_from, "cameras");
        let moved = Similarity {
            rotation: nalgebra::Rotation3::from_euler_angles(0.4, -1.1, 2.0),
            translation: Vec3::new(100.0, -40.0, 7.0),
            scale: 9.0,
        };
        let cams2: Vec<Camera> = cams
            .iter()
            .map(|c| Camera { world_from_camera: moved.apply_isometry(&c.world_from_camera), ..*c })
            .collect();
        let frames2: Vec<MaskView> =
            masks.iter().zip(&cams2).map(|(m, c)| (m.as_slice(), 48, 48, c)).collect();
        let s2 = estimate_object_frame(&frames2, &[0, 0, 1], 1.0, None)
            .expect("estimate")
            .capture_from_object;
        let want = moved.compose(&s);
        assert!((s2.translation - want.translation).norm() < 1e-6 * 9.0, "centre");
        assert!((s2.scale - want.scale).abs() < 1e-6 * 9.0, "scale");
        assert!((s2.rotation * Vec3::z() - want.rotation * Vec3::z()).norm() < 1e-6, "up");
    }

    /// The middle of the cameras' arc ignores how densely each stretch of
    /// it was shot, and an arc may straddle the back (±180°).
    #[test]
    fn the_front_seen_from_is_the_middle_of_the_cameras_arc() {
        let up = Vec3::z();
        let toward = |degrees: &[f64]| -> Vec<Vec3> {
            degrees
                .iter()
                .map(|d| {
                    let a = d.to_radians();
                    Vec3::new(a.cos(), a.sin(), 0.3) * 4.0
                })
                .collect()
        };
        let azimuth = |v: Vec3| v.y.atan2(v.x).to_degrees();
        // Four cameras at one end of a 130° arc, one at the other: the
        // mean direction leans to −49°, the arc's middle is at −5°.
        let dense = toward(&[-70.0, -65.0, -60.0, -55.0, 60.0]);
        let middle = middle_of_cameras_arc(dense.into_iter(), &up).expect("an arc");
        assert!((azimuth(middle) + 5.0).abs() < 1e-9, "{}", azimuth(middle));
        assert!((middle.norm() - 1.0).abs() < 1e-12 && middle.z == 0.0);
        let behind = toward(&[170.0, -170.0, 150.0]);
        let middle = middle_of_cameras_arc(behind.into_iter(), &up).expect("an arc");
        assert!((azimuth(middle).rem_euclid(360.0) - 170.0).abs() < 1e-9, "{}", azimuth(middle));
        // Straight overhead there is no azimuth.
        assert_eq!(middle_of_cameras_arc([Vec3::z()].into_iter(), &up), None);
    }

    /// An opened part may uncover the point the cameras aim at (a doorway),
    /// in one state or in all: the centre is still where their optical axes
    /// meet, since it lies within every mask's bounding rectangle.
    #[test]
    fn the_centre_is_where_the_optical_axes_meet_when_a_hole_uncovers_it() {
        let cams = cameras(Vec3::zeros(), 1.0);
        let holed = |c: &Camera| {
            let (px, py, _) = c.project(&Vec3::zeros()).expect("in front");
            let mut m = ball_mask(c, Vec3::zeros(), 0.8);
            for (i, v) in m.iter_mut().enumerate() {
                let (x, y) = ((i % 48) as f64 + 0.5, (i / 48) as f64 + 0.5);
                if (x - px).hypot(y - py) < 4.0 {
                    *v = 0.0;
                }
            }
            m
        };
        let estimate = |states: &[usize], holed_in: &[usize]| {
            let masks: Vec<Vec<f32>> =
                cams.iter()
                    .zip(states)
                    .map(|(c, s)| {
                        if holed_in.contains(s) {
                            holed(c)
                        } else {
                            ball_mask(c, Vec3::zeros(), 0.8)
                        }
                    })
                    .collect();
            let frames: Vec<MaskView> =
                masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 48, 48, c)).collect();
            estimate_object_frame(&frames, states, 1.0, None).expect("estimate").centre_from
        };
        assert_eq!(estimate(&[0, 0, 1], &[1]), "cameras' optical axes");
        assert_eq!(estimate(&[0, 1, 1], &[0]), "cameras' optical axes");
        assert_eq!(estimate(&[0, 0, 1], &[0, 1]), "cameras' optical axes");
    }

    /// A mask's bounding rectangle holds whole pixels, in pixel edges.
    #[test]
    fn a_mask_is_bounded_by_its_pixels_edges() {
        let mut mask = vec![0.0f32; 4 * 3];
        assert_eq!(mask_bounds(&mask, 4, 3), None);
        mask[1] = 1.0; // (1, 0)
        mask[2 * 4 + 2] = 0.8; // (2, 2)
        mask[3] = 0.5; // (3, 0), not object
        assert_eq!(mask_bounds(&mask, 4, 3), Some((1.0, 0.0, 3.0, 3.0)));
    }

    /// Cameras that look at the object give its centre where their optical
    /// axes meet (here an off-centre point of a ball, which its centroid
    /// rays would miss); cameras whose axes meet outside the masks'
    /// bounding rectangles fall back to the masks' centroids.
    #[test]
    fn the_centre_is_where_the_optical_axes_meet_when_every_mask_holds_it() {
        let (ball, aim) = (Vec3::new(0.5, -0.3, 0.2), Vec3::new(0.8, -0.3, 0.4));
        let k = Intrinsics::from_fov(64, 64, 1.2);
        let eyes = [(0.3, -3.0, 1.0), (-2.0, -2.2, 0.8), (2.5, -1.5, 1.4)];
        let estimate = |target: Vec3| {
            let cams: Vec<Camera> = eyes
                .iter()
                .map(|&(x, y, z)| Camera::look_at(k, Vec3::new(x, y, z) + ball, target))
                .collect();
            let masks: Vec<Vec<f32>> = cams.iter().map(|c| ball_mask(c, ball, 0.6)).collect();
            let frames: Vec<MaskView> =
                masks.iter().zip(&cams).map(|(m, c)| (m.as_slice(), 64, 64, c)).collect();
            estimate_object_frame(&frames, &[0, 0, 1], 1.0, None).expect("estimate")
        };
        let est = estimate(aim);
        assert_eq!(est.centre_from, "cameras' optical axes");
        let t = est.capture_from_object.translation;
        assert!((t - aim).norm() < 1e-6, "centre {t:?}, the cameras aim at {aim:?}");
        let est = estimate(ball + Vec3::new(0.0, 0.0, 0.9));
        assert_eq!(est.centre_from, "masks' centroids");
        let t = est.capture_from_object.translation;
        assert!((t - ball).norm() < 0.05, "centre {t:?}, the ball at {ball:?}");
    }
}
