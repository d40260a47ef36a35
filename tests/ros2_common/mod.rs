//! Helpers of the ROS 2 tests: a private network namespace per test, the nodes as child
//! processes, and a synthetic robot.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use hrlnav::ros2::msg::{Header, LaserScan, Odometry, PoseWithCovariance, Quaternion, Time, Twist, TwistWithCovariance};

/// Set inside the namespace that [`in_netns`] made.
const INSIDE: &str = "HRLNAV_IN_NETNS";

/// Where skipped ROS 2 tests are listed, one line each, for counting after a run.
pub const NETNS_SKIPS: &str = concat!(env!("CARGO_TARGET_TMPDIR"), "/netns-skipped.txt");

/// Runs test `name` (this test binary's test of that name) again inside a fresh network
/// namespace with multicast on loopback, so DDS discovery sees only this test's nodes; true
/// where the caller is that run and should do the work. A host that cannot make one (not root,
/// no `unshare`) skips the test loudly: a `ros2 test skipped:` line on the terminal and in
/// [`NETNS_SKIPS`]; with `HRLNAV_REQUIRE_NETNS=1` (as in CI) the test fails instead.
pub fn in_netns(name: &str) -> bool {
    if std::env::var(INSIDE).as_deref() == Ok("1") {
        return true;
    }
    let setup = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\"";
    let exe = std::env::current_exe().expect("the test binary's path");
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", setup, "sh"])
        .arg(&exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .output();
    match out {
        Ok(o) if o.status.success() && String::from_utf8_lossy(&o.stdout).contains("1 passed") => {
            eprint!("{}", String::from_utf8_lossy(&o.stderr));
        }
        Ok(o) if String::from_utf8_lossy(&o.stdout).contains("running 1 test") => {
            panic!("{name} failed in its network namespace:\n{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
        }
        other => {
            let why = match other {
                Ok(o) => String::from_utf8_lossy(&o.stderr).trim().replace('\n', " "),
                Err(e) => e.to_string(),
            };
            skip(name, &format!("no private network namespace (unshare -n needs root): {why}"));
        }
    }
    false
}

/// Says loudly that `name` checked nothing, or fails under `HRLNAV_REQUIRE_NETNS=1`.
pub fn skip(name: &str, why: &str) {
    if std::env::var("HRLNAV_REQUIRE_NETNS").as_deref() == Ok("1") {
        panic!("{name}: HRLNAV_REQUIRE_NETNS=1 but {why}");
    }
    use std::io::Write;
    let line = format!("ros2 test skipped: {name}: {why}\n");
    let _ = std::io::stderr().write_all(line.as_bytes());
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(NETNS_SKIPS).expect("the target's tmp folder is writable");
    f.write_all(line.as_bytes()).expect("the skip is recorded");
}

/// A child process whose stdout lines arrive on a channel and whose stderr is kept; killed
/// when dropped.
pub struct Node {
    pub child: Child,
    pub lines: mpsc::Receiver<String>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

impl Node {
    pub fn spawn(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hrlnav"))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("hrlnav runs");
        let (tx, lines) = mpsc::channel();
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || BufReader::new(stdout).lines().map_while(Result::ok).for_each(|l| drop(tx.send(l))));
        let mut stderr = child.stderr.take().unwrap();
        let stderr = Some(std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        }));
        Self { child, lines, stderr }
    }

    /// The next stdout line within `timeout`.
    pub fn line(&self, timeout: Duration) -> Option<String> {
        self.lines.recv_timeout(timeout).ok()
    }

    pub fn alive(&mut self) -> bool {
        self.child.try_wait().expect("the child can be polled").is_none()
    }

    /// Kills it and returns what it wrote on stderr.
    pub fn stop(&mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.stderr.take().map(|h| h.join().unwrap_or_default()).unwrap_or_default()
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The committed rooms hierarchy.
pub fn rooms_run() -> String {
    format!("{}/results/hrl/rooms", env!("CARGO_MANIFEST_DIR"))
}

/// What a 360-beam full-circle lidar at the centre of a closed `side × side` square room sees,
/// with the pole's returns (intensity 1) on beams `target`.
pub fn box_scan(side: f32, stamp: Time, target: std::ops::Range<usize>) -> LaserScan {
    let n = 360;
    let inc = std::f32::consts::TAU / n as f32;
    let angle_min = -std::f32::consts::PI;
    let half = side / 2.0;
    let ranges = (0..n)
        .map(|k| {
            let (s, c) = (angle_min + k as f32 * inc).sin_cos();
            (half / c.abs().max(1e-6)).min(half / s.abs().max(1e-6))
        })
        .collect();
    let intensities = (0..n).map(|k| if target.contains(&k) { 1.0 } else { 0.0 }).collect();
    LaserScan {
        header: Header::new(stamp, "base_link"),
        angle_min,
        angle_max: angle_min + (n - 1) as f32 * inc,
        angle_increment: inc,
        time_increment: 0.0,
        scan_time: 0.2,
        range_min: 0.05,
        range_max: 10.0,
        ranges,
        intensities,
    }
}

/// A robot standing still at the odom origin.
pub fn still_odom(stamp: Time) -> Odometry {
    Odometry {
        header: Header::new(stamp, "odom"),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance { pose: hrlnav::ros2::msg::Pose { orientation: Quaternion::default(), ..Default::default() }, covariance: [0.0; 36] },
        twist: TwistWithCovariance { twist: Twist::default(), covariance: [0.0; 36] },
    }
}
