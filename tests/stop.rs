//! A training session stops cleanly before `train.steps`: `--minutes M` at the first
//! checkpoint after M minutes, SIGTERM after the step it arrived in with a checkpoint; each
//! stop is recorded in the run folder's `stops.json`, and `--resume` continues from it.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{hrlnav, metric_steps, scratch, train_until_rows};
use hrlnav::train::stop::{STOPS_FILE, StopReason, StopRecord};

/// A flat run far longer than any test waits for.
const LONG: &str = "agent = \"flat\"\n[world]\nkind = \"rooms\"\n\
    [td3]\nhidden = [16, 16]\nlearning_starts = 100\nbatch_size = 32\nbuffer_size = 5000\n\
    [train]\nenvs = 4\nsteps = 100000000\ncheckpoint_every = 400\nlog_every = 400\n";

fn stops(run: &std::path::Path) -> Vec<StopRecord> {
    serde_json::from_str(&std::fs::read_to_string(run.join(STOPS_FILE)).unwrap()).unwrap()
}

fn start(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let cfg = dir.join("long.toml");
    std::fs::write(&cfg, LONG).unwrap();
    (cfg, dir.join("run"))
}

#[test]
fn minutes_stop_at_the_first_checkpoint_after_the_budget_and_are_recorded() {
    let dir = scratch("stop", "minutes");
    let (cfg, run) = start(&dir);
    let t0 = Instant::now();
    let out = hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--minutes", "0.02", "--threads", "1"]);
    assert!(t0.elapsed() >= Duration::from_secs_f64(1.2), "stopped before its 1.2 s budget");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("after --minutes"), "{}", String::from_utf8_lossy(&out.stdout));
    let recorded = stops(&run);
    assert_eq!(recorded.len(), 1);
    let s = &recorded[0];
    assert_eq!((s.reason, s.minutes), (StopReason::Minutes, Some(0.02)));
    assert!(s.step > 0 && s.step.is_multiple_of(400) && s.wall_s > 0.0, "stopped at a checkpoint: {s:?}");
    assert_eq!(*metric_steps(&run).last().unwrap(), s.step, "the checkpoint holds the stop's step");

    // The run continues from there to a new end, and that stop is recorded after the first.
    let end = s.step + 400;
    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--steps", &end.to_string(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let recorded = stops(&run);
    assert_eq!(recorded.len(), 2);
    assert_eq!((recorded[1].reason, recorded[1].step, recorded[1].minutes), (StopReason::Steps, end, None));
}

#[test]
fn sigterm_writes_a_checkpoint_and_exits_cleanly() {
    let dir = scratch("stop", "sigterm");
    let (cfg, run) = start(&dir);
    let mut child = train_until_rows(&cfg, &run, 2);
    let periodic = *metric_steps(&run).last().unwrap();
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let status = child.wait().unwrap();
    assert!(status.success(), "a signalled run exits cleanly, got {status}");
    let recorded = stops(&run);
    assert_eq!(recorded.len(), 1);
    assert_eq!(recorded[0].reason, StopReason::Signal);
    assert!(recorded[0].step >= periodic, "{:?} after the checkpoint at {periodic}", recorded[0]);

    // Nothing after the signal's step is lost: the run resumes from it.
    let end = recorded[0].step + 400;
    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--steps", &end.to_string(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("{end} env steps")), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn a_budget_must_be_positive_and_a_corrupt_record_is_named() {
    let dir = scratch("stop", "bad");
    let (cfg, run) = start(&dir);
    let out = hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--minutes", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--minutes must be a positive number"), "{err}");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join(STOPS_FILE), "not json").unwrap();
    let record = StopRecord { reason: StopReason::Steps, step: 1, wall_s: 1.0, minutes: None, threads: Some(1) };
    let err = hrlnav::train::stop::record(&run, record).unwrap_err();
    assert!(format!("{err:#}").contains("stops.json is not a list of stops"), "{err:#}");
}
