"""Every bad scenario key or value, and every bad node parameter, is refused by the real
executables with exit code 2 and a message that names it: `vuf run` on scenario files and
--set overrides, the nodes on --ros-args parameters (unknown names included, which ROS would
ignore silently)."""
import subprocess
import sys
import time
from pathlib import Path

from vuf_bringup.process import executable_command

VUF = str(Path(sys.executable).with_name("vuf"))

FILES = {
    "duplicate.yaml": ("name: dup\nduration: 1.0\nduration: 2.0\n", "key 'duration' given twice"),
    "syntax.yaml": ("name: broken\ncontroller: {d: [40.0\n", "not valid YAML"),
    "section.yaml": ("name: typo\ncontroler:\n  d: 40.0\n", "unknown key 'controler'"),
    "nested.yaml": ("name: nested\nenvironment:\n  k_e: 320.0\n  surfac: plane\n", "'environment.surfac'"),
}
OVERRIDES = [
    (["controller.d=-1"], "controller.d = -1.0 is out of range"),
    (["controller.dd=1"], "unknown key 'controller.dd'"),
    (["controller.d_min=100", "controller.d_max=50"], "d_min=100.0: expected <= d_max=50.0"),
    (["environment.surface=wavy"], "environment.surface = 'wavy' is not one of"),
    (["sensor.noise_std=.nan"], "sensor.noise_std = nan is not finite"),
    (["dt=0.00012345678"], "dt = 0.00012345678 s: expected a whole number of nanoseconds"),
    (["duration=0.001", "dt=0.002"], "duration = 0.001 is out of range"),
    (["task.f_r=abc"], "task.f_r = 'abc': expected double"),
    (["pid.kp=[1, 2]"], "PIDParams.kp"),
    (["plant.arm=ur10"], "plant.arm = 'ur10' is not one of ['kong_huang', 'ur5e']"),
    (["controller.d=[1,"], "--set 'controller.d=[1,': not valid YAML"),
]
NODES = [
    ("impedance_controller", ["-p", "f_maxx:=3.0"], "unknown parameter(s) 'f_maxx' (did you mean 'f_max'?)"),
    ("impedance_controller", ["-p", "f_max:=-3.0"], "f_max"),
    ("impedance_controller", ["-p", "d_min:=100.0", "-p", "d_max:=50.0"], "d_min=100.0: expected <= d_max=50.0"),
    ("ik_pid", ["-p", "input_timeout:=0.0"], "input_timeout"),
    ("ik_pid", ["-p", "pid.kp:=[1.0, 2.0]"], "PIDParams.kp"),
    ("ik_pid", ["-p", "robot_description:=<robot name='empty'/>"], "Pinocchio cannot build a model"),
    ("ik_pid", ["-p", "robot_description:=not a urdf"], "expected URDF text"),
    ("arm_sim", ["-p", "plant.arm:=ur10"], "arm = 'ur10' is not one of ['kong_huang', 'ur5e']"),
    ("arm_sim", ["-p", "environment.ke:=1.0"], "'environment.ke' (did you mean 'environment.k_e'?)"),
    ("arm_sim", ["-p", "environment.k_e:=1.0e9"], "environment.k_e"),
    ("mcap_recorder", ["-p", "output:=/tmp/never-written", "-p", "topics:=['/clok']"], "'/clok'"),
]


def _run_all(commands, env=None, timeout=300.0):  # a bound: Python start-ups are slow on a loaded machine
    """Start every command at once (each is mostly Python start-up), then collect them."""
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for cmd in commands]
    deadline = time.monotonic() + timeout
    results = []
    for proc in procs:
        try:
            _out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        results.append((proc.returncode, err))
    return results


def test_vuf_run_refuses_bad_scenarios_naming_the_key(tmp_path):
    commands, expected = [], []
    for name, (text, message) in FILES.items():
        (tmp_path / name).write_text(text)
        commands.append([VUF, "run", str(tmp_path / name), "--backend", "core", "--out", str(tmp_path / f"o-{name}")])
        expected.append(message)
    for i, (sets, message) in enumerate(OVERRIDES):
        cmd = [VUF, "run", "plane", "--backend", "core", "--out", str(tmp_path / f"o{i}")]
        for s in sets:
            cmd += ["--set", s]
        commands.append(cmd)
        expected.append(message)
    for cmd, message, (code, err) in zip(commands, expected, _run_all(commands)):
        assert code == 2, (cmd, code, err[-1500:])
        assert "vuf run: error:" in err and message in err, (cmd, err[-1500:])
        assert "Traceback" not in err
    assert not any(tmp_path.glob("o*/metrics.json")), "nothing ran"


def test_nodes_refuse_bad_parameters_naming_them(ros_domain):
    import os

    commands = [executable_command(exe) + ["--ros-args", *args] for exe, args, _m in NODES]
    for (exe, args, message), (code, err) in zip(NODES, _run_all(commands, env=dict(os.environ))):
        assert code == 2, (exe, args, code, err[-1500:])
        assert "error:" in err and message in err, (exe, args, err[-1500:])
        assert "Traceback" not in err
