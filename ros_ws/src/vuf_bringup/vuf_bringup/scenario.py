"""Scenarios: YAML files naming the plant, environment, task and controller of one run.

A scenario's sections map onto the core's parameter dataclasses, so a scenario key, a ROS
parameter and a docs/parameters.md row are the same fact: ``environment.k_e`` is the
`EnvironmentParams.k_e` field and the arm_sim parameter ``environment.k_e``. Unknown keys
and bad values are errors that name the key and what was expected; ``--set section.key=value``
overrides are parsed as YAML scalars.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from vuf_arm_sim.environment import EnvironmentParams
from vuf_description.model import PRECONTACT_GAP, START_Y, START_Z
from vuf_arm_sim.plant import PlantParams
from vuf_arm_sim.sensor import SensorParams
from vuf_controller.ft_compensation import FtParams
from vuf_controller.ik import IKParams
from vuf_controller.params import ControllerParams
from vuf_controller.pid import PIDParams
from vuf_controller.reference import ReferenceParams
from vuf_msgs_py.params import check_value, specs


@dataclass(frozen=True)
class TaskParams:
    """What the tool should do: press with f_r while moving along +y."""

    f_r: float = field(default=5.0, metadata={"range": (0.0, 200.0), "unit": "N", "description": "desired contact force"})
    speed: float = field(default=0.02, metadata={"range": (0.0, 0.5), "unit": "m/s", "description": "tangential speed along +y"})
    y_start: float = field(default=START_Y, metadata={"range": (-1.0, 1.0), "unit": "m", "description": "tool y at t = 0"})
    z_start: float = field(default=START_Z, metadata={"range": (-1.0, 1.0), "unit": "m", "description": "tool z (constant)"})
    gap: float = field(default=PRECONTACT_GAP, metadata={
        "range": (0.0, 0.2), "unit": "m", "description": "tool starts this far short of the surface, out of contact"})
    length: float = field(default=ReferenceParams.length, metadata={
        "range": (0.0, 1.0), "unit": "m", "description": "path length along +y; the reference then holds "
                                                         "(default 0.5 m: 25 s at 0.02 m/s)"})


@dataclass(frozen=True)
class RunParams:
    name: str = field(default="scenario", metadata={"description": "scenario name"})
    description: str = field(default="", metadata={"description": "one line on what the scenario is"})
    duration: float = field(default=25.0, metadata={"range": (0.002, 3600.0), "unit": "s", "description": "sim time of the run"})
    dt: float = field(default=0.002, metadata={"range": (1e-4, 0.1), "unit": "s", "description": "control period"})
    mode: str = field(default="lockstep", metadata={
        "choices": ("lockstep", "realtime"), "description": "ros backend: lockstep or realtime stepping"})
    realtime_priority: int = field(default=50, metadata={
        "range": (0, 99), "description": "realtime mode: SCHED_FIFO priority of arm_sim, impedance_controller and "
                                         "ik_pid (0 = the normal scheduler; the recorder always runs on it). "
                                         "Lockstep runs never use it: a FIFO chain starves the recorder"})


SECTIONS: Dict[str, Any] = {
    "environment": EnvironmentParams, "sensor": SensorParams, "task": TaskParams,
    "controller": ControllerParams, "plant": PlantParams, "pid": PIDParams, "ik": IKParams,
    "ft": FtParams,  # the controller's F/T zeroing and tool gravity compensation
}
_NOT_IN_SCENARIO = {"plant": ("environment", "sensor")}  # nested dataclasses set by their own sections


@dataclass(frozen=True)
class Scenario:
    run: RunParams
    environment: EnvironmentParams
    sensor: SensorParams
    task: TaskParams
    controller: ControllerParams
    plant: PlantParams
    pid: PIDParams
    ik: IKParams
    ft: FtParams = field(default_factory=FtParams)
    source: str = ""

    @property
    def name(self) -> str:
        return self.run.name

    @property
    def steps(self) -> int:
        return int(round(self.run.duration / self.run.dt))

    def plant_params(self) -> PlantParams:
        return dataclasses.replace(self.plant, environment=self.environment, sensor=self.sensor)

    def reference_params(self) -> ReferenceParams:
        t = self.task
        return ReferenceParams(x_start=self.environment.x_e - t.gap, y_start=t.y_start, z_start=t.z_start, speed=t.speed,
                               length=t.length)

    def to_dict(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {f.name: getattr(self.run, f.name) for f in dataclasses.fields(self.run)}
        for section in SECTIONS:
            out[section] = _section_values(getattr(self, section), section)
        return out


def _section_values(params: Any, section: str) -> Dict[str, Any]:
    skip = _NOT_IN_SCENARIO.get(section, ())
    return {f.name: (list(v) if isinstance(v := getattr(params, f.name), tuple) else v)
            for f in dataclasses.fields(params) if f.name not in skip}


class _StrictLoader(yaml.SafeLoader):
    """safe_load that refuses a key given twice in one mapping (YAML keeps the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _value in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _yaml(text: str, where: str) -> Any:
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f"{where}: not valid YAML: {' '.join(str(exc).split())}") from None


