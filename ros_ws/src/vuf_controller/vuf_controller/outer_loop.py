"""The impedance controller as the graph runs it: one force sample in, one offset and one
labelled state out. The impedance_controller node and the core backend both use it."""
from __future__ import annotations

from typing import Dict

from vuf_msgs_py.state_layout import STRATEGY_IDS

from . import strategies
from .params import ControllerParams


class ImpedanceStage:
    """Holds the controller state between force samples; `params` may be replaced between steps
    (the node does on a parameter change: it takes effect at the next sample)."""

    def __init__(self, params: ControllerParams) -> None:
        self.params = params
        self.state = strategies.initial_state(params)
        self.dropped = 0

    def step(self, t: float, f: float, dt: float, stale: bool = False) -> Dict[str, float]:
        """Eq. 1 / Eq. 30 for one sample of the measured force f (N) at sim time t (s)."""
        self.state, out = strategies.step(self.state, strategies.ControllerInputs(f=f), self.params, dt)
        values = out.values()
        values.update(t=t, strategy_id=float(STRATEGY_IDS[out.strategy]), stale=float(stale),
                      dropped=float(self.dropped))
        return values
