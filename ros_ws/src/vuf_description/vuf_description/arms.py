"""The shipped arms by name: what `plant.arm` selects (DESIGN §4)."""
from __future__ import annotations

from typing import Dict, Tuple

from . import kong_huang, ur5e
from .model import Arm

ARMS: Dict[str, Arm] = {kong_huang.NAME: kong_huang.ARM, ur5e.NAME: ur5e.ARM}
ARM_NAMES: Tuple[str, ...] = tuple(ARMS)
DEFAULT_ARM_NAME = kong_huang.NAME
DEFAULT_ARM = ARMS[DEFAULT_ARM_NAME]


def arm(name: str) -> Arm:
    """The arm called `name`; a ValueError naming the known arms otherwise."""
    try:
        return ARMS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown arm {name!r}: known arms are {', '.join(ARM_NAMES)}") from None
