"""docs/parameters.md is generated from the nodes' parameter declarations and must be current."""
from pathlib import Path

from vuf_bringup.docs_gen import NODE_MODULES, render

DOC = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def test_parameters_doc_is_current():
    assert DOC.read_text() == render(), "docs/parameters.md is stale: run `vuf docs`"


def test_every_node_documented_with_descriptions():
    text = render()
    for node, _pkg, _mod in NODE_MODULES:
        assert f"## `{node}`" in text
    for line in text.splitlines():
        if line.startswith("| `"):
            assert line.rstrip().split("|")[-2].strip(), f"parameter without description: {line}"


def test_foxglove_layout_is_current_and_names_the_state_values():
    """docs/foxglove/vuf-force.json is generated (`vuf docs`); its state series point at the
    index of their label in the published layout."""
    import json

    from vuf_bringup import foxglove_layout
    from vuf_msgs_py import state_layout

    path = DOC.parents[0] / "foxglove" / "vuf-force.json"
    assert path.read_text() == foxglove_layout.render(), "docs/foxglove/vuf-force.json is stale: run `vuf docs`"
    config = json.loads(path.read_text())["configById"]
    labels = {p["label"]: p["value"] for panel in config.values() for p in panel.get("paths", [])}
    dims = [d[0] for d in state_layout.dimensions()]
    assert labels["f_r (desired)"] == f"/impedance/state.data[{dims.index('f_r')}]"
    assert labels["d(t) (N*s/m)"] == f"/impedance/state.data[{dims.index('d')}]"
    assert labels["k(t) (N/m)"] == f"/impedance/state.data[{dims.index('k')}]"
    assert set(labels) >= {"f (measured)", "tool x", "surface x_e"}
    assert config["3D!arm"]["topics"] == {"/robot_description": {"visible": True}}
    assert config["RawMessages!state"]["topicPath"] == "/impedance/state"
