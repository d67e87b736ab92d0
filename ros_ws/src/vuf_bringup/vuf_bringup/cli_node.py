"""The short-lived node behind the `vuf topic|node|param` verbs (ros2cli's DirectNode, no daemon).

One hidden node (``_vuf_cli_<pid>``, so `vuf node list` and `ros2 node list` leave it out) in
its own rclpy Context, in the environment's ROS_DOMAIN_ID with the environment's discovery
settings, spun by one persistent SingleThreadedExecutor. Without a daemon the graph starts
empty, so every verb waits for what it needs (a node, a topic's publishers, a service) with a
timeout and says what it waited for, instead of ros2cli's fixed spin.
"""
from __future__ import annotations

import functools
import os
import sys
import threading
import time
from typing import Any, Callable, List, Optional, Sequence, Tuple

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSPresetProfiles, QoSProfile,
                       ReliabilityPolicy)

HIDDEN_PREFIX = "_"
# s a listing verb spins for discovery. ros2cli's DirectNode spins 0.5 s, but it normally asks
# its daemon, which has the graph already; a fresh Fast DDS participant here sees a running
# node after 0-3 s (late ones wait for the 3 s builtin announcement/heartbeat period).
DEFAULT_SPIN_TIME = 3.5
ECHO_DEFAULT_PROFILE = "sensor_data"  # ros2 topic echo's starting profile


SHUTDOWN_GRACE_S = 5.0


def _exit_after_hung_shutdown(code: int) -> None:
    print(f"vuf: ROS shutdown did not finish within {SHUTDOWN_GRACE_S:g} s; exiting without it",
          file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(code)


class CliError(Exception):
    """A failure the verb reports as one line on stderr, exit code 1 (ros2cli returns a string)."""


def verb(func: Callable[[Any], int]) -> Callable[[Any], int]:
    """A verb's `func(args)`: CliError -> its message on stderr and exit 1; a closed stdout
    (``vuf topic echo ... | head``) ends quietly."""
    @functools.wraps(func)
    def run(args: Any) -> int:
        try:
            return int(func(args) or 0)
        except CliError as exc:
            print(exc, file=sys.stderr)
            return 1
        except BrokenPipeError:
            # no second BrokenPipeError when Python flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
    return run


def is_hidden(name: str) -> bool:
    """ros2cli's rule: a name is hidden if any of its tokens starts with ``_``."""
    return any(token.startswith(HIDDEN_PREFIX) for token in name.split("/"))


def absolute_node_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def domain_id() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)


