//! The panels of a run's `curves.png`: what training saw (return, success, how episodes ended,
//! the curriculum's bound), and what the deterministic policy scores on the validation seeds.

use std::path::Path;

use anyhow::{Context, Result};

use crate::render::chart::{Chart, Series, savitzky_golay};
use crate::train::{AgentKind, MetricsRow, RunConfig, TrainSettings, validation};

/// What every panel's title starts with after the run's name: the agent and the world.
pub fn chart_title(cfg: &RunConfig) -> String {
    let agent = match cfg.run.agent {
        AgentKind::Flat => "flat agent",
        AgentKind::Hrl => "hierarchy",
    };
    format!("{agent}, {}", cfg.sim.world.kind.name())
}

/// The name a picture of the run in `dir` goes by: its path below `results/` where it lies
/// there (`hrl/rooms-seed1`, `fig4/gru/mazes/seed0`), else its last two components.
fn run_name(dir: &Path) -> String {
    let parts: Vec<String> = dir.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    let from = match parts.iter().rposition(|p| p == "results") {
        Some(k) if k + 1 < parts.len() => k + 1,
        _ => parts.len().saturating_sub(2),
    };
    parts[from..].join("/")
}

/// Writes `dir/curves.png`: a trainer's `charts`, then the validation panel where the run holds
/// validation points, each title led by the run's name and training seed, so that a picture read
/// apart from its folder still says what it shows.
pub fn save(dir: &Path, cfg: &RunConfig, mut charts: Vec<Chart>) -> Result<()> {
    if let Some(chart) = validation_chart(dir, &cfg.run.train)? {
        charts.push(chart);
    }
    let name = run_name(dir);
    for c in &mut charts {
        c.title = format!("{name} (seed {}): {}", cfg.run.train.seed, c.title);
    }
    crate::render::chart::save_stack(&charts, &dir.join("curves.png"))
}

/// The lines of `curve.txt` that `scripts/recipe-curve.sh` appends after each training session
/// (wall seconds, env steps, success, SPL and, in newer runs, collision), as
/// `(step, success, spl)`.
fn session_points(text: &str, path: &Path) -> Result<Vec<(f64, f64, f64)>> {
    let mut points = Vec::new();
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<f64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .ok()
            .filter(|c: &Vec<f64>| matches!(c.len(), 4 | 5))
            .with_context(|| format!("{} line {}: `{line}` is not 4 or 5 numbers (wall s, env steps, success, SPL[, collision])", path.display(), n + 1))?;
        points.push((cells[1], cells[2], cells[3]));
    }
    Ok(points)
}

/// Points per Savitzky–Golay window of the learning curves (odd), and its degree.
const SMOOTH_WINDOW: usize = 21;
const SMOOTH_ORDER: usize = 2;

/// `f` of the rows where it is finite, smoothed, with its raw points beside in a paler `color`
/// when `raw` is asked.
fn smoothed(rows: &[MetricsRow], name: &str, color: [u8; 3], raw: bool, f: fn(&MetricsRow) -> f64) -> Vec<Series> {
    let rows: Vec<&MetricsRow> = rows.iter().filter(|r| f(r).is_finite()).collect();
    let y: Vec<f64> = rows.iter().map(|r| f(r)).collect();
    let x: Vec<f64> = rows.iter().map(|r| r.step as f64).collect();
    let smooth = savitzky_golay(&y, SMOOTH_WINDOW, SMOOTH_ORDER);
    let pale = color.map(|c| (c as u16 + (255 - c as u16) * 3 / 5) as u8);
    let mut series = Vec::new();
    if raw {
        series.push(Series { name: format!("{name} (raw)"), color: pale, points: x.iter().copied().zip(y).collect(), dashed: false });
    }
    series.push(Series { name: format!("{name} (Savitzky-Golay)"), color, points: x.into_iter().zip(smooth).collect(), dashed: false });
    series
}

/// The learning curves over env steps, each window of training episodes as `metrics.csv` has
/// it: mean return and success rate (raw and smoothed), the collision and time-out rates, and,
/// while the curriculum holds, its bound on the start–target distance.
pub fn learning_curves(title: &str, rows: &[MetricsRow]) -> Vec<Chart> {
    let blue = [30, 90, 220];
    let chart = |name: &str, y_label: &str, series: Vec<Series>| Chart {
        title: format!("{title}: {name}"),
        x_label: "env steps".into(),
        y_label: y_label.into(),
        series,
        bands: Vec::new(),
        x_range: None,
    };
    let collisions = smoothed(rows, "collision", [220, 60, 30], false, |r| r.collision_rate);
    let ends = [collisions, smoothed(rows, "time-out", [120, 120, 120], false, |r| r.timeout_rate)];
    let mut charts = vec![
        chart("mean return", "mean return", smoothed(rows, "mean return", blue, true, |r| r.mean_return)),
        chart("success rate", "success rate", smoothed(rows, "success rate", blue, true, |r| r.success_rate)),
        chart("episodes ended by collision or time-out", "fraction of episodes", ends.concat()),
    ];
    let bound: Vec<(f64, f64)> = rows.iter().filter_map(|r| r.max_geodesic.map(|m| (r.step as f64, m as f64))).collect();
    if !bound.is_empty() {
        let series = vec![Series { name: "bound".into(), color: [20, 160, 60], points: bound, dashed: false }];
        // On the other panels' steps, so that where the bound lifts reads against them.
        let steps = rows.iter().map(|r| r.step as f64);
        let span = (steps.clone().fold(f64::MAX, f64::min), steps.fold(f64::MIN, f64::max));
        let bound = Chart { x_range: Some(span), ..chart("curriculum bound (drawn while it holds)", "largest geodesic start-target distance [m]", series) };
        charts.push(bound);
    }
    charts
}

/// Validation success and SPL against env steps of the deterministic policy: training's own
/// (`validation.csv`, every `train.validate_every` steps), else those after each session of
/// `curve.txt` (on the trials and seed of the folder's `validation.json`, where it holds one);
/// none without either.
fn validation_chart(dir: &Path, train: &TrainSettings) -> Result<Option<Chart>> {
    let read = |path: &Path| std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()));
    let (csv, sessions) = (dir.join(validation::VALIDATION_CSV), dir.join("curve.txt"));
    let (points, title) = if csv.is_file() {
        let title = format!("validation every {} steps: {} trials from seed {}", train.validate_every, train.validate_trials, train.validate_seed);
        (validation::read_points(&read(&csv)?), title)
    } else if sessions.is_file() {
        let last = dir.join("validation.json");
        let title = if last.is_file() {
            let eval: serde_json::Value = serde_json::from_str(&read(&last)?).with_context(|| format!("{}: not JSON", last.display()))?;
            format!("validation after each training session: {} trials from seed {}", eval["trials"], eval["seed"])
        } else {
            "validation after each training session (scripts/recipe-curve.sh)".to_string()
        };
        (session_points(&read(&sessions)?, &sessions)?, title)
    } else {
        return Ok(None);
    };
    let series = |name: &str, color: [u8; 3], f: fn(&(f64, f64, f64)) -> f64| Series {
        name: name.into(),
        color,
        points: points.iter().map(|p| (p.0, f(p))).collect(),
        dashed: false,
    };
    Ok(Some(Chart {
        title: format!("{title}, deterministic policy"),
        x_label: "env steps".into(),
        y_label: "validation success, SPL".into(),
        series: vec![series("success", [30, 90, 220], |p| p.1), series("SPL", [220, 120, 30], |p| p.2)],
        bands: Vec::new(),
        x_range: None,
    }))
}
