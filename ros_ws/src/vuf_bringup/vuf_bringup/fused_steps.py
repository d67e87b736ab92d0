"""Stretches of the core backend's steps in one compiled call (core_kernel.run_steps), and the
hand-back to the stage objects after each.

run_core alternates: a stretch of ordinary steps here, then one step through the objects
(`ArmSimulation`, `ImpedanceStage`, `InnerLoop`): the step a stretch stopped before (an event
the objects must decide), a diagnostics step, or the first of the next batch. A stretch starts
only in the state where the objects would make no decision of their own over its steps (no
fault latched, no retract, not stale, not zeroing, not holding, no protective stop; a noisy
sensor's draws are made for the whole stretch at once and its generators set back to where the
steps it ran leave them); it ends before any step that is
not ordinary (core_kernel says which) and hands the objects exactly the state their own steps
would have left (tests/vuf_bringup/test_fused_steps.py: the bags equal message for message,
bytes and log times, faults, trips, zeroing, noisy sensors and a stiffness sweep included).
"""
from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from vuf_arm_sim import plant_kernels as pk
from vuf_arm_sim import sensor as ft_sensor
from vuf_arm_sim.simulation import ArmSimulation
from vuf_controller import controller_kernel as ck
from vuf_controller import inner_kernel
from vuf_controller import strategies
from vuf_controller.ft_compensation import FtOutput
from vuf_controller.inner_loop import InnerLoop, InnerLoopParams, InnerLoopState
from vuf_controller.outer_loop import STEP_VALUE_NAMES, ImpedanceStage
from vuf_controller.reference import reference_pose
from vuf_msgs_py import messages, quaternion
from vuf_msgs_py.state_layout import IMPEDANCE_STATE_LABELS, STRATEGY_IDS

from . import core_kernel as K
from .step_batch import StepBatch


_NO_DRAWS = np.zeros((0, 9))  # the ideal sensor draws nothing


