"""Run a scenario through the node graph: four processes (or the four nodes composed in one,
`composed`: lockstep only), one isolated domain, one bag.

Order: mcap_recorder, impedance_controller and ik_pid start first; arm_sim starts last and
does not step before every endpoint of the chain is matched (its `wait_for_matches`), so no
message of the run is published to a reader that is not there yet. Its gate sees only its own
endpoints' matches, as each writer sees its readers: started with the others, arm_sim stepped
while ik_pid's torque writer and arm_sim's reader had matched on one side only, and the first
torque was lost (1 missed command, a 20 s wait, in 2 of 4 runs). Composed, the nodes are all
built before the first spin and their endpoints are in one participant: no such loss was seen.
arm_sim exits when the scenario's sim duration is done (composed: its last report says so); the
recorder is stopped once it holds every message, then the rest. If any node dies, the others
are stopped within seconds and the run fails naming the node and the tail of its stderr
(composed: the container, which holds them all). SIGINT (or SIGTERM) to the orchestrator stops
every node within 3 s (SIGINT to all at once, then SIGTERM, then SIGKILL) and re-raises
KeyboardInterrupt; the recorder, stopped with SIGINT, closes the bag completely (summary and
metadata.yaml). A second Ctrl-C or a SIGTERM during that clean-up is ignored, so it cannot
leave nodes behind.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

import yaml

from vuf_msgs_py import topics
from vuf_arm_sim.protective_stop import REFLEX_RATIO
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description.arms import arm as arm_by_name
from vuf_description.urdf import urdf_text
from vuf_controller.safety import SafetyParams
from vuf_controller.reference import reference_pose

from . import domain as domains
from .process import NodeProcess, executable_command, isolated_env, joined_env, stop_many, wait_for_nodes
from .scenario import Scenario, _section_values
from .stop_signals import ignoring_stop_signals, signals_as_interrupt

ARM_SIM_STEPPED = (topics.WRENCH, topics.JOINT_STATES, topics.CLOCK_TOPIC, topics.EE_POSE, topics.SURFACE,
                   topics.CONTACT_WRENCH)  # once per step in either mode
STEPPED_TOPICS = ARM_SIM_STEPPED + (
    topics.OFFSET, topics.IMPEDANCE_STATE, topics.REFERENCE_POSE, topics.TORQUE_CMD)
NODES = ("mcap_recorder", "impedance_controller", "ik_pid", "arm_sim")
CONTAINER = "vuf_container"  # the process of a composed graph (vuf_bringup.container)
# No sim-time progress for this long ends a run; arm_sim's final acknowledgement wait (20 s)
# and its lockstep command timeout (LOCKSTEP_TIMEOUT_S a step) are well inside it.
STALL_TIMEOUT_S = 60.0
# arm_sim's lockstep_timeout in our runs: a miss holds the last torque, and the run is then no
# longer the core backend's; its own default (1 s) was exceeded by the first step's answer on a
# loaded machine (make test beside two busy loops: arm_sim counted 1 missed command, the trace
# left the core's by 0.002 N). A dead node ends the run at once (`_check_alive`), a frozen one
# after STALL_TIMEOUT_S.
LOCKSTEP_TIMEOUT_S = 20.0


class RunStalled(RuntimeError):
    """The graph stopped making progress while every node was alive."""


class NodeDied(RuntimeError):
    def __init__(self, node: str, code: Optional[int], stderr_tail: str, log: Optional[Path] = None) -> None:
        whole = f" (the whole log: {log})" if log is not None else ""
        super().__init__(f"node {node!r} died (exit code {code}) during the run; last stderr lines{whole}:\n"
                         f"{stderr_tail}")
        self.node = node
        self.code = code


@dataclass
class GraphRunResult:
    bag_dir: Path
    wall_time_s: float
    steps: int
    counts: Dict[str, int] = field(default_factory=dict)
    lost: Dict[str, int] = field(default_factory=dict)  # per topic: published but not recorded
    domain_id: Optional[int] = None


def initial_positions(scenario: Scenario) -> List[float]:
    """Joint angles of the scenario's start pose (reference at t = 0) on its arm, by the same IK
    ik_pid runs (built from the same URDF), from the arm's start seed (vuf_description)."""
    p, R, _v = reference_pose(0.0, scenario.reference_params())
    ik = make_ik(RobotModel(urdf_text(scenario.plant.arm)), scenario.ik)
    result = ik.solve(p, R, arm_by_name(scenario.plant.arm).start.seed)
    if not result.ok:
        raise ValueError(f"scenario {scenario.name}: start pose {list(p)} is not reachable: {result.reason}")
    return [float(v) for v in result.q]


