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
