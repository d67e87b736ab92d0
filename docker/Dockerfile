# vuf-force on a full ROS 2 Jazzy install (Ubuntu 24.04, Python 3.12, apt's numpy 1.26).
# Build from the repository root:  docker build -f docker/Dockerfile -t vuf-force .
FROM ros:jazzy-ros-base

ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-scipy python3-matplotlib python3-yaml python3-pytest \
        python3-colcon-common-extensions \
        ros-jazzy-pinocchio ros-jazzy-rosbag2-storage-mcap ros-jazzy-ros2bag \
    && rm -rf /var/lib/apt/lists/*
# Not packaged by apt for Jazzy: bag libraries, the fuzzy oracle used by tests and benchmarks, and
# the sweep engine (Dask) and tuner (Optuna) of vuf sweep / vuf tune (pins as in requirements.lock).
RUN pip3 install --no-cache-dir --break-system-packages \
        mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9 scikit-fuzzy==0.5.0 networkx==3.6.1 \
        dask==2026.11.0 distributed==2026.11.0 optuna==5.1.0 \
        foxglove-sdk==0.30.3 websockets==17.4
# numba (the compiled per-step kernels, vuf_msgs_py.jit) from PyPI, not apt's python3-numba (an
# older release than the one tests/vuf_msgs_py/test_jit.py checks vuf_msgs_py.jit's reading of
# numba's cache index against). 0.68.1 is requirements.lock's pin; its metadata says Requires-Python >=3.10 and numpy >=1.22,<2.6, it
# ships cp312 manylinux_2_28 wheels, and it refuses at import a numpy outside that range. It
# must keep apt's numpy 1.26 (Pinocchio and the rclpy message types are built against it):
# --no-deps with llvmlite pinned by hand, then a check that numpy is still apt's.
RUN pip3 install --no-cache-dir --break-system-packages --no-deps numba==0.68.1 llvmlite==0.50.0 \
    && python3 -c "import numpy, numba; assert numpy.__version__.startswith('1.26'), numpy.__version__; print('numba', numba.__version__, 'with numpy', numpy.__version__)"

WORKDIR /ws
COPY ros_ws/src /ws/src
RUN . /opt/ros/jazzy/setup.sh && colcon build --event-handlers console_direct-
# Compile the kernels once, at build: numba caches them in the installed vuf_msgs_py
# (install/vuf_msgs_py/lib/python3.12/site-packages/vuf_msgs_py/numba-cache/<digest>). The entries are for this
# build machine's CPU model: on another CPU the first run compiles again and says so (an
# `ENV NUMBA_CPU_NAME=generic` before this line makes code that every x86-64 loads, at some
# speed). A read-only install falls back to ~/.cache/vuf-force/numba; set NUMBA_CACHE_DIR when that is
# read-only too.
RUN . /opt/ros/jazzy/setup.sh && . install/setup.sh && python3 -m vuf_bringup.precompile

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod +x /entrypoint.sh
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST MPLBACKEND=Agg
VOLUME /out
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "vuf_bringup", "vuf", "compare", "incline", "--strategies", "constant,ftsmc,vuf_mraic", "--backend", "ros", "--out", "/out/demo"]
