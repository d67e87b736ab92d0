"""FC2 rule bases as data (YAML): Table 1 (default), the paper's prose rules, or a user file.

Two YAML forms are accepted.  A table (rows and columns are the two inputs, each cell
"delta_d/delta_k", "-" for no rule)::

    name: table1
    table:
      rows: ec
      columns: e
      labels: [NB, NM, NS, ZO, PS, PM, PB]
      outputs: [delta_d, delta_k]
      cells:
        NB: [PB/NB, PB/NB, ...]          # one row per label, seven cells each

or a list of rules, each naming both inputs and at least one output::

    name: mine
    rules:
      - {e: NB, ec: NB, delta_d: PB, delta_k: NB}

Every label and key is checked; errors name the file, the place and the bad value.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Tuple

import yaml

from .fuzzy import Rule

LABELS: Tuple[str, ...] = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
INPUTS: Tuple[str, ...] = ("e", "ec")
OUTPUTS: Tuple[str, ...] = ("delta_d", "delta_k")
RULES_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rules")
NO_RULE = "-"


@dataclass(frozen=True)
class FuzzyRule:
    """IF e is `e` AND ec is `ec` THEN delta_d is `delta_d`, delta_k is `delta_k` (None: no claim)."""

    e: str
    ec: str
    delta_d: str | None
    delta_k: str | None


@dataclass(frozen=True)
class RuleBase:
    name: str
    description: str
    rules: Tuple[FuzzyRule, ...]
    source: str

    def consequents(self, output: str) -> Tuple[Tuple[Tuple[int, ...], ...], ...]:
        """[ec index][e index] -> label indices of `output` claimed by rules in that cell."""
        table: List[List[List[int]]] = [[[] for _ in LABELS] for _ in LABELS]
        for rule in self.rules:
            label = getattr(rule, output)
            if label is not None:
                cell = table[LABELS.index(rule.ec)][LABELS.index(rule.e)]
                if LABELS.index(label) not in cell:
                    cell.append(LABELS.index(label))
        return tuple(tuple(tuple(sorted(cell)) for cell in row) for row in table)

    def mamdani_rules(self) -> Tuple[Rule, ...]:
        """The same rules for the general engine (`fuzzy.MamdaniSystem`)."""
        return tuple(Rule((("e", r.e), ("ec", r.ec)),
                          tuple((out, getattr(r, out)) for out in OUTPUTS if getattr(r, out) is not None))
                     for r in self.rules)


def available_rule_bases() -> Tuple[str, ...]:
    """Names of the rule bases shipped in vuf_controller/rules."""
    return tuple(sorted(f[:-5] for f in os.listdir(RULES_DIR) if f.endswith(".yaml")))


def rule_base_path(name_or_path: str) -> str:
    """Path of a shipped rule base by name, or the given path; ValueError if neither exists."""
    shipped = os.path.join(RULES_DIR, f"{name_or_path}.yaml")
    if os.path.isfile(shipped):
        return shipped
    if os.path.isfile(name_or_path):
        return name_or_path
    raise ValueError(f"rule base {name_or_path!r}: not a shipped name {available_rule_bases()} "
                     f"and not an existing file")


def load_rule_base(name_or_path: str = "table1") -> RuleBase:
    """Load and validate a rule base by name (table1, prose) or by path to a YAML file."""
    path = rule_base_path(name_or_path)
    with open(path, "r", encoding="utf-8") as handle:
        try:
            data = yaml.safe_load(handle)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not valid YAML: {exc}") from exc
    return parse_rule_base(data, path)


def parse_rule_base(data: Any, source: str = "<data>") -> RuleBase:
    """Validate the YAML structure (see module docstring) and build a RuleBase."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: expected a mapping with 'table' or 'rules', got {type(data).__name__}")
    unknown = set(data) - {"name", "description", "table", "rules"}
    if unknown:
        raise ValueError(f"{source}: unknown keys {sorted(unknown)} (expected name, description, table, rules)")
    if ("table" in data) == ("rules" in data):
        raise ValueError(f"{source}: give exactly one of 'table' or 'rules'")
    rules = _from_table(data["table"], source) if "table" in data else _from_list(data["rules"], source)
    if not rules:
        raise ValueError(f"{source}: the rule base has no rules")
    name = str(data.get("name", os.path.splitext(os.path.basename(source))[0]))
    return RuleBase(name, str(data.get("description", "")), tuple(rules), source)


