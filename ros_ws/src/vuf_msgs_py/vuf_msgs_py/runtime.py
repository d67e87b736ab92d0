"""The one way our nodes run: the Jazzy shutdown idiom with a persistent executor.

Spinning in bounded slices (`Slices`) in a ``while rclpy.ok()`` loop exits cleanly on
shutdown (``spin()`` of the PyPI wheel's EventsExecutor does not); SIGINT/SIGTERM raise
ExternalShutdownException or KeyboardInterrupt, both end the node quietly, and a node may end
its own run by setting ``node.finished`` (arm_sim does at the end of the scenario's duration).

Once the node is built, its start-up heap is frozen out of the garbage collector, and a node
that asks for it runs under SCHED_FIFO (`configure_scheduling`): both are what real-time mode
needs from a Python process (docs/benchmarks.md, bench_realtime).
"""
from __future__ import annotations

import gc
import os
import signal
import sys
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence


@dataclass(frozen=True)
class SchedulingParams:
    """How the node's threads are scheduled (the loop nodes declare it; the orchestrator sets
    it in real-time mode only: a FIFO chain in lockstep starves the recorder)."""

    realtime_priority: int = field(default=0, metadata={
        "range": (0, 99), "unit": "",
        "description": "SCHED_FIFO priority of all this node's threads, set at start-up (1-99; 0 = the normal "
                       "scheduler). Needs root, CAP_SYS_NICE or an rtprio limit (docker run --cap-add=SYS_NICE); "
                       "if refused, the node warns and runs on the normal scheduler",
        "read_only": True})
    preload_kernels: bool = field(default=True, metadata={
        "unit": "",
        "description": "load every cached compiled kernel of the node's modules at start-up (~0.5 s of CPU), so "
                       "that no step waits for one: real time needs it. Off, each kernel loads at its first call "
                       "(a run calls ~13 of the ~145 cached), which lockstep does not notice: the orchestrator "
                       "turns it off there",
        "read_only": True})


def configure_scheduling(priority: int, warn: Callable[[str], None]) -> str:
    """Put every thread of this process (the DDS threads included: they carry the messages
    between the callbacks) under SCHED_FIFO at `priority`; later threads inherit it, so nodes
    call this at the end of their set-up. Returns what the node runs under, for diagnostics;
    a refusal is passed to `warn` (as ros2_control's controller manager does), not raised."""
    if not 0 <= int(priority) <= 99:
        raise ValueError(f"realtime_priority = {priority!r}: expected 0 .. 99")
    if priority == 0:
        return "SCHED_OTHER"
    try:
        for tid in sorted(int(t) for t in os.listdir("/proc/self/task")):
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(int(priority)))
            except ProcessLookupError:  # a thread that ended meanwhile
                pass
    except (OSError, AttributeError) as err:  # AttributeError: no sched_setscheduler (not Linux)
        message = (f"could not set SCHED_FIFO priority {priority} ({err}); running on the normal scheduler, "
                   "so real-time deadlines can be missed under load (grant CAP_SYS_NICE or an rtprio limit)")
        warn(message)
        return f"SCHED_OTHER (SCHED_FIFO {priority} refused: {err})"
    return f"SCHED_FIFO {priority}"


def freeze_startup_heap() -> None:
    """Collect once, then move every object alive now out of the collector's reach: a full
    collection of a node's start-up heap (rclpy, numpy, Pinocchio, the fuzzy tables) takes
    ~7 ms here, 3.5 periods at 500 Hz, and it would come at random steps."""
    gc.collect()
    gc.freeze()


def make_executor():
    """The executor our nodes spin: rclpy's EventsExecutor (about twice as fast per message as
    the SingleThreadedExecutor here, measured in docs/benchmarks.md), driven in `Slices` so that it
    returns on shutdown; VUF_EXECUTOR=single selects the SingleThreadedExecutor."""
    if os.environ.get("VUF_EXECUTOR", "events") == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def _warm_kernels(logger, preload: bool = True) -> None:
    """Say once that the kernels will compile at the first message (a cold cache: said with or
    without `preload`, ~25 ms to find out), else, if `preload`, load the cached code now: the
    first step of a real-time run must not wait for it."""
    from . import jit

    note = jit.compile_note()
    if note:
        logger.info(f"{note}: the first steps wait for it (make setup compiles at install)")
    elif preload:
        jit.warm()


def _preloads(node) -> bool:
    """Does the node ask for its kernels at start-up (SchedulingParams.preload_kernels)? A node
    without scheduling parameters (the Foxglove bridge) runs no kernel."""
    params = getattr(node, "params", None)
    try:
        return bool(params["sched"].preload_kernels)
    except (KeyError, TypeError):
        return False


def _ended(nodes) -> bool:
    finished = [getattr(n, "finished", False) for n in nodes]
    return all(finished) or any(f and getattr(n, "exit_code", 0) for f, n in zip(finished, nodes))


