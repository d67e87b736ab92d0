"""A pip install registers every package as colcon does, so the real `ros2 run` and `ros2 pkg
executables` find them: the lookups below are ros2run's (ament_index_python's package prefix,
then the executable files in <prefix>/lib/<pkg>), in the project's venv and in a fresh prefix
installed editable and from wheels."""
import importlib.metadata
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("vuf_msgs_py", "vuf_description", "vuf_arm_sim", "vuf_controller", "vuf_bringup")
BLOCK = re.compile(r"# --- pip installs register.*?# --- end of the block\n", re.S)


def console_scripts(package: str) -> set:
    return {ep.name for ep in importlib.metadata.distribution(package).entry_points
            if ep.group == "console_scripts"}


def lookup(prefix_path: str) -> dict:
    """{package: (prefix, share dir, sorted executables)} as ros2run and ros2pkg find them,
    in a child process (ament_index_python reads AMENT_PREFIX_PATH)."""
    code = (
        "import json, os, sys\n"
        "from ament_index_python.packages import get_package_prefix, get_package_share_directory\n"
        "out = {}\n"
        "for pkg in sys.argv[1:]:\n"
        "    prefix = get_package_prefix(pkg)\n"
        "    lib = os.path.join(prefix, 'lib', pkg)\n"
        "    exes = sorted(f for f in os.listdir(lib) if os.path.isfile(os.path.join(lib, f))\n"
        "                  and os.access(os.path.join(lib, f), os.X_OK)) if os.path.isdir(lib) else []\n"
        "    out[pkg] = [prefix, get_package_share_directory(pkg), exes]\n"
        "print(json.dumps(out))\n")
    env = dict(os.environ, AMENT_PREFIX_PATH=prefix_path)
    proc = subprocess.run([sys.executable, "-c", code, *PACKAGES], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json
    return json.loads(proc.stdout.splitlines()[-1])


def check_prefix(prefix: Path) -> None:
    found = lookup(str(prefix))
    for package in PACKAGES:
        pkg_prefix, share, exes = found[package]
        assert Path(pkg_prefix) == prefix, (package, pkg_prefix)
        assert (Path(share) / "package.xml").is_file(), share
        assert f"<name>{package}</name>" in (Path(share) / "package.xml").read_text()
        assert set(exes) == console_scripts(package), (package, exes)


def test_venv_resolves_every_package_and_executable():
    check_prefix(Path(sys.prefix))
    assert lookup(sys.prefix)["vuf_controller"][2] == ["ik_pid", "impedance_controller"]


def test_ros2run_path_runs_the_console_script():
    """What `ros2 run vuf_bringup vuf --help` executes: <prefix>/lib/vuf_bringup/vuf."""
    exe = Path(sys.prefix) / "lib" / "vuf_bringup" / "vuf"
    proc = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, AMENT_PREFIX_PATH=sys.prefix))
    assert proc.returncode == 0, proc.stderr
    assert "usage: vuf" in proc.stdout


@pytest.mark.parametrize("editable", [True, False], ids=["editable", "wheel"])
def test_fresh_venv_install_registers_the_packages(tmp_path, editable):
    """A new venv (its dependencies through a .pth to the project's site-packages, as
    ../shared/tools/ros2cli-check does). Never `pip install --prefix` from the project's venv:
    pip then uninstalls the project's own editable installs first."""
    prefix = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(prefix)], check=True, timeout=120)
    site = next(Path(sys.prefix).glob("lib/python3*/site-packages"))
    (next(prefix.glob("lib/python3*/site-packages")) / "zz_project.pth").write_text(f"{site}\n")
    args = [str(prefix / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-deps",
            "--no-build-isolation", "--disable-pip-version-check"]
    for package in PACKAGES:
        source = str(REPO / "ros_ws" / "src" / package)
        args += ["-e", source] if editable else [source]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    check_prefix(prefix)
    launcher = prefix / "lib" / "vuf_controller" / "impedance_controller"
    assert (prefix / "bin" / "impedance_controller").is_file()
    assert launcher.read_text().startswith("#!/bin/sh") and "../../bin/impedance_controller" in launcher.read_text()


def test_setup_py_blocks_are_identical():
    blocks = {p: BLOCK.findall((REPO / "ros_ws" / "src" / p / "setup.py").read_text()) for p in PACKAGES}
    assert all(len(b) == 1 for b in blocks.values()), {p: len(b) for p, b in blocks.items()}
    assert len({b[0] for b in blocks.values()}) == 1, "the ament/pip block differs between setup.py files"