class CliNode:
    """Context manager: ``with CliNode() as cli: cli.node ...``; always shuts down."""

    def __init__(self, name: Optional[str] = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(args=["vuf"], context=self.context)  # domain and discovery from the env
        self.node = rclpy.create_node(name or f"{HIDDEN_PREFIX}vuf_cli_{os.getpid()}",
                                      context=self.context, start_parameter_services=False,
                                      enable_rosout=False, use_global_arguments=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.created = time.monotonic()

    def __enter__(self) -> "CliNode":
        return self

    def __exit__(self, exc_type: Any, *_exc: Any) -> None:
        self.close(exit_code=0 if exc_type is None else 1)

    def close(self, exit_code: int = 0) -> None:
        """Shut the node and context down. A teardown that hangs (seen once on a loaded CI
        machine: `topic echo --once` had printed its message, then sat in shutdown for 20 s)
        is cut short after SHUTDOWN_GRACE_S with a message, so a verb never outlives its work."""
        watchdog = threading.Timer(SHUTDOWN_GRACE_S, _exit_after_hung_shutdown, args=(exit_code,))
        watchdog.daemon = True
        watchdog.start()
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            self.context.try_shutdown()
        finally:
            watchdog.cancel()

    def ok(self) -> bool:
        return self.context.ok()

    def spin_once(self, timeout_sec: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)

    def spin_for(self, seconds: float) -> None:
        """Spin for a fixed time: only for listing verbs, which cannot know what to wait for."""
        deadline = time.monotonic() + seconds
        while self.ok() and time.monotonic() < deadline:
            self.spin_once(min(0.05, max(deadline - time.monotonic(), 0.0)))

    def spin_until(self, predicate: Callable[[], bool], timeout: Optional[float]) -> bool:
        """Spin until `predicate()` holds (True) or `timeout` s pass (False; None = forever)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.ok():
            if predicate():
                return True
            if deadline is not None and time.monotonic() >= deadline:
                return False
            self.spin_once(0.05)
        return False

    def spin_until_stable(self, read: Callable[[], Any], settle: float = 1.0,
                          minimum: float = DEFAULT_SPIN_TIME, timeout: float = 3 * DEFAULT_SPIN_TIME) -> Any:
        """`read()` once this node has spun `minimum` s (measured from its creation) and the
        value has not changed for `settle` s, or after `timeout` s. Without a daemon the graph
        arrives participant by participant (2.6 s for the fifth on a loaded machine), and a
        node's endpoints after the node itself: an info verb must not answer from half of it."""
        start = time.monotonic()
        value, last_change = read(), start
        while self.ok() and time.monotonic() - start < timeout:
            now = time.monotonic()
            if now - self.created >= minimum and now - last_change >= settle:
                break
            self.spin_once(0.05)
            new = read()
            if new != value:
                value, last_change = new, time.monotonic()
        return value

    # --- graph ---------------------------------------------------------------------------
    def node_names(self, include_hidden: bool = False) -> List[str]:
        names = []
        for name, namespace in self.node.get_node_names_and_namespaces():
            full = (namespace.rstrip("/") + "/" + name) if namespace else "/" + name
            if include_hidden or not is_hidden(full):
                names.append(full)
        return sorted(names)

    def wait_for_node(self, name: str, timeout: float) -> None:
        """CliError 'Node not found' naming the node and domain unless it joins in time."""
        full = absolute_node_name(name)
        if not self.spin_until(lambda: full in self.node_names(include_hidden=True), timeout):
            raise CliError(f"Node not found: node {full} is not in the graph of ROS_DOMAIN_ID "
                           f"{domain_id()} (waited {timeout:g} s)")

    def topic_names_and_types(self, include_hidden: bool = False) -> List[Tuple[str, List[str]]]:
        return sorted((name, list(types)) for name, types in self.node.get_topic_names_and_types()
                      if include_hidden or not is_hidden(name))

    def published_type(self, topic: str) -> Optional[str]:
        """The one type offered by the publishers of `topic`, None while it has none."""
        if not self.node.get_publishers_info_by_topic(topic):
            return None
        types = dict(self.topic_names_and_types(include_hidden=True)).get(topic, [])
        if len(types) > 1:
            raise CliError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                           f"[{', '.join(types)}]")
        return types[0] if types else None

    def wait_for_publishers(self, topic: str, timeout: Optional[float],
                            quiet_for: float = DEFAULT_SPIN_TIME) -> Optional[str]:
        """The topic's type once it has publishers (None after `timeout`); prints ros2cli's
        'does not appear to be published yet' warning if discovery takes over `quiet_for` s."""
        if self.spin_until(lambda: self.published_type(topic) is not None,
                           quiet_for if timeout is None else min(quiet_for, timeout)):
            return self.published_type(topic)
        print(f"WARNING: topic [{topic}] does not appear to be published yet", flush=True)
        rest = None if timeout is None else max(timeout - quiet_for, 0.0)
        if self.spin_until(lambda: self.published_type(topic) is not None, rest):
            return self.published_type(topic)
        return None

    # --- services ------------------------------------------------------------------------
    def call(self, srv_type: type, service: str, request: Any, timeout: float) -> Any:
        """Call `service` once: wait for the server, then for the response; CliError naming
        the service on either timeout."""
        client = self.node.create_client(srv_type, service)
        try:
            if not self.spin_until(client.service_is_ready, timeout):
                raise CliError(f"Wait for service timed out: {service} not available after "
                               f"{timeout:g} s")
            future = client.call_async(request)
            if not self.spin_until(future.done, timeout):
                raise CliError(f"Service call timed out: no response from {service} within "
                               f"{timeout:g} s")
            if future.exception() is not None:
                raise CliError(f"Exception while calling service {service}: {future.exception()}")
            return future.result()
        finally:
            self.node.destroy_client(client)


# --- QoS ---------------------------------------------------------------------------------
_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT,
                "system_default": ReliabilityPolicy.SYSTEM_DEFAULT}
