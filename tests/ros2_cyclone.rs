//! Interoperability with another DDS: an Eclipse Cyclone DDS participant (Python `cyclonedds`,
//! the DDS under `rmw_cyclonedds_cpp`) on ROS 2's wire names and types decodes `ros2 sim`'s
//! LaserScan and Odometry, and feeds `ros2 drive` its own scans, whose Twists it decodes.

mod ros2_common;

use std::process::Command;

use ros2_common::{Node, in_netns, rooms_run, skip};

/// The venv's Python (`HRLNAV_VENV`, default .venv) if it has `cyclonedds`.
fn python() -> Option<String> {
    let venv = std::env::var("HRLNAV_VENV").unwrap_or_else(|_| format!("{}/.venv", env!("CARGO_MANIFEST_DIR")));
    let py = format!("{venv}/bin/python");
    let ok = Command::new(&py).args(["-c", "import cyclonedds"]).output().is_ok_and(|o| o.status.success());
    ok.then_some(py)
}

#[test]
fn cyclone_dds_reads_and_drives_our_nodes() {
    let name = "cyclone_dds_reads_and_drives_our_nodes";
    let Some(py) = python() else {
        return skip(name, "no cyclonedds in the venv (scripts/python-env.sh installs it)");
    };
    if !in_netns(name) {
        return;
    }
    let run = rooms_run();
    let mut sim = Node::spawn(&["ros2", "sim", "--env", "rooms", "--seed", "3", "--config", &format!("{run}/config.toml")]);
    let mut drive = Node::spawn(&["ros2", "drive", "--run", &run, "--stop", "none", "--scan", "/py/scan", "--odom", "/py/odom", "--cmd-vel", "/py/cmd_vel"]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/ros2_cyclone.py");
    let out = Command::new(py).args([script, "8"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let seen: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!("cyclone saw {seen}");
    assert!(seen["scans"].as_u64().unwrap() >= 10, "LaserScans decoded: {seen}");
    assert_eq!(seen["scan_beams"], 360);
    assert_eq!(seen["scan_frame"], "base_link");
    assert!(seen["odoms"].as_u64().unwrap() >= 10, "Odometry decoded: {seen}");
    assert_eq!(seen["odom_frames"], "odom->base_link");
    assert!(seen["twists"].as_u64().unwrap() >= 10, "Twists answered to Cyclone's scans: {seen}\ndrive: {}", drive.stop());
    assert_eq!(seen["twists_finite"], true);
    assert!(seen["twist_max_v"].as_f64().unwrap() <= 0.5 && seen["twist_max_omega"].as_f64().unwrap() <= 1.5);
    assert!(seen["twist_max_v"].as_f64().unwrap() + seen["twist_max_omega"].as_f64().unwrap() > 0.0, "the driver commanded motion: {seen}");
    assert!(sim.alive() && drive.alive());
}