# s between two checks of the loop's end (context, stop signal, every node finished): checked
# after every event they cost ~5 us each, ~30 events a lockstep step; a stop waits up to this
CHECK_S = 0.02


class Slices:
    """Spin an executor in slices of about `seconds` each, so that a loop around it can check its
    end (a stop signal, the nodes finished) between slices.

    Not ``spin_once`` in a loop: the wheel's EventsExecutor calls ``Context.ok()`` (Python, a
    lock) and releases and retakes the GIL around every event there, ~12 % of a composed lockstep
    step (py-spy); a composed run steps ~13 % faster in slices (docs/benchmarks.md). Not a
    timeout alone either: while events keep coming (a lockstep chain), that executor's
    ``spin_until_future_complete`` does not return at its timeout. So a steady-clock timer on
    `node` completes each slice's Future; the timeout still ends a slice when nothing else runs."""

    def __init__(self, node, seconds: float) -> None:
        from rclpy.clock import Clock, ClockType

        self.seconds = seconds
        self._future = None
        node.create_timer(seconds, self._end_slice, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _end_slice(self) -> None:
        if self._future is not None and not self._future.done():
            self._future.set_result(None)

    def spin(self, executor) -> None:
        from rclpy.task import Future

        self._future = Future()  # a new one each slice: the wheel's executor adds a done-callback to it
        executor.spin_until_future_complete(self._future, timeout_sec=self.seconds)


def run_node(factory: Callable[[], object], args: Optional[List[str]] = None) -> int:
    return run_nodes([factory], args)


def run_nodes(factories: Sequence[Callable[[], object]], args: Optional[List[str]] = None) -> int:
    """Build the nodes in order and spin them in one executor (one node: its own process; more:
    manual composition, `vuf_bringup.container`). The process ends when every node has finished,
    when one fails (finished with a nonzero `exit_code`: its own process would have exited with
    it) or on a stop signal; then each node is closed (a bag, say) and destroyed, in order, and
    the process exits with the largest exit code.

    Several nodes end on SIGINT/SIGTERM all together, between callbacks: a node's own handler (the
    recorder sets its `finished`) would end that node alone and leave the others spinning."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=sys.argv if args is None else args)
    nodes: List[object] = []
    stop: List[int] = []
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
            if len(factories) > 1:  # after each node: the recorder's set-up installs its own
                for sig in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(sig, lambda signum, _frame: stop.append(signum))
        _warm_kernels(nodes[0].get_logger(), preload=any(_preloads(node) for node in nodes))
        freeze_startup_heap()
        slices = Slices(nodes[0], CHECK_S)  # its timer is the first node's (destroyed with it)
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not stop and not _ended(nodes):
            try:
                slices.spin(executor)
            except RuntimeError:
                # rclpy's handler shuts the context down on SIGINT/SIGTERM from its own thread, so
                # a callback already running can still publish into it (rclpy's RCLError "publisher's
                # context is invalid"): that is the stop asked for, not a failure of the node
                if rclpy.ok():
                    raise
                break
        code = max((int(getattr(n, "exit_code", 0)) for n in nodes), default=0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        # A bad parameter or scenario value: say which, without a traceback.
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    finally:
        # A second Ctrl-C must not interrupt the clean-up (closing a bag, say); SIGTERM and
        # SIGKILL still end a clean-up that hangs.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for node in nodes:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def parse_match_requirements(entries) -> dict:
    """['/topic=2', ...] -> {'/topic': 2}; ValueError naming a malformed entry."""
    out = {}
    for entry in entries:
        topic_name, sep, count = str(entry).partition("=")
        if not sep or not topic_name.startswith("/") or not count.strip().isdigit():
            raise ValueError(f"wait_for_matches entry {entry!r}: expected '/topic=count'")
        out[topic_name] = int(count)
    return out


class MatchGate:
    """Ready once each named publisher has >= n matched subscriptions (or each named
    subscription >= n matched publishers). Lockstep nodes check it before their first
    message, so nothing published at start-up goes to a reader that is not there yet."""

    def __init__(self, endpoints: dict, requirements: dict) -> None:
        unknown = sorted(set(requirements) - set(endpoints))
        if unknown:
            raise ValueError(f"wait_for_matches names {unknown}; this node's topics are {sorted(endpoints)}")
        self._checks = [(name, endpoints[name], n) for name, n in requirements.items()]
        self._open = not self._checks

    def ready(self) -> bool:
        if not self._open:
            self._open = all(_matched(endpoint) >= n for _name, endpoint, n in self._checks)
        return self._open

    def missing(self) -> list:
        """'/topic: 1 of 2 matched' for each requirement not met yet."""
        return [f"{name}: {_matched(endpoint)} of {n} matched" for name, endpoint, n in self._checks
                if _matched(endpoint) < n]


def _matched(endpoint) -> int:
    count = getattr(endpoint, "get_subscription_count", None) or endpoint.get_publisher_count
    return count()
