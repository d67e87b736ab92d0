"""MCAP schema text (``ros2msg``) and type hashes of installed ROS message types.

`ros2msg_schema` reproduces what rosbag2 writes into an MCAP Schema record
(rosbag2_cpp LocalMessageDefinitionSource): the root type's .msg file verbatim, then every
transitive dependency once, depth first, the dependencies of each definition in sorted order,
each preceded by a newline, a line of 80 '=' and ``MSG: pkg/Type``. The .msg files come from
``share/<pkg>/msg/<Type>.msg`` under the ament prefixes (AMENT_PREFIX_PATH). No rclpy needed.
"""
from __future__ import annotations

import functools
import json
import os
import re
from pathlib import Path
from typing import List, Set, Tuple

__all__ = ["SchemaNotFoundError", "ros2msg_schema", "type_hash", "msg_file", "split_type_name"]

DELIMITER = "=" * 80
# Same field-type pattern as rosbag2 (first token of a line, optional array suffix).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
# rosbag2's primitive list, plus wstring (a primitive rosbag2 misses).
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_MAX_DEPTH = 50


class SchemaNotFoundError(LookupError):
    """No .msg definition for a type under the searched ament prefixes."""


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (pkg, "msg", Type); ValueError for anything else."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(_NAME.match(p) for p in parts):
        raise ValueError(f"bad message type {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'")
    return parts[0], parts[1], parts[2]


def _prefixes() -> List[str]:
    return [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def _share_dirs(package: str, prefixes: Tuple[str, ...]) -> List[Path]:
    """Candidate share directories of `package`: the ament index first, then a prefix walk."""
    found: List[Path] = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            found.append(Path(get_package_share_directory(package)))
        except (PackageNotFoundError, ValueError, LookupError):
            pass
    # Prefixes without an ament resource marker (plain installs) still hold share/<pkg>.
    found.extend(Path(p) / "share" / package for p in prefixes)
    return found


def _find_file(type_name: str, suffix: str, prefixes: Tuple[str, ...]) -> Path:
    package, namespace, name = split_type_name(type_name)
    for share in _share_dirs(package, prefixes):
        candidate = share / namespace / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    raise SchemaNotFoundError(
        f"no {namespace}/{name}{suffix} for message type '{package}/{namespace}/{name}': searched share/{package} "
        f"under AMENT_PREFIX_PATH prefixes {list(prefixes) or '(AMENT_PREFIX_PATH is empty)'}"
    )


def msg_file(type_name: str) -> Path:
    """Path of the installed .msg file of `type_name`; SchemaNotFoundError names the prefixes."""
    return _find_file(type_name, ".msg", tuple(_prefixes()))


def _short(type_name: str) -> str:
    package, _, name = split_type_name(type_name)
    return f"{package}/{name}"


def _dependencies(text: str, package: str) -> List[str]:
    """Sorted, de-duplicated non-primitive field types of one .msg text, as ``pkg/Type``."""
    deps: Set[str] = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        if "/" not in field_type:
            # ROS 1 style bare Header means std_msgs/Header; other bare names are package-local.
            field_type = "std_msgs/Header" if field_type == "Header" else f"{package}/{field_type}"
        deps.add(_short(field_type))
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def _msg_text(short_name: str, prefixes: Tuple[str, ...]) -> str:
    return _find_file(short_name, ".msg", prefixes).read_text(encoding="utf-8")


@functools.lru_cache(maxsize=None)
def _full_text(short_name: str, prefixes: Tuple[str, ...]) -> str:
    seen: Set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"definition of {short_name!r} nests deeper than {_MAX_DEPTH} levels")
        text = _msg_text(name, prefixes)
        result = text
        for dep in _dependencies(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                result += f"\n{DELIMITER}\nMSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(short_name, _MAX_DEPTH)


def ros2msg_schema(type_name: str) -> str:
    """Full ``ros2msg`` definition of `type_name` ("pkg/msg/Type" or "pkg/Type"), as rosbag2 writes it.

    Results are cached per type and AMENT_PREFIX_PATH value.
    """
    short = _short(type_name)
    prefixes = tuple(_prefixes())
    try:
        return _full_text(short, prefixes)
    except SchemaNotFoundError as err:
        package, namespace, name = split_type_name(type_name)
        root = f"'{package}/{namespace}/{name}'"
        if root in str(err):
            raise
        raise SchemaNotFoundError(f"{err} (a dependency of {root})") from None


@functools.lru_cache(maxsize=None)
def _type_hash(canonical: str, prefixes: Tuple[str, ...]) -> str:
    try:
        path = _find_file(canonical, ".json", prefixes)
    except SchemaNotFoundError:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    for entry in hashes:
        if entry.get("type_name") == canonical:
            return str(entry.get("hash_string", ""))
    return ""


def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash from the installed ``<Type>.json``, "" when not installed."""
    package, namespace, name = split_type_name(type_name)
    return _type_hash(f"{package}/{namespace}/{name}", tuple(_prefixes()))
