//! Helpers shared by the contract tests.
#![allow(dead_code)]

use glam::Vec2;
use hrlnav::config::{Config, WorldKind};
use hrlnav::gpu::{AdapterChoice, GpuContext};
use hrlnav::sim::RobotState;
use hrlnav::sim::sensor::gpu::{GpuSensor, GridReadback};
use hrlnav::sim::sensor::{Observations, Rows, SensorBackend, SensorSpec};
use hrlnav::world::accel::AccelGrid;
use hrlnav::world::geometry::{Pose, Rect, Segment};
use hrlnav::world::{World, WorldParams};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

pub const KINDS: [WorldKind; 2] = [WorldKind::Rooms, WorldKind::Mazes];

/// The world env 0 of a VecEnv seeded `seed` would start with.
pub fn world(cfg: &Config, kind: WorldKind, seed: u64) -> World {
    World::generate(&WorldParams::from_config(cfg, kind), &mut Pcg64Mcg::seed_from_u64(seed))
}

pub fn rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed)
}

/// A closed box room of inner size `w × h` with extra interior walls, start and target.
pub fn box_world(w: f32, h: f32, extra: &[Rect], start: Vec2, target: Vec2) -> World {
    let t = 0.1;
    let mut walls = vec![
        Rect::new(Vec2::new(-t, -t), Vec2::new(w + t, 0.0)),
        Rect::new(Vec2::new(-t, h), Vec2::new(w + t, h + t)),
        Rect::new(Vec2::new(-t, 0.0), Vec2::new(0.0, h)),
        Rect::new(Vec2::new(w, 0.0), Vec2::new(w + t, h)),
    ];
    walls.extend_from_slice(extra);
    let segments: Vec<Segment> = walls.iter().flat_map(|r| r.sides()).collect();
    let bounds = Rect::new(Vec2::new(-t, -t), Vec2::new(w + t, h + t));
    World {
        kind: WorldKind::Rooms,
        accel: AccelGrid::build(&segments, bounds, 0.75),
        walls,
        segments,
        bounds,
        free: vec![Rect::new(Vec2::ZERO, Vec2::new(w, h))],
        target,
        target_radius: 0.1,
        start: Pose { position: start, theta: 0.0 },
        geodesic: None,
    }
}

/// A GPU sensor (host readback) with `worlds` uploaded, after one `sense` of `states`.
pub fn gpu_sensed(cfg: &Config, ctx: &GpuContext, worlds: &[World], states: &[RobotState]) -> (GpuSensor, Observations) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    let mut sensor = GpuSensor::new(spec.clone(), ctx.clone(), GridReadback::Host).unwrap();
    let mut obs = Observations::new(worlds.len(), &spec);
    sensor.worlds_changed(worlds, Rows::All).unwrap();
    sensor.sense(worlds, states, Rows::All, &mut obs).unwrap();
    (sensor, obs)
}

/// A random collision-free pose in `world`, sometimes right next to a wall or the pole.
pub fn random_pose(world: &World, cfg: &Config, rng: &mut impl Rng) -> RobotState {
    let r = cfg.robot.radius;
    loop {
        let p = world.sample_free(r, rng).unwrap();
        let p = if rng.random::<f32>() < 0.2 { world.target + (p - world.target).normalize() * (r + 0.1 + 0.05) } else { p };
        if world.wall_distance_within(p, r) >= r && p.distance(world.target) >= r + world.target_radius {
            return RobotState { x: p.x, y: p.y, theta: rng.random_range(-3.2..3.2), v: 0.0, omega: 0.0 };
        }
    }
}

/// Where skipped `gpu` tests are listed, one line each, for counting after a run.
pub const GPU_SKIPS: &str = concat!(env!("CARGO_TARGET_TMPDIR"), "/gpu-skipped.txt");

/// The GPU for a `gpu` test, or `None`: the test then passes without checking anything, so it
/// says so where a count can see it: a `gpu test skipped:` line on the terminal (written past
/// the test harness's capture) and a line in [`GPU_SKIPS`]. With `HRLNAV_REQUIRE_GPU=1` (as in
/// CI, on lavapipe) a missing adapter fails the test instead.
pub fn gpu_or_skip(test: &str) -> Option<GpuContext> {
    match GpuContext::new(AdapterChoice::Any) {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("HRLNAV_REQUIRE_GPU").as_deref() == Ok("1") => {
            panic!("{test}: HRLNAV_REQUIRE_GPU=1 but no GPU adapter: {e:#}")
        }
        Err(e) => {
            use std::io::Write;
            let line = format!("gpu test skipped: {test}: {}\n", format!("{e:#}").replace('\n', " "));
            let _ = std::io::stderr().write_all(line.as_bytes());
            let mut skips = std::fs::OpenOptions::new().create(true).append(true).open(GPU_SKIPS).expect("the target's tmp folder is writable");
            skips.write_all(line.as_bytes()).expect("the skip is recorded");
            None
        }
    }
}

