"""Rigid-body dynamics of the arm: Pinocchio parses its URDF, the compiled kernels of
`vuf_description.rbd` compute (tested against Pinocchio to 1e-10, tests/vuf_description).

M(q) q̈ + C(q, q̇) q̇ + G(q) = τ (friction and contact are added by the plant). Every method
takes and returns plain numpy arrays; returned arrays are new arrays the caller may keep.
`model`/`data` stay available as the Pinocchio oracle (tests, bench references).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import pinocchio as pin

from vuf_description import rbd
from vuf_description.arms import DEFAULT_ARM
from vuf_description.model import TOOL_FRAME, Arm
from vuf_description.rbd_model import chain_from_model
from vuf_description.urdf import generate_urdf

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ArmDynamics:
    """The arm's kernel arrays (`chain`, `gravity`, the ``tool0`` `tool_frame`) and, as the
    oracle, its Pinocchio model + data with the arm's gravity."""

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
        chain = chain_from_model(self.model)
        self.chain, self.gravity_vector, self.tool_frame = chain.joints, chain.gravity, chain.frame(TOOL_FRAME)
        self._no_armature = np.zeros(self.nq)
        self._no_armature.flags.writeable = False

    def _check(self, name: str, x: np.ndarray) -> np.ndarray:
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=float)
        if x.shape != (self.nq,):
            raise ValueError(f"{name} must have shape ({self.nq},), got {x.shape}")
        return x

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q), symmetric (CRBA)."""
        M = np.empty((self.nq, self.nq))
        rbd.crba(self.chain, self._check("q", q), M)
        return M

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics τ = M q̈ + C q̇ + G."""
        tau = np.empty(self.nq)
        rbd.rnea(self.chain, self.gravity_vector, self._check("q", q), self._check("qd", qd),
                 self._check("qdd", qdd), tau)
        return tau

    def aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics q̈ = M⁻¹(τ − C q̇ − G) (articulated-body algorithm)."""
        qdd = np.empty(self.nq)
        rbd.aba(self.chain, self.gravity_vector, self._check("q", q), self._check("qd", qd),
                self._check("tau", tau), self._no_armature, qdd)
        return qdd

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity G(q): the torque that holds the arm still at q."""
        G = np.empty(self.nq)
        rbd.generalized_gravity(self.chain, self.gravity_vector, self._check("q", q), G)
        return G

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + G(q)."""
        return self.rnea(q, qd, self._no_armature)

    def tool_pose(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Tool frame in the base frame: position p (3,) and rotation R (3, 3)."""
        R, p = np.empty((3, 3)), np.empty(3)
        rbd.frame_placement(self.chain, self.tool_frame, self._check("q", q), R, p)
        return p, R

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tool Jacobian (6, 6), LOCAL_WORLD_ALIGNED: rows vx, vy, vz, ωx, ωy, ωz in base axes
        at the tool origin."""
        J = np.empty((6, self.nq))
        rbd.frame_jacobian(self.chain, self.tool_frame, self._check("q", q), J)
        return J

    def tool_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Tool twist (6,) = J(q) q̇, linear first, LOCAL_WORLD_ALIGNED."""
        return self.tool_jacobian(q) @ self._check("qd", qd)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """½ q̇ᵀ M(q) q̇ (J)."""
        return float(rbd.kinetic_energy(self.chain, self._check("q", q), self._check("qd", qd)))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential −Σ mᵢ gᵀ cᵢ (J), zero at the base origin."""
        return float(rbd.potential_energy(self.chain, self.gravity_vector, self._check("q", q)))

    def total_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return self.kinetic_energy(q, qd) + self.potential_energy(q)
