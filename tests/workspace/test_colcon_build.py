"""colcon builds ros_ws, and every executable is found the way `ros2 run` finds it:
the package's prefix from the ament index, then <prefix>/lib/<pkg>/<exe>."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vuf_bringup.process import PACKAGE_OF_EXECUTABLE

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ["vuf_msgs_py", "vuf_description", "vuf_arm_sim", "vuf_controller", "vuf_bringup"]


def ament_prefix(package: str, ament_prefix_path: str) -> Path:
    """What ament_index_python.get_package_prefix does: the first prefix whose resource index
    has the package marker."""
    for prefix in ament_prefix_path.split(os.pathsep):
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package
        if marker.is_file():
            return Path(prefix)
    raise LookupError(f"package {package} not in the ament index of {ament_prefix_path}")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    colcon = Path(sys.executable).with_name("colcon")
    assert colcon.exists(), "colcon-core must be installed in the venv (requirements.lock)"
    work = tmp_path_factory.mktemp("colcon")
    src = work / "src"
    shutil.copytree(REPO / "ros_ws" / "src", src, ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    env = dict(os.environ)
    proc = subprocess.run([str(colcon), "build", "--base-paths", str(src), "--build-base", str(work / "build"),
                           "--install-base", str(work / "install")],
                          cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return work / "install"


def test_colcon_builds_every_package(colcon_install):
    for package in PACKAGES:
        assert (colcon_install / package / "share" / package / "package.xml").is_file()


def test_executables_found_like_ros2_run(colcon_install):
    ament_prefix_path = os.pathsep.join(str(colcon_install / p) for p in PACKAGES)
    for executable, package in PACKAGE_OF_EXECUTABLE.items():
        exe = ament_prefix(package, ament_prefix_path) / "lib" / package / executable
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
        first_line = exe.read_text().splitlines()[0]
        assert first_line.startswith("#!") and "python" in first_line, first_line
    vuf = ament_prefix("vuf_bringup", ament_prefix_path) / "lib" / "vuf_bringup" / "vuf"
    assert vuf.is_file()