class FusedSteps:
    """Runs `stretch`es of the three stages' steps for run_core."""

    def __init__(self, sim: ArmSimulation, stage: ImpedanceStage, inner: InnerLoop, inner_params: InnerLoopParams,
                 steps: StepBatch, diag_every: int,
                 on_trip: Callable[[ArmSimulation], None]) -> None:
        if len(STEP_VALUE_NAMES) != K.N_VALUES:
            raise ValueError(f"FusedSteps: ImpedanceStage labels {len(STEP_VALUE_NAMES)} values, core_kernel "
                             f"builds {K.N_VALUES}")
        if steps.width != K.ROW_WIDTH:
            raise ValueError(f"FusedSteps: the batch's rows have {steps.width} columns, core_kernel writes "
                             f"{K.ROW_WIDTH}")
        self.sim, self.stage, self.inner, self.inner_params = sim, stage, inner, inner_params
        self.steps, self.diag_every, self.on_trip = steps, int(diag_every), on_trip
        duration = sim.sim_params.duration  # <= 0: no end (ArmSimulation.finished)
        self.total = int(round(duration * 1e9)) // sim.period_ns if duration > 0.0 else sys.maxsize
        self.perm = np.array([STEP_VALUE_NAMES.index(label) for label in IMPEDANCE_STATE_LABELS], dtype=np.int64)
        ids = np.zeros(max(STRATEGY_IDS.values()) + 1, dtype=np.bool_)
        ids[list(STRATEGY_IDS.values())] = True
        self.known_ids = ids
        r = inner_params.reference
        self.ref = np.array([r.x_start, r.y_start, r.z_start, r.speed, r.length, r.t_end], dtype=float)
        self.R_ref = reference_pose(0.0, r)[1]
        self.quat_ref = np.array(quaternion.from_matrix(self.R_ref))
        self.stretches = 0  # how many ran, and the steps they took
        self.fused = 0

    def ready(self, inner_state: InnerLoopState) -> bool:
        """Whether the objects would decide nothing of their own over ordinary steps from here."""
        sim, stage, guard = self.sim, self.stage, self.stage.guard
        return (not sim.stop.engaged and sim.state.sensor is not None and not guard.fault
                and guard.retract is None and not guard.stale and not stage.ft_state.pending
                and inner_state.q_hold is None)

    def stretch(self, inner_state: InnerLoopState) -> InnerLoopState:
        """Run the ordinary steps from sim.k up to (not including) the next diagnostics step, the
        batch's end or the run's end; hand the state back; the new inner-loop state."""
        sim, stage, k0 = self.sim, self.stage, self.sim.k
        m = min(self.total - k0, len(self.steps.free_rows()), -k0 % self.diag_every)
        if m <= 0 or not self.ready(inner_state):
            return inner_state
        guard = sim.guard
        pK, pwork, known, cur0 = self._plant_inputs(guard)
        sensed, filtered0, draws, rewind = self._sensor_inputs(cur0, m)
        outs, bufs = np.empty((m, pk.O_SIZE)), np.empty((m, ck.NBUF))
        ivecs, frames, g = np.empty((m, inner_kernel.N_STATE)), np.empty((5, 6)), self._carried()
        rows = self.steps.free_rows()
        count, why = K.run_steps(m, k0, sim.period_ns, sim.sim_params.dt, pK, pwork, known, cur0, sensed, filtered0,
                                 draws, outs, self._controller_constants(), stage.ft_state.bias, stage.ft_params.com,
                                 self.known_ids, strategies.state_buffer(stage.state), bufs,
                                 strategies.prepared_table(stage.params), self.perm, self.ref,
                                 self.inner.prepared(self.inner_params, self.R_ref), InnerLoop.state_vector(inner_state),
                                 ivecs, self.quat_ref, rows, frames, g)
        if rewind is not None and count < m:  # the generators go back to where the steps it ran leave them
            sensor = sim.state.sensor
            sensor.rng.bit_generator.state, sensor.drift_rng.bit_generator.state = rewind
            ft_sensor.draws(sensor, sim.plant_params.sensor, count)
        if count == 0:
            return inner_state
        self.stretches, self.fused = self.stretches + 1, self.fused + count
        command = rows[count - 1, K.ROW_TAU:K.ROW_TAU + 6].copy()  # as arm_sim decodes it: its own float64 copy
        stamps = [(k0 + i) * sim.period_ns for i in range(count)]
        self.steps.commit(stamps[:-1] if why == K.TRIPPED else stamps)
        self._hand_back(g.tolist(), outs[count - 1], bufs, count, frames, stamps[-1], guard, command, not sensed)
        if why == K.TRIPPED:
            self.steps.commit(stamps[-1:])
        return InnerLoop.adopt(inner_state, ivecs[count - 1])

    def _controller_constants(self) -> np.ndarray:
        stage = self.stage
        sp, params, ftp = stage.safety_params, stage.params, stage.ft_params
        c = np.zeros(K.C_SIZE)
        c[K.C_F_PLAUSIBLE], c[K.C_F_MAX], c[K.C_F_RATE_MAX] = sp.f_plausible, sp.f_max, sp.f_rate_max
        c[K.C_X_LIMIT], c[K.C_F_R], c[K.C_TOOL_POSE] = params.delta_x_limit, params.f_r, ftp.tool_pose
        c[K.C_MG], c[K.C_ZEROINGS] = ftp.tool_mass * ftp.gravity, stage.ft_state.zeroings
        c[K.C_DEFAULT_SID], c[K.C_DROPPED] = STRATEGY_IDS[params.strategy], stage.guard.dropped
        return c

    def _plant_inputs(self, guard):
        """plant_step's constants and workspace, and the present output in its O_* slots."""
        sim = self.sim
        state, out, plant = sim.state, sim.output, sim.plant
        pwork, known = plant.workspace(state.q)
        cur0 = np.zeros(pk.O_SIZE)
        cur0[pk.O_Q:pk.O_Q + 6], cur0[pk.O_QD:pk.O_QD + 6] = state.q, state.qd
        cur0[pk.O_WRENCH:pk.O_WRENCH + 6], cur0[pk.O_TRUE:pk.O_TRUE + 6] = out.wrench, out.wrench_true
        cur0[pk.O_P:pk.O_P + 3], cur0[pk.O_R:pk.O_R + 9] = out.tool_position, out.tool_rotation.ravel()
        cur0[pk.O_TAU:pk.O_TAU + 6] = out.tau
        return plant.constants(sim.plant_params, guard), pwork, known, cur0

    def _sensor_inputs(self, cur0: np.ndarray, m: int):
        """(sensed, filter has a state, the stretch's draws, the generators' states before them):
        a real sensor's memory goes into cur0 (Plant.step's O_SENSOR_IN from it)."""
        sensor, params = self.sim.state.sensor, self.sim.plant_params.sensor
        if params.ideal:
            return False, False, _NO_DRAWS, None
        filtered0 = sensor.filtered is not None
        if filtered0:
            cur0[pk.O_FILTERED:pk.O_FILTERED + 6] = sensor.filtered
        cur0[pk.O_DRIFT:pk.O_DRIFT + 6] = sensor.drift
        rewind = (sensor.rng.bit_generator.state, sensor.drift_rng.bit_generator.state)
        return True, filtered0, ft_sensor.draws(sensor, params, m), rewind

    def _carried(self) -> np.ndarray:
        """The G_* scalars at the stretch's start."""
        sim, guard = self.sim, self.stage.guard
        g = np.zeros(K.G_SIZE)
        g[K.G_T], g[K.G_X_E], g[K.G_STATE_ROW] = sim.state.t, sim.output.x_e, -1.0
        if guard.t_good is not None:
            g[K.G_T_GOOD], g[K.G_HAS_T_GOOD], g[K.G_F_HELD] = guard.t_good, 1.0, guard.f_held
        return g

    def _hand_back(self, v, last_out, bufs, count, frames, t_ns, guard, command, ideal) -> None:
        """The objects, as their own steps would have left them after the stretch's `count`
        steps (v: the G_* scalars as Python numbers, as the kernels return them)."""
        sim, stage = self.sim, self.stage
        new_state, new_out = sim.plant.stepped(
            v[K.G_T], sim.state.sensor, ideal, last_out, int(v[K.G_N]), bool(v[K.G_VALID]), int(v[K.G_TRIP]),
            v[K.G_TRIP_F], bool(v[K.G_BRAKED]), v[K.G_F_TRUE], v[K.G_X_E], bool(v[K.G_INSIDE]), guard)
        row = int(v[K.G_STATE_ROW])
        c_state = stage.state if row < 0 else strategies.stepped(stage.state, bufs[row], False)[0]
        c_out = strategies.stepped(stage.state, bufs[count - 1], True)[1]
        stage.adopt(messages.seconds(t_ns), v[K.G_F], v[K.G_F_MEASURED],
                    FtOutput(frames[2].copy(), frames[3].copy(), frames[4].copy(), False, ""), c_state, c_out)
        stops = sim.stop.count
        sim.adopt(new_state, new_out, count, command)
        if sim.stop.count != stops:  # a trip in the last step: reported at once, as the node does
            self.on_trip(sim)
