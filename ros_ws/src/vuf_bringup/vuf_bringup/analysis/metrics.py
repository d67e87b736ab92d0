"""Force-tracking metrics of one run (DESIGN §7, ``metrics.json``).

Besides DESIGN §7's keys the force block has ``peak_force_N`` (max f over the run),
``samples_out_of_contact`` (samples with f <= 0 after the first contact; None if never touched)
and ``contact_dip_N`` (the smooth-contact measure of DESIGN §10: see `contact_dip`).
The caller adds scenario, strategy, backend, dt, duration_s, wall_time_s and real_time_factor;
this module computes ``contact_time_s`` and the ``force`` block from a force trace f(t) and the
desired force f_r. `run_force_metrics` takes the TRUE contact force (/contact/wrench force.x)
for ``force`` (what the task achieved) and adds ``force_measured`` (the same block on the
sensor's reading, /ft_sensor/wrench: what the controller saw) and ``force_source``; a bag from
before issue 18 has no /contact/wrench and is measured on the sensor (``force_source`` says so). Undefined values (no contact, an empty
window) are None (JSON null), never NaN.

`health_metrics` turns arm_sim's final /diagnostics report into the run's health: protective
stops (count and reason; a run that needed one has ``failed`` set) and, in real-time mode,
whether the graph kept up (in-time share, missed commands, overloaded 1 s windows).
`peak_metrics` adds the fastest joint against its velocity limit (the peak force is in the force
blocks, true and measured).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

ArrayLike = Union[float, np.ndarray, list]


@dataclass(frozen=True)
class MetricsParams:
    error_window_delay_s: float = field(default=2.0, metadata={
        "range": (0.0, 1e6), "unit": "s",
        "description": "RMS and max errors are taken over t >= contact + this delay"})
    steady_state_fraction: float = field(default=0.2, metadata={
        "range": (1e-6, 1.0), "unit": "",
        "description": "steady-state error is the mean of f_r - f over this last fraction of the run"})
    settle_rel_tol: float = field(default=0.02, metadata={
        "range": (0.0, 1.0), "unit": "",
        "description": "settling band, relative part: |f_r - f| <= max(rel * |f_r|, abs)"})
    settle_abs_tol_N: float = field(default=0.1, metadata={
        "range": (0.0, 1e6), "unit": "N", "description": "settling band, absolute floor"})

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = f.metadata["range"]
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{f.name}={value!r}: expected a number in [{lo}, {hi}] {f.metadata['unit']}")


def _trace(series: Mapping[str, Any], f_r: ArrayLike):
    if "t" not in series or "force" not in series:
        raise KeyError(f"series needs 't' and 'force'; it has {sorted(series)}")
    t = np.asarray(series["t"], dtype=float).ravel()
    f = np.asarray(series["force"], dtype=float).ravel()
    if t.shape != f.shape:
        raise ValueError(f"'t' has {t.size} samples but 'force' has {f.size}")
    ref = np.broadcast_to(np.asarray(f_r, dtype=float), t.shape) if np.ndim(f_r) == 0 else \
        np.asarray(f_r, dtype=float).ravel()
    if ref.shape != t.shape:
        raise ValueError(f"f_r has {ref.size} samples but 't' has {t.size}: give a scalar or one per sample")
    for name, values in (("t", t), ("force", f), ("f_r", ref)):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} holds {int(np.sum(~np.isfinite(values)))} non-finite values")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise ValueError("'t' is not sorted: metrics need samples in time order")
    return t, f, ref


def contact_time(t: np.ndarray, f: np.ndarray) -> Optional[float]:
    """Time of the first sample with f > 0, None if the tool never touches."""
    touching = np.flatnonzero(f > 0.0)
    return float(t[touching[0]]) if touching.size else None


def settling_time(t: np.ndarray, error: np.ndarray, band: np.ndarray, t_contact: float) -> Optional[float]:
    """Time after contact from which |error| <= band holds to the end (None if never)."""
    after = t >= t_contact
    outside = np.flatnonzero(after & (np.abs(error) > band))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == t.size - 1:
        return None
    return float(t[last + 1] - t_contact)


def contact_dip(f: np.ndarray, ref: np.ndarray) -> float:
    """Largest fall of the force below its own running maximum between first touch (f[0]) and
    the first sample at f_r: 0 for a force that rises monotonically to f_r (DESIGN §10's smooth
    contact); up to the end when f_r is never reached."""
    reached = np.flatnonzero(f >= ref)
    rise = f[: reached[0] + 1] if reached.size else f
    return float(np.max(np.maximum.accumulate(rise) - rise)) if rise.size else 0.0


def _none_if_empty(values: np.ndarray, reduce) -> Optional[float]:
    return float(reduce(values)) if values.size else None


def compute_metrics(series: Mapping[str, Any], f_r: ArrayLike,
                    params: MetricsParams = MetricsParams()) -> Dict[str, Any]:
    """``contact_time_s`` and the ``force`` block of metrics.json from series['t'], series['force'].

    `f_r` is the desired force: a scalar, or one value per sample of series['t'].
    """
    t, f, ref = _trace(series, f_r)
    error = ref - f
    force: Dict[str, Any] = {"rms_error_N": None, "max_abs_error_N": None, "steady_state_error_N": None,
                             "overshoot_N": None, "settling_time_s": None, "peak_force_N": None,
                             "samples_out_of_contact": None, "contact_dip_N": None}
    result: Dict[str, Any] = {"contact_time_s": None, "force": force, "samples": int(t.size)}
    if t.size == 0:
        return result
    span = t[-1] - t[0]
    last = t >= t[-1] - params.steady_state_fraction * span
    force["steady_state_error_N"] = float(np.mean(error[last]))
    force["final_force_N"] = float(np.mean(f[last]))
    force["overshoot_N"] = max(0.0, float(np.max(f - ref)))
    force["peak_force_N"] = float(np.max(f))
    t_contact = contact_time(t, f)
    result["contact_time_s"] = t_contact
    if t_contact is None:
        return result
    # contact as contact_time defines it (f > 0); a sample at f <= 0 after first touch lost it
    after = t >= t_contact
    force["samples_out_of_contact"] = int(np.count_nonzero(f[after] <= 0.0))
    force["contact_dip_N"] = contact_dip(f[after], ref[after])
    window = error[t >= t_contact + params.error_window_delay_s]
    force["rms_error_N"] = _none_if_empty(window, lambda e: np.sqrt(np.mean(e * e)))
    force["max_abs_error_N"] = _none_if_empty(window, lambda e: np.max(np.abs(e)))
    band = np.maximum(params.settle_rel_tol * np.abs(ref), params.settle_abs_tol_N)
    force["settling_time_s"] = settling_time(t, error, band, t_contact)
    return result


def run_force_metrics(series: Mapping[str, Any], f_r: ArrayLike,
                      params: MetricsParams = MetricsParams()) -> Dict[str, Any]:
    """`compute_metrics` on the true contact force (series 'contact_t', 'force_true') with
    ``force_measured`` on the sensor's (series 't', 'force'), or on the sensor's alone when the
    bag has no true force. A per-sample f_r goes with the sensor's time axis; both traces must
    then have the same length."""
    measured = compute_metrics(series, f_r, params)
    true_t = np.asarray(series.get("contact_t", []), dtype=float)
    if true_t.size == 0:
        measured["force_source"] = "/ft_sensor/wrench"
        return measured
    result = compute_metrics({"t": true_t, "force": series["force_true"]}, f_r, params)
    result["force_source"] = "/contact/wrench"
    result["force_measured"] = measured["force"]
    return result


OVERLOADED_BELOW = 0.999  # in-time share under which a real-time run reports an overload (DESIGN §10)


def _int(values: Mapping[str, str], key: str) -> int:
    return int(values.get(key, "0") or 0)


def health_metrics(report: Mapping[str, str], mode: str) -> Dict[str, Any]:
    """``protective_stops``, ``protective_stop_reason``, ``failed`` and (real time) the
    ``realtime`` block from arm_sim's last /diagnostics values (strings, as DiagnosticStatus
    carries them). An empty report (no diagnostics recorded) fails the run: nothing is assumed."""
    if not report:
        return {"protective_stops": None, "protective_stop_reason": "", "failed": True,
                "failure": "no arm_sim diagnostics in the bag"}
    stops = _int(report, "protective_stops")
    out: Dict[str, Any] = {"protective_stops": stops, "protective_stop_reason": report.get("protective_stop", ""),
                           "failed": stops > 0, "failure": f"protective stop: {report.get('protective_stop', '')}"
                           if stops else ""}
    if mode == "realtime":
        steps = max(_int(report, "step"), 1)
        in_time = _int(report, "in_time")
        share = in_time / steps
        windows, overloaded = _int(report, "windows"), _int(report, "overloaded_windows")
        out["realtime"] = {
            "steps": steps, "in_time_share": round(share, 5), "deadline_misses": steps - in_time,
            "missed_commands": _int(report, "missed_commands"), "overrun_steps": _int(report, "overrun_steps"),
            "windows": windows, "overloaded_windows": overloaded,
            "worst_window_in_time": float(report.get("worst_window_in_time", "nan")),
            "scheduling": report.get("scheduling", ""), "overloaded": share < OVERLOADED_BELOW or overloaded > 0}
    return out


def peak_metrics(series: Mapping[str, Any], velocity_limits: np.ndarray) -> Dict[str, Any]:
    """``peak_joint_speed``: the largest |q̇_i| / limit_i over the run, with the joint and its
    speed, from series['joint_velocity'] (N×n); None without joint states."""
    out: Dict[str, Any] = {"peak_joint_speed": None}
    qd = np.asarray(series.get("joint_velocity", np.zeros((0, 0))), dtype=float)
    if qd.ndim == 2 and qd.size and qd.shape[1] == len(velocity_limits):
        ratio = np.abs(qd) / np.asarray(velocity_limits, dtype=float)
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        out["peak_joint_speed"] = {"joint": int(j) + 1, "rad_s": float(abs(qd[k, j])),
                                   "limit_rad_s": float(velocity_limits[j]), "ratio": float(ratio[k, j])}
    return out
