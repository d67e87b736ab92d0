"""docs/foxglove/vuf-force.json: the Foxglove layout for our bags and the live graph (issue 16).

Generated, like docs/parameters.md, so the series stay right when the graph changes: topic
names come from vuf_msgs_py.topics, and the index of each labelled value of /impedance/state
from vuf_msgs_py.state_layout (Foxglove's message paths index arrays by number). Import it in
Foxglove (Layouts, Import from file); it works on a bag of either backend (the same log times)
and on `vuf run --foxglove`.

Panels: force (f measured, f_r), position (tool x, surface x_e), impedance (d(t), k(t)), a 3D
view of the arm from /robot_description (its URDF at zero joint angles: the graph publishes no
/tf), and the raw /impedance/state, whose layout.dim[i].label names data[i].
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Tuple

from vuf_msgs_py import topics
from vuf_msgs_py.state_layout import IMPEDANCE_STATE_LABELS

PATH = Path("docs/foxglove/vuf-force.json")
DEFAULT_PORT = 8765  # Foxglove's default WebSocket port: foxglove_bridge's and `vuf run --foxglove`'s


def state_path(label: str) -> str:
    return f"{topics.IMPEDANCE_STATE}.data[{IMPEDANCE_STATE_LABELS.index(label)}]"


def _plot(title: str, series: List[Tuple[str, str]], unit: str) -> Dict[str, Any]:
    return {
        "title": f"{title} ({unit})",
        "paths": [{"value": value, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
                  for value, label in series],
        "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
        "showPlotValuesInLegend": True, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
    }


def layout() -> Dict[str, Any]:
    config = {
        "Plot!force": _plot("contact force", [(f"{topics.WRENCH}.wrench.force.x", "f (measured)"),
                                              (f"{topics.CONTACT_WRENCH}.wrench.force.x", "f (true contact)"),
                                              (state_path("f_r"), "f_r (desired)")], "N"),
        "Plot!position": _plot("position along x", [(f"{topics.EE_POSE}.pose.position.x", "tool x"),
                                                    (f"{topics.SURFACE}.point.x", "surface x_e")], "m"),
        "Plot!impedance": _plot("impedance", [(state_path("d"), "d(t) (N*s/m)"),
                                              (state_path("k"), "k(t) (N/m)")], "adapted"),
        "3D!arm": {
            "followTf": topics.BASE_FRAME, "followMode": "follow-pose",
            # the graph publishes no /tf: the links stand at zero joint angles, frame names hidden
            "scene": {"enableStats": False, "backgroundColor": "#ffffff",
                      "transforms": {"showLabel": False, "axisScale": 0.4}},
            "cameraState": {"distance": 2.2, "perspective": True, "phi": 60, "thetaOffset": 135,
                            "target": [0.3, 0, 0.3], "targetOffset": [0, 0, 0], "targetOrientation": [0, 0, 0, 1],
                            "fovy": 45, "near": 0.01, "far": 100},
            "topics": {topics.ROBOT_DESCRIPTION: {"visible": True}},
            "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "frameId": topics.BASE_FRAME,
                                "size": 2, "divisions": 20, "lineWidth": 1, "color": "#248eff80",
                                "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1}},
            "publish": {"type": "point"}, "imageMode": {},
        },
        "RawMessages!state": {"topicPath": topics.IMPEDANCE_STATE, "diffEnabled": False, "diffMethod": "custom",
                              "diffTopicPath": "", "showFullMessageForDiff": False, "expansion": "all"},
    }
    mosaic = {
        "direction": "row",
        "first": {"direction": "column", "first": "Plot!force",
                  "second": {"direction": "column", "first": "Plot!position", "second": "Plot!impedance"},
                  "splitPercentage": 34},
        "second": {"direction": "column", "first": "3D!arm", "second": "RawMessages!state", "splitPercentage": 55},
        "splitPercentage": 62,
    }
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": mosaic}


def render() -> str:
    return json.dumps(layout(), indent=2) + "\n"


def write(path: Path = PATH) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render())
    return path
