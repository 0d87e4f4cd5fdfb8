//! Renders compared with analytic projections and ray casts.

use art_core::camera::{Camera, Intrinsics};
use art_core::nalgebra::{Translation3, UnitQuaternion};
use art_core::{Aabb, Isometry, Ray, Texture, TriMesh, Vec3};
use art_raster::{render, Lighting, MeshInstance, Render, RenderSettings, BACKGROUND_PART};

fn camera(size: u32, eye: Vec3, target: Vec3) -> Camera {
    Camera::look_at(Intrinsics::from_fov(size, size, 0.7), eye, target)
}

fn centre_ray(cam: &Camera, px: u32, py: u32) -> Ray {
    cam.ray_through(px as f64 + 0.5, py as f64 + 0.5)
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull (counter-clockwise in pixel coordinates, Andrew's monotone chain).
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2
                && cross2(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Signed distance (pixels) from `p` to the hull's boundary, positive inside.
fn hull_inside_distance(hull: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut d = f64::INFINITY;
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        d = d.min(cross2(a, b, p) / len);
    }
    d
}

fn projected_hull(cam: &Camera, b: &Aabb) -> Vec<[f64; 2]> {
    convex_hull(
        b.corners()
            .iter()
            .map(|c| {
                let (x, y, _) = cam.project(c).expect("in front");
                [x, y]
            })
            .collect(),
    )
}

/// A box with 8 shared vertices and 12 triangles (outward, counter-clockwise).
fn shared_vertex_box(b: &Aabb, color: [f32; 3]) -> TriMesh {
    let c = b.corners();
    let positions = c.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    // Corner i: bit 0 = +x, bit 1 = +y, bit 2 = +z.
    let quads =
        [[4, 6, 2, 0], [3, 7, 5, 1], [1, 5, 4, 0], [6, 7, 3, 2], [2, 3, 1, 0], [5, 7, 6, 4]];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    let m = TriMesh { positions, triangles, base_color: color, ..Default::default() };
    assert!(m.signed_volume() > 0.0);
    m
}

fn quad(corners: [[f32; 3]; 4], uvs: [[f32; 2]; 4], color: [f32; 3]) -> TriMesh {
    TriMesh {
        positions: corners.to_vec(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        uvs: Some(uvs.to_vec()),
        base_color: color,
        ..Default::default()
    }
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    inter as f64 / union as f64
}

#[test]
fn box_silhouette_matches_analytic_projection() {
    let b = Aabb { center: Vec3::new(0.1, 0.0, 0.05), size: Vec3::new(1.0, 0.6, 0.8) };
    let mesh = TriMesh::cuboid(&b, [0.7, 0.5, 0.3]);
    for eye in [Vec3::new(1.8, -3.0, 1.5), Vec3::new(-2.5, -1.0, -1.2), Vec3::new(0.3, 2.8, 2.0)] {
        let cam = camera(128, eye, Vec3::zeros());
        let r = render(&[MeshInstance::new(&mesh, 0)], &cam, &RenderSettings::default());
        let hull = projected_hull(&cam, &b);
        let mut want = Vec::new();
        for py in 0..128 {
            for px in 0..128 {
                want.push(hull_inside_distance(&hull, [px as f64 + 0.5, py as f64 + 0.5]) > 0.0);
            }
        }
        let got: Vec<bool> = r.mask8().iter().map(|&m| m > 127).collect();
        let score = iou(&got, &want);
        assert!(score >= 0.99, "IoU {score} from {eye:?}");
        // Total coverage equals the hull's area (supersampling is unbiased).
        let area: f64 = (0..hull.len())
            .map(|i| {
                let (p, q) = (hull[i], hull[(i + 1) % hull.len()]);
                0.5 * (p[0] * q[1] - p[1] * q[0])
            })
            .sum();
        let coverage: f64 = r.alpha.iter().map(|&a| a as f64).sum();
        assert!(
            (coverage - area.abs()).abs() < 2e-3 * area.abs(),
            "coverage {coverage} vs area {area}"
        );
        // Alpha is the exact coverage: 1 well inside, 0 well outside.
        for py in 0..128u32 {
            for px in 0..128u32 {
                let d = hull_inside_distance(&hull, [px as f64 + 0.5, py as f64 + 0.5]);
                let a = r.alpha[(py * 128 + px) as usize];
                if d > 0.75 {
                    assert_eq!(a, 1.0, "pixel ({px}, {py})");
                } else if d < -0.75 {
                    assert_eq!(a, 0.0, "pixel ({px}, {py})");
                }
            }
        }
    }
}

/// Nearest box hit along `ray`: (box index, distance), robust to boxes
/// scaled by `1 ± eps` (`None` for the class when they disagree).
fn analytic_hit(boxes: &[Aabb], ray: &Ray, scale: f64) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, b) in boxes.iter().enumerate() {
        let s = Aabb { center: b.center, size: b.size * scale };
        if let Some((t0, _)) = s.intersect_ray(ray) {
            if best.is_none_or(|(_, t)| t0 < t) {
                best = Some((i, t0));
            }
        }
    }
    best
}

fn two_box_scene() -> ([Aabb; 2], [TriMesh; 2]) {
    let a = Aabb { center: Vec3::new(-0.3, 0.2, 0.0), size: Vec3::new(0.6, 0.7, 0.9) };
    let b = Aabb { center: Vec3::new(0.2, -0.35, -0.1), size: Vec3::new(0.5, 0.4, 0.5) };
    ([a, b], [TriMesh::cuboid(&a, [0.8, 0.2, 0.2]), TriMesh::cuboid(&b, [0.2, 0.2, 0.8])])
}

#[test]
fn part_and_depth_match_ray_casts_on_two_boxes() {
    let (boxes, meshes) = two_box_scene();
    let cam = camera(128, Vec3::new(1.0, -3.0, 1.2), Vec3::new(0.0, 0.0, 0.0));
    let insts = [MeshInstance::new(&meshes[0], 3), MeshInstance::new(&meshes[1], 7)];
    let parts = [3u8, 7u8];
    let r = render(&insts, &cam, &RenderSettings::default());
    let (mut checked, mut ambiguous, mut max_err) = (0, 0, 0.0f64);
    for py in 0..128u32 {
        for px in 0..128u32 {
            let o = (py * 128 + px) as usize;
            let ray = centre_ray(&cam, px, py);
            let (lo, mid, hi) = (
                analytic_hit(&boxes, &ray, 1.0 - 1e-3),
                analytic_hit(&boxes, &ray, 1.0),
                analytic_hit(&boxes, &ray, 1.0 + 1e-3),
            );
            if lo.map(|h| h.0) != hi.map(|h| h.0) {
                ambiguous += 1;
                continue;
            }
            checked += 1;
            match mid {
                None => {
                    assert_eq!(r.part[o], BACKGROUND_PART, "pixel ({px}, {py})");
                    assert_eq!(r.depth[o], 0.0);
                }
                Some((i, t)) => {
                    assert_eq!(r.part[o], parts[i], "pixel ({px}, {py})");
                    max_err = max_err.max((r.depth[o] as f64 - t).abs());
                }
            }
        }
    }
    assert!(ambiguous < 128 * 128 / 20, "{ambiguous} ambiguous pixels");
    assert!(checked > 0);
    assert!(max_err < 1e-4, "max depth error {max_err}");
}

#[test]
fn shared_vertex_box_has_no_cracks() {
    let b = Aabb { center: Vec3::new(0.0, 0.0, 0.0), size: Vec3::new(0.9, 0.7, 1.1) };
    let mesh = shared_vertex_box(&b, [0.5; 3]);
    let settings = RenderSettings { supersample: 1, ..Default::default() };
    for (n, eye) in [
        Vec3::new(1.7, -2.9, 1.3),
        Vec3::new(-2.0, -2.0, -2.0),
        Vec3::new(2.9, 0.4, 0.9),
        Vec3::new(0.01, -3.2, 0.02),
    ]
    .into_iter()
    .enumerate()
    {
        let cam = camera(128, eye, Vec3::new(0.05, 0.02, -0.03));
        let r = render(&[MeshInstance::new(&mesh, 0)], &cam, &settings);
        let hull = projected_hull(&cam, &b);
        for py in 0..128u32 {
            for px in 0..128u32 {
                let o = (py * 128 + px) as usize;
                let d = hull_inside_distance(&hull, [px as f64 + 0.5, py as f64 + 0.5]);
                assert!(r.alpha[o] == 0.0 || r.alpha[o] == 1.0);
                if d > 0.01 {
                    assert_eq!(r.alpha[o], 1.0, "view {n}: hole at ({px}, {py})");
                    // A crack would show a back face: the depth must be the front one.
                    let (t, _) = b.intersect_ray(&centre_ray(&cam, px, py)).expect("hits");
                    assert!(
                        (r.depth[o] as f64 - t).abs() < 1e-4,
                        "view {n}: depth at ({px}, {py})"
                    );
                } else if d < -0.01 {
                    assert_eq!(r.alpha[o], 0.0, "view {n}: spill at ({px}, {py})");
                }
            }
        }
    }
}

fn quadrant_texture() -> Texture {
    // 8×8, row 0 at the top: red | green over blue | yellow.
    let mut rgb = Vec::new();
    for y in 0..8 {
        for x in 0..8 {
            rgb.extend_from_slice(match (x < 4, y < 4) {
                (true, true) => &[255u8, 0, 0],
                (false, true) => &[0, 255, 0],
                (true, false) => &[0, 0, 255],
                (false, false) => &[255, 255, 0],
            });
        }
    }
    Texture { width: 8, height: 8, rgb }
}

fn unlit() -> RenderSettings {
    RenderSettings {
        lighting: Lighting { ambient: 1.0, diffuse: 0.0, ..Default::default() },
        ..Default::default()
    }
}

fn pixel(r: &Render, px: u32, py: u32) -> [f32; 3] {
    let o = 3 * (py * r.width + px) as usize;
    [r.rgb[o], r.rgb[o + 1], r.rgb[o + 2]]
}

#[test]
fn textured_quad_shows_texels_the_right_way_up() {
    // The quad y = 0 facing −Y, u along +X, v along +Z (v = 0 at the bottom).
    let mut mesh = quad(
        [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]],
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        [1.0; 3],
    );
    mesh.texture = Some(quadrant_texture());
    let cam = camera(64, Vec3::new(0.0, -4.0, 0.0), Vec3::zeros());
    let r = render(&[MeshInstance::new(&mesh, 0)], &cam, &unlit());
    let expect = [
        (Vec3::new(-0.5, 0.0, 0.5), [1.0, 0.0, 0.0]),
        (Vec3::new(0.5, 0.0, 0.5), [0.0, 1.0, 0.0]),
        (Vec3::new(-0.5, 0.0, -0.5), [0.0, 0.0, 1.0]),
        (Vec3::new(0.5, 0.0, -0.5), [1.0, 1.0, 0.0]),
    ];
    for (p, want) in expect {
        let (x, y, _) = cam.project(&p).expect("in front");
        let got = pixel(&r, x as u32, y as u32);
        for ch in 0..3 {
            assert!((got[ch] - want[ch]).abs() < 1e-3, "{p:?}: {got:?} vs {want:?}");
        }
    }
    // Base colour multiplies the texture.
    mesh.base_color = [0.5, 1.0, 1.0];
    let r = render(&[MeshInstance::new(&mesh, 0)], &cam, &unlit());
    let (x, y, _) = cam.project(&Vec3::new(-0.5, 0.0, 0.5)).expect("in front");
    assert!((pixel(&r, x as u32, y as u32)[0] - 0.5).abs() < 1e-3);
}

