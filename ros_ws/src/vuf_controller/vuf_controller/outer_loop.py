"""The impedance controller as the graph runs it: one force sample in, one offset and one
labelled state out. The impedance_controller node and the core backend both use it, so the
safety logic (`safety.py`) runs in the same order in both backends:

    screen the sample → supervise (hold, latch, stale) → strategy step or retract → output check

While a fault is latched or the input is stale the strategy is not stepped (its integrators
would wind up on a force that is not there); Δx follows the retract ramp. When the input is
fresh again (or the fault was reset) the strategy restarts from its initial state at the
retracted Δx. Nothing non-finite or out of bounds leaves `step`: a non-finite strategy result
or |Δx| > delta_x_limit keeps the last good Δx and restarts the strategy there (`fault` = 1
for that sample).
"""
from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Dict, Optional, Sequence, Tuple

from vuf_msgs_py.state_layout import IMPEDANCE_STATE_LABELS, STRATEGY_IDS

from . import safety, strategies
from .params import ControllerParams


# ControllerOutput.values() builds the same dict with dataclasses.asdict, ~55 us a step here
_OUTPUT_FIELDS = tuple(f.name for f in fields(strategies.ControllerOutput) if f.name != "strategy")


def _rest_values(params: ControllerParams) -> Dict[str, float]:
    values = dict.fromkeys(IMPEDANCE_STATE_LABELS, 0.0)
    values.update(d=params.d, k=params.k, k_a=1.0, f_r=params.f_r, e=params.f_r, input_ok=1.0,
                  strategy_id=float(STRATEGY_IDS[params.strategy]))
    return values


class ImpedanceStage:
    """Holds the controller and safety state between force samples; `params` (and
    `safety_params`) may be replaced between steps (the node does on a parameter change: it
    takes effect at the next sample). Replacing them never touches the safety state: a
    latched fault survives every parameter change and only `reset` (~/reset) clears it."""

    def __init__(self, params: ControllerParams, safety_params: Optional[safety.SafetyParams] = None) -> None:
        self.params = params
        self.safety_params = safety_params or safety.SafetyParams()
        self.state = strategies.initial_state(params)
        self.guard = safety.SafetyState()
        self.values = _rest_values(params)  # the last output (the template while retracting)

    @property
    def params(self) -> ControllerParams:
        return self._params

    @params.setter
    def params(self, params: ControllerParams) -> None:
        # the fuzzy tables are built here, not in the first step after: 0.6 s there would stall
        # the loop (in real-time mode, 300 steps without a torque)
        strategies.prepare(params)
        self._params = params

    @property
    def fault(self) -> str:
        """The latched fault ("" = none)."""
        return self.guard.fault

    @property
    def dropped(self) -> int:
        return self.guard.dropped

    def step(self, t: float, f: float, dt: float, wrench: Optional[Sequence[float]] = None) -> Dict[str, float]:
        """Eq. 1 / Eq. 30 for one sample of the measured force f (N) at sim time t (s); `wrench`
        (force then torque, f = wrench[0]) is screened whole when given, else f alone."""
        sp = self.safety_params
        screened = (f,) if wrench is None else wrench
        reason = safety.screen_wrench(t, screened, self.guard.t_good, sp.f_plausible)
        before = self.guard
        self.guard = guard = safety.supervise(before, t, f, reason, self.values["delta_x"], sp,
                                              self.params.contact_force, self.params.delta_x_limit)
        if guard.retract is not None:
            return self._retracting(t, guard.f_held, reason)
        if before.retract is not None:  # fresh input again, or the fault was reset
            self.state = replace(strategies.initial_state(self.params), delta_x=before.retract.x)
        inputs = strategies.ControllerInputs(f=guard.f_held)
        try:
            self.state, out = strategies.step(self.state, inputs, self.params, dt)
        except (ArithmeticError, ValueError):  # a corrupted state (ftsmc's table lookup raises on NaN)
            return self._numerical_fault(t)
        values = {name: float(getattr(out, name)) for name in _OUTPUT_FIELDS}
        strategy_id = STRATEGY_IDS.get(out.strategy, STRATEGY_IDS[self.params.strategy])
        values.update(t=t, strategy_id=float(strategy_id), stale=0.0, dropped=float(guard.dropped))
        if reason:
            values["input_ok"] = 0.0
        limit = self.params.delta_x_limit
        if not math.isfinite(sum(values.values())) or not -limit <= values["delta_x"] <= limit:
            return self._numerical_fault(t)
        self.values = values
        return values

    def drop(self, reason: str) -> None:
        """A sample that could not even be read (no stamp): counted and reported, never used."""
        g = self.guard
        t = g.t_seen if g.t_seen is not None else 0.0
        self.guard = replace(g, dropped=g.dropped + 1, t_dropped=t, drop_reason=reason)

    def watchdog(self, t: float) -> Optional[Dict[str, float]]:
        """A clock tick at sim time t: the retract output when no sample came for input_timeout,
        else None."""
        guard = safety.watchdog(self.guard, t, self.values["delta_x"], self.safety_params,
                                self.params.delta_x_limit)
        if guard is None:
            return None
        self.guard = guard
        return self._retracting(t, guard.f_held, "no sample")

    def reset(self) -> Tuple[bool, str]:
        """~/reset: clear a latched fault (see `safety.reset`)."""
        self.guard, ok, message = safety.reset(self.guard, self.safety_params)
        return ok, message

    def status(self, t: float) -> Tuple[int, str]:
        return safety.status(self.guard, t, self.safety_params)

    def _retracting(self, t: float, f: float, reason: str) -> Dict[str, float]:
        r = self.guard.retract
        values = dict(self.values)
        limit = self.params.delta_x_limit
        x = min(max(r.x, -limit), limit)
        rate = -self.safety_params.retract_speed if x < values["delta_x"] else 0.0
        values.update(t=t, delta_x=x, delta_xd=rate, f=f, e=values["f_r"] - f, f_dot=0.0, ec=0.0, u=0.0,
                      input_ok=0.0 if reason else 1.0, stale=float(self.guard.stale),
                      fault=float(bool(self.guard.fault)), dropped=float(self.guard.dropped))
        if not math.isfinite(sum(values.values())):
            values = {k: (v if math.isfinite(v) else 0.0) for k, v in values.items()}
        self.values = values
        return values

    def _numerical_fault(self, t: float) -> Dict[str, float]:
        limit = self.params.delta_x_limit
        x = min(max(self.values["delta_x"], -limit), limit)
        self.state = replace(strategies.initial_state(self.params), delta_x=x)
        values = dict(self.values)
        values.update(t=t, delta_x=x, delta_xd=0.0, fault=1.0, dropped=float(self.guard.dropped))
        self.values = values
        return values
