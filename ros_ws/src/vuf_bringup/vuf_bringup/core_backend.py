"""The core backend: the graph's three stages stepped in one process, no ROS graph.

The same objects the nodes run (`ArmSimulation`, `ImpedanceStage`, `InnerLoop` built from the
URDF text arm_sim publishes), fed with the numbers the nodes read from their messages (a
float64 survives CDR bit for bit, so the stages take them without the bytes). Stretches of
ordinary steps run in one compiled call (`fused_steps`, `core_kernel`: the kernels the objects
call, ~18 µs a step where the objects take ~120), handing every other step (start-up zeroing,
a fault, a trip, a diagnostics step) back to the objects with the state they would have; every message
recorded with the bytes the nodes publish: a step's ten messages are one row of numbers, encoded
256 steps at a time by `vuf_msgs_py.cdr_batch` (the layouts of `vuf_msgs_py.cdr`, which the
nodes publish with; the same bytes, tests/vuf_msgs_py/test_cdr_batch.py) and written in the
graph's order to the same kind of bag (`BagWriter.write_steps`, in this process: ~1 µs a
message, the chunks' compression included; docs/benchmarks.md bench_bag_writer): the analysis
tools cannot tell the backends apart, and the force traces are equal sample for
sample (tests/vuf_bringup/test_run_backends.py compares the bags message for message).
"""
from __future__ import annotations

import math
import operator
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Optional

import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from vuf_arm_sim.simulation import ArmSimulation, SimParams
from vuf_description.model import JOINT_NAMES
from vuf_description.urdf import urdf_text
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_controller.outer_loop import ImpedanceStage
from vuf_msgs_py import cdr_batch, messages, state_layout, topics
from vuf_msgs_py.messages import quaternion_from_matrix

from .bag.writer import BagWriter
from .fused_steps import FusedSteps
from .orchestrator import force_reflex, initial_positions
from .scenario import Scenario
from .step_batch import StepBatch
from .stop_signals import deferred_stop_signals

DIAGNOSTICS_EVERY_S = 1.0


@dataclass
class CoreRunResult:
    bag_dir: Path
    wall_time_s: float
    steps: int
    counts: Dict[str, int]
    fused_steps: int = 0  # of `steps`, those run in core_kernel's stretches


def run_core(scenario: Scenario, out_dir: Path, progress: Optional[Callable[[float], None]] = None,
             fused: bool = True) -> CoreRunResult:
    """Run the scenario; `fused`: ordinary steps in core_kernel's compiled stretches (the same
    bag byte for byte as without: tests/vuf_bringup/test_fused_steps.py), the others through the
    stage objects one by one."""
    start = time.monotonic()  # the wall time counts the set-up (tables, kernels, writer) too
    run = scenario.run
    # Ctrl-C or SIGTERM between steps (and after the set-up), never inside rclpy's C++ or a
    # kernel's load (stop_signals)
    with deferred_stop_signals() as stop:
        stage = ImpedanceStage(scenario.controller, ft_params=scenario.ft)
        sim = ArmSimulation(scenario.plant_params(), SimParams(dt=run.dt, duration=run.duration,
                                                               initial_positions=tuple(initial_positions(scenario)),
                                                               force_reflex=force_reflex(stage.safety_params)))
        urdf = urdf_text(scenario.plant.arm)  # what arm_sim publishes and ik_pid builds its model from
        inner = InnerLoop.from_urdf(urdf)
        inner_params = InnerLoopParams(scenario.reference_params(), scenario.pid, scenario.ik)
        inner_state = InnerLoopState()
        bag_dir = Path(out_dir) / "bag"
        writer = BagWriter(bag_dir)
        writer.add_graph_topics()
        write = _writer(writer)
        write(topics.ROBOT_DESCRIPTION, String(data=urdf), 0)
        steps = StepBatch(writer, _slots(len(sim.output.q)))
        state_values = operator.itemgetter(*state_layout.IMPEDANCE_STATE_LABELS)
        diag_every = max(1, int(round(DIAGNOSTICS_EVERY_S / run.dt)))
        last_report = 0.0
        stretches = FusedSteps(sim, stage, inner, inner_params, steps, diag_every, on_trip=lambda s: steps.insert(
            topics.DIAGNOSTICS, serialize_message(_diagnostics(s)), s.t_ns)) if fused else None
        try:
            while not sim.finished:
                if stretches is not None:
                    inner_state = stretches.stretch(inner_state)
                    if sim.finished:
                        break
                t_ns, out = sim.t_ns, sim.output
                # arm_sim: the state of step k
                w = tuple(out.wrench.tolist())
                p = out.tool_position.tolist()
                quaternion = quaternion_from_matrix(out.tool_rotation)
                q, qd = tuple(out.q.tolist()), tuple(out.qd.tolist())
                if sim.k % diag_every == 0:
                    steps.insert(topics.DIAGNOSTICS, serialize_message(_diagnostics(sim)), t_ns, before=topics.OFFSET)
                # impedance_controller: the numbers the node decodes from the wrench (and pose) → offset and state
                rotation, x_tool = controller_pose(quaternion, p, scenario.ft.tool_pose)
                values = stage.step(messages.seconds(t_ns), w[0], run.dt, w, rotation, x_tool)
                delta_x = values["delta_x"]
                # ik_pid: joint state + offset → torque
                inputs = InnerLoopInputs(messages.seconds(t_ns), q, qd, delta_x)
                inner_state, io = inner.step(inner_state, inputs, inner_params, run.dt)
                tau = np.array(io.tau, dtype=np.float64)  # as arm_sim decodes the command: float64, its own copy
                # the step's messages, in the order of _slots
                steps_values = (*w, *p, *quaternion, *q, *qd, *out.tau.tolist(), out.x_e, p[1], p[2],
                                *out.wrench_true.tolist(), delta_x, 0.0, 0.0, *state_values(values),
                                *tau.tolist(), *io.p_ref.tolist(), *quaternion_from_matrix(io.R_ref))
                # arm_sim: integrate with the command, as received
                stops = sim.stop.count
                sim.advance(tau)
                if sim.stop.count != stops:  # reported at once, as the node does
                    steps.insert(topics.DIAGNOSTICS, serialize_message(_diagnostics(sim)), sim.t_ns)
                steps.step(t_ns, steps_values)
                if progress and time.monotonic() - last_report > 0.2:
                    progress(messages.seconds(sim.t_ns))
                    last_report = time.monotonic()
                stop.check()
            steps.flush()
            write(topics.DIAGNOSTICS, _diagnostics(sim), sim.t_ns)
        finally:
            try:
                steps.flush()  # the steps completed before an error or Ctrl-C
            finally:
                writer.close()
    if progress:
        progress(run.duration)
    return CoreRunResult(bag_dir, time.monotonic() - start, sim.k, writer.counts,
                         stretches.fused if stretches is not None else 0)


