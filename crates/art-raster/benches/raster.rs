//! Rasteriser throughput on a ~300-triangle articulated scene (the example
//! cabinet with its door and drawer open, plus a textured UV sphere), and PNG
//! encoding time per image, and what one dataset sample would cost.
//! Single-threaded. Run with `cargo bench -p art-raster` (`-- --quick` for
//! shorter timings; `-- --profile=128 [--one-part]` renders for 3 s only, to
//! run under a profiler).

use art_core::camera::{Camera, Intrinsics};
use art_core::example::example_object;
use art_core::{Texture, TriMesh, Vec3};
use art_raster::{
    encode_png_with, CompressionType, FilterType, MeshInstance, PngFormat, Render, RenderSettings,
    Renderer,
};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn uv_sphere(center: Vec3, radius: f64, stacks: u32, slices: u32) -> TriMesh {
    let mut m = TriMesh { base_color: [0.9, 0.9, 0.9], ..Default::default() };
    let mut uvs = Vec::new();
    for i in 0..=stacks {
        let v = i as f64 / stacks as f64;
        let theta = v * std::f64::consts::PI;
        for j in 0..=slices {
            let u = j as f64 / slices as f64;
            let phi = u * std::f64::consts::TAU;
            let p = center
                + radius
                    * Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), -theta.cos());
            m.positions.push([p.x as f32, p.y as f32, p.z as f32]);
            uvs.push([u as f32, v as f32]);
        }
    }
    let row = slices + 1;
    for i in 0..stacks {
        for j in 0..slices {
            let (a, b, c, d) =
                (i * row + j, i * row + j + 1, (i + 1) * row + j + 1, (i + 1) * row + j);
            if i > 0 {
                m.triangles.push([a, b, c]);
            }
            if i + 1 < stacks {
                m.triangles.push([a, c, d]);
            }
        }
    }
    m.uvs = Some(uvs);
    let size = 64u32;
    let rgb = (0..size * size)
        .flat_map(|k| {
            let (x, y) = (k % size, k / size);
            if (x / 8 + y / 8) % 2 == 0 {
                [220u8, 180, 40]
            } else {
                [40, 90, 200]
            }
        })
        .collect();
    m.texture = Some(Texture { width: size, height: size, rgb });
    m
}

struct Scene {
    meshes: Vec<(TriMesh, art_core::Isometry)>,
}

impl Scene {
    fn new() -> Self {
        let obj = example_object();
        let mut meshes: Vec<(TriMesh, art_core::Isometry)> = obj
            .parts
            .iter()
            .filter_map(|p| {
                Some((p.mesh.clone()?, p.world_from_rest(*p.values.last().unwrap_or(&0.0))))
            })
            .collect();
        meshes.push((
            uv_sphere(Vec3::new(0.15, -0.1, 0.0), 0.3, 12, 14),
            art_core::Isometry::identity(),
        ));
        Scene { meshes }
    }

    fn instances(&self) -> Vec<MeshInstance<'_>> {
        self.meshes
            .iter()
            .enumerate()
            .map(|(i, (m, pose))| MeshInstance::posed(m, *pose, i as u8))
            .collect()
    }

    fn triangles(&self) -> usize {
        self.meshes.iter().map(|(m, _)| m.triangles.len()).sum()
    }
}

fn cameras(size: u32, n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = -std::f64::consts::FRAC_PI_2 + (i as f64 / n as f64 - 0.5) * 2.4;
            let eye = Vec3::new(2.6 * a.cos(), 2.6 * a.sin(), 0.6 + 0.8 * ((i % 3) as f64 - 1.0));
            Camera::look_at(Intrinsics::from_fov(size, size, 0.75), eye, Vec3::zeros())
        })
        .collect()
}

