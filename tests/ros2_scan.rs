//! Any LaserScan onto the trained lidar: the same scan passes unchanged, REP 117's special
//! values are no return, a denser or reversed lidar keeps the nearest return per trained beam,
//! the target is the intense return, and bad scans are clear errors.

use hrlnav::config::Config;
use hrlnav::ros2::msg::{Header, LaserScan, Time};
use hrlnav::ros2::scan::{ScanAdapter, ScanError};
use hrlnav::sim::sensor::{HitClass, LidarSpec};

fn trained() -> LidarSpec {
    LidarSpec::from_config(&Config::load(None).unwrap().lidar).unwrap()
}

fn scan(angle_min: f32, inc: f32, ranges: Vec<f32>) -> LaserScan {
    let n = ranges.len();
    LaserScan {
        header: Header::new(Time::default(), "base_link"),
        angle_min,
        angle_max: angle_min + inc * (n as f32 - 1.0),
        angle_increment: inc,
        range_min: 0.05,
        range_max: 10.0,
        intensities: vec![0.0; n],
        ranges,
        ..Default::default()
    }
}

fn adapt(a: &ScanAdapter, s: &LaserScan) -> Result<(Vec<f32>, Vec<u32>), ScanError> {
    let (mut r, mut h) = (vec![0.0; a.beams()], vec![0; a.beams()]);
    a.adapt(s, &mut r, &mut h).map(|()| (r, h))
}

#[test]
fn the_trained_lidar_passes_unchanged() {
    let t = trained();
    let a = ScanAdapter::new(t.clone(), 0.5);
    let ranges: Vec<f32> = (0..t.beams).map(|k| 0.3 + (k % 37) as f32 * 0.2).collect();
    let mut s = scan(t.angle_min, t.angle_increment, ranges.clone());
    s.intensities[7] = 1.0;
    let (r, h) = adapt(&a, &s).unwrap();
    assert_eq!(r, ranges);
    assert!(h.iter().enumerate().all(|(k, &c)| c == if k == 7 { HitClass::Target as u32 } else { HitClass::Wall as u32 }));
}

#[test]
fn special_values_are_no_return() {
    let t = trained();
    let a = ScanAdapter::new(t.clone(), 0.5);
    let mut ranges = vec![2.0; t.beams as usize];
    (ranges[0], ranges[1], ranges[2], ranges[3], ranges[4]) = (f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.01, 11.0);
    let (r, h) = adapt(&a, &scan(t.angle_min, t.angle_increment, ranges)).unwrap();
    for k in 0..5 {
        assert_eq!((r[k], h[k]), (t.range_max, HitClass::None as u32), "beam {k}");
    }
    assert_eq!((r[5], h[5]), (2.0, HitClass::Wall as u32));
}

#[test]
fn a_denser_reversed_lidar_keeps_the_nearest_return() {
    let t = trained();
    let a = ScanAdapter::new(t.clone(), 0.5);
    // 1440 beams clockwise from +π: four per trained beam.
    let inc = std::f32::consts::TAU / 1440.0;
    let mut ranges = vec![3.0; 1440];
    // The trained beam pointing straight ahead (+x, index 180) sees one close leg.
    let ahead = ((std::f32::consts::PI - 0.0) / inc).round() as usize;
    ranges[ahead + 1] = 0.7;
    let mut s = scan(std::f32::consts::PI, -inc, ranges);
    s.intensities[ahead + 1] = 0.9;
    let (r, h) = adapt(&a, &s).unwrap();
    assert_eq!((r[180], h[180]), (0.7, HitClass::Target as u32));
    assert_eq!(r.iter().filter(|&&x| x == 3.0).count(), t.beams as usize - 1);
}

#[test]
fn a_narrow_field_of_view_names_both() {
    let a = ScanAdapter::new(trained(), 0.5);
    let inc = 270f32.to_radians() / 1080.0;
    let err = adapt(&a, &scan(-135f32.to_radians(), inc, vec![2.0; 1081])).unwrap_err();
    assert!(matches!(err, ScanError::FieldOfView { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("1081 beams") && text.contains("360 beams"), "{text}");
}

#[test]
fn malformed_scans_are_errors() {
    let t = trained();
    let a = ScanAdapter::new(t.clone(), 0.5);
    let mut s = scan(t.angle_min, t.angle_increment, vec![2.0; 360]);
    s.intensities.pop();
    assert!(matches!(adapt(&a, &s), Err(ScanError::Malformed(m)) if m.contains("359 intensities for 360 ranges")));
    assert!(matches!(adapt(&a, &scan(t.angle_min, t.angle_increment, vec![])), Err(ScanError::Malformed(_))));
    assert!(matches!(adapt(&a, &scan(t.angle_min, 0.0, vec![2.0; 360])), Err(ScanError::Malformed(_))));
    assert!(matches!(adapt(&a, &scan(f32::NAN, t.angle_increment, vec![2.0; 360])), Err(ScanError::Malformed(_))));
}
