//! Checkpoints: a run saved and resumed continues exactly like an uninterrupted one on the
//! CPU backend (networks, targets, Adam state, replay, counters, RNGs, envs); a missing or
//! corrupt checkpoint, run folder or policy file is a clear error naming the file.

mod common;

use std::path::PathBuf;

use burn::tensor::Device;
use hrlnav::rl::train::{TaskConfig, Trainer};

/// Small and quick, with a replay ring that wraps and several envs.
fn small() -> TaskConfig {
    let mut cfg = TaskConfig::load_pendulum(None).unwrap();
    cfg.td3.hidden = vec![32, 32];
    cfg.collect.learning_starts = 100;
    cfg.collect.buffer_size = 300;
    cfg.td3.batch_size = 64;
    cfg.train.envs = 4;
    cfg
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-checkpoint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn resuming_continues_exactly_like_an_uninterrupted_run() {
    let device = Device::flex();
    let mut uninterrupted = Trainer::new(small(), 3, &device).unwrap();
    uninterrupted.train(600);

    let mut first = Trainer::new(small(), 3, &device).unwrap();
    first.train(400);
    let path = scratch("resume.bpk");
    first.save(&path).unwrap();
    let mut resumed = Trainer::load(&path, &device).unwrap();
    assert_eq!(resumed.steps(), 400);
    assert_eq!(resumed.agent().updates(), first.agent().updates());
    assert!(resumed.agent().parameters() == first.agent().parameters(), "parameters restored bit for bit");
    assert!(resumed.replay() == first.replay(), "replay restored");
    assert_eq!(resumed.config(), first.config());

    resumed.train(600);
    first.train(600);
    assert!(resumed.agent().parameters() == first.agent().parameters(), "the next updates match (Adam state, RNGs, envs restored)");
    assert!(resumed.agent().parameters() == uninterrupted.agent().parameters(), "and match a run that never stopped");
    assert!(resumed.replay() == uninterrupted.replay());
    assert_eq!(resumed.evaluate(3), uninterrupted.evaluate(3));
}

#[test]
fn a_missing_or_corrupt_checkpoint_is_an_error_naming_the_file() {
    let device = Device::flex();
    let missing = scratch("missing.bpk");
    let err = format!("{:#}", Trainer::load(&missing, &device).err().expect("missing file fails"));
    assert!(err.contains(&missing.display().to_string()), "{err}");

    let mut trainer = Trainer::new(small(), 0, &device).unwrap();
    trainer.train(150);
    let good = scratch("good.bpk");
    trainer.save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    assert!(!good.with_extension("bpk.tmp").exists(), "no temporary file left behind");

    let truncated = scratch("truncated.bpk");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let garbage = scratch("garbage.bpk");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    for bad in [truncated, garbage] {
        let err = format!("{:#}", Trainer::load(&bad, &device).err().expect("corrupt file fails"));
        assert!(err.contains(&bad.display().to_string()) && err.contains("checkpoint"), "{err}");
    }
}

fn copy_run(run: &str, name: &str) -> PathBuf {
    common::copy_run(run, "checkpoint", name)
}

#[test]
fn run_folders_open_their_committed_policies() {
    use hrlnav::run::{AgentKind, RunFolder};
    let device = Device::flex();
    for (run, agent, name) in [("results/ablations/flat-lidar-per-transition/mazes", AgentKind::Flat, "flat"), ("results/hrl/rooms", AgentKind::Hrl, "hrl")] {
        let folder = RunFolder::open(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(run)).unwrap();
        assert_eq!(folder.cfg.run.agent, agent);
        let policy = folder.policy(agent, &device, None).unwrap();
        assert_eq!(policy.name(), name);
    }
}

#[test]
fn a_missing_or_corrupt_policy_is_an_error_naming_the_file() {
    use hrlnav::run::{AgentKind, RunFolder};
    let device = Device::flex();
    let good = std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/ablations/flat-lidar-per-transition/mazes/policy.bpk")).unwrap();
    let hrl = std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/hrl/rooms/policy.bpk")).unwrap();
    let cases: [(&str, Option<&[u8]>, &str); 4] = [
        ("missing", None, "cannot read the file"),
        ("garbage", Some(b"not a policy at all"), "not a burnpack file"),
        ("truncated", Some(&good[..good.len() / 2]), "policy.bpk"),
        ("hrl-in-flat", Some(&hrl), "format `hrlnav-hrl-policy/1` is not `hrlnav-flat-policy/1`"),
    ];
    for (name, bytes, why) in cases {
        let dir = copy_run("results/ablations/flat-lidar-per-transition/mazes", &format!("policy-{name}"));
        let path = dir.join("policy.bpk");
        match bytes {
            Some(b) => std::fs::write(&path, b).unwrap(),
            None => std::fs::remove_file(&path).unwrap(),
        }
        let folder = RunFolder::open(&dir).unwrap();
        let err = format!("{:#}", folder.policy(AgentKind::Flat, &device, None).err().expect("a bad policy file fails"));
        assert!(err.contains(&path.display().to_string()) && err.contains(why), "{name}: {err}");
    }
    // A run folder without its config, or with a corrupt encoder, names what is wrong.
    let dir = copy_run("results/ablations/flat-lidar-per-transition/mazes", "no-config");
    std::fs::remove_file(dir.join("config.toml")).unwrap();
    let err = format!("{:#}", RunFolder::open(&dir).err().expect("no config.toml fails"));
    assert!(err.contains(&format!("{} is not a run folder", dir.display())) && err.contains("config.toml"), "{err}");
    let dir = copy_run("results/ablations/flat-lidar-per-transition/mazes", "bad-encoder");
    std::fs::write(dir.join("encoder.bpk"), b"no encoder").unwrap();
    let err = format!("{:#}", RunFolder::open(&dir).unwrap().policy(AgentKind::Flat, &device, None).err().expect("a bad encoder fails"));
    assert!(err.contains(&dir.join("encoder.bpk").display().to_string()), "{err}");
}
