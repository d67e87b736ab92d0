"""`vuf topic list|echo|hz|info`: ros2topic's verbs, flags and output, without ros2cli.

list: one topic a line (``/clock [rosgraph_msgs/msg/Clock]`` with -t). echo: one YAML document
per message, each followed by ``---``, subscribing with QoS adapted to the publishers' offer;
it waits for a publisher as long as ros2 does (forever) unless --timeout is given. hz: every
second ``average rate: 49.998`` and ``\\tmin: 0.019s max: 0.021s std dev: 0.00041s
window: 50``. info: ``Type: ...``, ``Publisher count: N``, ``Subscription count: N`` (with -v
each endpoint as rclpy's TopicEndpointInfo prints it, blank lines between).
"""
from __future__ import annotations

import argparse
import math
from typing import Any, List, Optional, Tuple

from ..cli_node import (DEFAULT_SPIN_TIME, CliError, CliNode, add_qos_arguments, choose_qos,
                        verb)
from ..msg_yaml import (check_field_path, message_to_csv, parse_field_path, select_field,
                        value_to_text)

DEFAULT_TRUNCATE_LENGTH = 128  # ros2 topic echo's
DEFAULT_WINDOW_SIZE = 10000  # ros2 topic hz's
INFO_TOPIC_TIMEOUT = 5.0  # s for the topic to appear (ros2cli asks its daemon instead)


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"value must be non-negative integer, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("value must be a positive integer, got 0")
    return value


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="topic_verb", metavar="VERB")
    sub.required = True

    p = sub.add_parser("list", help="Output a list of available topics")
    p.add_argument("-t", "--show-types", action="store_true", help="Additionally show the topic type")
    p.add_argument("-c", "--count-topics", "--count", action="store_true",
                   help="Only display the number of topics discovered")
    p.add_argument("--include-hidden-topics", "-a", "--all", action="store_true",
                   help="Consider hidden topics as well")
    p.add_argument("-v", "--verbose", action="store_true", help="List full details about each topic")
    p.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                   help="Spin time to wait for discovery (in seconds, default %(default)s)")
    p.set_defaults(func=topic_list)

    p = sub.add_parser("echo", help="Output messages from a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("message_type", nargs="?", help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    add_qos_arguments(p)
    p.add_argument("--csv", action="store_true",
                   help="Output all recursive fields separated by commas (e.g. for plotting)")
    p.add_argument("--field", default=None,
                   help="Echo a selected field of a message. Use '.' to select sub-fields "
                        "(e.g. --field wrench.force)")
    p.add_argument("--full-length", "-f", action="store_true",
                   help="Output all elements for arrays, bytes, and strings")
    p.add_argument("--truncate-length", "-l", type=_non_negative_int, default=DEFAULT_TRUNCATE_LENGTH,
                   help="The length to truncate arrays, bytes, and string to (default: %(default)s)")
    p.add_argument("--no-arr", action="store_true", help="Don't print array fields of messages")
    p.add_argument("--no-str", action="store_true", help="Don't print string fields of messages")
    p.add_argument("--flow-style", action="store_true",
                   help="Print collections in the flow style (not available with csv format)")
    p.add_argument("--no-lost-messages", action="store_true", help="Don't report when a message is lost")
    p.add_argument("--once", action="store_true", help="Print the first message received and then exit.")
    p.add_argument("--timeout", type=float, default=None,
                   help="Seconds to wait for the topic to be published (default: forever, as ros2)")
    p.set_defaults(func=topic_echo)

    p = sub.add_parser("info", help="Print information about a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="Prints detailed information like the node name, node namespace, topic type, "
                        "topic type hash, GUID, and QoS Profile of the publishers and subscribers to "
                        "this topic")
    p.add_argument("--timeout", type=float, default=INFO_TOPIC_TIMEOUT,
                   help="Seconds to wait for the topic to appear in the graph (default %(default)s)")
    p.set_defaults(func=topic_info)

    p = sub.add_parser("hz", help="Print the average receiving rate to screen")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("--window", "-w", dest="window_size", type=_positive_int, default=DEFAULT_WINDOW_SIZE,
                   metavar="WINDOW",
                   help="window size, in # of messages, for calculating rate (default: %(default)s)")
    p.add_argument("--wall-time", dest="use_wtime", action="store_true",
                   help="time each message by the system clock when its callback runs, instead "
                        "of the middleware's reception timestamp")
    add_qos_arguments(p)
    p.add_argument("--timeout", type=float, default=None,
                   help="Seconds to wait for the topic to be published (default: forever)")
    p.set_defaults(func=topic_hz)


def _expand(cli: CliNode, topic: str) -> str:
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        name = expand_topic_name(topic, cli.node.get_name(), cli.node.get_namespace())
        validate_full_topic_name(name)
    except Exception as exc:  # rclpy raises ValueError or InvalidTopicNameException
        reason = str(exc).split(", at /")[0]  # drop rcl's C source location
        raise CliError(f"Invalid topic name '{topic}': {reason}") from None
    return name


@verb
def topic_list(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        cli.spin_for(args.spin_time)
        topics = cli.topic_names_and_types(include_hidden=args.include_hidden_topics)
        counts = {name: (cli.node.count_publishers(name), cli.node.count_subscribers(name))
                  for name, _types in topics} if args.verbose else {}
    if args.count_topics:
        print(len(topics))
    elif args.verbose:
        for is_pub, title, what in ((True, "Published", "publisher"), (False, "Subscribed", "subscriber")):
            lines = [f"{title} topics:"]
            for name, types in topics:
                count = counts[name][0 if is_pub else 1]
                if count:
                    lines.append(f" * {name} [{', '.join(types)}] {count} {what}{'s' if count > 1 else ''}")
            print("\n".join(lines) + "\n")
    else:
        for name, types in topics:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def topic_info_text(topic_types: List[str], publishers: List[Any], subscriptions: List[Any],
                    verbose: bool) -> str:
    """`ros2 topic info [-v]`'s text: one type prints bare, several as a list."""
    end = "\n\n" if verbose else "\n"
    type_text = topic_types[0] if len(topic_types) == 1 else topic_types
    out = f"Type: {type_text}{end}Publisher count: {len(publishers)}{end}"
    if verbose:
        out += "".join(f"{info}{end}" for info in publishers)
    out += f"Subscription count: {len(subscriptions)}{end}"
    if verbose:
        out += "".join(f"{info}{end}" for info in subscriptions)
    return out


@verb
def topic_info(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        topic = args.topic_name

        def types() -> Optional[List[str]]:
            return dict(cli.topic_names_and_types(include_hidden=True)).get(topic)

        if not cli.spin_until(lambda: types() is not None, args.timeout):
            raise CliError(f"Unknown topic '{topic}'")

        def endpoints():
            return (types(), cli.node.get_publishers_info_by_topic(topic),
                    cli.node.get_subscriptions_info_by_topic(topic))

        # settle on the endpoints' identity (GIDs), not on their text
        def key():
            found, pubs, subs = endpoints()
            return found, sorted(bytes(p.endpoint_gid) for p in pubs), sorted(bytes(s.endpoint_gid) for s in subs)

        cli.spin_until_stable(key)
        found, pubs, subs = endpoints()
    print(topic_info_text(found or [], pubs, subs, args.verbose), end="")
    return 0


def _subscribe_qos(cli: CliNode, topic: str, args: argparse.Namespace) -> Any:
    qos, warnings = choose_qos(cli.node.get_publishers_info_by_topic(topic), args.qos_profile,
                               args.qos_depth, args.qos_history, args.qos_reliability,
                               args.qos_durability)
    for line in warnings:
        print(line, flush=True)
    return qos


def _message_class(type_name: str) -> type:
    from vuf_msgs_py.topics import message_class

    try:
        return message_class(type_name)
    except (ValueError, ImportError, AttributeError):
        raise CliError(f"The passed message type is invalid: {type_name!r}") from None


def _find_type(cli: CliNode, topic: str, given: Optional[str], timeout: Optional[float]) -> str:
    if given:
        # With a type we can subscribe before anyone publishes; a short look lets QoS adapt.
        cli.spin_until(lambda: cli.published_type(topic) is not None, DEFAULT_SPIN_TIME)
        offered = cli.published_type(topic)
        parts = given.split("/")
        full = "/".join([parts[0], "msg", parts[1]]) if len(parts) == 2 else given
        if offered is not None and offered != full:
            # ros2cli would wait forever: a subscription of another type never matches
            raise CliError(f"Topic {topic} is published as {offered}, not {full}")
        return full
    found = cli.wait_for_publishers(topic, timeout)
    if found is None:
        raise CliError("Could not determine the type for the passed topic")
    return found


@verb
def topic_echo(args: argparse.Namespace) -> int:
    try:
        path = parse_field_path(args.field)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    truncate = None if args.full_length else args.truncate_length
    with CliNode() as cli:
        topic = _expand(cli, args.topic_name)
        msg_class = _message_class(_find_type(cli, topic, args.message_type, args.timeout))
        if path:
            try:
                check_field_path(msg_class, path)
            except ValueError as exc:
                raise CliError(str(exc)) from None
        qos = _subscribe_qos(cli, topic, args)
        received = [0]

        def on_message(msg: Any) -> None:
            if args.once and received[0]:
                return
            received[0] += 1
            value = select_field(msg, path)
            if args.csv:
                text = (message_to_csv(value, truncate_length=truncate, no_arr=args.no_arr,
                                       no_str=args.no_str) if hasattr(value, "SLOT_TYPES") else str(value))
                print(text, flush=True)
            else:
                print(value_to_text(value, truncate_length=truncate, no_arr=args.no_arr,
                                    no_str=args.no_str, flow_style=args.flow_style),
                      end="---\n", flush=True)

        _create_subscription(cli, msg_class, topic, on_message, qos, not args.no_lost_messages)
        cli.spin_until(lambda: args.once and received[0] > 0, None)
    return 0


def _on_message_lost(status: Any) -> None:
    print(f"A message was lost!!!\n\ttotal count change:{status.total_count_change}"
          f"\n\ttotal count: {status.total_count}", end="---\n", flush=True)


def _create_subscription(cli: CliNode, msg_class: type, topic: str, callback: Any, qos: Any,
                         report_lost: bool, raw: bool = False) -> Any:
    from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError

    events = SubscriptionEventCallbacks(message_lost=_on_message_lost) if report_lost else None
    try:
        return cli.node.create_subscription(msg_class, topic, callback, qos,
                                            event_callbacks=events, raw=raw)
    except UnsupportedEventTypeError:
        return cli.node.create_subscription(msg_class, topic, callback, qos, raw=raw)


HZ_QUEUE_DEPTH = 1000


class RateMeter:
    """ros2 topic hz's statistics: inter-arrival times (ns) over the last `window` messages,
    reported at most once per second of message time."""

    def __init__(self, window: int) -> None:
        self.window = window
        self.times: List[int] = []
        self.t0 = -1
        self.tn = 0
        self.last_printed = 0

    def add(self, t_ns: int) -> None:
        if t_ns <= 0:
            return
        if self.t0 < 0 or self.t0 > t_ns:  # first message, or the clock jumped back
            self.t0 = self.tn = t_ns
            self.times = []
            return
        self.times.append(t_ns - self.tn)
        self.tn = t_ns
        if len(self.times) > self.window:
            del self.times[0]

    def report(self) -> Optional[Tuple[float, float, float, float, int]]:
        """(rate Hz, min s, max s, std dev s, window) once per second of messages, else None."""
        if not self.times:
            return None
        if self.last_printed == 0:
            self.last_printed = self.tn
            return None
        if self.tn < self.last_printed + 1_000_000_000:
            return None
        n = len(self.times)
        mean = sum(self.times) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.times) / n)
        self.last_printed = self.tn
        return (1e9 / mean if mean > 0 else 0.0, min(self.times) * 1e-9, max(self.times) * 1e-9,
                std * 1e-9, n)


def hz_text(report: Tuple[float, float, float, float, int]) -> str:
    rate, lo, hi, std, n = report
    return f"average rate: {rate:.3f}\n\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {n}"


@verb
def topic_hz(args: argparse.Namespace) -> int:
    import time

    with CliNode() as cli:
        topic = _expand(cli, args.topic_name)
        type_name = cli.wait_for_publishers(topic, args.timeout)
        if type_name is None:
            raise CliError(f"WARNING: failed to find message type for topic [{topic}]")
        msg_class = _message_class(type_name)
        meter = RateMeter(args.window_size)

        def on_message(_raw: bytes, info: Any) -> None:
            stamp = 0 if args.use_wtime else int(_info_get(info, "received_timestamp"))
            meter.add(stamp or time.time_ns())

        # raw: the rate needs no deserialisation, which keeps up at 1 kHz on a loaded machine;
        # and a deep queue (unless --qos-depth says otherwise): with sensor_data's 5, a burst
        # that comes while this process waits for a core would overwrite samples and read low
        qos = _subscribe_qos(cli, topic, args)
        if args.qos_depth is None:
            qos.depth = max(qos.depth, HZ_QUEUE_DEPTH)
        _create_subscription(cli, msg_class, topic, on_message, qos, report_lost=False, raw=True)
        while cli.ok():
            cli.spin_once(0.1)
            report = meter.report()
            if report is not None:
                print(hz_text(report), flush=True)
    return 0


def _info_get(info: Any, key: str) -> int:
    try:
        return info[key] or 0
    except (KeyError, TypeError):
        return getattr(info, key, 0) or 0
