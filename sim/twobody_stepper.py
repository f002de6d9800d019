"""The two-body joint model (sim.twobody) as the instruments see it: Observations of the body
the vehicle file puts the gyros in, for `burnout simulate` and, stepped ahead in chunks,
for the real-time loop of `burnout run`.

The instrument body's motion gives the attitude fields exactly: body rates R^T w and
their derivative R^T alpha (a strapdown gyro's truth), the axis's pitch and yaw from the
flight path (inertial x), the roll angle of the body y axis about the axis. The
non-rolling pitch and yaw rates and accelerations are defined from those so that
sim.instruments' body-frame relations (`body_angular_accel`) give back R^T alpha
exactly. The specific force, stiffness and damping come from the scenario's rigid model
at the instrument body's angles and rates (one home for the aerodynamic force: the
two-body model carries moments, not forces; an approximation for the payload, whose
own mass center moves on the joint). No elastic fields (zero): the bend is the
two-body motion itself.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from sim import twobody_kernel as kernel
from sim.lookahead import ChunkJob, ChunkResult, LookAheadBuffer, hand_out, run_phases
from sim.model import AttitudeModel, Observation, build_model
from sim.scenario import Scenario
from sim.twobody import (
    TwoBodyModel,
    TwoBodySolution,
    aerodynamic_tables,
    initial_state,
    instrument_body,
    readings,
    rotation_matrices,
    step_for,
    two_body_params,
)
from sim.vehicle import Vehicle

Array = NDArray[np.float64]


class TwoBodyObserver:
    """Observation of the instrument body from two-body states, for one vehicle and scenario."""

    def __init__(self, vehicle: Vehicle, scenario: Scenario, model: TwoBodyModel) -> None:
        self.model = model
        self.body = instrument_body(vehicle)
        payload = self.body == "payload"
        self._quat = kernel.QUAT_B if payload else kernel.QUAT_A
        self._omega = kernel.OMEGA_B if payload else kernel.OMEGA_A
        # The rigid model of the scenario: specific force and coefficients (see module doc).
        self.rigid: AttitudeModel = build_model(vehicle, replace(scenario, rigid=True))

    def observe(self, t_s: Array, states: Array) -> Observation:
        """Observation (n,) at times t_s (n,) of states (n, 14)."""
        return run_phases(self.observe_phases(t_s, states))

    def observe_phases(self, t_s: Array, states: Array) -> Generator[None, None, Observation]:
        """`observe` in phases (sim.lookahead): the instrument body's motion, the rigid
        model's coefficients (two phases), its observation; the same calls on the same
        arrays."""
        t = np.ascontiguousarray(t_s, dtype=float)
        st = np.ascontiguousarray(states, dtype=float)
        rates = kernel.derivatives(t, st, self.model.packed, self.model.tables)
        R = rotation_matrices(st[:, self._quat])
        w, alpha = st[:, self._omega], rates[:, self._omega]
        body = np.einsum("nji,nj->ni", R, w)  # R^T w
        body_accel = np.einsum("nji,nj->ni", R, alpha)  # d/dt (R^T w) = R^T alpha
        axis, ybody = R[:, :, 0], R[:, :, 1]
        pitch = -np.arcsin(np.clip(axis[:, 2], -1.0, 1.0))
        yaw = np.arctan2(axis[:, 1], axis[:, 0])
        phi = np.arctan2(ybody[:, 2], ybody[:, 1])
        c, s = np.cos(phi), np.sin(phi)
        p = body[:, 0]
        w2, w3 = body[:, 1] * c - body[:, 2] * s, body[:, 1] * s + body[:, 2] * c
        ay, az = body_accel[:, 1] - p * body[:, 2], body_accel[:, 2] + p * body[:, 1]
        lay = self.rigid.layout
        x = np.zeros((t.size, lay.dim))
        x[:, lay.pitch], x[:, lay.yaw], x[:, lay.pitch_rate], x[:, lay.yaw_rate] = (
            pitch, yaw, w2, w3)
        yield
        coefficients = yield from self.rigid.coefficient_phases(t)
        yield
        rigid = self.rigid.observe(t, x, coefficients=coefficients)
        zero = np.zeros(t.size)
        return replace(
            rigid, pitch_rad=pitch, yaw_rad=yaw, pitch_rate_rad_s=w2, yaw_rate_rad_s=w3,
            pitch_accel_rad_s2=ay * c - az * s, yaw_accel_rad_s2=ay * s + az * c,
            roll_rate_rad_s=p, roll_accel_rad_s2=body_accel[:, 0], roll_angle_rad=phi,
            total_angle_deg=np.degrees(np.arccos(np.clip(axis[:, 0], -1.0, 1.0))),
            body_rate_x_rad_s=p, body_rate_y_rad_s=body[:, 1], body_rate_z_rad_s=body[:, 2],
            elastic_pitch_rate_rad_s=zero, elastic_yaw_rate_rad_s=zero,
            elastic_accel_y_m_s2=zero, elastic_accel_z_m_s2=zero)


def two_body_setup(vehicle: Vehicle, scenario: Scenario, rate_hz: float):
    """(model, flat initial state, RK4 step s, steps per output sample) of a scenario's
    two-body run sampled at `rate_hz`: the step rule of sim.twobody.simulate_two_body."""
    params = two_body_params(vehicle, scenario)
    model = TwoBodyModel(params, aerodynamic_tables(vehicle, scenario))
    y0 = initial_state(vehicle, scenario)
    h, per = step_for(params, y0, rate_hz)
    return model, y0.flat(), h, per


def two_body_flight(vehicle: Vehicle, scenario: Scenario) -> tuple[TwoBodySolution, Observation]:
    """The scenario's two-body run at its rate over its duration: the readings (cones,
    bend, invariants) and the instrument body's Observation, sample k at k / rate_hz."""
    model, y, h, per = two_body_setup(vehicle, scenario, scenario.rate_hz)
    n = round(scenario.duration_s * scenario.rate_hz)
    states = np.empty((n + 1, kernel.STATE))
    states[0] = y
    kernel.rk4(y, h, 0, n * per, per, model.packed, model.tables, states[1:])
    t = np.asarray(np.arange(n + 1) * (1.0 / scenario.rate_hz), dtype=np.float64)  # k dt
    return readings(model, t, states), TwoBodyObserver(vehicle, scenario, model).observe(t, states)


