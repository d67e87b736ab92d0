"""The controller's arm: a Pinocchio model built from a URDF string, nothing else (DESIGN §4, §6).

ik_pid gets the URDF from its ``robot_description`` parameter or the latched
/robot_description topic; the core backend passes the same string. From it come the joint
names and limits, the gravity feed-forward G(q) (`gravity`, Pinocchio's RNEA with q̇ = q̈ = 0),
the tool pose and Jacobian, any frame's pose (`frame_pose`: e.g. the F/T sensor or tool frame
for tool-weight compensation), and the IK: `make_ik` chooses the closed-form solver of
`ik.ArmIK` when the geometry is the spherical-wrist 6R it was written for (`spherical_wrist`
detects it from the joint placements and axes, not from a name) and damped least squares on
Pinocchio's Jacobians (`ik_dls.DLSIK`) otherwise.

One `pin.Data` is reused by every call: a `RobotModel` is not thread-safe (one per node).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import pinocchio as pin

from .ik import ArmIK, IKParams, WristGeometry
from .ik_dls import DLSIK

N_JOINTS = 6
TOOL_FRAME = "tool0"
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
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

    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (N_JOINTS,):
            raise ValueError(f"q must have shape ({N_JOINTS},), got {q.shape}")
        return q

    def gravity(self, q) -> np.ndarray:
        """Generalised gravity G(q) (N*m): the torque that holds the arm still at q."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()

    def frame_pose(self, q, frame: str) -> Tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of the URDF frame (link or joint) `frame` in the base."""
        if not self.model.existFrame(frame):
            raise ValueError(f"robot_description has no frame {frame!r}")
        fid = self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        placement = self.data.oMf[fid]
        return placement.translation.copy(), placement.rotation.copy()

    def tool_pose(self, q) -> Tuple[np.ndarray, np.ndarray]:
        """Tool frame (position, rotation) in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        placement = self.data.oMf[self.tool_frame_id]
        return placement.translation.copy(), placement.rotation.copy()

    def tool_jacobian(self, q) -> np.ndarray:
        """Tool Jacobian (6, 6), LOCAL_WORLD_ALIGNED: rows vx, vy, vz, ωx, ωy, ωz in base axes."""
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), self.tool_frame_id,
                                        LOCAL_WORLD_ALIGNED).copy()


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
        return ArmIK(robot.wrist, params)
    return DLSIK(robot, params)
