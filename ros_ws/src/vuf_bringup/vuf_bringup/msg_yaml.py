"""ROS messages as ordered dicts, YAML and CSV, the way `ros2 topic echo` prints them, and
messages filled from YAML values, the way `ros2 service call` fills a request.

rosidl_runtime_py is not installable from PyPI, so this reimplements its `message_to_yaml`,
`message_to_ordereddict`, `message_to_csv` (rosidl_runtime_py/convert.py) and
`set_message_fields` (set_message.py) on the generated
classes' own introspection (``get_fields_and_field_types`` and ``SLOT_TYPES``): block style by
default, fields in .msg order, strings/arrays truncated to ``truncate_length`` with ``...``.
No rclpy import: works on any generated message class.
"""
from __future__ import annotations

import array
import sys
from collections import OrderedDict
from typing import Any, List, Optional, Sequence

import yaml

try:  # SLOT_TYPES are rosidl_parser.definition objects; only needed for --no-arr texts
    import rosidl_parser.definition as _rosidl_definition
except ImportError:  # pragma: no cover - rosidl_parser ships with every rclpy install
    _rosidl_definition = None

try:
    import numpy
    _NUMPY_ARRAY: tuple = (numpy.ndarray,)
    _NUMPY_NUMBER: tuple = (numpy.number, numpy.bool_)
except ImportError:  # pragma: no cover
    _NUMPY_ARRAY, _NUMPY_NUMBER = (), ()

_SEQUENCES = (list, tuple, array.array) + _NUMPY_ARRAY


def is_message(value: Any) -> bool:
    """True for instances of generated ROS message classes."""
    return hasattr(type(value), "get_fields_and_field_types") and hasattr(value, "SLOT_TYPES")


class _Dumper(yaml.Dumper):
    """Our own Dumper so the OrderedDict representer does not leak into other yaml users."""


def _represent_ordereddict(dumper: yaml.Dumper, data: OrderedDict) -> yaml.Node:
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.nodes.MappingNode("tag:yaml.org,2002:map", items)


_Dumper.add_representer(OrderedDict, _represent_ordereddict)


def _type_name(value_type: Any) -> str:
    d = _rosidl_definition
    if d is None:
        return "unknown"
    if isinstance(value_type, d.BasicType):
        return value_type.typename
    if isinstance(value_type, d.AbstractString):
        return "string"
    if isinstance(value_type, d.AbstractWString):
        return "wstring"
    if isinstance(value_type, d.NamedType):
        return value_type.name
    if isinstance(value_type, d.NamespacedType):
        return "/".join(value_type.namespaced_name())
    return "unknown"


def _abbreviate_array(value: Sequence, field_type: Any) -> str:
    d = _rosidl_definition
    if d is not None and isinstance(field_type, d.Array):
        return f"<array type: {_type_name(field_type.value_type)}[{field_type.size}]>"
    if d is not None and isinstance(field_type, d.BoundedSequence):
        return (f"<sequence type: {_type_name(field_type.value_type)}[{field_type.maximum_size}], "
                f"length: {len(value)}>")
    if d is not None and isinstance(field_type, d.UnboundedSequence):
        return f"<sequence type: {_type_name(field_type.value_type)}, length: {len(value)}>"
    return "unknown"


