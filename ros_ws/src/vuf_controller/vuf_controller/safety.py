"""Failing safe (DESIGN §9, issue 9): input screening, sim-time watchdogs, the retract ramp, the
latched force fault and the diagnostics throttle. Pure: numbers in, numbers out, no rclpy.

The impedance_controller node and the core backend run these through `ImpedanceStage`
(outer_loop.py), in the same order, so every safety action is part of a run's trace:

1. `screen_wrench`: a sample with a non-finite or implausible component (|value| >
   `f_plausible`) or a stamp not newer than the last good one is dropped; `supervise` counts
   it and holds the last good force.
2. `supervise`: a good force above `f_max`, or rising faster than `f_rate_max` between two
   good samples (an impact: the tool going into a stiff surface at speed), latches a fault
   (cleared only by `reset`); the last good force older than `input_timeout` (sim time) makes
   the input stale. Either one starts the retract: Δx ramps along −x at `retract_speed`, at least `retract_distance` and, while a
   measured force above the contact threshold says the tool still presses, further (down to
   −delta_x_limit). Δx never moves forward while retracting.
3. `watchdog`: a clock tick with no sample for `input_timeout` does the same without a sample.

`diagnostics_due` lets a node publish /diagnostics on every change of condition and at most
every `DIAGNOSTICS_EVERY_S` of sim time while one lasts: nothing at all in a healthy run.
`refuse_unknown_parameters` makes a node refuse a parameter name it does not declare (ROS
would ignore the typo silently).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Hashable, List, Optional, Sequence, Tuple

DIAGNOSTICS_EVERY_S = 1.0  # s of sim time between repeated reports of a lasting condition
OK, WARN, ERROR, STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels


def _p(default: float, lo: float, hi: float, unit: str, description: str) -> Any:
    return field(default=default, metadata={"range": (lo, hi), "unit": unit, "description": description})


@dataclass(frozen=True)
class SafetyParams:
    """Watchdog, plausibility and force limits of the impedance controller (ROS parameters of the
    same names)."""

    input_timeout: float = _p(0.05, 1e-3, 60.0, "s",
                              "sim time without a good wrench after which the input is stale "
                              "(retract along -x); default 50 ms")
    f_max: float = _p(50.0, 0.1, 1e4, "N", "contact force above which the controller retracts and "
                      "latches a fault until ~/reset (default 50 N; keep it above f_r)")
    f_rate_max: float = _p(5000.0, 1.0, 1e9, "N/s",
                           "a force rising faster than this between two good samples retracts and latches "
                           "a fault like f_max (default 5000 N/s: 0.5 m/s into 1e4 N/m; measured with the "
                           "default gains: <= 160 N/s on k_e <= 320 N/m, <= 3,400 N/s up to 1e4 N/m)")
    f_plausible: float = _p(1e4, 1.0, 1e9, "N or N*m",
                            "a wrench component beyond +-this is implausible: the sample is dropped "
                            "(default 1e4)")
    retract_speed: float = _p(0.05, 1e-4, 1.0, "m/s", "speed of the retract ramp of delta_x along -x "
                              "(default 0.05 m/s)")
    retract_distance: float = _p(0.02, 0.0, 1.0, "m", "the retract goes at least this far back from "
                                 "where it started, and on while the tool still presses (default 0.02 m)")

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "SafetyParams":
        """ValueError naming the field, its value and what was expected."""
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = f.metadata["range"]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or not lo <= value <= hi:
                raise ValueError(f"{f.name}={value!r}: expected a finite value in [{lo}, {hi}] "
                                 f"{f.metadata['unit']}")
        if self.f_plausible <= self.f_max:
            raise ValueError(f"f_plausible={self.f_plausible!r}: expected > f_max={self.f_max!r}")
        return self


@dataclass(frozen=True)
class Retract:
    """An active retract: started at sim time t0 from offset x0, now at x (m)."""

    t0: float
    x0: float
    x: float


@dataclass(slots=True)
class SafetyState:
    """What the supervisor carries between samples (treat as immutable: functions return new ones)."""

    f_held: float = 0.0                # N, last good force (held over dropped samples)
    t_good: Optional[float] = None     # s, sim time of the last good sample
    t_seen: Optional[float] = None     # s, sim time of the last sample, good or not
    dropped: int = 0
    t_dropped: float = -math.inf       # s, sim time of the last dropped sample
    drop_reason: str = ""
    fault: str = ""                    # the latched fault ("" = none)
    stale: bool = False
    retract: Optional[Retract] = None


def screen_wrench(t: float, values: Sequence[float], t_good: Optional[float], f_plausible: float) -> str:
    """Why the sample (force first) must be dropped, or "" when it is good."""
    if not math.isfinite(sum(values)) or max(values) > f_plausible or min(values) < -f_plausible:
        listed = [float(v) for v in values]
        if not all(math.isfinite(v) for v in listed):
            return f"non-finite wrench {listed}"
        return f"implausible wrench {listed} (|value| > f_plausible = {f_plausible:g})"
    if not math.isfinite(t):
        return f"non-finite stamp {t!r}"
    if t_good is not None and t <= t_good:
        return f"stamp t = {t:.6f} s not newer than the last good sample ({t_good:.6f} s)"
    return ""


def retract_offset(retract: Optional[Retract], t: float, x_now: float, pressing: bool,
                   params: SafetyParams, x_limit: float) -> Retract:
    """The retract ramp at sim time t: x0 - retract_speed*(t - t0), not below x0 - retract_distance
    unless the tool still presses (then not below -x_limit), and never forward."""
    if retract is None:
        return Retract(t, x_now, x_now)
    ramp = retract.x0 - params.retract_speed * (t - retract.t0)
    floor = -x_limit if pressing else max(retract.x0 - params.retract_distance, -x_limit)
    return Retract(retract.t0, retract.x0, min(retract.x, max(ramp, floor)))


def supervise(state: SafetyState, t: float, f: float, reason: str, x_now: float, params: SafetyParams,
              contact_force: float, x_limit: float) -> SafetyState:
    """One sample at sim time t with force f (N); `reason` from `screen_wrench` ("" = good).
    x_now: the controller's offset, where a retract starts."""
    dropped, t_dropped, drop_reason = state.dropped, state.t_dropped, state.drop_reason
    fault = state.fault
    if reason:
        dropped, t_dropped, drop_reason = dropped + 1, t, reason
        f_used = state.f_held
        t_good = t if state.t_good is None else state.t_good  # the first sample starts the clock
    else:
        f_used, t_good = f, t
        if not fault and f > params.f_max:
            fault = f"force {f:.4g} N > f_max {params.f_max:g} N at t = {t:.3f} s"
        elif not fault and state.t_good is not None and t > state.t_good:
            rate = (f - state.f_held) / (t - state.t_good)
            if rate > params.f_rate_max:
                fault = f"force rising at {rate:.4g} N/s > f_rate_max {params.f_rate_max:g} N/s at t = {t:.3f} s"
    stale = t - t_good > params.input_timeout
    retract = None
    if fault or stale:
        pressing = not reason and f > contact_force
        retract = retract_offset(state.retract, t, x_now, pressing, params, x_limit)
    return SafetyState(f_used, t_good, t, dropped, t_dropped, drop_reason, fault, stale, retract)


