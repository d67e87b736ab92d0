"""Gains and strategy changed through a real parameter client while the loop runs take effect
from the next control step; an out-of-range value is refused with a reason, the old one stays."""
import time

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import state_layout, topics
from vuf_msgs_py.qos import qos_for

STEP = 0.002


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.05)


def _set(executor, client, params):
    future = client.set_parameters(params)
    _spin_until(executor, future.done, 20.0, "the parameter service")
    return future.result().results


def test_live_changes(launch, ros_probe):
    _context, node, executor = ros_probe
    states = []
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE,
                             lambda data: states.append(state_layout.from_cdr(data)), qos_for(topics.IMPEDANCE_STATE),
                             raw=True)  # cheap for the probe: see state_layout.from_cdr
    launch.start("impedance_controller", "-p", "use_sim_time:=true", "-p", "strategy:=constant", "-p", "d:=40.0",
                 "-p", "wait_for_matches:=['/impedance/offset=1', '/impedance/state=1']")
    launch.start("ik_pid", "-p", "use_sim_time:=true")
    launch.start("arm_sim", "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/ft_sensor/wrench=1', '/ee_pose=1']")
    client = AsyncParameterClient(node, "impedance_controller")
    _spin_until(executor, lambda: client.services_are_ready(), 20.0, "parameter services")
    _spin_until(executor, lambda: len(states) > 50, 30.0, "controller states")

    # d: 40 -> 60
    seen_before = states[-1]["t"]
    results = _set(executor, client, [Parameter("d", value=60.0)])
    assert results[0].successful, results[0].reason
    seen_at_reply = states[-1]["t"]
    _spin_until(executor, lambda: states[-1]["t"] > seen_at_reply + 20 * STEP, 30.0, "states after the change")
    ds = [(s["t"], s["d"]) for s in states]
    switch = [i for i in range(1, len(ds)) if ds[i][1] != ds[i - 1][1]]
    assert len(switch) == 1, f"d changed {len(switch)} times"
    t_switch = ds[switch[0]][0]
    assert ds[switch[0] - 1][1] == 40.0 and ds[switch[0]][1] == 60.0
    # applied at one step boundary, no later than the step after the reply was seen
    assert seen_before < t_switch <= seen_at_reply + 2 * STEP + 1e-12, (seen_before, t_switch, seen_at_reply)
    assert all(ds[i][0] - ds[i - 1][0] == STEP or abs(ds[i][0] - ds[i - 1][0] - STEP) < 1e-12
               for i in range(1, len(ds)))  # no step was skipped or repeated

    # out of range: refused with the reason, d stays 60
    results = _set(executor, client, [Parameter("d", value=-5.0)])
    assert not results[0].successful and results[0].reason
    mark = states[-1]["t"]
    _spin_until(executor, lambda: states[-1]["t"] > mark + 10 * STEP, 30.0, "states after the refusal")
    assert all(s["d"] == 60.0 for s in states if s["t"] > t_switch)
    get = client.get_parameters(["d"])
    _spin_until(executor, get.done, 20.0, "get_parameters")
    assert get.result().values[0].double_value == 60.0

    # strategy: constant -> vuf_mraic, bumpless (the offset does not jump)
    results = _set(executor, client, [Parameter("strategy", value="vuf_mraic")])
    assert results[0].successful, results[0].reason
    at_reply = states[-1]["t"]
    _spin_until(executor, lambda: states[-1]["t"] > at_reply + 20 * STEP, 30.0, "states after the switch")
    ids = [(s["t"], s["strategy_id"], s["delta_x"]) for s in states]
    first = next(i for i, (_t, sid, _x) in enumerate(ids) if sid == state_layout.STRATEGY_IDS["vuf_mraic"])
    assert ids[first - 1][1] == state_layout.STRATEGY_IDS["constant"]
    assert ids[first][0] <= at_reply + 2 * STEP + 1e-12
    # bumpless: delta_x and its rate carry over, so the step at the switch moves delta_x by about
    # what the step before it did (a reset would jump by the whole offset, ~1e-2 m here)
    jump, before = abs(ids[first][2] - ids[first - 1][2]), abs(ids[first - 1][2] - ids[first - 2][2])
    assert jump <= 2.0 * before + 1e-6, f"strategy switch moved delta_x by {jump:.2e} m (step before: {before:.2e} m)"
    assert all(sid == state_layout.STRATEGY_IDS["vuf_mraic"] for _t, sid, _x in ids[first:])
