"""`vuf run --foxglove PORT` serves the running graph over the Foxglove WebSocket protocol: a
client (the `websockets` package, speaking the protocol's JSON and binary frames) sees one
channel per graph topic with the ros2msg schema rosbag2 writes and cdr encoding, subscribes to
the wrench and decodes the messages with rclpy, each at its header stamp (the bag's log time)."""
import json
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

from rclpy.serialization import deserialize_message

from vuf_msgs_py import state_layout, topics
from vuf_msgs_py.schema import ros2msg_schema

VUF = str(Path(sys.executable).with_name("vuf"))
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30 serves (older apps: foxglove.websocket.v1)
MESSAGE_DATA, TIME = 0x01, 0x02  # server binary opcodes


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def connect(port: int, proc, deadline: float):
    from websockets.sync.client import connect as ws_connect

    while True:
        try:
            return ws_connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10)
        except OSError:
            assert proc.poll() is None, "vuf run ended before the server came up"
            assert time.monotonic() < deadline, f"nothing served on port {port}"
            time.sleep(0.2)  # the bridge starts once arm_sim steps: retry the connection


def test_live_wrench_decodes_from_the_websocket(ros_domain, stop_vuf_run, tmp_path):
    port = free_port()
    err = tmp_path / "run.stderr"
    proc = subprocess.Popen([VUF, "run", "plane", "--isolated", "--duration", "60", "--foxglove", str(port),
                             "--out", str(tmp_path / "run")], env=dict(os.environ), stdout=subprocess.DEVNULL,
                            stderr=open(err, "w"), start_new_session=True)
    deadline = time.monotonic() + 120.0
    try:
        ws = connect(port, proc, deadline)
        with ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels, info = {}, None
            while len(channels) < len(topics.TOPICS):
                frame = ws.recv(timeout=30)
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "serverInfo":
                        info = msg
                    elif msg["op"] == "advertise":
                        channels.update({c["topic"]: c for c in msg["channels"]})
            assert info is not None and "time" in info["capabilities"]
            assert set(channels) == set(topics.TOPICS)
            for name, channel in channels.items():
                spec = topics.topic(name)
                assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == \
                    ("cdr", "ros2msg", spec.type), name
                assert channel["schema"] == ros2msg_schema(spec.type), name
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels[topics.WRENCH]["id"]},
                {"id": 2, "channelId": channels[topics.IMPEDANCE_STATE]["id"]}]}))
            wrenches, states, clock = [], [], []
            while len(wrenches) < 20 or len(states) < 5:
                assert time.monotonic() < deadline, (len(wrenches), len(states))
                frame = ws.recv(timeout=30)
                if isinstance(frame, str):
                    continue
                if frame[0] == TIME:
                    clock.append(struct.unpack_from("<Q", frame, 1)[0])
                elif frame[0] == MESSAGE_DATA:
                    sub, log_ns = struct.unpack_from("<IQ", frame, 1)
                    (wrenches if sub == 1 else states).append((log_ns, bytes(frame[13:])))
    finally:
        stop_vuf_run(proc)
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64MultiArray

    stamps = []
    for log_ns, data in wrenches:
        msg = deserialize_message(data, WrenchStamped)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert log_ns == stamp and msg.header.frame_id == topics.BASE_FRAME
        assert abs(msg.wrench.force.x) < 1e3
        stamps.append(stamp)
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    for log_ns, data in states:
        values = state_layout.from_message(deserialize_message(data, Float64MultiArray))
        assert log_ns == round(values["t"] * 1e9) and values["strategy_id"] == 0.0  # plane: constant
    assert clock and clock == sorted(clock), "the server drives the app's clock with sim time"
    assert f"foxglove: serving the graph at ws://127.0.0.1:{port}" in err.read_text()


def test_foxglove_port_taken_is_refused_before_any_node_starts(ros_domain, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run([VUF, "run", "plane", "--isolated", "--foxglove", str(port), "--out",
                                 str(tmp_path / "x")], env=dict(os.environ), capture_output=True, text=True,
                                timeout=60)
    assert result.returncode == 2
    assert f"--foxglove {port}: the port is taken" in result.stderr
    assert not (tmp_path / "x").exists()