def watchdog(state: SafetyState, t: float, x_now: float, params: SafetyParams,
             x_limit: float) -> Optional[SafetyState]:
    """A clock tick at sim time t: the new state when no sample came for input_timeout (stale,
    retracting), else None (nothing to do; samples drive the controller)."""
    if state.t_seen is None or not t - state.t_seen > params.input_timeout:
        return None
    retract = retract_offset(state.retract, t, x_now, False, params, x_limit)
    return replace(state, stale=True, retract=retract)


def reset(state: SafetyState, params: SafetyParams) -> Tuple[SafetyState, bool, str]:
    """~/reset: clear a latched fault if the input is fresh and the force is below f_max again.
    Returns (state, success, message)."""
    if not state.fault:
        return state, True, "no fault latched"
    if state.stale:
        return state, False, f"not reset: wrench input is stale; fault stays latched ({state.fault})"
    if state.f_held > params.f_max:
        return state, False, (f"not reset: force {state.f_held:.4g} N is still above f_max {params.f_max:g} N; "
                              f"fault stays latched")
    return replace(state, fault=""), True, f"fault cleared (was: {state.fault})"


def status(state: SafetyState, t: float, params: SafetyParams) -> Tuple[int, str]:
    """(level, message) of the controller's /diagnostics status at sim time t."""
    if state.fault:
        return ERROR, f"FAULT latched: {state.fault}; retracting along -x until ~/reset"
    if state.stale:
        age = t - state.t_good if state.t_good is not None else 0.0
        return STALE, (f"STALE: no good wrench for {age * 1e3:.0f} ms of sim time (input_timeout "
                       f"{params.input_timeout * 1e3:g} ms); retracting along -x")
    if t - state.t_dropped < DIAGNOSTICS_EVERY_S:
        return WARN, f"dropped {state.dropped} wrench samples; last: {state.drop_reason}"
    return OK, "ok"


@dataclass(frozen=True)
class DiagnosticsGate:
    """The condition last reported (None = healthy) and when."""

    key: Hashable = None
    t: float = -math.inf


def diagnostics_due(gate: DiagnosticsGate, t: float, key: Hashable) -> Tuple[DiagnosticsGate, bool]:
    """Report when the condition `key` changes (None = healthy), and every DIAGNOSTICS_EVERY_S of
    sim time while it is not None."""
    if key == gate.key and (key is None or t - gate.t < DIAGNOSTICS_EVERY_S):
        return gate, False
    return DiagnosticsGate(key, t), True


def unknown_parameters(given: Sequence[str], declared: Sequence[str]) -> List[str]:
    """Names given to a node (command line, params file) that it does not declare, each with the
    nearest declared name: a typo that ROS would otherwise ignore silently."""
    known = sorted(set(declared))
    out = []
    for name in sorted(set(given) - set(known)):
        near = difflib.get_close_matches(name, known, n=1)
        out.append(f"{name!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    return out


def refuse_unknown_parameters(node: Any) -> None:
    """ValueError naming every parameter given to `node` that it does not declare (call after
    every declaration, publishers included: QoS overrides are declared with them)."""
    unknown = unknown_parameters(getattr(node, "_parameter_overrides", {}), getattr(node, "_parameters", {}))
    if unknown:
        raise ValueError(f"{node.get_name()}: unknown parameter(s) {', '.join(unknown)}; "
                         f"`ros2 param list` shows the declared ones")
