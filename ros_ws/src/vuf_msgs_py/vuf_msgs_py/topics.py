"""Topic names, message types and QoS of the vuf-force graph (DESIGN §3): the one list.

Every node, the recorder, the core backend and the CLI read topic facts from here. Types are
ROS interface names (``pkg/msg/Type``); `message_class` imports the Python class lazily so
that this module imports without rclpy.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Dict, Tuple


@dataclass(frozen=True)
class QoSSpec:
    """A QoS profile as plain data (rclpy-free); `qos.to_rclpy` turns it into a QoSProfile."""

    depth: int = 10
    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"


RELIABLE = QoSSpec(depth=20000)  # a 40 s run at 500 Hz: a lagging recorder never loses a sample
# Reliable: the recorder must get every tick; best-effort readers (rclpy's TimeSource) still match.
CLOCK = QoSSpec(depth=20000)
LATCHED = QoSSpec(depth=1, durability="transient_local")


@dataclass(frozen=True)
class TopicSpec:
    name: str
    type: str  # pkg/msg/Type
    qos: QoSSpec
    publisher: str  # node that publishes it
    description: str
    # the time a bag logs the message at (vuf_msgs_py.log_time), the same in both backends:
    # "stamp": the builtin_interfaces/Time the message starts with (Header.stamp, Clock.clock);
    # "state_t": the labelled state's t; "run_start": 0, for what arm_sim publishes once
    # before its first step (latched: a recorder may get it at any later sim time);
    # "receipt": the recorder's clock when it arrives (unstamped messages)
    log_time: str = "stamp"


_TOPICS: Tuple[TopicSpec, ...] = (
    TopicSpec("/clock", "rosgraph_msgs/msg/Clock", CLOCK, "arm_sim", "simulation time"),
    TopicSpec("/joint_states", "sensor_msgs/msg/JointState", RELIABLE, "arm_sim",
              "joint position, velocity and applied effort"),
    TopicSpec("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", RELIABLE, "arm_sim",
              "MEASURED wrench (bias, drift, tool weight, noise, filter: vuf_arm_sim.sensor), base_link axes; "
              "force.x = f >= 0 while pressing"),
    TopicSpec("/contact/wrench", "geometry_msgs/msg/WrenchStamped", RELIABLE, "arm_sim",
              "TRUE contact wrench the tool applies to the surface (ground truth), base_link axes; "
              "force.x = f >= 0 while pressing"),
    TopicSpec("/ee_pose", "geometry_msgs/msg/PoseStamped", RELIABLE, "arm_sim",
              "ground-truth tool pose; the controller pairs it by stamp with the wrench (the sensor frame)"),
    TopicSpec("/environment/surface", "geometry_msgs/msg/PointStamped", RELIABLE, "arm_sim",
              "surface point x_e under the tool (ground truth)"),
    TopicSpec("/impedance/offset", "geometry_msgs/msg/Vector3Stamped", RELIABLE, "impedance_controller",
              "Cartesian offset of the commanded tool position"),
    TopicSpec("/impedance/state", "std_msgs/msg/Float64MultiArray", RELIABLE, "impedance_controller",
              "labelled controller state (vuf_msgs_py.state_layout)", log_time="state_t"),
    TopicSpec("/reference/pose", "geometry_msgs/msg/PoseStamped", RELIABLE, "ik_pid",
              "nominal reference x_r(t) before the offset"),
    TopicSpec("/joint_torque_cmd", "sensor_msgs/msg/JointState", RELIABLE, "ik_pid",
              "joint torques in the effort field, stamped with the state they answer"),
    TopicSpec("/robot_description", "std_msgs/msg/String", LATCHED, "arm_sim", "URDF", log_time="run_start"),
    TopicSpec("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE, "all",
              "watchdogs, faults, guard activity"),
)

TOPICS: Dict[str, TopicSpec] = {t.name: t for t in _TOPICS}

CLOCK_TOPIC = "/clock"
JOINT_STATES = "/joint_states"
WRENCH = "/ft_sensor/wrench"
CONTACT_WRENCH = "/contact/wrench"
EE_POSE = "/ee_pose"
SURFACE = "/environment/surface"
OFFSET = "/impedance/offset"
IMPEDANCE_STATE = "/impedance/state"
REFERENCE_POSE = "/reference/pose"
TORQUE_CMD = "/joint_torque_cmd"
ROBOT_DESCRIPTION = "/robot_description"
DIAGNOSTICS = "/diagnostics"

BASE_FRAME = "base_link"
TOOL_FRAME = "tool0"


def topic(name: str) -> TopicSpec:
    """The spec of a graph topic; KeyError names the known topics."""
    try:
        return TOPICS[name]
    except KeyError:
        raise KeyError(f"unknown topic {name!r}; graph topics are {sorted(TOPICS)}") from None


def message_class(type_name: str) -> type:
    """Import the Python class of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"bad message type {type_name!r}: expected 'pkg/msg/Type'")
    module = importlib.import_module(f"{parts[0]}.{parts[1]}")
    try:
        return getattr(module, parts[2])
    except AttributeError:
        raise ValueError(f"no message type {parts[2]!r} in {parts[0]}.{parts[1]}") from None
