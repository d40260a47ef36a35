//! Geodesic shortest paths: 8-connected Dijkstra on a 5 cm raster with walls inflated by the
//! robot's radius matches hand-computed distances, and the path it found (for figures) runs
//! from the start to the reach radius, clear of the walls, as long as that distance.

mod common;

use common::box_world;
use glam::Vec2;
use hrlnav::world::geodesic::{self, CELL};
use hrlnav::world::geometry::Rect;

#[test]
fn open_room_gives_the_straight_line_to_the_reach_radius() {
    let w = box_world(6.0, 3.0, &[], Vec2::new(1.0, 1.5), Vec2::new(5.0, 1.5));
    let l = geodesic::shortest_path(&w, 0.2, 0.5).unwrap();
    assert!((l - 3.5).abs() < 2.0 * CELL, "l = {l}");
    // Diagonal: 8-connected paths overestimate Euclidean distance by at most 8.2%.
    let w = box_world(6.0, 6.0, &[], Vec2::new(1.0, 1.0), Vec2::new(5.0, 5.0));
    let euclid = 4.0 * std::f32::consts::SQRT_2 - 0.5;
    let l = geodesic::shortest_path(&w, 0.2, 0.5).unwrap();
    assert!(l >= euclid - 2.0 * CELL && l <= euclid * 1.083 + 2.0 * CELL, "l = {l}, euclid {euclid}");
}

#[test]
fn a_wall_forces_the_detour_around_its_inflated_end() {
    // A wall from the bottom up to y = 2 between start and target: go over its end.
    let wall = Rect::new(Vec2::new(2.95, 0.0), Vec2::new(3.05, 2.0));
    let (s, t) = (Vec2::new(1.5, 0.5), Vec2::new(4.5, 0.5));
    let w = box_world(6.0, 3.0, &[wall], s, t);
    let corner = Vec2::new(3.0, 2.0 + 0.2 + 0.05);
    let lower = s.distance(corner) + corner.distance(t) - 0.5;
    let l = geodesic::shortest_path(&w, 0.2, 0.5).unwrap();
    assert!(l >= lower - 3.0 * CELL && l <= lower * 1.083 + 3.0 * CELL, "l = {l}, lower bound {lower}");
}

#[test]
fn a_gap_narrower_than_the_robot_is_closed() {
    // A full-height wall with a 0.35 m gap: the 0.4 m robot cannot pass.
    let lower = Rect::new(Vec2::new(2.95, 0.0), Vec2::new(3.05, 1.3));
    let upper = Rect::new(Vec2::new(2.95, 1.65), Vec2::new(3.05, 3.0));
    let w = box_world(6.0, 3.0, &[lower, upper], Vec2::new(1.0, 1.5), Vec2::new(5.0, 1.5));
    assert_eq!(geodesic::shortest_path(&w, 0.2, 0.5), None);
    // A 0.6 m gap lets it through.
    let upper = Rect::new(Vec2::new(2.95, 1.9), Vec2::new(3.05, 3.0));
    let w = box_world(6.0, 3.0, &[lower, upper], Vec2::new(1.0, 1.5), Vec2::new(5.0, 1.5));
    assert!(geodesic::shortest_path(&w, 0.2, 0.5).is_some());
}

#[test]
fn the_path_runs_from_the_start_around_the_wall_to_the_reach_radius() {
    let wall = Rect::new(Vec2::new(2.95, 0.0), Vec2::new(3.05, 2.0));
    let (s, t, radius, reach) = (Vec2::new(1.5, 0.5), Vec2::new(4.5, 0.5), 0.2, 0.5);
    let w = box_world(6.0, 3.0, &[wall], s, t);
    let points = geodesic::shortest_path_points(&w, radius, reach).unwrap();
    assert_eq!(points[0], s, "it starts where the robot does");
    let end = *points.last().unwrap();
    assert!(end.distance(t) <= reach, "it ends within reach of the target: {end} is {} m away", end.distance(t));
    assert!(end.distance(t) > reach - 2.0 * CELL, "and no further in than the reach radius: {}", end.distance(t));
    let length: f32 = points.windows(2).map(|p| p[0].distance(p[1])).sum();
    let l = geodesic::shortest_path(&w, radius, reach).unwrap();
    assert!((length - l).abs() <= CELL, "its length {length} is SPL's l = {l}");
    assert!(points.windows(2).skip(1).all(|p| p[0].distance(p[1]) <= CELL * 1.5), "one cell per step");
    assert!(points.iter().all(|&p| w.walls.iter().all(|r| r.distance(p) >= radius - 0.01)), "clear of every wall by the robot's radius");
    assert!(points.iter().any(|p| p.y > 2.0 + radius), "over the wall's inflated end");
    // No path where no collision-free path exists.
    let lower = Rect::new(Vec2::new(2.95, 0.0), Vec2::new(3.05, 1.3));
    let upper = Rect::new(Vec2::new(2.95, 1.65), Vec2::new(3.05, 3.0));
    let closed = box_world(6.0, 3.0, &[lower, upper], Vec2::new(1.0, 1.5), Vec2::new(5.0, 1.5));
    assert_eq!(geodesic::shortest_path_points(&closed, radius, reach), None);
}
