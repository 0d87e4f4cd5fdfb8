use super::axis::{format_tick, format_value, linear_tick_format, LogAxis};
use super::*;

/// Bar chart input: (category, [(method, value)]).
type Groups = Vec<(String, Vec<(String, f64)>)>;

/// Decodes a written chart, checking its size and that it is not one flat
/// colour.
fn decode(path: &Path) -> image::RgbImage {
    let image = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8();
    assert_eq!(image.dimensions(), (WIDTH, HEIGHT), "{}", path.display());
    let first = *image.get_pixel(0, 0);
    assert!(image.pixels().any(|p| *p != first), "{} is one flat colour", path.display());
    image
}

/// The folder holds exactly `names` (no temporary file left behind).
fn assert_only(dir: &Path, names: &[&str]) {
    let mut found: Vec<String> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    found.sort();
    let mut expected: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(found, expected);
}

fn noisy_curve(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            (i as f64, 2.0 * (-(i as f64) / 800.0).exp() + 0.05 * ((i * 7919) % 97) as f64 / 97.0)
        })
        .collect()
}

/// Pixels in rows `rows` that differ between two images.
fn differing(a: &image::RgbImage, b: &image::RgbImage, rows: std::ops::Range<u32>) -> usize {
    rows.flat_map(|y| (0..WIDTH).map(move |x| (x, y)))
        .filter(|&(x, y)| a.get_pixel(x, y) != b.get_pixel(x, y))
        .count()
}

#[test]
fn line_chart_log_and_linear_with_thousands_of_points() {
    let dir = tempfile::tempdir().expect("tempdir");
    let raw = noisy_curve(5000);
    let series = vec![
        Series::new("loss", raw.clone()),
        Series::new("loss (mean of 101)", smooth(&raw, 101)),
    ];
    let loss = dir.path().join("loss.png");
    line_chart(&loss, "training loss", "step", "loss", &series, true).expect("loss.png");
    decode(&loss);
    let psnr = dir.path().join("psnr.png");
    let curve: Vec<(f64, f64)> =
        (0..3000).map(|i| (i as f64 * 10.0, 12.0 + (i as f64).sqrt() / 5.0)).collect();
    line_chart(&psnr, "PSNR", "step", "dB", &[Series::new("psnr", curve)], false)
        .expect("psnr.png");
    decode(&psnr);
    assert_only(dir.path(), &["loss.png", "psnr.png"]);
}

#[test]
fn line_chart_edge_cases_do_not_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases: Vec<(&str, Vec<Series>, bool)> = vec![
        ("none.png", vec![], false),
        ("none_log.png", vec![], true),
        ("empty.png", vec![Series::new("a", vec![])], true),
        ("single.png", vec![Series::new("a", vec![(3.0, 0.5)])], true),
        ("single_lin.png", vec![Series::new("", vec![(3.0, 0.0)])], false),
        ("constant.png", vec![Series::new("a", vec![(0.0, 2.0), (1.0, 2.0), (2.0, 2.0)])], false),
        (
            "nan.png",
            vec![Series::new(
                "a",
                vec![
                    (0.0, 1.0),
                    (1.0, f64::NAN),
                    (f64::INFINITY, 2.0),
                    (2.0, f64::NEG_INFINITY),
                    (3.0, 0.5),
                ],
            )],
            false,
        ),
        ("all_nan.png", vec![Series::new("a", vec![(f64::NAN, f64::NAN); 4])], false),
        ("nonpositive_log.png", vec![Series::new("a", vec![(0.0, 0.0), (1.0, -1.0)])], true),
        ("mixed_log.png", vec![Series::new("a", vec![(0.0, 0.0), (1.0, 1e-4), (2.0, 1e3)])], true),
    ];
    let mut names = Vec::new();
    for (name, series, log_y) in &cases {
        let path = dir.path().join(name);
        line_chart(&path, name, "x", "y", series, *log_y).unwrap_or_else(|e| panic!("{name}: {e}"));
        decode(&path);
        names.push(*name);
    }
    assert_only(dir.path(), &names);
}

