"""Grids: `--grid section.key=VALUES` and scenario lists, expanded into resolved runs.

VALUES is a comma list of YAML scalars (`controller.d=40,100,350`,
`controller.strategy=constant,vuf_mraic`), or a spacing: `log:LO:HI:N` (N values spaced evenly in
log, as `numpy.geomspace`) or `lin:LO:HI:N` (`numpy.linspace`); spaced values are rounded to
4 significant digits so that tables and axes read well. The key `scenario` sweeps scenarios
(shipped names or YAML files). Every run is the scenario with `--set` and its grid values applied,
validated as `vuf run` validates it, and named by a hash of the resolved scenario (every
parameter, the strategy, the duration), the backend and the versions of our packages: two
invocations that mean the same run share its result.
"""
from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .. import scenario as scenarios

SCENARIO_KEY = "scenario"
PACKAGES = ("vuf_msgs_py", "vuf_arm_sim", "vuf_controller", "vuf_bringup")
SPACINGS = {"log": np.geomspace, "lin": np.linspace}

Grid = List[Tuple[str, List[Any]]]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: where it sits in the grid and the scenario it resolves to."""

    run_id: str
    scenario: str                     # as the user named it (shipped name or file)
    grid: Tuple[Tuple[str, Any], ...]  # (grid key, value) in grid order
    overrides: Tuple[str, ...]        # --set entries, then the grid's
    resolved: Dict[str, Any]          # Scenario.to_dict()
    backend: str
    versions: Dict[str, str]

    @property
    def grid_values(self) -> Dict[str, Any]:
        return dict(self.grid)

    def label(self) -> str:
        return " ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in self.grid if k != SCENARIO_KEY)

    def task(self, keep_dir: Optional[str]) -> Dict[str, Any]:
        """What a worker needs (plain data: no path on this machine, no object of ours)."""
        return {"run": self.run_id, "scenario": self.resolved, "backend": self.backend,
                "versions": self.versions, "keep_dir": keep_dir}


def package_versions() -> Dict[str, str]:
    return {name: metadata.version(name) for name in PACKAGES}


def run_hash(resolved: Dict[str, Any], backend: str, versions: Dict[str, str]) -> str:
    text = json.dumps({"scenario": resolved, "backend": backend, "versions": versions},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _spaced(key: str, text: str) -> Optional[List[str]]:
    kind, sep, rest = text.partition(":")
    if not sep or kind not in SPACINGS:
        return None
    parts = rest.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3:
            raise IndexError
    except (ValueError, IndexError):
        raise ValueError(f"--grid {key}={text}: expected {kind}:LO:HI:N (N >= 2 values)") from None
    if n < 2 or (kind == "log" and (lo <= 0 or hi <= 0)):
        raise ValueError(f"--grid {key}={text}: expected N >= 2" + (" and LO, HI > 0 for log spacing"
                                                                     if kind == "log" else ""))
    return [repr(float(f"{v:.4g}")) for v in SPACINGS[kind](lo, hi, n)]


def parse_grid(entries: Sequence[str]) -> List[Tuple[str, List[str]]]:
    """['k=v1,v2', 'k2=log:1:100:3'] -> [('k', ['v1', 'v2']), ('k2', ['1.0', '10.0', '100.0'])] (text)."""
    grid: List[Tuple[str, List[str]]] = []
    for entry in entries:
        key, sep, values = entry.partition("=")
        key = key.strip()
        items = _spaced(key, values.strip()) if sep else None
        if items is None:
            items = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not items:
            raise ValueError(f"--grid {entry!r}: expected section.key=v1,v2,... or section.key=log:LO:HI:N")
        if key in (k for k, _ in grid):
            raise ValueError(f"--grid {key}: given twice; put all its values in one --grid")
        if len(set(items)) != len(items):
            raise ValueError(f"--grid {entry!r}: a value is given twice")
        grid.append((key, items))
    return grid


def scenario_list(positional: Optional[str], listed: Optional[str]) -> List[str]:
    """SCENARIO and --scenarios a,b,c as one ordered list without repeats."""
    names = ([positional] if positional else []) + [s.strip() for s in (listed or "").split(",") if s.strip()]
    return list(dict.fromkeys(names))


def _load(scenario: str, overrides: Sequence[str], strategy, duration, what: str):
    try:
        return scenarios.load(scenario, overrides, strategy=strategy, duration=duration)
    except (ValueError, FileNotFoundError) as exc:
        raise type(exc)(f"{what}: {exc}") from None


def expand(names: Sequence[str], grid_text: Sequence[Tuple[str, List[str]]], base: Sequence[str] = (),
           strategy: Optional[str] = None, duration: Optional[float] = None, backend: str = "core",
           flag: str = "--grid") -> List[RunSpec]:
    """Every run of the grid, in grid order (scenarios outermost); a bad key or value is refused
    here, naming it, before anything runs."""
    grid_text = list(grid_text)
    for key, given in (("controller.strategy", strategy), ("duration", duration)):
        if given is not None and key in (k for k, _ in grid_text):
            raise ValueError(f"--{key.rsplit('.', 1)[-1]} fixes {key} for every run: drop it or the --grid {key}")
    if any(k == SCENARIO_KEY for k, _ in grid_text):
        if names:
            raise ValueError("give the scenarios either as SCENARIO/--scenarios or as --grid scenario=..., not both")
    elif len(names) > 1:
        grid_text.insert(0, (SCENARIO_KEY, list(names)))
    elif not names:
        raise ValueError("name a scenario (SCENARIO, --scenarios a,b,c or --grid scenario=a,b,c)")
    scenario_values = dict(grid_text).get(SCENARIO_KEY, list(names))
    for name in scenario_values:  # the scenario and --set alone, so their errors are not blamed on the grid
        _load(name, base, strategy, duration, f"scenario {name!r}")
    versions = package_versions()
    grid: Grid = []
    for key, items in grid_text:
        if key == SCENARIO_KEY:
            grid.append((key, list(items)))
            continue
        values = []
        for item in items:  # each key and value alone first: the error names the entry
            _load(scenario_values[0], list(base) + [f"{key}={item}"], strategy, duration, f"{flag} {key}={item}")
            values.append(scenarios.parse_override(f"{key}={item}")[1])
        grid.append((key, values))
    runs: List[RunSpec] = []
    seen: Dict[str, RunSpec] = {}
    keys = [k for k, _ in grid]
    texts = [items for _, items in grid_text]
    for combo in itertools.product(*[range(len(v)) for _, v in grid]):
        values = {k: grid[i][1][j] for i, (k, j) in enumerate(zip(keys, combo))}
        name = values.get(SCENARIO_KEY, scenario_values[0])
        overrides = tuple(base) + tuple(f"{k}={texts[i][j]}" for i, (k, j) in enumerate(zip(keys, combo))
                                        if k != SCENARIO_KEY)
        sc = _load(name, overrides, strategy, duration, f"run {name} {' '.join(overrides[len(base):])}")
        resolved = sc.to_dict()
        spec = RunSpec(run_hash(resolved, backend, versions), name, tuple(values.items()), overrides,
                       resolved, backend, versions)
        if spec.run_id in seen:
            raise ValueError(f"grid points {seen[spec.run_id].label()!r} and {spec.label()!r} are the same run "
                             f"(the same resolved scenario); drop one value")
        seen[spec.run_id] = spec
        runs.append(spec)
    return runs
