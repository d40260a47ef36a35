//! `hrlnav fig4`: the seeds' curves averaged row by row, final figures over the last windows,
//! setups not yet run shown as such, a bad metrics cell an error naming the file; dashed
//! series draw dashes.

use std::fs;

use hrlnav::fig4::{Curve, average, spread, write};
use hrlnav::render::chart::{Chart, Series};

fn metrics(rows: &[(u64, f64, f64)]) -> String {
    let mut s = String::from("step,episodes,success_rate,mean_return,collision_rate\n");
    for (step, success, ret) in rows {
        s += &format!("{step},10,{success},{ret},0\n");
    }
    s
}

#[test]
fn the_figure_averages_the_seeds_and_the_table_gives_their_final_windows() {
    let root = std::env::temp_dir().join(format!("hrlnav-fig4-{}", std::process::id()));
    let seed = |setup: &str, world: &str, k: usize, rows: &[(u64, f64, f64)]| {
        let dir = root.join(setup).join(world).join(format!("seed{k}"));
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("metrics.csv"), metrics(rows)).unwrap();
    };
    // Two seeds in rooms (the second one window shorter), one in mazes.
    let rows = |r: f64| (1..=12).map(|i| (i * 100, 0.5, r)).collect::<Vec<_>>();
    seed("frozen", "rooms", 0, &rows(2.0));
    seed("frozen", "rooms", 1, &rows(4.0)[..11]);
    seed("frozen", "mazes", 0, &rows(1.0));
    let a = Curve::read(&root.join("frozen/rooms/seed0/metrics.csv")).unwrap();
    let b = Curve::read(&root.join("frozen/rooms/seed1/metrics.csv")).unwrap();
    let avg = average(&[a.clone(), b.clone()]);
    assert_eq!(avg.step.len(), 11, "the rows every seed has");
    assert!(avg.reward.iter().all(|&r| r == 3.0));
    let band = spread(&[a, b]);
    assert_eq!(band.len(), 11);
    assert!(band.iter().all(|&(_, lo, hi)| (lo - 2.0).abs() < 1e-9 && (hi - 4.0).abs() < 1e-9), "mean 3 ± 1 over the seeds: {band:?}");
    let md = write(&root).unwrap();
    assert!(md.contains("| pretrained encoder, frozen | rooms | 2 | 0.00 M | 3.00 ± 1.00 | 0.500 ± 0.000 |"), "{md}");
    assert!(md.contains("| pretrained encoder, frozen | mazes | 1 |"), "{md}");
    assert!(md.contains("| recurrent layer (GRU) | rooms | 0 | not run |"), "{md}");
    assert!(root.join("fig4.png").is_file() && root.join("table.md").is_file() && root.join("fig4-rooms.svg").is_file());
    let img = image::open(root.join("fig4.png")).unwrap();
    assert_eq!(img.height(), 2 * hrlnav::render::chart::HEIGHT, "a panel per world");
    fs::write(root.join("frozen/mazes/seed0/metrics.csv"), "step,success_rate,mean_return\n100,0.5,lots\n").unwrap();
    let err = format!("{:#}", write(&root).unwrap_err());
    assert!(err.contains("frozen/mazes/seed0/metrics.csv") && err.contains("`lots` is not a number"), "{err}");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_dashed_series_leaves_gaps_where_a_solid_one_does_not() {
    let ink = |dashed: bool| {
        let points = vec![(0.0, 0.0), (1.0, 1.0)];
        let chart = Chart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: vec![Series { name: "s".into(), color: [200, 0, 0], points, dashed }],
            bands: Vec::new(),
            x_range: None,
        };
        chart.draw().unwrap().pixels().filter(|p| p.0 == [200, 0, 0]).count()
    };
    let (solid, dashed) = (ink(false), ink(true));
    assert!(dashed > 0 && (dashed as f64) < 0.8 * solid as f64, "dashed {dashed} px, solid {solid} px");
}
