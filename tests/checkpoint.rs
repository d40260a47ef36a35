//! Checkpoints: a run saved and resumed continues exactly like an uninterrupted one on the
//! CPU backend (networks, targets, Adam state, replay, counters, RNGs, envs); a missing or
//! corrupt checkpoint is a clear error naming the file.

use std::path::PathBuf;

use burn::tensor::Device;
use hrlnav::rl::checkpoint;
use hrlnav::rl::train::{TaskConfig, Trainer};

/// Small and quick, with a replay ring that wraps and several envs.
fn small() -> TaskConfig {
    let mut cfg = TaskConfig::load_pendulum(None).unwrap();
    cfg.td3.hidden = vec![32, 32];
    cfg.td3.learning_starts = 100;
    cfg.td3.buffer_size = 300;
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
    checkpoint::save(&first, &path).unwrap();
    let mut resumed = checkpoint::load(&path, &device).unwrap();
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
    let err = format!("{:#}", checkpoint::load(&missing, &device).err().expect("missing file fails"));
    assert!(err.contains(&missing.display().to_string()), "{err}");

    let mut trainer = Trainer::new(small(), 0, &device).unwrap();
    trainer.train(150);
    let good = scratch("good.bpk");
    checkpoint::save(&trainer, &good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    assert!(!good.with_extension("bpk.tmp").exists(), "no temporary file left behind");

    let truncated = scratch("truncated.bpk");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let garbage = scratch("garbage.bpk");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    for bad in [truncated, garbage] {
        let err = format!("{:#}", checkpoint::load(&bad, &device).err().expect("corrupt file fails"));
        assert!(err.contains(&bad.display().to_string()) && err.contains("checkpoint"), "{err}");
    }
}
