"""arm_sim: the simulated arm, its surface and F/T sensor, and the graph's clock.

Lockstep (default): publish the state of step k stamped t_k, wait for the torque stamped t_k,
integrate to t_(k+1), publish again; a command that does not come within `lockstep_timeout`
is a counted miss (the last torque is held). Realtime: step on a wall timer at 1/dt with
whatever torque last arrived; no fresh torque for `command_timeout` engages the protective
stop, as a real arm's driver does. Until the first command arrives the arm is held by the brake
(a driver releases its brakes when its controller is there), and the timeout counts from it.

Protective stop (protective_stop.py): a command timeout (real time), the force reflex or the
joint speed reflex (both modes) brakes the arm and latches; it is logged (ERROR, with the
reason), reported on /diagnostics at once and every second while it lasts (level ERROR), and
cleared only by ``~/reset`` (std_srvs/Trigger).

Overload (real time): every 1 s window whose share of steps answered in time falls below
OVERLOAD_IN_TIME is counted (`overloaded_windows`) and reported (WARN) with that share.

A command with the wrong joint names or length, or a non-finite torque, is refused: zero
torque for that step only (the last good torque stays what a miss holds), counted, and
reported on /diagnostics at once when refusals start or their reason changes, then with the
periodic report (every 1 s of sim time).
"""
from __future__ import annotations

import dataclasses
import difflib
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped

from vuf_msgs_py import cdr, messages, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.runtime import (MatchGate, SchedulingParams, configure_scheduling, parse_match_requirements,
                                 run_node)

from .environment import EnvironmentParams
from .latency import LatencyHistogram
from vuf_description.model import JOINT_NAMES
from .plant import PlantParams
from .protective_stop import timeout_reason
from .sensor import SensorParams
from .simulation import ArmSimulation, SimParams, check_torque
from vuf_description.urdf import urdf_text

PARAMETER_GROUPS = (("", SimParams()), ("plant", PlantParams()),
                    ("environment", EnvironmentParams()), ("sensor", SensorParams()),
                    ("sched", "", SchedulingParams()))
DIAGNOSTICS_EVERY_S = 1.0
FINAL_ACK_TIMEOUT_S = 20.0  # at the end of the run, for every reader to acknowledge every state
MAX_CATCH_UP_STEPS = 50  # real-time mode makes up at most this many late steps (100 ms at 2 ms)
OVERLOAD_IN_TIME = 0.99  # a 1 s window with fewer of its steps answered in time is overloaded


