"""The core backend's compiled stretches (core_kernel, fused_steps) record what the stage
objects stepped one by one record: every message of the bag in the same file order, at the same
log time, with the same bytes (diagnostics and the URDF compared decoded: rclpy leaves its
alignment gaps unwritten), over the events the stretches hand back to the objects (zeroing,
faults and their retract, protective-stop trips, no tool pose), real sensors (noise, filter,
bias, drift: their draws) and a sweep of surfaces and strategies."""
from pathlib import Path

import pytest

from vuf_bringup import core_kernel
from vuf_bringup import scenario as scenarios
from vuf_bringup.core_backend import run_core
from vuf_msgs_py import state_layout, topics


def _file_order(bag_dir: Path) -> list:
    from mcap.reader import make_reader

    out = []
    for path in sorted(Path(bag_dir).glob("*.mcap")):
        with open(path, "rb") as handle:
            for _schema, channel, message in make_reader(handle).iter_messages(log_time_order=False):
                out.append((channel.topic, message.log_time, bytes(message.data)))
    return out


def _comparable(message: tuple) -> tuple:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    topic, log_time, data = message
    if topic == topics.DIAGNOSTICS:
        msg = deserialize_message(data, DiagnosticArray)
        data = [(msg.header.stamp.sec, msg.header.stamp.nanosec, s.name, s.level, s.message,
                 [(kv.key, kv.value) for kv in s.values]) for s in msg.status]
    elif topic == topics.ROBOT_DESCRIPTION:
        data = deserialize_message(data, String).data
    return topic, log_time, data


@pytest.fixture
def endings(monkeypatch) -> list:
    """How each stretch ended (core_kernel.LIMIT, EVENT, TRIPPED), so that a test knows which
    hand-back it exercised."""
    seen = []
    run_steps = core_kernel.run_steps

    def recorded(*args):
        count, why = run_steps(*args)
        seen.append(why)
        return count, why
    monkeypatch.setattr(core_kernel, "run_steps", recorded)
    return seen


def _runs(tmp_path: Path, name: str, strategy: str, overrides=(), duration: float = 1.5):
    sc = scenarios.load(name, list(overrides), strategy=strategy, duration=duration)
    plain = run_core(sc, tmp_path / "plain", fused=False)
    fused = run_core(sc, tmp_path / "fused", fused=True)
    a, b = _file_order(plain.bag_dir), _file_order(fused.bag_dir)
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b)):
        assert _comparable(x) == _comparable(y), f"message {i} ({x[0]} at {x[1]} ns) differs"
    assert plain.fused_steps == 0 and plain.steps == fused.steps
    return fused, b


def _diagnostic_values(messages: list, key: str) -> list:
    return [dict(status[5])[key] for topic, _t, data in map(_comparable, messages) if topic == topics.DIAGNOSTICS
            for status in data]


@pytest.mark.parametrize("name,strategy", [("incline", "vuf_mraic"), ("plane", "constant"), ("sine", "ftsmc"),
                                           ("sine", "vuf_mraic")])
def test_ordinary_runs_equal(name, strategy, tmp_path):
    fused, _ = _runs(tmp_path, name, strategy)
    # the zeroing window (50 samples) and one diagnostics step a second run through the objects
    assert fused.fused_steps > 0.8 * fused.steps


@pytest.mark.parametrize("strategy", ["constant", "vuf_mraic", "ftsmc"])
@pytest.mark.parametrize("k_e", [100.0, 979.0, 9587.0, 30000.0])
def test_a_sweep_of_stiffness_equals(strategy, k_e, tmp_path):
    """Soft foam to stiff wood on the moving sine (contact, transients, the strategies' switches)."""
    fused, _ = _runs(tmp_path, "sine", strategy, [f"environment.k_e={k_e}"], duration=1.0)
    assert fused.fused_steps > 0


def test_the_ur5e_equals(tmp_path):
    # damped-least-squares IK, its own PID defaults and chain
    fused, _ = _runs(tmp_path, "incline", "vuf_mraic", ["plant.arm=ur5e"])
    assert fused.fused_steps > 0.8 * fused.steps


@pytest.mark.parametrize("overrides", [["ft.zero_on_start=false"], ["ft.tool_pose=false"],
                                       ["environment.k_e=30000.0", "task.f_r=20.0"],
                                       ["environment.k_e=100.0", "task.f_r=1.0"]])
def test_other_settings_equal(overrides, tmp_path):
    fused, _ = _runs(tmp_path, "incline", "vuf_mraic", overrides)
    assert fused.fused_steps > 0.8 * fused.steps


def test_a_latched_fault_and_its_retract_equal(tmp_path, endings):
    # a stiff surface pressed hard with little damping: the force rises past f_rate_max (or
    # f_max), the stretch stops before that sample, the objects latch the fault and retract
    fused, messages = _runs(tmp_path, "plane", "constant", ["environment.k_e=30000.0", "task.f_r=45.0",
                                                            "controller.d=5.0"], duration=2.0)
    faults = [state_layout.from_cdr(data)["fault"] for topic, _t, data in messages if topic == topics.IMPEDANCE_STATE]
    assert faults[-1] == 1.0 and 0.0 in faults
    assert 0 < fused.fused_steps < fused.steps // 2  # a latched fault never hands back to a stretch
    assert core_kernel.EVENT in endings


def test_a_protective_stop_equals(tmp_path, endings):
    # f_r above f_max (50 N) on the default plane: the plant's force reflex trips within a
    # stretch's step; the objects engage the stop and report it at that step
    fused, messages = _runs(tmp_path, "plane", "constant", ["task.f_r=60.0"], duration=2.0)
    assert max(int(v) for v in _diagnostic_values(messages, "protective_stops")) >= 1
    assert core_kernel.TRIPPED in endings


@pytest.mark.parametrize("sensor", [["sensor.noise_std=0.05"],
                                    ["sensor.noise_std=0.2", "sensor.cutoff_hz=30.0", "sensor.bias=[0.5, 0, 0, 0, 0, 0]"],
                                    ["sensor.drift_walk=[0.01, 0.01, 0.01, 0, 0, 0]", "sensor.drift_rate=[0.001, 0, 0, 0, 0, 0]",
                                     "sensor.seed=7"]],
                         ids=["noise", "noise filtered and biased", "drift"])
def test_a_real_sensor_equals(sensor, tmp_path, endings):
    # its draws are made a stretch at once and the generators set back after a stretch that
    # stopped early (here: the diagnostics and batch ends, and any event)
    fused, _ = _runs(tmp_path, "incline", "vuf_mraic", sensor, duration=1.5)
    assert fused.fused_steps > 0.8 * fused.steps
    assert core_kernel.LIMIT in endings


def test_a_sensor_whose_stretch_stops_early_equals(tmp_path, endings):
    # noise on a stiff surface pressed hard: a stretch ends at an event mid-way, its unused
    # draws are given back to the generators
    fused, _ = _runs(tmp_path, "plane", "constant", ["sensor.noise_std=0.5", "environment.k_e=30000.0",
                                                     "task.f_r=45.0", "controller.d=5.0"], duration=2.0)
    assert core_kernel.EVENT in endings and fused.fused_steps > 0
