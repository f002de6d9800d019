"""The elastic vehicle: the modal equations (6) coupled into the rotational equations.

Free-free bending modes (from `sim.structure`, mass-normalised, so each modal mass is 1
and the rigid angles are mean axes with no inertial coupling to the modes) in both
planes of the non-rolling aeroballistic frame. A slender axisymmetric beam without
rotary inertia bends in that frame with no gyroscopic term; the roll enters only
through loads fixed in the rolling body (a Jeffcott rotor: whirl resonance when the
roll rate meets a bending frequency).

Sign conventions: xi is the axial coordinate from the mass center, positive forward
(the paper's x; the tail is at xi = -l1). In the xz plane (pitch, r2 about y) the
deflection is w along z and the local pitch angle is r2 - dw/dxi; in the xy plane
(yaw, r3 about z) the deflection is v along y and the local yaw angle r3 + dv/dxi.

Per mode k (q'' + 2 zeta w q' + w^2 q = Q), the generalised forces are:
- aerodynamic: the normal force per unit angle, N(t) = k(t) / static margin, split over
  load stations (nose and fins, keeping the total and the centre of pressure). As the
  paper writes Eq. (6), the load distribution P(x, t) follows the rigid angle:
  Q_zk = -sum_i N_i phi_k(i) r2, Q_yk = sum_i N_i phi_k(i) r3. With `aero_feedback` the
  local elastic incidence loads too (r2 - w'_i, r3 + v'_i), and its moment about the mass
  center, tau_y = -sum_i N_i xi_i w'_i, tau_z = sum_i N_i xi_i v'_i, adds an elastic part
  to f1 that the paper's f1 (from AEROMOD, static deflection included) already holds.
- thrust (Eq. 6's T u'_T sigma(-l1)): the tailoff thrust acts along the deflected tail:
  Q_k = T phi_k(tail) u'_T, and about the mass center (Eq. 5's T (u_T - u'_T l1) in the
  paper's signs) tau_y = T (w_T + l1 w'_T), tau_z = -T (v_T + l1 v'_T).
- the payload mass offset (bent payload): its centrifugal force m e p^2, fixed in the
  rolling body, at the payload mass center.
At t = 0 the modes start in static equilibrium under the burnout loads (thrust and
aerodynamic), so the tailoff releases the vibration, as the paper says SHOCK assumed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from sim.errors import InputError
from sim.moments import Coefficients, RollDirections, roll_directions
from sim.scenario import Scenario
from sim.structure import Modes
from sim.vehicle import Vehicle

if TYPE_CHECKING:
    from sim.layout import Layout

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StationModes:
    """Mode shapes (kg^-1/2) and slopes d/dxi (kg^-1/2 m^-1) at one station."""

    xi_m: float
    shape: Array
    slope: Array


def station_modes(modes: Modes, station_m: float, cg_from_nose_m: float,
                  aft_side: bool = False) -> StationModes:
    """Shapes and forward slopes of `modes` at a station (m from the nose)."""
    shapes = np.empty(modes.frequencies_hz.size)
    slopes = np.empty_like(shapes)
    for k in range(shapes.size):
        s, ds = modes.at(k, station_m)
        shapes[k] = float(np.asarray(s))
        slopes[k] = -float(np.asarray(ds))  # d/dxi = -d/d(station): xi points forward
    return StationModes(cg_from_nose_m - station_m, shapes, slopes)


@dataclass(frozen=True)
class ModalCoupling:
    """Elastic modes in both planes coupled to the rigid pitch and yaw (an ElasticCoupling).

    Modal coordinates: the xy-plane (yaw) modes first, then the xz-plane (pitch) modes.
    """

    omega_rad_s: Array
    damping_ratio: float
    loads: tuple[StationModes, ...]
    load_fractions: Array
    tail: StationModes
    nozzle_arm_m: float
    payload: StationModes
    mass_offset_kg_m: float
    mass_offset_angle_rad: float
    gyro: StationModes
    accel: StationModes
    static_margin_m: float
    iyy_kg_m2: float
    izz_kg_m2: float
    initial: Literal["static", "rest"] = "static"
    initial_scale: float = 1.0
    # False: Eqs. (5)-(6) as the paper writes them: the load distribution follows the
    # rigid angle only and the elastic motion reaches f1 through the thrust alone (the
    # paper's f1 already includes the static aeroelastic deflection, from AEROMOD).
    # True: the local elastic incidence changes the loads too (full aeroelastic coupling).
    aero_feedback: bool = False

    @property
    def per_plane(self) -> int:
        return int(self.omega_rad_s.size)

    @property
    def n_modes(self) -> int:
        return 2 * self.per_plane

    def contribute(self, c: Coefficients, A: Array, b: Array, layout: Layout) -> None:
        # Contiguous slices and scalar indices rather than index arrays: numpy's basic
        # indexing is several times faster than fancy indexing on these (n, d, d)
        # arrays, and every entry gets the same additions in the same order as before.
        m = self.per_plane
        y0 = layout.modal.start
        qy, qz = slice(y0, y0 + m), slice(y0 + m, y0 + 2 * m)
        r0 = layout.modal_rate.start
        ry, rz = slice(r0, r0 + m), slice(r0 + m, r0 + 2 * m)
        w2, w3 = layout.pitch_rate, layout.yaw_rate
        normal = c.stiffness_n_m_rad / self.static_margin_m  # (n,) N per rad
        thrust = c.thrust_n
        w = self.omega_rad_s
        # Structure: kinematics, stiffness, damping (the same in both planes).
        stiffness = -(w**2)
        damping = -2.0 * self.damping_ratio * w
        for q, r in ((y0, r0), (y0 + m, r0 + m)):
            for k in range(m):
                A[:, q + k, r + k] += 1.0
            for k in range(m):
                A[:, r + k, q + k] += stiffness[k]
            for k in range(m):
                A[:, r + k, r + k] += damping[k]
        # Aerodynamic and thrust stiffness among the modes: same matrix in both planes.
        aero_kj = sum(f * np.outer(s.shape, s.slope)
                      for f, s in zip(self.load_fractions, self.loads, strict=True))
        thrust_kj = np.outer(self.tail.shape, self.tail.slope)
        coupling = thrust[:, None, None] * thrust_kj
        if self.aero_feedback:
            coupling = coupling + normal[:, None, None] * aero_kj
        A[:, ry, qy] += coupling
        A[:, rz, qz] += coupling
        # Rigid angle of attack loads the modes.
        aero_k = sum(f * s.shape for f, s in zip(self.load_fractions, self.loads, strict=True))
        A[:, ry, layout.yaw] += normal[:, None] * aero_k
        A[:, rz, layout.pitch] += -normal[:, None] * aero_k
        # Elastic moments on the rigid body (the elastic part of f1).
        aero_j = sum(f * s.xi_m * s.slope
                     for f, s in zip(self.load_fractions, self.loads, strict=True))
        thrust_j = self.tail.shape + self.nozzle_arm_m * self.tail.slope
        tau = normal[:, None] * aero_j if self.aero_feedback else 0.0
        A[:, w2, qz] += (-tau + thrust[:, None] * thrust_j) / self.iyy_kg_m2
        A[:, w3, qy] += (tau - thrust[:, None] * thrust_j) / self.izz_kg_m2
        # Payload mass offset: centrifugal force fixed in the body. Its direction follows
        # the bent-payload moment's: moment (cos a, sin a) <=> force (sin a, -cos a).
        if self.mass_offset_kg_m:
            force = self.mass_offset_kg_m * c.roll_rate_rad_s**2
            a = c.roll_angle_rad + self.mass_offset_angle_rad
            b[:, ry] += (force * np.sin(a))[:, None] * self.payload.shape
            b[:, rz] += (-force * np.cos(a))[:, None] * self.payload.shape

    def affine_parts(self, c: Coefficients, layout: Layout,
                     directions: RollDirections | None = None,
                     ) -> tuple[Array, list[tuple[Array, Array]]]:
        """What `contribute` adds, as a constant (d+1, d+1) matrix and (values (n,),
        matrix (d+1, d+1)) pairs: the scalar functions of time (thrust, normal force per
        rad, the payload's centrifugal force) times constant matrices. The same entries
        as `contribute` up to rounding (`sim.model.AffineMatrices`). `directions`: the
        caller's `RollDirections` of `c`, shared with the bent payload's moment."""
        m, d = self.per_plane, layout.dim
        y0, r0 = layout.modal.start, layout.modal_rate.start
        qy, qz = slice(y0, y0 + m), slice(y0 + m, y0 + 2 * m)
        ry, rz = slice(r0, r0 + m), slice(r0 + m, r0 + 2 * m)
        w2, w3 = layout.pitch_rate, layout.yaw_rate
        w = self.omega_rad_s
        constant = np.zeros((d + 1, d + 1))
        for q, r in ((y0, r0), (y0 + m, r0 + m)):
            for k in range(m):
                constant[q + k, r + k] = 1.0
                constant[r + k, q + k] = -(w[k] ** 2)
                constant[r + k, r + k] = -2.0 * self.damping_ratio * w[k]
        aero_kj = sum(f * np.outer(s.shape, s.slope)
                      for f, s in zip(self.load_fractions, self.loads, strict=True))
        aero_k = sum(f * s.shape for f, s in zip(self.load_fractions, self.loads, strict=True))
        aero_j = sum(f * s.xi_m * s.slope
                     for f, s in zip(self.load_fractions, self.loads, strict=True))
        thrust_j = self.tail.shape + self.nozzle_arm_m * self.tail.slope
        by_thrust = np.zeros((d + 1, d + 1))
        by_thrust[ry, qy] = by_thrust[rz, qz] = np.outer(self.tail.shape, self.tail.slope)
        by_thrust[w2, qz] = thrust_j / self.iyy_kg_m2
        by_thrust[w3, qy] = -thrust_j / self.izz_kg_m2
        by_normal = np.zeros((d + 1, d + 1))
        by_normal[ry, layout.yaw] = aero_k
        by_normal[rz, layout.pitch] = -aero_k
        if self.aero_feedback:
            by_normal[ry, qy] = by_normal[rz, qz] = aero_kj
            by_normal[w2, qz] = -aero_j / self.iyy_kg_m2
            by_normal[w3, qy] = aero_j / self.izz_kg_m2
        functions = [(c.thrust_n, by_thrust), (c.stiffness_n_m_rad / self.static_margin_m,
                                               by_normal)]
        if self.mass_offset_kg_m:
            force = self.mass_offset_kg_m * c.roll_rate_rad_s**2
            cos_a, sin_a = roll_directions(c, directions, self.mass_offset_angle_rad)
            for sign, trig, rows in ((1.0, sin_a, ry), (-1.0, cos_a, rz)):
                basis = np.zeros((d + 1, d + 1))
                basis[rows, d] = sign * self.payload.shape
                functions.append((force * trig, basis))
        return constant, functions

    def station_motion(self, x: Array, xdot: Array, layout: Layout) -> dict[str, Array]:
        """Elastic additions at the instrument stations: pitch and yaw rate at the gyro
        (rad/s, aeroballistic frame) and lateral acceleration at the accelerometer (m/s^2)."""
        m = self.per_plane
        qdot_y, qdot_z = x[:, layout.modal_rate][:, :m], x[:, layout.modal_rate][:, m:]
        qdd_y = xdot[:, layout.modal_rate][:, :m]
        qdd_z = xdot[:, layout.modal_rate][:, m:]
        return {
            "elastic_pitch_rate_rad_s": -(qdot_z @ self.gyro.slope),
            "elastic_yaw_rate_rad_s": qdot_y @ self.gyro.slope,
            "elastic_accel_y_m_s2": qdd_y @ self.accel.shape,
            "elastic_accel_z_m_s2": qdd_z @ self.accel.shape,
        }


def load_split(stations_m: tuple[float, ...], cp_from_nose_m: float) -> Array:
    """Fractions of the normal force at two load stations that keep the total and the
    centre of pressure: f1 + f2 = 1, f1 s1 + f2 s2 = s_cp."""
    s1, s2 = stations_m
    f2 = (cp_from_nose_m - s1) / (s2 - s1)
    return np.array([1.0 - f2, f2])


def modal_energy(omega_rad_s: Array, q: Array, qdot: Array) -> Array:
    """Energy of each mode with unit modal mass, (qdot^2 + w^2 q^2) / 2, in J."""
    return 0.5 * (qdot**2 + (omega_rad_s**2) * q**2)


def modal_coupling(vehicle: Vehicle, scenario: Scenario) -> ModalCoupling | None:
    """The elastic model a scenario asks for, or None when the vehicle has no structure.

    The loose-joint cases (vibratory = "loose-joint") put the vehicle's joint spring,
    scaled by joint_stiffness_scale, at the payload attachment; every other elastic run
    is the continuous vehicle.
    """
    table = vehicle.structure
    if table is None:
        return None
    joint = None
    if scenario.vibratory == "loose-joint":
        if table.joint_stiffness_n_m_rad is None:
            raise InputError(f"{vehicle.source_file}: the structure table defines no joint, "
                             "which the loose-joint cases need")
        joint = table.joint_stiffness_n_m_rad * scenario.joint_stiffness_scale
    modes = vehicle.modes(joint, scenario.n_modes)
    cg = vehicle.cg_from_nose_m
    loads = tuple(station_modes(modes, s, cg) for s in vehicle.load_stations_m)
    cp = cg + vehicle.static_margin_m
    mass_offset = (vehicle.payload_mass_kg * vehicle.bent_payload_offset_m
                   if scenario.bent_payload else 0.0)
    return ModalCoupling(
        omega_rad_s=modes.omega_rad_s,
        damping_ratio=scenario.structural_damping_ratio,
        loads=loads,
        load_fractions=load_split(vehicle.load_stations_m, cp),
        tail=station_modes(modes, vehicle.length_m, cg),
        nozzle_arm_m=vehicle.nozzle_arm_m,
        payload=station_modes(modes, vehicle.payload_cg_station_m, cg),
        mass_offset_kg_m=mass_offset,
        mass_offset_angle_rad=vehicle.bent_payload_body_angle_rad,
        gyro=station_modes(modes, vehicle.gyro_station_m, cg),
        accel=station_modes(modes, vehicle.accel_station_m, cg),
        static_margin_m=vehicle.static_margin_m,
        iyy_kg_m2=vehicle.iyy_kg_m2,
        izz_kg_m2=vehicle.izz_kg_m2,
        initial=scenario.modal_initial,
        initial_scale=scenario.vibratory_scale if scenario.vibratory_source == "modal" else 1.0,
        aero_feedback=scenario.aeroelastic == "full",
    )