def message_to_ordereddict(msg: Any, *, truncate_length: Optional[int] = None,
                           no_arr: bool = False, no_str: bool = False) -> OrderedDict:
    """The fields of `msg` in .msg order, values converted to plain Python (recursively)."""
    out = OrderedDict()
    for name, field_type in zip(msg.get_fields_and_field_types().keys(), msg.SLOT_TYPES):
        out[name] = convert_value(getattr(msg, name, None), field_type=field_type,
                                  truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return out


def convert_value(value: Any, *, field_type: Any = None, truncate_length: Optional[int] = None,
                  no_arr: bool = False, no_str: bool = False) -> Any:
    """One field value as plain Python: bytes as text, arrays as lists, messages as dicts."""
    kw = dict(truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    if isinstance(value, bytes):
        cut = truncate_length is not None and len(value) > truncate_length
        text = "".join(chr(c) for c in (value[:truncate_length] if cut else value))
        return text + "..." if cut else text
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, _SEQUENCES):
        if no_arr and field_type is not None:
            return _abbreviate_array(value, field_type)
        # Always a list (rosidl keeps tuples, which generated messages never hold): a tuple
        # would dump as !!python/tuple.
        if truncate_length is not None and len(value) > truncate_length:
            return [convert_value(v, **kw) for v in value[:truncate_length]] + ["..."]
        return [convert_value(v, **kw) for v in value]
    if isinstance(value, dict):
        return type(value)((convert_value(k), convert_value(v, **kw)) for k, v in value.items())
    if isinstance(value, _NUMPY_NUMBER):
        return value.item()
    if isinstance(value, (bool, float, int)) or value is None:
        return value
    return message_to_ordereddict(value, **kw)


def message_to_yaml(msg: Any, *, truncate_length: Optional[int] = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """YAML text of `msg` exactly as rosidl_runtime_py.message_to_yaml writes it."""
    return yaml.dump(message_to_ordereddict(msg, truncate_length=truncate_length, no_arr=no_arr,
                                            no_str=no_str),
                     Dumper=_Dumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style)


def message_to_csv(msg: Any, *, truncate_length: Optional[int] = None, no_arr: bool = False,
                   no_str: bool = False) -> str:
    """All leaf values of `msg`, depth first, comma separated (rosidl_runtime_py's format)."""
    def to_string(val: Any, field_type: Any = None) -> str:
        if isinstance(val, _SEQUENCES):
            if no_arr and field_type is not None:
                return _abbreviate_array(val, field_type)
            parts: List[str] = []
            for i, v in enumerate(val):
                if truncate_length is not None and i >= truncate_length:
                    parts.append("...")
                    break
                parts.append(to_string(v))
            return ",".join(parts)
        if isinstance(val, (bool, bytes, float, int, str) + _NUMPY_NUMBER):
            if no_str and isinstance(val, str):
                val = f"<string length: <{len(val)}>>"
            elif isinstance(val, (bytes, str)) and truncate_length is not None \
                    and len(val) > truncate_length:
                val = val[:truncate_length] + (b"..." if isinstance(val, bytes) else "...")
            return str(val)
        return message_to_csv(val, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)

    fields = msg.get_fields_and_field_types()
    return ",".join(to_string(getattr(msg, name), ftype)
                    for name, ftype in zip(fields.keys(), msg.SLOT_TYPES))


def parse_field_path(text: Optional[str]) -> Optional[List[str]]:
    """``'a.b'`` -> ``['a', 'b']`` (None stays None); ValueError for a path with no names."""
    if text is None:
        return None
    path = [p for p in text.split(".") if p]
    if not path:
        raise ValueError(f"Invalid field value '{text}'")
    return path


def check_field_path(msg_class: type, path: Sequence[str]) -> None:
    """ValueError naming the first unknown field of `path` in `msg_class` and what exists."""
    current: Any = msg_class()
    for depth, name in enumerate(path):
        fields = list(current.get_fields_and_field_types()) if is_message(current) else []
        if name not in fields:
            where = ".".join(path[:depth]) or msg_class.__name__
            raise ValueError(f"Invalid field '{'.'.join(path)}': {where} has no field {name!r}"
                             + (f"; its fields are {fields}" if fields else ""))
        current = getattr(current, name)


def select_field(msg: Any, path: Optional[Sequence[str]]) -> Any:
    """The sub-message or value at `path` (None: the message itself)."""
    for name in path or ():
        msg = getattr(msg, name)
    return msg


def value_to_text(value: Any, *, truncate_length: Optional[int] = None, no_arr: bool = False,
                  no_str: bool = False, flow_style: bool = False) -> str:
    """What `ros2 topic echo` prints for one sample (without the ``---`` separator line).

    A message is YAML; a selected primitive prints as Python prints it (as ros2cli does); a
    selected array prints as a list (ros2cli would print ``array('d', [...])``), which is
    still valid YAML."""
    if is_message(value):
        return message_to_yaml(value, truncate_length=truncate_length, no_arr=no_arr,
                               no_str=no_str, flow_style=flow_style)
    converted = convert_value(value, truncate_length=truncate_length, no_str=no_str)
    return f"{converted}\n"


def _element_class(field_type: Any) -> Optional[type]:
    """The message class of the elements of an array/sequence field of messages, else None."""
    d = _rosidl_definition
    if d is None or not isinstance(field_type, d.AbstractNestedType):
        return None
    value_type = field_type.value_type
    if not isinstance(value_type, d.NamespacedType):
        return None
    import importlib

    return getattr(importlib.import_module(".".join(value_type.namespaces)), value_type.name)


def set_message_fields(msg: Any, values: Any) -> None:
    """Fill `msg` from `values`, a dict of field name -> value (nested dicts fill sub-messages,
    lists fill arrays, of messages too), converting each value to the field's Python type.
    AttributeError names an unknown field; TypeError/ValueError a value of the wrong kind."""
    if not isinstance(values, dict):
        raise TypeError(f"Value '{values}' is expected to be a dictionary but is a {type(values).__name__}")
    slots = dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))
    for name, value in values.items():
        current = getattr(msg, name)  # AttributeError: '<Type>' object has no attribute '<name>'
        setattr(msg, name, _field_value(current, slots[name], value))


def _field_value(current: Any, field_type: Any, value: Any) -> Any:
    if isinstance(current, array.array):
        return array.array(current.typecode, value)
    if _NUMPY_ARRAY and isinstance(current, _NUMPY_ARRAY):
        import numpy as np

        return np.array(value, dtype=current.dtype)
    element = _element_class(field_type)
    if element is not None:
        if not isinstance(value, (list, tuple)):
            raise TypeError(f"Value '{value}' is expected to be a list but is a {type(value).__name__}")
        items = []
        for item in value:
            sub = element()
            set_message_fields(sub, item)
            items.append(sub)
        return items
    if type(value) is type(current):
        return value
    try:  # float(5), str(...), ...; a message or list from a value of another kind fails here
        return type(current)(value)
    except TypeError:
        sub = type(current)()
        set_message_fields(sub, value)  # TypeError unless `value` is a dict of its fields
        return sub