#[test]
fn smooth_is_a_centred_running_mean_without_non_finite_points() {
    assert_eq!(smooth(&[], 5), vec![]);
    let pts = [(0.0, 0.0), (1.0, 3.0), (2.0, f64::NAN), (3.0, 6.0), (4.0, 9.0)];
    assert_eq!(smooth(&pts, 1), vec![(0.0, 0.0), (1.0, 3.0), (3.0, 6.0), (4.0, 9.0)]);
    assert_eq!(smooth(&pts, 0), smooth(&pts, 1));
    // window 3: neighbours on each side, truncated at the ends.
    assert_eq!(smooth(&pts, 3), vec![(0.0, 1.5), (1.0, 3.0), (3.0, 6.0), (4.0, 7.5)]);
    // A window wider than the data is the overall mean everywhere in the middle.
    let wide = smooth(&pts, 100);
    assert!(wide.iter().all(|&(_, y)| (y - 4.5).abs() < 1e-12), "{wide:?}");
    let long = noisy_curve(10_000);
    let s = smooth(&long, 50);
    assert_eq!(s.len(), long.len());
    assert!(s.iter().zip(&long).all(|(a, b)| a.0 == b.0 && a.1.is_finite()));
}

#[test]
fn histogram_writes_and_handles_edge_cases() {
    let dir = tempfile::tempdir().expect("tempdir");
    let values: Vec<f64> = (0..2000).map(|i| ((i * 37) % 1000) as f64 / 100.0 - 3.0).collect();
    let mut names = Vec::new();
    let cases: Vec<(&str, Vec<f64>, usize)> = vec![
        ("hist.png", values, 30),
        ("empty.png", vec![], 10),
        ("nan.png", vec![f64::NAN, f64::INFINITY], 10),
        ("single.png", vec![4.2], 10),
        ("constant.png", vec![0.0; 50], 5),
        ("zero_bins.png", vec![1.0, 2.0, f64::NAN, 3.0], 0),
    ];
    for (name, values, bins) in &cases {
        let path = dir.path().join(name);
        histogram(&path, name, "value", values, *bins).unwrap_or_else(|e| panic!("{name}: {e}"));
        decode(&path);
        names.push(*name);
    }
    assert_only(dir.path(), &names);
}

fn groups() -> Groups {
    ["storage", "microwave", "oven", "dishwasher", "refrigerator", "washer", "table"]
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let art = 0.2 + 0.05 * i as f64;
            (c.to_string(), vec![("ART".to_string(), art), ("mean prior".to_string(), art * 1.8)])
        })
        .collect()
}

#[test]
fn bar_chart_writes_grouped_bars_and_handles_edge_cases() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut ragged = groups();
    ragged[1].1[0].1 = f64::NAN;
    ragged[2].1.pop();
    ragged[3].1.push(("third".to_string(), -0.3));
    let many: Groups = (0..40)
        .map(|i| (format!("a rather long category name {i}"), vec![("ART".to_string(), i as f64)]))
        .collect();
    let cases: Vec<(&str, Groups)> = vec![
        ("bars.png", groups()),
        ("ragged.png", ragged),
        ("many.png", many),
        ("none.png", vec![]),
        ("empty_groups.png", vec![("storage".to_string(), vec![]), ("oven".to_string(), vec![])]),
        ("nan.png", vec![("storage".to_string(), vec![("ART".to_string(), f64::NAN)])]),
        ("zero.png", vec![("storage".to_string(), vec![("ART".to_string(), 0.0)])]),
        ("negative.png", vec![("storage".to_string(), vec![("ART".to_string(), -2.0)])]),
    ];
    let mut names = Vec::new();
    for (name, groups) in &cases {
        let path = dir.path().join(name);
        bar_chart(&path, name, "giou_dist", groups).unwrap_or_else(|e| panic!("{name}: {e}"));
        decode(&path);
        names.push(*name);
    }
    assert_only(dir.path(), &names);
}

