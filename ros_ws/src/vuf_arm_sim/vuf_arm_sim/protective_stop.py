"""The protective stop of arm_sim's drive: what a real arm's driver does when it must not go on.

A real driver does not hold a stale torque and does not push through a force limit: UR's
protective stop and libfranka's Cartesian force reflex stop the arm and latch until the user
clears them. arm_sim does the same (issue 17, DESIGN §3, §9). Three reasons engage it:

* **command timeout** (real-time mode only): no fresh torque command for `command_timeout`
  of wall time (default 10 ms, five 2 ms periods). Lockstep waits for its command as before;
  a missing one there is a counted miss after `lockstep_timeout`.
* **force reflex** (both modes, both backends): the TRUE contact force above `force_reflex`
  (default 60 N = 1.2 × the controller's default f_max of 50 N; the orchestrator and the core
  backend set it to 1.2 × the run's f_max, so arm_sim never imports the controller). It is
  checked at the end of every physics substep, not only once per period.
* **joint speed reflex**: a joint faster than its velocity limit (model.py), checked likewise.

Once engaged the stop is latched: commands are ignored, the joints are braked, the reason is
logged (ERROR) and on /diagnostics, and only arm_sim's ``~/reset`` (std_srvs/Trigger) clears it,
and only when the force and the joint speeds are back below their reflex limits.

**The brake** (`Plant.step` with ``StopGuard.braked``) is a powered damping hold, a stop of
category 2 as UR's protective stop: the drive holds the arm against gravity (G(q)) and damps
every joint with D = M(q)/τ_b, τ_b = `brake_time_constant` (default 1 ms):

    M q̈ + C q̇ + F(q̇) = −(M/τ_b) q̇ − J_xᵀ f          (gravity held by the drive)

so each joint velocity decays as exp(−t/τ_b) (integrated exactly, split after each substep).
It never throws the arm: the drive does no positive work, dE/dt = −2T/τ_b − q̇ᵀF(q̇) ≤ 0 for
E = kinetic + contact energy (the command's torque step is a step *to* a passive arm), and
the wall's stored force then pushes the tool out against the damping, slowly (time constant
~ m_x/(τ_b·k_e): 60 ms at k_e = 5·10⁴ N/m, seconds on soft surfaces): a compliant release
along the contact normal. Braking torques M q̇/τ_b stay within the joints' effort limits for
tool speeds up to ~0.1 m/s (m_x ≈ 1.3 kg at the start pose); a loop that rings faster gets a
harder stop than a motor could give, which is what a mechanical brake is for.

**Why the force stays bounded** (peak ≤ force_reflex + what one control period adds). Let the
tool press at normal speed v when f crosses force_reflex. (1) The crossing is found at the end
of the substep it happens in: in a period where f can reach the limit (f + k_e·v·dt·2 ≥ limit)
the plant takes `contact_substeps` (8) substeps, so the force gains at most k_e·v·dt/8 before
the brake acts. (2) Braked, the kinetic energy T decays at least as fast as exp(−2t/τ_b) (the
wall only takes energy out while the tool goes in), and |ẋ| ≤ v_T = sqrt(2T/m_x): the tool
goes in at most τ_b·v_T further. Together f_peak ≤ force_reflex + k_e·(v·dt/8 + τ_b·v_T),
which is ≤ force_reflex + k_e·v·dt (one control period's gain at that speed) when the arm's
kinetic energy is along the normal (v_T = v) and τ_b ≤ 7/8·dt (1 ms ≤ 1.75 ms at 2 ms). The
damping-only brake this replaces would not do: at k_e = 5·10⁴ N/m the wall alone stops a
1.3 kg tool in ~1/ω = 5 ms, ~2.5 periods, so f would rise ~2.5 periods' worth past the limit;
the controller's retract acts through Δx and the joint loop, too slow when that loop rings.
tests/vuf_arm_sim/test_protective_stop.py measures the bound on stiff walls with an unstable
gain set.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence, Tuple

COMMAND_TIMEOUT = "command timeout"
FORCE_REFLEX = "force reflex"
SPEED_REFLEX = "joint speed reflex"
REFLEX_RATIO = 1.2  # force_reflex = REFLEX_RATIO × the controller's f_max (DESIGN §9)


@dataclass(frozen=True)
class StopGuard:
    """What `Plant.step` needs of the stop: brake now, or watch the reflex limits."""

    braked: bool
    force_limit: float  # N, true contact force that trips the reflex
    speed_limits: Tuple[float, ...]  # rad/s per joint
    brake_time_constant: float  # s, τ_b


@dataclass(frozen=True)
class ProtectiveStop:
    """The latched stop: engaged or not, why and when (sim time), and how many times so far."""

    engaged: bool = False
    reason: str = ""
    t: float = math.nan
    count: int = 0


def engage(stop: ProtectiveStop, reason: str, t: float) -> ProtectiveStop:
    """Latch the stop (a stop already engaged keeps its first reason)."""
    if stop.engaged:
        return stop
    return ProtectiveStop(True, reason, t, stop.count + 1)


def force_reason(f: float, limit: float) -> str:
    return f"{FORCE_REFLEX}: contact force {f:.4g} N > force_reflex {limit:g} N"


def speed_reason(qd: Sequence[float], limits: Sequence[float]) -> str:
    """The reason naming the fastest joint over its limit, "" if none is."""
    over = [(abs(v) / lim, i, v, lim) for i, (v, lim) in enumerate(zip(qd, limits)) if abs(v) > lim]
    if not over:
        return ""
    _, i, v, lim = max(over)
    return f"{SPEED_REFLEX}: joint{i + 1} at {abs(v):.4g} rad/s > its limit {lim:g} rad/s"


def timeout_reason(age_s: float, timeout_s: float) -> str:
    return (f"{COMMAND_TIMEOUT}: no fresh torque command for {age_s * 1e3:.1f} ms "
            f"(command_timeout {timeout_s * 1e3:g} ms)")


def reset(stop: ProtectiveStop, f: float, qd: Sequence[float], guard: StopGuard) -> Tuple[ProtectiveStop, bool, str]:
    """~/reset: clear the stop if the force and every joint speed are below their reflex limits
    again (a reset into a tripping condition would only stop again). (stop, success, message)."""
    if not stop.engaged:
        return stop, True, "no protective stop engaged"
    if f > guard.force_limit:
        return stop, False, (f"not reset: contact force {f:.4g} N is still above force_reflex "
                             f"{guard.force_limit:g} N; protective stop stays engaged ({stop.reason})")
    fast = speed_reason(qd, guard.speed_limits)
    if fast:
        return stop, False, f"not reset: {fast}; protective stop stays engaged ({stop.reason})"
    return replace(stop, engaged=False, reason=""), True, f"protective stop cleared (was: {stop.reason})"
