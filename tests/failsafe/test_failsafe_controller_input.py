"""impedance_controller as a real process, fed by this test's own publisher of /clock and
/ft_sensor/wrench: non-finite and implausible samples are dropped, counted and the last good
force held; a wrench that stops while the clock goes on makes the controller retract along −x
once input_timeout (50 ms of sim time) has passed, at retract_speed, and say STALE on
/diagnostics; fresh samples resume the controller from the retracted offset."""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import messages, state_layout, topics
from vuf_msgs_py.qos import qos_for

DT_NS = 2_000_000
TIMEOUT = 0.05  # s, input_timeout (default)
SPEED, DISTANCE = 0.05, 0.02  # retract_speed (m/s), retract_distance (m): defaults
F = 2.0  # N, the good force samples
BAD = {10: (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0), 11: (F, 0.0, 0.0, 0.0, 0.0, math.inf),
       12: (1e300, 0.0, 0.0, 0.0, 0.0, 0.0), 13: (-math.inf, 0.0, 0.0, 0.0, 0.0, 0.0)}
STOP = 40  # last step with a wrench


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


def _wrench(t_ns, values):
    return messages.wrench(t_ns, values[:3], values[3:])


def test_bad_samples_held_and_stale_input_retracts(launch, ros_probe):
    _context, node, executor = ros_probe
    states, offsets, diags = {}, {}, []
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE,
                             lambda data: _keep(states, state_layout.from_cdr(data)), qos_for(topics.IMPEDANCE_STATE),
                             raw=True)  # cheap for the probe: see state_layout.from_cdr
    node.create_subscription(Vector3Stamped, topics.OFFSET,
                             lambda m: offsets.__setitem__(messages.stamp_ns(m.header.stamp), m.vector),
                             qos_for(topics.OFFSET))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: diags.extend((messages.stamp_ns(m.header.stamp), s) for s in m.status
                                                    if s.name == "impedance_controller"), qos_for(topics.DIAGNOSTICS))
    pub_wrench = node.create_publisher(WrenchStamped, topics.WRENCH, qos_for(topics.WRENCH))
    pub_clock = node.create_publisher(Clock, topics.CLOCK_TOPIC, qos_for(topics.CLOCK_TOPIC))
    # no /ee_pose and a force from the first sample: no pose pairing, no zeroing at start-up
    launch.start("impedance_controller", "-p", "use_sim_time:=true", "-p", "strategy:=constant",
                 "-p", "ft.tool_pose:=false", "-p", "ft.zero_on_start:=false",
                 "-p", "wait_for_matches:=['/impedance/offset=1', '/impedance/state=1', '/diagnostics=1']")
    _spin_until(executor, lambda: pub_wrench.get_subscription_count() >= 1 and pub_clock.get_subscription_count() >= 1,
                20.0, "the controller's subscriptions")

    def step(k, wrench=True):
        t_ns = k * DT_NS
        pub_clock.publish(messages.clock(t_ns))
        if wrench:
            pub_wrench.publish(_wrench(t_ns, BAD.get(k, (F, 0.0, 0.0, 0.0, 0.0, 0.0))))
            # the answer to the sample (after a stale spell, a watchdog output of the same stamp may come first)
            _spin_until(executor, lambda: t_ns in offsets and states.get(t_ns, {}).get("stale") == 0.0, 20.0,
                        f"the answer to step {k}")
        else:
            end = time.monotonic() + 0.004  # wall pace of the clock alone: a few ms per 2 ms of sim time
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.001)

    for k in range(STOP + 1):
        step(k)
    # Bad samples: dropped and counted, the last good force held, the controller stepped on.
    for k in range(STOP + 1):
        s = states[k * DT_NS]
        assert s["input_ok"] == (0.0 if k in BAD else 1.0), k
        assert s["dropped"] == sum(1 for b in BAD if b <= k), k
        assert s["f"] == F and s["stale"] == 0.0 and s["fault"] == 0.0, (k, s)
    assert len({states[k * DT_NS]["delta_x"] for k in BAD}) == len(BAD), "the controller kept stepping"
    warn = [s for _t, s in diags if s.level == bytes([1])]
    assert warn and "dropped 1 wrench samples" in warn[0].message and "non-finite" in warn[0].message, \
        [s.message for _t, s in diags]
    assert len(warn) == 1, "drops are reported when they start, not once per sample"

    # The wrench stops, the clock goes on: stale after input_timeout of sim time.
    x_stop = states[STOP * DT_NS]["delta_x"]
    k = STOP
    # long enough for the full retract and for the drops (t <= 26 ms) to be over 1 s ago
    while not any(s["stale"] for s in states.values()) or k < STOP + int(1.1 / 0.002):
        k += 1
        step(k, wrench=False)
        assert k < STOP + 2000, "no stale output"
    t_stop = messages.seconds(STOP * DT_NS)
    stale = sorted((t, s) for t, s in states.items() if s["stale"])
    t_first = stale[0][1]["t"]
    assert t_stop + TIMEOUT < t_first <= t_stop + TIMEOUT + 0.01, (t_stop, t_first)
    for t, s in stale:
        assert offsets[t].x == s["delta_x"]
    # retract along -x at retract_speed (sim time), never forward, down to retract_distance
    xs = [(s["t"], s["delta_x"]) for _t, s in stale]
    assert all(b[1] <= a[1] for a, b in zip(xs, xs[1:]))
    for t, x in xs:
        expected = max(x_stop - SPEED * (t - t_first), x_stop - DISTANCE)
        assert abs(x - expected) <= 1e-12, (t, x, expected)
    assert xs[-1][1] == x_stop - DISTANCE
    stale_diags = [(t, s) for t, s in diags if s.level == bytes([3])]
    assert stale_diags and stale_diags[0][0] == stale[0][0], "STALE reported at the first stale output"
    assert "STALE" in stale_diags[0][1].message and "retracting along -x" in stale_diags[0][1].message
    assert len(stale_diags) <= 1 + (xs[-1][0] - t_first) // 1.0, "at most one report per second of sim time"

    # Fresh samples: the controller resumes from the retracted offset, and says ok.
    k += 1
    step(k)
    resumed = states[k * DT_NS]
    assert resumed["stale"] == 0.0 and resumed["input_ok"] == 1.0
    assert abs(resumed["delta_x"] - (x_stop - DISTANCE)) < 1e-4, "resumed from the retracted offset"
    _spin_until(executor, lambda: diags[-1][1].level == bytes([0]), 10.0, "the report that all is well again")
    assert diags[-1][0] == k * DT_NS and diags[-1][1].message == "ok"
    for s in states.values():
        assert all(math.isfinite(v) for v in s.values())


def _keep(states, state):
    states[round(state["t"] * 1e9)] = state
