"""impedance_controller as a real process fed by this test's /clock, /ft_sensor/wrench and
/ee_pose (paired by stamp): the start-up zeroing takes the sensor's offset out, ~/zero_ft is
accepted out of contact and refused in contact with the reason, zeroings are logged and the
estimate is on /impedance/state."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from vuf_msgs_py import messages, state_layout, topics
from vuf_msgs_py.qos import qos_for

pytestmark = pytest.mark.timeout(240)
VUF = str(Path(sys.executable).with_name("vuf"))

DT_NS = 2_000_000
BIAS = 0.4  # N on fx
N_ZERO = 5
DOWN = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))  # the tool pointing down (tool0 x = base x)


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


def test_zero_ft_accepted_out_of_contact_refused_in_contact(launch, ros_probe):
    _context, node, executor = ros_probe
    states = {}
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE,
                             lambda data: _keep(states, state_layout.from_cdr(data)), qos_for(topics.IMPEDANCE_STATE),
                             raw=True)  # cheap for the probe: see state_layout.from_cdr
    node.create_subscription(Vector3Stamped, topics.OFFSET, lambda m: None, qos_for(topics.OFFSET))
    pub_wrench = node.create_publisher(WrenchStamped, topics.WRENCH, qos_for(topics.WRENCH))
    pub_pose = node.create_publisher(PoseStamped, topics.EE_POSE, qos_for(topics.EE_POSE))
    pub_clock = node.create_publisher(Clock, topics.CLOCK_TOPIC, qos_for(topics.CLOCK_TOPIC))
    controller = launch.start("impedance_controller", "-p", "use_sim_time:=true", "-p", "strategy:=constant",
                              "-p", f"ft.zero_samples:={N_ZERO}",
                              "-p", "wait_for_matches:=['/impedance/offset=1', '/impedance/state=1']")
    _spin_until(executor, lambda: min(p.get_subscription_count() for p in (pub_wrench, pub_pose, pub_clock)) >= 1,
                30.0, "the controller's subscriptions")
    client = node.create_client(Trigger, "/impedance_controller/zero_ft")
    _spin_until(executor, client.service_is_ready, 30.0, "the ~/zero_ft service")
    node.destroy_client(client)

    k = 0

    def paired_step(fx):
        """The wrench waits for the pose of its stamp: no answer before the pose comes."""
        nonlocal k
        k += 1
        t_ns = k * DT_NS
        pub_clock.publish(messages.clock(t_ns))
        pub_wrench.publish(messages.wrench(t_ns, (fx, 0.0, 0.0)))
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        assert t_ns not in states, "answered before its /ee_pose came"
        pub_pose.publish(messages.pose(t_ns, (0.395, -0.25, 0.1), DOWN))
        _spin_until(executor, lambda: t_ns in states, 20.0, f"the answer to step {k}")
        return states[t_ns]

    def call() -> str:
        """~/zero_ft through the `vuf service call` verb (ros2cli's text): the response line."""
        done = subprocess.run([VUF, "service", "call", "/impedance_controller/zero_ft", "std_srvs/srv/Trigger"],
                              env=dict(os.environ), capture_output=True, text=True, timeout=120)
        assert controller.poll() is None, controller.stderr_tail(40)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip().splitlines()[-1]

    first = [paired_step(BIAS) for _ in range(N_ZERO)]  # start-up zeroing, out of contact
    assert [s["ft_zeroing"] for s in first] == [1.0] * (N_ZERO - 1) + [0.0]
    assert all(s["delta_x"] == 0.0 for s in first), "the strategy holds while zeroing"
    after = paired_step(BIAS)
    assert after["ft_zeroings"] == 1.0 and after["ft_bias_fx"] == pytest.approx(BIAS, abs=1e-12)
    assert after["f"] == pytest.approx(0.0, abs=1e-12) and after["delta_x"] > 0.0

    accepted = call()  # out of contact
    assert accepted == (f"std_srvs.srv.Trigger_Response(success=True, message='zeroing: averaging the next "
                        f"{N_ZERO} samples')"), accepted
    for _ in range(N_ZERO):
        s = paired_step(BIAS + 0.1)  # the offset moved a little
    assert s["ft_zeroings"] == 2.0 and s["ft_bias_fx"] == pytest.approx(BIAS + 0.1, abs=1e-12)

    pressed = paired_step(BIAS + 0.1 + 3.0)  # in contact: 3 N after compensation
    assert pressed["f"] == pytest.approx(3.0, abs=1e-12)
    refused = call()
    assert refused == ("std_srvs.srv.Trigger_Response(success=False, message='refused: in contact (f = 3.000 N "
                       "> contact_force 0.05 N); zero the sensor out of contact')"), refused
    log = controller.stderr_tail(400)
    assert "F/T sensor at t = 0.010 s: zeroed on 5 samples" in log, log
    assert "~/zero_ft: refused: in contact" in log, log

    # a wrench whose pose never comes: dropped (counted) once the next stamp's pose is there
    k += 1
    lost = k * DT_NS
    pub_clock.publish(messages.clock(lost))
    pub_wrench.publish(messages.wrench(lost, (BIAS + 3.1, 0.0, 0.0)))
    dropped = pressed["dropped"]
    nxt = paired_step(BIAS + 3.1)
    assert lost not in states and nxt["dropped"] == dropped + 1, nxt


def _keep(states, state):
    states[round(state["t"] * 1e9)] = state