_DURABILITY = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
               "volatile": DurabilityPolicy.VOLATILE, "system_default": DurabilityPolicy.SYSTEM_DEFAULT}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL,
            "system_default": HistoryPolicy.SYSTEM_DEFAULT}
RELIABILITY_CHOICES = tuple(_RELIABILITY)
DURABILITY_CHOICES = tuple(_DURABILITY)
HISTORY_CHOICES = tuple(_HISTORY)
PROFILE_CHOICES = ("system_default", "sensor_data", "services_default", "parameters",
                   "parameter_events", "action_status_default")


def add_qos_arguments(parser: Any, verb: str = "subscribe") -> None:
    """ros2cli's --qos-* flags (reliability/durability default: match the publishers)."""
    parser.add_argument("--qos-profile", choices=PROFILE_CHOICES,
                        help=f"Quality of service preset profile to {verb} with "
                             f"(default: {ECHO_DEFAULT_PROFILE})")
    parser.add_argument("--qos-depth", metavar="N", type=int,
                        help=f"Queue size setting to {verb} with (overrides depth value of --qos-profile)")
    parser.add_argument("--qos-history", choices=HISTORY_CHOICES,
                        help=f"History of samples setting to {verb} with")
    parser.add_argument("--qos-reliability", choices=RELIABILITY_CHOICES,
                        help=f"Quality of service reliability setting to {verb} with "
                             "(default: automatically match existing publishers)")
    parser.add_argument("--qos-durability", choices=DURABILITY_CHOICES,
                        help=f"Quality of service durability setting to {verb} with "
                             "(default: automatically match existing publishers)")


def choose_qos(publishers: Sequence[Any], profile: Optional[str] = None, depth: Optional[int] = None,
               history: Optional[str] = None, reliability: Optional[str] = None,
               durability: Optional[str] = None) -> Tuple[QoSProfile, List[str]]:
    """ros2cli's choose_qos: explicit flags win; otherwise start from sensor_data and ask for
    reliable / transient_local only if every publisher offers it, so a subscription matches
    all of them (/clock is best effort, /robot_description transient local).

    `publishers` are rclpy TopicEndpointInfo; returns (profile, warnings to print)."""
    base = QoSPresetProfiles.get_from_short_key(profile or ECHO_DEFAULT_PROFILE)
    qos = QoSProfile(history=base.history, depth=base.depth, reliability=base.reliability,
                     durability=base.durability)
    explicit = any(v is not None for v in (profile, depth, history, reliability, durability))
    if explicit:
        if depth is not None:
            qos.depth = depth
        if history is not None:
            qos.history = _HISTORY[history]
        if reliability is not None:
            qos.reliability = _RELIABILITY[reliability]
        if durability is not None:
            qos.durability = _DURABILITY[durability]
        return qos, []
    warnings: List[str] = []
    if not publishers:
        return qos, warnings
    n = len(publishers)
    n_reliable = sum(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    n_latched = sum(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    if n_reliable == n:
        qos.reliability = ReliabilityPolicy.RELIABLE
    else:
        if n_reliable:
            warnings.append("Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. "
                            "Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect "
                            "to all publishers")
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if n_latched == n:
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        if n_latched:
            warnings.append("Some, but not all, publishers are offering "
                            "QoSDurabilityPolicy.TRANSIENT_LOCAL. Falling back to "
                            "QoSDurabilityPolicy.VOLATILE as it will connect to all publishers")
        qos.durability = DurabilityPolicy.VOLATILE
    return qos, warnings