#[test]
fn uvs_and_vertex_colours_are_perspective_correct() {
    // A long floor z = −0.5 receding from the camera; u and the red vertex
    // colour both grow linearly with y along it.
    let (y0, y1) = (-1.0f32, 3.0f32);
    let corners = [[-1.0, y0, -0.5], [1.0, y0, -0.5], [1.0, y1, -0.5], [-1.0, y1, -0.5]];
    let uvs = [[0.1, 0.5], [0.1, 0.5], [0.9, 0.5], [0.9, 0.5]];
    let mut textured = quad(corners, uvs, [1.0; 3]);
    // R = column index / 255: bilinear lookup is affine in u inside.
    let rgb = (0..4).flat_map(|_| (0..256).flat_map(|x| [x as u8, 0, 0])).collect();
    textured.texture = Some(Texture { width: 256, height: 4, rgb });
    let mut coloured = quad(corners, uvs, [1.0; 3]);
    coloured.uvs = None;
    coloured.colors =
        Some(vec![[0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.9, 0.0, 0.0], [0.9, 0.0, 0.0]]);
    let cam = camera(96, Vec3::new(0.0, -2.0, 0.4), Vec3::new(0.0, 0.5, -0.5));
    for (name, mesh) in [("texture", &textured), ("colours", &coloured)] {
        let r = render(&[MeshInstance::new(mesh, 0)], &cam, &unlit());
        let mut checked = 0;
        let mut max_err = 0.0f64;
        for py in 0..96u32 {
            for px in 0..96u32 {
                if r.alpha[(py * 96 + px) as usize] < 1.0 {
                    continue;
                }
                let ray = centre_ray(&cam, px, py);
                let t = (-0.5 - ray.origin.z) / ray.direction.z;
                let hit = ray.at(t);
                if hit.x.abs() > 0.99 || hit.y < y0 as f64 + 0.01 || hit.y > y1 as f64 - 0.01 {
                    continue;
                }
                let f = (hit.y - y0 as f64) / (y1 - y0) as f64;
                let u = 0.1 + 0.8 * f;
                let want = if name == "texture" { (u * 256.0 - 0.5) / 255.0 } else { u };
                max_err = max_err.max((pixel(&r, px, py)[0] as f64 - want).abs());
                checked += 1;
            }
        }
        assert!(checked > 1000, "{name}: {checked} pixels");
        assert!(max_err < 2e-3, "{name}: max error {max_err}");
    }
}

