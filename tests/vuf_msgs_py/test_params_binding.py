"""Parameter dataclasses become typed, ranged ROS parameters; bad values are refused with reasons."""
import dataclasses

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from vuf_msgs_py import params


@dataclasses.dataclass(frozen=True)
class Gains:
    d: float = dataclasses.field(default=40.0, metadata={"range": (0.1, 5000.0), "description": "damping", "unit": "N*s/m"})
    mode: str = dataclasses.field(default="offset", metadata={"choices": ("offset", "integrate"), "description": "mode"})
    n: int = dataclasses.field(default=3, metadata={"range": (1, 10), "description": "count"})
    kp: tuple = dataclasses.field(default=(1.0, 2.0), metadata={"range": (0.0, 10.0), "description": "gains"})

    def validate(self):
        if self.d > 1000.0 and self.mode == "integrate":
            raise ValueError(f"d = {self.d} with mode integrate: expected d <= 1000")


def test_specs_and_markdown():
    s = {p.name: p for p in params.specs("controller", Gains())}
    assert s["controller.d"].kind == "double" and s["controller.d"].range == (0.1, 5000.0)
    assert s["controller.n"].kind == "integer"
    assert s["controller.kp"].kind == "double_array"
    table = params.markdown_table([("controller", Gains())])
    assert "| `controller.d` | double | `40.0` | 0.1 .. 5000 | N*s/m | damping |" in table


def test_check_value_names_the_problem():
    d = params.specs("", Gains())[0]
    assert params.check_value(d, 10.0) is None
    assert "out of range" in params.check_value(d, 0.0)
    assert "not finite" in params.check_value(d, float("nan"))
    kp = params.specs("", Gains())[3]
    assert "out of range" in params.check_value(kp, [1.0, 11.0])


def test_binding_on_a_real_node(ros_probe):
    context, node, _executor = ros_probe
    binding = params.ParameterBinding(node, [("g", Gains())])
    desc = node.describe_parameter("g.d")
    assert desc.type == ParameterType.PARAMETER_DOUBLE
    assert desc.floating_point_range[0].to_value == 5000.0
    assert "damping [N*s/m]" == desc.description

    ok = node.set_parameters([Parameter("g.d", value=60.0)])[0]
    assert ok.successful and binding["g"].d == 60.0

    refused = node.set_parameters([Parameter("g.d", value=-1.0)])[0]
    assert not refused.successful and binding["g"].d == 60.0

    refused = node.set_parameters([Parameter("g.mode", value="bogus")])[0]
    assert not refused.successful and "not one of" in refused.reason and binding["g"].mode == "offset"

    node.set_parameters([Parameter("g.mode", value="integrate")])
    refused = node.set_parameters([Parameter("g.d", value=2000.0)])[0]
    assert not refused.successful and "expected d <= 1000" in refused.reason and binding["g"].d == 60.0

    refused = node.set_parameters([Parameter("g.kp", value=[1.0, 20.0])])[0]
    assert not refused.successful and binding["g"].kp == (1.0, 2.0)
