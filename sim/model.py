"""The equations of motion, Eqs. (2)-(5) of the paper, as a linear time-varying system.

State (SI): the aeroballistic pitch and yaw angles r2, r3 (rad), their rates (rad/s),
then optional elastic modal coordinates and their rates (the hook for Eq. 6). With
I = Iyy = Izz (the model keeps them apart) and p = r1' the roll rate:

    Iyy r2'' + Ixx p r3' = M2 = -k(t) r2 - c(t) r2' + sum of perturbing M2
    Izz r3'' - Ixx p r2' = M3 = -k(t) r3 - c(t) r3' + sum of perturbing M3

k(t) = -57.3 f1(t) (restoring stiffness, N m/rad), c(t) = f2(t) = jet + aerodynamic
damping (N m s/rad). The roll rate is an input (the paper has no roll equation), so
the roll angle r1 is its integral and every term is linear in the state: the model is
x' = A(t) x + b(t), which the integrators in `sim.integrate` exploit.
"""

from __future__ import annotations

from collections.abc import Generator, Iterable
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.elastic import modal_coupling
from sim.layout import Layout
from sim.moments import (
    BodyFixedMoment,
    CentrifugalMoment,
    Coefficients,
    FixedMoment,
    MomentTerm,
    RollDirections,
    ThrustMisalignmentMoment,
    VibratoryMoment,
)
from sim.phases import run_phases
from sim.profiles import Profile, compiled_tables
from sim.scenario import Scenario
from sim.units import N_M_PER_LBF_FT
from sim.vehicle import Vehicle

Array = NDArray[np.float64]




class ElasticCoupling(Protocol):
    """Hook for the elastic modal equations (6): adds modal states and their coupling.

    `n_modes` modal coordinates are appended to the state (then their rates). The
    coupling adds its terms in place to A (n, d, d) and b (n, d) on the times of `c`:
    the modal equations themselves and their effect on the rigid rows (the elastic
    part of f1 through Eq. 5).
    """

    @property
    def n_modes(self) -> int:
        """How many modal coordinates the coupling appends (read-only)."""
        ...

    def contribute(self, c: Coefficients, A: Array, b: Array, layout: Layout) -> None: ...

    def station_motion(self, x: Array, xdot: Array, layout: Layout) -> dict[str, Array]:
        """Observation's elastic_* fields from states and their derivatives (n, d)."""
        ...


@dataclass(frozen=True)
class Observation:
    """What the model yields at each time: arrays of shape (n,), or numpy scalars for one sample.

    Angles in rad, rates in rad/s, angular accelerations in rad/s^2. Body rates are in
    the rolling body frame (x forward along the axis). Specific force (what an
    accelerometer at the mass center senses: gravity excluded) is in m/s^2 in the
    aeroballistic frame (x along the axis, y and z the non-rolling axes). The elastic_*
    fields are what bending adds at the instrument stations (gyro: local pitch and yaw
    rate; accelerometer: lateral acceleration), aeroballistic frame; zero when rigid.
    """

    t_s: Array
    pitch_rad: Array
    yaw_rad: Array
    pitch_rate_rad_s: Array
    yaw_rate_rad_s: Array
    pitch_accel_rad_s2: Array
    yaw_accel_rad_s2: Array
    roll_rate_rad_s: Array
    roll_accel_rad_s2: Array
    roll_angle_rad: Array
    total_angle_deg: Array
    body_rate_x_rad_s: Array
    body_rate_y_rad_s: Array
    body_rate_z_rad_s: Array
    specific_force_x_m_s2: Array
    specific_force_y_m_s2: Array
    specific_force_z_m_s2: Array
    stiffness_n_m_rad: Array
    damping_n_m_s_rad: Array
    elastic_pitch_rate_rad_s: Array
    elastic_yaw_rate_rad_s: Array
    elastic_accel_y_m_s2: Array
    elastic_accel_z_m_s2: Array

    @staticmethod
    def names() -> tuple[str, ...]:
        """Field names in output order (they carry their units)."""
        return _OBSERVATION_NAMES

    @classmethod
    def of_values(cls, values: Iterable[object]) -> Observation:
        """An Observation of `values`, in `names()` order: what `Observation(*values)`
        gives, without the frozen dataclass's per-field `object.__setattr__` (1 us instead
        of 2.5 for one sample: the real-time path builds one per sample)."""
        obs = object.__new__(cls)
        obs.__dict__.update(zip(_OBSERVATION_NAMES, values, strict=True))
        return obs

    def take(self, i: int) -> Observation:
        """The i-th sample as an Observation of numpy scalars."""
        # Positional, from the cached names: the real-time path calls this per sample.
        return Observation.of_values([getattr(self, n)[i] for n in _OBSERVATION_NAMES])

    def columns(self) -> dict[str, Array]:
        """Field name -> array, in output order."""
        return {n: np.asarray(getattr(self, n)) for n in self.names()}


