"""The simulated arm as the graph sees it: step index, sim time, lockstep bookkeeping.

`ArmSimulation` is what the arm_sim node and the core backend both run: it owns the plant
state, publishes nothing itself, and turns a torque command (or its absence) into the next
step. Sim time is step k times the integer period in nanoseconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence, Tuple

import numpy as np

from vuf_msgs_py.params import validate_fields
from . import protective_stop as stops
from vuf_description.arms import arm as arm_by_name
from vuf_description.model import JOINT_NAMES
from .plant import Plant, PlantOutput, PlantParams, PlantState
from .protective_stop import REFLEX_RATIO, ProtectiveStop, StopGuard

# The start pose of DESIGN §4 on the default arm for the default surface x_e = 0.4 m (tool 5 mm
# short of it at y = START_Y, z = START_Z, in TOOL_ROTATION), as solved by vuf_controller.ik; a
# test checks it against the IK and the FK. Other surfaces and arms get their start pose from
# the orchestrator.
DEFAULT_INITIAL_POSITIONS: Tuple[float, ...] = (
    -0.5642681888579317, 0.049798477193052415, 1.938838606551304, 0.0,
    -1.2525525242315416, 2.5773244647318614)


@dataclass(frozen=True)
class SimParams:
    """How arm_sim runs (the plant itself is `PlantParams`)."""

    dt: float = field(default=0.002, metadata={
        "range": (1e-4, 0.1), "unit": "s", "description": "control period: sim time between published states",
        "read_only": True})
    duration: float = field(default=0.0, metadata={
        "range": (0.0, 1e6), "unit": "s", "description": "sim time after which the run ends; 0 = run until stopped"})
    mode: str = field(default="lockstep", metadata={
        "choices": ("lockstep", "realtime"), "unit": "",
        "description": "lockstep: wait for the torque answering each state; realtime: step on a wall timer",
        "read_only": True})
    lockstep_timeout: float = field(default=1.0, metadata={
        "range": (1e-3, 60.0), "unit": "s",
        "description": "lockstep: wall time to wait for the torque of a step before a counted miss"})
    command_timeout: float = field(default=0.01, metadata={
        "range": (1e-3, 60.0), "unit": "s",
        "description": "realtime: wall time without a fresh torque command that engages the protective "
                       "stop (default 10 ms, five 2 ms periods)"})
    force_reflex: float = field(default=REFLEX_RATIO * 50.0, metadata={
        "range": (0.1, 1e5), "unit": "N",
        "description": "true contact force that engages the protective stop, checked every physics substep "
                       "(default 1.2 x the controller's default f_max 50 N; vuf run sets 1.2 x the run's f_max)"})
    speed_reflex: bool = field(default=True, metadata={
        "unit": "", "description": "a joint faster than its velocity limit engages the protective stop (off only "
                                   "to study a loop beyond the arm's limits)"})
    brake_time_constant: float = field(default=0.001, metadata={
        "range": (1e-5, 1.0), "unit": "s",
        "description": "protective stop: joint velocities decay as exp(-t/this) (damping M/this, gravity "
                       "held); <= 7/8 of dt bounds the force overshoot to one period's gain"})
    wait_for_matches: Tuple[str, ...] = field(default=("/joint_torque_cmd=1",), metadata={
        "unit": "", "read_only": True,
        "description": "do not start before these endpoints are matched: '/topic=n' means our publisher of "
                       "/topic has n subscribers (our subscription: n publishers)"})
    initial_positions: Tuple[float, ...] = field(default=DEFAULT_INITIAL_POSITIONS, metadata={
        "range": (-2.0 * math.pi * 1.5, 2.0 * math.pi * 1.5), "unit": "rad",
        "description": "joint angles at t = 0 (default: the start pose for x_e = 0.4 m)", "read_only": True})

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        validate_fields(self)
        if len(self.initial_positions) != len(JOINT_NAMES):
            raise ValueError(f"SimParams: initial_positions has {len(self.initial_positions)} values: "
                             f"expected {len(JOINT_NAMES)}")


@dataclass(frozen=True)
class TorqueCheck:
    ok: bool
    tau: np.ndarray
    reason: str


def check_torque(names: Sequence[str], effort: Sequence[float]) -> TorqueCheck:
    """A torque command is accepted only with our joint names in order, six finite values."""
    zeros = np.zeros(len(JOINT_NAMES))
    if list(names) != list(JOINT_NAMES):
        return TorqueCheck(False, zeros, f"joint names {list(names)} != expected {list(JOINT_NAMES)}")
    if len(effort) != len(JOINT_NAMES):
        return TorqueCheck(False, zeros, f"effort has {len(effort)} values: expected {len(JOINT_NAMES)}")
    tau = np.array(effort, dtype=float)
    if not np.all(np.isfinite(tau)):
        return TorqueCheck(False, zeros, f"non-finite torque {tau.tolist()}")
    return TorqueCheck(True, tau, "")


class ArmSimulation:
    """The plant stepped once per control period, with the counts the diagnostics report."""

    def __init__(self, plant_params: PlantParams, sim_params: SimParams, plant: Optional[Plant] = None) -> None:
        self.plant = plant or Plant(arm_by_name(plant_params.arm))
        if self.plant.arm.name != plant_params.arm:
            raise ValueError(f"ArmSimulation: the plant is the {self.plant.arm.name} arm, plant.arm = "
                             f"{plant_params.arm!r}")
        self.plant_params = plant_params
        self.sim_params = sim_params
        self.period_ns = int(round(sim_params.dt * 1e9))
        self.k = 0
        self.state: PlantState = self.plant.initial_state(np.array(sim_params.initial_positions), plant_params)
        self.output: PlantOutput = self.plant.observe(self.state, plant_params)
        self.last_tau = np.zeros(len(JOINT_NAMES))
        self.misses = 0
        self.refused = 0
        self.last_refusal = ""
        self.stop = ProtectiveStop()
        self._speed_limits = tuple(self.plant.arm.velocity_limits.tolist())

    @property
    def t_ns(self) -> int:
        return self.k * self.period_ns

    @property
    def finished(self) -> bool:
        duration = self.sim_params.duration
        return duration > 0.0 and self.k >= int(round(duration * 1e9)) // self.period_ns

    @property
    def guard(self) -> StopGuard:
        sp = self.sim_params
        speeds = self._speed_limits if sp.speed_reflex else (math.inf,) * len(self._speed_limits)
        return StopGuard(self.stop.engaged, sp.force_reflex, speeds, sp.brake_time_constant)

    def advance(self, tau: Optional[np.ndarray], hold: bool = True, brake: bool = False) -> PlantOutput:
        """Integrate one period with `tau`; None = the command did not come (a counted miss,
        the last good torque is held). hold=False: use `tau` for this step only (a refusal).
        While the protective stop is engaged (or `brake`: real time before the first command)
        the command is ignored and the arm braked; a reflex that trips during the step engages
        the stop (`stop.count` tells the caller)."""
        if tau is None:
            self.misses += 1
            tau = self.last_tau
        elif hold:
            self.last_tau = tau
        guard = self.guard
        if brake and not guard.braked:
            guard = replace(guard, braked=True)
        state, output = self.plant.step(self.state, tau, self.plant_params, self.sim_params.dt, guard)
        self.adopt(state, output)
        return self.output

    def adopt(self, state: PlantState, output: PlantOutput, steps: int = 1, tau: Optional[np.ndarray] = None) -> None:
        """The state and output after `steps` periods stepped with the plant (`advance`'s, or the
        core backend's compiled steps', each with its command held; `tau` the last one); a reflex
        tripped in the last engages the stop."""
        if tau is not None:
            self.last_tau = tau
        self.state, self.output = state, output
        self.k += steps
        if output.stop_reason:
            self.engage(output.stop_reason)

    def engage(self, reason: str) -> bool:
        """Engage the protective stop at the present sim time; True if it was not engaged."""
        before = self.stop
        self.stop = stops.engage(before, reason, self.state.t)
        return self.stop is not before

    def reset_stop(self) -> tuple:
        """~/reset: (success, message); see `protective_stop.reset`."""
        self.stop, ok, message = stops.reset(self.stop, self.output.f, self.output.qd.tolist(), self.guard)
        if ok:  # a miss right after the reset holds what the brake held (gravity), not a pre-stop torque
            self.last_tau = self.plant.dynamics.gravity(self.output.q)
        return ok, message

    def refuse(self, reason: str) -> np.ndarray:
        """A bad command: zero torque for this step, counted and remembered for diagnostics."""
        self.refused += 1
        self.last_refusal = reason
        return np.zeros(len(JOINT_NAMES))