# Samples of the kernel per phase of a chunk: some 1.5 us each (a few RK4 steps), so a
# 64-sample chunk's integration is one phase of about 0.1 ms.
KERNEL_PIECE = 64


class TwoBodyStepper(LookAheadBuffer):
    """The two-body model handed out one output sample at a time, as sim.integrate.Stepper
    does (`observe`, `advance`, `peek`, `t_s`, `index`, `close`: sim.lookahead), for
    sim.instruments's InstrumentedStepper and the run loop. Samples are integrated
    `lookahead` at a time (the compiled kernel: a few us a sample) and, with `prefetch`,
    the next chunk in phases in the run loop's slack once half the samples ahead are used
    (`work`, sim.lookahead). Sample k is the state after k * steps-per-sample RK4 steps from
    t = 0, the same arithmetic as `two_body_flight`, so the numbers equal it bit for bit.

    Live retuning is not offered: `retuned` (through `model`) raises ValueError, which the
    run loop reports as a refused parameter.
    """

    def __init__(self, vehicle: Vehicle, scenario: Scenario, dt_s: float, *,
                 lookahead: int = 64, prefetch: bool = False) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self.twobody, y0, self._h, self._per = two_body_setup(vehicle, scenario, 1.0 / dt_s)
        self.observer = TwoBodyObserver(vehicle, scenario, self.twobody)
        # _z: the flat two-body state (sim.twobody_kernel's layout) of the current sample.
        self._start_buffer(y0, lookahead=lookahead, prefetch=prefetch)
        self.model = self  # what the run loop retunes: see `retuned`

    def retuned(self, **_overrides: object) -> AttitudeModel:
        raise ValueError("the two-body joint model cannot be retuned live")

    @property
    def state(self) -> Array:
        return self._z.copy()

    def observe(self) -> Observation:
        return self.observer.observe(np.array([self.t_s]), self._z[None, :]).take(0)

    def _chunk(self, y0: Array, first: int, count: int) -> Generator[None, None, ChunkResult]:
        """Samples first+1 .. first+count from state y0 (the chunk newest first, and
        their Observation), in phases (sim.lookahead): the kernel `KERNEL_PIECE` samples
        at a time (RK4 continues from the state it leaves: the same steps as one call),
        then the observation's phases, then the hand-out's. Pure."""
        y = y0.copy()
        states = np.empty((count, kernel.STATE))
        m, per = self.twobody, self._per
        for j in range(0, count, KERNEL_PIECE):
            n = min(KERNEL_PIECE, count - j)
            kernel.rk4(y, self._h, (first + j) * per, n * per, per, m.packed, m.tables,
                       states[j:j + n])
            yield
        t = np.asarray((first + 1 + np.arange(count)) * self.dt_s, dtype=np.float64)
        obs = yield from self.observer.observe_phases(t, states)
        yield
        return (yield from hand_out(states, obs)), obs

    def _chunk_job(self) -> ChunkJob:
        return self._chunk  # nothing changes under it: no retuning

    def retune(self, model: object) -> None:
        raise ValueError("the two-body joint model cannot be retuned live")
