"""The core backend's recording cost per step, outside the three stages: encoding the ten
messages of a step, reading back what the stages take, writing them to the bag.

Two ways, on the same numbers (a recorded 2 s incline run's arm outputs and the stages'
results are not needed: the cost depends on the message sizes, not the values):
- per_message: what the core loop did before issue 14: one `vuf_msgs_py.cdr` encode per
  message, the nodes' decoders on the wrench, pose, joint state and torque, one
  `BagWriter.write` per message;
- batched: `vuf_bringup.step_batch.StepBatch` (the loop now): the numbers into a row, one
  `cdr_batch` encode per topic every 256 steps, one `BagWriter.write_steps` per batch.
CPU time of this process, the bag's writing included (in-process since the writer assembles
its records itself; before, a writer process on the other core did it and was not counted),
so that a loaded machine changes the figure less than wall time would. One JSON line.

    python bench/bench_step_encode.py [--steps 12500] [--repeat 3]
"""
import argparse
import json
import operator
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from vuf_bringup.bag.writer import BagWriter
from vuf_bringup.core_backend import _slots
from vuf_bringup.step_batch import StepBatch
from vuf_description.model import JOINT_NAMES
from vuf_msgs_py import cdr, messages, state_layout, topics
from vuf_msgs_py.messages import quaternion_from_matrix

DT_NS = 2_000_000
LABELS = state_layout.IMPEDANCE_STATE_LABELS


def _inputs(steps: int):
    rng = np.random.default_rng(0)
    rotation = np.array(messages.matrix_from_quaternion((0.1, 0.7, 0.1, 0.7)))
    values = {name: float(v) for name, v in zip(LABELS, rng.normal(size=len(LABELS)))}
    return [dict(wrench=rng.normal(size=6), p=rng.normal(size=3), R=rotation, q=rng.normal(size=6),
                 qd=rng.normal(size=6), tau=rng.normal(size=6), x_e=0.5, true=rng.normal(size=6),
                 values=values, tau_cmd=rng.normal(size=6), p_ref=rng.normal(size=3), R_ref=rotation)
            for _ in range(64)]  # cycled: the cost does not depend on the values


def per_message(writer: BagWriter, steps: int, inputs) -> None:
    write = writer.write
    for k in range(steps):
        t_ns, x = k * DT_NS, inputs[k % len(inputs)]
        w = x["wrench"].tolist()
        wrench = cdr.wrench_stamped(t_ns, w[:3], w[3:])
        write(topics.WRENCH, wrench, t_ns)
        p = x["p"].tolist()
        pose = cdr.pose_stamped(t_ns, p, quaternion_from_matrix(x["R"]))
        write(topics.EE_POSE, pose, t_ns)
        joints = cdr.joint_state(t_ns, JOINT_NAMES, x["q"], x["qd"], x["tau"])
        write(topics.JOINT_STATES, joints, t_ns)
        write(topics.CLOCK_TOPIC, cdr.clock(t_ns), t_ns)
        write(topics.SURFACE, cdr.point_stamped(t_ns, (x["x_e"], p[1], p[2])), t_ns)
        c = x["true"].tolist()
        write(topics.CONTACT_WRENCH, cdr.wrench_stamped(t_ns, c[:3], c[3:]), t_ns)
        seen = cdr.read_wrench_stamped(wrench)
        messages.matrix_from_quaternion(cdr.read_pose_stamped(pose).values[3:])
        values = x["values"]
        write(topics.OFFSET, cdr.vector3_stamped(t_ns, (values["delta_x"], 0.0, 0.0)), t_ns)
        write(topics.IMPEDANCE_STATE, cdr.float64_multi_array(*state_layout.pack(values)), t_ns)
        seen = cdr.read_joint_state(joints)
        torque = cdr.joint_state(t_ns, JOINT_NAMES, effort=x["tau_cmd"])
        write(topics.TORQUE_CMD, torque, t_ns)
        write(topics.REFERENCE_POSE, cdr.pose_stamped(t_ns, x["p_ref"], quaternion_from_matrix(x["R_ref"])), t_ns)
        np.array(cdr.read_joint_state(torque).effort)
    del seen


def batched(writer: BagWriter, steps: int, inputs) -> None:
    batch = StepBatch(writer, _slots(6))
    state_values = operator.itemgetter(*LABELS)
    for k in range(steps):
        t_ns, x = k * DT_NS, inputs[k % len(inputs)]
        w = tuple(x["wrench"].tolist())
        p = x["p"].tolist()
        quaternion = quaternion_from_matrix(x["R"])
        q, qd = tuple(x["q"].tolist()), tuple(x["qd"].tolist())
        messages.matrix_from_quaternion(quaternion)
        values = x["values"]
        tau = np.array(x["tau_cmd"], dtype=np.float64)
        batch.step(t_ns, (*w, *p, *quaternion, *q, *qd, *x["tau"].tolist(), x["x_e"], p[1], p[2],
                          *x["true"].tolist(), values["delta_x"], 0.0, 0.0, *state_values(values),
                          *tau.tolist(), *x["p_ref"].tolist(), *quaternion_from_matrix(x["R_ref"])))
    batch.flush()


def _measure(fn, steps: int, inputs, tmp: Path, tag: str) -> float:
    writer = BagWriter(tmp / tag)
    writer.add_graph_topics()
    start = time.process_time()
    fn(writer, steps, inputs)
    writer.close()  # the last chunk, the summary: part of the writing
    cpu = time.process_time() - start
    return cpu / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=12_500)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    inputs = _inputs(args.steps)
    out = {"bench": "step_encode", "steps": args.steps, "machine": platform.node(),
           "python": platform.python_version(), "numpy": np.__version__}
    with open("/proc/loadavg") as handle:
        out["loadavg"] = handle.read().split()[0]
    results = {"per_message": [], "batched": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for name, fn in (("per_message", per_message), ("batched", batched)):
                results[name].append(_measure(fn, args.steps, inputs, Path(tmp), f"{name}{i}"))
    for name, runs in results.items():
        out[f"{name}_us_per_step"] = round(float(np.median(runs)), 1)
        out[f"{name}_runs"] = [round(r, 1) for r in runs]
    out["speedup"] = round(out["per_message_us_per_step"] / out["batched_us_per_step"], 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
