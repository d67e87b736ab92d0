"""What an arm is, for every arm we ship: joints, bodies, tool frame, friction, start pose.

An `Arm` is the URDF's content as numbers (`vuf_description.urdf.generate_urdf` writes it):
six revolute joints named ``joint1..joint6`` in a chain ``base_link -> link1 .. link6 ->
tool0``; each joint has an origin (xyz, rpy) in its parent link's frame and an axis in its own
frame (URDF `<joint>`); each body a mass, a centre of mass with the orientation of its
principal axes and the principal moments (URDF `<inertial>`). The task geometry of DESIGN §4
(base z up, surface facing the robot with inward normal +x, tangential motion along +y) is the
same for every arm; what differs per arm is its `StartPose` (see there).

Joint friction F(q̇) = b·q̇ + f_c·tanh(q̇/v_s) is not in the URDF (its damping/friction tags are
zero): the plant applies `Arm.friction` itself, so that it can be switched off and stays smooth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

Vec3 = Tuple[float, float, float]

JOINT_NAMES: Tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
LINK_NAMES: Tuple[str, ...] = ("link1", "link2", "link3", "link4", "link5", "link6")
BASE_FRAME = "base_link"
TOOL_FRAME = "tool0"
GRAVITY: Vec3 = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class Joint:
    """A revolute joint: origin in the parent link's frame, axis in the joint's own frame."""

    xyz: Vec3
    rpy: Vec3
    axis: Vec3
    lower: float  # rad
    upper: float  # rad
    effort: float  # N*m
    velocity: float  # rad/s


@dataclass(frozen=True)
class Body:
    """A link's inertial data: mass, centre of mass (xyz) and principal-axes orientation (rpy) in
    the link frame, principal moments about the centre of mass; a cylinder for the visual."""

    mass: float  # kg
    com_xyz: Vec3  # m
    com_rpy: Vec3  # rad
    moments: Vec3  # kg*m^2 (ixx, iyy, izz in the com frame)
    radius: float  # m, visual/collision cylinder along the com frame's z
    length: float  # m


def cylinder_moments(mass: float, radius: float, length: float) -> Vec3:
    """Principal moments of a uniform solid cylinder along z about its centre of mass."""
    ixx = mass * (3.0 * radius * radius + length * length) / 12.0
    return (ixx, ixx, 0.5 * mass * radius * radius)


@dataclass(frozen=True)
class Friction:
    """Joint friction F(qd) = viscous*qd + coulomb*tanh(qd / v_smooth) (ours: no arm vendor
    publishes it)."""

    viscous: Tuple[float, ...] = (0.8, 0.8, 0.5, 0.1, 0.1, 0.05)  # N*m*s/rad
    coulomb: Tuple[float, ...] = (0.3, 0.3, 0.2, 0.05, 0.05, 0.02)  # N*m
    v_smooth: float = 0.01  # rad/s

    def torque(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing joint velocity qd (rad/s)."""
        qd = np.asarray(qd, dtype=float)
        return np.asarray(self.viscous) * qd + np.asarray(self.coulomb) * np.tanh(qd / self.v_smooth)


NO_FRICTION = Friction(viscous=(0.0,) * 6, coulomb=(0.0,) * 6)

# Tool orientation at the start and along the task, for every arm: tool z points down
# (-z_base), tool x points at the surface (+x_base).
TOOL_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
TOOL_ROTATION.flags.writeable = False

# Task geometry defaults (ours; DESIGN §4): the tool starts PRECONTACT_GAP short of the surface
# at y = START_Y, z = START_Z and moves along +y.
PRECONTACT_GAP = 0.005  # m
START_Y = -0.25  # m: a 25 s run at 0.02 m/s ends at y = +0.25, symmetric about the base
START_Z = 0.10  # m


def start_tool_position(x_e: float) -> np.ndarray:
    """Tool-tip start position (base frame) for a surface at x_e (m)."""
    return np.array([x_e - PRECONTACT_GAP, START_Y, START_Z])


@dataclass(frozen=True)
class StartPose:
    """Where an arm starts the task. The task itself (surface x_e = 0.4 m, tool path y from
    START_Y over 0.5 m at z = START_Z in TOOL_ROTATION) is the same for every arm and lies in each
    shipped arm's workspace (tests/vuf_description check the whole path by IK); `seed` picks the
    arm's configuration (shoulder, elbow and wrist branch) the start pose is solved from."""

    seed: Tuple[float, ...]  # rad
    note: str = ""


@dataclass(frozen=True)
class Arm:
    """One arm: the numbers its URDF carries, plus friction and the start pose."""

    name: str
    joints: Tuple[Joint, ...]
    bodies: Tuple[Body, ...]
    tool_xyz: Vec3
    tool_rpy: Vec3
    start: StartPose
    friction: Friction = field(default_factory=Friction)
    gravity: Vec3 = GRAVITY
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.joints) != len(JOINT_NAMES) or len(self.bodies) != len(JOINT_NAMES):
            raise ValueError(f"arm {self.name!r}: {len(self.joints)} joints, {len(self.bodies)} bodies; "
                             f"expected {len(JOINT_NAMES)} of each")
        if len(self.start.seed) != len(JOINT_NAMES):
            raise ValueError(f"arm {self.name!r}: start seed has {len(self.start.seed)} values")

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad)."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad)."""
        return np.array([j.upper for j in self.joints])

    @property
    def effort_limits(self) -> np.ndarray:
        return np.array([j.effort for j in self.joints])

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array([j.velocity for j in self.joints])

    @property
    def masses(self) -> np.ndarray:
        return np.array([b.mass for b in self.bodies])

    @property
    def reach(self) -> float:
        """Sum of the joint-to-joint distances (m): no point of the chain is farther from joint 1."""
        return float(sum(math.hypot(*j.xyz) for j in self.joints[1:]) + math.hypot(*self.tool_xyz))

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))