def shipped() -> List[str]:
    """Names of the scenarios shipped with vuf_bringup."""
    folder = resources.files("vuf_bringup") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _read(name_or_path: str) -> Tuple[Dict[str, Any], str]:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"scenario file {path} not found")
        text, source = path.read_text(), str(path)
    else:
        if name_or_path not in shipped():
            raise ValueError(f"unknown scenario {name_or_path!r}: expected a YAML file or one of {shipped()}")
        text = (resources.files("vuf_bringup") / "scenarios" / f"{name_or_path}.yaml").read_text()
        source = f"vuf_bringup/scenarios/{name_or_path}.yaml"
    data = _yaml(text, f"scenario {source}") or {}
    if not isinstance(data, dict):
        raise ValueError(f"scenario {source}: expected a mapping at the top level, got {type(data).__name__}")
    return data, source


def parse_override(text: str) -> Tuple[List[str], Any]:
    """'section.key=value' -> (['section', 'key'], value parsed as a YAML scalar)."""
    if "=" not in text:
        raise ValueError(f"--set {text!r}: expected section.key=value")
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".")]
    if not all(parts):
        raise ValueError(f"--set {text!r}: bad key {key!r}")
    return parts, _yaml(raw, f"--set {text!r}") if raw.strip() else ""


def apply_overrides(data: Dict[str, Any], overrides: Sequence[str]) -> Dict[str, Any]:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for text in overrides:
        parts, value = parse_override(text)
        if len(parts) == 1:
            data[parts[0]] = value
        elif len(parts) == 2:
            section = data.setdefault(parts[0], {})
            if not isinstance(section, dict):
                raise ValueError(f"--set {text!r}: {parts[0]!r} is not a section")
            section[parts[1]] = value
        else:
            raise ValueError(f"--set {text!r}: expected section.key=value (one dot)")
    return data


def _build(cls: Any, section: str, values: Mapping[str, Any], source: str) -> Any:
    if not isinstance(values, Mapping):
        raise ValueError(f"scenario {source}: section {section!r} must be a mapping, got {values!r}")
    instance = cls()
    allowed = {s.name: s for s in specs("", instance)}
    for skip in _NOT_IN_SCENARIO.get(section, ()):
        allowed.pop(skip, None)
    fixed = {}
    for key, value in values.items():
        where = f"{section}.{key}" if section else key
        if key not in allowed:
            raise ValueError(f"scenario {source}: unknown key {where!r}; expected one of {sorted(allowed)}")
        spec = allowed[key]
        fixed[key] = _typed(spec, value, where, source)
        reason = check_value(dataclasses.replace(spec, name=where), fixed[key])
        if reason:
            raise ValueError(f"scenario {source}: {reason}")
    try:
        built = dataclasses.replace(instance, **fixed)
        validate = getattr(built, "validate", None)
        if callable(validate):  # relations between fields (d_min <= d_max, ...), as the nodes check them
            validate()
        return built
    except (ValueError, TypeError) as exc:
        raise ValueError(f"scenario {source}: section {section or 'top level'!r}: {exc}") from None


