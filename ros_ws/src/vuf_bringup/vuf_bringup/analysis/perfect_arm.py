"""A controller on a perfect arm against a moving surface: what the control law alone does.

The tool is exactly where the controller commands it (x = delta_x, no arm, no inner loop) and
the surface is a spring of stiffness k_e at x_e(t) = gap + v_s t (v_s < 0: it comes toward the
tool, as the incline does at 5.1 mm/s). The controller is the one every backend steps
(`vuf_controller.strategies.step`) with the scenario's parameters; it is given the tool's
measured position (here the command itself) as the nodes give it /ee_pose's, unless
`measured=False` (``--no-position``: the controller without it, as with ``ft.tool_pose`` off). `ideal_contact` solves the
constant-impedance case on a resting wall exactly; this one steps any strategy, so that an
overshoot on the arm can be split into the law's own (here) and the arm's (the difference).

    python -m vuf_bringup.analysis.perfect_arm incline 9587 1.0 --set controller.bandwidth_tau=0
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Sequence

from vuf_controller import strategies


@dataclass(frozen=True)
class PerfectArmRun:
    contact_time_s: float      # first sample in contact (nan: never touched)
    peak_force_N: float
    overshoot_N: float         # peak - f_r, >= 0
    samples_out_of_contact: int  # after the first contact
    final_force_N: float


def run(params, k_e: float, v_s: float, gap: float = 0.004, duration: float = 6.0,
        dt: float = 0.002, measured: bool = True) -> PerfectArmRun:
    """Step `params`' strategy for `duration` against x_e(t) = gap + v_s t (see module doc)."""
    if not (k_e > 0.0 and gap > 0.0 and duration > 0.0 and dt > 0.0):
        raise ValueError(f"perfect_arm.run needs k_e, gap, duration, dt > 0 (got {k_e}, {gap}, {duration}, {dt})")
    state = strategies.initial_state(params)
    f, peak, t_contact, lost = 0.0, 0.0, None, 0
    x = state.delta_x  # where the tool is when f is read
    for i in range(int(round(duration / dt))):
        t = (i + 1) * dt  # the surface where the tool is after this step
        inputs = strategies.ControllerInputs(f=f, x_tool=x if measured else math.nan)
        state, _ = strategies.step(state, inputs, params, dt)
        x = state.delta_x
        penetration = x - (gap + v_s * t)
        f = k_e * penetration if penetration > 0.0 else 0.0
        if t_contact is None and f > 0.0:
            t_contact = t
        if t_contact is not None:
            peak = max(peak, f)
            lost += f <= 0.0
    return PerfectArmRun(float("nan") if t_contact is None else t_contact, peak, max(0.0, peak - params.f_r),
                         lost, f)


def main(argv: Sequence[str] = None) -> int:
    from vuf_bringup import scenario as scenarios

    parser = argparse.ArgumentParser(prog="python -m vuf_bringup.analysis.perfect_arm", description=__doc__.split("\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("k_e", type=float, help="surface stiffness, N/m")
    parser.add_argument("f_r", type=float, help="desired force, N")
    parser.add_argument("--v-s", type=float, default=-1.8 / 350.0, help="surface rate, m/s (default: the incline's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--no-position", action="store_true",
                        help="do not give the controller the tool's position (no surface fit)")
    args = parser.parse_args(argv)
    sc = scenarios.load(args.scenario, [f"environment.k_e={args.k_e}", f"task.f_r={args.f_r}"] + args.set)
    r = run(sc.controller, args.k_e, args.v_s, dt=sc.run.dt, measured=not args.no_position)
    print(f"{sc.controller.strategy}: k_e {args.k_e:g} N/m, f_r {args.f_r:g} N, surface {1e3 * args.v_s:+.2f} mm/s: "
          f"peak {r.peak_force_N:.3f} N, overshoot {r.overshoot_N:.3f} N ({100 * r.overshoot_N / args.f_r:.0f} %), "
          f"{r.samples_out_of_contact} samples out of contact, final {r.final_force_N:.3f} N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