#[test]
fn bar_chart_legend_and_methods_change_the_picture() {
    let dir = tempfile::tempdir().expect("tempdir");
    let both = dir.path().join("both.png");
    bar_chart(&both, "metric", "value", &groups()).expect("both");
    let one_method: Vec<_> =
        groups().into_iter().map(|(c, mut b)| (c, vec![b.remove(0)])).collect();
    let one = dir.path().join("one.png");
    bar_chart(&one, "metric", "value", &one_method).expect("one");
    let (a, b) = (decode(&both), decode(&one));
    assert!(differing(&a, &b, 0..HEIGHT) > 1000);
    // Both methods' colours are present.
    let has = |img: &image::RgbImage, c: RGBColor| img.pixels().any(|p| p.0 == [c.0, c.1, c.2]);
    assert!(has(&a, PALETTE[0]) && has(&a, PALETTE[1]));
    assert!(has(&b, PALETTE[0]) && !has(&b, PALETTE[1]));
}

#[test]
fn text_is_rendered_with_the_embedded_font() {
    let dir = tempfile::tempdir().expect("tempdir");
    let series = [Series::new("", noisy_curve(100))];
    let titled = dir.path().join("titled.png");
    let untitled = dir.path().join("untitled.png");
    line_chart(&titled, "Training loss", "step", "loss", &series, true).expect("titled");
    line_chart(&untitled, "", "step", "loss", &series, true).expect("untitled");
    let (a, b) = (decode(&titled), decode(&untitled));
    // The title strip differs (glyphs were drawn), the rest is identical (the
    // layout does not depend on the title).
    let title_rows = 0..(14 + TITLE_SIZE as u32 + 6);
    assert!(differing(&a, &b, title_rows.clone()) > 100, "no title pixels");
    assert_eq!(differing(&a, &b, title_rows.end..HEIGHT), 0);
    // Title pixels are anti-aliased glyphs: some grey levels, not only black.
    let greys = title_rows
        .flat_map(|y| (0..WIDTH).map(move |x| (x, y)))
        .map(|(x, y)| a.get_pixel(x, y).0)
        .filter(|p| p[0] == p[1] && p[1] == p[2] && p[0] > 0 && p[0] < 255)
        .count();
    assert!(greys > 20, "{greys} anti-aliased pixels");
    // Axis labels: a different y label changes the left strip only.
    let other = dir.path().join("other.png");
    line_chart(&other, "", "step", "PSNR (dB)", &series, true).expect("other");
    let c = decode(&other);
    let left: usize = (0..HEIGHT)
        .flat_map(|y| (0..40).map(move |x| (x, y)))
        .filter(|&(x, y)| b.get_pixel(x, y) != c.get_pixel(x, y))
        .count();
    assert!(left > 50, "y label not drawn ({left} pixels)");
}

#[test]
fn errors_name_the_file_and_leave_nothing_behind() {
    let dir = tempfile::tempdir().expect("tempdir");
    // The target is an existing folder: the rename fails.
    let target = dir.path().join("taken.png");
    std::fs::create_dir(&target).expect("mkdir");
    std::fs::write(target.join("keep"), b"x").expect("write");
    let err = histogram(&target, "t", "x", &[1.0, 2.0], 4).expect_err("must fail");
    assert_eq!(err.path(), target);
    assert!(err.to_string().contains("taken.png"), "{err}");
    assert_only(dir.path(), &["taken.png"]);
    // A missing folder is created.
    let nested = dir.path().join("a/b/c.png");
    histogram(&nested, "t", "x", &[1.0, 2.0], 4).expect("nested");
    decode(&nested);
}

#[test]
fn overwrites_an_existing_chart() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("c.png");
    std::fs::write(&path, b"not a png").expect("write");
    line_chart(&path, "t", "x", "y", &[Series::new("a", vec![(0.0, 1.0), (1.0, 2.0)])], false)
        .expect("chart");
    decode(&path);
    assert_only(dir.path(), &["c.png"]);
}

