"""`vuf_container NODE... --ros-args ...`: several of our nodes composed in one process.

    ros2 run vuf_bringup vuf_container mcap_recorder impedance_controller ik_pid arm_sim \\
        --ros-args --params-file recorder.yaml --params-file controller.yaml ...

ROS 2's manual composition for our Python nodes: the same node classes the executables run, built
in the order given, in one context and one EventsExecutor, so every message between them is
delivered within the process. In lockstep that is the graph's fast form: the hand-over of a
message between processes costs ~85 us of the reader's CPU and ~88 us of the writer's on the
2-core VM, within one process ~3.5 us (docs/benchmarks.md, bench_composed). Each node keeps its
name, topics, parameters and services, so `ros2 node list`, `ros2 param set` and a recorder
elsewhere see the same graph. Each node reads its own section of the params files (keyed by
node name), as rclpy does for any node; a `-p name:=value` reaches every node of the process, and
a node that does not declare `name` refuses it, so per-node values go in a params file.

What is not the same as separate processes: a node that fails takes the others with it, so the
fail-safes between nodes (arm_sim holding its last torque, then a protective stop, when ik_pid
goes quiet) have nothing to guard here; `vuf run --composed` runs lockstep only for that reason
and because a single thread serves the recorder's takes ahead of the control chain's callbacks
(real time was measured no better composed). The process ends on SIGINT/SIGTERM (every node
closed, the bag completely), when every node has finished, or when one fails (finished with an
exit code, which the process then exits with).
"""
from __future__ import annotations

import importlib
import sys
from typing import Callable, Dict, List, Optional

# node name -> "module:Class"; imported only when named (each node's imports cost start-up time)
COMPOSABLE: Dict[str, str] = {
    "mcap_recorder": "vuf_bringup.mcap_recorder_node:McapRecorderNode",
    "impedance_controller": "vuf_controller.impedance_controller_node:ImpedanceControllerNode",
    "ik_pid": "vuf_controller.ik_pid_node:IkPidNode",
    "arm_sim": "vuf_arm_sim.arm_sim_node:ArmSimNode",
}


def node_factories(names: List[str]) -> List[Callable[[], object]]:
    """The node classes for `names`, in order; ValueError for an unknown or repeated name."""
    if not names:
        raise ValueError(f"name the nodes to compose: any of {', '.join(COMPOSABLE)}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{', '.join(repeated)} named twice: one node per name in a graph")
    unknown = [n for n in names if n not in COMPOSABLE]
    if unknown:
        raise ValueError(f"unknown node {', '.join(unknown)}: expected any of {', '.join(COMPOSABLE)}")
    factories = []
    for name in names:
        module, _, cls = COMPOSABLE[name].partition(":")
        factories.append(getattr(importlib.import_module(module), cls))
    return factories


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args

    from vuf_msgs_py.runtime import run_nodes

    argv = list(sys.argv if args is None else args)
    names = remove_ros_args(argv)[1:]
    if any(n in ("-h", "--help") for n in names):
        print(__doc__.strip())
        return 0
    try:
        factories = node_factories(names)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return run_nodes(factories, argv)


if __name__ == "__main__":
    raise SystemExit(main())
