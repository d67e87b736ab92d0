"""Remote parameters over rcl_interfaces services, printed the way ros2param prints them.

`ParamClient` calls a node's ~/list_parameters, ~/get_parameters, ~/set_parameters and
~/describe_parameters through a `CliNode` (each call waits for the service with a timeout);
the functions below turn replies into ros2cli's texts (``Double value is: 60.0``) and into
the ``/node: ros__parameters:`` YAML that ``--ros-args --params-file`` reads.
"""
from __future__ import annotations

from typing import Any, Dict, List, Sequence

import yaml
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import (PARAMETER_SEPARATOR_STRING, get_parameter_value,
                             parameter_dict_from_yaml_file, parameter_value_to_python)

from .cli_node import CliError, CliNode, absolute_node_name

# ros2param get's labels, and the ParameterValue member each type lives in
_GET_LABELS = {
    ParameterType.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
    ParameterType.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
    ParameterType.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
    ParameterType.PARAMETER_STRING: ("String value is:", "string_value"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
    ParameterType.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
}

TYPE_STRINGS = {
    ParameterType.PARAMETER_BOOL: "boolean", ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double", ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}


class ParamClient:
    """The parameter services of one remote node."""

    def __init__(self, cli: CliNode, node_name: str, timeout: float) -> None:
        self.cli = cli
        self.node_name = absolute_node_name(node_name)
        self.timeout = timeout

    def _call(self, srv_type: type, suffix: str, request: Any) -> Any:
        return self.cli.call(srv_type, f"{self.node_name}/{suffix}", request, self.timeout)

    def list(self, prefixes: Sequence[str] = ()) -> List[str]:
        request = ListParameters.Request(prefixes=list(prefixes))
        return sorted(self._call(ListParameters, "list_parameters", request).result.names)

    def get(self, names: Sequence[str]) -> List[ParameterValue]:
        return list(self._call(GetParameters, "get_parameters",
                               GetParameters.Request(names=list(names))).values)

    def set(self, parameters: Sequence[Parameter]) -> List[Any]:
        """SetParametersResult per parameter, in order."""
        response = self._call(SetParameters, "set_parameters",
                              SetParameters.Request(parameters=list(parameters)))
        if len(response.results) != len(parameters):
            raise CliError(f"{self.node_name}/set_parameters answered {len(response.results)} "
                           f"results for {len(parameters)} parameters")
        return list(response.results)

    def describe(self, names: Sequence[str]) -> List[Any]:
        return list(self._call(DescribeParameters, "describe_parameters",
                               DescribeParameters.Request(names=list(names))).descriptors)


def get_text(value: ParameterValue, hide_type: bool = False) -> str:
    """The line `ros2 param get` prints for one value (arrays print as rclpy holds them)."""
    if value.type == ParameterType.PARAMETER_NOT_SET:
        return "None" if hide_type else "Parameter not set."
    if value.type not in _GET_LABELS:
        raise CliError(f"Unknown parameter type '{value.type}'")
    label, member = _GET_LABELS[value.type]
    data = getattr(value, member)
    return str(data) if hide_type else f"{label} {data}"


def parameter(name: str, text: str) -> Parameter:
    """A Parameter whose value is `text` read as YAML, typed as ros2 param set types it."""
    return Parameter(name=name, value=get_parameter_value(text))


def _insert_nested(tree: Dict[str, Any], name: str, value: Any) -> None:
    head, sep, rest = name.partition(PARAMETER_SEPARATOR_STRING)
    if sep:
        _insert_nested(tree.setdefault(head, {}), rest, value)
    else:
        tree[name] = value


def dump_tree(node_name: str, names: Sequence[str], values: Sequence[ParameterValue]) -> Dict:
    """``{'/node': {'ros__parameters': {...}}}``, dotted names nested, as ros2 param dump."""
    params: Dict[str, Any] = {}
    for name, value in zip(names, values):
        _insert_nested(params, name, parameter_value_to_python(value))
    return {absolute_node_name(node_name): {"ros__parameters": params}}


def dump_text(tree: Dict) -> str:
    return yaml.dump(tree, default_flow_style=False)


def load_parameters(path: str, node_name: str, use_wildcard: bool = False) -> List[Parameter]:
    """The parameter messages a params file holds for `node_name` (and ``/**`` if asked)."""
    try:
        with open(path) as handle:
            content = yaml.safe_load(handle)
    except OSError as exc:
        raise CliError(f"Cannot read parameter file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise CliError(f"Parameter file {path} is not valid YAML: {exc}") from None
    node_name = absolute_node_name(node_name)
    keys = list(content) if isinstance(content, dict) else []
    if node_name not in keys and not (use_wildcard and "/**" in keys):
        raise CliError(f"Param file does not contain parameters for {node_name}, "
                       f"only for nodes: {keys}")
    # '/**' is added by rclpy itself when use_wildcard; it also stands in for a missing node key
    targets = [node_name] if node_name in keys else ["/**"]
    try:
        found = parameter_dict_from_yaml_file(path, use_wildcard, target_nodes=targets)
    except RuntimeError as exc:
        raise CliError(f"{path}: {exc}") from None
    return list(found.values())