/// CPU time of this thread in seconds (Linux `schedstat`), so that numbers
/// hold on a shared, busy machine; wall time elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// Runs `f` repeatedly for at least `budget`, returns seconds per call (this
/// thread's CPU time where available).
fn time_per_call(budget: Duration, mut f: impl FnMut()) -> f64 {
    f(); // warm-up
    let start = Instant::now();
    let cpu0 = thread_cpu_seconds();
    let mut n = 0u64;
    while start.elapsed() < budget || n < 3 {
        f();
        n += 1;
    }
    let wall = start.elapsed().as_secs_f64();
    match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => (b - a) / n as f64,
        _ => wall / n as f64,
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let budget = Duration::from_millis(if quick { 300 } else { 1500 });
    let scene = Scene::new();
    let all = scene.instances();
    println!(
        "scene: {} triangles in {} meshes; single thread; times are {}",
        scene.triangles(),
        all.len(),
        if thread_cpu_seconds().is_some() { "this thread's CPU time" } else { "wall time" }
    );
    let settings = RenderSettings::default();
    let mut renderer = Renderer::new();
    if let Some(size) = std::env::args()
        .find_map(|a| a.strip_prefix("--profile=").and_then(|v| v.parse::<u32>().ok()))
    {
        // Render only, for a profiler.
        let cams = cameras(size, 24);
        let insts = if std::env::args().any(|a| a == "--one-part") { &all[1..2] } else { &all[..] };
        let start = Instant::now();
        let mut n = 0;
        let mut out = Render::default();
        while start.elapsed() < Duration::from_secs(3) {
            renderer.render_into(insts, &cams[n % cams.len()], &settings, &mut out);
            black_box(&out);
            n += 1;
        }
        println!("{:.3} ms/image", start.elapsed().as_secs_f64() * 1e3 / n as f64);
        return;
    }

    // Render times, keyed by (size, all parts?).
    let mut render_ms = std::collections::HashMap::new();
    let mut renders: Vec<(u32, Render)> = Vec::new();
    let one_part = format!("one part ({} tris)", scene.meshes[1].0.triangles.len());
    for size in [128u32, 256] {
        let cams = cameras(size, 24);
        for (whole, label, insts) in
            [(true, "all parts", &all[..]), (false, one_part.as_str(), &all[1..2])]
        {
            let mut k = 0;
            let mut out = Render::default();
            let t = time_per_call(budget, || {
                renderer.render_into(insts, &cams[k % cams.len()], &settings, &mut out);
                black_box(&out);
                k += 1;
            });
            let fresh = time_per_call(budget / 4, || {
                black_box(renderer.render(insts, &cams[k % cams.len()], &settings));
                k += 1;
            });
            render_ms.insert((size, whole), t * 1e3);
            let ss = (size * size * settings.supersample * settings.supersample) as f64;
            println!(
                "render {size:>3}² {label:<20} 2×2: {:>6.3} ms/image {:>6.0} images/s {:>6.1} Msamples/s \
                 (render_into; {:.3} ms with a fresh Render)",
                t * 1e3,
                1.0 / t,
                ss / t / 1e6,
                fresh * 1e3
            );
        }
        renders.push((size, renderer.render(&all, &cams[3], &settings)));
    }

    println!("PNG (quantise: f32 → 8/16-bit buffer; encode: PNG only; ms per image, bytes):");
    type Quantise = fn(&Render) -> Vec<u8>;
    let outputs: [(&str, PngFormat, Quantise); 5] = [
        ("rgb8", PngFormat::Rgb8, |r| r.rgb8()),
        ("rgba8", PngFormat::Rgba8, |r| r.rgba8()),
        ("mask8", PngFormat::L8, |r| r.mask8()),
        ("depth16", PngFormat::L16, |r| {
            r.depth_u16().iter().flat_map(|v| v.to_ne_bytes()).collect()
        }),
        ("part8", PngFormat::L8, |r| r.part.clone()),
    ];
    let presets: [(&str, CompressionType, FilterType); 4] = [
        ("fast+adaptive*", CompressionType::Fast, FilterType::Adaptive),
        ("fast+sub", CompressionType::Fast, FilterType::Sub),
        ("fast+none", CompressionType::Fast, FilterType::NoFilter),
        ("default+adaptive", CompressionType::Default, FilterType::Adaptive),
    ];
    // Per (size, output): quantise + encode with the crate's preset.
    let mut png_ms = std::collections::HashMap::new();
    for (size, r) in &renders {
        for (name, format, quantise) in outputs {
            let tq = time_per_call(budget / 8, || {
                black_box(quantise(r));
            });
            let buf = quantise(r);
            let mut line = format!("  {size:>3}² {name:<8} quantise {:.3} |", tq * 1e3);
            for (i, (preset, c, f)) in presets.into_iter().enumerate() {
                let mut bytes = 0;
                let te = time_per_call(budget / 8, || {
                    let png = encode_png_with(&buf, *size, *size, format, c, f).unwrap_or_default();
                    bytes = png.len();
                    black_box(png);
                });
                if i == 0 {
                    png_ms.insert((*size, name), (tq * 1e3, te * 1e3));
                }
                line += &format!(" {preset} {:.3} {bytes} B |", te * 1e3);
            }
            println!("{line}");
        }
    }
    println!("  (* = the crate's preset, PNG_COMPRESSION + PNG_FILTER)");

    // One dataset sample as the generator makes it (an estimate from the
    // numbers above): 24 views at 128² (rgb, mask, depth, part PNGs) and 40
    // per-part images at 256² (RGBA PNG).
    let png = |size: u32, names: &[&str]| -> (f64, f64) {
        names.iter().fold((0.0, 0.0), |(q, e), n| {
            let (tq, te) = png_ms[&(size, *n)];
            (q + tq, e + te)
        })
    };
    let (q1, e1) = png(128, &["rgb8", "mask8", "depth16", "part8"]);
    let (q2, e2) = png(256, &["rgba8"]);
    let render_total = 24.0 * render_ms[&(128, true)] + 40.0 * render_ms[&(256, false)];
    let (quant, enc) = (24.0 * q1 + 40.0 * q2, 24.0 * e1 + 40.0 * e2);
    let total = render_total + quant + enc;
    println!(
        "dataset sample estimate (24 × 128² views + 40 × 256² one-part images, one core): render {render_total:.1} ms, \
         quantise {quant:.1} ms, PNG encode {enc:.1} ms = {total:.1} ms → {:.1} samples/s per core; PNG encoding {:.0} % \
         (quantise + encode {:.0} %)",
        1e3 / total,
        100.0 * enc / total,
        100.0 * (quant + enc) / total
    );
}
