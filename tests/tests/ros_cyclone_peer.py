#!/usr/bin/env python3
"""An independent DDS peer for the interop test: Eclipse Cyclone DDS (the `cyclonedds` PyPI
package) with ROS 2 naming (`rt/<ns>/<topic>`, `pkg::msg::dds_::Name_`), as rmw_cyclonedds
uses it. It publishes a grasp candidate (geometry_msgs/PoseStamped), rgf_msgs/Subgoal and
rgf_msgs/ObstacleArray (perception: one far sphere) messages, subscribes our JointState / PoseStamped / rgf_msgs/CollisionSpheres /
DiagnosticArray, and prints one JSON line with what it saw.

usage: ros_cyclone_peer.py NAMESPACE SECONDS [SUBGOAL_X,Y,Z [CANDIDATE_NAMESPACE]]
"""
import json
import os
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, int32, sequence, uint8, uint32, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


@dataclass
class CollisionSpheres(IdlStruct, typename="rgf_msgs::msg::dds_::CollisionSpheres_"):
    header: Header = field(default_factory=Header)
    robot: str = ""
    centers: sequence[Point] = field(default_factory=list)
    radii: sequence[float64] = field(default_factory=list)
    velocities: sequence[Vector3] = field(default_factory=list)


@dataclass
class Subgoal(IdlStruct, typename="rgf_msgs::msg::dds_::Subgoal_"):
    header: Header = field(default_factory=Header)
    seq: uint64 = 0
    valid_until: Time = field(default_factory=Time)
    pose: Pose = field(default_factory=Pose)
    orientation_constrained: bool = False
    joint_names: sequence[str] = field(default_factory=list)
    q_final: sequence[float64] = field(default_factory=list)
    touch_point: Point = field(default_factory=Point)
    touch_radius: float64 = 0.0


@dataclass
class Obstacle(IdlStruct, typename="rgf_msgs::msg::dds_::Obstacle_"):
    type: uint8 = 0
    pose: Pose = field(default_factory=Pose)
    half_extents: Vector3 = field(default_factory=Vector3)
    radius: float64 = 0.0
    point_b: Point = field(default_factory=Point)
    normal: Vector3 = field(default_factory=Vector3)
    offset: float64 = 0.0
    velocity: Vector3 = field(default_factory=Vector3)
    acceleration: Vector3 = field(default_factory=Vector3)


@dataclass
class ObstacleArray(IdlStruct, typename="rgf_msgs::msg::dds_::ObstacleArray_"):
    header: Header = field(default_factory=Header)
    obstacles: sequence[Obstacle] = field(default_factory=list)


def ros_time(offset_s=0.0):
    ns = time.time_ns() + int(offset_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def main():
    ns, seconds = sys.argv[1], float(sys.argv[2])
    goal = [float(v) for v in sys.argv[3].split(",")] if len(sys.argv) > 3 else None
    cand_ns = sys.argv[4] if len(sys.argv) > 4 else ns
    dp = DomainParticipant(int(__import__("os").environ.get("ROS_DOMAIN_ID", "0")))
    best_effort = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1))
    reliable = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(10))
    readers = {
        "joint_states": DataReader(dp, Topic(dp, f"rt/{ns}/joint_states", JointState), qos=best_effort),
        "ee_pose": DataReader(dp, Topic(dp, f"rt/{ns}/ee_pose", PoseStamped), qos=best_effort),
        "collision_spheres": DataReader(
            dp, Topic(dp, f"rt/{ns}/collision_spheres", CollisionSpheres), qos=best_effort
        ),
        "diagnostics": DataReader(dp, Topic(dp, f"rt/{ns}/diagnostics", DiagnosticArray), qos=reliable),
    }
    sub_w = DataWriter(dp, Topic(dp, f"rt/{ns}/subgoal", Subgoal), qos=reliable)
    # Perception for the controller (it holds without it): one sphere far from the robot.
    obs_w = DataWriter(dp, Topic(dp, f"rt/{ns}/obstacles", ObstacleArray), qos=best_effort)
    cand_w = DataWriter(
        dp,
        Topic(dp, f"rt/{cand_ns}/grasp_candidate", PoseStamped),
        qos=Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(1)),
    )
    seen = {k: 0 for k in readers}
    first = {}
    last = {}
    t0 = time.time()
    seq = time.time_ns() // 1000
    next_pub = t0
    sent = 0
    while time.time() - t0 < seconds:
        for k, r in readers.items():
            for s in r.take(N=100):
                if not hasattr(s, "header"):
                    continue  # an InvalidSample (the writer went away)
                seen[k] += 1
                first.setdefault(k, round(time.time() - t0, 3))
                last[k] = s
        if goal and time.time() >= next_pub:
            if os.environ.get("PEER_CANDIDATE_ONLY"):
                cand_w.write(PoseStamped(header=Header(stamp=ros_time(), frame_id="world"), pose=Pose(position=Point(*goal), orientation=Quaternion(0.0, 0.7071067811865476, 0.0, 0.7071067811865476))))
                next_pub += 0.5
                continue
            seq += 1
            obs_w.write(
                ObstacleArray(
                    header=Header(stamp=ros_time(), frame_id="world"),
                    obstacles=[
                        Obstacle(
                            type=0,
                            pose=Pose(position=Point(5.0, 5.0, 0.5), orientation=Quaternion(0.0, 0.0, 0.0, 1.0)),
                            radius=0.2,
                        )
                    ],
                )
            )
            sub_w.write(
                Subgoal(
                    header=Header(stamp=ros_time(), frame_id="world"),
                    seq=seq,
                    valid_until=ros_time(0.5),
                    pose=Pose(position=Point(*goal)),
                    orientation_constrained=False,
                )
            )
            cand_w.write(
                PoseStamped(
                    header=Header(stamp=ros_time(), frame_id="world"),
                    pose=Pose(position=Point(*goal), orientation=Quaternion(0.0, 0.7071, 0.0, 0.7071)),
                )
            )
            sent += 1
            next_pub += 0.1
        time.sleep(0.005)
    out = {"seen": seen, "first_s": first, "subgoals_sent": sent}
    if "joint_states" in last:
        js = last["joint_states"]
        out["joint_names"] = list(js.name)
        out["joint_positions"] = list(js.position)
    if "ee_pose" in last:
        p = last["ee_pose"].pose.position
        out["ee_pose"] = [p.x, p.y, p.z]
        out["ee_frame"] = last["ee_pose"].header.frame_id
    if "collision_spheres" in last:
        out["spheres"] = len(last["collision_spheres"].centers)
        out["spheres_robot"] = last["collision_spheres"].robot
    if "diagnostics" in last:
        st = last["diagnostics"].status[0]
        out["diag_name"] = st.name
        out["diag_values"] = {kv.key: kv.value for kv in st.values}
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