def _label(value: Any, where: str) -> str:
    if not isinstance(value, str) or value not in LABELS:
        raise ValueError(f"{where}: unknown label {value!r} (expected one of {', '.join(LABELS)})")
    return value


def _from_table(table: Any, source: str) -> List[FuzzyRule]:
    if not isinstance(table, Mapping):
        raise ValueError(f"{source}: 'table' must be a mapping")
    unknown = set(table) - {"rows", "columns", "labels", "outputs", "cells"}
    if unknown:
        raise ValueError(f"{source}: table: unknown keys {sorted(unknown)}")
    rows, cols = table.get("rows", "ec"), table.get("columns", "e")
    if sorted((rows, cols)) != sorted(INPUTS):
        raise ValueError(f"{source}: table rows/columns must be 'ec' and 'e', got {rows!r}/{cols!r}")
    labels = list(table.get("labels", LABELS))
    if sorted(labels, key=lambda x: str(x)) != sorted(LABELS) or len(labels) != 7:
        raise ValueError(f"{source}: table labels must be the seven {', '.join(LABELS)}, got {labels}")
    outputs = list(table.get("outputs", OUTPUTS))
    if len(outputs) != 2 or sorted(outputs) != sorted(OUTPUTS):
        raise ValueError(f"{source}: table outputs must be {list(OUTPUTS)} in some order, got {outputs}")
    cells = table.get("cells")
    if not isinstance(cells, Mapping):
        raise ValueError(f"{source}: table: 'cells' must map each row label to seven cells")
    for row in cells:
        _label(row, f"{source}: table row")
    missing = [lab for lab in LABELS if lab not in cells]
    if missing:
        raise ValueError(f"{source}: table: missing rows {missing}")
    rules = []
    for row_label in labels:
        row = cells[row_label]
        if not isinstance(row, list) or len(row) != 7:
            raise ValueError(f"{source}: table row {row_label}: expected 7 cells, got {row!r}")
        for col_label, cell in zip(labels, row):
            where = f"{source}: table cell ({rows}={row_label}, {cols}={col_label})"
            if cell == NO_RULE:
                continue
            parts = str(cell).split("/")
            if len(parts) != 2:
                raise ValueError(f"{where}: expected 'label/label' or '-', got {cell!r}")
            out = {outputs[0]: _label(parts[0].strip(), f"{where} {outputs[0]}"),
                   outputs[1]: _label(parts[1].strip(), f"{where} {outputs[1]}")}
            ins = {rows: row_label, cols: col_label}
            rules.append(FuzzyRule(ins["e"], ins["ec"], out["delta_d"], out["delta_k"]))
    return rules


def _from_list(items: Any, source: str) -> List[FuzzyRule]:
    if not isinstance(items, list):
        raise ValueError(f"{source}: 'rules' must be a list")
    rules = []
    for n, item in enumerate(items):
        where = f"{source}: rule {n}"
        if not isinstance(item, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {item!r}")
        unknown = set(item) - set(INPUTS) - set(OUTPUTS)
        if unknown:
            raise ValueError(f"{where}: unknown keys {sorted(unknown)} (expected {INPUTS + OUTPUTS})")
        values: Dict[str, str | None] = {}
        for key in INPUTS:
            if key not in item:
                raise ValueError(f"{where}: missing input {key!r}")
            values[key] = _label(item[key], f"{where} {key}")
        for key in OUTPUTS:
            values[key] = _label(item[key], f"{where} {key}") if key in item else None
        if values["delta_d"] is None and values["delta_k"] is None:
            raise ValueError(f"{where}: names no output (delta_d or delta_k)")
        rules.append(FuzzyRule(**values))
    return rules
