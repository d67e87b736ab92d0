"""FC2 rule bases as data: Table 1 as DESIGN §5 prints it, the prose rules, loading, validation."""
from __future__ import annotations

import shutil

import pytest
import yaml

from vuf_controller.rulebase import (LABELS, available_rule_bases, load_rule_base, parse_rule_base,
                                     rule_base_path)

# DESIGN §5, Table 1 (rows: ec, columns: e; each cell delta_d/delta_k), copied from the spec.
DESIGN_TABLE_1 = """
NB | PB/NB | PB/NB | PM/NM | PM/NM | PS/NS | ZO/ZO | ZO/ZO
NM | PB/NB | PB/NB | PM/NM | PS/NS | PS/NS | ZO/ZO | NS/ZO
NS | PM/NB | PM/NM | PM/NS | PS/NS | ZO/ZO | NS/PS | NS/PS
ZO | PM/NM | PM/NM | PS/NS | ZO/ZO | NS/PS | NM/PM | NM/PM
PS | PS/NM | PS/NS | ZO/ZO | NS/PS | NS/PS | NM/PM | NM/PB
PM | PS/ZO | ZO/ZO | NS/PS | NM/PS | NM/PM | NM/PB | NB/PB
PB | ZO/ZO | ZO/ZO | NM/PS | NM/PM | NM/PM | NB/PB | NB/PB
"""


def _sign(label):
    return (LABELS.index(label) > 3) - (LABELS.index(label) < 3)


def test_table1_is_designs_table():
    expected = {}
    for line in DESIGN_TABLE_1.strip().splitlines():
        cells = [c.strip() for c in line.split("|")]
        for e_label, cell in zip(LABELS, cells[1:]):
            expected[(e_label, cells[0])] = tuple(cell.split("/"))
    base = load_rule_base("table1")
    got = {(r.e, r.ec): (r.delta_d, r.delta_k) for r in base.rules}
    assert got == expected and len(base.rules) == 49


def test_prose_rules_1_to_4():
    table = {(r.e, r.ec): (r.delta_d, r.delta_k) for r in load_rule_base("table1").rules}
    prose = {(r.e, r.ec): (r.delta_d, r.delta_k) for r in load_rule_base("prose").rules}
    assert not any("ZO" in key for key in prose)          # no rule where e or ec is ZO
    assert len(prose) == 36
    opposite = 0
    for (e, ec), (dd, dk) in prose.items():
        se, sec = _sign(e), _sign(ec)
        if se == sec:          # rules 1 and 3: error growing -> d and k move, in opposite senses
            assert _sign(dd) == se and _sign(dk) == -se
            t_dd, t_dk = table[(e, ec)]
            if _sign(t_dd) != 0:
                assert _sign(t_dd) == -_sign(dd)      # Table 1 says the opposite
                opposite += 1
        else:                  # rules 2 and 4: error shrinking -> unchanged
            assert (dd, dk) == ("ZO", "ZO")
    assert opposite >= 12


def test_load_by_name_and_by_path(tmp_path):
    assert {"table1", "prose"} <= set(available_rule_bases())
    path = tmp_path / "mine.yaml"
    shutil.copy(rule_base_path("prose"), path)
    assert load_rule_base(str(path)).rules == load_rule_base("prose").rules
    with pytest.raises(ValueError, match="nope"):
        load_rule_base("nope")


def _table_data():
    with open(rule_base_path("table1"), encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def test_bad_label_error_names_label_and_cell(tmp_path):
    data = _table_data()
    data["table"]["cells"]["NM"][2] = "PM/PX"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"cell \(ec=NM, e=NS\) delta_k: unknown label 'PX'"):
        load_rule_base(str(path))


@pytest.mark.parametrize("change,message", [
    (lambda d: d["table"]["cells"].pop("PB"), r"missing rows \['PB'\]"),
    (lambda d: d["table"]["cells"]["ZO"].pop(), "expected 7 cells"),
    (lambda d: d["table"].update(rows="e", columns="f"), "rows/columns"),
    (lambda d: d.update(extra=1), r"unknown keys \['extra'\]"),
    (lambda d: d["table"]["cells"]["PS"].__setitem__(0, "PS"), "expected 'label/label' or '-'"),
])
def test_table_validation(change, message):
    data = _table_data()
    change(data)
    with pytest.raises(ValueError, match=message):
        parse_rule_base(data, "x.yaml")


def test_rule_list_form():
    base = parse_rule_base({"name": "two", "rules": [{"e": "NB", "ec": "PS", "delta_d": "PB", "delta_k": "NB"},
                                                     {"e": "ZO", "ec": "ZO", "delta_k": "PS"}]})
    assert [(r.e, r.ec, r.delta_d, r.delta_k) for r in base.rules] == [("NB", "PS", "PB", "NB"),
                                                                      ("ZO", "ZO", None, "PS")]
    assert base.consequents("delta_d")[LABELS.index("PS")][0] == (LABELS.index("PB"),)
    with pytest.raises(ValueError, match="rule 0 ec: unknown label 'XX'"):
        parse_rule_base({"rules": [{"e": "NB", "ec": "XX", "delta_d": "PB"}]})
    with pytest.raises(ValueError, match="rule 0: missing input 'ec'"):
        parse_rule_base({"rules": [{"e": "NB", "delta_d": "PB"}]})
    with pytest.raises(ValueError, match="names no output"):
        parse_rule_base({"rules": [{"e": "NB", "ec": "NB"}]})
    with pytest.raises(ValueError, match="exactly one of"):
        parse_rule_base({"rules": [], "table": {}})
