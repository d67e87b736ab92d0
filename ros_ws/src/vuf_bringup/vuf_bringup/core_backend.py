"""The core backend: the graph's three stages stepped in one process, no ROS graph.

The same objects the nodes run (`ArmSimulation`, `ImpedanceStage`, `InnerLoop` built from the
URDF text arm_sim publishes), fed with
the same numbers the nodes read from their messages (decoded from the same CDR bytes), and
every message encoded by the same `vuf_msgs_py.cdr` functions the nodes publish with and
written to the same kind of bag (by a `BagWriterProcess`, on the other core): the analysis
tools cannot tell the backends apart, and the force traces are equal sample for sample.
"""
from __future__ import annotations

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
from vuf_msgs_py import cdr, messages, state_layout, topics
from vuf_msgs_py.messages import quaternion_from_matrix

from .bag.writer_process import BagWriterProcess
from .orchestrator import force_reflex, initial_positions
from .scenario import Scenario

DIAGNOSTICS_EVERY_S = 1.0


@dataclass
class CoreRunResult:
    bag_dir: Path
    wall_time_s: float
    steps: int
    counts: Dict[str, int]


def run_core(scenario: Scenario, out_dir: Path, progress: Optional[Callable[[float], None]] = None) -> CoreRunResult:
    run = scenario.run
    stage = ImpedanceStage(scenario.controller, ft_params=scenario.ft)
    sim = ArmSimulation(scenario.plant_params(), SimParams(dt=run.dt, duration=run.duration,
                                                           initial_positions=tuple(initial_positions(scenario)),
                                                           force_reflex=force_reflex(stage.safety_params)))
    urdf = urdf_text(scenario.plant.arm)  # what arm_sim publishes and ik_pid builds its model from
    inner = InnerLoop.from_urdf(urdf)
    inner_params = InnerLoopParams(scenario.reference_params(), scenario.pid, scenario.ik)
    inner_state = InnerLoopState()
    bag_dir = Path(out_dir) / "bag"
    writer = BagWriterProcess(bag_dir)
    write = _writer(writer)
    write(topics.ROBOT_DESCRIPTION, String(data=urdf), 0)
    diag_every = max(1, int(round(DIAGNOSTICS_EVERY_S / run.dt)))
    start = time.monotonic()
    last_report = 0.0
    try:
        while not sim.finished:
            t_ns, out = sim.t_ns, sim.output
            # arm_sim: the state of step k (same order and bytes as the node publishes it)
            w = out.wrench.tolist()
            wrench = cdr.wrench_stamped(t_ns, w[:3], w[3:])
            writer.write(topics.WRENCH, wrench, t_ns)
            p = out.tool_position.tolist()
            pose = cdr.pose_stamped(t_ns, p, quaternion_from_matrix(out.tool_rotation))
            writer.write(topics.EE_POSE, pose, t_ns)
            joints = cdr.joint_state(t_ns, JOINT_NAMES, out.q, out.qd, out.tau)
            writer.write(topics.JOINT_STATES, joints, t_ns)
            writer.write(topics.CLOCK_TOPIC, cdr.clock(t_ns), t_ns)
            writer.write(topics.SURFACE, cdr.point_stamped(t_ns, (out.x_e, p[1], p[2])), t_ns)
            c = out.wrench_true.tolist()
            writer.write(topics.CONTACT_WRENCH, cdr.wrench_stamped(t_ns, c[:3], c[3:]), t_ns)
            if sim.k % diag_every == 0:
                write(topics.DIAGNOSTICS, _diagnostics(sim), t_ns)
            # impedance_controller: the wrench as it reads it → offset and state
            seen = cdr.read_wrench_stamped(wrench)
            rotation = messages.matrix_from_quaternion(cdr.read_pose_stamped(pose).values[3:]) \
                if scenario.ft.tool_pose else None
            values = stage.step(messages.seconds(seen.t_ns), seen.values[0], run.dt, seen.values, rotation)
            writer.write(topics.OFFSET, cdr.vector3_stamped(t_ns, (values["delta_x"], 0.0, 0.0)), t_ns)
            writer.write(topics.IMPEDANCE_STATE, cdr.float64_multi_array(*state_layout.pack(values)), t_ns)
            # ik_pid: joint state + offset → torque
            seen = cdr.read_joint_state(joints)
            inputs = InnerLoopInputs(messages.seconds(t_ns), seen.position, seen.velocity, values["delta_x"])
            inner_state, io = inner.step(inner_state, inputs, inner_params, run.dt)
            torque = cdr.joint_state(t_ns, JOINT_NAMES, effort=io.tau)
            writer.write(topics.TORQUE_CMD, torque, t_ns)
            writer.write(topics.REFERENCE_POSE,
                         cdr.pose_stamped(t_ns, io.p_ref, quaternion_from_matrix(io.R_ref)), t_ns)
            # arm_sim: integrate with the command, as received
            stops = sim.stop.count
            sim.advance(np.array(cdr.read_joint_state(torque).effort))
            if sim.stop.count != stops:  # reported at once, as the node does
                write(topics.DIAGNOSTICS, _diagnostics(sim), sim.t_ns)
            if progress and time.monotonic() - last_report > 0.2:
                progress(messages.seconds(sim.t_ns))
                last_report = time.monotonic()
        write(topics.DIAGNOSTICS, _diagnostics(sim), sim.t_ns)
    finally:
        writer.close()
    if progress:
        progress(run.duration)
    return CoreRunResult(bag_dir, time.monotonic() - start, sim.k, writer.counts)


def _writer(writer: BagWriterProcess):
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
