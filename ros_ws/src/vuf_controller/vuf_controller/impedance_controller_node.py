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
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from vuf_msgs_py import cdr, messages, state_layout, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import (MatchGate, SchedulingParams, configure_scheduling, parse_match_requirements,
                                 run_node)

from . import safety
from .outer_loop import ImpedanceStage
from .params import ControllerParams


@dataclass(frozen=True)
class ImpedanceNodeParams:
    dt: float = field(default=0.002, metadata={
        "range": (1e-4, 0.1), "unit": "s", "description": "control period: time between wrench samples",
        "read_only": True})
    wait_for_matches: Tuple[str, ...] = field(default=("/impedance/offset=1",), metadata={
        "description": "answer no sample before these endpoints are matched ('/topic=n')", "read_only": True})


PARAMETER_GROUPS = (("node", "", ImpedanceNodeParams()), ("controller", "", ControllerParams()),
                    ("safety", "", safety.SafetyParams()), ("sched", "", SchedulingParams()))


class ImpedanceControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("impedance_controller")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.params.listeners.append(self._on_params)
        self.stage = ImpedanceStage(self.params["controller"], self.params["safety"])
        self.pending = []  # samples that came before the gate opened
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
        # Services
        self.create_service(Trigger, "~/reset", self._on_reset)
        # Timers (sim time with use_sim_time)
        self.create_timer(0.002, self._on_tick)
        safety.refuse_unknown_parameters(self)
        # Scheduling last: threads started during set-up stay on the normal scheduler
        self.scheduling = configure_scheduling(self.params["sched"].realtime_priority, self.get_logger().warning)

    # Callbacks

    def _on_params(self, updated) -> None:
        if "controller" in updated:
            self.stage.params = self.params["controller"]
        if "safety" in updated:
            self.stage.safety_params = self.params["safety"]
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
        self._drain()

    def _drain(self) -> None:
        if not self.pending or not self.gate.ready():
            return
        dt = self.params["node"].dt
        for stamp, wrench in self.pending:
            t = messages.seconds(stamp)
            latched = self.stage.fault
            values = self.stage.step(t, wrench[0], dt, wrench)
            if self.stage.fault and not latched:  # the log says it, not only /diagnostics
                self.get_logger().error(f"force fault latched: {self.stage.fault}; retracting along -x "
                                        f"until ~/reset")
            self._publish(stamp, values)
        self.pending.clear()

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
