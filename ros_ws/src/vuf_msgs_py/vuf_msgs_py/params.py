"""ROS parameters from parameter dataclasses: one declaration, descriptors, validation, docs.

A parameter dataclass field carries its facts in ``field(metadata=...)``: ``description``,
``unit``, ``range`` = (lo, hi) for numbers and ``choices`` for strings. Nodes declare each
field as a ROS parameter with a ParameterDescriptor built from that metadata (typed by the
default's type, with a FloatingPointRange / IntegerRange), validate every change against the
dataclass's own ``validate()`` and apply it from the next control step on. `markdown_table`
documents the same declarations, so docs/parameters.md is generated, never written by hand.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (tuple, list)) and not value:
        raise TypeError("an empty array default has no ROS parameter type: give at least one element")
    if isinstance(value, (tuple, list)) and all(isinstance(v, float) for v in value):
        return "double_array"
    if isinstance(value, (tuple, list)) and all(isinstance(v, str) for v in value):
        return "string_array"
    raise TypeError(f"unsupported parameter default {value!r} ({type(value).__name__})")


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter as documented: name (with group prefix), type, default and metadata."""

    name: str
    kind: str
    default: Any
    description: str
    unit: str
    range: Optional[Tuple[float, float]]
    choices: Optional[Tuple[str, ...]]
    read_only: bool = False


def specs(group: str, params: Any) -> List[ParamSpec]:
    """The ParamSpecs of a parameter dataclass instance, names prefixed by ``group.``."""
    out = []
    for f in dataclasses.fields(params):
        if not f.init or f.metadata.get("ros") is False:
            continue
        value = getattr(params, f.name)
        meta = f.metadata
        lo_hi = meta.get("range")
        choices = meta.get("choices")
        name = f"{group}.{f.name}" if group else f.name
        out.append(ParamSpec(name, _kind(value), value, meta.get("description", ""), meta.get("unit", ""),
                             tuple(lo_hi) if lo_hi is not None else None,
                             tuple(choices) if choices is not None else None,
                             bool(meta.get("read_only", False))))
        if not out[-1].description:
            raise ValueError(f"parameter {name!r} has no description in its dataclass metadata")
    return out


def check_value(spec: ParamSpec, value: Any) -> Optional[str]:
    """Why `value` is not acceptable for `spec`, or None."""
    values = list(value) if spec.kind.endswith("_array") else [value]
    for v in values:
        if spec.kind in ("double", "double_array", "integer") and isinstance(v, (int, float)) \
                and not isinstance(v, bool):
            if not math.isfinite(v):
                return f"{spec.name} = {v!r} is not finite"
            if spec.range is not None and not spec.range[0] <= v <= spec.range[1]:
                return f"{spec.name} = {v!r} is out of range: expected {spec.range[0]} .. {spec.range[1]}"
    if spec.choices is not None and value not in spec.choices:
        return f"{spec.name} = {value!r} is not one of {list(spec.choices)}"
    return None


def validate_fields(params: Any) -> None:
    """Raise ValueError naming the first field of a parameter dataclass outside its metadata."""
    for spec in specs("", params):
        reason = check_value(spec, getattr(params, spec.name))
        if reason:
            raise ValueError(f"{type(params).__name__}: {reason}")


def _fmt(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, str):
        return f"`{value}`" if value else "`''`"
    return f"`{value!r}`"


def markdown_table(groups: Iterable[Tuple]) -> str:
    """A markdown table documenting the parameters of (prefix, dataclass instance) pairs
    (or (key, prefix, dataclass) triples, as ParameterBinding takes them)."""
    lines = ["| name | type | default | range / choices | unit | description |",
             "|---|---|---|---|---|---|"]
    for entry in groups:
        group, params = entry[-2], entry[-1]
        for s in specs(group, params):
            if s.range is not None:
                allowed = f"{s.range[0]:g} .. {s.range[1]:g}"
            elif s.choices is not None:
                allowed = ", ".join(s.choices)
            else:
                allowed = ""
            desc = s.description.replace("|", "\\|") + (" (read only)" if s.read_only else "")
            lines.append(f"| `{s.name}` | {s.kind} | {_fmt(s.default)} | {allowed} | {s.unit} | {desc} |")
    return "\n".join(lines) + "\n"


