"""ik_pid: reference + impedance offset → IK → joint PID → /joint_torque_cmd.

Lockstep: the torque for the joint state stamped t_k is computed once the offset stamped t_k
has arrived too, and is stamped t_k. Realtime: every joint state is answered at once with
the latest offset.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Tuple

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from vuf_arm_sim.model import JOINT_NAMES
from vuf_msgs_py import messages, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import MatchGate, parse_match_requirements, run_node

from .ik import IKParams
from .inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from .pid import PIDParams
from .reference import ReferenceParams


@dataclass(frozen=True)
class IkPidParams:
    dt: float = field(default=0.002, metadata={
        "range": (1e-4, 0.1), "unit": "s", "description": "control period (PID integral, qd_des)", "read_only": True})
    lockstep: bool = field(default=True, metadata={
        "description": "answer a joint state only with the offset of the same stamp", "read_only": True})
    use_offset: bool = field(default=True, metadata={
        "description": "add /impedance/offset to the reference; false: follow the reference alone "
                       "(no impedance controller needed)"})
    wait_for_matches: Tuple[str, ...] = field(default=("/joint_torque_cmd=1",), metadata={
        "description": "publish nothing before these endpoints are matched ('/topic=n')", "read_only": True})


PARAMETER_GROUPS = (("", IkPidParams()), ("reference", ReferenceParams()), ("pid", PIDParams()), ("ik", IKParams()))


class IkPidNode(Node):
    def __init__(self) -> None:
        super().__init__("ik_pid")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.loop = InnerLoop()
        self.state = InnerLoopState()
        self.joints = {}  # stamp -> (q, qd) waiting for its offset (lockstep)
        self.offsets = {}  # stamp -> delta_x waiting for its joint state (lockstep)
        self.latest_offset = 0.0
        self.dropped = 0
        # Publishers
        self.pub_torque = self.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))
        self.pub_reference = self.create_publisher(PoseStamped, topics.REFERENCE_POSE, qos_for(topics.REFERENCE_POSE))
        self.gate = MatchGate({topics.TORQUE_CMD: self.pub_torque, topics.REFERENCE_POSE: self.pub_reference},
                              parse_match_requirements(self.params[""].wait_for_matches))
        # Subscriptions
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, qos_for(topics.JOINT_STATES))
        self.create_subscription(Vector3Stamped, topics.OFFSET, self._on_offset, qos_for(topics.OFFSET))
        self.create_timer(0.002, self._flush)

    def _inner_params(self) -> InnerLoopParams:
        return InnerLoopParams(self.params["reference"], self.params["pid"], self.params["ik"])

    # Callbacks
    def _on_joints(self, msg: JointState) -> None:
        if list(msg.name) != list(JOINT_NAMES) or len(msg.position) != 6 or len(msg.velocity) != 6 \
                or not messages.all_finite(list(msg.position) + list(msg.velocity)):
            self.dropped += 1
            return
        stamp = messages.stamp_ns(msg.header.stamp)
        self.joints[stamp] = (list(msg.position), list(msg.velocity))
        self._flush()

    def _on_offset(self, msg: Vector3Stamped) -> None:
        if not math.isfinite(msg.vector.x):
            self.dropped += 1
            return
        self.latest_offset = msg.vector.x
        self.offsets[messages.stamp_ns(msg.header.stamp)] = msg.vector.x
        self._flush()

    def _flush(self) -> None:
        if not self.joints or not self.gate.ready():
            return
        if not self.params[""].use_offset or not self.params[""].lockstep:
            offset = self.latest_offset if self.params[""].use_offset else 0.0
            for stamp in sorted(self.joints) if self.params[""].lockstep else [max(self.joints)]:
                self._answer(stamp, *self.joints[stamp], offset)
            self.joints.clear()
            return
        for stamp in sorted(self.joints):
            if stamp in self.offsets:
                self._answer(stamp, *self.joints.pop(stamp), self.offsets.pop(stamp))
        # Anything older than what we answered can never be paired any more.
        if len(self.joints) > 100 or len(self.offsets) > 100:
            self.joints = dict(sorted(self.joints.items())[-10:])
            self.offsets = dict(sorted(self.offsets.items())[-10:])

    def _answer(self, stamp: int, q, qd, delta_x: float) -> None:
        inputs = InnerLoopInputs(messages.seconds(stamp), q, qd, delta_x)
        self.state, out = self.loop.step(self.state, inputs, self._inner_params(), self.params[""].dt)
        self.pub_torque.publish(messages.joint_state(stamp, JOINT_NAMES, effort=out.tau))
        self.pub_reference.publish(messages.pose(stamp, out.p_ref, out.R_ref))


def main(args=None) -> int:
    return run_node(IkPidNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
