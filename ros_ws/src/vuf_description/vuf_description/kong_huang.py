"""The PUMA-like 6R arm of Kong & Huang (Actuators 2023), Table 2: `plant.arm: kong_huang`.

Kinematic convention (ours; the paper gives lengths and angles, not a frame convention):
every joint origin is a pure translation along the parent link's local z, every joint axis is
a local axis, and at q = 0 the arm stands straight up along base z::

    base_link --j1 (z,   at z=0)--> link1 --j2 (-y, +L1)--> link2 --j3 (+y, +L2)--> link3
    link3 --j4 (z, +L3)--> link4 --j5 (-y, +L4)--> link5 --j6 (z, +L5)--> link6 --(+L6)--> tool0

L1 is the waist column, L2 the upper arm, L3 + L4 the forearm (j4 rolls about the forearm
axis), L5 + L6 the wrist-to-tool-tip distance along the j6 axis. Axes j4, j5, j6 meet at the
wrist centre (the j5 origin): a spherical wrist, so the closed-form IK of vuf_controller.ik
applies (it recognises this geometry in the URDF). The signs of the j2, j3 and j5 axes are
chosen so that the working pose lies inside Table 2's joint ranges (the PUMA 560's limits).

Start pose: Table 2's initial angles are PUMA 560 DH angles; in this convention they fold the
arm behind its base, which is no sensible pre-contact pose. The start pose is therefore
defined in Cartesian space (model.start_tool_position, tool pointing down, tool x toward the
surface) and solved by IK from `START.seed`; `TABLE2_INITIAL_DEG` is kept for reference only.

Inertias: each link is a uniform solid cylinder of its Table 2 mass and length along its
local z (radius `LinkSpec.radius`, ours), centred halfway along the link. Effort and velocity
limits are ours (the paper gives none).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np

from .model import Arm, Body, Friction, Joint, StartPose, cylinder_moments

NAME = "kong_huang"


@dataclass(frozen=True)
class LinkSpec:
    """One row of Table 2 plus the choices the paper leaves open (axis, radius, limits)."""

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
        return np.diag(cylinder_moments(self.mass, self.radius, self.length))


_Y_NEG = (0.0, -1.0, 0.0)
_Y_POS = (0.0, 1.0, 0.0)
_Z = (0.0, 0.0, 1.0)

TABLE2_LINKS: Tuple[LinkSpec, ...] = (
    LinkSpec(0.28, 3.0, -160.0, 160.0, _Z, 0.05, 150.0, 3.0),
    LinkSpec(0.34, 1.7, -225.0, 45.0, _Y_NEG, 0.04, 150.0, 3.0),
    LinkSpec(0.21, 2.5, -45.0, 225.0, _Y_POS, 0.04, 100.0, 3.0),
    LinkSpec(0.30, 0.9, -110.0, 170.0, _Z, 0.03, 30.0, 5.0),
    LinkSpec(0.15, 1.0, -100.0, 100.0, _Y_NEG, 0.03, 30.0, 5.0),
    LinkSpec(0.21, 2.5, -266.0, 266.0, _Z, 0.03, 30.0, 5.0),
)

TABLE2_INITIAL_DEG: Tuple[float, ...] = (0.0, -110.0859, 220.4351, 5.5720, 97.0640, 52.6857)

# Near the start pose of DESIGN §4 (x_e = 0.4 m): elbow up, wrist folded down.
START = StartPose(seed=(-0.5642681888579317, 0.049798477193052415, 1.938838606551304, 0.0,
                        -1.2525525242315416, 2.5773244647318614),
                  note="solved by IK from the Cartesian start of DESIGN §4 (Table 2's angles fold "
                       "the arm behind its base in our convention)")


def table2_arm(links: Sequence[LinkSpec] = TABLE2_LINKS, friction: Friction = Friction(),
               name: str = NAME) -> Arm:
    """The `Arm` of Table 2 rows `links` (the default: the paper's arm)."""
    zero = (0.0, 0.0, 0.0)
    offsets = [0.0] + [link.length for link in links[:-1]]  # j1 at the base, then one length each
    joints = tuple(Joint((0.0, 0.0, float(z)), zero, link.axis, float(np.deg2rad(link.lower_deg)),
                         float(np.deg2rad(link.upper_deg)), link.effort_limit, link.velocity_limit)
                   for z, link in zip(offsets, links))
    bodies = tuple(Body(link.mass, (0.0, 0.0, 0.5 * link.length), zero,
                        cylinder_moments(link.mass, link.radius, link.length), link.radius, link.length)
                   for link in links)
    return Arm(name, joints, bodies, (0.0, 0.0, float(links[-1].length)), zero, START, friction,
               source="Kong & Huang, Actuators 2023, 12(8), 305, Table 2")


ARM = table2_arm()
