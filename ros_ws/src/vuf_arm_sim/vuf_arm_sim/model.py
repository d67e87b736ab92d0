"""The arm: one definition of the PUMA-like 6R arm of Kong & Huang, Table 2.

This module is the single source of truth for the arm. The URDF (``urdf/vuf_arm.urdf``) is
generated from it (`vuf_arm_sim.urdf.generate_urdf`) and the IK reads its geometry from here.

Kinematic convention (ours; the paper gives lengths and angles, not a frame convention):
every joint origin is a pure translation along the parent link's local z, every joint axis is
a local axis, and at q = 0 the arm stands straight up along base z::

    base_link --j1 (z,   at z=0)--> link1 --j2 (-y, +L1)--> link2 --j3 (+y, +L2)--> link3
    link3 --j4 (z, +L3)--> link4 --j5 (-y, +L4)--> link5 --j6 (z, +L5)--> link6 --(+L6)--> tool0

L1 is the waist column, L2 the upper arm, L3 + L4 the forearm (j4 rolls about the forearm
axis), L5 + L6 the wrist-to-tool-tip distance along the j6 axis. Axes j4, j5, j6 meet at the
wrist centre (the j5 origin): a spherical wrist, so the IK decouples into position (j1..j3)
and orientation (j4..j6). The signs of the j2, j3 and j5 axes are chosen so that the working
pose lies inside Table 2's joint ranges (the PUMA 560's limits).

Start pose: Table 2's initial angles are PUMA 560 DH angles; in this convention they fold the
arm behind its base, which is no sensible pre-contact pose. The start pose is therefore
defined in Cartesian space (`START_TOOL_POSITION`, tool pointing down, tool x toward the
surface) and solved by IK; `TABLE2_INITIAL_DEG` is kept for reference only.

Inertias: each link is a uniform solid cylinder of its Table 2 mass and length along its
local z (radius `LinkSpec.radius`), centred halfway along the link. Joint friction is viscous
plus smooth Coulomb, F(qd) = b*qd + fc*tanh(qd/v_s), per joint.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

JOINT_NAMES: Tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
LINK_NAMES: Tuple[str, ...] = ("link1", "link2", "link3", "link4", "link5", "link6")
BASE_FRAME = "base_link"
TOOL_FRAME = "tool0"


@dataclass(frozen=True)
class LinkSpec:
    """One row of Table 2 plus the choices the paper leaves open (axis, radius)."""

    length: float  # m, Table 2
    mass: float  # kg, Table 2
    lower_deg: float  # joint range, Table 2
    upper_deg: float
    axis: Tuple[float, float, float]  # joint axis in the parent's frame (ours)
    radius: float  # m, cylinder radius for the inertia (ours)
    effort_limit: float  # N*m (ours)
    velocity_limit: float  # rad/s (ours)

    def inertia(self) -> np.ndarray:
        """Inertia of a uniform solid cylinder along local z about its centre of mass."""
        m, r, h = self.mass, self.radius, self.length
        ixx = m * (3.0 * r * r + h * h) / 12.0
        izz = 0.5 * m * r * r
        return np.diag([ixx, ixx, izz])


@dataclass(frozen=True)
class Friction:
    """Joint friction F(qd) = viscous*qd + coulomb*tanh(qd / v_smooth)."""

    viscous: Tuple[float, ...] = (0.8, 0.8, 0.5, 0.1, 0.1, 0.05)  # N*m*s/rad
    coulomb: Tuple[float, ...] = (0.3, 0.3, 0.2, 0.05, 0.05, 0.02)  # N*m
    v_smooth: float = 0.01  # rad/s

    def torque(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing joint velocity qd (rad/s)."""
        qd = np.asarray(qd, dtype=float)
        return np.asarray(self.viscous) * qd + np.asarray(self.coulomb) * np.tanh(qd / self.v_smooth)


NO_FRICTION = Friction(viscous=(0.0,) * 6, coulomb=(0.0,) * 6)

_Y_NEG = (0.0, -1.0, 0.0)
_Y_POS = (0.0, 1.0, 0.0)
_Z = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ArmModel:
    """The Table 2 arm. Geometry and inertial data; dynamics come from Pinocchio."""

    links: Tuple[LinkSpec, ...] = (
        LinkSpec(0.28, 3.0, -160.0, 160.0, _Z, 0.05, 150.0, 3.0),
        LinkSpec(0.34, 1.7, -225.0, 45.0, _Y_NEG, 0.04, 150.0, 3.0),
        LinkSpec(0.21, 2.5, -45.0, 225.0, _Y_POS, 0.04, 100.0, 3.0),
        LinkSpec(0.30, 0.9, -110.0, 170.0, _Z, 0.03, 30.0, 5.0),
        LinkSpec(0.15, 1.0, -100.0, 100.0, _Y_NEG, 0.03, 30.0, 5.0),
        LinkSpec(0.21, 2.5, -266.0, 266.0, _Z, 0.03, 30.0, 5.0),
    )
    friction: Friction = field(default_factory=Friction)
    gravity: Tuple[float, float, float] = (0.0, 0.0, -9.81)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([link.length for link in self.links])

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad)."""
        return np.deg2rad([link.lower_deg for link in self.links])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad)."""
        return np.deg2rad([link.upper_deg for link in self.links])

    @property
    def effort_limits(self) -> np.ndarray:
        return np.array([link.effort_limit for link in self.links])

    def joint_origins(self) -> Tuple[Tuple[float, float, float], ...]:
        """Translation of each joint (and of tool0, last) in its parent link's frame."""
        lengths = self.lengths
        offsets = [0.0] + list(lengths)  # j1 at the base, then one link length each
        return tuple((0.0, 0.0, float(z)) for z in offsets)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))


DEFAULT_ARM = ArmModel()

TABLE2_INITIAL_DEG: Tuple[float, ...] = (0.0, -110.0859, 220.4351, 5.5720, 97.0640, 52.6857)

# Tool orientation at the start and along the task: tool z points down (-z_base),
# tool x points at the surface (+x_base).
TOOL_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])

# Task geometry defaults (ours; DESIGN §4): the tool starts PRECONTACT_GAP short of the surface
# at y = START_Y, z = START_Z and moves along +y.
PRECONTACT_GAP = 0.005  # m
START_Y = -0.25  # m: a 25 s run at 0.02 m/s ends at y = +0.25, symmetric about the base
START_Z = 0.10  # m


def start_tool_position(x_e: float) -> np.ndarray:
    """Tool-tip start position (base frame) for a surface at x_e (m)."""
    return np.array([x_e - PRECONTACT_GAP, START_Y, START_Z])
