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
step, one run at a time: the vector algebra is on plain 3-tuples (numpy's per-call
overhead on 3-vectors would dominate) and only the 6x6 solve uses numpy. About 0.15 ms
a step, i.e. 8-16 s of CPU for 60 s of flight (docs/paper-comparison.md's last rows).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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


# -------------------------------------------------------------------------- small vector algebra

def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mat(q: tuple[float, float, float, float]) -> tuple[Vec, Vec, Vec]:
    """Rows of the rotation matrix (body -> inertial) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * n, x * n, y * n, z * n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _col(R: tuple[Vec, Vec, Vec], i: int) -> Vec:
    return (R[0][i], R[1][i], R[2][i])


def _apply(R: tuple[Vec, Vec, Vec], v: Vec) -> Vec:
    return (_dot(R[0], v), _dot(R[1], v), _dot(R[2], v))


def _apply_t(R: tuple[Vec, Vec, Vec], v: Vec) -> Vec:
    return (R[0][0] * v[0] + R[1][0] * v[1] + R[2][0] * v[2],
            R[0][1] * v[0] + R[1][1] * v[1] + R[2][1] * v[2],
            R[0][2] * v[0] + R[1][2] * v[1] + R[2][2] * v[2])


def _inertia_world(R: tuple[Vec, Vec, Vec], ix: float, it: float) -> Array:
    """R diag(ix, it, it) R^T = it 1 + (ix - it) e e^T, e the body axis in the world."""
    e = (R[0][0], R[1][0], R[2][0])
    d = ix - it
    return np.array([[(it if i == j else 0.0) + d * e[i] * e[j] for j in range(3)]
                     for i in range(3)])


def _spin_inertia(e: Vec, ix: float, it: float, w: Vec) -> Vec:
    """I w for the inertia it 1 + (ix - it) e e^T (body axis e in the world)."""
    f = (ix - it) * _dot(e, w)
    return (it * w[0] + f * e[0], it * w[1] + f * e[1], it * w[2] + f * e[2])


# ------------------------------------------------------------------------------- the state

@dataclass(frozen=True)
class TwoBodyState:
    """Orientation quaternions (w, x, y, z; body -> inertial) and inertial-frame angular
    velocities (rad/s) of the main body (a) and the payload (b)."""

    quat_a: tuple[float, float, float, float]
    quat_b: tuple[float, float, float, float]
    omega_a_rad_s: Vec
    omega_b_rad_s: Vec

    def flat(self) -> list[float]:
        return [*self.quat_a, *self.quat_b, *self.omega_a_rad_s, *self.omega_b_rad_s]

    @staticmethod
    def from_flat(y: list[float] | Array) -> TwoBodyState:
        v = [float(x) for x in y]
        return TwoBodyState(tuple(v[0:4]), tuple(v[4:8]), tuple(v[8:11]),  # type: ignore[arg-type]
                            tuple(v[11:14]))  # type: ignore[arg-type]


ExternalMoment = Callable[[float, Vec, Vec], Vec]
"""(t_s, main body axis in the world, main body omega) -> moment on the main body, N m."""


@dataclass(frozen=True)
class TwoBodyModel:
    params: TwoBodyParams
    external: ExternalMoment | None = None

    def __post_init__(self) -> None:
        # The damper rate needs an eigen-solve: once per model, not per right-hand side.
        object.__setattr__(self, "_damping", self.params.joint_damping_n_m_s_rad)

    def _joint(self, RA, RB, wa: Vec, wb: Vec) -> tuple[Vec, float, float]:
        """Moment of the joint on the payload (world; the main body gets its opposite), the
        springs' energy (J) and the dampers' dissipated power (W).

        Both springs derive from potentials, so they are exactly conservative: bending
        U = k_b (beta - free_play)^2 / 2 past the dead-band, beta the angle between the two
        axes (moment U'(beta) along x_B x x_A / sin beta); torsion U = k_t s^2 / 2 with
        s = (y_A . z_B - z_A . y_B) / 2 (sin of the twist; zero for any pure bend).
        """
        p = self.params
        xa, ya, za = _col(RA, 0), _col(RA, 1), _col(RA, 2)
        xb, yb, zb = _col(RB, 0), _col(RB, 1), _col(RB, 2)
        n = _cross(xb, xa)
        sb = math.sqrt(_dot(n, n))
        beta = math.atan2(sb, _dot(xa, xb))
        kb, kt = p.joint_stiffness_n_m_rad, p.torsion_factor * p.joint_stiffness_n_m_rad
        over = beta - p.free_play_rad
        tau = [0.0, 0.0, 0.0]
        energy = 0.0
        if over > 0 and sb > 0:
            f = kb * over / sb
            tau = [f * n[0], f * n[1], f * n[2]]
            energy = 0.5 * kb * over * over
        s = 0.5 * (_dot(ya, zb) - _dot(za, yb))
        g1, g2 = _cross(zb, ya), _cross(yb, za)
        for i in range(3):
            tau[i] -= kt * s * 0.5 * (g1[i] - g2[i])
        energy += 0.5 * kt * s * s
        dw = (wb[0] - wa[0], wb[1] - wa[1], wb[2] - wa[2])
        dpar = _dot(dw, xa)
        dperp = (dw[0] - dpar * xa[0], dw[1] - dpar * xa[1], dw[2] - dpar * xa[2])
        cb: float = self._damping  # type: ignore[attr-defined]
        ct = p.torsion_factor * cb
        for i in range(3):
            tau[i] -= cb * dperp[i] + ct * dpar * xa[i]
        power = cb * _dot(dperp, dperp) + ct * dpar * dpar
        return (tau[0], tau[1], tau[2]), energy, power

    def derivative(self, t_s: float, y: list[float]) -> list[float]:
        p = self.params
        qa, qb = y[0:4], y[4:8]
        wa: Vec = (y[8], y[9], y[10])
        wb: Vec = (y[11], y[12], y[13])
        RA, RB = _mat(qa), _mat(qb)  # type: ignore[arg-type]
        ra = _apply(RA, (p.main_to_joint_m, 0.0, 0.0))
        rb = _apply(RB, (p.payload_to_joint_m, -p.payload_offset_m, 0.0))
        mu = p.reduced_mass_kg
        ca = _cross(wa, _cross(wa, ra))
        cbv = _cross(wb, _cross(wb, rb))
        dc = (ca[0] - cbv[0], ca[1] - cbv[1], ca[2] - cbv[2])
        tau_b, _, _ = self._joint(RA, RB, wa, wb)
        ext: Vec = (0.0, 0.0, 0.0)
        if self.external is not None:
            ext = self.external(t_s, (RA[0][0], RA[1][0], RA[2][0]), wa)
        xa, xb = _col(RA, 0), _col(RB, 0)
        ga = _cross(wa, _spin_inertia(xa, p.main_polar_kg_m2, p.main_transverse_kg_m2, wa))
        gb = _cross(wb, _spin_inertia(xb, p.payload_polar_kg_m2, p.payload_transverse_kg_m2, wb))
        ra_dc = _cross(ra, dc)
        rb_dc = _cross(rb, dc)
        # Blocks from I = it 1 + (ix - it) e e^T and [a][b] = b a^T - (a . b) 1.
        va, vb = np.array(ra), np.array(rb)
        ea, eb = np.array(xa), np.array(xb)
        eye = np.eye(3)
        M = np.empty((6, 6))
        M[:3, :3] = ((p.main_transverse_kg_m2 + mu * _dot(ra, ra)) * eye
                     + (p.main_polar_kg_m2 - p.main_transverse_kg_m2) * np.outer(ea, ea)
                     - mu * np.outer(va, va))
        M[:3, 3:] = mu * (np.outer(vb, va) - _dot(ra, rb) * eye)
        M[3:, :3] = M[:3, 3:].T
        M[3:, 3:] = ((p.payload_transverse_kg_m2 + mu * _dot(rb, rb)) * eye
                     + (p.payload_polar_kg_m2 - p.payload_transverse_kg_m2) * np.outer(eb, eb)
                     - mu * np.outer(vb, vb))
        rhs = np.array([
            -tau_b[0] + ext[0] - ga[0] - mu * ra_dc[0],
            -tau_b[1] + ext[1] - ga[1] - mu * ra_dc[1],
            -tau_b[2] + ext[2] - ga[2] - mu * ra_dc[2],
            tau_b[0] - gb[0] + mu * rb_dc[0],
            tau_b[1] - gb[1] + mu * rb_dc[1],
            tau_b[2] - gb[2] + mu * rb_dc[2],
        ])
        alpha = np.linalg.solve(M, rhs)
        return [*_quat_rate(qa, wa), *_quat_rate(qb, wb), *alpha.tolist()]

    # ---------------------------------------------------------------- invariants and readings

    def _orbital(self, RA, RB, wa: Vec, wb: Vec) -> tuple[Vec, Vec]:
        """d = rho_A - rho_B (the relative position of the mass centers, up to sign) and
        its rate."""
        p = self.params
        ra = _apply(RA, (p.main_to_joint_m, 0.0, 0.0))
        rb = _apply(RB, (p.payload_to_joint_m, -p.payload_offset_m, 0.0))
        d = (ra[0] - rb[0], ra[1] - rb[1], ra[2] - rb[2])
        va, vb = _cross(wa, ra), _cross(wb, rb)
        return d, (va[0] - vb[0], va[1] - vb[1], va[2] - vb[2])

    def angular_momentum(self, y: list[float] | Array) -> Array:
        """Total angular momentum about the system mass center, inertial frame (kg m^2/s)."""
        p = self.params
        RA, RB = _mat(tuple(y[0:4])), _mat(tuple(y[4:8]))
        wa, wb = tuple(float(v) for v in y[8:11]), tuple(float(v) for v in y[11:14])
        IA = _inertia_world(RA, p.main_polar_kg_m2, p.main_transverse_kg_m2)
        IB = _inertia_world(RB, p.payload_polar_kg_m2, p.payload_transverse_kg_m2)
        d, dd = self._orbital(RA, RB, wa, wb)  # type: ignore[arg-type]
        return IA @ np.array(wa) + IB @ np.array(wb) + p.reduced_mass_kg * np.array(_cross(d, dd))

    def energy(self, y: list[float] | Array) -> tuple[float, float]:
        """(mechanical energy (J): rotation, orbital and joint springs; damper power (W))."""
        p = self.params
        RA, RB = _mat(tuple(y[0:4])), _mat(tuple(y[4:8]))
        wa, wb = tuple(float(v) for v in y[8:11]), tuple(float(v) for v in y[11:14])
        IA = _inertia_world(RA, p.main_polar_kg_m2, p.main_transverse_kg_m2)
        IB = _inertia_world(RB, p.payload_polar_kg_m2, p.payload_transverse_kg_m2)
        _, dd = self._orbital(RA, RB, wa, wb)  # type: ignore[arg-type]
        _, spring, power = self._joint(RA, RB, wa, wb)  # type: ignore[arg-type]
        va, vb = np.array(wa), np.array(wb)
        kin = 0.5 * (float(va @ IA @ va) + float(vb @ IB @ vb) + p.reduced_mass_kg * _dot(dd, dd))
        return kin + spring, power


def _quat_rate(q, w: Vec) -> tuple[float, float, float, float]:
    """q' = 1/2 (0, w) (x) q for an inertial-frame angular velocity w."""
    q0, q1, q2, q3 = q
    return (0.5 * (-w[0] * q1 - w[1] * q2 - w[2] * q3),
            0.5 * (w[0] * q0 + w[1] * q3 - w[2] * q2),
            0.5 * (w[1] * q0 + w[2] * q1 - w[0] * q3),
            0.5 * (w[2] * q0 + w[0] * q2 - w[1] * q1))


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


def aerodynamic_moment(vehicle: Vehicle, scenario: Scenario) -> ExternalMoment:
    """The vehicle's restoring and damping moments (f1, f2 scaled as the scenario says) and,
    if the scenario has it, the arbitrary moment (proportional to q), on the main body.

    Restoring: k(t) (x_A x X), X the flight path (inertial x), magnitude k sin(angle).
    Damping: -c(t) times the main body's transverse rate.
    """
    from sim.model import dynamic_pressure_ratio

    k_at, c_aero, c_jet = (vehicle.restoring_n_m_rad, vehicle.aero_damping_n_m_s_rad,
                           vehicle.jet_damping_n_m_s_rad)
    ks, cs = scenario.restoring_scale, scenario.damping_scale
    arb = vehicle.arbitrary_moment_n_m if scenario.arbitrary_moment else 0.0
    d = vehicle.arbitrary_direction_rad
    law = scenario.arbitrary_moment_law
    grid = np.arange(0.0, 600.0, 0.01)
    # Tabulated once: the profiles' per-call overhead would dominate the right-hand side.
    k_tab = ks * k_at(grid)
    c_tab = cs * (c_aero(grid) + c_jet(grid))
    q_tab = dynamic_pressure_ratio(vehicle, grid) if law == "dynamic-pressure" else None

    def moment(t_s: float, xa: Vec, wa: Vec) -> Vec:
        i = min(int(t_s * 100.0), grid.size - 2)
        f = t_s * 100.0 - i
        k = float(k_tab[i] + f * (k_tab[i + 1] - k_tab[i]))
        c = float(c_tab[i] + f * (c_tab[i + 1] - c_tab[i]))
        wpar = _dot(wa, xa)
        out = [k * 0.0, k * xa[2], -k * xa[1]]  # k (x_A x X), X = (1, 0, 0)
        for n in range(3):
            out[n] -= c * (wa[n] - wpar * xa[n])
        if arb:
            q = 1.0 if q_tab is None else float(q_tab[i] + f * (q_tab[i + 1] - q_tab[i]))
            out[1] += arb * q * math.cos(d)
            out[2] += arb * q * math.sin(d)
        return (out[0], out[1], out[2])

    return moment


def initial_state(vehicle: Vehicle, scenario: Scenario) -> TwoBodyState:
    """Both bodies aligned, tilted by the scenario's initial angles (pitch about y, then
    yaw about z), spinning at the roll table's initial rate (times roll_rate_scale) with
    the scenario's transverse rates (inertial frame)."""
    p0 = scenario.roll_rate_scale * float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    r2, r3 = scenario.pitch_rad, scenario.yaw_rad
    qy = (math.cos(r2 / 2), 0.0, math.sin(r2 / 2), 0.0)
    qz = (math.cos(r3 / 2), 0.0, 0.0, math.sin(r3 / 2))
    q = _qmul(qz, qy)
    axis = _col(_mat(q), 0)
    # Transverse rates along the inertial y (pitch) and z (yaw) axes, as Eq. (3)'s r2', r3'.
    w = (p0 * axis[0], p0 * axis[1] + scenario.pitch_rate_rad_s,
         p0 * axis[2] + scenario.yaw_rate_rad_s)
    return TwoBodyState(q, q, w, w)


def _qmul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@dataclass(frozen=True)
class TwoBodyRun:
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
                       step_s: float, sample_every: int = 1) -> TwoBodyRun:
    """Classical RK4 at `step_s`, sampled every `sample_every` steps."""
    n = max(1, round(duration_s / step_s))
    h = duration_s / n
    y = y0.flat()
    keep = [list(y)]
    times = [0.0]
    f = model.derivative
    for k in range(n):
        t = k * h
        k1 = f(t, y)
        y2 = [a + 0.5 * h * b for a, b in zip(y, k1, strict=True)]
        k2 = f(t + 0.5 * h, y2)
        y3 = [a + 0.5 * h * b for a, b in zip(y, k2, strict=True)]
        k3 = f(t + 0.5 * h, y3)
        y4 = [a + h * b for a, b in zip(y, k3, strict=True)]
        k4 = f(t + h, y4)
        y = [a + h / 6.0 * (b + 2 * c + 2 * d + e)
             for a, b, c, d, e in zip(y, k1, k2, k3, k4, strict=True)]
        # Keep the quaternions unit: RK4 drifts their norm by O(h^5) a step.
        for s in (0, 4):
            nq = math.sqrt(y[s] ** 2 + y[s + 1] ** 2 + y[s + 2] ** 2 + y[s + 3] ** 2)
            for i in range(s, s + 4):
                y[i] /= nq
        if (k + 1) % sample_every == 0 or k == n - 1:
            keep.append(list(y))
            times.append(t + h)
    return readings(model, np.array(times), np.array(keep))


def readings(model: TwoBodyModel, t_s: Array, states: Array) -> TwoBodyRun:
    """Cones, bend, spin and invariants of sampled states."""
    n = t_s.size
    out = np.zeros((7, n))
    H = np.zeros((n, 3))
    for i in range(n):
        y = states[i]
        RA, RB = _mat(tuple(y[0:4])), _mat(tuple(y[4:8]))
        xa, xb = np.array(_col(RA, 0)), np.array(_col(RB, 0))
        h = model.angular_momentum(y)
        H[i] = h
        hn = h / np.linalg.norm(h)
        e, pw = model.energy(y)
        out[0, i] = math.degrees(math.acos(max(-1.0, min(1.0, float(xa @ hn)))))
        out[1, i] = math.degrees(math.acos(max(-1.0, min(1.0, float(xb @ hn)))))
        out[2, i] = math.degrees(math.acos(max(-1.0, min(1.0, float(xa @ xb)))))
        out[3, i] = math.degrees(math.acos(max(-1.0, min(1.0, float(xa[0])))))
        out[4, i] = float(np.asarray(y[8:11]) @ xa)
        out[5, i] = e
        out[6, i] = pw
    return TwoBodyRun(t_s, states, out[0], out[1], out[2], out[3], out[4], H, out[5], out[6],
                      model.params)


def simulate_two_body(vehicle: Vehicle, scenario: Scenario, duration_s: float | None = None,
                      *, vacuum: bool = False, sample_hz: float = 100.0) -> TwoBodyRun:
    """The scenario's flight with the payload on the joint, from burnout (aerodynamic moments
    on unless `vacuum`), for `duration_s` (default the scenario's). The step resolves the
    fastest of spin, joint and torsion frequencies (0.5 rad a step, at most 2.5 ms: RK4's
    phase error per step is then (h w)^5 / 120 < 3e-4 of a radian; the tests hold the
    invariants at finer steps)."""
    params = two_body_params(vehicle, scenario)
    model = TwoBodyModel(params, None if vacuum else aerodynamic_moment(vehicle, scenario))
    y0 = initial_state(vehicle, scenario)
    dur = scenario.duration_s if duration_s is None else duration_s
    return integrate_two_body(model, y0, dur, *_step(params, y0, sample_hz))


def _step(params: TwoBodyParams, y0: TwoBodyState, sample_hz: float) -> tuple[float, int]:
    pt = params.main_polar_kg_m2 * params.payload_polar_kg_m2 / params.polar_kg_m2
    w_t = math.sqrt(params.torsion_factor * params.joint_stiffness_n_m_rad / pt)
    w_max = max(w_t, params.joint_frequency_rad_s,
                math.sqrt(_dot(y0.omega_a_rad_s, y0.omega_a_rad_s)))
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
