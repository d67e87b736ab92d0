"""ik_pid as a real process between a real arm_sim (lockstep, free space) and this test playing
the impedance controller (an offset answering each joint state): offsets that stop make it
hold the joints with damping once input_timeout of sim time has passed; an unreachable offset
sends the tool to the nearest reachable point, reported; torques saturate at the effort limits,
reported. Nothing non-finite is published."""
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from sensor_msgs.msg import JointState

from vuf_description.kong_huang import TABLE2_LINKS
from vuf_description.model import JOINT_NAMES
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

DT_NS = 2_000_000
TIMEOUT_NS = 50_000_000  # input_timeout default
ARM = ["-p", "environment.x_e:=0.9",  # the surface out of reach: free space
       "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/joint_states=2', '/ee_pose=1', '/diagnostics=1']"]
IK_PID = ["-p", "use_sim_time:=true",
          "-p", "wait_for_matches:=['/joint_torque_cmd=2', '/reference/pose=1', '/diagnostics=1']"]


def _quat_z_axis(q):
    """Third column of the rotation matrix of quaternion (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


class Graph:
    """Records what the nodes publish; optionally answers joint states with offsets."""

    def __init__(self, node, offset=None) -> None:
        self.offset = offset  # stamp_ns -> offset or None (no answer)
        self.joints, self.torques, self.poses, self.refs, self.diags = {}, {}, {}, {}, []
        self.pub = node.create_publisher(Vector3Stamped, topics.OFFSET, qos_for(topics.OFFSET))
        node.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, qos_for(topics.JOINT_STATES))
        node.create_subscription(JointState, topics.TORQUE_CMD,
                                 lambda m: self.torques.__setitem__(messages.stamp_ns(m.header.stamp), list(m.effort)),
                                 qos_for(topics.TORQUE_CMD))
        node.create_subscription(PoseStamped, topics.EE_POSE,
                                 lambda m: self.poses.__setitem__(messages.stamp_ns(m.header.stamp), m.pose),
                                 qos_for(topics.EE_POSE))
        node.create_subscription(PoseStamped, topics.REFERENCE_POSE,
                                 lambda m: self.refs.__setitem__(messages.stamp_ns(m.header.stamp), m.pose),
                                 qos_for(topics.REFERENCE_POSE))
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                 lambda m: self.diags.extend((messages.stamp_ns(m.header.stamp), s) for s in m.status),
                                 qos_for(topics.DIAGNOSTICS))

    def _on_joints(self, msg) -> None:
        stamp = messages.stamp_ns(msg.header.stamp)
        self.joints[stamp] = (list(msg.position), list(msg.velocity), list(msg.effort))
        x = self.offset(stamp) if self.offset else None
        if x is not None:
            self.pub.publish(messages.vector3(stamp, (x, 0.0, 0.0)))

    def status(self, name, level=None):
        return [(t, s) for t, s in self.diags if s.name == name and (level is None or s.level == bytes([level]))]


def _run(launch, executor, sim, graph, timeout=60.0):
    deadline = time.monotonic() + timeout
    while sim.poll() is None:
        assert time.monotonic() < deadline, "arm_sim did not finish"
        executor.spin_once(timeout_sec=0.02)
    assert sim.poll() == 0, sim.stderr_tail()
    end = time.monotonic() + 5.0  # what is still in flight to us
    last = max(graph.joints)
    while not (last in graph.poses and any(t >= last for t, s in graph.status("arm_sim"))) and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def _finite(graph):
    for tau in graph.torques.values():
        assert len(tau) == 6 and all(math.isfinite(v) for v in tau)


def test_stale_offsets_hold_the_joints_with_damping(launch, ros_probe):
    _context, node, executor = ros_probe
    stop_ns = 300_000_000  # the "controller" answers up to here, then falls silent
    graph = Graph(node, offset=lambda stamp: 0.0 if stamp <= stop_ns else None)
    # arm_sim counts a command as missed when it comes later than lockstep_timeout of wall time,
    # while this test sees it whenever it comes: the timeout must outlast any answer of the probe
    # -> ik_pid -> arm_sim chain (0.02 s missed one on a loaded machine, 0.3 s one beside two busy
    # loops), and the unanswered steps each cost it. A short input_timeout (5 steps) keeps those few.
    timeout_ns = 10_000_000
    launch.start("ik_pid", *IK_PID, "-p", f"input_timeout:={timeout_ns * 1e-9}")
    sim = launch.start("arm_sim", *ARM, "-p", "duration:=1.2", "-p", "lockstep_timeout:=2.0")
    _run(launch, executor, sim, graph)
    _finite(graph)
    answered = sorted(graph.torques)
    gap = [t for t in range(0, max(graph.joints) + 1, DT_NS) if t not in graph.torques]
    # unanswered: the states after the last offset, until it is input_timeout old (arm_sim missed them)
    assert gap == list(range(stop_ns + DT_NS, stop_ns + timeout_ns + DT_NS, DT_NS)), (gap[:3], gap[-3:])
    assert answered[-1] == max(graph.joints)
    stale = graph.status("ik_pid", 3)
    assert stale and stale[0][0] == stop_ns + timeout_ns + DT_NS, "reported at the first held answer"
    assert "stale offsets" in stale[0][1].message and "held with damping" in stale[0][1].message
    assert len(stale) <= 1 + 0.85 // 1.0
    misses = [s for _t, s in graph.status("arm_sim")][-1]
    assert dict((kv.key, kv.value) for kv in misses.values)["missed_commands"] == str(len(gap))
    # Held: the arm comes to rest where it was, while the reference goes on along +y.
    end = max(graph.joints)
    qd_end = np.abs(np.array(graph.joints[end][1]))
    assert qd_end.max() < 1e-3, qd_end
    p_stop, p_end = graph.poses[stop_ns].position, graph.poses[end].position
    assert math.dist((p_stop.x, p_stop.y, p_stop.z), (p_end.x, p_end.y, p_end.z)) < 1e-3
    assert graph.refs[end].position.y - p_end.y > 0.015, "the reference kept moving"


def test_unreachable_target_goes_to_the_nearest_reachable_point(launch, ros_probe):
    _context, node, executor = ros_probe
    graph = Graph(node, offset=lambda stamp: 0.8)  # 0.8 m along +x: far outside the workspace
    launch.start("ik_pid", *IK_PID)
    # the PID slams the arm to the shell faster than the joints' velocity limits: arm_sim's speed
    # reflex would stop it on the way (a driver's job, tested in test_protective_stop*); off here
    sim = launch.start("arm_sim", *ARM, "-p", "duration:=2.0", "-p", "speed_reflex:=false")
    _run(launch, executor, sim, graph)
    _finite(graph)
    warn = graph.status("ik_pid", 1)
    assert warn and warn[0][0] == 0 and "clamped to the nearest reachable point" in warn[0][1].message
    assert "unreachable" in warn[0][1].message
    assert len(warn) <= 2, "reported when it starts and every 1 s of sim time"
    # The wrist centre (measured pose, Pinocchio's FK in arm_sim) sits on the workspace shell, on
    # the line from the shoulder to the commanded wrist centre.
    lengths = [link.length for link in TABLE2_LINKS]
    shoulder = np.array([0.0, 0.0, lengths[0]])
    r_max, d6 = lengths[1] + lengths[2] + lengths[3], lengths[4] + lengths[5]
    worst_r, worst_angle = 0.0, 0.0
    for stamp in range(1_500_000_000, max(graph.joints) + 1, DT_NS):
        pose, ref = graph.poses[stamp], graph.refs[stamp - DT_NS]  # the target of the previous step
        w = np.array([pose.position.x, pose.position.y, pose.position.z]) - d6 * _quat_z_axis(pose.orientation)
        cmd = np.array([ref.position.x + 0.8, ref.position.y, ref.position.z]) - d6 * _quat_z_axis(ref.orientation)
        a, b = w - shoulder, cmd - shoulder
        worst_r = max(worst_r, abs(np.linalg.norm(a) - r_max))
        worst_angle = max(worst_angle, math.acos(min(1.0, a.dot(b) / np.linalg.norm(a) / np.linalg.norm(b))))
    # Measured: 3.7 um off the shell, 3.3 mrad (2.8 mm) off the line: at full stretch the joint
    # PID limit-cycles at 250 Hz against joint3's torque limit (the pose is far outside the task
    # path its gains were placed on), which the tool barely feels.
    assert worst_r < 1e-4 and worst_angle < 5e-3, (worst_r, worst_angle)


def test_torque_saturates_at_the_effort_limit(launch, ros_probe):
    _context, node, executor = ros_probe
    limits = [150.0, 5.0, 100.0, 30.0, 30.0, 30.0]  # joint2 cannot hold the arm's weight with 5 N*m
    graph = Graph(node, offset=lambda stamp: 0.0)
    launch.start("ik_pid", *IK_PID, "-p", f"pid.effort_limit:={limits}")
    sim = launch.start("arm_sim", *ARM, "-p", "duration:=0.5")
    _run(launch, executor, sim, graph)
    _finite(graph)
    saturated = [tau for tau in graph.torques.values() if abs(tau[1]) == limits[1]]
    assert len(saturated) > len(graph.torques) // 2, "joint2 saturated most of the time"
    for tau in graph.torques.values():
        assert all(abs(v) <= lim for v, lim in zip(tau, limits)), tau
    # what arm_sim applied, until the falling arm tripped its joint speed reflex (then it brakes)
    stops = [(t, s) for t, s in graph.status("arm_sim", 2)]
    stopped_at = stops[0][0] if stops else math.inf
    assert not stops or "joint speed reflex" in stops[0][1].message, stops[0][1].message
    for stamp, (_q, _qd, effort) in graph.joints.items():
        if stamp < stopped_at:
            assert all(abs(v) <= lim + 1e-12 for v, lim in zip(effort, limits)), (stamp, effort)
    warn = graph.status("ik_pid", 1)
    assert warn and "saturated" in warn[0][1].message and JOINT_NAMES[1] in warn[0][1].message
    first = min(t for t, tau in graph.torques.items() if abs(tau[1]) == limits[1])
    assert warn[0][0] == first, "reported at the first saturated step"


def test_stale_joint_states_hold_the_last_pose_while_the_clock_goes_on(launch, ros_probe):
    """This test plays arm_sim too: joint states at rest in the start pose with their offsets,
    then only /clock. After input_timeout ik_pid answers each clock tick with the hold torque
    of the last joint state: gravity at that pose (Pinocchio's, independently), nothing more."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from vuf_arm_sim.dynamics import ArmDynamics
    from vuf_description.urdf import urdf_text
    from vuf_arm_sim.simulation import DEFAULT_INITIAL_POSITIONS

    _context, node, executor = ros_probe
    graph = Graph(node)
    pub_joints = node.create_publisher(JointState, topics.JOINT_STATES, qos_for(topics.JOINT_STATES))
    pub_clock = node.create_publisher(Clock, topics.CLOCK_TOPIC, qos_for(topics.CLOCK_TOPIC))
    # the arm as a driver publishes it (latched): ik_pid builds its model from it
    pub_urdf = node.create_publisher(String, topics.ROBOT_DESCRIPTION, qos_for(topics.ROBOT_DESCRIPTION))
    pub_urdf.publish(String(data=urdf_text("kong_huang")))
    launch.start("ik_pid", "-p", "use_sim_time:=true", "-p", "reference.speed:=0.0",  # rests at the start pose
                 "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/reference/pose=1', '/diagnostics=1']")
    deadline = time.monotonic() + 20.0
    while not (pub_joints.get_subscription_count() >= 1 and graph.pub.get_subscription_count() >= 1
               and pub_clock.get_subscription_count() >= 1):
        assert time.monotonic() < deadline, "ik_pid's subscriptions"
        executor.spin_once(timeout_sec=0.02)
    q0 = list(DEFAULT_INITIAL_POSITIONS)
    last = 20
    for k in range(last + 1):
        t = k * DT_NS
        pub_clock.publish(messages.clock(t))
        pub_joints.publish(messages.joint_state(t, JOINT_NAMES, q0, [0.0] * 6, [0.0] * 6))
        graph.pub.publish(messages.vector3(t, (0.0, 0.0, 0.0)))
        deadline = time.monotonic() + 20.0
        while t not in graph.torques:
            assert time.monotonic() < deadline, f"the torque of step {k}"
            executor.spin_once(timeout_sec=0.005)
    for k in range(last + 1, last + 100):  # the clock alone, at a few ms of wall time per step
        pub_clock.publish(messages.clock(k * DT_NS))
        end = time.monotonic() + 0.004
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.001)
    deadline = time.monotonic() + 5.0
    while not graph.status("ik_pid", 3) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    _finite(graph)
    held = sorted(t for t in graph.torques if t > last * DT_NS)
    assert held, "no hold torque while the clock went on"
    assert last * DT_NS + TIMEOUT_NS < held[0] <= last * DT_NS + TIMEOUT_NS + 5 * DT_NS, held[:3]
    gravity = ArmDynamics().gravity(np.array(q0)).tolist()
    for t in held:
        assert max(abs(a - b) for a, b in zip(graph.torques[t], gravity)) < 1e-3, (t, graph.torques[t], gravity)
    stale = graph.status("ik_pid", 3)
    assert stale and stale[0][0] == held[0] and "stale joint states" in stale[0][1].message
