"""Build and read the graph's messages from plain numbers, as rosidl message objects.

The per-step traffic of the graph does not go through these objects: the nodes and the core
backend publish and record the CDR bytes of `vuf_msgs_py.cdr`, which rclpy decodes to the
same fields and values (tests/vuf_msgs_py/test_cdr.py). These builders serve whatever needs a
message object: diagnostics, the bag player's /clock, and tests that drive a node with
ordinary rclpy messages (this module imports the message packages, not rclpy).
Sim time is an integer count of nanoseconds: step k of a run with period dt is stamped ``k * dt_ns``; seconds are derived from it in one place
(`seconds`), never accumulated as floats.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence, Tuple

import numpy as np

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (Point, PointStamped, Pose, PoseStamped, Quaternion, Vector3, Vector3Stamped,
                               Wrench, WrenchStamped)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from .topics import BASE_FRAME

NS_PER_S = 1_000_000_000


def dt_ns(dt: float) -> int:
    """The control period in integer nanoseconds; ValueError unless dt is a whole number of ns."""
    ns = int(round(dt * NS_PER_S))
    if ns <= 0 or abs(ns - dt * NS_PER_S) > 1e-3:
        raise ValueError(f"dt = {dt!r} s must be a positive whole number of nanoseconds")
    return ns


def seconds(t_ns: int) -> float:
    return t_ns / NS_PER_S


def to_stamp(t_ns: int):

    return Time(sec=int(t_ns // NS_PER_S), nanosec=int(t_ns % NS_PER_S))


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def header(t_ns: int, frame_id: str = BASE_FRAME):

    return Header(stamp=to_stamp(t_ns), frame_id=frame_id)


def clock(t_ns: int):

    return Clock(clock=to_stamp(t_ns))


def joint_state(t_ns: int, names: Sequence[str], position: Sequence[float] = (),
                velocity: Sequence[float] = (), effort: Sequence[float] = ()):

    return JointState(header=header(t_ns, ""), name=list(names), position=[float(v) for v in position],
                      velocity=[float(v) for v in velocity], effort=[float(v) for v in effort])


def wrench(t_ns: int, force: Sequence[float], torque: Sequence[float] = (0.0, 0.0, 0.0)):

    return WrenchStamped(header=header(t_ns), wrench=Wrench(
        force=Vector3(x=float(force[0]), y=float(force[1]), z=float(force[2])),
        torque=Vector3(x=float(torque[0]), y=float(torque[1]), z=float(torque[2]))))


def quaternion_from_matrix(r) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (3, 3) (Shepperd's method, w >= 0: `quaternion.from_matrix`)."""
    from .quaternion import from_matrix  # numba is loaded by the callers that convert, not by every reader
    return from_matrix(np.asarray(r, dtype=float).reshape(3, 3))


def matrix_from_quaternion(q: Sequence[float]) -> "list":
    """The rotation matrix (3 rows) of a quaternion (x, y, z, w), normalised first (a message's
    quaternion is unit only to its float precision); ValueError for a zero or non-finite one."""
    from .quaternion import to_matrix
    x, y, z, w = (float(v) for v in q)
    out = np.empty((3, 3))
    if not to_matrix(x, y, z, w, out):
        raise ValueError(f"quaternion {list(q)} has no rotation (norm {math.sqrt(x * x + y * y + z * z + w * w)!r})")
    return out.tolist()


def load_kernels() -> None:
    """Load the quaternion kernels now (a few ms each from numba's cache; the compile after
    install), for a matrix of either kind a node converts (its own, and a read-only constant such
    as the reference rotation): a node calls it before it advertises, not in its first period."""
    from .quaternion import from_matrix, to_matrix
    eye = np.eye(3)
    from_matrix(eye)
    eye.flags.writeable = False
    from_matrix(eye)
    to_matrix(0.0, 0.0, 0.0, 1.0, np.empty((3, 3)))


def pose(t_ns: int, position: Sequence[float], rotation) -> object:

    x, y, z, w = quaternion_from_matrix(rotation)
    return PoseStamped(header=header(t_ns), pose=Pose(
        position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
        orientation=Quaternion(x=x, y=y, z=z, w=w)))


def point(t_ns: int, p: Sequence[float]):

    return PointStamped(header=header(t_ns), point=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))


def vector3(t_ns: int, v: Sequence[float]):

    return Vector3Stamped(header=header(t_ns), vector=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])))


def diagnostic_array(t_ns: int, statuses: Sequence[Tuple[str, int, str, Mapping[str, object]]]):
    """DiagnosticArray from (name, level, message, key-values) tuples; level 0 OK, 1 WARN,
    2 ERROR, 3 STALE (diagnostic_msgs/DiagnosticStatus)."""

    out = DiagnosticArray(header=header(t_ns, ""))
    for name, level, message, values in statuses:
        out.status.append(DiagnosticStatus(
            level=bytes([level]), name=name, message=message, hardware_id="vuf-force",
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
    return out


def all_finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)