def controller_pose(quaternion, position, tool_pose: bool):
    """(R, x) as impedance_controller decodes /ee_pose: R from the message's quaternion, x the
    position's x; (None, NaN) with ft.tool_pose off."""
    if not tool_pose:
        return None, math.nan
    return messages.matrix_from_quaternion(quaternion), float(position[0])


def _slots(joints: int):
    """The stepped topics in the order the graph publishes them within a step, and their encoders."""
    dims = state_layout.dimensions()
    return [(topics.WRENCH, cdr_batch.wrench_stamped()), (topics.EE_POSE, cdr_batch.pose_stamped()),
            (topics.JOINT_STATES, cdr_batch.joint_state(JOINT_NAMES, (joints, joints, joints))),
            (topics.CLOCK_TOPIC, cdr_batch.clock()), (topics.SURFACE, cdr_batch.point_stamped()),
            (topics.CONTACT_WRENCH, cdr_batch.wrench_stamped()), (topics.OFFSET, cdr_batch.vector3_stamped()),
            (topics.IMPEDANCE_STATE, cdr_batch.float64_multi_array(dims, len(dims))),
            (topics.TORQUE_CMD, cdr_batch.joint_state(JOINT_NAMES, (0, 0, joints))),
            (topics.REFERENCE_POSE, cdr_batch.pose_stamped())]


def _writer(writer: BagWriter):
    def write(topic: str, msg, t_ns: int) -> None:
        writer.write(topic, serialize_message(msg), t_ns)
    return write


def _diagnostics(sim: ArmSimulation):
    """arm_sim's report as the node makes it (the core backend has no deadlines: no timing values)."""
    stop = sim.stop
    values = {"step": sim.k, "sim_time_s": messages.seconds(sim.t_ns), "missed_commands": sim.misses,
              "refused_commands": sim.refused, "in_contact": bool(sim.output.in_contact), "mode": "core", "in_time": 0,
              "overrun_steps": 0, "protective_stops": stop.count, "protective_stop": stop.reason,
              "force_reflex_N": sim.sim_params.force_reflex}
    level, text = (2, f"PROTECTIVE STOP since t = {stop.t:.3f} s: {stop.reason}") if stop.engaged else (0, "ok")
    return messages.diagnostic_array(sim.t_ns, [("arm_sim", level, text, values)])
