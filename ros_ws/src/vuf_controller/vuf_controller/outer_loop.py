"""The impedance controller as the graph runs it: one force sample in, one offset and one
labelled state out. The impedance_controller node and the core backend both use it, so the
safety logic (`safety.py`) runs in the same order in both backends:

    screen the sample → zeroing / tool gravity compensation (ft_compensation.py) → supervise
    (hold, latch, stale) → strategy step, hold while zeroing, or retract → output check

While a fault is latched or the input is stale the strategy is not stepped (its integrators
would wind up on a force that is not there); Δx follows the retract ramp. When the input is
fresh again (or the fault was reset) the strategy restarts from its initial state at the
retracted Δx. While the sensor is being zeroed (start-up, ~/zero_ft) the strategy is not stepped and Δx is
held: a real controller tares its sensor standing still, and a strategy stepped on a force
that is not yet known would move the tool. Nothing non-finite or out of bounds leaves `step`: a non-finite strategy result
or |Δx| > delta_x_limit keeps the last good Δx and restarts the strategy there (`fault` = 1
for that sample).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from vuf_msgs_py.jit import kernel
from vuf_msgs_py.state_layout import IMPEDANCE_STATE_LABELS, STRATEGY_IDS

from . import ft_compensation as ft
from . import safety, strategies
from .ft_compensation import FtParams
from .params import ControllerParams

_FT_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_EYE = np.eye(3)


@kernel
def rotation_code(R):
    """0: R has a non-finite entry; 1: not orthonormal (R R^T = I within np.allclose's
    atol = 1e-6, rtol = 1e-5) with det +1; 2: a proper rotation."""
    for i in range(3):
        for j in range(3):
            if math.isinf(R[i, j]) or math.isnan(R[i, j]):
                return 0
    for i in range(3):
        for j in range(3):
            target = 1.0 if i == j else 0.0
            if not abs(R[i, 0] * R[j, 0] + R[i, 1] * R[j, 1] + R[i, 2] * R[j, 2] - target) <= 1e-6 + 1e-5 * target:
                return 1
    det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1]) - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
           + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
    return 1 if det < 0.0 else 2


def _screen_rotation(R: np.ndarray) -> str:
    """Why the tool rotation cannot be used ("" = it can): a finite proper rotation (3, 3).
    (A kernel: numpy's allclose and det cost ~40 us a sample on a 3 x 3.)"""
    code = rotation_code(R) if R.shape == (3, 3) else 0
    if code == 0:
        return f"bad tool rotation {R.tolist()}: expected a finite 3x3 matrix"
    if code == 1:
        return "bad tool rotation: not orthonormal with det +1 (a non-unit /ee_pose quaternion?)"
    return ""


_FT_NAMES = ("f_measured", "ft_zeroing", "ft_zeroings",
             *(name for a in _FT_AXES for name in (f"ft_bias_{a}", f"ft_weight_{a}")))


# the labels of a stepped sample's values, in the order `step` builds them (the strategy's
# output, then the stage's, then the F/T ones): the core backend's compiled steps build them so
STEP_VALUE_NAMES = (*strategies.VALUE_NAMES, "t", "strategy_id", "stale", "dropped", *_FT_NAMES)


def _ft_values(out: ft.FtOutput, f_measured: float, zeroings: int) -> Dict[str, float]:
    """The F/T labels of /impedance/state from one compensation step."""
    b, w = out.bias.tolist(), out.weight.tolist()
    return dict(zip(_FT_NAMES, (float(f_measured), float(out.zeroing), float(zeroings), b[0], w[0], b[1], w[1],
                                b[2], w[2], b[3], w[3], b[4], w[4], b[5], w[5])))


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

    def __init__(self, params: ControllerParams, safety_params: Optional[safety.SafetyParams] = None,
                 ft_params: Optional[FtParams] = None) -> None:
        self.params = params
        self.safety_params = safety_params or safety.SafetyParams()
        self.ft_params = ft_params or FtParams()
        self.ft_state = ft.initial_state(self.ft_params)
        self.ft_event = ""  # what the last sample did to a zeroing window ("" = nothing)
        self._ft_values: Dict[str, float] = {}  # the F/T labels of the last good sample
        self.state = strategies.initial_state(params)
        self.guard = safety.SafetyState()
        self.values = _rest_values(params)  # the last output (the template while retracting)
        self.values.update(ft_zeroing=float(self.ft_state.pending > 0))
        self._stepped = False  # has the strategy made a step (its d and k, not the parameters')?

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

    def step(self, t: float, f: float, dt: float, wrench: Optional[Sequence[float]] = None,
             rotation: Optional[np.ndarray] = None, x_tool: float = math.nan) -> Dict[str, float]:
        """Eq. 1 / Eq. 30 for one sample of the measured force f (N) at sim time t (s); `wrench`
        (force then torque, base axes, f = wrench[0]) is screened whole when given, else f alone.
        `rotation` (3, 3): the sensor (tool0) frame → base at this sample; None = base axes.
        The compensated force (ft_compensation.py) is what the strategy and the safety see."""
        sp = self.safety_params
        screened = (f,) if wrench is None else wrench
        reason = safety.screen_wrench(t, screened, self.guard.t_good, sp.f_plausible)
        R = _EYE if rotation is None else np.asarray(rotation, dtype=float)
        if not reason:
            reason = _screen_rotation(R)
        f_measured = f
        self.ft_event = ""
        if not reason:
            w = np.array(screened if wrench is not None else (f, 0.0, 0.0, 0.0, 0.0, 0.0), dtype=float)
            self.ft_state, ft_out = ft.step(self.ft_state, ft.FtInputs(w, R), self.ft_params, dt)
            self.ft_event = ft_out.event
            f = float(ft_out.wrench[0])
            self._ft_values = _ft_values(ft_out, f_measured, self.ft_state.zeroings)
        before = self.guard
        self.guard = guard = safety.supervise(before, t, f, reason, self.values["delta_x"], sp,
                                              self.params.contact_force, self.params.delta_x_limit)
        if guard.retract is not None:
            return self._retracting(t, guard.f_held, reason)
        if before.retract is not None:  # fresh input again, or the fault was reset
            self.state = replace(strategies.initial_state(self.params), delta_x=before.retract.x)
        if self.ft_state.pending or self.ft_event.startswith("zeroed"):  # taring: Δx held
            return self._holding(t, guard.f_held, reason)
        inputs = strategies.ControllerInputs(f=guard.f_held, x_tool=x_tool)
        try:
            self.state, out = strategies.step(self.state, inputs, self.params, dt)
        except (ArithmeticError, ValueError):  # a corrupted state (ftsmc's table lookup raises on NaN)
            return self._numerical_fault(t)
        self._stepped = True
        values = self._strategy_values(t, out, reason)
        limit = self.params.delta_x_limit
        if not math.isfinite(sum(values.values())) or not -limit <= values["delta_x"] <= limit:
            return self._numerical_fault(t)
        self.values = values
        return values

    def _strategy_values(self, t: float, out: strategies.ControllerOutput, reason: str) -> Dict[str, float]:
        values = out.values()
        strategy_id = STRATEGY_IDS.get(out.strategy, STRATEGY_IDS[self.params.strategy])
        values.update(t=t, strategy_id=float(strategy_id), stale=0.0, dropped=float(self.guard.dropped),
                      **self._ft_values)
        if reason:
            values["input_ok"] = 0.0
        return values

    def adopt(self, t: float, f: float, f_measured: float, ft_out: ft.FtOutput, state: strategies.ControllerState,
              out: strategies.ControllerOutput) -> None:
        """What `step` leaves after a good sample at sim time t (compensated force f, measured
        f_measured; F/T not zeroing) that passed every check, when that sample (and the ones
        before it) was stepped outside this object: the core backend's compiled steps
        (vuf_bringup.core_kernel), which hand back only while nothing but that happens."""
        self.ft_event = ""
        self._ft_values = _ft_values(ft_out, f_measured, self.ft_state.zeroings)
        # what supervise returns for a good sample below f_max and f_rate_max, no fault, not stale
        self.guard = replace(self.guard, f_held=f, t_good=t, t_seen=t)
        self.state = state
        self._stepped = True
        self.values = self._strategy_values(t, out, "")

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

    def zero_ft(self) -> Tuple[bool, str]:
        """~/zero_ft: start a zeroing window unless the tool is in contact (the last compensated
        force above contact_force, or a fault's retract still running): (accepted, message)."""
        f, limit = self.values["f"], self.params.contact_force
        in_contact = f"f = {f:.3f} N > contact_force {limit:g} N" if f > limit else ""
        if not in_contact and self.guard.retract is not None:
            in_contact = "retracting (fault or stale input): wait until the retract is over"
        self.ft_state, ok, message = ft.request_zero(self.ft_state, self.ft_params, in_contact)
        return ok, message

    def reset(self) -> Tuple[bool, str]:
        """~/reset: clear a latched fault (see `safety.reset`)."""
        self.guard, ok, message = safety.reset(self.guard, self.safety_params)
        return ok, message

    def status(self, t: float) -> Tuple[int, str]:
        return safety.status(self.guard, t, self.safety_params)

    def _holding(self, t: float, f: float, reason: str) -> Dict[str, float]:
        """A sample of a zeroing window: the strategy is not stepped, Δx stays where it is. The
        labels are the parameters in force (f_r; d, k and the strategy until its first step), so
        that a change made during the window shows at once, as it does after it."""
        values = dict(self.values)
        p = self.params
        if not self._stepped:
            values.update(d=p.d, k=p.k, strategy_id=float(STRATEGY_IDS[p.strategy]))
        values.update(t=t, delta_xd=0.0, f=f, f_r=p.f_r, e=p.f_r - f, f_dot=0.0, ec=0.0,
                      input_ok=0.0 if reason else 1.0, stale=0.0, fault=float(bool(self.guard.fault)),
                      dropped=float(self.guard.dropped), **self._ft_values)
        self.values = values
        return values

    def _retracting(self, t: float, f: float, reason: str) -> Dict[str, float]:
        r = self.guard.retract
        values = dict(self.values)
        values.update(self._ft_values)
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
