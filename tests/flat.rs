//! The flat agent's training pipeline: run configs resolve and round-trip, bad ones name the
//! field and the file, the curriculum moves out on success, and a run killed with SIGKILL
//! resumes from its last checkpoint with nothing lost before it; `eval` and `render` read
//! the run folder.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use hrlnav::train::{Curriculum, RunConfig};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-flat-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const TINY: &str = "[world]\nkind = \"rooms\"\n[td3]\nhidden = [32, 32]\nlearning_starts = 200\nbatch_size = 64\nbuffer_size = 5000\n[train]\nenvs = 4\nsteps = 6000\ncheckpoint_every = 800\nlog_every = 400\n";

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

    for (text, field) in [("[train]\nenvz = 3\n", "envz"), ("[world]\nkind = \"caves\"\n", "world.kind"), ("[td3]\ngamma = 2.0\n", "td3.gamma"), ("[schedule]\nwindow = 0\n", "schedule.window")] {
        let err = format!("{:#}", RunConfig::from_toml_str(text, "bad.toml").unwrap_err());
        assert!(err.contains("bad.toml") && err.contains(field), "{text:?}: {err}");
    }
    for name in ["rooms-flat", "mazes-flat"] {
        let cfg = RunConfig::load(Path::new(&format!("configs/{name}.toml"))).unwrap();
        assert_eq!(cfg.sim.world.kind.name(), &name[..5]);
    }
}

#[test]
fn the_curriculum_moves_out_on_success_and_is_released() {
    let cfg = RunConfig::from_toml_str("[schedule]\nstart_max_geodesic = 2.0\nincrement = 1.0\nsuccess_threshold = 0.6\nwindow = 10\nrelease_at = 3.5\n", "s").unwrap();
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
}

fn hrlnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(args).output().expect("binary runs")
}

fn metric_steps(dir: &Path) -> Vec<u64> {
    std::fs::read_to_string(dir.join("metrics.csv")).unwrap_or_default().lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect()
}

#[test]
fn a_run_killed_with_sigkill_resumes_from_its_last_checkpoint() {
    let dir = scratch("kill");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run = dir.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--threads", "1"]).spawn().unwrap();
    // Kill it once it has written at least two checkpoints (1600 steps) and before the end.
    let t0 = Instant::now();
    while metric_steps(&run).len() < 4 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint after 2 minutes");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it was killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let saved = metric_steps(&run);
    assert!(*saved.last().unwrap() < 6000, "killed before the end: {saved:?}");
    let saved_config = std::fs::read_to_string(run.join("config.toml")).unwrap();

    let again = hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"), "a second start must not overwrite the run");

    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("6000 env steps"), "{}", String::from_utf8_lossy(&out.stdout));
    let steps = metric_steps(&run);
    assert_eq!(&steps[..saved.len()], &saved[..], "rows before the checkpoint are kept as they were");
    assert!(steps.windows(2).all(|w| w[0] < w[1]) && *steps.last().unwrap() == 6000, "{steps:?}");
    assert_eq!(std::fs::read_to_string(run.join("config.toml")).unwrap(), saved_config);
    for f in ["checkpoint.bpk", "policy.bpk", "encoder.bpk", "curves.png"] {
        assert!(run.join(f).is_file(), "{f} missing");
    }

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
