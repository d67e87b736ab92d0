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

WORKDIR /ws
COPY ros_ws/src /ws/src
RUN . /opt/ros/jazzy/setup.sh && colcon build --event-handlers console_direct-

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod +x /entrypoint.sh
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST MPLBACKEND=Agg
VOLUME /out
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "vuf_bringup", "vuf", "compare", "incline", "--strategies", "constant,ftsmc,vuf_mraic", "--backend", "ros", "--out", "/out/demo"]