#[test]
fn two_sided_flat_lambert() {
    let front = quad(
        [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]],
        [[0.0; 2]; 4],
        [0.5, 0.5, 0.5],
    );
    let mut back = front.clone();
    for t in &mut back.triangles {
        t.swap(1, 2);
    }
    let cam = camera(32, Vec3::new(0.0, -4.0, 0.0), Vec3::zeros());
    let centre = |m: &TriMesh, lighting: Lighting| {
        let r = render(
            &[MeshInstance::new(m, 0)],
            &cam,
            &RenderSettings { lighting, ..Default::default() },
        );
        pixel(&r, 16, 16)[0]
    };
    // Default light (−1, −2, 2)/3 against the normal −Y: cos = 2/3.
    let want = 0.5 * (0.45 + 0.6 * 2.0 / 3.0);
    assert!((centre(&front, Lighting::default()) - want).abs() < 1e-5);
    // Seen from behind, the face is lit as if it faced the camera.
    assert!((centre(&back, Lighting::default()) - want).abs() < 1e-5);
    let from_behind =
        Lighting { direction_to_light: Vec3::new(0.0, 1.0, 0.0), ..Default::default() };
    assert!((centre(&front, from_behind) - 0.5 * 0.45).abs() < 1e-5);
    assert!((centre(&back, from_behind) - 0.5 * 0.45).abs() < 1e-5);
}