def coerce(params: Any, changes: Mapping[str, Any]) -> Any:
    """A copy of `params` with `changes` applied (field names without group prefix), arrays as
    tuples, then validated by the dataclass's own ``validate()`` if it has one."""
    fixed = {}
    for name, value in changes.items():
        current = getattr(params, name)
        if isinstance(current, tuple):
            value = tuple(value)
        elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        fixed[name] = value
    candidate = dataclasses.replace(params, **fixed)
    validate = getattr(candidate, "validate", None)
    if callable(validate):
        validate()
    return candidate


class ParameterBinding:
    """Declares parameter groups on a node and keeps a validated dataclass per group.

    Groups are (prefix, dataclass) or (key, prefix, dataclass) when two dataclasses share a
    prefix. ``binding[key]`` is the current dataclass of that group; a rejected change leaves
    it as it was and the parameter client gets the reason."""

    def __init__(self, node, groups: Sequence[Tuple[str, Any]], overrides_from_ros: bool = True) -> None:
        from rcl_interfaces.msg import SetParametersResult

        self._node = node
        self._result = SetParametersResult
        self._groups: Dict[str, Any] = {}
        self._specs: Dict[str, Tuple[str, str, ParamSpec]] = {}
        for entry in groups:
            key, prefix, params = entry if len(entry) == 3 else (entry[0], entry[0], entry[1])
            for s in specs(prefix, params):
                field_name = s.name[len(prefix) + 1:] if prefix else s.name
                if s.name in self._specs:
                    raise ValueError(f"parameter {s.name!r} declared twice")
                self._specs[s.name] = (key, field_name, s)
            self._groups[key] = params
        self.listeners: List[Any] = []
        self._declare()
        node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, group: str) -> Any:
        return self._groups[group]

    def _declare(self) -> None:
        for name, (group, field_name, s) in self._specs.items():
            value = self._node.declare_parameter(name, s.default, descriptor(s)).value
            if value != s.default:
                self._groups[group] = coerce(self._groups[group], {field_name: value})
        for group, params in self._groups.items():
            validate = getattr(params, "validate", None)
            if callable(validate):
                validate()

    def _on_set(self, parameters) -> Any:
        pending: Dict[str, Dict[str, Any]] = {}
        for p in parameters:
            if p.name not in self._specs:
                continue
            group, field_name, s = self._specs[p.name]
            if s.read_only:
                return self._result(successful=False, reason=f"{p.name} is read only")
            reason = check_value(s, p.value)
            if reason:
                return self._result(successful=False, reason=reason)
            pending.setdefault(group, {})[field_name] = p.value
        updated = {}
        for group, changes in pending.items():
            try:
                updated[group] = coerce(self._groups[group], changes)
            except (ValueError, TypeError) as exc:
                return self._result(successful=False, reason=str(exc))
        self._groups.update(updated)
        for listener in self.listeners:
            listener(updated)
        return self._result(successful=True)


def descriptor(s: ParamSpec):
    """The rcl_interfaces ParameterDescriptor of a ParamSpec."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)

    types = {"bool": ParameterType.PARAMETER_BOOL, "integer": ParameterType.PARAMETER_INTEGER,
             "double": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
             "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
             "string_array": ParameterType.PARAMETER_STRING_ARRAY}
    text = s.description + (f" [{s.unit}]" if s.unit else "")
    d = ParameterDescriptor(name=s.name, type=types[s.kind], description=text, read_only=s.read_only)
    if s.range is not None and s.kind == "double":
        d.floating_point_range = [FloatingPointRange(from_value=float(s.range[0]), to_value=float(s.range[1]), step=0.0)]
    elif s.range is not None and s.kind == "integer":
        d.integer_range = [IntegerRange(from_value=int(s.range[0]), to_value=int(s.range[1]), step=1)]
    if s.range is not None and s.kind == "double_array":
        d.additional_constraints = f"each element in {s.range[0]:g} .. {s.range[1]:g}"
    if s.choices is not None:
        d.additional_constraints = "one of: " + ", ".join(s.choices)
    return d
