"""The arrays of `vuf_description.rbd` from an already-built Pinocchio model (duck-typed).

Pinocchio parses the URDF (ours, or a user's arm from /robot_description); this module only
reads the model object it is given (no Pinocchio import here, so vuf_description stays
numpy-only): joint placements, joint axes, body inertias, fixed frames and gravity.

    model = pinocchio.buildModelFromXML(urdf)
    chain = chain_from_model(model)
    rbd.frame_jacobian(chain.joints, chain.frame("tool0"), q, J)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict

import numpy as np

from .rbd_kernels import AXIS, CHAIN_COLUMNS, COM, FRAME_COLUMNS, INERTIA, MASS, P0, R0


@dataclass(frozen=True)
class Chain:
    """A serial revolute chain as kernel arrays: ``joints`` (n, CHAIN_COLUMNS), ``gravity`` (3,)
    and every fixed frame on a joint (FRAME_COLUMNS,) by name. Treat the arrays as read-only."""

    joints: np.ndarray
    gravity: np.ndarray
    frames: Dict[str, np.ndarray]

    @property
    def nq(self) -> int:
        return int(self.joints.shape[0])

    def frame(self, name: str) -> np.ndarray:
        """The frame array of `name`; a ValueError naming the known frames otherwise."""
        try:
            return self.frames[name]
        except KeyError:
            raise ValueError(f"the model has no frame {name!r} on a joint: known frames are "
                             f"{', '.join(self.frames)}") from None


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def _axis(data, i: int, name: str) -> np.ndarray:
    """Unit axis of revolute joint i in its own frame, from its motion subspace S = (0, axis)."""
    S = np.asarray(data.joints[i].S, dtype=float).reshape(-1)
    if S.shape != (6,) or np.any(S[:3] != 0.0) or abs(np.linalg.norm(S[3:]) - 1.0) > 1e-12:
        raise ValueError(f"joint {name!r} is not a revolute joint (motion subspace {S.tolist()})")
    return S[3:]


def chain_from_model(model) -> Chain:
    """The `Chain` of a Pinocchio model of a serial chain of bounded revolute joints (each
    joint's parent the one before it, one configuration variable each); ValueError otherwise."""
    n = int(model.njoints) - 1
    names = list(model.names)
    if n < 1 or int(model.nq) != n or int(model.nv) != n:
        raise ValueError(f"model {model.name!r}: nq = {model.nq}, nv = {model.nv} for {n} joints; "
                         "expected one revolute joint per configuration variable")
    if list(model.parents)[1:] != list(range(n)):
        raise ValueError(f"model {model.name!r} is not a serial chain (parents {list(model.parents)})")
    data = model.createData()
    joints = np.zeros((n, CHAIN_COLUMNS))
    for i in range(1, n + 1):
        placement, inertia, row = model.jointPlacements[i], model.inertias[i], joints[i - 1]
        row[R0:R0 + 9] = np.asarray(placement.rotation, dtype=float).reshape(9)
        row[P0:P0 + 3] = np.asarray(placement.translation, dtype=float)
        row[AXIS:AXIS + 3] = _axis(data, i, names[i])
        row[MASS] = float(inertia.mass)
        row[COM:COM + 3] = np.asarray(inertia.lever, dtype=float)
        row[INERTIA:INERTIA + 9] = np.asarray(inertia.inertia, dtype=float).reshape(9)
    frames = {}
    for frame in model.frames:
        parent = int(frame.parentJoint)
        if parent < 1:  # on the base: not moved by the chain, nothing to compute
            continue
        array = np.empty(FRAME_COLUMNS)
        array[0] = parent - 1
        array[1:10] = np.asarray(frame.placement.rotation, dtype=float).reshape(9)
        array[10:13] = np.asarray(frame.placement.translation, dtype=float)
        frames.setdefault(str(frame.name), _frozen(array))
    gravity = np.asarray(model.gravity.linear, dtype=float).reshape(3)
    return Chain(_frozen(joints), _frozen(gravity), frames)
