//! `hrlnav ros2 drive` never drives blind: when its robot falls silent or sends malformed
//! messages it publishes zero Twists at the control rate, says why once, stays alive, and
//! resumes on good input.

mod ros2_common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use hrlnav::ros2::msg::{LaserScan, Odometry, Time, Twist};
use hrlnav::ros2::{node, publisher, reliable_qos, sensor_qos, subscription, take_all};
use ros2_common::{Node, box_scan, in_netns, rooms_run, still_odom};

/// Every Twist on /cmd_vel with the instant it arrived, from a thread of its own.
fn listen() -> mpsc::Receiver<(Instant, Twist)> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let (_context, mut node) = node("test_listener").unwrap();
        let sub = subscription::<Twist>(&mut node, "/cmd_vel", reliable_qos(10)).unwrap();
        loop {
            for t in take_all(&sub).into_iter().flatten() {
                if tx.send((Instant::now(), t)).is_err() {
                    return;
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    rx
}

fn drain(rx: &mpsc::Receiver<(Instant, Twist)>) -> Vec<(Instant, Twist)> {
    rx.try_iter().collect()
}

/// What a phase makes of a good scan and odometry before sending them.
type Spoil = dyn Fn(LaserScan, Odometry) -> (LaserScan, Odometry);

fn is_zero(t: &Twist) -> bool {
    *t == Twist::default()
}

#[test]
fn killing_the_robot_gets_zero_twists_within_half_a_second() {
    if !in_netns("killing_the_robot_gets_zero_twists_within_half_a_second") {
        return;
    }
    let rx = listen();
    let run = rooms_run();
    let mut drive = Node::spawn(&["ros2", "drive", "--run", &run, "--stop", "none"]);
    let mut sim = Node::spawn(&["ros2", "sim", "--env", "rooms", "--seed", "7", "--config", &format!("{run}/config.toml")]);
    let t0 = Instant::now();
    while drain(&rx).iter().all(|(_, t)| is_zero(t)) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no command from the driver: {}", drive.stop());
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_secs(1));
    drain(&rx);
    let killed = Instant::now();
    sim.stop();
    std::thread::sleep(Duration::from_millis(2000));
    let after = drain(&rx);
    let first_zero = after.iter().find(|(_, t)| is_zero(t)).map(|(at, _)| at.duration_since(killed)).expect("zero twists after the kill");
    let last_moving = after.iter().filter(|(_, t)| !is_zero(t)).map(|(at, _)| at.duration_since(killed)).max();
    let zeros = after.iter().filter(|(at, t)| is_zero(t) && at.duration_since(killed) > Duration::from_millis(600)).count();
    eprintln!("first zero twist {first_zero:?} after the kill; last moving {last_moving:?}; {zeros} zeros in the next 1.4 s");
    assert!(first_zero <= Duration::from_millis(550), "first zero twist {first_zero:?} after the robot went silent");
    assert!(last_moving.is_none_or(|t| t < first_zero), "no moving command after the first zero");
    assert!((5..=9).contains(&zeros), "zero twists at the control rate (5 Hz): {zeros} in 1.4 s");
    assert!(drive.alive(), "the driver is still alive");
    let log = drive.stop();
    assert!(log.contains("stopping: /scan silent for more than 0.5 s"), "{log}");
}

#[test]
fn malformed_input_stops_the_robot_until_good_input_returns() {
    if !in_netns("malformed_input_stops_the_robot_until_good_input_returns") {
        return;
    }
    let rx = listen();
    let (_context, mut robot) = node("test_robot").unwrap();
    let scan_pub = publisher::<LaserScan>(&mut robot, "/scan", sensor_qos()).unwrap();
    let odom_pub = publisher::<Odometry>(&mut robot, "/odom", reliable_qos(10)).unwrap();
    let mut drive = Node::spawn(&["ros2", "drive", "--run", &rooms_run(), "--stop", "none"]);
    let mut step = 0u64;
    // Publishes at 5 Hz for `seconds` what `make` makes of a good scan and odometry.
    let mut phase = |seconds: f64, make: &Spoil| -> Vec<(Instant, Twist)> {
        drain(&rx);
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < seconds {
            let stamp = Time::from_secs_f64(100.0 + step as f64 * 0.2);
            let (scan, odom) = make(box_scan(4.0, stamp, 178..183), still_odom(stamp));
            odom_pub.publish(odom).unwrap();
            scan_pub.publish(scan).unwrap();
            step += 1;
            std::thread::sleep(Duration::from_millis(200));
        }
        drain(&rx).into_iter().filter(|(at, _)| at.duration_since(start) > Duration::from_millis(700)).collect()
    };
    let good = |s, o| (s, o);
    let t0 = Instant::now();
    while phase(1.0, &good).iter().all(|(_, t)| is_zero(t)) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no command from the driver: {}", drive.stop());
    }
    let bad: [(&str, &Spoil); 4] = [
        ("intensities of another length", &|mut s: LaserScan, o| {
            s.intensities.pop();
            (s, o)
        }),
        ("empty scan", &|mut s: LaserScan, o| {
            s.ranges.clear();
            s.intensities.clear();
            (s, o)
        }),
        ("non-finite odometry", &|s, mut o: Odometry| {
            o.pose.pose.position.x = f64::NAN;
            (s, o)
        }),
        ("zero quaternion", &|s, mut o: Odometry| {
            o.pose.pose.orientation.w = 0.0;
            (s, o)
        }),
    ];
    for (what, make) in bad {
        let during = phase(2.0, make);
        eprintln!("{what}: {} twists after the first 0.7 s, all zero: {}", during.len(), during.iter().all(|(_, t)| is_zero(t)));
        assert!(during.len() >= 4 && during.iter().all(|(_, t)| is_zero(t)), "{what}: zero twists at the control rate, got {during:?}");
        let resumed = phase(1.5, &good);
        assert!(resumed.iter().any(|(_, t)| !is_zero(t)), "{what}: commands resume on good input");
        assert!(drive.alive(), "{what}: the driver is still alive");
    }
    let log = drive.stop();
    for reason in ["359 intensities for 360 ranges", "malformed scan: no ranges", "non-finite pose or twist", "zero orientation quaternion"] {
        assert_eq!(log.matches(reason).count(), 1, "one line saying '{reason}':\n{log}");
    }
}