/// The Blinn–Phong highlight of a flat face: [`art_raster::face_light`] on
/// analytic unit vectors (head-on with the light behind the camera: `n·h =
/// 1`, the full `specular`; light at 90° to the view: `h` at 45°), and the
/// renderer adding it to the lit colour with the view direction of each
/// triangle's centroid; without a highlight nothing changes.
#[test]
fn flat_highlight_is_blinn_phong() {
    let head_on = Lighting {
        direction_to_light: Vec3::new(0.0, -1.0, 0.0),
        ambient: 0.2,
        diffuse: 0.6,
        specular: 0.3,
        shininess: 8.0,
    };
    let (n, v) = ([0.0, -1.0, 0.0], [0.0, -1.0, 0.0]);
    let (shade, highlight) = art_raster::face_light(&head_on, n, [0.0, -1.0, 0.0], v);
    assert!((shade - 0.8).abs() < 1e-6 && (highlight - 0.3).abs() < 1e-6);
    let (shade, highlight) = art_raster::face_light(&head_on, n, [1.0, 0.0, 0.0], v);
    assert!((shade - 0.2).abs() < 1e-6);
    assert!((highlight - 0.3 * 0.5f32.sqrt().powf(8.0)).abs() < 1e-6, "{highlight}");

    let face = quad(
        [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]],
        [[0.0; 2]; 4],
        [0.25, 0.25, 0.25],
    );
    let eye = Vec3::new(0.0, -4.0, 0.0);
    let cam = camera(32, eye, Vec3::zeros());
    let centre = |lighting: Lighting| {
        let settings = RenderSettings { lighting, supersample: 1, ..Default::default() };
        pixel(&render(&[MeshInstance::new(&face, 0)], &cam, &settings), 16, 16)[0]
    };
    // Both triangles' centroids are (±1/3, 0, ∓1/3) from the centre: the
    // same highlight either side of the diagonal.
    let to_eye = (eye - Vec3::new(1.0 / 3.0, 0.0, -1.0 / 3.0)).normalize();
    for light in [Vec3::new(0.0, -1.0, 0.0), Vec3::new(1.0, 0.0, 0.0)] {
        let lighting = Lighting { direction_to_light: light, ..head_on };
        let (shade, highlight) =
            art_raster::face_light(&lighting, n, [light.x, light.y, light.z], to_eye.into());
        let want = 0.25 * shade + highlight;
        assert!((centre(lighting) - want).abs() < 1e-4, "{} vs {want}", centre(lighting));
        let dull = Lighting { specular: 0.0, ..lighting };
        assert!((centre(dull) - 0.25 * shade).abs() < 1e-4);
    }
}

