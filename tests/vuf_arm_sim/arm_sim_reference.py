"""Test-side references for the arms: forward kinematics written from the description numbers
alone (vuf_description's Joint xyz/rpy/axis, not the URDF), poses."""
from __future__ import annotations

import numpy as np

from vuf_description.arms import DEFAULT_ARM
from vuf_description.model import Arm

# Near the task start pose (tool 5 mm before x = 0.4, pointing down), within Table 2's ranges.
START_POSE = np.array([-0.5643, 0.0498, 1.9388, 0.0, -1.2526, -3.7059])
# A generic pose, far from any equilibrium.
GENERIC_POSE = np.array([0.3, -0.8, 1.9, 0.4, 1.2, -0.5])


def rotation(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula exp([k]× angle) for a unit axis k."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    return rotation((0, 0, 1), y) @ rotation((0, 1, 0), p) @ rotation((1, 0, 0), r)


def poe_tool_pose(q: np.ndarray, arm: Arm = DEFAULT_ARM):
    """Tool pose (p, R) as a product of the joint origins (xyz, rpy) and exponentials of the axes."""
    R, p = np.eye(3), np.zeros(3)
    for i, joint in enumerate(arm.joints):
        p = p + R @ np.asarray(joint.xyz)
        R = R @ rpy_matrix(joint.rpy) @ rotation(joint.axis, q[i])
    return p + R @ np.asarray(arm.tool_xyz), R @ rpy_matrix(arm.tool_rpy)


def poe_tool_jacobian(q: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """Linear rows of the tool Jacobian by central differences of `poe_tool_pose`."""
    cols = []
    for e in np.eye(len(q)):
        cols.append((poe_tool_pose(q + eps * e)[0] - poe_tool_pose(q - eps * e)[0]) / (2 * eps))
    return np.array(cols).T


def body_frames(q: np.ndarray, arm: Arm = DEFAULT_ARM):
    """Per joint: (joint origin o_j, world axis z_j, link rotation R_j) from the description."""
    R, p, out = np.eye(3), np.zeros(3), []
    for i, joint in enumerate(arm.joints):
        p = p + R @ np.asarray(joint.xyz)
        R = R @ rpy_matrix(joint.rpy)
        axis = R @ np.asarray(joint.axis, dtype=float)
        R = R @ rotation(joint.axis, q[i])
        out.append((p.copy(), axis, R.copy()))
    return out


def lagrangian_terms(q: np.ndarray, arm: Arm = DEFAULT_ARM):
    """M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i,world Jw_i and G(q) = -sum_i m_i Jv_i^T g, with the
    geometric Jacobians of each body's centre of mass (columns z_j and z_j x (c_i - o_j), j <= i)
    built from the description numbers: an independent truth for Pinocchio's CRBA and gravity."""
    frames = body_frames(q, arm)
    n = len(arm.joints)
    M, G = np.zeros((n, n)), np.zeros(n)
    g = np.asarray(arm.gravity, dtype=float)
    for i, body in enumerate(arm.bodies):
        o_i, _z, R_i = frames[i]
        R_com = R_i @ rpy_matrix(body.com_rpy)
        c = o_i + R_i @ np.asarray(body.com_xyz)
        inertia = R_com @ np.diag(body.moments) @ R_com.T
        Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
        for j in range(i + 1):
            o_j, z_j, _ = frames[j]
            Jv[:, j] = np.cross(z_j, c - o_j)
            Jw[:, j] = z_j
        M += body.mass * Jv.T @ Jv + Jw.T @ inertia @ Jw
        G -= body.mass * Jv.T @ g
    return M, G
