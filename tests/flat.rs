//! The flat agent's training pipeline: run configs resolve and round-trip, bad ones name the
//! field and the file, the curriculum moves out on success, and a run killed with SIGKILL
//! resumes from its last checkpoint with nothing lost before it; `eval` and `render` read
//! the run folder.

mod common;

use std::path::Path;

use common::{hrlnav, kill_and_resume, scratch};
use hrlnav::agent::flat::FlatObserver;
use hrlnav::agent::lidar_sectors;
use hrlnav::config::WorldKind;
use hrlnav::sim::VecEnv;
use hrlnav::sim::robot::RobotParams;
use hrlnav::train::{CsvRow, Curriculum, RunConfig};

const TINY: &str = "[world]\nkind = \"rooms\"\n\
    [flat]\nlidar_sectors = 4\n\
    [td3]\nhidden = [32, 32]\nlearning_starts = 200\nbatch_size = 64\nbuffer_size = 5000\n\
    [train]\nenvs = 4\nsteps = 6000\ncheckpoint_every = 800\nlog_every = 400\n";

#[test]
fn run_configs_resolve_round_trip_and_name_bad_fields() {
    let cfg = RunConfig::from_toml_str(TINY, "tiny.toml").unwrap();
    assert_eq!(cfg.run.train.envs, 4);
    assert_eq!(cfg.run.td3.hidden, vec![32, 32]);
    assert_eq!(cfg.run.td3.gamma, 0.95, "the paper's discount comes from configs/train.toml");
    assert_eq!(cfg.sim.world.kind.name(), "rooms");
    assert_eq!(cfg.sim.robot.v_max, 0.5, "simulator defaults come from configs/default.toml");
    let again = RunConfig::from_toml_str(&cfg.to_toml().unwrap(), "resolved").unwrap();
    assert_eq!(again.run, cfg.run);
    assert_eq!(again.to_toml().unwrap(), cfg.to_toml().unwrap());

    for (text, field) in [
        ("[train]\nenvz = 3\n", "envz"),
        ("[world]\nkind = \"caves\"\n", "world.kind"),
        ("[td3]\ngamma = 2.0\n", "td3.gamma"),
        ("[schedule]\nwindow = 0\n", "schedule.window"),
        ("[flat]\nshield_margin = -0.01\n", "flat.shield_margin"),
        ("[flat]\nlidar_range = 0.0\n", "flat.lidar_range"),
    ] {
        let err = format!("{:#}", RunConfig::from_toml_str(text, "bad.toml").unwrap_err());
        assert!(err.contains("bad.toml") && err.contains(field), "{text:?}: {err}");
    }
    for name in ["rooms-flat", "mazes-flat", "rooms-flat-lidar", "mazes-flat-lidar"] {
        let cfg = RunConfig::load(Path::new(&format!("configs/{name}.toml"))).unwrap();
        assert_eq!(cfg.sim.world.kind.name(), &name[..5]);
        let beyond = name.ends_with("lidar");
        assert_eq!(cfg.run.flat.lidar_sectors > 0, beyond, "{name}");
    }
}

#[test]
fn the_curriculum_moves_out_on_success_and_is_released() {
    let cfg = RunConfig::from_toml_str("[schedule]\nstart_max_geodesic = 2.0\nincrement = 1.0\nsuccess_threshold = 0.6\nwindow = 10\nrelease_at = 3.5\n", "s")
        .unwrap();
    let s = &cfg.run.schedule;
    let mut c = Curriculum::new(s);
    assert_eq!(c.bound().max_geodesic, Some(2.0));
    // 5 of 10 is below the threshold; the window slides, so six successes in the last ten move it.
    let moved: Vec<bool> = [false, true].repeat(5).into_iter().map(|ok| c.record(ok, s)).collect();
    assert!(moved.iter().all(|m| !m), "5/10 must not move the bound");
    assert!(c.record(true, s), "6 of the last 10 move the bound");
    assert_eq!(c.max_geodesic, Some(3.0));
    for _ in 0..9 {
        assert!(!c.record(true, s), "the window restarts after a move");
    }
    assert!(c.record(true, s));
    assert_eq!(c.max_geodesic, None, "past release_at the bound is dropped");
    assert!(!c.record(true, s));

    let off = RunConfig::from_toml_str("[schedule]\nstart_max_geodesic = inf\n", "s").unwrap();
    assert_eq!(Curriculum::new(&off.run.schedule).bound().max_geodesic, None, "an infinite first bound is no curriculum");
}