/// A fresh scratch folder for test `name` of `suite`.
pub fn scratch(suite: &str, name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A copy of the committed run folder `run` (config, encoders, policy) in the scratch folder
/// for test `name` of `suite`.
pub fn copy_run(run: &str, suite: &str, name: &str) -> std::path::PathBuf {
    let dir = scratch(suite, name);
    for file in ["config.toml", "encoder.bpk", "encoder-near.bpk", "policy.bpk"] {
        let from = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(run).join(file);
        if from.exists() {
            std::fs::copy(&from, dir.join(file)).unwrap();
        }
    }
    dir
}

/// Runs the `hrlnav` binary with `args`.
pub fn hrlnav(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(args).output().expect("binary runs")
}

/// The column `name` of a run folder's `metrics.csv`, empty cells as NaN (no rows before the
/// first checkpoint).
pub fn metric_column(dir: &std::path::Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap_or_default();
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return Vec::new() };
    let k = header.split(',').position(|c| c == name).unwrap_or_else(|| panic!("no column {name} in {header}"));
    lines.map(|l| l.split(',').nth(k).unwrap().parse().unwrap_or(f64::NAN)).collect()
}

/// The `step` column of a run folder's `metrics.csv` (empty before the first checkpoint).
pub fn metric_steps(dir: &std::path::Path) -> Vec<u64> {
    metric_column(dir, "step").into_iter().map(|s| s as u64).collect()
}

/// A `hrlnav train` of the run config `cfg` into `run` on one thread, still running once its
/// `metrics.csv` holds `rows` rows (it fails the test if the run ends before, or takes over
/// 5 minutes).
pub fn train_until_rows(cfg: &std::path::Path, run: &std::path::Path, rows: usize) -> std::process::Child {
    use std::time::{Duration, Instant};
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hrlnav"))
        .args(["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--threads", "1"])
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while metric_steps(run).len() < rows {
        assert!(t0.elapsed() < Duration::from_secs(300), "not {rows} metrics rows after 5 minutes");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it was stopped");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// Trains the run config `config` (`total` steps, a checkpoint every 2 rows) in `dir/run`,
/// kills it with SIGKILL after two checkpoints, checks that a second start is refused, and
/// resumes it to the end: rows before the checkpoint kept as they were, steps continuous,
/// the config unchanged and every `files` present. Returns the run folder.
pub fn kill_and_resume(dir: &std::path::Path, config: &str, total: u64, files: &[&str]) -> std::path::PathBuf {
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, config).unwrap();
    let run = dir.join("run");
    let mut child = train_until_rows(&cfg, &run, 4);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let saved = metric_steps(&run);
    assert!(*saved.last().unwrap() < total, "killed before the end: {saved:?}");
    let saved_config = std::fs::read_to_string(run.join("config.toml")).unwrap();

    let again = hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"), "a second start must not overwrite the run");

    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("{total} env steps")), "{}", String::from_utf8_lossy(&out.stdout));
    let steps = metric_steps(&run);
    assert_eq!(&steps[..saved.len()], &saved[..], "rows before the checkpoint are kept as they were");
    assert!(steps.windows(2).all(|w| w[0] < w[1]) && *steps.last().unwrap() == total, "{steps:?}");
    assert_eq!(std::fs::read_to_string(run.join("config.toml")).unwrap(), saved_config);
    for f in files {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    // `--steps` with `--resume` moves the run's end, and the resolved config records it
    // (it kept the first end, so a later resume went on to that).
    let further = total + 800;
    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--steps", &further.to_string(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(*metric_steps(&run).last().unwrap(), further);
    assert_eq!(hrlnav::train::RunConfig::load(&run.join("config.toml")).unwrap().run.train.steps, further);
    // Regression: an end before the checkpoint was accepted and written into config.toml.
    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--steps", &total.to_string(), "--threads", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains(&format!("--steps {total} is before the run's checkpoint at {further} env steps")), "{err}");
    assert_eq!(hrlnav::train::RunConfig::load(&run.join("config.toml")).unwrap().run.train.steps, further);
    run
}

/// Trains the hierarchy of config `toml` in two halves of 1000 steps (`--resume` between, one
/// metrics row per 1000 steps) and evaluates the run folder on 4 trials: the contract of a
/// hierarchy setup's run folder (suite `suite`).
pub fn hrl_trains_resumes_and_evaluates(suite: &str, toml: &str) {
    let dir = scratch(suite, "hrl");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, toml).unwrap();
    let run = |name: &str, args: &[&str]| {
        let out = hrlnav(args);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    };
    let split = dir.join("split");
    run("first half", &["train", "--config", cfg.to_str().unwrap(), "--out", split.to_str().unwrap(), "--threads", "1", "--steps", "1000"]);
    run("second half", &["train", "--resume", split.to_str().unwrap(), "--threads", "1", "--steps", "2000"]);
    let rows = std::fs::read_to_string(split.join("metrics.csv")).unwrap().lines().count();
    assert_eq!(rows, 3, "a header and a row per 1000 steps");
    run("eval", &["eval", "--agent", "hrl", "--run", split.to_str().unwrap(), "--trials", "4", "--envs", "2", "--json"]);
}
