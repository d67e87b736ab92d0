"""The core backend's three stages stepped without a bag: force traces of a scenario for the
controller tests (the same objects `vuf_bringup.core_backend.run_core` steps, in its order)."""
from __future__ import annotations

import dataclasses
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from vuf_arm_sim.simulation import ArmSimulation, SimParams
from vuf_bringup import scenario as scenarios
from vuf_bringup.core_backend import controller_pose
from vuf_bringup.orchestrator import force_reflex, initial_positions
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_controller.outer_loop import ImpedanceStage
from vuf_description.urdf import urdf_text
from vuf_msgs_py import messages

SERIES = ("d", "k", "k_a", "u", "delta_x", "delta_d", "f_r", "fault")


def run(name: str, overrides: Sequence[str] = (), strategy: Optional[str] = None, duration: Optional[float] = None,
        f_r_step: Optional[Tuple[float, float]] = None) -> Dict[str, np.ndarray]:
    """Traces t, f (true contact force), f_meas and SERIES; `f_r_step` = (t, new f_r) changes the
    controller's f_r mid-run as `vuf param set` would."""
    s = scenarios.load(name, list(overrides), strategy=strategy, duration=duration)
    run_params = s.run
    stage = ImpedanceStage(s.controller, ft_params=s.ft)
    sim = ArmSimulation(s.plant_params(), SimParams(dt=run_params.dt, duration=run_params.duration,
                                                    initial_positions=tuple(initial_positions(s)),
                                                    force_reflex=force_reflex(stage.safety_params)))
    inner = InnerLoop.from_urdf(urdf_text(s.plant.arm))
    inner_params = InnerLoopParams(s.reference_params(), s.pid, s.ik)
    inner_state = InnerLoopState()
    n = s.steps
    out = {key: np.zeros(n) for key in ("t", "f", "f_meas") + SERIES}
    i = 0
    while not sim.finished:
        t = messages.seconds(sim.t_ns)
        if f_r_step is not None and t >= f_r_step[0] and stage.params.f_r != f_r_step[1]:
            stage.params = dataclasses.replace(stage.params, f_r=f_r_step[1])
        w = sim.output.wrench
        rotation, x_tool = controller_pose(messages.quaternion_from_matrix(sim.output.tool_rotation),
                                           sim.output.tool_position, s.ft.tool_pose)
        values = stage.step(t, float(w[0]), run_params.dt, w.tolist(), rotation, x_tool)
        inner_state, io = inner.step(inner_state, InnerLoopInputs(t, sim.output.q, sim.output.qd, values["delta_x"]),
                                     inner_params, run_params.dt)
        out["t"][i], out["f"][i], out["f_meas"][i] = t, sim.output.f, w[0]
        for key in SERIES:
            out[key][i] = values[key]
        sim.advance(np.asarray(io.tau))
        i += 1
    return out


def after_first_contact(trace: Dict[str, np.ndarray]) -> int:
    """Index of the first sample in contact (ValueError if the tool never touched)."""
    touching = np.flatnonzero(trace["f"] > 0.0)
    if touching.size == 0:
        raise ValueError("the tool never touched the surface")
    return int(touching[0])