#[test]
fn a_run_killed_with_sigkill_resumes_from_its_last_checkpoint() {
    let dir = scratch("flat", "kill");
    let run = kill_and_resume(&dir, TINY, 6000, &["checkpoint.bpk", "policy.bpk", "encoder.bpk", "curves.png"]);

    let out = hrlnav(&["eval", "--agent", "flat", "--run", run.to_str().unwrap(), "--trials", "8", "--envs", "8", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["agent"].as_str(), v["env"].as_str(), v["trials"].as_u64()), (Some("flat"), Some("rooms"), Some(8)));
    let png = dir.join("ep.png");
    let out = hrlnav(&["render", "--agent", "flat", "--run", run.to_str().unwrap(), "--episodes", "2", "--out", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("ep-0.png").is_file() && dir.join("ep-1.png").is_file());

    let out = hrlnav(&["eval", "--agent", "flat", "--run", dir.join("nothing").to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("not a run folder"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn regression_a_metrics_row_without_episodes_survives_the_checkpoint_json() {
    // JSON has no NaN; a window in which no episode ended once made resuming fail with
    // "invalid type: null, expected f64".
    let row = hrlnav::train::Window::default().row(400, 0, Some(2.0), 1.0, 1.0);
    assert!(row.success_rate.is_nan());
    let back: hrlnav::train::MetricsRow = serde_json::from_str(&serde_json::to_string(&row).unwrap()).unwrap();
    assert!(back.success_rate.is_nan() && back.critic_loss.is_nan());
    assert_eq!((back.step, back.max_geodesic), (400, Some(2.0)));
    assert!(row.csv().starts_with("400,0,,,,,,,"), "{}", row.csv());
}

#[test]
fn the_observation_is_latent_velocities_then_lidar_sectors() {
    let cfg = RunConfig::from_toml_str("[world]\nkind = \"mazes\"\n", "t").unwrap();
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Mazes, 3).unwrap();
    env.reset(5).unwrap();
    let actions = vec![hrlnav::sim::Action { v: 0.3, omega: 0.5 }; 3];
    let obs = env.step(&actions).unwrap().obs.clone();
    let robot = RobotParams::from_config(&cfg.sim);
    let latents: Vec<f32> = (0..3 * 2).map(|k| k as f32).collect();
    let (paper, sectors) =
        (FlatObserver { robot: robot.clone(), lidar_sectors: 0, lidar_range: 2.0 }, FlatObserver { robot, lidar_sectors: 8, lidar_range: 2.0 });
    let (mut a, mut b) = (Vec::new(), Vec::new());
    paper.observe(&latents, &obs, &mut a);
    sectors.observe(&latents, &obs, &mut b);
    let (da, db) = (paper.dim(2), sectors.dim(2));
    // Velocities: measured (v, ω), then the last command's.
    assert_eq!((da, db, a.len(), b.len()), (2 + 4, 2 + 4 + 8, 3 * da, 3 * db));
    for i in 0..3 {
        // The paper's observation is a prefix: the sectors only add to it.
        assert_eq!(&b[i * db..i * db + da], &a[i * da..(i + 1) * da]);
        assert_eq!(&b[i * db..i * db + 2], &latents[2 * i..2 * i + 2]);
        assert_eq!(b[i * db + 4], obs.velocity[2 * i] / 0.5, "executed v / v_max");
        assert_eq!(b[i * db + da..(i + 1) * db], lidar_sectors(&obs.ranges[i * obs.beams..(i + 1) * obs.beams], 8, 2.0)[..]);
    }
    // Mazes put a wall within 2 m of every robot: some sector sees it.
    assert!((0..3).all(|i| b[i * db + da..(i + 1) * db].iter().any(|&x| x < 1.0)));
}

#[test]
fn regression_a_run_shorter_than_one_metrics_window_does_not_print_nan() {
    // `hrlnav train --steps` under `train.log_every` once ended on "last window: success NaN".
    let trained = |success_rate: f64| hrlnav::train::Trained {
        dir: "runs/x".into(),
        steps: 30208,
        episodes: 118,
        updates: 390,
        wall_s: 8.0,
        success_rate,
        mean_return: if success_rate.is_nan() { f64::NAN } else { 1.5 },
        stopped: hrlnav::train::stop::StopReason::Steps,
    };
    let early = trained(f64::NAN).to_string();
    assert!(!early.contains("NaN") && early.contains("no metrics window completed yet"), "{early}");
    assert!(trained(0.25).to_string().ends_with("last window: success 0.250, return 1.50"));
}
