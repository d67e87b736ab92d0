"""The controller's arm: a model built from a URDF string, nothing else (DESIGN §4, §6).

ik_pid gets the URDF from its ``robot_description`` parameter or the latched
/robot_description topic; the core backend passes the same string. Pinocchio parses it (and
`spherical_wrist` reads the joint placements and axes from its model); the numbers then run on
the compiled rigid-body kernels of `vuf_description.rbd` (`chain`, `tool_frame_array`):
the gravity feed-forward G(q) (`gravity`), the tool pose and Jacobian, any frame's pose
(`frame_pose`: e.g. the F/T sensor or tool frame for tool-weight compensation), and the IK:
`make_ik` chooses the closed-form solver of `ik.ArmIK` when the geometry is the spherical-wrist
6R it was written for (detected from the joint placements and axes, not from a name) and damped
least squares (`ik_dls.DLSIK`) otherwise.

`model` and `data` (Pinocchio) stay available to callers that want the reference dynamics.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import pinocchio as pin

from vuf_description import rbd
from vuf_description.rbd_model import chain_from_model

from .ik import ArmIK, IKParams, WristGeometry
from .ik_dls import DLSIK

N_JOINTS = 6
TOOL_FRAME = "tool0"
_EXACT = 1e-12  # geometry tolerance of the closed-form family (the URDF numbers are exact)
_WRIST_AXES = ("z", "y", "y", "z", "y", "z")  # the family ik.ArmIK solves


class RobotModel:
    """Pinocchio model + data of a URDF with six revolute joints and a tool frame."""

    def __init__(self, urdf_text: str, tool_frame: str = TOOL_FRAME) -> None:
        if not isinstance(urdf_text, str) or "<robot" not in urdf_text:
            raise ValueError("robot_description: expected URDF text (a <robot> element), got "
                             f"{str(urdf_text)[:60]!r}")
        try:
            self.model = pin.buildModelFromXML(urdf_text)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"robot_description: Pinocchio cannot build a model: {exc}") from None
        model = self.model
        if model.nq != N_JOINTS or model.nv != N_JOINTS or model.njoints != N_JOINTS + 1:
            raise ValueError(f"robot_description: {model.njoints - 1} joints with nq = {model.nq}; the inner "
                             f"loop drives exactly {N_JOINTS} revolute joints")
        if not model.existFrame(tool_frame):
            raise ValueError(f"robot_description has no frame {tool_frame!r}")
        self.urdf_text = urdf_text
        self.data = model.createData()
        self.tool_frame = tool_frame
        self.tool_frame_id = model.getFrameId(tool_frame)
        self.joint_names: Tuple[str, ...] = tuple(model.names[1:])
        self.lower = model.lowerPositionLimit.copy()
        self.upper = model.upperPositionLimit.copy()
        self.effort_limits = model.effortLimit.copy()
        self.velocity_limits = model.velocityLimit.copy()
        self.wrist, self.wrist_reason = spherical_wrist(self)
        self.rbd = chain_from_model(model)  # the arrays of the compiled kernels
        self.chain, self.gravity_vector = self.rbd.joints, self.rbd.gravity
        self.tool_frame_array = self.rbd.frame(tool_frame)

    def _q(self, q) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (N_JOINTS,):
            raise ValueError(f"q must have shape ({N_JOINTS},), got {q.shape}")
        return q

    def gravity(self, q) -> np.ndarray:
        """Generalised gravity G(q) (N*m): the torque that holds the arm still at q."""
        G = np.empty(N_JOINTS)
        rbd.generalized_gravity(self.chain, self.gravity_vector, self._q(q), G)
        return G

    def frame_pose(self, q, frame: str) -> Tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of the URDF frame (link or joint) `frame` in the base."""
        if not self.model.existFrame(frame):
            raise ValueError(f"robot_description has no frame {frame!r}")
        q = self._q(q)
        if frame not in self.rbd.frames:  # fixed to the base: q does not move it
            placement = self.model.frames[self.model.getFrameId(frame)].placement
            return placement.translation.copy(), placement.rotation.copy()
        return self._placement(q, self.rbd.frames[frame])

    def _placement(self, q: np.ndarray, frame: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        R, p = np.empty((3, 3)), np.empty(3)
        rbd.frame_placement(self.chain, frame, q, R, p)
        return p, R

    def tool_pose(self, q) -> Tuple[np.ndarray, np.ndarray]:
        """Tool frame (position, rotation) in the base frame."""
        return self._placement(self._q(q), self.tool_frame_array)

    def tool_jacobian(self, q) -> np.ndarray:
        """Tool Jacobian (6, 6), LOCAL_WORLD_ALIGNED: rows vx, vy, vz, ωx, ωy, ωz in base axes."""
        J = np.empty((6, N_JOINTS))
        rbd.frame_jacobian(self.chain, self.tool_frame_array, self._q(q), J)
        return J


def _local_axis(robot: RobotModel, joint_id: int) -> np.ndarray:
    """Joint axis in its own frame: the angular part of its motion subspace (Jacobian column in
    the LOCAL frame of the joint at q = 0), whatever joint type the URDF parser chose."""
    J = pin.computeJointJacobian(robot.model, robot.data, np.zeros(N_JOINTS), joint_id)
    column = J[:, robot.model.idx_vs[joint_id]]
    if np.abs(column[:3]).max() > _EXACT:
        raise ValueError("prismatic or screw joint")
    return column[3:]


def spherical_wrist(robot: RobotModel) -> Tuple[Optional[WristGeometry], str]:
    """The closed-form geometry of `robot` when it is the family ik.ArmIK solves, else (None, why).

    The family (vuf_description.kong_huang's convention): every joint placement and the tool
    frame's are pure translations along the parent's z; the axes are ±z, ±y, ±y, ±z, ±y, ±z.
    Then j4, j5, j6 meet at the j5 origin (a spherical wrist) and j1..j3 place it in a plane.
    """
    model = robot.model
    signs, offsets = [], []
    placements = [model.jointPlacements[i] for i in range(1, model.njoints)]
    tool = model.frames[robot.tool_frame_id]
    parent = tool.parentJoint if hasattr(tool, "parentJoint") else tool.parent  # Pinocchio 3 / 2
    if parent != model.njoints - 1:
        return None, f"the tool frame hangs on joint {parent}, not on the last joint"
    for i, (placement, kind) in enumerate(zip(placements + [tool.placement], _WRIST_AXES + ("",))):
        t, R = placement.translation, placement.rotation
        if np.abs(R - np.eye(3)).max() > _EXACT or abs(t[0]) > _EXACT or abs(t[1]) > _EXACT:
            what = "tool frame" if i == N_JOINTS else f"joint{i + 1}"
            return None, f"{what} origin is not a pure z offset (xyz {t.tolist()})"
        offsets.append(float(t[2]))
        if not kind:
            continue
        try:
            axis = _local_axis(robot, i + 1)
        except ValueError as exc:
            return None, f"joint{i + 1}: {exc}"
        k = 2 if kind == "z" else 1
        if abs(abs(axis[k]) - 1.0) > _EXACT or max(abs(axis[j]) for j in range(3) if j != k) > _EXACT:
            return None, f"joint{i + 1} axis {axis.tolist()} is not ±{kind}"
        signs.append(float(np.sign(axis[k])))
    return WristGeometry(tuple(signs), tuple(offsets), tuple(robot.lower.tolist()),
                         tuple(robot.upper.tolist())), ""


def make_ik(robot: RobotModel, params: IKParams = IKParams()):
    """The IK for `robot`: closed form for the spherical-wrist family, else damped least squares.
    Both have solve(p, R, q_current) -> ik.IKResult and fk(q) -> (p, R)."""
    if robot.wrist is not None:
        return ArmIK(robot, params)
    return DLSIK(robot, params)
