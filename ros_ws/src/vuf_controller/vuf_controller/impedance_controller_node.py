"""impedance_controller: /ft_sensor/wrench → impedance strategy → /impedance/offset, /impedance/state.

Every wrench sample is answered with the offset Δx of the commanded tool position (stamped
with the wrench's stamp, for lockstep) and the labelled controller state. `strategy` and every
gain are parameters, changeable while the loop runs; a change applies from the next sample.

Failing safe (safety.py, through `ImpedanceStage`): bad samples are dropped, counted and the
last good force held; a force above `f_max` retracts and latches a fault until `~/reset`
(std_srvs/Trigger); no good wrench for `input_timeout` of sim time retracts too. The sim-time
check runs on the node's 2 ms timer, which with use_sim_time follows /clock: a wrench that
stops while the clock goes on is answered, at each tick, with the retract offset stamped with
the clock. (In lockstep the wrench and the clock come from arm_sim together: a missing wrench
stalls the clock as well, so nothing becomes stale in sim time.) /diagnostics: on every change
of condition and every 1 s of sim time while one lasts; nothing in a healthy run.

F/T zeroing and tool gravity compensation (ft_compensation.py, parameters ``ft.*``): with
``ft.tool_pose`` (default) each wrench is answered once the /ee_pose of the same stamp is there
(exact-stamp pairing: deterministic in lockstep; arm_sim publishes the pose with the wrench).
The sensor is zeroed on the first ``ft.zero_samples`` samples (``ft.zero_on_start``) and on
``~/zero_ft`` (std_srvs/Trigger), which is refused while in contact with the reason; while a
zeroing runs the strategy holds its offset. Zeroings are logged with the estimate; the bias
and weight removed from each sample are on /impedance/state (``ft_*`` labels). The pose's
position along x is the measured tool position the vuf_mraic strategy fits the surface with
(``controller.surface_id_rel_err``, `surface_id`); without ``ft.tool_pose`` it has none.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Tuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from vuf_msgs_py import cdr, messages, state_layout, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import (MatchGate, SchedulingParams, configure_scheduling, parse_match_requirements,
                                 run_node)

from . import safety
from .ft_compensation import FtParams
from .outer_loop import ImpedanceStage
from .params import ControllerParams

MAX_UNPAIRED = 500  # wrenches (or poses) waiting for their partner; older ones are dropped, counted


@dataclass(frozen=True)
class ImpedanceNodeParams:
    dt: float = field(default=0.002, metadata={
        "range": (1e-4, 0.1), "unit": "s", "description": "control period: time between wrench samples",
        "read_only": True})
    wait_for_matches: Tuple[str, ...] = field(default=("/impedance/offset=1",), metadata={
        "description": "answer no sample before these endpoints are matched ('/topic=n')", "read_only": True})


PARAMETER_GROUPS = (("node", "", ImpedanceNodeParams()), ("controller", "", ControllerParams()),
                    ("safety", "", safety.SafetyParams()), ("ft", "ft", FtParams()), ("sched", "", SchedulingParams()))


class ImpedanceControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("impedance_controller")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.params.listeners.append(self._on_params)
        self.stage = ImpedanceStage(self.params["controller"], self.params["safety"], self.params["ft"])
        messages.load_kernels()  # /ee_pose's rotation: loaded now, not at the first sample
        self.pending = []  # samples not answered yet: before the gate opened, or waiting for their pose
        # stamp -> (tool rotation, tool x), waiting for the wrench of that stamp
        self.poses: Dict[int, Tuple[np.ndarray, float]] = {}
        self.diag_gate = safety.DiagnosticsGate()
        self.last_out_ns = -1  # stamp of the last answer (the watchdog answers each tick once)
        # Publishers
        self.pub_offset = self.create_publisher(Vector3Stamped, topics.OFFSET, qos_for(topics.OFFSET))
        self.pub_state = self.create_publisher(Float64MultiArray, topics.IMPEDANCE_STATE,
                                               qos_for(topics.IMPEDANCE_STATE))
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos_for(topics.DIAGNOSTICS))
        self.gate = MatchGate({topics.OFFSET: self.pub_offset, topics.IMPEDANCE_STATE: self.pub_state,
                               topics.DIAGNOSTICS: self.pub_diag},
                              parse_match_requirements(self.params["node"].wait_for_matches))
        # Subscriptions
        self.create_subscription(WrenchStamped, topics.WRENCH, self._on_wrench, qos_for(topics.WRENCH), raw=True)
        if self.params["ft"].tool_pose:
            self.create_subscription(PoseStamped, topics.EE_POSE, self._on_pose, qos_for(topics.EE_POSE), raw=True)
        # Services
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/zero_ft", self._on_zero_ft)
        # Timers (sim time with use_sim_time)
        self.create_timer(0.002, self._on_tick)
        safety.refuse_unknown_parameters(self)
        self._log_ft_setup()
        # Scheduling last: threads started during set-up stay on the normal scheduler
        self.scheduling = configure_scheduling(self.params["sched"].realtime_priority, self.get_logger().warning)

    # Callbacks

    def _on_params(self, updated) -> None:
        if "controller" in updated:
            self.stage.params = self.params["controller"]
        if "safety" in updated:
            self.stage.safety_params = self.params["safety"]
        if "ft" in updated:
            self.stage.ft_params = self.params["ft"]
            self._log_ft_setup()
        if self.stage.fault and ("controller" in updated or "safety" in updated):
            self.get_logger().warning(f"parameters changed; the force fault stays latched until ~/reset "
                                      f"({self.stage.fault})")

    def _on_wrench(self, data: bytes) -> None:
        try:
            msg = cdr.read_wrench_stamped(data)
        except ValueError as err:
            self.stage.drop(f"unreadable wrench: {err}")
            return
        self.pending.append((msg.t_ns, msg.values))
        if len(self.pending) > MAX_UNPAIRED:
            stamp, _ = self.pending.pop(0)
            self.stage.drop(f"no /ee_pose with the stamp {messages.seconds(stamp):.6f} s of this wrench")
        self._drain()

    def _on_pose(self, data: bytes) -> None:
        try:
            msg = cdr.read_pose_stamped(data)
        except ValueError as err:
            self.get_logger().warning(f"unreadable /ee_pose: {err}", throttle_duration_sec=1.0)
            return
        try:
            rotation = np.array(messages.matrix_from_quaternion(msg.values[3:]))
        except ValueError:  # paired all the same: the stage drops that wrench with the reason
            rotation = np.full((3, 3), np.nan)
        self.poses[msg.t_ns] = (rotation, msg.values[0])
        if len(self.poses) > MAX_UNPAIRED:
            del self.poses[min(self.poses)]
        self._drain()

    def _drain(self) -> None:
        if not self.pending or not self.gate.ready():
            return
        dt = self.params["node"].dt
        paired = self.params["ft"].tool_pose
        answered = 0
        for stamp, wrench in self.pending:
            pose = self.poses.pop(stamp, None) if paired else None
            if paired and pose is None:
                if not self.poses or max(self.poses) < stamp:
                    break  # its pose is not there yet: answer in stamp order when it comes
                # poses come in stamp order on one reliable topic: a later one means this one is lost
                # (published before our subscription matched): the wrench cannot be compensated
                self.stage.drop(f"no /ee_pose with the stamp {messages.seconds(stamp):.6f} s of this wrench")
                answered += 1
                continue
            latched = self.stage.fault
            rotation, x_tool = pose if pose is not None else (None, math.nan)
            values = self.stage.step(messages.seconds(stamp), wrench[0], dt, wrench, rotation, x_tool)
            if self.stage.fault and not latched:  # the log says it, not only /diagnostics
                self.get_logger().error(f"force fault latched: {self.stage.fault}; retracting along -x "
                                        f"until ~/reset")
            if self.stage.ft_event:  # one call site per severity: rclpy refuses a site that changes it
                text = f"F/T sensor at t = {messages.seconds(stamp):.3f} s: {self.stage.ft_event}"
                if not self.stage.ft_event.startswith("zeroed"):  # aborted or refused
                    self.get_logger().warning(text)
                else:
                    self.get_logger().info(text)
            self._publish(stamp, values)
            answered += 1
        if answered:
            last = self.pending[answered - 1][0]
            del self.pending[:answered]
            for old in [s for s in self.poses if s <= last]:  # poses of wrenches that never came
                del self.poses[old]

    def _on_tick(self) -> None:
        self._drain()
        clock = self.get_clock()
        if not clock.ros_time_is_active or not self.gate.ready():
            return  # staleness is judged in sim time only
        now = clock.now().nanoseconds
        if now <= self.last_out_ns:
            return
        values = self.stage.watchdog(messages.seconds(now))
        if values is not None:
            self._publish(now, values)

    def _publish(self, stamp: int, values) -> None:
        self.last_out_ns = stamp
        self.pub_offset.publish(cdr.vector3_stamped(stamp, (values["delta_x"], 0.0, 0.0)))
        self.pub_state.publish(cdr.float64_multi_array(*state_layout.pack(values)))
        self._diagnose(stamp)

    def _diagnose(self, stamp: int) -> None:
        t = messages.seconds(stamp)
        level, text = self.stage.status(t)
        self.diag_gate, due = safety.diagnostics_due(self.diag_gate, t, level or None)
        if due:
            self._publish_diagnostics(stamp, level, text)

    def _publish_diagnostics(self, stamp: int, level: int, text: str) -> None:
        g, v = self.stage.guard, self.stage.values
        values = {"sim_time_s": messages.seconds(stamp), "dropped": g.dropped, "stale": g.stale,
                  "fault": g.fault or "none", "delta_x": v["delta_x"], "f": v["f"],
                  "input_timeout_s": self.stage.safety_params.input_timeout, "f_max_N": self.stage.safety_params.f_max}
        self.pub_diag.publish(messages.diagnostic_array(stamp, [("impedance_controller", level, text, values)]))

    def _log_ft_setup(self) -> None:
        p = self.params["ft"]
        weight = (f"tool gravity compensation m = {p.tool_mass:g} kg, centre of mass {list(p.tool_com)} m "
                  f"(tool0)" if p.tool_mass > 0.0 else "no tool gravity compensation (ft.tool_mass = 0)")
        frame = "sensor frame from /ee_pose" if p.tool_pose else "sensor frame = base_link axes (ft.tool_pose false)"
        zero = f"zeroing on the first {p.zero_samples} samples" if p.zero_on_start else "no zeroing at start-up"
        self.get_logger().info(f"F/T: {weight}; {frame}; {zero}; ~/zero_ft zeroes on request")

    def _on_zero_ft(self, _request, response):
        response.success, response.message = self.stage.zero_ft()
        if response.success:
            self.get_logger().info(f"~/zero_ft: {response.message}")
        else:
            self.get_logger().warning(f"~/zero_ft: {response.message}")
        return response

    def _on_reset(self, _request, response):
        latched = self.stage.fault
        response.success, response.message = self.stage.reset()
        if latched and not self.stage.fault:
            self.get_logger().info(f"force fault cleared by ~/reset (was: {latched})")
        elif latched:
            self.get_logger().warning(f"~/reset refused: {response.message}")
        else:
            self.get_logger().info(f"~/reset: {response.message}")
        stamp = self.last_out_ns if self.last_out_ns >= 0 else 0
        level, text = self.stage.status(messages.seconds(stamp))
        self.diag_gate = safety.DiagnosticsGate(level or None, messages.seconds(stamp))
        self._publish_diagnostics(stamp, level, f"~/reset: {response.message}; now: {text}")
        return response


def main(args=None) -> int:
    return run_node(ImpedanceControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