#[test]
fn numbers_are_formatted_compactly() {
    assert_eq!(format_tick(&0.0), "0");
    assert_eq!(format_tick(&1.0), "1");
    assert_eq!(format_tick(&500.0), "500");
    assert_eq!(format_tick(&4500.0), "4500");
    assert_eq!(format_tick(&0.125), "0.125");
    assert_eq!(format_tick(&-2.5), "-2.5");
    assert_eq!(format_tick(&120000.0), "1.2e5");
    assert_eq!(format_tick(&1e-4), "1e-4");
    assert_eq!(format_value(12.345), "12.3");
    assert_eq!(format_value(0.4567), "0.457");
    assert_eq!(format_value(-2.5e6), "-2.5e6");
    assert_eq!(format_value(f64::NAN), "NaN");
    let linear = linear_tick_format(0.9);
    assert_eq!(linear(&-5.551e-17), "0");
    assert_eq!(linear(&0.1), "0.1");
}

#[test]
fn legend_moves_off_the_data() {
    // A rising curve fills the upper right; the legend must go elsewhere, so
    // the upper-right corner shows the curve's colour, not the legend box.
    let dir = tempfile::tempdir().expect("tempdir");
    let rising: Vec<(f64, f64)> = (0..200).map(|i| (i as f64, (i as f64).sqrt())).collect();
    let path = dir.path().join("rising.png");
    line_chart(&path, "t", "x", "y", &[Series::new("a rather long legend name", rising)], false)
        .expect("chart");
    let image = decode(&path);
    let border = |x0: u32, x1: u32, y0: u32, y1: u32| {
        (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| image.get_pixel(x, y).0 == [180, 180, 180])
            .count()
    };
    let (upper_left, upper_right) = (border(90, 400, 40, 140), border(400, 790, 40, 140));
    assert!(upper_left > 100 && upper_right < 20, "{upper_left} {upper_right}");
}

#[test]
fn log_axis_has_round_ticks_at_any_span() {
    let ticks = |lo: f64, hi: f64| LogAxis(lo..hi).key_points(10usize);
    assert_eq!(ticks(1e-4, 10.0), vec![1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0]);
    assert_eq!(ticks(0.045, 2.5), vec![0.05, 0.1, 0.2, 0.5, 1.0, 2.0]);
    let narrow = ticks(0.15, 0.6);
    assert_eq!(narrow.len(), 5, "{narrow:?}");
    assert!(narrow.iter().zip([0.2, 0.3, 0.4, 0.5, 0.6]).all(|(a, b)| (a - b).abs() < 1e-12));
    // Narrower than the 1…9 multiples: evenly spaced round values.
    let tight = ticks(1.01, 1.09);
    assert!(tight.len() >= 3 && tight.iter().all(|t| (1.01..=1.09).contains(t)), "{tight:?}");
    // Many decades: every k-th, within the hint.
    let wide = ticks(1e-30, 1e30);
    assert!(wide.len() <= 10 && wide.len() >= 5, "{wide:?}");
    assert!(LogAxis(1.0..10.0).key_points(0usize).is_empty());
}

#[test]
fn extreme_values_neither_hang_nor_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("c.png");
    let huge = vec![(0.0, -1e308), (1.0, 1e308), (2.0, 1e299), (3.0, -1e299)];
    let tiny = vec![(0.0, 1e-320), (1.0, 1e-300), (2.0, 1e-299)];
    let flat = vec![(1e15, 1.0), (1e15 + 1.0, 1.0 + 1e-15), (1e15 + 2.0, 1.0)];
    for (points, log) in [
        (&huge, false),
        (&huge, true),
        (&tiny, true),
        (&tiny, false),
        (&flat, false),
        (&flat, true),
    ] {
        line_chart(&path, "t", "x", "y", &[Series::new("s", points.clone())], log).expect("line");
        decode(&path);
    }
    for values in [vec![-1e308, 1e308, 1e299], vec![1.0, 1.0 + 1e-15], vec![1e-300, 2e-300]] {
        histogram(&path, "t", "x", &values, 10).expect("histogram");
        decode(&path);
        let groups: Groups =
            vec![("a".into(), values.iter().map(|&v| ("m".to_string(), v)).collect())];
        bar_chart(&path, "t", "y", &groups).expect("bars");
        decode(&path);
    }
    assert_only(dir.path(), &["c.png"]);
}