#[test]
fn posed_mesh_renders_like_the_transformed_mesh() {
    let b = Aabb { center: Vec3::new(0.1, 0.0, 0.2), size: Vec3::new(0.6, 0.4, 0.5) };
    let mut mesh = TriMesh::cuboid(&b, [1.0; 3]);
    mesh.texture = Some(quadrant_texture());
    let pose = Isometry::from_parts(
        Translation3::new(0.2, -0.1, 0.15),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.9),
    );
    let moved = mesh.transformed(&pose);
    let cam = camera(96, Vec3::new(1.5, -2.5, 1.4), Vec3::zeros());
    let s = RenderSettings::default();
    let a = render(&[MeshInstance::posed(&mesh, pose, 2)], &cam, &s);
    let c = render(&[MeshInstance::new(&moved, 2)], &cam, &s);
    let n = a.alpha.len() as f64;
    let mean = |x: &[f32], y: &[f32]| {
        x.iter().zip(y).map(|(p, q)| (p - q).abs() as f64).sum::<f64>() / x.len() as f64
    };
    assert!(mean(&a.alpha, &c.alpha) < 1e-3);
    assert!(mean(&a.rgb, &c.rgb) < 2e-3);
    let part_diff = a.part.iter().zip(&c.part).filter(|(p, q)| p != q).count();
    assert!((part_diff as f64) < n * 2e-3, "{part_diff} part pixels differ");
    assert!(a.alpha.iter().filter(|&&v| v > 0.0).count() > 500);
    for ((&da, &dc), (&pa, &pc)) in a.depth.iter().zip(&c.depth).zip(a.part.iter().zip(&c.part)) {
        if pa == pc && pa != BACKGROUND_PART {
            assert!((da - dc).abs() < 1e-4);
        }
    }
}

#[test]
fn near_plane_clips_geometry_behind_the_camera() {
    // A 100×100 floor under the camera, most of it behind or beside it.
    let h = 50.0f32;
    let floor =
        quad([[-h, -h, -0.5], [h, -h, -0.5], [h, h, -0.5], [-h, h, -0.5]], [[0.0; 2]; 4], [0.6; 3]);
    let cam = camera(64, Vec3::new(0.0, 0.0, 0.5), Vec3::new(0.3, 5.0, 0.0));
    let r = render(&[MeshInstance::new(&floor, 1)], &cam, &RenderSettings::default());
    let (mut hits, mut ambiguous) = (0, 0);
    for py in 0..64u32 {
        for px in 0..64u32 {
            let o = (py * 64 + px) as usize;
            let ray = centre_ray(&cam, px, py);
            let t = (-0.5 - ray.origin.z) / ray.direction.z;
            let p = ray.at(t);
            let m = p.x.abs().max(p.y.abs());
            if t > 0.0 && (m - h as f64).abs() < 0.5 {
                ambiguous += 1;
                continue;
            }
            if t > 0.0 && m < h as f64 {
                hits += 1;
                assert_eq!(r.part[o], 1, "pixel ({px}, {py})");
                assert!(
                    (r.depth[o] as f64 - t).abs() < 1e-4 * t,
                    "pixel ({px}, {py}): {} vs {t}",
                    r.depth[o]
                );
            } else {
                assert_eq!(r.part[o], BACKGROUND_PART, "pixel ({px}, {py})");
                assert_eq!(r.alpha[o], 0.0);
            }
        }
    }
    assert!(hits > 1000 && ambiguous < 200, "{hits} hits, {ambiguous} ambiguous");
}

