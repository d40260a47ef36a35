//! `hrlnav ros2 sim --lockstep` and `hrlnav ros2 drive` in a closed loop over DDS play the rooms
//! hierarchy's episodes with the outcomes and step counts of `hrlnav eval` on the same seeds.

mod ros2_common;

use std::time::Duration;

use ros2_common::{Node, in_netns, rooms_run};

const SEED: u64 = 1_000_000;
const EPISODES: u64 = 5;

/// `(success, collision, timeout, steps)` per trial of `hrlnav eval` on trials `SEED..SEED + 5`,
/// trial i on env i's first world (seed `SEED + i`).
fn eval_outcomes(run: &str, csv: &std::path::Path) -> Vec<(bool, bool, bool, u32)> {
    let n = EPISODES.to_string();
    let args = ["eval", "--agent", "hrl", "--run", run, "--envs", &n, "--trials", &n, "--seed", &SEED.to_string(), "--json", "--trials-csv"];
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(args).arg(csv).output().unwrap();
    assert!(out.status.success(), "eval: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(csv).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1] == "1", f[2] == "1", f[3] == "1", f[4].parse().unwrap())
        })
        .collect()
}

#[test]
fn lockstep_loop_over_dds_matches_eval() {
    if !in_netns("lockstep_loop_over_dds_matches_eval") {
        return;
    }
    let run = rooms_run();
    let csv = std::env::temp_dir().join(format!("hrlnav-ros2-loop-{}.csv", std::process::id()));
    let expected = eval_outcomes(&run, &csv);
    let mut drive = Node::spawn(&["ros2", "drive", "--run", &run, "--stop", "none"]);
    let config = format!("{run}/config.toml");
    let (seed, episodes) = (SEED.to_string(), EPISODES.to_string());
    let mut sim = Node::spawn(&["ros2", "sim", "--env", "rooms", "--seed", &seed, "--lockstep", "--config", &config, "--episodes", &episodes]);
    for (i, want) in expected.iter().enumerate() {
        let Some(line) = sim.line(Duration::from_secs(120)) else {
            panic!("episode {i}: no line from the sim\nsim: {}\ndrive: {}", sim.stop(), drive.stop());
        };
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        let got = (v["success"].as_bool().unwrap(), v["collision"].as_bool().unwrap(), v["timeout"].as_bool().unwrap(), v["steps"].as_u64().unwrap() as u32);
        eprintln!("episode {i} (seed {}): eval {want:?}, over DDS {got:?}", v["seed"]);
        assert_eq!(v["seed"].as_u64(), Some(SEED + i as u64));
        assert_eq!(&got, want, "episode {i}: (success, collision, timeout, steps) over DDS against eval's");
    }
    assert!(drive.alive(), "the driver is still running: {}", drive.stop());
    let _ = std::fs::remove_file(csv);
}