_OBSERVATION_NAMES = tuple(f.name for f in fields(Observation))


@dataclass(frozen=True)
class AffineMatrices:
    """Augmented matrices X(t) = constant + sum_k values[k] basis[k] on n times.

    constant (d+1, d+1) and basis (K, d+1, d+1) are fixed matrices (SI units of the
    entries they scale), values (K, n) the scalar functions of time (tables
    interpolated) that scale them: the model's few time-varying coefficients, where
    most of the dense matrices are constant or zero.
    """

    constant: Array
    basis: Array
    values: Array

    def dense(self) -> Array:
        """The matrices (n, d+1, d+1) (for checks; the batch path never forms them)."""
        return self.constant + np.einsum("kn,kij->nij", self.values, self.basis)


@dataclass(frozen=True)
class AttitudeModel:
    """The assembled model of one vehicle in one scenario.

    Build with `build_model`. `matrices(t)` gives A(t), b(t) on an array of times;
    `observe(t, x)` turns states into named quantities.
    """

    vehicle: Vehicle
    scenario: Scenario
    roll_rate: Profile
    terms: tuple[MomentTerm, ...]
    elastic: ElasticCoupling | None
    layout: Layout

    def coefficients(self, t_s: ArrayLike, *, compiled: bool = False) -> Coefficients:
        """Coefficients of Eqs. (3)-(5) on the times `t_s` (s). `compiled`: the profiles
        evaluated by numba (Profile.compiled: the same numbers bit for bit, faster on the
        structured route's long tables; the numpy evaluation where numba is absent)."""
        return run_phases(self.coefficient_phases(t_s, compiled=compiled))

    def coefficient_phases(self, t_s: ArrayLike, *, compiled: bool = False,
                           ) -> Generator[None, None, Coefficients]:
        """`coefficients` in two phases (sim.phases: the real-time chunk's tables, whose
        cost is mostly the profiles' per-call overhead): the moments' tables and the roll
        rate, then the roll angle, thrust and q(t) / q(0). The same calls."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        v, s = self.vehicle, self.scenario
        if compiled:  # every table in one compiled pass over the times (the same numbers)
            jet_unscaled, restoring, aero, roll_rate, roll_integral, thrust = compiled_tables(
                t, ((v.jet_damping_n_m_s_rad, False), (v.restoring_n_m_rad, False),
                    (v.aero_damping_n_m_s_rad, False), (self.roll_rate, False),
                    (self.roll_rate, True), (v.thrust_n, False)))
        else:
            jet_unscaled = v.jet_damping_n_m_s_rad(t)
            restoring = v.restoring_n_m_rad(t)  # once: the stiffness and q(t) / q(0)
            aero = v.aero_damping_n_m_s_rad(t)
            roll_rate = self.roll_rate(t)
        jet = s.damping_scale * jet_unscaled
        damping = s.damping_scale * aero + jet
        yield
        if not compiled:
            roll_integral, thrust = self.roll_rate.integral(t), v.thrust_n(t)
        return Coefficients(
            t_s=t,
            stiffness_n_m_rad=s.restoring_scale * restoring,
            damping_n_m_s_rad=damping,
            jet_damping_n_m_s_rad=jet,
            roll_rate_rad_s=roll_rate,
            roll_angle_rad=s.roll_angle_rad + roll_integral,
            thrust_n=thrust,
            dynamic_pressure_ratio=dynamic_pressure_ratio(v, t, restoring),
            unscaled_restoring_n_m_rad=restoring,
        )

    def matrices(self, t_s: ArrayLike) -> tuple[Array, Array]:
        """A (n, d, d) and b (n, d) of x' = A x + b at the times `t_s`."""
        X = self.augmented_matrices(t_s)
        d = self.layout.dim
        return X[:, :d, :d], X[:, :d, d]

    def augmented_matrices(self, t_s: ArrayLike, *,
                           coefficients: Coefficients | None = None) -> Array:
        """[[A, b], [0, 0]] (n, d+1, d+1): the system on the augmented state (x, 1);
        `coefficients` (this model's on `t_s`) may be handed in by a caller that has them
        (the real-time chunk computes them in a phase of their own)."""
        return self._assemble(self.coefficients(t_s) if coefficients is None else coefficients)

    def _rigid_scalars(self, c: Coefficients, directions: RollDirections | None = None,
                       ) -> tuple[Array, Array, Array, Array, Array]:
        """Pitch and yaw stiffness (N m/rad), moments M2, M3 (N m) and the gyroscopic
        Ixx p (kg m^2/s) on the times of `c`: what the rigid rows are made of.
        `directions`: a `RollDirections` of `c` shared with the elastic coupling."""
        n = c.t_s.size
        k2 = -c.stiffness_n_m_rad
        k3 = -c.stiffness_n_m_rad
        m2 = np.zeros(n)
        m3 = np.zeros(n)
        for term in self.terms:
            extra = term.stiffness(c)
            if extra is not None:
                k2 = k2 + extra[0]
                k3 = k3 + extra[1]
            mm2, mm3 = term.moment(c) if directions is None else term.moment(c, directions)
            m2 = m2 + mm2
            m3 = m3 + mm3
        return k2, k3, m2, m3, self.vehicle.ixx_kg_m2 * c.roll_rate_rad_s

    def _assemble(self, c: Coefficients) -> Array:
        lay, v = self.layout, self.vehicle
        n, d = c.t_s.size, lay.dim
        X = np.zeros((n, d + 1, d + 1))
        A = X[:, :d, :d]  # views: filling them fills X
        b = X[:, :d, d]
        i2, i3, w2, w3 = lay.pitch, lay.yaw, lay.pitch_rate, lay.yaw_rate
        k2, k3, m2, m3, gyro = self._rigid_scalars(c)
        A[:, i2, w2] = 1.0
        A[:, i3, w3] = 1.0
        A[:, w2, i2] = k2 / v.iyy_kg_m2
        A[:, w2, w2] = -c.damping_n_m_s_rad / v.iyy_kg_m2
        A[:, w2, w3] = -gyro / v.iyy_kg_m2
        A[:, w3, i3] = k3 / v.izz_kg_m2
        A[:, w3, w3] = -c.damping_n_m_s_rad / v.izz_kg_m2
        A[:, w3, w2] = gyro / v.izz_kg_m2
        b[:, w2] = m2 / v.iyy_kg_m2
        b[:, w3] = m3 / v.izz_kg_m2
        if self.elastic is not None:
            self.elastic.contribute(c, A, b, lay)
        return X

    def affine_matrices(self, c: Coefficients) -> AffineMatrices | None:
        """The augmented matrices on the times of `c` as a constant matrix plus a few
        scalar functions of time times constant matrices (`AffineMatrices`): the same
        entries as `augmented_matrices` up to rounding, without forming n dense ones.
        None when the elastic coupling has no such form (no `affine_parts`)."""
        lay, v = self.layout, self.vehicle
        d = lay.dim
        constant = np.zeros((d + 1, d + 1))
        i2, i3, w2, w3 = lay.pitch, lay.yaw, lay.pitch_rate, lay.yaw_rate
        directions = RollDirections(c)  # the trigonometry once for the moments and modes
        k2, k3, m2, m3, gyro = self._rigid_scalars(c, directions)
        constant[i2, w2] = 1.0
        constant[i3, w3] = 1.0
        # One entry each, with the values _assemble writes there (so the same numbers):
        # (entry, numerator, negated, denominator).
        rigid = (((w2, i2), k2, False, v.iyy_kg_m2),
                 ((w2, w2), c.damping_n_m_s_rad, True, v.iyy_kg_m2),
                 ((w2, w3), gyro, True, v.iyy_kg_m2), ((w3, i3), k3, False, v.izz_kg_m2),
                 ((w3, w3), c.damping_n_m_s_rad, True, v.izz_kg_m2),
                 ((w3, w2), gyro, False, v.izz_kg_m2), ((w2, d), m2, False, v.iyy_kg_m2),
                 ((w3, d), m3, False, v.izz_kg_m2))
        elastic_functions: list[tuple[Array, Array]] = []
        if self.elastic is not None:
            parts = getattr(self.elastic, "affine_parts", None)
            if parts is None:
                return None
            elastic_constant, elastic_functions = parts(c, lay, directions)
            constant += elastic_constant
        # The functions straight into the rows of one array (no temporaries to stack:
        # the structured route's arrays are tens of thousands of times long).
        values = np.empty((len(rigid) + len(elastic_functions), c.t_s.size))
        basis = np.zeros((values.shape[0], d + 1, d + 1))
        for k, ((row, col), numerator, negated, denominator) in enumerate(rigid):
            out = values[k]
            if negated:  # -x / I as _assemble has it: the negation first
                np.negative(numerator, out=out)
                np.divide(out, denominator, out=out)
            else:
                np.divide(numerator, denominator, out=out)
            basis[k, row, col] = 1.0
        for k, (f, B) in enumerate(elastic_functions, start=len(rigid)):
            values[k] = f
            basis[k] = B
        kept = np.flatnonzero(np.any(values, axis=1))  # terms absent here: dropped
        if kept.size < values.shape[0]:
            for j, k in enumerate(kept.tolist()):  # moved up in place: the rows stay contiguous
                if j != k:
                    values[j] = values[k]
                    basis[j] = basis[k]
            values, basis = values[: kept.size], basis[: kept.size]
        return AffineMatrices(constant, basis, values)

    def derivative(self, t_s: float, x: ArrayLike) -> Array:
        """x' at one time: the right-hand side for general-purpose ODE solvers."""
        A, b = self.matrices(np.array([t_s]))
        return A[0] @ np.asarray(x, dtype=float) + b[0]

    def initial_state(self, *, coefficients: Coefficients | None = None) -> Array:
        """The scenario's initial state.

        Modal coordinates start at rest, or (``initial = "static"`` on the elastic model)
        in static equilibrium under the loads at t = 0 with the initial angles: the rows
        q'' = 0 of x' = A x + b solved for q (then scaled by the model's initial_scale).
        `coefficients`: this model's at the one time t = 0, when the caller has them
        (the structured route's tables start there), instead of evaluated here.
        """
        x = np.zeros(self.layout.dim)
        s, lay = self.scenario, self.layout
        x[lay.pitch] = s.pitch_rad
        x[lay.yaw] = s.yaw_rad
        x[lay.pitch_rate] = s.pitch_rate_rad_s
        x[lay.yaw_rate] = s.yaw_rate_rad_s
        el = self.elastic
        if el is not None and getattr(el, "initial", "rest") == "static":
            if coefficients is None:
                A, b = self.matrices(np.array([0.0]))
            else:
                X = self._assemble(coefficients)
                A, b = X[:, : lay.dim, : lay.dim], X[:, : lay.dim, lay.dim]
            rows = np.arange(lay.modal_rate.start, lay.modal_rate.stop)
            cols = np.arange(lay.modal.start, lay.modal.stop)
            rhs = -(A[0][rows] @ x + b[0][rows])
            x[lay.modal] = np.linalg.solve(A[0][np.ix_(rows, cols)], rhs) * getattr(
                el, "initial_scale", 1.0)
        return x

    def observe(self, t_s: ArrayLike, states: ArrayLike, *,
                coefficients: Coefficients | None = None,
                derivatives: Array | None = None) -> Observation:
        """Named quantities from states (shape (n, d)) at times `t_s` (shape (n,)).

        `coefficients` (this model's on `t_s`) and `derivatives` (x' of the states,
        (n, d)) may be handed in by a caller that has them (the structured batch path),
        instead of computed here from the dense matrices."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        x = np.atleast_2d(np.asarray(states, dtype=float))
        c = self.coefficients(t) if coefficients is None else coefficients
        if derivatives is None:
            X = self._assemble(c)
            d = self.layout.dim
            xdot = np.einsum("nij,nj->ni", X[:, :d, :d], x) + X[:, :d, d]
        else:
            xdot = np.atleast_2d(np.asarray(derivatives, dtype=float))
        lay, v = self.layout, self.vehicle
        r2, r3 = x[:, lay.pitch], x[:, lay.yaw]
        w2, w3 = x[:, lay.pitch_rate], x[:, lay.yaw_rate]
        phi = c.roll_angle_rad
        cp, sp = np.cos(phi), np.sin(phi)
        # Eq. (2) at the mass center. The normal force is the restoring moment's force
        # at the centre of pressure, a static margin aft; the jet-damping force is the
        # jet-damping moment's force at the nozzle. Unscaled stiffness: the scales are
        # uncertainty on the moment coefficients, not on the force.
        # restoring_scale = 0 is the vacuum: no air, so no aerodynamic force either.
        k0 = c.unscaled_restoring_n_m_rad * (0.0 if self.scenario.restoring_scale == 0 else 1.0)
        normal = k0 / v.static_margin_m
        jet_force = c.jet_damping_n_m_s_rad / v.nozzle_arm_m
        q_area = k0 / (v.normal_force_slope_per_rad * v.static_margin_m)
        drag = v.axial_force_coefficient * q_area
        n = t.size
        if self.elastic is not None:
            el = self.elastic.station_motion(x, xdot, lay)
        else:
            el = dict.fromkeys(("elastic_pitch_rate_rad_s", "elastic_yaw_rate_rad_s",
                                "elastic_accel_y_m_s2", "elastic_accel_z_m_s2"), np.zeros(n))
        return Observation(
            t_s=t,
            pitch_rad=r2,
            yaw_rad=r3,
            pitch_rate_rad_s=w2,
            yaw_rate_rad_s=w3,
            pitch_accel_rad_s2=xdot[:, lay.pitch_rate],
            yaw_accel_rad_s2=xdot[:, lay.yaw_rate],
            roll_rate_rad_s=c.roll_rate_rad_s,
            roll_accel_rad_s2=self.roll_rate.derivative(t),
            roll_angle_rad=phi,
            total_angle_deg=np.degrees(np.hypot(r2, r3)),
            body_rate_x_rad_s=c.roll_rate_rad_s,
            body_rate_y_rad_s=w2 * cp + w3 * sp,
            body_rate_z_rad_s=-w2 * sp + w3 * cp,
            specific_force_x_m_s2=(c.thrust_n - drag) / v.mass_kg,
            specific_force_y_m_s2=(normal * r3 + jet_force * w3) / v.mass_kg,
            specific_force_z_m_s2=(-normal * r2 - jet_force * w2) / v.mass_kg,
            stiffness_n_m_rad=c.stiffness_n_m_rad,
            damping_n_m_s_rad=c.damping_n_m_s_rad,
            **el,
        )

    def retuned(self, **overrides: str | float | int | bool) -> AttitudeModel:
        """The same vehicle with scenario fields replaced (live parameter changes)."""
        return build_model(self.vehicle, self.scenario.with_overrides(overrides), self.elastic)


def resonant_roll_profile(vehicle: Vehicle, scenario: Scenario) -> Profile:
    """Roll rate equal to the pitch natural frequency, p = sqrt(k(t) / (Iyy - Ixx)) (rad/s).

    A body-fixed moment at roll rate p forces the response M / |k - (Iyy - Ixx) p^2|
    (roll-pitch resonance); holding p there is the paper's lock-in (Fig. 5b). The paper
    has no roll equation, so lock-in is prescribed, not captured.
    """
    t_end = max(scenario.duration_s, vehicle.restoring_n_m_rad.time_s[-1]) + 1.0
    t = np.linspace(0.0, t_end, int(np.ceil(t_end / 0.02)) + 1)
    k = scenario.restoring_scale * vehicle.restoring_n_m_rad(t)
    p = scenario.roll_rate_scale * np.sqrt(k / (vehicle.iyy_kg_m2 - vehicle.ixx_kg_m2))
    return Profile(tuple(t), tuple(p), "hold")


def dynamic_pressure_ratio(vehicle: Vehicle, t_s: ArrayLike,
                           restoring_n_m_rad: Array | None = None) -> Array:
    """q(t) / q(0) from the shape of the vehicle's unscaled restoring curve (the f1 proxy:
    at the nearly constant coast Mach number the restoring moment scales with q).
    `restoring_n_m_rad`: that curve on `t_s`, when the caller has it already."""
    k = vehicle.restoring_n_m_rad
    k0 = float(k(np.zeros(1))[0])
    if k0 == 0:  # no air at burnout: nothing aerodynamic at any time
        return np.zeros_like(np.asarray(t_s, dtype=float))
    kt = k(t_s) if restoring_n_m_rad is None else restoring_n_m_rad
    return np.asarray(kt / k0, dtype=float)


def roll_equation_profile(vehicle: Vehicle, scenario: Scenario) -> Profile:
    """The roll rate from the vehicle's roll equation Ixx p' = g(t) (L0 - Lp0 p), g = q/q0.

    Both moments scale with the dynamic pressure, so with G(t) = integral of g the rate is
    in closed form: p = p_ss + (p0 - p_ss) exp(-Lp0 G(t) / Ixx), p0 = the roll table's
    initial rate times roll_rate_scale, p_ss = the equilibrium times roll_rate_scale and
    roll_equilibrium_scale. Decoupled from pitch and yaw (no induced roll moment), so a
    resonance can be passed through, not held. Tabulated on a 0.01 s grid, held after.
    """
    if vehicle.roll_equilibrium_rad_s is None or vehicle.roll_damping_n_m_s_rad is None:
        from sim.errors import InputError

        raise InputError(f"{vehicle.source_file}: roll_profile 'equation' needs "
                         "roll.equilibrium_rate_rad_s and roll.damping_lb_ft_s_rad")
    t_end = max(scenario.duration_s, 1.0) + 1.0
    t = np.linspace(0.0, t_end, int(np.ceil(t_end / 0.01)) + 1)
    g = dynamic_pressure_ratio(vehicle, t)
    G = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(t))])
    p0 = scenario.roll_rate_scale * float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    pss = (scenario.roll_rate_scale * scenario.roll_equilibrium_scale
           * vehicle.roll_equilibrium_rad_s)
    p = pss + (p0 - pss) * np.exp(-vehicle.roll_damping_n_m_s_rad * G / vehicle.ixx_kg_m2)
    return Profile(tuple(t), tuple(p), "hold")


def build_model(
    vehicle: Vehicle, scenario: Scenario, elastic: ElasticCoupling | None = None
) -> AttitudeModel:
    """Assemble the model: the scenario selects the vehicle's perturbing moments and scales.

    `elastic` is ignored when the scenario is rigid.
    """
    if scenario.aero_source == "trajectory":  # f1, f2 from the trajectory (issue 14)
        from sim.flight_aero import trajectory_vehicle

        vehicle = trajectory_vehicle(vehicle, scenario)
    if scenario.roll_profile == "resonant":
        roll = resonant_roll_profile(vehicle, scenario)
    elif scenario.roll_profile == "equation":
        roll = roll_equation_profile(vehicle, scenario)
    else:
        roll = vehicle.roll_rate_rad_s.scaled(scenario.roll_rate_scale)
    terms: list[MomentTerm] = []
    if scenario.bent_payload and scenario.bent_payload_law == "centrifugal":
        terms.append(CentrifugalMoment(vehicle.bent_payload_mass_moment_kg_m2,
                                       vehicle.bent_payload_body_angle_rad))
    elif scenario.bent_payload:
        terms.append(
            BodyFixedMoment(vehicle.bent_payload_moment_n_m, vehicle.bent_payload_body_angle_rad)
        )
    if scenario.arbitrary_moment:
        terms.append(FixedMoment(vehicle.arbitrary_moment_n_m, vehicle.arbitrary_direction_rad,
                                 law=scenario.arbitrary_moment_law))
    # With the modal source the vibration comes out of the modes alone (none when rigid).
    if scenario.vibratory != "none" and scenario.vibratory_source == "printed":
        vib = vehicle.vibratory
        omega = (
            vib.omega_continuous_rad_s
            if scenario.vibratory == "continuous"
            else vib.omega_loose_joint_rad_s
        )
        terms.append(
            VibratoryMoment(
                bias=vib.bias,
                amplitude=vib.amplitude * scenario.vibratory_scale,
                omega_rad_s=omega,
                coupling=scenario.vibratory_coupling,
                frame=scenario.vibratory_frame,
                # As printed, f4 multiplies r2 in the paper's moment unit (lb-ft per rad).
                as_printed_unit_n_m_rad=N_M_PER_LBF_FT,
            )
        )
    if scenario.thrust_misalignment_rad:
        terms.append(
            ThrustMisalignmentMoment(scenario.thrust_misalignment_rad, vehicle.nozzle_arm_m)
        )
    if scenario.rigid:
        elastic = None
    elif elastic is None:
        elastic = modal_coupling(vehicle, scenario)
    layout = Layout(n_modes=elastic.n_modes if elastic is not None else 0)
    return AttitudeModel(vehicle, scenario, roll, tuple(terms), elastic, layout)