class ArmSimNode(Node):
    def __init__(self) -> None:
        super().__init__("arm_sim")
        # Parameters
        self.params = ParameterBinding(self, PARAMETER_GROUPS)
        self.params.listeners.append(self._on_params)
        self.sim = ArmSimulation(self._plant_params(), self.params[""])
        messages.load_kernels()  # /ee_pose's quaternion: loaded now, not in the first period
        self.finished = False
        # Publishers (critical path first: the wrench, its tool pose and the joint states start the chain)
        self.pub_wrench = self._publisher(WrenchStamped, topics.WRENCH)
        self.pub_joints = self._publisher(JointState, topics.JOINT_STATES)
        self.pub_clock = self._publisher(Clock, topics.CLOCK_TOPIC)
        self.pub_pose = self._publisher(PoseStamped, topics.EE_POSE)
        self.pub_surface = self._publisher(PointStamped, topics.SURFACE)
        self.pub_contact = self._publisher(WrenchStamped, topics.CONTACT_WRENCH)
        self.pub_diag = self._publisher(DiagnosticArray, topics.DIAGNOSTICS)
        self._publisher(String, topics.ROBOT_DESCRIPTION).publish(String(data=urdf_text(self.params["plant"].arm)))
        # Subscriptions
        self.sub_torque = self.create_subscription(JointState, topics.TORQUE_CMD, self._on_torque,
                                                   qos_for(topics.TORQUE_CMD), raw=True)
        self.gate = MatchGate(
            {topics.WRENCH: self.pub_wrench, topics.JOINT_STATES: self.pub_joints, topics.CLOCK_TOPIC: self.pub_clock,
             topics.EE_POSE: self.pub_pose, topics.SURFACE: self.pub_surface, topics.CONTACT_WRENCH: self.pub_contact,
             topics.DIAGNOSTICS: self.pub_diag,
             topics.TORQUE_CMD: self.sub_torque},
            parse_match_requirements(self.sim.sim_params.wait_for_matches))
        # Timers
        self.awaiting = None  # stamp (ns) of the published state whose torque we wait for
        self.sent_at = 0.0
        self.pending_tau = None  # realtime: last accepted torque and whether it answered the last state
        self.in_time = 0
        self.overrun_steps = 0  # real-time steps given up after a stall (sim time fell behind)
        self.latency = LatencyHistogram()  # wrench published → torque of that stamp received
        self.published_at = {}  # stamp -> time.monotonic() of the wrench publish (the last 16 states)
        self.reported_refusal = ""  # reason of the last refusal reported at once
        self.reported_at = None  # step of that report
        self.last_fresh = None  # realtime: arrival of the last accepted torque (None: none yet)
        self.window = (0, 0)  # (step, in_time) at the start of the present overload window
        self.overloaded_windows, self.windows, self.worst_window = 0, 0, 1.0
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.diag_every = max(1, int(round(DIAGNOSTICS_EVERY_S / self.sim.sim_params.dt)))
        if self.sim.sim_params.mode == "lockstep":
            self.create_timer(0.005, self._on_lockstep_timer)
        else:
            self.started = False
            self.create_timer(self.sim.sim_params.dt, self._on_realtime_tick)
        unknown = sorted(set(getattr(self, "_parameter_overrides", {})) - set(getattr(self, "_parameters", {})))
        if unknown:  # ROS ignores them silently: a typo would go unnoticed
            near = {n: difflib.get_close_matches(n, list(self._parameters), n=1) for n in unknown}
            raise ValueError("arm_sim: unknown parameter(s) " + ", ".join(
                f"{n!r}" + (f" (did you mean {near[n][0]!r}?)" if near[n] else "") for n in unknown))
        # Scheduling last: threads started during set-up stay on the normal scheduler
        self.scheduling = configure_scheduling(self.params["sched"].realtime_priority, self.get_logger().warning)

    def _publisher(self, msg_type, name):
        return self.create_publisher(msg_type, name, qos_for(name))

    def _plant_params(self) -> PlantParams:
        return dataclasses.replace(self.params["plant"], environment=self.params["environment"],
                                   sensor=self.params["sensor"])

    # Callbacks
    def _on_params(self, updated) -> None:
        if {"plant", "environment", "sensor"} & set(updated):
            self.sim.plant_params = self._plant_params()
        if "" in updated:
            self.sim.sim_params = self.params[""]

    def _on_lockstep_timer(self) -> None:
        if self.finished:
            return
        if self.awaiting is None:
            if self.gate.ready():
                self._publish_state()
            elif self.sim.k == 0:
                self.get_logger().info(f"waiting to start: {', '.join(self.gate.missing())}",
                                       throttle_duration_sec=5.0)
        elif time.monotonic() - self.sent_at > self.sim.sim_params.lockstep_timeout:
            self._step(None)

    def _on_torque(self, data: bytes) -> None:
        try:
            msg = cdr.read_joint_state(data)
        except ValueError as err:
            self._refuse_unreadable(f"unreadable command: {err}")
            return
        stamp = msg.t_ns
        sent = self.published_at.pop(stamp, None)
        if sent is not None:  # the first answer to a state we published
            self.latency.add(time.monotonic() - sent)
        check = check_torque(msg.name, msg.effort)
        if self.sim.sim_params.mode == "realtime":
            if check.ok:
                self.pending_tau = (check.tau, stamp == self.sim.t_ns, True)
                self.last_fresh = time.monotonic()
            else:
                self.pending_tau = (self.sim.refuse(check.reason), False, False)
                self._report_refusal(check.reason)
            return
        if self.awaiting is None or stamp != self.awaiting:
            return  # an answer to a state we no longer wait for (after a miss)
        if check.ok:
            self._step(check.tau)
        else:
            zero = self.sim.refuse(check.reason)
            self._report_refusal(check.reason)
            self._step(zero, hold=False)

    def _refuse_unreadable(self, reason: str) -> None:
        """Counted and reported like a malformed command. Its stamp is unknown, so in lockstep
        it answers no state: the step waits on for a good command or `command_timeout`."""
        zero = self.sim.refuse(reason)
        if self.sim.sim_params.mode == "realtime":
            self.pending_tau = (zero, False, False)
        self._report_refusal(reason)

    def _report_refusal(self, reason: str) -> None:
        """Report at once (after counting) when refusals start (none reported at once for the
        last second of sim time) or their kind changes; the periodic report has the counts."""
        kind = reason.split(" ", 2)[:2]
        if self.reported_at is None or self.sim.k - self.reported_at >= self.diag_every \
                or kind != self.reported_refusal.split(" ", 2)[:2]:
            self.reported_refusal, self.reported_at = reason, self.sim.k
            self._publish_diagnostics()

    def _advance(self, tau, hold: bool = True) -> None:
        stops = self.sim.stop.count
        waiting = self.sim.sim_params.mode == "realtime" and self.last_fresh is None
        self.sim.advance(tau, hold=hold, brake=waiting)
        if self.sim.stop.count != stops:
            self._stop_engaged()

    def _stop_engaged(self) -> None:
        stop = self.sim.stop
        self.get_logger().error(f"PROTECTIVE STOP at t = {stop.t:.3f} s: {stop.reason}; joints braked, "
                                f"commands ignored until ~/reset")
        self._publish_diagnostics()

    def _on_reset(self, _request, response):
        response.success, response.message = self.sim.reset_stop()
        if response.success:
            self.last_fresh = time.monotonic()  # a fresh command has command_timeout from now
        self.get_logger().info(f"~/reset: {response.message}")
        self._publish_diagnostics()
        return response

    def _step(self, tau, hold: bool = True) -> None:
        self.awaiting = None
        self._advance(tau, hold=hold)
        if self.sim.finished:
            self._finish()
        else:
            self._publish_state()

    def _on_realtime_tick(self) -> None:
        if self.finished or not (self.started or self.gate.ready()):
            return
        if not self.started:
            self.started = True
            self.wall_start = time.monotonic() - self.sim.k * self.sim.sim_params.dt
            self._publish_state()
            return
        # Sim time follows the wall clock: a late tick is made up by stepping again (at most 5
        # steps per tick), and a tick that comes when no step is due steps not at all (stepping
        # once per tick regardless ran the sim ~6 % faster than the wall clock), so the published
        # rate is 1/dt on average. Rounding to the nearest step keeps a tick a fraction of a
        # period early from being skipped. A stall of more than MAX_CATCH_UP_STEPS is counted
        # and given up: bursting through it would run the rate high for seconds.
        dt = self.sim.sim_params.dt
        due = int((time.monotonic() - self.wall_start) / dt + 0.5) - self.sim.k
        if due > MAX_CATCH_UP_STEPS:  # a stall longer than catch-up can absorb: not made up
            self.wall_start += (due - 1) * dt
            self.overrun_steps += due - 1
            due = 1
        sp = self.sim.sim_params
        age = 0.0 if self.last_fresh is None else time.monotonic() - self.last_fresh
        if age > sp.command_timeout and self.sim.engage(timeout_reason(age, sp.command_timeout)):
            self._stop_engaged()
        for _ in range(min(due, 5)):
            tau, in_time, hold = (None, False, True) if self.pending_tau is None else self.pending_tau
            self.in_time += int(in_time)
            self.pending_tau = None
            self._advance(tau, hold=hold)
            if self.sim.finished:
                self._finish()
                return
            self._publish_state()

    def _publish_state(self) -> None:
        sim, out, t_ns = self.sim, self.sim.output, self.sim.t_ns
        self.awaiting, self.sent_at = t_ns, time.monotonic()
        # CDR bytes straight from the numbers (vuf_msgs_py.cdr): ~5× cheaper than message objects
        w = out.wrench.tolist()
        self.published_at[t_ns] = self.sent_at
        if len(self.published_at) > 16:
            del self.published_at[next(iter(self.published_at))]
        self.pub_wrench.publish(cdr.wrench_stamped(t_ns, w[:3], w[3:]))
        p = out.tool_position.tolist()  # the pose next: the controller pairs it with the wrench
        self.pub_pose.publish(cdr.pose_stamped(t_ns, p, messages.quaternion_from_matrix(out.tool_rotation)))
        self.pub_joints.publish(cdr.joint_state(t_ns, JOINT_NAMES, out.q, out.qd, out.tau))
        self.pub_clock.publish(cdr.clock(t_ns))
        self.pub_surface.publish(cdr.point_stamped(t_ns, (out.x_e, p[1], p[2])))
        c = out.wrench_true.tolist()
        self.pub_contact.publish(cdr.wrench_stamped(t_ns, c[:3], c[3:]))
        if sim.k % self.diag_every == 0:
            self._close_window()
            self._publish_diagnostics()

    def _close_window(self) -> None:
        """Real time: the in-time share of the 1 s window that ends now."""
        if self.sim.sim_params.mode != "realtime" or self.sim.k <= self.window[0]:
            return
        share = (self.in_time - self.window[1]) / (self.sim.k - self.window[0])
        self.window = (self.sim.k, self.in_time)
        self.windows += 1
        self.worst_window = min(self.worst_window, share)
        if share < OVERLOAD_IN_TIME:
            self.overloaded_windows += 1
            self.get_logger().warning(f"overloaded: {share:.1%} of the last second's steps got their torque in "
                                      f"time", throttle_duration_sec=5.0)

    def _publish_diagnostics(self, final: bool = False) -> None:
        sim = self.sim
        refused, stop = sim.refused, sim.stop
        level = 0 if sim.misses == 0 and refused == 0 and not self.overloaded_windows else 1
        text = "ok" if level == 0 else f"{sim.misses} missed commands, {refused} refused" + (
            f" (zero torque for each); last refused: {sim.last_refusal}" if sim.last_refusal else "") + (
            f"; overloaded: {self.overloaded_windows} of {self.windows} 1 s windows under "
            f"{OVERLOAD_IN_TIME:.0%} in time" if self.overloaded_windows else "")
        if stop.engaged:
            level, text = 2, f"PROTECTIVE STOP since t = {stop.t:.3f} s: {stop.reason}; braked until ~/reset; {text}"
        values = {"step": sim.k, "sim_time_s": messages.seconds(sim.t_ns), "missed_commands": sim.misses,
                  "refused_commands": refused, "in_contact": bool(sim.output.in_contact),
                  "mode": sim.sim_params.mode, "in_time": self.in_time, "overrun_steps": self.overrun_steps,
                  "scheduling": self.scheduling, "protective_stops": stop.count,
                  "protective_stop": stop.reason, "overloaded_windows": self.overloaded_windows,
                  "windows": self.windows, "worst_window_in_time": round(self.worst_window, 4),
                  "force_reflex_N": sim.sim_params.force_reflex}
        if final:  # percentiles walk the histogram: once, not in the periodic reports
            values.update(self.latency.summary_ms())
        self.pub_diag.publish(messages.diagnostic_array(sim.t_ns, [("arm_sim", level, text, values)]))

    def _finish(self) -> None:
        self._close_window()  # the last, maybe partial, window
        self._publish_diagnostics(final=True)
        # Nothing published is lost at exit: a reader that fell behind (the recorder of an
        # overloaded real-time run holds seconds of backlog) gets its retransmissions first.
        deadline = time.monotonic() + FINAL_ACK_TIMEOUT_S
        unacked = [pub.topic_name for pub in (self.pub_wrench, self.pub_joints, self.pub_clock, self.pub_pose,
                                              self.pub_surface, self.pub_contact, self.pub_diag)
                   if not pub.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0)))]
        if unacked:
            self.get_logger().warning(f"not acknowledged by every reader within {FINAL_ACK_TIMEOUT_S:g} s: "
                                      f"{', '.join(unacked)}; a reader that stopped or fell behind misses the end")
        self.get_logger().info(f"run complete: {self.sim.k} steps, {self.sim.misses} missed commands, "
                               f"{self.sim.refused} refused, {self.sim.stop.count} protective stops")
        self.finished = True


def main(args=None) -> int:
    return run_node(ArmSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
