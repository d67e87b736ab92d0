from setuptools import find_packages, setup

# --- pip installs register the package as colcon does (this block is the same in every setup.py
# of ros_ws/src; tests/workspace/test_pip_ament_index.py checks it). colcon runs `setup.py
# install`, which puts the console scripts in lib/<pkg> (setup.cfg) and the data_files below in
# the ament index; pip builds wheels instead, so the two commands that build them add here what
# `ros2 run` looks for: the data_files also in editable installs, and lib/<pkg>/<exe> launchers
# of the console scripts pip writes to <prefix>/bin.
import os

from setuptools.command.editable_wheel import editable_wheel

try:
    from setuptools.command.bdist_wheel import bdist_wheel  # setuptools >= 70.1
except ImportError:  # older setuptools (Ubuntu 24.04): the wheel package's
    from wheel.bdist_wheel import bdist_wheel

LAUNCHER = """#!/bin/sh
# `ros2 run {pkg} {exe}` in a pip install: runs the console script pip wrote to <prefix>/bin
exec "$(dirname -- "$0")/../../bin/{exe}" "$@"
"""


def add_ros2run_launchers(dist, package):
    folder = os.path.join("build", "ros2run", package)
    os.makedirs(folder, exist_ok=True)
    files = []
    for spec in (dist.entry_points or {}).get("console_scripts", []):
        exe = spec.split("=")[0].strip()
        path = os.path.join(folder, exe)
        with open(path, "w") as handle:
            handle.write(LAUNCHER.format(pkg=package, exe=exe))
        os.chmod(path, 0o755)
        files.append(path)
    entry = ("lib/" + package, files)
    if files and entry not in (dist.data_files or []):
        dist.data_files = list(dist.data_files or []) + [entry]


class BdistWheel(bdist_wheel):
    def run(self):
        add_ros2run_launchers(self.distribution, self.distribution.get_name())
        super().run()


class EditableWheel(editable_wheel):
    def run(self):
        add_ros2run_launchers(self.distribution, self.distribution.get_name())
        super().run()

    def _run_install(self, category):
        # setuptools asks the distribution for has_data(), which does not exist (it is
        # has_data_files), so an editable install drops every data file (pypa/setuptools#3399)
        super()._run_install(category)
        if category == "data" and self.distribution.has_data_files():
            self.run_command("install_data")
# --- end of the block

package_name = 'vuf_bringup'

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ['py.typed', 'scenarios/*.yaml', 'arms/*.yaml']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    cmdclass={"bdist_wheel": BdistWheel, "editable_wheel": EditableWheel},
    maintainer="vuf-force developers",
    maintainer_email="dev@vuf-force.invalid",
    description='Orchestrator, scenarios, MCAP recorder, replay, analysis and figures, and the vuf command line.',
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            'mcap_recorder = vuf_bringup.mcap_recorder_node:main',
            'foxglove_bridge = vuf_bringup.foxglove_bridge_node:main',
            'vuf_container = vuf_bringup.container:main',
            'vuf = vuf_bringup.cli:main'
        ],
    },
)
