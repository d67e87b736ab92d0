"""The floor under the lockstep graph: three Python processes passing one message around a ring
(arm_sim → impedance_controller → ik_pid → arm_sim, each hop one raw CDR publish of a
JointState-sized payload, reliable, the graph's QoS), with no work at all in any of them;
optionally a fourth process taking every message as the recorder does. The best lockstep
real-time factor any graph of this shape can reach on this machine is 2 ms over the cycle.
One JSON line.

    python bench/bench_dds_floor.py [--cycles 5000] [--recorder]
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time

HOPS = ("/floor/hop0", "/floor/hop1", "/floor/hop2")
PAYLOAD = bytes(200)  # a JointState of six joints is ~230 bytes of CDR


def _qos():
    from vuf_msgs_py import topics
    from vuf_msgs_py.qos import qos_for

    return qos_for(topics.JOINT_STATES)


def relay(index: int) -> None:
    """Take hop `index`, publish hop `index + 1`; or, index < 0, take every hop (recorder)."""
    import rclpy
    from std_msgs.msg import UInt8MultiArray
    from vuf_msgs_py.runtime import make_executor

    rclpy.init()
    node = rclpy.create_node(f"floor_{'recorder' if index < 0 else index}")
    seen = [0]
    if index < 0:
        for hop in HOPS:
            node.create_subscription(UInt8MultiArray, hop, lambda data: seen.__setitem__(0, seen[0] + 1),
                                     _qos(), raw=True)
    else:
        pub = node.create_publisher(UInt8MultiArray, HOPS[index + 1], _qos())
        node.create_subscription(UInt8MultiArray, HOPS[index], pub.publish, _qos(), raw=True)
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, Exception):
        pass
    finally:
        rclpy.try_shutdown()


def drive(cycles: int, recorder: bool) -> dict:
    import rclpy
    from std_msgs.msg import UInt8MultiArray
    from vuf_bringup.orchestrator import lock_domain
    from vuf_bringup.process import isolated_env
    from vuf_msgs_py.runtime import make_executor

    domain_id, lock = lock_domain()
    env = isolated_env(domain_id)
    children = [subprocess.Popen([sys.executable, __file__, "--relay", str(i)], env=env) for i in (0, 1)]
    if recorder:
        children.append(subprocess.Popen([sys.executable, __file__, "--relay", "-1"], env=env))
    os.environ.update(env)
    rclpy.init(domain_id=domain_id)
    node = rclpy.create_node("floor_driver")
    count = [0]
    pub = node.create_publisher(UInt8MultiArray, HOPS[0], _qos())

    def back(_data: bytes) -> None:
        count[0] += 1
        pub.publish(PAYLOAD)

    node.create_subscription(UInt8MultiArray, HOPS[2], back, _qos(), raw=True)
    executor = make_executor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 60.0
        while count[0] == 0:  # until the ring is matched end to end
            assert time.monotonic() < deadline, "the ring did not close within 60 s"
            pub.publish(PAYLOAD)
            end = time.monotonic() + 0.5
            while count[0] == 0 and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        warm = count[0] + 500
        while count[0] < warm:
            executor.spin_once(timeout_sec=1.0)
        start, first = time.monotonic(), count[0]
        while count[0] < first + cycles:
            executor.spin_once(timeout_sec=1.0)
        wall = time.monotonic() - start
    finally:
        for child in children:
            child.send_signal(2)
        for child in children:
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
        node.destroy_node()
        rclpy.try_shutdown()
        lock.close()
    us = wall / cycles * 1e6
    return {"bench": "dds_floor", "processes": 3 + int(recorder), "recorder": recorder, "cycles": cycles,
            "us_per_cycle": round(us, 1), "lockstep_rtf_ceiling_at_2ms": round(2000.0 / us, 2),
            "machine": platform.node(), "python": platform.python_version()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--recorder", action="store_true", help="a fourth process takes every message")
    parser.add_argument("--relay", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relay is not None:
        relay(args.relay)
        return
    print(json.dumps(drive(args.cycles, args.recorder)), flush=True)


if __name__ == "__main__":
    main()
