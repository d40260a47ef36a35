//! Charts: Savitzky–Golay smoothing keeps polynomials of its degree, damps noise, and leaves
//! the length alone; a chart is drawn as a PNG and an SVG even from awkward data, says what its
//! y axis measures, shades bands and keeps its legend off the data; a run's metrics.csv reads
//! back as written, and its curves redraw from it.

use hrlnav::render::chart::{Band, Chart, HEADER, HEIGHT, Series, WIDTH, savitzky_golay};

#[test]
fn savitzky_golay_keeps_polynomials_of_its_degree() {
    let y: Vec<f64> = (0..50).map(|i| 0.5 * (i as f64).powi(2) - 3.0 * i as f64 + 7.0).collect();
    let s = savitzky_golay(&y, 11, 2);
    assert_eq!(s.len(), y.len());
    for (a, b) in s.iter().zip(&y) {
        assert!((a - b).abs() < 1e-6 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

#[test]
fn savitzky_golay_damps_noise() {
    // A deterministic alternating "noise" around a line: the smoothed series is much closer.
    let truth: Vec<f64> = (0..200).map(|i| 0.1 * i as f64).collect();
    let noisy: Vec<f64> = truth.iter().enumerate().map(|(i, t)| t + if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let s = savitzky_golay(&noisy, 21, 3);
    let err = |v: &[f64]| v.iter().zip(&truth).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / truth.len() as f64;
    assert!(err(&s) < 0.05 * err(&noisy), "{} vs {}", err(&s), err(&noisy));
}

#[test]
fn savitzky_golay_handles_short_series() {
    assert_eq!(savitzky_golay(&[], 11, 2), Vec::<f64>::new());
    assert_eq!(savitzky_golay(&[4.0], 11, 2), vec![4.0]);
    let s = savitzky_golay(&[1.0, 2.0, 3.0], 11, 3);
    assert!(s.iter().zip([1.0, 2.0, 3.0]).all(|(a, b)| (a - b).abs() < 1e-9), "{s:?}");
}

#[test]
fn charts_draw_from_empty_constant_and_non_finite_data() {
    let dir = std::env::temp_dir().join(format!("hrlnav-charts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, points) in
        [vec![], vec![(1.0, 2.0)], vec![(0.0, 1.0), (1.0, 1.0)], vec![(0.0, f64::NAN), (1.0, 3.0), (2.0, f64::INFINITY), (3.0, -1.0)]].into_iter().enumerate()
    {
        let chart = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series { name: "s".into(), color: [200, 0, 0], points, dashed: false }],
            bands: Vec::new(),
            x_range: None,
        };
        let path = dir.join(format!("{k}.png"));
        chart.save(&path).unwrap();
        assert!(std::fs::read(&path).unwrap().starts_with(b"\x89PNG"));
        let svg = dir.join(format!("{k}.svg"));
        chart.save(&svg).unwrap();
        assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    }
}

#[test]
fn the_y_axis_says_what_it_measures_above_the_plot() {
    let chart = |y_label: &str| {
        let series = vec![Series { name: "s".into(), color: [200, 0, 0], points: vec![(0.0, 0.0), (1.0, 1.0)], dashed: false }];
        Chart { title: String::new(), x_label: String::new(), y_label: y_label.into(), series, bands: Vec::new(), x_range: None }.draw().unwrap()
    };
    let (bare, labelled) = (chart(""), chart("success rate"));
    let changed: Vec<(u32, u32)> = bare.enumerate_pixels().filter(|(x, y, p)| labelled.get_pixel(*x, *y) != *p).map(|(x, y, _)| (x, y)).collect();
    assert!(changed.len() > 20, "the label is drawn");
    assert!(changed.iter().all(|&(x, y)| x < bare.width() / 3 && y < HEADER), "and nowhere but above the plot's top left");
}

#[test]
fn a_band_shades_between_its_edges_and_the_legend_takes_the_emptiest_corner() {
    let band = Band { name: "spread".into(), color: [0, 0, 200], points: (0..=10).map(|i| (i as f64, 0.0, 0.2)).collect() };
    // Data along the bottom and, at the top, on the right only: the legend goes upper left, and
    // the band's shade (blue at 20 % over white) fills the plot's lower part.
    let low = Series { name: "low".into(), color: [200, 0, 0], points: (0..=10).map(|i| (i as f64, 0.1)).collect(), dashed: false };
    let high = Series { name: "high".into(), color: [0, 150, 0], points: (6..=10).map(|i| (i as f64, 1.0)).collect(), dashed: false };
    let img = Chart { title: String::new(), x_label: String::new(), y_label: String::new(), series: vec![low, high], bands: vec![band], x_range: None }
        .draw()
        .unwrap();
    let shade = img.pixels().filter(|p| p.0[2] > 200 && p.0[0] < 235 && p.0[0] > 150).count();
    assert!(shade > 5000, "{shade} shaded px");
    let (w, h) = img.dimensions();
    // Dark ink in the plot's top quarter, left of the middle and right of it (the tick labels
    // lie left of x = 100).
    let dark = |x: u32, y: u32| img.get_pixel(x, y).0.iter().all(|&c| c < 100);
    let ink = |xs: std::ops::Range<u32>| xs.flat_map(|x| (HEADER..HEADER + h / 4).map(move |y| (x, y))).filter(|&(x, y)| dark(x, y)).count();
    let (left, right) = (ink(100..w / 2), ink(w / 2..w));
    assert!(left > 50 && right * 10 < left, "the legend's text sits upper left: {left} px there, {right} px upper right");
}

#[test]
fn a_legend_that_would_cover_data_in_every_corner_sits_above_the_data() {
    // Lines along the top and the bottom of the whole width leave no corner free, so the y axis
    // rises by the legend's height and the legend's text lies above the top line.
    let line = |name: &str, color: [u8; 3], y: f64| Series { name: name.into(), color, points: (0..=10).map(|i| (i as f64, y)).collect(), dashed: false };
    let series = vec![line("top", [200, 0, 0], 1.0), line("bottom", [0, 150, 0], 0.0)];
    let img = Chart { title: String::new(), x_label: String::new(), y_label: String::new(), series, bands: Vec::new(), x_range: None }.draw().unwrap();
    let (w, h) = img.dimensions();
    let red = |x: u32, y: u32| matches!(img.get_pixel(x, y).0, [r, g, b] if r > 150 && g < 80 && b < 80);
    // Left of the legend, where only the line is red.
    let top_line = (HEADER..h).find(|&y| red(w * 3 / 10, y)).expect("the top line is drawn");
    let dark = |x: u32, y: u32| img.get_pixel(x, y).0.iter().all(|&c| c < 100);
    let text = (w / 2..w).flat_map(|x| (HEADER..top_line).map(move |y| (x, y))).filter(|&(x, y)| dark(x, y)).count();
    assert!(text > 50, "the legend's text above the top line (at y = {top_line}): {text} px");
}

#[test]
fn learning_curves_show_how_episodes_ended_and_the_curriculum_bound_while_it_holds() {
    use hrlnav::train::{MetricsRow, learning_curves};
    let row = |step: u64, bound: Option<f32>| MetricsRow {
        step,
        success_rate: 0.5,
        mean_return: 1.0,
        collision_rate: 0.3,
        timeout_rate: 0.2,
        max_geodesic: bound,
        ..Default::default()
    };
    let titles = |rows: &[MetricsRow]| learning_curves("t", rows).into_iter().map(|c| c.title).collect::<Vec<_>>();
    let released = titles(&[row(1, None), row(2, None)]);
    assert_eq!(released.len(), 3, "{released:?}");
    assert!(released[2].contains("ended by collision or time-out"));
    let held = learning_curves("t", &[row(1, Some(2.0)), row(2, Some(3.0)), row(3, None)]);
    let ends: Vec<&str> = held[2].series.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(ends, ["collision (Savitzky-Golay)", "time-out (Savitzky-Golay)"]);
    let bound = &held.last().unwrap().series[0].points;
    assert_eq!(bound, &[(1.0, 2.0), (2.0, 3.0)], "the bound is drawn while it holds and stops where it is released");
}

#[test]
fn metrics_csv_reads_back_as_it_was_written_and_curves_redraw_from_it() {
    use hrlnav::train::metrics_file::MetricsTable;
    use hrlnav::train::{hrl::read_rows, metrics_csv};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (run, hierarchy) in [("results/flat/rooms", false), ("results/hrl-paper/rooms", true)] {
        let path = root.join(run).join("metrics.csv");
        let table = MetricsTable::read(&path).unwrap();
        let again = if hierarchy { metrics_csv(&read_rows(&table).unwrap()) } else { metrics_csv(&table.rows().unwrap()) };
        assert_eq!(again, std::fs::read_to_string(&path).unwrap(), "{run}");
        let dir = std::env::temp_dir().join(format!("hrlnav-redraw-{}-{}", run.replace('/', "-"), std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["config.toml", "metrics.csv", "curve.txt", "validation.json"].into_iter().filter(|f| root.join(run).join(f).is_file()) {
            std::fs::copy(root.join(run).join(f), dir.join(f)).unwrap();
        }
        hrlnav::train::redraw_curves(&dir).unwrap();
        // Return, success, how episodes ended (and the bound while it held); the hierarchy adds
        // each layer's reward and critic loss; curve.txt the validation after each session.
        let img = image::open(dir.join("curves.png")).unwrap().to_rgb8();
        let panels = if hierarchy { 6 } else { 4 };
        assert!(img.height() >= panels * HEIGHT && img.height().is_multiple_of(HEIGHT) && img.width() == WIDTH, "{run}: {:?}", img.dimensions());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_vae_folder_redraws_its_loss_with_a_mark_where_the_kl_weight_changed() {
    use hrlnav::vae::GridKind;
    use hrlnav::vae::train::{LossRow, loss_charts};
    let row = |epoch: f64, kl_weight: Option<f32>| LossRow { epoch, train_recon: 9.0, val_recon: 8.0, train_kl: 2.0, val_kl: epoch, kl_weight };
    let marks = |rows: &[LossRow]| loss_charts(GridKind::Far, rows)[1].series.iter().skip(2).map(|s| s.name.clone()).collect::<Vec<_>>();
    assert_eq!(marks(&[row(1.0, Some(0.1)), row(2.0, Some(0.1)), row(3.0, Some(0.02))]), ["KL weight 0.02"]);
    assert!(marks(&[row(1.0, None), row(2.0, Some(0.02))]).is_empty(), "no mark where the weight before is unknown");

    // The shipped far VAE's folder: eleven epochs, the weight lowered at epochs 7 and 8.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/vae/far");
    let dir = std::env::temp_dir().join(format!("hrlnav-redraw-vae-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["config.toml", "metrics.csv"] {
        std::fs::copy(root.join(f), dir.join(f)).unwrap();
    }
    let written = hrlnav::train::redraw_curves(&dir).unwrap();
    assert_eq!(written, dir.join("loss.png"));
    let img = image::open(&written).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (WIDTH, 2 * HEIGHT), "a reconstruction panel and a KL panel");
    std::fs::remove_dir_all(&dir).unwrap();
}
