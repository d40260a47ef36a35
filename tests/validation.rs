//! `train.validate_every`: the checkpoints after every so many env transitions are evaluated
//! on fixed validation seeds as `hrlnav eval` would, into `validation.csv`, across a resume;
//! the table's seeds are refused.

mod common;

use common::{hrlnav, scratch};
use hrlnav::train::RunConfig;

const TINY: &str = "[world]\nkind = \"rooms\"\n\
    [td3]\nhidden = [16, 16]\nlearning_starts = 200\nbatch_size = 32\nbuffer_size = 4000\n\
    [train]\nenvs = 4\nsteps = 1600\ncheckpoint_every = 400\nlog_every = 400\nvalidate_every = 800\nvalidate_trials = 3\n";

fn rows(dir: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "step,wall_s,trials,seed,success,spl,collision,timeout,mean_steps,eval_s");
    lines.map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn checkpoints_are_validated_on_fixed_seeds_as_eval_would_and_a_resume_goes_on() {
    let dir = scratch("validation", "run");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run = dir.join("run");
    let (c, r) = (cfg.to_str().unwrap(), run.to_str().unwrap());
    let first = hrlnav(&["train", "--config", c, "--out", r, "--steps", "800", "--threads", "1"]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let once = rows(&run);
    assert_eq!(once.len(), 1, "{once:?}");
    assert_eq!((once[0][0].as_str(), once[0][2].as_str(), once[0][3].as_str()), ("800", "3", "2000000"));
    // The row is `hrlnav eval`'s on the checkpoint: the same trials give the same figures.
    let eval = hrlnav(&["eval", "--agent", "flat", "--run", r, "--trials", "3", "--seed", "2000000", "--json"]);
    let summary: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    assert_eq!(once[0][4], format!("{:.4}", summary["success"].as_f64().unwrap()));
    assert_eq!(once[0][8], format!("{:.1}", summary["mean_steps"].as_f64().unwrap()));
    let again = hrlnav(&["train", "--resume", r, "--steps", "1600", "--threads", "1"]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let steps: Vec<String> = rows(&run).iter().map(|row| row[0].clone()).collect();
    assert_eq!(steps, ["800", "1600"], "one row per validate_every, kept across the resume");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn validation_may_not_touch_the_tables_seeds() {
    for (fields, ok) in [
        ("validate_seed = 999999\nvalidate_trials = 1\n", true),
        ("validate_seed = 999999\nvalidate_trials = 2\n", false),
        ("validate_seed = 1000500\n", false),
        ("validate_seed = 1001000\n", true),
    ] {
        let text = format!("[train]\nvalidate_every = 100\n{fields}");
        let got = RunConfig::from_toml_str(&text, "v.toml");
        assert_eq!(got.is_ok(), ok, "{fields}: {:?}", got.err().map(|e| format!("{e:#}")));
        if let Err(e) = got {
            let e = format!("{e:#}");
            assert!(e.contains("v.toml") && e.contains("train.validate_seed") && e.contains("1000000…1000999"), "{e}");
        }
    }
    assert!(RunConfig::from_toml_str("[train]\nvalidate_seed = 1000000\n", "v.toml").is_ok(), "no validation, nothing to refuse");
}
