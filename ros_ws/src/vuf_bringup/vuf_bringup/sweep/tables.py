"""sweep.csv, sweep.json and sweep.md from a sweep's records, and metric expressions.

sweep.csv has one row per run: `run`, `status`, every grid key, then every metrics.json key,
nested blocks flattened with dots (`force.rms_error_N`), whatever keys the metrics hold (a
metrics key that clashes with a grid key is written `metrics.<key>`), then `error`, `worker`,
`wall_s`. Undefined values are empty cells. sweep.json is the list of full records in grid
order; sweep.md a table to read.

A metric expression names a metrics key, flattened (`force.overshoot_N`) or by a unique last part
(`overshoot_N`; where blocks share it, `force`'s), optionally inside `abs(...)`:
`abs(steady_state_error_N)`.
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence

MD_METRICS = ("force.steady_state_error_N", "force.rms_error_N", "force.overshoot_N", "force.settling_time_s",
              "force.peak_force_N", "force.samples_out_of_contact")
TAIL = ("error", "worker", "wall_s")
#: a last part that names keys in several blocks means this block's (metrics.json's `force`, on
#: the true contact force; `force_measured` holds the same keys on the sensor's reading)
PRIMARY_BLOCK = "force"


def flatten(value: Any, prefix: str = "") -> Dict[str, Any]:
    """{'force': {'rms_error_N': 1}} -> {'force.rms_error_N': 1}; lists as JSON text."""
    out: Dict[str, Any] = {}
    if isinstance(value, dict):
        for key, item in value.items():
            out.update(flatten(item, f"{prefix}{key}."))
        return out
    key = prefix[:-1]
    out[key] = json.dumps(value) if isinstance(value, (list, tuple)) else value
    return out


def grid_keys(records: Sequence[Dict[str, Any]]) -> List[str]:
    keys: Dict[str, None] = {}
    for record in records:
        keys.update(dict.fromkeys(record.get("grid") or {}))
    return list(keys)


def rows(records: Sequence[Dict[str, Any]]) -> List[Dict[str, Any]]:
    """One flat dict per record, every column present in every row (None where undefined)."""
    keys = grid_keys(records)
    flat = []
    for record in records:
        row: Dict[str, Any] = {"run": record["run"], "status": record["status"]}
        row.update({k: (record.get("grid") or {}).get(k) for k in keys})
        for key, value in flatten(record.get("metrics") or {}).items():
            row[f"metrics.{key}" if key in row or key in TAIL else key] = value
        row.update({k: record.get(k) for k in TAIL})
        flat.append(row)
    columns: Dict[str, None] = {}
    for row in flat:
        columns.update(dict.fromkeys(k for k in row if k not in TAIL))
    columns.update(dict.fromkeys(TAIL))
    return [{c: row.get(c) for c in columns} for row in flat]


def csv_text(records: Sequence[Dict[str, Any]]) -> str:
    table = rows(records)
    buffer = io.StringIO()
    if not table:
        return ""
    writer = csv.DictWriter(buffer, fieldnames=list(table[0]), lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buffer.getvalue()


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|")


def markdown(records: Sequence[Dict[str, Any]], title: str = "") -> str:
    table = rows(records)
    keys = grid_keys(records)
    present = [m for m in MD_METRICS if table and m in table[0]]
    header = keys + present + ["status"]
    lines = ([f"{title}\n"] if title else []) + [
        "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in table:
        status = row["status"] if row["status"] == "ok" else f"{row['status']}: {(row['error'] or '').splitlines()[0]}"
        lines.append("| " + " | ".join(_cell(row[c]) for c in keys + present) + f" | {_cell(status)} |")
    return "\n".join(lines) + "\n"


def write_tables(out_dir: Path, records: Sequence[Dict[str, Any]], title: str = "") -> List[Path]:
    out_dir = Path(out_dir)
    paths = [out_dir / "sweep.csv", out_dir / "sweep.json", out_dir / "sweep.md"]
    paths[0].write_text(csv_text(records))
    paths[1].write_text(json.dumps(list(records), indent=1, allow_nan=False) + "\n")
    paths[2].write_text(markdown(records, title))
    return paths


def read_records(sweep_dir: Path) -> List[Dict[str, Any]]:
    path = Path(sweep_dir) / "sweep.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {sweep_dir} the output directory of a vuf sweep?")
    records = json.loads(path.read_text())
    if not isinstance(records, list) or not all(isinstance(r, dict) and "run" in r for r in records):
        raise ValueError(f"{path}: expected the list of run records vuf sweep writes")
    return records


_EXPR = re.compile(r"^\s*(?:(abs)\(\s*([^()\s]+)\s*\)|([^()\s]+))\s*$")


@dataclass(frozen=True)
class Metric:
    """A metric expression resolved against the keys of the runs' metrics."""

    key: str
    absolute: bool = False

    @property
    def label(self) -> str:
        return f"|{self.key}|" if self.absolute else self.key

    @property
    def slug(self) -> str:
        return ("abs-" if self.absolute else "") + re.sub(r"[^A-Za-z0-9_.-]+", "_", self.key)

    def value(self, metrics: Optional[Dict[str, Any]]) -> Optional[float]:
        """The metric of one run; None when the run failed or left it undefined."""
        if not metrics:
            return None
        value = flatten(metrics).get(self.key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return None
        return abs(float(value)) if self.absolute else float(value)


def parse_metric(text: str, known: Iterable[str]) -> Metric:
    """'abs(steady_state_error_N)' -> Metric('force.steady_state_error_N', absolute=True)."""
    match = _EXPR.match(text)
    if not match:
        raise ValueError(f"metric {text!r}: expected KEY or abs(KEY), e.g. abs(force.steady_state_error_N)")
    absolute, name = bool(match.group(1)), match.group(2) or match.group(3)
    known = list(dict.fromkeys(known))
    if name in known:
        return Metric(name, absolute)
    tails = [k for k in known if k.endswith("." + name)]
    if len(tails) > 1 and f"{PRIMARY_BLOCK}.{name}" in tails:
        tails = [f"{PRIMARY_BLOCK}.{name}"]  # the true force's block before force_measured's
    if len(tails) == 1:
        return Metric(tails[0], absolute)
    if tails:
        raise ValueError(f"metric {text!r} is ambiguous: {tails}")
    raise ValueError(f"metric {text!r}: no such metric; the runs have {sorted(known)}")


def metric_keys(records: Sequence[Dict[str, Any]]) -> List[str]:
    keys: Dict[str, None] = {}
    for record in records:
        keys.update(dict.fromkeys(flatten(record.get("metrics") or {})))
    return list(keys)
