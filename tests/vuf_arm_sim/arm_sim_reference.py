"""Test-side references for the arm: forward kinematics written from model.py alone, poses."""
from __future__ import annotations

import numpy as np

from vuf_arm_sim.model import DEFAULT_ARM, ArmModel

# Near the task start pose (tool 5 mm before x = 0.4, pointing down), within Table 2's ranges.
START_POSE = np.array([-0.5643, 0.0498, 1.9388, 0.0, -1.2526, -3.7059])
# A generic pose, far from any equilibrium.
GENERIC_POSE = np.array([0.3, -0.8, 1.9, 0.4, 1.2, -0.5])


def rotation(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula exp([k]× angle) for a unit axis k."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def poe_tool_pose(q: np.ndarray, arm: ArmModel = DEFAULT_ARM):
    """Tool pose (p, R) as a product of exponentials of model.py's joint origins and axes."""
    origins = arm.joint_origins()
    R, p = np.eye(3), np.zeros(3)
    for i, link in enumerate(arm.links):
        p = p + R @ np.asarray(origins[i])
        R = R @ rotation(link.axis, q[i])
    return p + R @ np.asarray(origins[len(arm.links)]), R


def poe_tool_jacobian(q: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """Linear rows of the tool Jacobian by central differences of `poe_tool_pose`."""
    cols = []
    for e in np.eye(len(q)):
        cols.append((poe_tool_pose(q + eps * e)[0] - poe_tool_pose(q - eps * e)[0]) / (2 * eps))
    return np.array(cols).T