def _typed(spec, value: Any, where: str, source: str) -> Any:
    kind = spec.kind
    ok = {"bool": lambda v: isinstance(v, bool),
          "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "double": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          "string": lambda v: isinstance(v, str),
          "double_array": lambda v: isinstance(v, (list, tuple)) and all(
              isinstance(x, (int, float)) and not isinstance(x, bool) for x in v),
          "string_array": lambda v: isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v)}[kind]
    if not ok(value):
        raise ValueError(f"scenario {source}: {where} = {value!r}: expected {kind.replace('_', ' ')}")
    if kind == "double":
        return float(value)
    if kind == "double_array":
        return tuple(float(x) for x in value)
    if kind == "string_array":
        return tuple(value)
    return value


def _check_timing(run: RunParams, source: str) -> None:
    """dt must be a whole number of nanoseconds (sim time is an integer count of them) and the
    run at least one step long."""
    dt_ns = round(run.dt * 1e9)
    if abs(dt_ns - run.dt * 1e9) > 1e-3:
        raise ValueError(f"scenario {source}: dt = {run.dt!r} s: expected a whole number of nanoseconds")
    if run.duration < run.dt:
        raise ValueError(f"scenario {source}: duration = {run.duration!r} s: expected at least one step "
                         f"of dt = {run.dt!r} s")


def load(name_or_path: str, overrides: Sequence[str] = (), strategy: Optional[str] = None,
         duration: Optional[float] = None) -> Scenario:
    """Load a shipped scenario by name or a YAML file, apply --set overrides and validate."""
    data, source = _read(name_or_path)
    data = apply_overrides(data, overrides)
    if strategy is not None:
        data.setdefault("controller", {})["strategy"] = strategy
    if duration is not None:
        data["duration"] = duration
    return from_dict(data, source)


def arm_defaults(arm: str) -> Dict[str, Dict[str, Any]]:
    """The per-arm scenario defaults ``vuf_bringup/arms/<arm>.yaml`` (joint PID gains and limits
    tuned to that arm), {} for an arm without a file (the Table 2 arm: the dataclass defaults)."""
    path = resources.files("vuf_bringup") / "arms" / f"{arm}.yaml"
    if not isinstance(arm, str) or not path.is_file():
        return {}
    return _yaml(path.read_text(), f"vuf_bringup/arms/{arm}.yaml") or {}


def with_arm_defaults(data: Mapping[str, Any], source: str) -> Dict[str, Any]:
    """`data` with the defaults of its plant.arm under every key the scenario does not set."""
    plant = data.get("plant") or {}
    arm = plant.get("arm", PlantParams.arm) if isinstance(plant, Mapping) else PlantParams.arm
    out = dict(data)
    for section, values in arm_defaults(arm).items():
        given = out.get(section) or {}
        if not isinstance(given, Mapping):
            raise ValueError(f"scenario {source}: section {section!r} must be a mapping, got {given!r}")
        out[section] = {**values, **given}
    return out


def from_dict(data: Mapping[str, Any], source: str = "mapping") -> Scenario:
    """Validate a scenario given as a mapping (a parsed YAML file, or `Scenario.to_dict()`: a
    sweep ships resolved scenarios to its workers this way)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"scenario {source}: expected a mapping at the top level, got {type(data).__name__}")
    data = with_arm_defaults(data, source)
    top = {k: v for k, v in data.items() if k not in SECTIONS}
    run = _build(RunParams, "", top, source)
    _check_timing(run, source)
    built = {section: _build(cls, section, data.get(section) or {}, source) for section, cls in SECTIONS.items()}
    task = built["task"]
    controller = built["controller"]
    if "f_r" not in (data.get("controller") or {}):
        controller = dataclasses.replace(controller, f_r=task.f_r)
    elif controller.f_r != task.f_r:
        raise ValueError(f"scenario {source}: controller.f_r = {controller.f_r} differs from task.f_r = {task.f_r}; "
                         f"set task.f_r only")
    built["controller"] = controller
    return Scenario(run=run, source=source, **built)