def force_reflex(safety: SafetyParams = SafetyParams()) -> float:
    """arm_sim's force reflex for the controller's f_max (DESIGN §9: the force never exceeds
    1.2 x f_max): set here, so arm_sim needs no import of the controller."""
    return REFLEX_RATIO * safety.f_max


def node_parameters(scenario: Scenario, bag_dir: Path) -> Dict[str, Dict]:
    """The ros__parameters of each node for this scenario (written as --params-file YAML)."""
    run = scenario.run
    ee_pose_readers = 2 if scenario.ft.tool_pose else 1  # the recorder, and the controller when it pairs poses
    # /diagnostics: the recorder and this process's probe (the run's sim time: _SimTimeWatch)
    matches = [f"{topics.WRENCH}=2", f"{topics.JOINT_STATES}=2", f"{topics.CLOCK_TOPIC}=3",
               f"{topics.EE_POSE}={ee_pose_readers}",
               f"{topics.SURFACE}=1", f"{topics.CONTACT_WRENCH}=1", f"{topics.DIAGNOSTICS}=2", f"{topics.TORQUE_CMD}=1"]
    plant = _section_values(scenario.plant, "plant")
    # Real-time mode: the loop under SCHED_FIFO; the recorder one level below it, so it yields to
    # the loop yet runs before any normal process (below SCHED_FIFO it fell behind an overloaded
    # loop and lost what arm_sim could not redeliver). Lockstep has no idle time in a period:
    # there a FIFO chain starves the recorder (1,345 messages lost in a measured run).
    priority = run.realtime_priority if run.mode == "realtime" else 0
    # Lockstep waits for every answer, so a kernel loaded at its first call costs nothing but its
    # load; preloading all of a node's cached kernels took 0.46-0.64 s of CPU per node (a run
    # calls 13 of them) and 1.3 s of a composed start (docs/benchmarks.md)
    sched = {"realtime_priority": priority, "preload_kernels": run.mode == "realtime"}
    return {
        "arm_sim": {"dt": run.dt, "duration": run.duration, "mode": run.mode, "wait_for_matches": matches,
                    "lockstep_timeout": LOCKSTEP_TIMEOUT_S,
                    "initial_positions": initial_positions(scenario), "force_reflex": force_reflex(), "plant": plant,
                    "environment": _section_values(scenario.environment, "environment"),
                    "sensor": _section_values(scenario.sensor, "sensor"), **sched},
        "impedance_controller": {"use_sim_time": True, "dt": run.dt,
                                 **_section_values(scenario.controller, "controller"),
                                 "ft": _section_values(scenario.ft, "ft"),
                                 "wait_for_matches": [f"{topics.OFFSET}=2", f"{topics.IMPEDANCE_STATE}=1"], **sched},
        "ik_pid": {"use_sim_time": True, "dt": run.dt, "lockstep": run.mode == "lockstep",
                   "robot_description": urdf_text(scenario.plant.arm),
                   "reference": _section_values(scenario.reference_params(), "reference"),
                   "pid": _section_values(scenario.pid, "pid"), "ik": _section_values(scenario.ik, "ik"),
                   "wait_for_matches": [f"{topics.TORQUE_CMD}=1", f"{topics.REFERENCE_POSE}=1"], **sched},
        "mcap_recorder": {"output": str(bag_dir), "realtime_priority": max(priority - 1, 0),
                          "preload_kernels": sched["preload_kernels"]},
    }


