"""The loose payload joint as two rigid bodies: nonlinear Newton-Euler for main body and payload.

The main body A (motor section) and the payload B are rigid bodies joined at the joint
point J (the payload attachment station) by a spherical joint carrying

- a bending spring k_b (N m/rad) on the relative tilt, with an optional free-play
  dead-band (no moment while the tilt is below `free_play_rad`);
- a bending damper c_b = 2 zeta k_b / w_j, w_j the non-spinning joint frequency (so
  `joint_damping_ratio` is the mode's damping ratio; 0 is the paper's assumption 5);
- a torsion spring and damper holding the payload's roll to the main body's (the paper's
  assumption 3, infinite torsional rigidity, approximated: `torsion_factor` x k_b, 1 by
  default, which puts the torsion mode near 5x the bending one, far above the roll rate;
  stiffer only shortens the step).

Inertial frame, x along the initial flight path. No external force acts (aerodynamic
loads enter as moments on the main body), so the system mass center stays put and the
joint force is F = mu (rho_A'' - rho_B'') with mu = m_A m_B / (m_A + m_B) and rho the
vector from each body's mass center to J. Both bodies' Euler equations with F eliminated
give a 6x6 linear system for the angular accelerations each step; the gyroscopic
(omega x I omega) and centrifugal (omega x (omega x rho)) terms are kept whole, so the
spin, the bend and the cone may be large. While the air lasts the main body feels the
restoring moment k(t) (x_A x X) and the damping moment -c(t) w_transverse of the
vehicle's f1, f2 curves, and the arbitrary moment if the scenario has it.

Units SI; angles in rad. Integrated by classical fourth-order Runge-Kutta at a fixed
step, one run at a time, by the compiled kernel sim.twobody_kernel (scalar algebra; about
1.3 us a step, 0.04-0.07 s of CPU for 60 s of flight: docs/benchmarks.md); this module
holds the parameters, states, invariants and readings (numpy over the samples).
sim.twobody_stepper gives the instruments' view of it for `burnout simulate` and `run`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim import twobody_kernel as kernel
from sim.errors import InputError
from sim.scenario import Scenario
from sim.vehicle import Vehicle

Array = NDArray[np.float64]
Vec = tuple[float, float, float]


@dataclass(frozen=True)
class TwoBodyParams:
    """Mass model and joint. Inertias about each body's own mass center (kg m^2), body x
    along its axis; `main_to_joint_m` and `payload_to_joint_m` are the axial positions of
    the joint from each body's mass center (m, + forward); `payload_offset_m` the lateral
    offset of the payload mass center from its axis (the bent payload's e, body y)."""

    main_mass_kg: float
    payload_mass_kg: float
    main_transverse_kg_m2: float
    main_polar_kg_m2: float
    payload_transverse_kg_m2: float
    payload_polar_kg_m2: float
    main_to_joint_m: float
    payload_to_joint_m: float
    joint_stiffness_n_m_rad: float
    joint_damping_ratio: float = 0.0
    free_play_rad: float = 0.0
    payload_offset_m: float = 0.0
    torsion_factor: float = 1.0

    @property
    def reduced_mass_kg(self) -> float:
        return self.main_mass_kg * self.payload_mass_kg / (self.main_mass_kg + self.payload_mass_kg)

    def planar_mass_matrix(self) -> Array:
        """Mass matrix of the two tilt angles (theta_A, theta_B) in one plane, no spin."""
        mu, a, b = self.reduced_mass_kg, self.main_to_joint_m, self.payload_to_joint_m
        return np.array([[self.main_transverse_kg_m2 + mu * a * a, -mu * a * b],
                         [-mu * a * b, self.payload_transverse_kg_m2 + mu * b * b]])

    @property
    def joint_frequency_rad_s(self) -> float:
        """The non-spinning joint frequency: with K = k u u^T, u = (1, -1), the one
        non-zero eigenvalue of M^-1 K is k u^T M^-1 u (closed form)."""
        m = self.planar_mass_matrix()
        u = np.array([1.0, -1.0])
        return math.sqrt(self.joint_stiffness_n_m_rad * float(u @ np.linalg.solve(m, u)))

    @property
    def joint_damping_n_m_s_rad(self) -> float:
        """c_b = 2 zeta k_b / w_j: the joint mode's damping ratio is `joint_damping_ratio`."""
        if self.joint_damping_ratio == 0:
            return 0.0
        return 2.0 * self.joint_damping_ratio * self.joint_stiffness_n_m_rad / \
            self.joint_frequency_rad_s

    @property
    def transverse_kg_m2(self) -> float:
        """Transverse inertia of the whole vehicle, straight, about its mass center."""
        m = self.planar_mass_matrix()
        return float(m[0, 0] + m[1, 1] + 2 * m[0, 1])

    @property
    def polar_kg_m2(self) -> float:
        return self.main_polar_kg_m2 + self.payload_polar_kg_m2


# ------------------------------------------------------------------------------- the state

@dataclass(frozen=True)
class TwoBodyState:
    """Orientation quaternions (w, x, y, z; body -> inertial) and inertial-frame angular
    velocities (rad/s) of the main body (a) and the payload (b)."""

    quat_a: tuple[float, float, float, float]
    quat_b: tuple[float, float, float, float]
    omega_a_rad_s: Vec
    omega_b_rad_s: Vec

    def flat(self) -> Array:
        return np.array([*self.quat_a, *self.quat_b, *self.omega_a_rad_s, *self.omega_b_rad_s],
                        dtype=float)

    @staticmethod
    def from_flat(y: list[float] | Array) -> TwoBodyState:
        v = [float(x) for x in y]
        k = kernel
        return TwoBodyState(tuple(v[k.QUAT_A]), tuple(v[k.QUAT_B]),  # type: ignore[arg-type]
                            tuple(v[k.OMEGA_A]), tuple(v[k.OMEGA_B]))  # type: ignore[arg-type]


@dataclass(frozen=True)
class AeroTables:
    """The aerodynamic moments on the main body, tabulated from t = 0 at `rate_hz`:
    restoring stiffness (N m/rad), damping (N m s/rad), the arbitrary moment's
    dynamic-pressure ratio, and that moment's inertial y and z components at q0 (N m)."""

    stiffness_n_m_rad: Array
    damping_n_m_s_rad: Array
    pressure_ratio: Array
    arbitrary_y_n_m: float = 0.0
    arbitrary_z_n_m: float = 0.0
    rate_hz: float = 100.0


_NO_TABLES = np.zeros((3, 2))


@dataclass(frozen=True)
class TwoBodyModel:
    """The two bodies on their joint; `aero` None is the vacuum (no external moment)."""

    params: TwoBodyParams
    aero: AeroTables | None = None
    # The kernel's packed parameters and tables (sim.twobody_kernel), set once from the above.
    packed: Array = field(init=False, repr=False, compare=False)
    tables: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Packed once per model for the kernel (the damper rate needs an eigen-solve).
        p = self.params
        cb = p.joint_damping_n_m_s_rad
        k = kernel
        packed = np.zeros(k.PARAMS)
        for i, v in ((k.P_IT_A, p.main_transverse_kg_m2), (k.P_IX_A, p.main_polar_kg_m2),
                     (k.P_IT_B, p.payload_transverse_kg_m2), (k.P_IX_B, p.payload_polar_kg_m2),
                     (k.P_A, p.main_to_joint_m), (k.P_B, p.payload_to_joint_m),
                     (k.P_E, p.payload_offset_m), (k.P_MU, p.reduced_mass_kg),
                     (k.P_KB, p.joint_stiffness_n_m_rad),
                     (k.P_KT, p.torsion_factor * p.joint_stiffness_n_m_rad),
                     (k.P_CB, cb), (k.P_CT, p.torsion_factor * cb), (k.P_FREE, p.free_play_rad)):
            packed[i] = v
        tables = _NO_TABLES
        if self.aero is not None:
            a = self.aero
            packed[kernel.P_AERO] = 1.0
            packed[kernel.P_ARB_Y], packed[kernel.P_ARB_Z] = a.arbitrary_y_n_m, a.arbitrary_z_n_m
            packed[kernel.P_TABLE_HZ] = a.rate_hz
            tables = np.ascontiguousarray(np.vstack([a.stiffness_n_m_rad, a.damping_n_m_s_rad,
                                                     a.pressure_ratio]), dtype=float)
        object.__setattr__(self, "packed", packed)
        object.__setattr__(self, "tables", tables)

    def derivative(self, t_s: float, y: ArrayLike) -> Array:
        """dy/dt of a flat state (14,)."""
        out = np.empty(kernel.STATE)
        kernel.derivative(float(t_s), np.asarray(y, dtype=float), self.packed,
                          self.tables, out, kernel.workspace())
        return out

    # ---------------------------------------------------------------- invariants and readings

    def angular_momentum(self, y: ArrayLike) -> Array:
        """Total angular momentum about the system mass center, inertial frame (kg m^2/s),
        of a state (14,) -> (3,) or of states (n, 14) -> (n, 3)."""
        s = np.asarray(y, dtype=float)
        st = np.ascontiguousarray(np.atleast_2d(s))
        h = self.invariants(st, _bodies(self.params, st))[0]
        return h[0] if s.ndim == 1 else h

    def energy(self, y: ArrayLike) -> tuple[Array, Array]:
        """(mechanical energy (J): rotation, orbital and joint springs; damper power (W)),
        floats for a state (14,), arrays (n,) for states (n, 14)."""
        s = np.asarray(y, dtype=float)
        st = np.ascontiguousarray(np.atleast_2d(s))
        _, e, power = self.invariants(st, _bodies(self.params, st))
        if s.ndim == 1:
            return float(e[0]), float(power[0])  # type: ignore[return-value]
        return e, power

    def invariants(self, states: Array, bodies: tuple[Array, ...]) -> tuple[Array, Array, Array]:
        """(angular momentum (n, 3), energy (n,), damper power (n,)) of C-contiguous states
        (n, 14) and their `_bodies`: each body's I w computed once for both."""
        p = self.params
        RA, RB, wa, wb, d, dd = bodies
        iwa = _inertia_times(RA, p.main_polar_kg_m2, p.main_transverse_kg_m2, wa)
        iwb = _inertia_times(RB, p.payload_polar_kg_m2, p.payload_transverse_kg_m2, wb)
        h = iwa + iwb + p.reduced_mass_kg * np.cross(d, dd)
        spring, power = kernel.joint_readings(states, self.packed)
        kin = 0.5 * (np.einsum("ni,ni->n", wa, iwa) + np.einsum("ni,ni->n", wb, iwb)
                     + p.reduced_mass_kg * np.einsum("ni,ni->n", dd, dd))
        return h, kin + spring, power


def rotation_matrices(quats: Array) -> Array:
    """(n, 3, 3) body -> inertial rotation matrices of quaternions (n, 4) (w, x, y, z),
    normalised."""
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _inertia_times(R: Array, ix: float, it: float, w: Array) -> Array:
    """I w for I = it 1 + (ix - it) e e^T, e = R's first column (the body axis), per row."""
    e = R[:, :, 0]
    return it * w + (ix - it) * np.einsum("ni,ni->n", e, w)[:, None] * e


def _bodies(p: TwoBodyParams, states: Array):
    """Rotation matrices, angular velocities, d = rho_A - rho_B (the mass centers'
    relative position up to sign) and its rate, per row of states (n, 14)."""
    RA = rotation_matrices(states[:, kernel.QUAT_A])
    RB = rotation_matrices(states[:, kernel.QUAT_B])
    wa, wb = states[:, kernel.OMEGA_A], states[:, kernel.OMEGA_B]
    ra = p.main_to_joint_m * RA[:, :, 0]
    rb = p.payload_to_joint_m * RB[:, :, 0] - p.payload_offset_m * RB[:, :, 1]
    return RA, RB, wa, wb, ra - rb, np.cross(wa, ra) - np.cross(wb, rb)


# ------------------------------------------------------------------------ from the vehicle file

def two_body_params(vehicle: Vehicle, scenario: Scenario) -> TwoBodyParams:
    """The mass model split at the structure table's joint station.

    Masses, mass centers and each body's own transverse inertia come from the table's
    mass distribution (payload forward of the joint, main body aft). The table's total
    transverse inertia falls short of the paper's 335 slug-ft^2 (the beam model has no
    section inertia), so both bodies' own inertias are scaled by one factor that makes
    the assembled vehicle's I equal the vehicle file's: CALIBRATED to the paper's I. The
    roll inertia 1.96 slug-ft^2 is split in proportion to mass (reconstructed: same
    radius of gyration). Joint spring: the table's (1e6 lb-in/rad) times
    joint_stiffness_scale; damping ratio and free-play from the scenario.
    """
    table = vehicle.structure
    if table is None or table.joint_station_m is None or table.joint_stiffness_n_m_rad is None:
        raise InputError(f"{vehicle.source_file}: the two-body model needs a structure table "
                         "with a joint")
    j = table.joint_station_m
    x, m = table.x_m, table.mass_per_length_kg_m
    seg_m = 0.5 * (m[1:] + m[:-1]) * np.diff(x)
    seg_x = 0.5 * (x[1:] + x[:-1])
    seg_i = seg_m * np.diff(x) ** 2 / 12.0  # each element's own inertia (uniform rod)

    def body(fwd: bool) -> tuple[float, float, float]:
        sel = seg_x < j if fwd else seg_x >= j
        ms = list(seg_m[sel])
        xs = list(seg_x[sel])
        own = float(np.sum(seg_i[sel]))
        for pos, mass in table.lumped:
            if (pos < j) == fwd:
                ms.append(mass)
                xs.append(pos)
        mm, xx = np.array(ms), np.array(xs)
        tot = float(mm.sum())
        cg = float(mm @ xx / tot)
        return tot, cg, own + float(mm @ (xx - cg) ** 2)

    mb, cgb, ib = body(True)
    ma, cga, ia = body(False)
    total = ma + mb
    cg = (ma * cga + mb * cgb) / total
    parallel = ma * (cga - cg) ** 2 + mb * (cgb - cg) ** 2
    scale = max(vehicle.iyy_kg_m2 - parallel, 0.0) / (ia + ib)
    return TwoBodyParams(
        main_mass_kg=ma,
        payload_mass_kg=mb,
        main_transverse_kg_m2=ia * scale,
        main_polar_kg_m2=vehicle.ixx_kg_m2 * ma / total,
        payload_transverse_kg_m2=ib * scale,
        payload_polar_kg_m2=vehicle.ixx_kg_m2 * mb / total,
        main_to_joint_m=cga - j,
        payload_to_joint_m=cgb - j,
        joint_stiffness_n_m_rad=table.joint_stiffness_n_m_rad * scenario.joint_stiffness_scale,
        joint_damping_ratio=scenario.joint_damping_ratio,
        free_play_rad=scenario.joint_free_play_rad,
        payload_offset_m=vehicle.bent_payload_offset_m if scenario.bent_payload else 0.0,
    )


def aerodynamic_tables(vehicle: Vehicle, scenario: Scenario) -> AeroTables:
    """The vehicle's restoring and damping moments (f1, f2 scaled as the scenario says) and,
    if the scenario has it, the arbitrary moment (proportional to q), on the main body,
    tabulated at 100 Hz to 600 s (sim.twobody_kernel interpolates them linearly).

    Restoring: k(t) (x_A x X), X the flight path (inertial x), magnitude k sin(angle).
    Damping: -c(t) times the main body's transverse rate.
    """
    from sim.model import dynamic_pressure_ratio

    arb = vehicle.arbitrary_moment_n_m if scenario.arbitrary_moment else 0.0
    d = vehicle.arbitrary_direction_rad
    grid = np.arange(0.0, 600.0, 0.01)
    q_tab = (dynamic_pressure_ratio(vehicle, grid)
             if scenario.arbitrary_moment_law == "dynamic-pressure" else np.ones(grid.size))
    return AeroTables(
        stiffness_n_m_rad=scenario.restoring_scale * vehicle.restoring_n_m_rad(grid),
        damping_n_m_s_rad=scenario.damping_scale * (vehicle.aero_damping_n_m_s_rad(grid)
                                                    + vehicle.jet_damping_n_m_s_rad(grid)),
        pressure_ratio=np.asarray(q_tab, dtype=float),
        arbitrary_y_n_m=arb * math.cos(d), arbitrary_z_n_m=arb * math.sin(d), rate_hz=100.0)


def initial_state(vehicle: Vehicle, scenario: Scenario) -> TwoBodyState:
    """Both bodies aligned, tilted by the scenario's initial angles (pitch about y, then
    yaw about z), spinning at the roll table's initial rate (times roll_rate_scale) with
    the scenario's transverse rates (inertial frame)."""
    p0 = scenario.roll_rate_scale * float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    r2, r3 = scenario.pitch_rad, scenario.yaw_rad
    qy = (math.cos(r2 / 2), 0.0, math.sin(r2 / 2), 0.0)
    qz = (math.cos(r3 / 2), 0.0, 0.0, math.sin(r3 / 2))
    q = _qmul(qz, qy)
    axis = rotation_matrices(np.array([q]))[0, :, 0]
    # Transverse rates along the inertial y (pitch) and z (yaw) axes, as Eq. (3)'s r2', r3'.
    w = (float(p0 * axis[0]), float(p0 * axis[1] + scenario.pitch_rate_rad_s),
         float(p0 * axis[2] + scenario.yaw_rate_rad_s))
    return TwoBodyState(q, q, w, w)


def _qmul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@dataclass(frozen=True)
class TwoBodySolution:
    """Samples of a two-body run (inertial frame). Angles in deg where the name says so.

    main_cone_deg / payload_cone_deg: angle between each body's axis and the total
    angular momentum; bend_deg: angle between the two axes; main_angle_deg: the main
    body's axis from the flight path (the total angle); spin_rad_s: the main body's
    rate about its own axis; angular_momentum: (n, 3) kg m^2/s; energy_j, power_w;
    params: the mass model and joint of the run.
    """

    t_s: Array
    states: Array
    main_cone_deg: Array
    payload_cone_deg: Array
    bend_deg: Array
    main_angle_deg: Array
    spin_rad_s: Array
    angular_momentum: Array
    energy_j: Array
    power_w: Array
    params: TwoBodyParams

    def final(self, span_s: float = 1.0) -> tuple[float, float, float]:
        """(main-body cone, payload cone, bend) in deg, means over the last `span_s`."""
        last = self.t_s >= self.t_s[-1] - span_s
        return (float(np.mean(self.main_cone_deg[last])),
                float(np.mean(self.payload_cone_deg[last])), float(np.mean(self.bend_deg[last])))

    def summary(self, instruments_in: str = "", vacuum_s: float = float("nan")) -> str:
        """One line; `vacuum_s` (when the aerodynamic moments are gone) flags a run that
        ends in the air, where the cones against the total angular momentum are not yet
        exo-atmospheric ones."""
        main, payload, bend = self.final()
        where = f"; the gyros are in the {instruments_in}" if instruments_in else ""
        if self.t_s[-1] < vacuum_s:
            where += f" (still in the air: vacuum at about {vacuum_s:.0f} s)"
        return (f"two-body (payload on the joint), last second to {self.t_s[-1]:g} s: main-body "
                f"cone {main:.2f} deg, payload cone {payload:.2f} deg, bend {bend:.2f} deg "
                f"(max {self.bend_deg.max():.2f}), spin {self.spin_rad_s[-1]:.2f} rad/s{where}")


def instrument_body(vehicle: Vehicle) -> str:
    """Which body the vehicle file puts the gyros in: "payload" forward of the joint."""
    table = vehicle.structure
    if table is None or table.joint_station_m is None:
        return "main body"
    return "payload" if vehicle.gyro_station_m < table.joint_station_m else "main body"


def integrate_two_body(model: TwoBodyModel, y0: TwoBodyState, duration_s: float,
                       step_s: float, sample_every: int = 1) -> TwoBodySolution:
    """Classical RK4 at `step_s` (sim.twobody_kernel.rk4), sampled every `sample_every`
    steps (and at the end)."""
    n = max(1, round(duration_s / step_s))
    h = duration_s / n
    y = y0.flat()
    rows = kernel.sample_rows(n, sample_every)
    states = np.empty((rows + 1, kernel.STATE))
    states[0] = y
    kernel.rk4(y, h, 0, n, sample_every, model.packed, model.tables, states[1:])
    steps = np.minimum(np.arange(1, rows + 1) * sample_every, n)
    return readings(model, np.concatenate([[0.0], steps * h]), states)


def readings(model: TwoBodyModel, t_s: Array, states: Array) -> TwoBodySolution:
    """Cones, bend, spin and invariants of sampled states (n, 14)."""
    st = np.ascontiguousarray(states, dtype=float)
    # Each body's rotation matrices once, for the cones, the momentum and the energy.
    bodies = _bodies(model.params, st)
    RA, RB = bodies[0], bodies[1]
    xa, xb = RA[:, :, 0], RB[:, :, 0]
    H, energy, power = model.invariants(st, bodies)
    hn = H / np.linalg.norm(H, axis=1, keepdims=True)

    def angle(u: Array, v: Array) -> Array:
        return np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", u, v), -1.0, 1.0)))

    return TwoBodySolution(t_s, st, angle(xa, hn), angle(xb, hn), angle(xa, xb),
                      np.degrees(np.arccos(np.clip(xa[:, 0], -1.0, 1.0))),
                      np.einsum("ni,ni->n", st[:, kernel.OMEGA_A], xa), H, np.asarray(energy),
                      np.asarray(power), model.params)


def simulate_two_body(vehicle: Vehicle, scenario: Scenario, duration_s: float | None = None,
                      *, vacuum: bool = False, sample_hz: float = 100.0) -> TwoBodySolution:
    """The scenario's flight with the payload on the joint, from burnout (aerodynamic moments
    on unless `vacuum`), for `duration_s` (default the scenario's). The step resolves the
    fastest of spin, joint and torsion frequencies (0.5 rad a step, at most 2.5 ms: RK4's
    phase error per step is then (h w)^5 / 120 < 3e-4 of a radian; the tests hold the
    invariants at finer steps)."""
    params = two_body_params(vehicle, scenario)
    model = TwoBodyModel(params, None if vacuum else aerodynamic_tables(vehicle, scenario))
    y0 = initial_state(vehicle, scenario)
    dur = scenario.duration_s if duration_s is None else duration_s
    return integrate_two_body(model, y0, dur, *step_for(params, y0, sample_hz))


def step_for(params: TwoBodyParams, y0: TwoBodyState, sample_hz: float) -> tuple[float, int]:
    """(RK4 step s, steps per sample) for samples at `sample_hz`: see simulate_two_body."""
    pt = params.main_polar_kg_m2 * params.payload_polar_kg_m2 / params.polar_kg_m2
    w_t = math.sqrt(params.torsion_factor * params.joint_stiffness_n_m_rad / pt)
    w_max = max(w_t, params.joint_frequency_rad_s,
                math.hypot(*y0.omega_a_rad_s))
    per_sample = max(1, math.ceil((1.0 / sample_hz) / min(2.5e-3, 0.5 / w_max)))
    return 1.0 / sample_hz / per_sample, per_sample


def energy_sink_growth_per_s(dissipated_power_w: float, cone_rad: float,
                             angular_momentum_kg_m2_s: float, polar_kg_m2: float,
                             transverse_kg_m2: float) -> float:
    """Growth rate of the cone of a minor-axis spinner with an internal energy sink
    (Explorer 1; Thomson and Reiter 1960): sigma = P / (theta^2 H^2 (1/Ixx - 1/I)), from
    E = H^2/(2I) + H^2 (1/Ixx - 1/I) cos^2(theta) / 2 at constant H, dE/dt = -P, small theta."""
    return dissipated_power_w / (cone_rad**2 * angular_momentum_kg_m2_s**2
                                 * (1.0 / polar_kg_m2 - 1.0 / transverse_kg_m2))


def whirl_growth_per_s(params: TwoBodyParams, roll_rate_rad_s: float) -> float:
    """Rotor-dynamics estimate of the joint's forward-whirl growth rate with damping that
    rotates with the vehicle: sigma = zeta (p - w_j) (internal damping above the critical
    speed destabilises; below it, it damps). w_j the non-spinning joint frequency."""
    return params.joint_damping_ratio * (roll_rate_rad_s - params.joint_frequency_rad_s)
