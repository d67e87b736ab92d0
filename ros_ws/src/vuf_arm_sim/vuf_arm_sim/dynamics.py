"""Rigid-body dynamics of the arm, from its URDF through Pinocchio.

M(q) q̈ + C(q, q̇) q̇ + G(q) = τ (friction and contact are added by the plant). One
`pin.Data` is reused by every call, so an `ArmDynamics` is not thread-safe: give each thread
(or node) its own. Every method takes and returns plain numpy arrays; returned arrays are
copies the caller may keep.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import pinocchio as pin

from vuf_description.arms import DEFAULT_ARM
from vuf_description.model import TOOL_FRAME, Arm
from vuf_description.urdf import generate_urdf

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ArmDynamics:
    """Pinocchio model + data of `arm` with the arm's gravity and a ``tool0`` frame."""

    def __init__(self, arm: Arm = DEFAULT_ARM, urdf_text: Optional[str] = None) -> None:
        self.arm = arm
        self.urdf_text = generate_urdf(arm) if urdf_text is None else urdf_text
        self.model = pin.buildModelFromXML(self.urdf_text)
        self.model.gravity.linear = np.asarray(arm.gravity, dtype=float)
        self.data = self.model.createData()
        self.nq = self.model.nq
        self.tool_frame_id = self.model.getFrameId(TOOL_FRAME)
        if self.tool_frame_id >= len(self.model.frames):
            raise ValueError(f"URDF has no frame {TOOL_FRAME!r}")
        # A reference into data.oMf[tool]: every kinematics call on this object updates it in
        # place, so the plant's hot loop reads the tool pose without a lookup.
        self._tool_placement = self.data.oMf[self.tool_frame_id]

    def _check(self, name: str, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.nq,):
            raise ValueError(f"{name} must have shape ({self.nq},), got {x.shape}")
        return x

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q), symmetric (CRBA)."""
        M = pin.crba(self.model, self.data, self._check("q", q))
        return np.triu(M) + np.triu(M, 1).T  # CRBA guarantees the upper triangle only

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics τ = M q̈ + C q̇ + G."""
        return pin.rnea(self.model, self.data, self._check("q", q), self._check("qd", qd),
                        self._check("qdd", qdd)).copy()

    def aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics q̈ = M⁻¹(τ − C q̇ − G) (articulated-body algorithm)."""
        return pin.aba(self.model, self.data, self._check("q", q), self._check("qd", qd),
                       self._check("tau", tau)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity G(q): the torque that holds the arm still at q."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._check("q", q)).copy()

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + G(q)."""
        return pin.nonLinearEffects(self.model, self.data, self._check("q", q),
                                    self._check("qd", qd)).copy()

    def tool_pose(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Tool frame in the base frame: position p (3,) and rotation R (3, 3)."""
        pin.framesForwardKinematics(self.model, self.data, self._check("q", q))
        placement = self._tool_placement
        return placement.translation.copy(), placement.rotation.copy()

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tool Jacobian (6, 6), LOCAL_WORLD_ALIGNED: rows vx, vy, vz, ωx, ωy, ωz in base axes
        at the tool origin."""
        return pin.computeFrameJacobian(self.model, self.data, self._check("q", q),
                                        self.tool_frame_id, LOCAL_WORLD_ALIGNED).copy()

    def tool_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Tool twist (6,) = J(q) q̇, linear first, LOCAL_WORLD_ALIGNED."""
        return self.tool_jacobian(q) @ self._check("qd", qd)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """½ q̇ᵀ M(q) q̇ (J)."""
        return float(pin.computeKineticEnergy(self.model, self.data, self._check("q", q),
                                              self._check("qd", qd)))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential −Σ mᵢ gᵀ cᵢ (J), zero at the base origin."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._check("q", q)))

    def total_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return self.kinetic_energy(q, qd) + self.potential_energy(q)