def node_environment(scenario: Scenario, env: Dict[str, str]) -> Dict[str, str]:
    """The nodes' environment for this scenario. Real-time mode publishes asynchronously: with
    Fast DDS's default synchronous mode a publish blocked for 5-8 ms every 3 s (its periodic
    discovery and heartbeat traffic), 0.3 % of the steps at 500 Hz; in lockstep the extra thread
    hop costs ~25 % of the real-time factor (docs/benchmarks.md). A value the user set is kept."""
    env = dict(env)
    if scenario.run.mode == "realtime":
        env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS")
    return env


def write_params_files(params: Dict[str, Dict], folder: Path) -> Dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for node, values in params.items():
        path = folder / f"{node}.yaml"
        path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}, sort_keys=False))
        paths[node] = path
    return paths


def lock_domain() -> tuple:
    """(domain id, lock handle): an exclusive lock on a free ROS domain id (domain.lock_free_domain)."""
    found = domains.lock_free_domain()
    return found.id, found.lock


class DomainBusy(RuntimeError):
    """The domain to join already runs nodes of a vuf graph."""


# s to look for another graph before joining a domain: a fresh participant sees running nodes
# after 0-3 s (2.6 s for the fifth of a graph, measured on a loaded machine): a best effort
BUSY_CHECK_S = 4.0


