"""Universal Robots UR5e from its published parameters: `plant.arm: ur5e`.

Source of the numbers: Universal Robots, "DH Parameters for calculations of kinematics and
dynamics" (https://www.universal-robots.com/articles/ur/application-installation/
dh-parameters-for-calculations-of-kinematics-and-dynamics/), UR5e table: standard DH
(UR's "a" is Wikipedia's "r")

    joint   a [m]     d [m]    alpha [rad]   link mass [kg]   centre of mass [m] (DH frame i)
    1       0         0.1625   pi/2          3.761            [0, -0.02561, 0.00193]
    2      -0.425     0        0             8.058            [0.2125, 0, 0.11336]
    3      -0.3922    0        0             2.846            [0.15, 0.0, 0.0265]
    4       0         0.1333   pi/2          1.37             [0, -0.0018, 0.01634]
    5       0         0.0997  -pi/2          1.3              [0, 0.0018, 0.01634]
    6       0         0.0996   0             0.365            [0, 0, -0.001159]

and from the UR5e technical specification: working range +/-360 deg on every joint, maximum
speed 180 deg/s on every joint; the effort limits 150, 150, 150, 28, 28, 28 N*m are the joint
sizes' rated torques (UR's size-3 and size-1 joints, as in Universal Robots' ROS description).

Frames: the DH frame i is DH frame i-1 times Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i). URDF can only
rotate a child about its joint after the joint's fixed origin, so our link i frame is DH frame
i-1 times Rz(q_i) (at joint i, z along its axis) and joint i+1 sits in it at Tz(d_i) Tx(a_i)
Rx(alpha_i): xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0). UR gives each centre of mass in DH frame
i, so in link i it is (a_i, 0, d_i) + Rx(alpha_i) c_i. tool0 is the flange, DH frame 6.

Inertias: UR publishes none for the UR5e ("the inertia matrix values for UR3e and UR5e are
negligible", same page); the dynamics need positive-definite ones, so each link is a uniform
solid cylinder of its mass (ours: radius and length below, principal axes the DH frame i axes,
the long axis along the link). The wrist (j4, j5, j6) is not spherical (d5, d6 offsets): the
controller's IK is damped least squares.

Start pose: the task of DESIGN §4 (tool 5 mm short of x_e = 0.4 m, y from -0.25 m to 0.25 m
at z = 0.10 m, pointing down) lies in the UR5e's workspace as it is; `START.seed` is the
usual UR working configuration over a table (shoulder left, elbow up, wrist down).
"""
from __future__ import annotations

import math
from typing import Tuple

from .model import Arm, Body, Friction, Joint, StartPose, cylinder_moments

NAME = "ur5e"
SOURCE = ("Universal Robots, DH Parameters for calculations of kinematics and dynamics (UR5e); "
          "UR5e technical specifications")

DH_A: Tuple[float, ...] = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)  # m
DH_D: Tuple[float, ...] = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)  # m
DH_ALPHA: Tuple[float, ...] = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)  # rad
MASSES: Tuple[float, ...] = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)  # kg
COM_DH: Tuple[Tuple[float, float, float], ...] = (  # m, in DH frame i
    (0.0, -0.02561, 0.00193), (0.2125, 0.0, 0.11336), (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634), (0.0, 0.0018, 0.01634), (0.0, 0.0, -0.001159))
EFFORT: Tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)  # N*m
VELOCITY = math.pi  # rad/s: 180 deg/s on every joint
RANGE = 2.0 * math.pi  # rad: +/-360 deg on every joint

# Our cylinders (radius, length, long axis in DH frame i: "x" or "y"): the shoulder and wrist
# bodies are housings around the next joint's axis (DH frame y for alpha = +/-pi/2), the upper
# arm and forearm tubes along DH frame x.
_CYLINDERS = ((0.06, 0.15, "y"), (0.06, 0.425, "x"), (0.04, 0.3922, "x"),
              (0.045, 0.12, "y"), (0.045, 0.12, "y"), (0.045, 0.05, "z"))
# rpy of a cylinder's frame (z = long axis) relative to the DH frame
_AXIS_RPY = {"x": (0.0, math.pi / 2, 0.0), "y": (-math.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}

START = StartPose(seed=(-0.275, -1.991, -2.259, -0.463, 1.571, -1.846),
                  note="the task of DESIGN §4 as it is, shoulder left, elbow up, wrist down")


def _rx(alpha: float, v: Tuple[float, float, float]) -> Tuple[float, float, float]:
    c, s = math.cos(alpha), math.sin(alpha)
    return (v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


def _compose_rx(alpha: float, rpy: Tuple[float, float, float]) -> Tuple[float, float, float]:
    """URDF rpy of Rx(alpha) R(rpy): a cylinder's axes given in DH frame i, seen from link i."""
    r = _matmul(_rot_z(rpy[2]), _matmul(_rot_y(rpy[1]), _rot_x(rpy[0])))
    return _rpy_of(_matmul(_rot_x(alpha), r))


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def _matmul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def _rpy_of(R) -> Tuple[float, float, float]:
    """URDF roll, pitch, yaw of R = Rz(y) Ry(p) Rx(r)."""
    pitch = math.atan2(-R[2][0], math.hypot(R[0][0], R[1][0]))
    roll = math.atan2(R[2][1], R[2][2])
    yaw = math.atan2(R[1][0], R[0][0])
    return (roll, pitch, yaw)


def ur5e_arm(friction: Friction = Friction()) -> Arm:
    """The UR5e `Arm` (module docstring: frames, sources, what is ours)."""
    joints, bodies = [], []
    for i in range(6):
        xyz = (0.0, 0.0, 0.0) if i == 0 else (DH_A[i - 1], 0.0, DH_D[i - 1])
        rpy = (0.0, 0.0, 0.0) if i == 0 else (DH_ALPHA[i - 1], 0.0, 0.0)
        joints.append(Joint(xyz, rpy, (0.0, 0.0, 1.0), -RANGE, RANGE, EFFORT[i], VELOCITY))
        c = _rx(DH_ALPHA[i], COM_DH[i])
        com = (DH_A[i] + c[0], c[1], DH_D[i] + c[2])
        radius, length, axis = _CYLINDERS[i]
        bodies.append(Body(MASSES[i], com, _compose_rx(DH_ALPHA[i], _AXIS_RPY[axis]),
                           cylinder_moments(MASSES[i], radius, length), radius, length))
    return Arm(NAME, tuple(joints), tuple(bodies), (DH_A[5], 0.0, DH_D[5]), (DH_ALPHA[5], 0.0, 0.0),
               START, friction, source=SOURCE)


ARM = ur5e_arm()