#[test]
fn empty_and_degenerate_inputs() {
    let cam = camera(16, Vec3::new(0.0, -3.0, 0.0), Vec3::zeros());
    let r = render(&[], &cam, &RenderSettings::default());
    assert!(r.alpha.iter().all(|&a| a == 0.0) && r.rgb.iter().all(|&v| v == 1.0));
    assert!(r.part.iter().all(|&p| p == BACKGROUND_PART) && r.depth.iter().all(|&d| d == 0.0));
    // Out-of-range indices, degenerate and NaN triangles are skipped.
    let bad = TriMesh {
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0]],
        triangles: vec![[0, 1, 5], [0, 1, 1], [0, 1, 2]],
        ..Default::default()
    };
    let r = render(&[MeshInstance::new(&bad, 0)], &cam, &RenderSettings::default());
    assert!(r.alpha.iter().all(|&a| a == 0.0));
    let empty_cam =
        Camera { intrinsics: Intrinsics { width: 0, height: 0, ..cam.intrinsics }, ..cam };
    assert!(render(&[], &empty_cam, &RenderSettings::default()).rgb.is_empty());
}

#[test]
fn png_outputs_round_trip() {
    let (_, meshes) = two_box_scene();
    let cam = camera(48, Vec3::new(1.0, -3.0, 1.2), Vec3::zeros());
    let insts = [MeshInstance::new(&meshes[0], 0), MeshInstance::new(&meshes[1], 1)];
    let settings = RenderSettings { background: [0.0, 0.5, 1.0], ..Default::default() };
    let r = render(&insts, &cam, &settings);
    let decode = |bytes: Vec<u8>| {
        image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).expect("decodes")
    };
    let rgb = decode(r.rgb_png().expect("encodes"));
    assert_eq!((rgb.width(), rgb.height()), (48, 48));
    assert_eq!(rgb.to_rgb8().into_raw(), r.rgb8());
    let rgba = decode(r.rgba_png().expect("encodes")).to_rgba8().into_raw();
    assert_eq!(rgba, r.rgba8());
    let mask = decode(r.mask_png().expect("encodes"));
    assert_eq!(mask.color(), image::ColorType::L8);
    assert_eq!(mask.to_luma8().into_raw(), r.mask8());
    let depth = decode(r.depth_png().expect("encodes"));
    assert_eq!(depth.color(), image::ColorType::L16);
    let depth = depth.to_luma16().into_raw();
    assert_eq!(depth, r.depth_u16());
    let part = decode(r.part_png().expect("encodes")).to_luma8().into_raw();
    assert_eq!(part, r.part);
    for o in 0..48 * 48 {
        // Depth in object units × 1000; 0 exactly where nothing is hit.
        assert_eq!(depth[o] == 0, r.part[o] == BACKGROUND_PART);
        if depth[o] > 0 {
            assert!((depth[o] as f32 / 1000.0 - r.depth[o]).abs() <= 0.5e-3 + 1e-6);
        }
        // RGBA stores the un-composited colour; background pixels are transparent.
        if r.alpha[o] == 0.0 {
            assert_eq!(&rgba[4 * o..4 * o + 4], &[0, 0, 0, 0]);
        } else if r.alpha[o] == 1.0 {
            assert_eq!(&rgba[4 * o..4 * o + 3], &r.rgb8()[3 * o..3 * o + 3]);
            assert_eq!(rgba[4 * o + 3], 255);
        }
    }
    assert!(r.part.contains(&0) && r.part.contains(&1));
}