class GraphRun:
    """One scenario through the real node graph."""

    def __init__(self, scenario: Scenario, out_dir: Path, progress: Optional[Callable[[float], None]] = None,
                 domain_id: Optional[int] = None, stall_timeout_s: float = STALL_TIMEOUT_S,
                 join: bool = False, foxglove_port: Optional[int] = None, composed: bool = False) -> None:
        """domain_id None: a free domain of its own (locked while the run lasts). join: the
        domain is the user's (their discovery settings are kept, and the run refuses to start
        beside another vuf graph there). foxglove_port: serve the running graph to Foxglove
        on that port (foxglove_bridge, started once arm_sim steps: its subscriptions must not
        count among the matches arm_sim waits for). composed: the four nodes in one process
        (`vuf_bringup.container`), lockstep only (its module says why)."""
        if composed and scenario.run.mode != "lockstep":
            raise ValueError(f"a composed graph runs lockstep only; scenario {scenario.name} runs "
                             f"{scenario.run.mode}: in one thread the recorder's takes queue ahead of the "
                             f"control chain, and the fail-safes between nodes have nothing to guard "
                             f"(run it as processes, without --composed)")
        self.composed = composed
        self.scenario = scenario
        self.join = join
        self.foxglove_port = foxglove_port
        self._env: Dict[str, str] = {}
        self.stall_timeout_s = stall_timeout_s
        self.out_dir = Path(out_dir)
        self.bag_dir = self.out_dir / "bag"
        self.progress = progress
        self.domain_id = domain_id
        self.processes: Dict[str, NodeProcess] = {}
        self.lost: Dict[str, int] = {}

    def run(self) -> GraphRunResult:
        import rclpy
        from rclpy.experimental import EventsExecutor

        lock = None
        if self.domain_id is None:
            self.domain_id, lock = lock_domain()
        graph_lock, holder = domains.lock_graph(self.domain_id)
        if graph_lock is None:
            if lock is not None:
                lock.close()
            raise DomainBusy(f"ROS_DOMAIN_ID {self.domain_id} already runs a vuf graph started on this machine "
                             f"(pid {holder}): stop it, or choose another domain (--domain N, --isolated)")
        base = joined_env(self.domain_id) if self.join else isolated_env(self.domain_id)
        env = self._env = node_environment(self.scenario, base)
        params = write_params_files(node_parameters(self.scenario, self.bag_dir), self.out_dir / "params")
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=self.domain_id)
        probe = rclpy.create_node("vuf_orchestrator", context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(probe)
        start = time.monotonic()
        try:
            with signals_as_interrupt(executor) as loop:
                if self.join:
                    self._refuse_busy_domain(probe, loop)
                # arm_sim's first report (with its first state) proves it runs: it may step (and
                # freeze) before the probe has discovered its node name
                if self.composed:
                    sim_time = self._watch_sim_time(probe)
                    self._start(env, params, probe, loop, NODES, proven=lambda: sim_time.latest is not None)
                else:
                    self._start(env, params, probe, loop, ("mcap_recorder", "impedance_controller", "ik_pid"))
                    sim_time = self._watch_sim_time(probe)
                    self._start(env, params, probe, loop, ("arm_sim",), proven=lambda: sim_time.latest is not None)
                self._wait_for_arm_sim(probe, loop, sim_time)
                counts = self._drain_recorder(probe, loop)
            self._stop_all()
            wall = time.monotonic() - start
            return GraphRunResult(self.bag_dir, wall, self.scenario.steps, counts, dict(self.lost), self.domain_id)
        except KeyboardInterrupt:
            with ignoring_stop_signals():
                stopped = self._stop_all()
            print(f"interrupted: stopped {', '.join(r.name + ' (' + r.signal_used + ')' for r in stopped) or 'no nodes'}"
                  f"; bag so far: {self.bag_dir}", file=sys.stderr)
            raise
        finally:
            with ignoring_stop_signals():
                self._stop_all()
                executor.shutdown()
                probe.destroy_node()
                context.try_shutdown()
                if lock is not None:
                    lock.close()
                graph_lock.close()

    def _refuse_busy_domain(self, probe, executor) -> None:
        """DomainBusy if nodes of ours already run in the domain: two graphs in one domain
        would exchange each other's messages."""
        deadline = time.monotonic() + BUSY_CHECK_S
        while time.monotonic() < deadline:
            present = sorted({name for name, _ns in probe.get_node_names_and_namespaces()} & set(NODES))
            if present:
                raise DomainBusy(f"ROS_DOMAIN_ID {self.domain_id} already runs {', '.join(present)}: another "
                                 f"graph is there; stop it, or choose another domain (--domain N, --isolated)")
            executor.spin_once(timeout_sec=0.05)

    def _log(self, name: str) -> Path:
        """Where a process's stderr (its node's log) goes: the run's logs/, kept with the bag."""
        return self.out_dir / "logs" / f"{name}.log"

    def _start(self, env, params, probe, executor, names, proven: Callable[[], bool] = lambda: False) -> None:
        if self.composed:  # arm_sim built last: it steps once the others' endpoints match
            files = [a for name in names for a in ("--params-file", str(params[name]))]
            cmd = executable_command(CONTAINER) + list(names) + ["--ros-args"] + files
            self.processes[CONTAINER] = NodeProcess(f"{CONTAINER} ({', '.join(names)})", cmd, env,
                                                    stderr_path=self._log(CONTAINER))
        else:
            for name in names:
                cmd = executable_command(name) + ["--ros-args", "--params-file", str(params[name])]
                self.processes[name] = NodeProcess(name, cmd, env, stderr_path=self._log(name))
        wait_for_nodes(probe, executor, names, timeout=60.0, processes=list(self.processes.values()),
                       proven=proven)

    def _start_foxglove(self) -> None:
        cmd = executable_command("foxglove_bridge") + ["--ros-args", "-p", f"port:={self.foxglove_port}"]
        self.processes["foxglove_bridge"] = NodeProcess("foxglove_bridge", cmd, self._env,
                                                        stderr_path=self._log("foxglove_bridge"))
        print(f"foxglove: serving the graph at ws://127.0.0.1:{self.foxglove_port} (Foxglove: Open connection, "
              f"Foxglove WebSocket; layout docs/foxglove/vuf-force.json)", file=sys.stderr, flush=True)

    def _check_alive(self, allow_finished: str = "") -> None:
        for name, proc in self.processes.items():
            code = proc.poll()
            if code is not None and not (name == allow_finished and code == 0):
                tail = proc.stderr_tail()
                self._stop_all()
                raise NodeDied(proc.name, code, tail, proc.stderr_path)

    @staticmethod
    def _watch_sim_time(probe) -> "_SimTimeWatch":
        from diagnostic_msgs.msg import DiagnosticArray
        from vuf_msgs_py.qos import qos_for

        watch = _SimTimeWatch()
        watch.subscription = probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, watch.on_diagnostics,
                                                       qos_for(topics.DIAGNOSTICS))
        return watch

    def _wait_for_arm_sim(self, probe, executor, sim_time: "_SimTimeWatch") -> None:
        """Until arm_sim's run is done: its process exits, or (composed) its last report comes,
        stamped at the end of the run (`_finish`; the periodic ones stop a step short of it)."""
        arm = self.processes[CONTAINER if self.composed else "arm_sim"]
        end = self.scenario.steps * self.scenario.run.dt - 0.5 * self.scenario.run.dt
        last_report = 0.0
        seen, moved_at = sim_time.latest, time.monotonic()
        while arm.poll() is None and not (self.composed and (sim_time.latest or 0.0) >= end):
            self._check_alive(allow_finished="arm_sim")  # it may finish between the two polls
            executor.spin_once(timeout_sec=0.05)
            if sim_time.latest != seen:
                seen, moved_at = sim_time.latest, time.monotonic()
                if self.foxglove_port is not None and "foxglove_bridge" not in self.processes:
                    self._start_foxglove()
            elif time.monotonic() - moved_at > self.stall_timeout_s:  # arm_sim alone bounds each step
                raise RunStalled(f"sim time stood at {seen or 0.0:.3f} s for {self.stall_timeout_s:g} s of wall "
                                 f"time while arm_sim ran; stopping the nodes (bag so far: {self.bag_dir})")
            if self.progress and time.monotonic() - last_report > 0.2:
                self.progress(sim_time.latest or 0.0)
                last_report = time.monotonic()
        self._check_alive(allow_finished="arm_sim")
        probe.destroy_subscription(sim_time.subscription)
        if self.progress:
            self.progress(self.scenario.run.duration)

    def _drain_recorder(self, probe, executor, timeout: float = 20.0) -> Dict[str, int]:
        """Wait until the recorder holds every stepped message, then stop it (closing the bag)."""
        from std_srvs.srv import Trigger

        client = probe.create_client(Trigger, "/mcap_recorder/stats")
        expected = self.scenario.steps
        # In real-time mode only arm_sim publishes exactly once per step; the others answer
        # what reaches them in time.
        stepped = STEPPED_TOPICS if self.scenario.run.mode == "lockstep" else ARM_SIM_STEPPED
        deadline = time.monotonic() + timeout
        counts: Dict[str, int] = {}
        last_total = -1
        while time.monotonic() < deadline:
            self._check_alive(allow_finished="arm_sim")
            if not client.wait_for_service(timeout_sec=1.0):
                executor.check()
                continue
            future = client.call_async(Trigger.Request())
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            if future.done() and future.result() is not None:
                counts = json.loads(future.result().message)["counts"]
                if all(counts.get(t, 0) >= expected for t in stepped):
                    break
                total = sum(counts.values())
                if total > last_total:  # still catching up: a lagging recorder gets more time
                    deadline = max(deadline, time.monotonic() + timeout)
                    last_total = total
            time.sleep(0.05)  # poll interval of a status query, not a synchronisation
        probe.destroy_client(client)
        self.lost = {t: expected - counts.get(t, 0) for t in stepped if counts.get(t, 0) < expected}
        if self.lost:  # nothing lost silently: the run reports it (metrics.json, summary)
            print(f"warning: the recorder holds fewer messages than were published: {self.lost}", file=sys.stderr)
        recorder = self.processes[CONTAINER if self.composed else "mcap_recorder"]
        result = recorder.stop()  # composed: every node, the recorder closing the bag among them
        if result.returncode != 0:
            raise NodeDied(recorder.name, result.returncode, recorder.stderr_tail(), recorder.stderr_path)
        return counts

    def _stop_all(self) -> List:
        return stop_many([p for p in self.processes.values() if p.popen.returncode is None])


class _SimTimeWatch:
    """The latest sim time arm_sim reported (None before its first report), from the stamps of
    its /diagnostics: one with its first state, one each sim second, one at each protective stop
    and refusal. That is all the progress line and the stall guard need; a /clock subscription
    here made arm_sim deliver one more message every step and this process take it (lockstep
    RTF 0.68-0.73 with it, 0.73-0.76 without, alternated: docs/benchmarks.md, bench_loop_rtf)."""

    def __init__(self) -> None:
        self.latest: Optional[float] = None
        self.subscription = None

    def on_diagnostics(self, msg) -> None:
        if any(status.name == "arm_sim" for status in msg.status):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.latest = t if self.latest is None else max(self.latest, t)
