//! Charts: Savitzky–Golay smoothing keeps polynomials of its degree, damps noise, and leaves
//! the length alone; a chart is drawn as a PNG even from awkward data.

use hrlnav::render::chart::{Chart, Series, savitzky_golay};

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
        };
        let path = dir.join(format!("{k}.png"));
        chart.save(&path).unwrap();
        assert!(std::fs::read(&path).unwrap().starts_with(b"\x89PNG"));
    }
}

#[test]
fn the_y_axis_says_what_it_measures() {
    let chart = |y_label: &str| {
        let series = vec![Series { name: "s".into(), color: [200, 0, 0], points: vec![(0.0, 0.0), (1.0, 1.0)], dashed: false }];
        Chart { title: String::new(), x_label: String::new(), y_label: y_label.into(), series }.draw()
    };
    // Ink above the y axis, left of the plot: where the label goes and nothing else does.
    let ink = |img: &image::RgbImage| (0..70).flat_map(|x| (18..36).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0[0] < 128).count();
    assert_eq!(ink(&chart("")), 0);
    assert!(ink(&chart("success rate")) > 20, "the label is drawn");
}
