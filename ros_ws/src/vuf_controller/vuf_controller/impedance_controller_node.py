"""impedance_controller: /ft_sensor/wrench → impedance strategy → /impedance/offset, /impedance/state.

Every wrench sample is answered with the offset Δx of the commanded tool position (stamped
with the wrench's stamp, for lockstep) and the labelled controller state. `strategy` and every
gain are parameters, changeable while the loop runs; a change applies from the next sample.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import messages, state_layout, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import MatchGate, parse_match_requirements, run_node

from .outer_loop import ImpedanceStage
from .params import ControllerParams


@dataclass(frozen=True)
class ImpedanceNodeParams:
    dt: float = field(default=0.002, metadata={
        "range": (1e-4, 0.1), "unit": "s", "description": "control period: time between wrench samples",
        "read_only": True})
    wait_for_matches: Tuple[str, ...] = field(default=("/impedance/offset=1",), metadata={
        "description": "answer no sample before these endpoints are matched ('/topic=n')", "read_only": True})


PARAMETER_GROUPS = (("node", "", ImpedanceNodeParams()), ("controller", "", ControllerParams()))


class ImpedanceControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("impedance_controller")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.params.listeners.append(self._on_params)
        self.stage = ImpedanceStage(self.params["controller"])
        self.pending = []  # samples that came before the gate opened
        # Publishers
        self.pub_offset = self.create_publisher(Vector3Stamped, topics.OFFSET, qos_for(topics.OFFSET))
        self.pub_state = self.create_publisher(Float64MultiArray, topics.IMPEDANCE_STATE,
                                               qos_for(topics.IMPEDANCE_STATE))
        self.gate = MatchGate({topics.OFFSET: self.pub_offset, topics.IMPEDANCE_STATE: self.pub_state},
                              parse_match_requirements(self.params["node"].wait_for_matches))
        # Subscriptions
        self.create_subscription(WrenchStamped, topics.WRENCH, self._on_wrench, qos_for(topics.WRENCH))
        self.create_timer(0.002, self._drain)

    # Callbacks
    def _on_params(self, updated) -> None:
        if "controller" in updated:
            self.stage.params = self.params["controller"]

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.pending.append((messages.stamp_ns(msg.header.stamp), msg.wrench.force.x))
        self._drain()

    def _drain(self) -> None:
        if not self.pending or not self.gate.ready():
            return
        for stamp, f in self.pending:
            values = self.stage.step(messages.seconds(stamp), f, self.params["node"].dt)
            self.pub_offset.publish(messages.vector3(stamp, (values["delta_x"], 0.0, 0.0)))
            self.pub_state.publish(state_layout.to_message(values))
        self.pending.clear()


def main(args=None) -> int:
    return run_node(ImpedanceControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