#[test]
fn any_supersampling_gives_unbiased_coverage() {
    let b = Aabb { center: Vec3::new(0.1, 0.0, 0.05), size: Vec3::new(1.0, 0.6, 0.8) };
    let mesh = TriMesh::cuboid(&b, [0.7, 0.5, 0.3]);
    let cam = camera(64, Vec3::new(1.8, -3.0, 1.5), Vec3::zeros());
    let hull = projected_hull(&cam, &b);
    let area: f64 = (0..hull.len())
        .map(|i| {
            let (p, q) = (hull[i], hull[(i + 1) % hull.len()]);
            0.5 * (p[0] * q[1] - p[1] * q[0])
        })
        .sum::<f64>()
        .abs();
    for s in [1u32, 2, 3, 4] {
        let settings = RenderSettings { supersample: s, ..Default::default() };
        let r = render(&[MeshInstance::new(&mesh, 0)], &cam, &settings);
        let coverage: f64 = r.alpha.iter().map(|&a| a as f64).sum();
        // The error of s×s point sampling along the silhouette is about
        // perimeter / (2 s²) at worst.
        assert!((coverage - area).abs() < 0.01 * area, "s = {s}: {coverage} vs {area}");
        let n = (s * s) as f32;
        assert!(r.alpha.iter().all(|&a| (a * n - (a * n).round()).abs() < 1e-4));
        // Part and depth do not depend on the supersampling.
        let r2 = render(&[MeshInstance::new(&mesh, 0)], &cam, &RenderSettings::default());
        assert_eq!(r.part, r2.part);
        assert_eq!(r.depth, r2.depth);
    }
}

#[test]
fn reused_renderer_matches_a_fresh_one() {
    let (_, meshes) = two_box_scene();
    let big = TriMesh::cuboid(
        &Aabb { center: Vec3::zeros(), size: Vec3::new(1.5, 1.5, 1.5) },
        [0.3, 0.9, 0.3],
    );
    let near = camera(80, Vec3::new(1.0, -3.0, 1.2), Vec3::zeros());
    let far = camera(80, Vec3::new(-4.0, -6.0, 2.0), Vec3::new(0.3, 0.0, 0.0));
    let mut renderer = art_raster::Renderer::new();
    let mut out = Render::default();
    let settings = RenderSettings::default();
    // A large image first, then a small one of a different size, then the
    // first size again: every buffer is resized or partly cleared.
    renderer.render_into(&[MeshInstance::new(&big, 9)], &near, &settings, &mut out);
    renderer.render_into(
        &[MeshInstance::new(&meshes[0], 1)],
        &camera(20, Vec3::new(0.0, -3.0, 0.0), Vec3::zeros()),
        &settings,
        &mut out,
    );
    renderer.render_into(&[MeshInstance::new(&big, 9)], &near, &settings, &mut out);
    let insts = [MeshInstance::new(&meshes[0], 0), MeshInstance::new(&meshes[1], 1)];
    renderer.render_into(&insts, &far, &settings, &mut out);
    assert_eq!(out, render(&insts, &far, &settings));
}

/// Texture and vertex colours multiply (glTF's rule), so a flat-coloured
/// piece can sample a white texel and carry its colour in the vertices.
#[test]
fn texture_and_vertex_colours_multiply() {
    use art_core::{Aabb, Texture, TriMesh, Vec3};
    let b = Aabb { center: Vec3::zeros(), size: Vec3::new(1.0, 1.0, 1.0) };
    let mut m = TriMesh::cuboid(&b, [1.0; 3]);
    m.texture = Some(Texture { width: 1, height: 1, rgb: vec![255, 128, 255] });
    m.colors = Some(vec![[0.5, 1.0, 0.25]; m.positions.len()]);
    let k = art_core::camera::Intrinsics::from_fov(16, 16, 0.6);
    let cam = art_core::camera::Camera::look_at(k, Vec3::new(0.0, -4.0, 0.0), Vec3::zeros());
    let settings = art_raster::RenderSettings {
        lighting: art_raster::Lighting {
            ambient: 1.0,
            diffuse: 0.0,
            direction_to_light: Vec3::z(),
            ..Default::default()
        },
        ..Default::default()
    };
    let r = art_raster::render(&[art_raster::MeshInstance::new(&m, 0)], &cam, &settings);
    let c = &r.rgb[(8 * 16 + 8) * 3..(8 * 16 + 8) * 3 + 3];
    let want = [0.5, 128.0 / 255.0, 0.25];
    for k in 0..3 {
        assert!((c[k] - want[k]).abs() < 1e-3, "{c:?} vs {want:?}");
    }
}
