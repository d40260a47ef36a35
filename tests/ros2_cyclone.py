"""Eclipse Cyclone DDS (the DDS under rmw_cyclonedds_cpp) on ROS 2's wire names and types against
hrlnav's nodes: decodes `ros2 sim`'s /scan and /odom, feeds `ros2 drive` its own scans and
odometry on /py/scan and /py/odom, and decodes the Twists it answers with on /py/cmd_vel.
Prints one JSON line of what it saw; run by tests/ros2_cyclone.rs."""

import json
import math
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


SENSOR = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
RELIABLE = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(10))


def box_scan(stamp, side=4.0):
    """A 360-beam lidar at the centre of a closed square room, the pole's returns ahead."""
    n, half = 360, side / 2
    inc = 2 * math.pi / n
    ranges, intensities = [], []
    for k in range(n):
        a = -math.pi + k * inc
        ranges.append(min(half / max(abs(math.cos(a)), 1e-6), half / max(abs(math.sin(a)), 1e-6)))
        intensities.append(1.0 if 178 <= k <= 182 else 0.0)
    return LaserScan(Header(stamp, "base_link"), -math.pi, -math.pi + (n - 1) * inc, inc, 0.0, 0.2, 0.05, 10.0, ranges, intensities)


def still_odom(stamp):
    zero = Vector3(0.0, 0.0, 0.0)
    pose = PoseWithCovariance(Pose(Point(0.0, 0.0, 0.0), Quaternion(0.0, 0.0, 0.0, 1.0)), [0.0] * 36)
    return Odometry(Header(stamp, "odom"), "base_link", pose, TwistWithCovariance(Twist(zero, zero), [0.0] * 36))


def main(seconds):
    dp = DomainParticipant(0)
    scan_in = DataReader(dp, Topic(dp, "rt/scan", LaserScan), qos=SENSOR)
    odom_in = DataReader(dp, Topic(dp, "rt/odom", Odometry), qos=SENSOR)
    cmd_in = DataReader(dp, Topic(dp, "rt/py/cmd_vel", Twist), qos=RELIABLE)
    scan_out = DataWriter(dp, Topic(dp, "rt/py/scan", LaserScan), qos=SENSOR)
    odom_out = DataWriter(dp, Topic(dp, "rt/py/odom", Odometry), qos=RELIABLE)
    seen = {"scans": 0, "scan_beams": 0, "target_returns": 0, "scan_frame": "", "odoms": 0, "odom_frames": "", "twists": 0, "twist_max_v": 0.0,
            "twist_max_omega": 0.0, "twists_finite": True}
    start, step = time.monotonic(), 0
    while time.monotonic() - start < seconds:
        stamp = Time(1000 + step // 5, (step % 5) * 200_000_000)
        odom_out.write(still_odom(stamp))
        scan_out.write(box_scan(stamp))
        step += 1
        deadline = start + step * 0.2
        while time.monotonic() < deadline:
            for s in scan_in.take(N=10):
                seen["scans"] += 1
                seen["scan_beams"] = len(s.ranges)
                seen["target_returns"] = max(seen["target_returns"], sum(1 for i in s.intensities if i == 1.0))
                seen["scan_frame"] = s.header.frame_id
            for o in odom_in.take(N=10):
                seen["odoms"] += 1
                seen["odom_frames"] = f"{o.header.frame_id}->{o.child_frame_id}"
            for t in cmd_in.take(N=10):
                seen["twists"] += 1
                seen["twists_finite"] &= all(math.isfinite(v) for v in (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z))
                seen["twist_max_v"] = max(seen["twist_max_v"], abs(t.linear.x))
                seen["twist_max_omega"] = max(seen["twist_max_omega"], abs(t.angular.z))
            time.sleep(0.01)
    print(json.dumps(seen), flush=True)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 6.0)
