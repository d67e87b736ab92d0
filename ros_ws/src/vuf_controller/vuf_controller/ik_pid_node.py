"""ik_pid: reference + impedance offset → IK → joint PID → /joint_torque_cmd.

The arm comes from its URDF only: the ``robot_description`` parameter, or (left empty, as with
`ros2 run` beside any driver that publishes it) the latched /robot_description topic. Joint
states that arrive before the description are kept and answered once it is there; a
description that Pinocchio cannot build, or that does not have six revolute joints and the
``tool_frame``, stops the node with the reason.

Lockstep: the torque for the joint state stamped t_k is computed once the offset stamped t_k
has arrived too, and is stamped t_k. Realtime: every joint state is answered at once with
the latest offset.

Failing safe (DESIGN §9): a joint state whose newest offset is older than `input_timeout` of
sim time (the controller stopped answering) is answered at once with the joints held with
damping (`InnerLoop.hold`); in lockstep that happens when arm_sim, missing our commands,
steps on with held torques. Joint states that stop while /clock goes on: each 2 ms sim-time
tick publishes the hold torque of the last joint state, stamped with the clock. Malformed or
non-finite inputs are dropped and counted; an unreachable target goes to the nearest
reachable point and torques are saturated at the effort limits: all of it reported on
/diagnostics when it starts and stops, and every 1 s of sim time while it lasts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from vuf_msgs_py import cdr, messages, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import (MatchGate, SchedulingParams, configure_scheduling, parse_match_requirements,
                                 run_node)

from . import safety
from .ik import IKParams
from .inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState, load_kernels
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
    input_timeout: float = field(default=0.05, metadata={
        "range": (1e-3, 60.0), "unit": "s",
        "description": "sim time after which offsets or joint states are stale: the joints are held with "
                       "damping (default 50 ms)"})
    wait_for_matches: Tuple[str, ...] = field(default=("/joint_torque_cmd=1",), metadata={
        "description": "publish nothing before these endpoints are matched ('/topic=n')", "read_only": True})
    robot_description: str = field(default="", metadata={
        "description": "URDF of the arm (IK, gravity feed-forward, limits); empty: read the latched "
                       "/robot_description topic", "read_only": True})
    tool_frame: str = field(default="tool0", metadata={
        "description": "URDF frame the reference pose and the IK are about", "read_only": True})


PARAMETER_GROUPS = (("", IkPidParams()), ("reference", ReferenceParams()), ("pid", PIDParams()), ("ik", IKParams()),
                    ("sched", "", SchedulingParams()))


class IkPidNode(Node):
    def __init__(self) -> None:
        super().__init__("ik_pid")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.loop = None  # InnerLoop once the URDF is known
        self._params_cache = None  # ((reference, pid, ik), InnerLoopParams of them)
        self.joint_names = ()
        self.early_names = set()  # joint-name lists seen before the URDF arrived
        self.state = InnerLoopState()
        self.joints = {}  # stamp -> (q, qd) waiting for its offset (lockstep)
        self.offsets = {}  # stamp -> delta_x waiting for its joint state (lockstep)
        self.latest_offset = 0.0
        self.latest_offset_ns = None  # stamp of the newest offset
        self.first_joint_ns = None
        self.last_joint = None  # (stamp, q, qd) of the newest joint state
        self.last_out_ns = -1
        self.dropped = 0
        self.drop_reason = ""
        self.t_dropped = -math.inf
        self.holds = 0
        self.hold_reason = ""
        self.diag_gate = safety.DiagnosticsGate()
        self.conditions = {}  # name -> (level, text, sim time last seen)
        load_kernels()  # before anything is advertised: ~1 s, or the compile after install
        messages.load_kernels()  # /reference_pose's quaternion, likewise
        # Publishers
        self.pub_torque = self.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))
        self.pub_reference = self.create_publisher(PoseStamped, topics.REFERENCE_POSE, qos_for(topics.REFERENCE_POSE))
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos_for(topics.DIAGNOSTICS))
        self.gate = MatchGate({topics.TORQUE_CMD: self.pub_torque, topics.REFERENCE_POSE: self.pub_reference,
                               topics.DIAGNOSTICS: self.pub_diag},
                              parse_match_requirements(self.params[""].wait_for_matches))
        # Subscriptions
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, qos_for(topics.JOINT_STATES),
                                 raw=True)
        self.create_subscription(Vector3Stamped, topics.OFFSET, self._on_offset, qos_for(topics.OFFSET), raw=True)
        if self.params[""].robot_description:
            self._set_description(self.params[""].robot_description, "the robot_description parameter")
        else:
            self.create_subscription(String, topics.ROBOT_DESCRIPTION, self._on_description,
                                     qos_for(topics.ROBOT_DESCRIPTION))
        # Timers (sim time with use_sim_time)
        self.create_timer(0.002, self._on_tick)
        safety.refuse_unknown_parameters(self)
        # Scheduling last: threads started during set-up stay on the normal scheduler
        self.scheduling = configure_scheduling(self.params["sched"].realtime_priority, self.get_logger().warning)

    def _inner_params(self) -> InnerLoopParams:
        """The params in force; the same object while none changes (the inner loop repacks its
        kernel arrays only when they do)."""
        groups = (self.params["reference"], self.params["pid"], self.params["ik"])
        cached = self._params_cache
        if cached is None or any(a is not b for a, b in zip(groups, cached[0])):
            self._params_cache = cached = (groups, InnerLoopParams(*groups))
        return cached[1]

    def _set_description(self, urdf: str, where: str) -> None:
        """Build the inner loop from the URDF (ValueError with the reason if it cannot)."""
        loop = InnerLoop.from_urdf(urdf, self.params[""].tool_frame)
        self.loop, self.joint_names = loop, loop.robot.joint_names
        if self.early_names - {self.joint_names}:
            for stamp in sorted(self.joints):
                self._drop(stamp, f"joint state names {sorted(self.early_names)} != the URDF's "
                                  f"{list(self.joint_names)}")
            self.joints.clear()
        self.early_names = set()
        ik = "closed form (spherical wrist)" if loop.robot.wrist is not None else \
            f"damped least squares ({loop.robot.wrist_reason})"
        self.get_logger().info(f"arm from {where}: joints {list(self.joint_names)}, IK {ik}")

    # Callbacks
    def _on_description(self, msg: String) -> None:
        if self.loop is not None:
            return  # the arm does not change under a running loop
        try:
            self._set_description(msg.data, topics.ROBOT_DESCRIPTION)
        except ValueError as err:
            self.get_logger().error(f"cannot use {topics.ROBOT_DESCRIPTION}: {err}")
            self.exit_code, self.finished = 2, True
            return
        self._flush()

    def _on_joints(self, data: bytes) -> None:
        try:
            msg = cdr.read_joint_state(data)
        except ValueError as err:
            self._drop(self.last_out_ns, f"unreadable joint state: {err}")
            return
        stamp = msg.t_ns
        if (self.loop is not None and msg.name != self.joint_names) or len(msg.position) != 6 or len(msg.velocity) != 6 \
                or not messages.all_finite(list(msg.position) + list(msg.velocity)):
            self._drop(stamp, f"joint state: names {list(msg.name)}, {len(msg.position)} positions, "
                              f"{len(msg.velocity)} velocities, finite: "
                              f"{messages.all_finite(list(msg.position) + list(msg.velocity))}")
            return
        if self.first_joint_ns is None:
            self.first_joint_ns = stamp
        if self.loop is None:
            self.early_names.add(tuple(msg.name))  # checked once the URDF names the joints
        self.joints[stamp] = (msg.position, msg.velocity)
        if self.last_joint is None or stamp > self.last_joint[0]:
            self.last_joint = (stamp, self.joints[stamp][0], self.joints[stamp][1])
        self._flush()

    def _on_offset(self, data: bytes) -> None:
        try:
            msg = cdr.read_vector3_stamped(data)
        except ValueError as err:
            self._drop(self.last_out_ns, f"unreadable offset: {err}")
            return
        stamp, x = msg.t_ns, msg.values[0]
        if not math.isfinite(x):
            self._drop(stamp, f"non-finite offset {x!r}")
            return
        self.latest_offset = x
        if self.latest_offset_ns is None or stamp > self.latest_offset_ns:
            self.latest_offset_ns = stamp
        if self.params[""].lockstep:  # realtime pairs nothing: keeping them all grew ~50 MB/h
            self.offsets[stamp] = x
        self._flush()

    def _drop(self, stamp: int, reason: str) -> None:
        self.dropped += 1
        self.drop_reason = reason
        self.t_dropped = messages.seconds(stamp)

    def _offset_stale(self, stamp: int) -> bool:
        """No offset for input_timeout of sim time before this joint state."""
        newest = self.latest_offset_ns if self.latest_offset_ns is not None else self.first_joint_ns
        return stamp - newest > self.params[""].input_timeout * 1e9

    def _flush(self) -> None:
        if not self.joints or self.loop is None or not self.gate.ready():
            return
        p = self.params[""]
        if not p.use_offset or not p.lockstep:
            for stamp in sorted(self.joints) if p.lockstep else [max(self.joints)]:
                if p.use_offset and self._offset_stale(stamp):
                    self._hold(stamp, *self.joints[stamp], "stale offsets")
                else:
                    self._answer(stamp, *self.joints[stamp], self.latest_offset if p.use_offset else 0.0)
            self.joints.clear()
            return
        for stamp in sorted(self.joints):
            if stamp in self.offsets:
                self._answer(stamp, *self.joints.pop(stamp), self.offsets.pop(stamp))
            elif self._offset_stale(stamp):
                self._hold(stamp, *self.joints.pop(stamp), "stale offsets")
        # Anything older than what we answered can never be paired any more.
        if len(self.joints) > 100 or len(self.offsets) > 100:
            self.joints = dict(sorted(self.joints.items())[-10:])
            self.offsets = dict(sorted(self.offsets.items())[-10:])

    def _on_tick(self) -> None:
        self._flush()
        clock = self.get_clock()
        if self.last_joint is None or self.loop is None or not clock.ros_time_is_active or not self.gate.ready():
            return  # staleness is judged in sim time only
        now = clock.now().nanoseconds
        if now > self.last_out_ns and now - self.last_joint[0] > self.params[""].input_timeout * 1e9:
            # No joint state for input_timeout: hold at the last one, without advancing the PID.
            _stamp, q, qd = self.last_joint
            state = self.state
            self._hold(now, q, qd, "stale joint states")
            self.state = state

    def _answer(self, stamp: int, q, qd, delta_x: float) -> None:
        inputs = InnerLoopInputs(messages.seconds(stamp), q, qd, delta_x)
        self.state, out = self.loop.step(self.state, inputs, self._inner_params(), self.params[""].dt)
        self._publish(stamp, out)

    def _hold(self, stamp: int, q, qd, why: str) -> None:
        inputs = InnerLoopInputs(messages.seconds(stamp), q, qd, 0.0)
        self.state, out = self.loop.hold(self.state, inputs, self._inner_params(), self.params[""].dt, why)
        self.holds += 1
        self.hold_reason = why
        self._publish(stamp, out)

    def _publish(self, stamp: int, out) -> None:
        self.last_out_ns = max(self.last_out_ns, stamp)
        self.pub_torque.publish(cdr.joint_state(stamp, self.joint_names, effort=out.tau))
        self.pub_reference.publish(cdr.pose_stamped(stamp, out.p_ref, messages.quaternion_from_matrix(out.R_ref)))
        if out.hold or out.ik_reason or out.fault or True in out.saturated or self.diag_gate.key is not None \
                or messages.seconds(stamp) - self.t_dropped < safety.DIAGNOSTICS_EVERY_S:
            self._diagnose(stamp, out)

    def _diagnose(self, stamp: int, out) -> None:
        """A condition counts as active for DIAGNOSTICS_EVERY_S after it was last seen, so one
        that flickers step by step is reported once, not at every change."""
        t = messages.seconds(stamp)
        seen = self.conditions
        if out.hold:
            seen["hold"] = (safety.STALE, f"STALE: {out.hold}: joints held with damping", t)
        if out.ik_reason:
            seen["ik"] = (safety.WARN, out.ik_reason, t)
        if True in out.saturated:
            joints = [self.joint_names[i] for i, s in enumerate(out.saturated) if s]
            seen["saturated"] = (safety.WARN, f"torque saturated at the effort limit on {joints}", t)
        if out.fault:
            seen["input"] = (safety.WARN, out.fault, t)
        if self.dropped:
            seen["dropped"] = (safety.WARN, f"dropped {self.dropped} inputs; last: {self.drop_reason}",
                               self.t_dropped)
        active = sorted(name for name, (_l, _m, t_seen) in seen.items() if t - t_seen < safety.DIAGNOSTICS_EVERY_S)
        self.diag_gate, due = safety.diagnostics_due(self.diag_gate, t, tuple(active) or None)
        if not due:
            return
        level = max((seen[name][0] for name in active), default=safety.OK)
        text = "; ".join(seen[name][1] for name in active) or "ok"
        values = {"sim_time_s": t, "dropped": self.dropped, "holds": self.holds, "ik_clamped": self.state.ik_clamped,
                  "ik_failures": self.state.ik_failures, "tau": [round(v, 6) for v in out.tau]}
        self.pub_diag.publish(messages.diagnostic_array(stamp, [("ik_pid", level, text, values)]))


def main(args=None) -> int:
    return run_node(IkPidNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
