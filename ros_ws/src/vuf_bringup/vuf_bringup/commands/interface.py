"""`vuf interface show TYPE`: ros2interface's show verb and output text, without ros2cli.

The definition file as installed (``<prefix>/share/<pkg>/<msg|srv|action>/<Name>.<ext>``, found
through the ament index as `ros2 interface show` finds it), each line parsed with rosidl_adapter
(which the ROS wheels ship); every nested type follows its field, indented one tab per level.
Comments and blank lines show at the top level only, unless --all-comments (all levels) or
--no-comments (none; trailing comments are cut from their lines).
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from typing import Iterator, List, Optional

from ..cli_node import CliError, verb

SEPARATORS = ("---",)  # service request/response and action goal/result/feedback separators


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="interface_verb", metavar="VERB")
    sub.required = True
    p = sub.add_parser("show", help="Output the interface definition")
    comments = p.add_mutually_exclusive_group()
    comments.add_argument("--all-comments", action="store_true",
                          help="Show all comments, including for nested interface definitions")
    comments.add_argument("--no-comments", action="store_true", help="Show no comments or whitespace")
    p.add_argument("type", help="Show an interface definition (e.g. 'example_interfaces/msg/String'). "
                                "Passing '-' reads the argument from stdin (e.g. "
                                "'vuf topic list -t | ... | vuf interface show -').")
    p.set_defaults(func=interface_show)


def interface_path(identifier: str) -> str:
    """The installed definition file of ``pkg/ns/Name``; ValueError for a malformed name,
    LookupError when the package or file is not installed."""
    from ament_index_python.packages import get_resource

    parts = identifier.split("/")
    if len(parts) < 2 or not all(parts) or ".." in parts:
        raise ValueError(f"Invalid name '{identifier}'. Expected at least two parts separated by '/'")
    try:
        _content, prefix = get_resource("packages", parts[0])
    except LookupError:
        raise LookupError(f"Unknown package '{parts[0]}'") from None
    path = os.path.join(prefix, "share", identifier)
    if "." not in parts[-1]:
        if os.path.exists(f"{path}.{parts[-2]}"):
            return f"{path}.{parts[-2]}"
        path += ".idl"
    if not os.path.exists(path):
        raise LookupError(f"Could not find the interface '{path}'")
    return path


@dataclass
class Line:
    """One line of a definition: its text, and what the parser says it is."""

    text: str
    comment_only: bool = False
    trailing_comment: Optional[str] = None
    nested: Optional[str] = None  # pkg/msg/Type of a field of a message type


def parse_line(package: str, name: str, text: str) -> Line:
    from rosidl_adapter.parser import parse_message_string

    if text in SEPARATORS:
        return Line(text)
    spec = parse_message_string(pkg_name=package, msg_name=name, message_string=text)
    line = Line(text, comment_only=bool(spec.annotations.get("comment")))
    entry = spec.fields[0] if spec.fields else (spec.constants[0] if spec.constants else None)
    if entry is not None and entry.annotations.get("comment"):
        line.trailing_comment = entry.annotations["comment"][0]
    if spec.fields and "/" in str(spec.fields[0].type):
        type_text = str(spec.fields[0].type)
        if spec.fields[0].type.is_array:
            type_text = type_text[:type_text.find("[")]
        line.nested = type_text.replace("/", "/msg/")
    return line


def definition_lines(identifier: str) -> Iterator[Line]:
    parts = identifier.split("/")
    if len(parts) != 3:
        raise ValueError(f"Invalid name '{identifier}'. Expected three parts separated by '/'")
    with open(interface_path(identifier)) as handle:
        for raw in handle:
            yield parse_line(parts[0], parts[2], raw.rstrip())


def show_lines(identifier: str, comments: bool, nested_comments: bool, level: int = 0) -> List[str]:
    out: List[str] = []
    for line in definition_lines(identifier):
        text = line.text
        shown = True
        if not comments:
            if not text or line.comment_only:
                shown = False
            elif line.trailing_comment is not None:
                text = text[:text.find(line.trailing_comment) - 1].strip()
        if shown:
            out.append("\t" * level + text if text else "")
        if line.nested:
            out += show_lines(line.nested, nested_comments, nested_comments, level + 1)
    return out


@verb
def interface_show(args: argparse.Namespace) -> int:
    identifier = args.type
    if identifier == "-":
        if sys.stdin.isatty():
            raise CliError("expected stdin pipe")
        identifier = sys.stdin.readline().strip()
    if not identifier:
        raise CliError("the passed value is empty")
    try:
        lines = show_lines(identifier, comments=not args.no_comments, nested_comments=args.all_comments)
    except (ValueError, LookupError) as exc:
        raise CliError(str(exc)) from None
    print("\n".join(lines))
    return 0
